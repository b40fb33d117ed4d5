//! The network side of `serve`: the zenoh session, the camera publishers, and the
//! subscriptions to the runtime's commands and status.

use super::*;

pub(super) enum Inbound {
    Command(Instant, Twist),
    Malformed,
}

pub(super) fn unix_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

pub(super) fn decode_twist(bytes: &[u8]) -> Option<Twist> {
    wire::from_cdr::<Twist>(bytes)
        .ok()
        .filter(|_| bytes.len() == 52)
        .or_else(|| wire::from_cdr::<TwistStamped>(bytes).ok().map(|m| m.twist))
        .filter(|t| t.linear.x.is_finite() && t.angular.z.is_finite())
}

pub(super) fn zerr(what: &str, e: impl std::fmt::Display) -> SimError {
    SimError::Invalid(format!("zenoh {what}: {e}"))
}

/// The base's wheel odometry publisher, where its frame lies in the start frame, and the frames
/// its messages name.
pub(super) struct BaseOdometry {
    publisher: zenoh::pubsub::Publisher<'static>,
    start_from_odom: Isometry2<f64>,
    frames: ros2::PoseFrames,
}

/// The network side: session, frame publisher, and the two subscriptions.
pub(super) struct Link {
    pub(super) session: zenoh::Session,
    /// One publisher per camera channel (the RgbdFrame; or colour, depth and CameraInfo).
    pub(super) camera: Option<Vec<zenoh::pubsub::Publisher<'static>>>,
    pub(super) camera_keys: Vec<String>,
    pub(super) truth: zenoh::pubsub::Publisher<'static>,
    /// The base's wheel odometry (`ros2.odom_topic`).
    pub(super) odom: Option<BaseOdometry>,
    pub(super) _commands: zenoh::pubsub::Subscriber<()>,
    pub(super) _status: zenoh::pubsub::Subscriber<()>,
}

impl Link {
    pub(super) fn open(
        cfg: &ServeConfig,
        inbound: std::sync::mpsc::Sender<Inbound>,
        status: std::sync::mpsc::Sender<Heartbeat>,
    ) -> Result<Self, SimError> {
        let session = slamnav_runtime::io::zenoh::open_session(&cfg.zenoh).map_err(|e| zerr("session", e))?;
        let cmd_vel_key = match &cfg.ros2 {
            // Twist or TwistStamped, any type hash.
            Some(r) if r.key_style == KeyStyle::RmwZenoh => {
                format!("{}/{}/*/*", r.domain_id, cfg.keys.cmd_vel.trim_matches('/'))
            }
            _ => cfg.keys.cmd_vel.clone(),
        };
        let commands = session
            .declare_subscriber(cmd_vel_key)
            .callback(move |sample| {
                let at = Instant::now();
                let msg = match decode_twist(&sample.payload().to_bytes()) {
                    Some(t) => Inbound::Command(at, t),
                    None => Inbound::Malformed,
                };
                let _ = inbound.send(msg);
            })
            .wait()
            .map_err(|e| zerr(&cfg.keys.cmd_vel, e))?;
        let status_sub = session
            .declare_subscriber(cfg.keys.status.clone())
            .callback(move |sample| {
                if let Some(s) = Heartbeat::from_json(&sample.payload().to_bytes()) {
                    let _ = status.send(s);
                }
            })
            .wait()
            .map_err(|e| zerr(&cfg.keys.status, e))?;
        let truth = session.declare_publisher(cfg.keys.truth.clone()).wait().map_err(|e| zerr(&cfg.keys.truth, e))?;
        let graph = cfg
            .ros2
            .as_ref()
            .map(|r| (r, ros2::Graph { style: r.key_style, domain_id: r.domain_id, ..ros2::Graph::default() }));
        let camera_keys = match &graph {
            None => vec![cfg.keys.camera.clone()],
            Some((r, graph)) => vec![
                graph.publish_key(&r.color_topic, ros2::IMAGE),
                graph.publish_key(&r.depth_topic, ros2::IMAGE),
                graph.publish_key(&r.info_topic, ros2::CAMERA_INFO),
            ],
        };
        let odom = match graph.as_ref().and_then(|(r, g)| r.odom_topic.as_ref().map(|t| (r, g, t))) {
            None => None,
            Some((r, graph, topic)) => {
                let key = graph.publish_key(topic, ros2::ODOMETRY);
                let publisher = session.declare_publisher(key.clone()).wait().map_err(|e| zerr(&key, e))?;
                let [x, y, yaw] = r.start_from_odom;
                // `odometry` stamps its header with `map`: a base's odometry is in `odom`.
                let frames = ros2::PoseFrames { map: "odom".into(), base: "base_link".into(), odom: "odom".into() };
                Some(BaseOdometry { publisher, start_from_odom: Isometry2::new(Vector2::new(x, y), yaw), frames })
            }
        };
        let mut link =
            Self { session, camera: None, camera_keys, truth, odom, _commands: commands, _status: status_sub };
        link.up()?;
        Ok(link)
    }

    pub(super) fn up(&mut self) -> Result<(), SimError> {
        // Blocking congestion control: on loopback nothing should be lost to the transport, so
        // that every drop in a run is an injected one and counts are exact.
        let mut publishers = Vec::new();
        for key in &self.camera_keys {
            let p = self
                .session
                .declare_publisher(key.clone())
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .wait()
                .map_err(|e| zerr(key, e))?;
            publishers.push(p);
        }
        self.camera = Some(publishers);
        Ok(())
    }

    pub(super) fn down(&mut self) -> Result<(), SimError> {
        for (p, key) in self.camera.take().unwrap_or_default().into_iter().zip(&self.camera_keys) {
            p.undeclare().wait().map_err(|e| zerr(key, e))?;
        }
        Ok(())
    }

    /// Ground truth of the frame taken at `timestamp_s`: in the start-pose frame (the runtime's
    /// map frame) and in the world.
    pub(super) fn put_truth(&self, timestamp_s: f64, robot: &Robot) -> Result<(), SimError> {
        let (s, w) = (robot.true_in_start(), robot.sim.world_from_robot());
        let msg = serde_json::json!({
            "timestamp_s": timestamp_s,
            "pose": [s.translation.x, s.translation.y, s.rotation.angle()],
            "world_pose": [w.translation.x, w.translation.y, w.rotation.angle()],
            "goal_distance_m": robot.goal_distance(),
        });
        self.truth.put(msg.to_string()).wait().map_err(|e| zerr("truth", e))
    }

    /// The base's odometry at `timestamp_ns` (`odom → base_link`, the true pose in the odometry
    /// frame: a base whose wheels do not slip), when `ros2.odom_topic` asks for it. The twist is
    /// left zero: the runtime reads only the pose.
    pub(super) fn put_odom(&self, timestamp_ns: u64, robot: &Robot) -> Result<(), SimError> {
        let Some(odom) = &self.odom else {
            return Ok(());
        };
        let odom_from_base = odom.start_from_odom.inverse() * robot.true_in_start();
        let pose = [odom_from_base.translation.x, odom_from_base.translation.y, odom_from_base.rotation.angle()];
        let message = ros2::odometry(&odom.frames, ros2::time_of_ns(timestamp_ns), pose, (0.0, 0.0));
        let bytes = wire::to_cdr(&message).map_err(|e| SimError::Invalid(e.to_string()))?;
        odom.publisher.put(bytes).wait().map_err(|e| zerr("odom", e))
    }

    /// Publishes one frame's messages, each on its channel.
    pub(super) fn put(&self, frame: Outgoing) -> Result<(), SimError> {
        for (channel, bytes) in frame {
            self.put_on(channel, bytes)?;
        }
        Ok(())
    }

    pub(super) fn put_on(&self, channel: usize, bytes: Vec<u8>) -> Result<(), SimError> {
        match self.camera.as_ref().and_then(|c| c.get(channel)) {
            Some(p) => p.put(bytes).wait().map_err(|e| zerr(&self.camera_keys[channel], e)),
            None => Ok(()),
        }
    }
}

//! The runtime as a ROS 2 node over zenoh (crate feature `zenoh`), besides its camera
//! (`source::ros2`): rviz's goals in, SLAM's pose, odometry, tf and the status out, and the one
//! publisher every ROS 2 topic goes through. Keys follow rmw_zenoh or zenoh-bridge-ros2dds
//! ([`ros2::KeyStyle`]); no ROS installation is needed.

use super::ros2::{self, KeyStyle, PoseFrames, RosType, after_last};
use super::zenoh::rmw_zenoh_attachment;
use super::{DriveSink, GoalInbox, Heartbeat, IoError, wire};
use crate::messages::DriveCommand;
use crate::messages::StopReason;
use slamnav_slam::smoothing::VelocityEstimate;
use std::sync::{Arc, Mutex};
use zenoh::Wait;

fn unavailable(what: &str, e: impl std::fmt::Display) -> IoError {
    IoError::Unavailable { what: what.into(), reason: e.to_string() }
}

pub use super::ros2::Graph;

/// A publisher of one ROS 2 topic: CDR payloads on the topic's key, with rmw_zenoh's
/// attachment (sequence number, source time, GID) when the keys are rmw_zenoh's.
pub struct RosPublisher {
    publisher: zenoh::pubsub::Publisher<'static>,
    key: String,
    /// rmw_zenoh: the publisher's GID (the session id) and the last sequence number.
    rmw: Option<([u8; 16], i64)>,
}

impl RosPublisher {
    /// A publisher whose messages the transport may drop when its queue is full (a newer one
    /// follows within a period).
    pub fn new(session: &zenoh::Session, graph: &Graph, topic: &str, ty: RosType) -> Result<Self, IoError> {
        Self::with_congestion(session, graph, topic, ty, zenoh::qos::CongestionControl::Drop)
    }

    /// A publisher with the given congestion control: `Block` where no message may be lost.
    pub fn with_congestion(
        session: &zenoh::Session,
        graph: &Graph,
        topic: &str,
        ty: RosType,
        congestion: zenoh::qos::CongestionControl,
    ) -> Result<Self, IoError> {
        let key = graph.publish_key(topic, ty);
        Self::declare(session, key, graph.style == KeyStyle::RmwZenoh, congestion)
    }

    /// On an explicit key (`rmw`: with rmw_zenoh's attachment).
    pub fn on_key(session: &zenoh::Session, key: String, rmw: bool) -> Result<Self, IoError> {
        Self::declare(session, key, rmw, zenoh::qos::CongestionControl::Drop)
    }

    fn declare(
        session: &zenoh::Session,
        key: String,
        rmw: bool,
        congestion: zenoh::qos::CongestionControl,
    ) -> Result<Self, IoError> {
        let publisher = session
            .declare_publisher(key.clone())
            .congestion_control(congestion)
            .wait()
            .map_err(|e| unavailable(&format!("zenoh key {key}"), e))?;
        Ok(Self { publisher, key, rmw: rmw.then(|| (session.zid().to_le_bytes(), 0)) })
    }

    pub fn put(&mut self, cdr: Vec<u8>) -> Result<(), IoError> {
        let put = self.publisher.put(cdr);
        let put = match &mut self.rmw {
            Some((gid, seq)) => {
                *seq += 1;
                let now_ns = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX));
                put.attachment(rmw_zenoh_attachment(*seq, now_ns, gid))
            }
            None => put,
        };
        put.wait().map_err(|e| unavailable(&format!("zenoh key {}", self.key), e))
    }
}

/// Goals from a `geometry_msgs/PoseStamped` topic (rviz's "2D Goal Pose"): the newest one.
pub struct Ros2Goals {
    _subscriber: zenoh::pubsub::Subscriber<()>,
    latest: Arc<Mutex<Option<ros2::GoalMessage>>>,
    refused: Arc<Mutex<crate::messages::GoalRefusals>>,
}

impl Ros2Goals {
    pub fn new(session: &zenoh::Session, graph: &Graph, topic: &str) -> Result<Self, IoError> {
        let key = graph.subscribe_key(topic, ros2::POSE_STAMPED);
        let latest = Arc::new(Mutex::new(None));
        let cb = Arc::clone(&latest);
        let refused = Arc::new(Mutex::new(crate::messages::GoalRefusals::default()));
        let count = Arc::clone(&refused);
        let topic_name = topic.to_string();
        let subscriber = session
            .declare_subscriber(key.clone())
            .callback(move |sample| match ros2::parse_goal(&sample.payload().to_bytes()) {
                Ok(goal) => {
                    if let Ok(mut l) = cb.lock() {
                        *l = Some(goal);
                    }
                }
                Err(e) => {
                    let Ok(mut c) = count.lock() else { return };
                    match e {
                        ros2::GoalReject::Malformed(_) => c.malformed += 1,
                        ros2::GoalReject::NotFinite { .. } => c.not_finite += 1,
                    }
                    let n = c.total();
                    // Counted always, logged at the 1st, 2nd, 4th, … (a flood stays a few lines).
                    if n.is_power_of_two() {
                        tracing::warn!(topic = %topic_name, error = %e, refused = n, "goal refused");
                    }
                }
            })
            .wait()
            .map_err(|e| unavailable(&format!("zenoh key {key}"), e))?;
        Ok(Self { _subscriber: subscriber, latest, refused })
    }
}

impl GoalInbox for Ros2Goals {
    fn take(&mut self) -> Option<ros2::GoalMessage> {
        self.latest.lock().ok()?.take()
    }

    fn refused(&self) -> crate::messages::GoalRefusals {
        self.refused.lock().map(|c| *c).unwrap_or_default()
    }
}

/// Topics the pose and status go out on (each optional), and what goes on `/tf`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Ros2Outputs {
    pub odom: Option<String>,
    pub pose: Option<String>,
    pub status: Option<String>,
    pub tf: ros2::tf::TfMode,
    /// The base's `nav_msgs/Odometry`, for `TfMode::MapToOdom`.
    pub base_odom: Option<String>,
}

/// The base's odometry as it arrives, for `map → odom` at an image's stamp.
struct BaseOdometry {
    _subscriber: zenoh::pubsub::Subscriber<()>,
    history: Arc<Mutex<ros2::tf::OdomHistory>>,
    /// Images whose stamp the odometry did not cover (no `map → odom` for them).
    uncovered: u64,
}

impl BaseOdometry {
    fn new(session: &zenoh::Session, graph: &Graph, topic: &str) -> Result<Self, IoError> {
        let key = graph.subscribe_key(topic, ros2::ODOMETRY);
        let history = Arc::new(Mutex::new(ros2::tf::OdomHistory::default()));
        let cb = Arc::clone(&history);
        let refused = std::sync::atomic::AtomicU64::new(0);
        let topic_name = topic.to_string();
        let subscriber = session
            .declare_subscriber(key.clone())
            .callback(move |sample| match wire::from_cdr::<ros2::Odometry>(&sample.payload().to_bytes()) {
                Ok(m) => {
                    let p = m.pose.pose;
                    let stamp_ns = ros2::stamp_ns_since_epoch(m.header.stamp);
                    if let Ok(mut h) = cb.lock() {
                        h.push(stamp_ns, [p.position.x, p.position.y, p.orientation.yaw()]);
                    }
                }
                Err(e) => {
                    let n = refused.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    if n.is_power_of_two() {
                        tracing::warn!(topic = %topic_name, error = %e, refused = n, "base odometry refused: not an Odometry");
                    }
                }
            })
            .wait()
            .map_err(|e| unavailable(&format!("zenoh key {key}"), e))?;
        Ok(Self { _subscriber: subscriber, history, uncovered: 0 })
    }

    /// `odom_from_base` at the stamp, counting (and now and then logging) a miss.
    fn at(&mut self, stamp_ns: u64) -> Option<ros2::tf::Pose2> {
        let found = self.history.lock().ok()?.at(stamp_ns);
        if found.is_none() {
            self.uncovered += 1;
            if self.uncovered.is_power_of_two() {
                tracing::warn!(
                    uncovered = self.uncovered,
                    "no base odometry at the image's stamp: map -> odom not published for it (is the base publishing odometry?)"
                );
            }
        }
        found
    }
}

/// SLAM's pose as `nav_msgs/Odometry`, `geometry_msgs/PoseStamped` and `/tf`, and the status
/// JSON as `std_msgs/String`, once per period, stamped with the frame's capture time.
pub struct Ros2Telemetry {
    frames: PoseFrames,
    odom: Option<RosPublisher>,
    pose: Option<RosPublisher>,
    status: Option<RosPublisher>,
    tf: Option<RosPublisher>,
    tf_mode: ros2::tf::TfMode,
    base_odom: Option<BaseOdometry>,
    /// The odometry's velocity: a least-squares slope over the last half second of poses, not
    /// one frame's difference, which turns the tracker's millimetre jitter into cm/s.
    velocity: VelocityEstimate,
    /// The stamp of the last pose published.
    last_stamp: Option<f64>,
}

impl Ros2Telemetry {
    pub fn new(
        session: &zenoh::Session,
        graph: &Graph,
        frames: PoseFrames,
        out: &Ros2Outputs,
    ) -> Result<Self, IoError> {
        let make = |topic: &Option<String>, ty| -> Result<Option<RosPublisher>, IoError> {
            topic.as_deref().map(|t| RosPublisher::new(session, graph, t, ty)).transpose()
        };
        Ok(Self {
            odom: make(&out.odom, ros2::ODOMETRY)?,
            pose: make(&out.pose, ros2::POSE_STAMPED)?,
            status: make(&out.status, ros2::STRING)?,
            tf: make(&(out.tf != ros2::tf::TfMode::Off).then(|| "tf".to_string()), ros2::TF_MESSAGE)?,
            tf_mode: out.tf,
            base_odom: match (out.tf, &out.base_odom) {
                (ros2::tf::TfMode::MapToOdom, Some(topic)) => Some(BaseOdometry::new(session, graph, topic)?),
                (ros2::tf::TfMode::MapToOdom, None) => {
                    return Err(IoError::Unavailable {
                        what: "tf map -> odom".into(),
                        reason: "needs the base's odometry topic".into(),
                    });
                }
                _ => None,
            },
            frames,
            velocity: VelocityEstimate::new(),
            last_stamp: None,
        })
    }
}

impl DriveSink for Ros2Telemetry {
    fn send(&mut self, _command: DriveCommand, _stop: Option<StopReason>) -> Result<(), IoError> {
        Ok(())
    }

    fn heartbeat(&mut self, beat: &Heartbeat) -> Result<(), IoError> {
        if let Some(p) = &mut self.status {
            p.put(wire::to_cdr(&ros2::RosString { data: beat.to_json() }).map_err(|e| unavailable("status", e))?)?;
        }
        let (Some(pose), Some(stamp), Some(stamp_ns)) = (beat.pose, beat.frame_timestamp_s, beat.frame_stamp_ns) else {
            // No pose (lost): the next one may be far from these, so the fit starts afresh.
            self.velocity.clear();
            return Ok(());
        };
        // Once per new frame: periods without one would repeat the same stamp.
        if !after_last(self.last_stamp, stamp) {
            return Ok(());
        }
        self.velocity.push(stamp, pose);
        let twist = self.velocity.velocity();
        self.last_stamp = Some(stamp);
        let cdr_error = |e| unavailable("pose messages", e);
        // The image's own stamp, to the nanosecond: tf lookups and synchronisers match on it.
        let stamp = ros2::time_of_ns(stamp_ns);
        if let Some(p) = &mut self.odom {
            p.put(wire::to_cdr(&ros2::odometry(&self.frames, stamp, pose, twist)).map_err(cdr_error)?)?;
        }
        if let Some(p) = &mut self.pose {
            p.put(wire::to_cdr(&ros2::pose_stamped(&self.frames, stamp, pose)).map_err(cdr_error)?)?;
        }
        let f = &self.frames;
        let tf = match (self.tf_mode, &mut self.base_odom) {
            (ros2::tf::TfMode::MapToBase, _) => Some(ros2::transform(&f.map, &f.base, stamp, pose)),
            (ros2::tf::TfMode::MapToOdom, Some(odom)) => odom.at(stamp_ns).map(|odom_from_base| {
                ros2::transform(&f.map, &f.odom, stamp, ros2::tf::map_from_odom(pose, odom_from_base))
            }),
            _ => None,
        };
        if let (Some(p), Some(tf)) = (&mut self.tf, tf) {
            p.put(wire::to_cdr(&tf).map_err(cdr_error)?)?;
        }
        Ok(())
    }
}

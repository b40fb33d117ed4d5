//! zenoh transport (crate feature `zenoh`): `RgbdFrame`s in, ROS 2 Twist out on the key that
//! zenoh-bridge-ros2dds maps `/cmd_vel` to, and a JSON status message.

use super::wire::{self, Header, Time, TwistStamped};
use super::{CameraSource, DriveSink, Frame, Heartbeat, IoError};
use crate::config::ZenohConfig;
use crate::control::governor::{DriveCommand, StopReason};
use zenoh::Wait;

fn unavailable(what: &str, e: impl std::fmt::Display) -> IoError {
    IoError::Unavailable { what: what.into(), reason: e.to_string() }
}

/// Opens a session: peer or client, explicit endpoints, multicast scouting off unless asked.
pub fn open_session(cfg: &ZenohConfig) -> Result<zenoh::Session, IoError> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, key: &str, value: String| {
        c.insert_json5(key, &value).map_err(|e| unavailable(&format!("zenoh config {key}"), e))
    };
    set(&mut c, "mode", format!("\"{}\"", cfg.mode))?;
    let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    set(&mut c, "connect/endpoints", list(&cfg.connect))?;
    set(&mut c, "listen/endpoints", list(&cfg.listen))?;
    set(&mut c, "scouting/multicast/enabled", cfg.multicast_scouting.to_string())?;
    zenoh::open(c).wait().map_err(|e| unavailable("zenoh session", e))
}

/// Publishes the governed command as `geometry_msgs/Twist` (or `TwistStamped`) in CDR.
pub struct ZenohDrive {
    publisher: zenoh::pubsub::Publisher<'static>,
    status: Option<zenoh::pubsub::Publisher<'static>>,
    stamped: bool,
    key: String,
    start: std::time::Instant,
}

impl ZenohDrive {
    pub fn new(session: &zenoh::Session, key: &str, stamped: bool, status_key: Option<&str>) -> Result<Self, IoError> {
        let publisher = session
            .declare_publisher(key.to_string())
            .wait()
            .map_err(|e| unavailable(&format!("zenoh key {key}"), e))?;
        let status = match status_key {
            Some(k) => Some(
                session
                    .declare_publisher(k.to_string())
                    .wait()
                    .map_err(|e| unavailable(&format!("zenoh key {k}"), e))?,
            ),
            None => None,
        };
        Ok(Self { publisher, status, stamped, key: key.into(), start: std::time::Instant::now() })
    }
}

impl DriveSink for ZenohDrive {
    fn send(&mut self, c: DriveCommand, _stop: Option<StopReason>) -> Result<(), IoError> {
        let t = wire::twist(c.linear_mps, c.angular_radps);
        let bytes = if self.stamped {
            let el = self.start.elapsed();
            let stamp = Time { sec: el.as_secs() as i32, nanosec: el.subsec_nanos() };
            wire::to_cdr(&TwistStamped { header: Header { stamp, frame_id: "base_link".into() }, twist: t })
        } else {
            wire::to_cdr(&t)
        }
        .map_err(|e| unavailable("Twist", e))?;
        self.publisher.put(bytes).wait().map_err(|e| unavailable(&format!("zenoh key {}", self.key), e))
    }

    fn heartbeat(&mut self, beat: &Heartbeat) -> Result<(), IoError> {
        let Some(p) = &self.status else { return Ok(()) };
        let msg = serde_json::json!({
            "tracking": format!("{:?}", beat.tracking),
            "tracked_points": beat.tracked_points,
            "stop": beat.stop.map(|r| r.as_str()),
            "deadline_misses": beat.deadline_misses,
        });
        p.put(msg.to_string()).wait().map_err(|e| unavailable("zenoh status", e))
    }
}

/// Subscribes to `RgbdFrame`s, keeps only the newest, and counts malformed ones.
pub struct ZenohCamera {
    subscriber: zenoh::pubsub::Subscriber<zenoh::handlers::RingChannelHandler<zenoh::sample::Sample>>,
    width: u32,
    height: u32,
    depth_units_per_m: f64,
    dropped: u64,
    gray: Vec<u8>,
}

/// Frames buffered by the subscriber; older ones are overwritten (the loop wants the newest).
const FRAME_RING: usize = 2;

impl ZenohCamera {
    pub fn new(
        session: &zenoh::Session,
        key: &str,
        width: u32,
        height: u32,
        depth_units_per_m: f64,
    ) -> Result<Self, IoError> {
        let subscriber = session
            .declare_subscriber(key.to_string())
            .with(zenoh::handlers::RingChannel::new(FRAME_RING))
            .wait()
            .map_err(|e| unavailable(&format!("zenoh key {key}"), e))?;
        Ok(Self { subscriber, width, height, depth_units_per_m, dropped: 0, gray: vec![0; (width * height) as usize] })
    }
}

impl CameraSource for ZenohCamera {
    fn next_frame(&mut self, frame: &mut Frame) -> Result<bool, IoError> {
        let mut got = false;
        // Drain: the newest valid frame wins; malformed ones are counted and dropped.
        while let Ok(Some(sample)) = self.subscriber.try_recv() {
            let bytes = sample.payload().to_bytes();
            match wire::decode_rgbd(
                &bytes,
                self.width,
                self.height,
                self.depth_units_per_m,
                &mut self.gray,
                &mut frame.depth_m,
            ) {
                Ok(h) => {
                    frame.gray.data.copy_from_slice(&self.gray);
                    frame.timestamp_s = h.timestamp_ns as f64 * 1e-9;
                    got = true;
                }
                Err(_) => self.dropped += 1,
            }
        }
        Ok(got)
    }

    fn dropped(&self) -> u64 {
        self.dropped
    }
}

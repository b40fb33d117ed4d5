//! The zenoh drive's publishers: the Twist (or TwistStamped) in CDR, and the JSON status.

use crate::io::IoError;
use crate::io::wire::{self, Header, Time, TwistStamped};
use crate::io::zenoh::unavailable;
use crate::io::{DriveCommand, DriveSink, Heartbeat};
use crate::messages::StopReason;
use zenoh::Wait;

/// Publishes the governed command as `geometry_msgs/Twist` (or `TwistStamped`) in CDR.
pub struct ZenohDrive {
    publisher: crate::io::zenoh_ros2::RosPublisher,
    status: Option<zenoh::pubsub::Publisher<'static>>,
    stamped: bool,
    start: std::time::Instant,
}

impl ZenohDrive {
    /// Publishes on `topic` of `graph` (zenoh-bridge-ros2dds: the key is the resolved topic;
    /// rmw_zenoh: the typed key, and every message carries the attachment rmw_zenoh reads).
    ///
    /// `lossless`: the transport blocks rather than drops a command when its queue is full. In
    /// lock-step every command advances the simulated robot by one period, so a lost one would
    /// put the runtime a period out of step with it; in real time a lost command is superseded
    /// by the next period's, and the loop must not wait on the network.
    pub fn new(
        session: &zenoh::Session,
        graph: &crate::io::ros2::Graph,
        topic: &str,
        stamped: bool,
        status_key: Option<&str>,
        lossless: bool,
    ) -> Result<Self, IoError> {
        use zenoh::qos::CongestionControl;
        let ty = if stamped { crate::io::ros2::TWIST_STAMPED } else { crate::io::ros2::TWIST };
        let congestion = if lossless { CongestionControl::Block } else { CongestionControl::Drop };
        let publisher = crate::io::zenoh_ros2::RosPublisher::with_congestion(session, graph, topic, ty, congestion)?;
        let status = match status_key {
            Some(k) => Some(
                session
                    .declare_publisher(k.to_string())
                    .wait()
                    .map_err(|e| unavailable(&format!("zenoh key {k}"), e))?,
            ),
            None => None,
        };
        Ok(Self { publisher, status, stamped, start: std::time::Instant::now() })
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
        self.publisher.put(bytes)
    }

    fn heartbeat(&mut self, beat: &Heartbeat) -> Result<(), IoError> {
        let Some(p) = &self.status else { return Ok(()) };
        let msg = beat.to_json();
        p.put(msg).wait().map_err(|e| unavailable("zenoh status", e))
    }
}

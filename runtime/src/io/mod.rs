//! The runtime's edges: where frames come from and where drive commands go, each behind one
//! trait so that the control loop is the same on the robot, in the embedded simulator and in
//! hardware-in-the-loop tests.
//!
//! - `source/`: camera sources (TUM folder, zenoh `RgbdFrame`s); `sink/`: drive sinks (CAN, log,
//!   zenoh Twist) and the heartbeat; `sim.rs`: the embedded simulator, camera and drive of one
//!   simulated robot; `zenoh_ros2.rs`: the ROS 2 graph over zenoh (camera topics, goals, pose
//!   and status out).
//! - `session.rs`: the zenoh session's settings (`[zenoh]`); `zenoh.rs`: opening the session
//!   that every zenoh source and sink shares.
//! - `ros2.rs`, `wire.rs`: the pure codecs (ROS 2 CDR messages, `RgbdFrame`), no I/O.

pub mod ros2;
pub mod session;
#[cfg(feature = "sim")]
pub mod sim;
pub mod sink;
pub mod source;
pub mod wire;
#[cfg(feature = "zenoh")]
pub mod zenoh;
#[cfg(feature = "zenoh")]
pub mod zenoh_ros2;

use nalgebra::Isometry2;
pub use sink::{DriveCommand, DriveSink, Heartbeat, Tee};
pub use source::{CameraSource, Frame, RejectCounts, StampClock};

#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("{what}: {reason}")]
    Unavailable { what: String, reason: String },
    #[error("{what}: the source has ended")]
    Ended { what: String },
}

/// Goals that arrive while the robot runs (a ROS 2 `goal_pose` topic).
pub trait GoalInbox {
    /// The newest goal received since the last call, if any.
    fn take(&mut self) -> Option<ros2::GoalMessage>;
    /// Messages refused before they became goals (not a goal message, non-finite), so far.
    fn refused(&self) -> crate::messages::GoalRefusals {
        crate::messages::GoalRefusals::default()
    }
}

/// Seconds since the Unix epoch on the system clock.
pub fn unix_now_s() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// The true robot pose, where it is known (the simulator), for the run summary.
pub trait GroundTruth {
    /// `start_from_robot`: the true pose in the start-pose frame (the SLAM map's frame).
    fn pose(&self) -> Isometry2<f64>;
    fn collided(&self) -> bool;
}

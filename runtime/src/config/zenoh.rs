//! `[drive]` and `[zenoh]`: where commands go, and the zenoh session (endpoints, TLS, an
//! optional zenoh config file for access control). Each kind of drive sink owns its section,
//! its checks and its opening (`io::sink::<kind>`); this is where the kinds are listed.

use super::*;
use crate::io::sink;

edge_kinds! {
    /// `[drive]`, by `sink`.
    DriveSinkConfig, tag = "sink", trait = crate::io::SinkKind;
    /// The embedded simulator's robot (with `camera.source = "sim"`).
    Sim(sink::sim::SimDriveConfig),
    /// Print every command (dry runs).
    Log(sink::log::LogSinkConfig),
    /// ROS 2 Twist (CDR) on zenoh, as zenoh-bridge-ros2dds maps `/cmd_vel` (feature `zenoh`).
    Zenoh(sink::zenoh::ZenohDriveConfig),
    /// CAN frames of deploy/can/slamnav_drive.dbc via socketcan (feature `can`).
    Can(sink::can::CanSinkConfig),
}

pub use crate::io::session::{MIN_MESSAGE_BYTES, ZenohConfig, ZenohTls};
pub use sink::zenoh::{MAX_ROS_DOMAIN_ID, ZenohDriveConfig, ZenohKeyStyle};

//! `[drive]` and `[zenoh]`: where commands go, and the zenoh session (endpoints, TLS, an
//! optional zenoh config file for access control).

use super::*;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "sink", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DriveSinkConfig {
    /// The embedded simulator's robot (with `camera.source = "sim"`).
    Sim,
    /// Print every command (dry runs).
    Log,
    /// ROS 2 Twist (CDR) on zenoh, as zenoh-bridge-ros2dds maps `/cmd_vel` (feature `zenoh`).
    Zenoh {
        /// The topic: the zenoh key itself for zenoh-bridge-ros2dds (`cmd_vel`, or with a
        /// namespace `tb3_1/cmd_vel`); with `key_style = "rmw-zenoh"` the ROS 2 topic name.
        #[serde(default = "default_cmd_vel_key")]
        key: String,
        /// Publish `TwistStamped` instead of `Twist` (newer TurtleBot3 stacks).
        #[serde(default)]
        stamped: bool,
        /// `bridge` (zenoh-bridge-ros2dds: the key is the topic) or `rmw-zenoh` (ROS 2 nodes
        /// on rmw_zenoh_cpp: typed key and the attachment rmw_zenoh reads).
        #[serde(default)]
        key_style: ZenohKeyStyle,
        /// ROS_DOMAIN_ID, the key's first chunk with `key_style = "rmw-zenoh"`; absent:
        /// `ros2.domain_id` (or 0 without a `[ros2]` section). The namespace and the
        /// distribution are always `[ros2]`'s.
        #[serde(default)]
        domain_id: Option<u32>,
    },
    /// CAN frames of deploy/can/slamnav_drive.dbc via socketcan (feature `can`).
    Can { interface: String },
}

/// How drive commands are keyed on zenoh: the ROS 2 node's key styles.
pub type ZenohKeyStyle = crate::io::ros2::KeyStyle;

pub(super) fn default_cmd_vel_key() -> String {
    "cmd_vel".into()
}

pub use crate::io::session::{MIN_MESSAGE_BYTES, ZenohConfig, ZenohTls};

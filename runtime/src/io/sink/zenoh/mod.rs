//! `drive.sink = "zenoh"`: the ROS 2 Twist on the key zenoh-bridge-ros2dds maps `/cmd_vel` to
//! (or rmw_zenoh's), and the JSON status message (crate feature `zenoh`).

#[cfg(feature = "zenoh")]
mod publisher;
#[cfg(feature = "zenoh")]
pub use publisher::ZenohDrive;

use super::{DriveSink, SinkKind};
use crate::io::{Edges, Invalid, IoError, check_topic};
use serde::{Deserialize, Serialize};

/// ROS_DOMAIN_ID's range.
pub const MAX_ROS_DOMAIN_ID: u32 = 232;

/// How drive commands are keyed on zenoh: the ROS 2 node's key styles.
pub type ZenohKeyStyle = crate::io::ros2::KeyStyle;

/// `[drive]` with `sink = "zenoh"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZenohDriveConfig {
    /// The topic: the zenoh key itself for zenoh-bridge-ros2dds (`cmd_vel`, or with a
    /// namespace `tb3_1/cmd_vel`); with `key_style = "rmw-zenoh"` the ROS 2 topic name.
    #[serde(default = "default_cmd_vel_key")]
    pub key: String,
    /// Publish `TwistStamped` instead of `Twist` (newer TurtleBot3 stacks).
    #[serde(default)]
    pub stamped: bool,
    /// `bridge` (zenoh-bridge-ros2dds: the key is the topic) or `rmw-zenoh` (ROS 2 nodes on
    /// rmw_zenoh_cpp: typed key and the attachment rmw_zenoh reads).
    #[serde(default)]
    pub key_style: ZenohKeyStyle,
    /// ROS_DOMAIN_ID, the key's first chunk with `key_style = "rmw-zenoh"`; absent:
    /// `ros2.domain_id` (or 0 without a `[ros2]` section). The namespace and the distribution
    /// are always `[ros2]`'s.
    #[serde(default)]
    pub domain_id: Option<u32>,
}

fn default_cmd_vel_key() -> String {
    "cmd_vel".into()
}

impl SinkKind for ZenohDriveConfig {
    fn validate(&self) -> Result<(), Invalid> {
        check_topic(&self.key).map_err(|r| Invalid::new("key", r))?;
        if let Some(domain_id) = self.domain_id
            && domain_id > MAX_ROS_DOMAIN_ID
        {
            return Err(Invalid::new("domain_id", format!("must be 0–{MAX_ROS_DOMAIN_ID}, got {domain_id}")));
        }
        Ok(())
    }

    fn uses_zenoh(&self) -> bool {
        true
    }

    fn not_built(&self) -> Option<IoError> {
        (!cfg!(feature = "zenoh")).then(needs_the_feature)
    }

    #[cfg(feature = "zenoh")]
    fn open(&self, edges: &mut Edges) -> Result<Box<dyn DriveSink>, IoError> {
        let graph = edges.drive_graph.clone().unwrap_or_default();
        let status_key = edges.status_key.clone();
        // Lock-step: every command is a period of the simulated robot's, so none may be lost.
        let lossless = !edges.realtime;
        Ok(Box::new(ZenohDrive::new(
            edges.net.session()?,
            &graph,
            &self.key,
            self.stamped,
            status_key.as_deref(),
            lossless,
        )?))
    }

    #[cfg(not(feature = "zenoh"))]
    fn open(&self, _edges: &mut Edges) -> Result<Box<dyn DriveSink>, IoError> {
        Err(needs_the_feature())
    }
}

fn needs_the_feature() -> IoError {
    IoError::NotBuilt { what: "drive.sink = \"zenoh\"".into(), feature: "zenoh" }
}

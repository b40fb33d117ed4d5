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
        /// ROS_DOMAIN_ID, the key's first chunk with `key_style = "rmw-zenoh"`.
        #[serde(default)]
        domain_id: u32,
    },
    /// CAN frames of deploy/can/slamnav_drive.dbc via socketcan (feature `can`).
    Can { interface: String },
}

/// How drive commands are keyed on zenoh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ZenohKeyStyle {
    #[default]
    Bridge,
    RmwZenoh,
}

pub(super) fn default_cmd_vel_key() -> String {
    "cmd_vel".into()
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZenohConfig {
    /// "peer" or "client".
    pub mode: String,
    #[serde(default)]
    pub connect: Vec<String>,
    #[serde(default)]
    pub listen: Vec<String>,
    #[serde(default)]
    pub multicast_scouting: bool,
    /// Largest message zenoh reassembles, bytes: a bigger one is dropped by the transport
    /// instead of being buffered (a 64 MB payload would otherwise sit in memory before our
    /// size check refuses it). The default holds a 1920×1080 32FC1 depth image (8.3 MB).
    #[serde(default = "default_max_message_bytes")]
    pub max_message_bytes: u64,
    /// TLS for `tls/` endpoints (part of the `zenoh` feature).
    #[serde(default)]
    pub tls: Option<ZenohTls>,
    /// A zenoh configuration file (JSON5, zenoh's own format) read first; the keys of this
    /// table are then written over it. Where zenoh's access control lives: which certificate
    /// may publish or subscribe on which key (`deploy/zenoh/zenoh-bridge-ros2dds-tls.json5`). Relative to
    /// the config file.
    #[serde(default)]
    pub config_file: Option<PathBuf>,
}

impl ZenohConfig {
    /// Makes the certificate and zenoh-config paths relative to `base` (the config's folder).
    pub fn resolve_paths(&mut self, base: &Path) {
        if let Some(tls) = self.tls.as_mut() {
            for p in [&mut tls.root_ca_certificate, &mut tls.certificate, &mut tls.private_key] {
                *p = resolve(base, p);
            }
        }
        if let Some(f) = self.config_file.as_mut() {
            *f = resolve(base, f);
        }
    }
}

/// zenoh over TLS. With `mutual` (the default) both sides present a certificate signed by
/// `root_ca_certificate`, so a session without one cannot connect, and cannot publish
/// `cmd_vel`. Paths are relative to the config file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZenohTls {
    /// PEM: the CA whose certificates this side accepts.
    pub root_ca_certificate: PathBuf,
    /// PEM: this side's certificate and private key (used to connect and to listen).
    pub certificate: PathBuf,
    pub private_key: PathBuf,
    /// Require the other side's certificate too (mutual TLS).
    #[serde(default = "yes")]
    pub mutual: bool,
    /// Check that the listener's certificate names the host connected to.
    #[serde(default = "yes")]
    pub verify_name: bool,
}

pub(super) fn default_max_message_bytes() -> u64 {
    16 * 1024 * 1024
}

/// A message below this cannot carry a 320×240 RGB-D frame.
pub const MIN_MESSAGE_BYTES: u64 = 256 * 1024;

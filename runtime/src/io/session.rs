//! The zenoh session's settings, `[zenoh]`: endpoints, TLS and an optional zenoh config file
//! for access control. Here rather than in `config` because the session (`io::zenoh`) is opened
//! from them and every zenoh source and sink shares it; `config` reads the section into this
//! type and checks it.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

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
    /// Accept a plain `tcp/`/`udp/` listener reachable from other computers (the runtime refuses
    /// one otherwise: anyone on the network could publish through it). For a network you trust.
    #[serde(default)]
    pub allow_insecure_listen: bool,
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

/// serde's default for the settings that are on unless turned off.
pub(crate) fn yes() -> bool {
    true
}

/// A path from a config file, relative to the file's folder unless absolute.
pub(crate) fn resolve(base: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() { p.to_path_buf() } else { base.join(p) }
}

//! The zenoh session (crate feature `zenoh`) that the zenoh camera (`source::zenoh`), drive
//! (`sink::zenoh`) and the ROS 2 graph (`zenoh_ros2`) share.

use super::IoError;
use super::session::ZenohConfig;
use zenoh::Wait;

pub(crate) fn unavailable(what: &str, e: impl std::fmt::Display) -> IoError {
    IoError::Unavailable { what: what.into(), reason: e.to_string() }
}

/// Opens a session: peer or client, explicit endpoints, multicast scouting off unless asked.
pub fn open_session(cfg: &ZenohConfig) -> Result<zenoh::Session, IoError> {
    let c = session_config(cfg)?;
    zenoh::open(c).wait().map_err(|e| unavailable("zenoh session", e))
}

/// The session's zenoh configuration: `config_file` (zenoh's own JSON5: access control, and
/// anything else zenoh offers) if given, with the `[zenoh]` table's keys written over it. Builds
/// nothing, so `--check-config` runs it: a file that does not parse, or an endpoint zenoh would
/// refuse, is an error before the run.
pub fn session_config(cfg: &ZenohConfig) -> Result<zenoh::Config, IoError> {
    let mut c = match &cfg.config_file {
        Some(path) => zenoh::Config::from_file(path)
            .map_err(|e| unavailable(&format!("zenoh config file {}", path.display()), e))?,
        None => zenoh::Config::default(),
    };
    let set = |c: &mut zenoh::Config, key: &str, value: String| {
        c.insert_json5(key, &value).map_err(|e| unavailable(&format!("zenoh config {key}"), e))
    };
    set(&mut c, "mode", format!("\"{}\"", cfg.mode))?;
    let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    set(&mut c, "connect/endpoints", list(&cfg.connect))?;
    set(&mut c, "listen/endpoints", list(&cfg.listen))?;
    set(&mut c, "scouting/multicast/enabled", cfg.multicast_scouting.to_string())?;
    set(&mut c, "transport/link/rx/max_message_size", cfg.max_message_bytes.to_string())?;
    if let Some(tls) = &cfg.tls {
        let path = |p: &std::path::Path| serde_json::to_string(&p.display().to_string()).unwrap_or_default();
        set(&mut c, "transport/link/tls/root_ca_certificate", path(&tls.root_ca_certificate))?;
        for side in ["listen", "connect"] {
            set(&mut c, &format!("transport/link/tls/{side}_certificate"), path(&tls.certificate))?;
            set(&mut c, &format!("transport/link/tls/{side}_private_key"), path(&tls.private_key))?;
        }
        set(&mut c, "transport/link/tls/enable_mtls", tls.mutual.to_string())?;
        set(&mut c, "transport/link/tls/verify_name_on_connect", tls.verify_name.to_string())?;
    }
    Ok(c)
}

/// Builds a session from the run's configuration as a peer with every endpoint and all scouting
/// removed, and closes it: zenoh checks access-control rules (unknown subjects or rules,
/// conflicting ids) only when a session is built, so this is how `--check-config` refuses an
/// ACL the run would refuse, without opening a socket.
pub fn check_session(cfg: &ZenohConfig) -> Result<(), IoError> {
    let mut c = session_config(cfg)?;
    // A peer: a client with no endpoint to connect to is refused before access control is built.
    for (key, value) in [
        ("mode", "\"peer\""),
        ("connect/endpoints", "[]"),
        ("listen/endpoints", "[]"),
        ("scouting/multicast/enabled", "false"),
        ("scouting/gossip/enabled", "false"),
    ] {
        c.insert_json5(key, value).map_err(|e| unavailable(&format!("zenoh config {key}"), e))?;
    }
    let what = match &cfg.config_file {
        Some(path) => format!("zenoh session from {}", path.display()),
        None => "zenoh session".to_string(),
    };
    let session = zenoh::open(c).wait().map_err(|e| unavailable(&what, e))?;
    session.close().wait().map_err(|e| unavailable(&what, e))
}

/// rmw_zenoh's per-message attachment, in zenoh's own serialisation: "sequence_number", i64,
/// "source_timestamp", i64 (ns since the Unix epoch), "source_gid", 16 bytes.
pub fn rmw_zenoh_attachment(sequence_number: i64, source_timestamp_ns: i64, source_gid: &[u8; 16]) -> Vec<u8> {
    let mut s = zenoh_ext::ZSerializer::new();
    s.serialize("sequence_number");
    s.serialize(sequence_number);
    s.serialize("source_timestamp");
    s.serialize(source_timestamp_ns);
    s.serialize("source_gid");
    s.serialize(source_gid);
    s.finish().to_bytes().into_owned()
}

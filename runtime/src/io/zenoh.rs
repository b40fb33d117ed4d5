//! zenoh transport (crate feature `zenoh`): `RgbdFrame`s in, ROS 2 Twist out on the key that
//! zenoh-bridge-ros2dds maps `/cmd_vel` to, and a JSON status message.

use super::wire::{self, Header, Time, TwistStamped};
use super::{CameraSource, DriveSink, Frame, Heartbeat, IoError, StampClock};
use crate::config::ZenohConfig;
use crate::control::governor::{DriveCommand, StopReason};
use std::borrow::Cow;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

fn unavailable(what: &str, e: impl std::fmt::Display) -> IoError {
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

/// Where drive commands go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DriveKey {
    /// zenoh-bridge-ros2dds: the key is the topic (`cmd_vel`).
    Bridge(String),
    /// ROS 2 nodes on rmw_zenoh_cpp: the typed key of [`wire::rmw_zenoh_key`], and every
    /// message carries the attachment rmw_zenoh reads (see [`rmw_zenoh_attachment`]).
    RmwZenoh { domain_id: u32, topic: String },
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

/// Publishes the governed command as `geometry_msgs/Twist` (or `TwistStamped`) in CDR.
pub struct ZenohDrive {
    publisher: super::zenoh_ros2::RosPublisher,
    status: Option<zenoh::pubsub::Publisher<'static>>,
    stamped: bool,
    start: std::time::Instant,
}

impl ZenohDrive {
    pub fn new(
        session: &zenoh::Session,
        key: DriveKey,
        stamped: bool,
        status_key: Option<&str>,
    ) -> Result<Self, IoError> {
        let publisher = match key {
            DriveKey::Bridge(k) => super::zenoh_ros2::RosPublisher::on_key(session, k, false)?,
            DriveKey::RmwZenoh { domain_id, topic } => {
                super::zenoh_ros2::RosPublisher::on_key(session, wire::rmw_zenoh_key(domain_id, &topic, stamped), true)?
            }
        };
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

/// What the subscriber callback hands to the loop: the newest well-formed frame.
#[derive(Default)]
struct Inbox {
    latest: Option<zenoh::bytes::ZBytes>,
}

struct Shared {
    inbox: Mutex<Inbox>,
    arrived: Condvar,
    /// Every malformed message, counted as it arrives (a ring buffer would overwrite some
    /// unseen, and the count is what tells an operator that a camera node is misbehaving).
    malformed: AtomicU64,
}

/// Subscribes to `RgbdFrame`s, keeps only the newest well-formed one, and counts malformed
/// ones. A frame whose timestamp equals the last one used (a re-sent frame) is skipped.
pub struct ZenohCamera {
    _subscriber: zenoh::pubsub::Subscriber<()>,
    shared: Arc<Shared>,
    width: u32,
    height: u32,
    depth_units_per_m: f64,
    last_timestamp_ns: Option<u64>,
    gray: Vec<u8>,
    clock: StampClock,
}

impl ZenohCamera {
    pub fn new(
        session: &zenoh::Session,
        key: &str,
        width: u32,
        height: u32,
        depth_units_per_m: f64,
    ) -> Result<Self, IoError> {
        let shared = Arc::new(Shared {
            inbox: Mutex::new(Inbox::default()),
            arrived: Condvar::new(),
            malformed: AtomicU64::new(0),
        });
        let cb = Arc::clone(&shared);
        let subscriber = session
            .declare_subscriber(key.to_string())
            .callback(move |sample| {
                let payload = sample.payload();
                let bytes = payload.to_bytes();
                if wire::check_rgbd(&bytes, width, height).is_err() {
                    cb.malformed.fetch_add(1, Ordering::Relaxed);
                    return;
                }
                // A payload that arrived in fragments was just joined into one buffer: keep that
                // buffer, so that decoding borrows it instead of joining the fragments again.
                let latest = match bytes {
                    Cow::Borrowed(_) => payload.clone(),
                    Cow::Owned(joined) => zenoh::bytes::ZBytes::from(joined),
                };
                if let Ok(mut inbox) = cb.inbox.lock() {
                    inbox.latest = Some(latest);
                    cb.arrived.notify_all();
                }
            })
            .wait()
            .map_err(|e| unavailable(&format!("zenoh key {key}"), e))?;
        Ok(Self {
            _subscriber: subscriber,
            shared,
            width,
            height,
            depth_units_per_m,
            last_timestamp_ns: None,
            gray: vec![0; (width * height) as usize],
            clock: StampClock::System,
        })
    }

    /// What the frames' `timestamp_ns` are measured on: capture times on a clock synchronised
    /// with ours (Unix time; the default), or on a clock of their own.
    pub fn set_stamp_clock(&mut self, clock: StampClock) {
        self.clock = clock;
    }

    fn take(&mut self, bytes: Option<zenoh::bytes::ZBytes>, frame: &mut Frame) -> bool {
        let Some(bytes) = bytes else { return false };
        let decoded = wire::decode_rgbd(
            &bytes.to_bytes(),
            self.width,
            self.height,
            self.depth_units_per_m,
            &mut self.gray,
            &mut frame.depth_m,
        );
        match decoded {
            Ok(h) if Some(h.timestamp_ns) != self.last_timestamp_ns => {
                self.last_timestamp_ns = Some(h.timestamp_ns);
                frame.gray.data.copy_from_slice(&self.gray);
                frame.timestamp_s = h.timestamp_ns as f64 * 1e-9;
                true
            }
            Ok(_) => false,
            Err(_) => {
                self.shared.malformed.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    fn poisoned() -> IoError {
        IoError::Unavailable { what: "zenoh camera".into(), reason: "subscriber state poisoned".into() }
    }
}

impl CameraSource for ZenohCamera {
    fn next_frame(&mut self, frame: &mut Frame) -> Result<bool, IoError> {
        let bytes = self.shared.inbox.lock().map_err(|_| Self::poisoned())?.latest.take();
        Ok(self.take(bytes, frame))
    }

    fn wait_frame(&mut self, frame: &mut Frame, timeout: Duration) -> Result<bool, IoError> {
        let deadline = Instant::now() + timeout;
        loop {
            let bytes = {
                let mut inbox = self.shared.inbox.lock().map_err(|_| Self::poisoned())?;
                while inbox.latest.is_none() {
                    let left = deadline.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        return Ok(false);
                    }
                    inbox = self.shared.arrived.wait_timeout(inbox, left).map_err(|_| Self::poisoned())?.0;
                }
                inbox.latest.take()
            };
            if self.take(bytes, frame) {
                return Ok(true);
            }
        }
    }

    fn dropped(&self) -> u64 {
        self.shared.malformed.load(Ordering::Relaxed)
    }

    fn stamp_clock(&self) -> StampClock {
        self.clock
    }
}

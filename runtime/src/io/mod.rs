//! The runtime's edges: where frames come from and where drive commands go, each behind one
//! trait so that the control loop is the same on the robot, in the embedded simulator and in
//! hardware-in-the-loop tests.
//!
//! - `source/`: camera sources, one module per kind (the embedded simulator, zenoh
//!   `RgbdFrame`s, a ROS 2 camera driver, a TUM folder), each owning its config section, its
//!   checks, what `--check-config` can know of it and its opening ([`source::SourceKind`]);
//!   `source/crop.rs` fits a wider camera to the policy's view.
//! - `sink/`: drive sinks, one module per kind (the simulator's robot, a log, zenoh Twist, CAN),
//!   the same way ([`sink::SinkKind`]), and the heartbeat.
//! - `zenoh_ros2.rs`: the rest of the ROS 2 node over zenoh (goals in; pose, odometry, tf and
//!   status out); `session.rs`: the zenoh session's settings (`[zenoh]`); `zenoh.rs`: opening
//!   the session that every zenoh source and sink shares.
//! - `ros2/`, `wire.rs`: the pure codecs (ROS 2 CDR messages, `RgbdFrame`), no I/O.

pub mod ros2;
pub mod session;
pub mod sink;
pub mod source;
pub mod wire;
#[cfg(feature = "zenoh")]
pub mod zenoh;
#[cfg(feature = "zenoh")]
pub mod zenoh_ros2;

use nalgebra::Isometry2;
pub use sink::SinkKind;
pub use sink::{DriveCommand, DriveSink, Heartbeat, Tee};
pub use source::{CameraSource, Frame, OpenedCamera, RejectCounts, SourceKind, StampClock};

#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("{what}: {reason}")]
    Unavailable { what: String, reason: String },
    #[error("{what}: the source has ended")]
    Ended { what: String },
    /// The config names an edge whose crate feature this binary was built without.
    #[error("{what} needs a runtime built with the `{feature}` feature")]
    NotBuilt { what: String, feature: &'static str },
}

/// A config section's problem: its key, relative to the section (`width`, `intrinsics.fx`), and
/// why. The config names the file and the section.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Invalid {
    pub key: String,
    pub reason: String,
}

impl Invalid {
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self { key: key.into(), reason: reason.into() }
    }
}

/// A positive, finite number, or the problem naming `key`.
pub fn positive(key: &str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Invalid::new(key, format!("must be a positive number, got {v}")))
    }
}

/// A zenoh key to publish or subscribe on without wildcards: non-empty `/`-separated chunks
/// free of zenoh's special characters (`*`, `$`, `#`, `?`).
pub fn check_key(key: &str) -> Result<(), String> {
    if key.is_empty() || key.split('/').any(|c| c.is_empty() || c.contains(['*', '$', '#', '?'])) {
        return Err(format!("\"{key}\" is not a zenoh key (non-empty chunks separated by /, no * $ # ?)"));
    }
    Ok(())
}

/// A ROS 2 topic name that is also a valid part of a zenoh key: non-empty chunks of letters,
/// digits and `_`, separated by `/` (ROS 2's own rule, which keeps zenoh's wildcards and
/// separators out). The one rule for topic names, used by the runtime's config and by `serve`'s.
pub fn check_topic(topic: &str) -> Result<(), String> {
    let t = topic.trim_start_matches('/');
    let chunk_ok = |c: &str| !c.is_empty() && c.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_');
    if t.is_empty() || !t.split('/').all(chunk_ok) || t.starts_with(|c: char| c.is_ascii_digit()) {
        return Err(format!("\"{topic}\" is not a ROS 2 topic name (letters, digits and _ in chunks separated by /)"));
    }
    Ok(())
}

/// The one zenoh session of the process, opened on first use and shared by every zenoh source
/// and sink (a session dropped early would take its subscribers with it).
pub struct Net {
    #[cfg_attr(not(feature = "zenoh"), allow(dead_code))]
    config: Option<session::ZenohConfig>,
    #[cfg(feature = "zenoh")]
    session: Option<::zenoh::Session>,
}

impl Net {
    /// `config`: the `[zenoh]` section, if the config has one.
    pub fn new(config: Option<session::ZenohConfig>) -> Self {
        Self {
            config,
            #[cfg(feature = "zenoh")]
            session: None,
        }
    }

    /// The session, opened now if it is not yet.
    #[cfg(feature = "zenoh")]
    pub fn session(&mut self) -> Result<&::zenoh::Session, IoError> {
        if self.session.is_none() {
            let cfg = self.config.as_ref().ok_or_else(|| IoError::Unavailable {
                what: "zenoh".into(),
                reason: "a zenoh camera, drive or [ros2] section needs a [zenoh] section".into(),
            })?;
            self.session = Some(zenoh::open_session(cfg)?);
        }
        self.session.as_ref().ok_or_else(|| IoError::Unavailable { what: "zenoh".into(), reason: "no session".into() })
    }
}

/// What opening an edge may need besides its own section: the shared zenoh session, the ROS 2
/// graph of `[ros2]`, the loop's period and pacing, the status key, and the signal flag that
/// ends a wait.
pub struct Edges<'a> {
    pub net: &'a mut Net,
    /// `[ros2]`'s graph (domain, distribution, namespace, key style), if there is one.
    pub graph: Option<ros2::Graph>,
    /// Where `drive.sink = "zenoh"` publishes: `[ros2]`'s graph in the drive's key style.
    pub drive_graph: Option<ros2::Graph>,
    /// `telemetry.status_key`: the JSON status beside the drive.
    pub status_key: Option<String>,
    pub period_s: f64,
    pub realtime: bool,
    pub shutdown: &'a std::sync::atomic::AtomicBool,
}

/// The true robot pose, where it is known (the simulator), for the run summary.
pub trait GroundTruth {
    /// `start_from_robot`: the true pose in the start-pose frame (the SLAM map's frame).
    fn pose(&self) -> Isometry2<f64>;
    fn collided(&self) -> bool;
    /// `world_from_start`: where the run started in the simulator's world (what the operator is
    /// told the goal is, in the world's coordinates).
    fn world_from_start(&self) -> Isometry2<f64>;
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

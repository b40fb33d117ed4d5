//! The runtime's configuration file (`configs/turtlebot.toml`, `configs/sim.toml`).
//!
//! Unknown keys, wrong types and out-of-range values are refused with the file, the key and
//! the reason. Relative paths in the file are resolved against the file's own folder, so a
//! config and the policy beside it move together.

use crate::control::governor::GovernorConfig;
use crate::io::session::{resolve, yes};
use crate::io::source::SectionContext;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A config section with one kind of edge per variant, tagged by `tag` (`source = "sim"`): the
/// enum of the kinds, and the kind's trait object for the section, so that loading, checking and
/// opening call the kind instead of matching on every kind. A new kind is one line here.
macro_rules! edge_kinds {
    (
        $(#[$meta:meta])* $name:ident, tag = $tag:literal, trait = $kind:path;
        $($(#[$vmeta:meta])* $variant:ident($config:ty),)+
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(tag = $tag, rename_all = "kebab-case")]
        pub enum $name {
            $($(#[$vmeta])* $variant($config),)+
        }

        impl $name {
            /// The section's kind: its checks and its opening.
            pub fn kind(&self) -> &dyn $kind {
                match self {
                    $(Self::$variant(c) => c,)+
                }
            }

            pub fn kind_mut(&mut self) -> &mut dyn $kind {
                match self {
                    $(Self::$variant(c) => c,)+
                }
            }
        }
    };
}

mod camera;
mod mission;
mod zenoh;

pub use camera::*;
pub use mission::*;
pub use zenoh::*;

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}:{line}:{column}: {key}: {message}")]
    Parse { file: String, line: usize, column: usize, key: String, message: String },
    #[error("{file}: {key}: {reason}")]
    Invalid { file: String, key: String, reason: String },
}

/// How periods are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Pacing {
    /// Wall-clock periods (a robot, or a sim watched in real time).
    Realtime,
    /// The embedded simulator advances one period per command, as fast as the CPU allows;
    /// results are reproducible bit for bit.
    Lockstep,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopConfig {
    /// Control period, seconds (the policy's training period is the right value).
    pub period_s: f64,
    pub pacing: Pacing,
    /// End the run after this long (robot time), seconds.
    pub max_duration_s: f64,
    /// Give up when tracking has been lost this long, seconds.
    pub lost_timeout_s: f64,
    /// With the embedded simulator: end the run at a collision (default true; soak runs keep
    /// going).
    #[serde(default = "yes")]
    pub end_on_collision: bool,
    /// Lock-step with a camera over the network (hardware-in-the-loop): how long a period waits
    /// for its frame, wall seconds, before it goes on without one (the first frame is waited for
    /// 10 s at least, within `exit_without_frames_s`: the run starts with it).
    #[serde(default = "default_frame_wait")]
    pub frame_wait_s: f64,
    /// When no frame has arrived for this long (wall time, seconds), end the run as
    /// `source-ended`. Absent: wait for frames for as long as the run lasts, commanding zero.
    #[serde(default)]
    pub exit_without_frames_s: Option<f64>,
    /// The network camera is `slamnav-sim serve` (hardware-in-the-loop), whose robot moves one
    /// period per command: the one network camera lock-step pacing may drive with. A real
    /// camera keeps capturing while lock-step waits, so the robot would drive on old frames.
    #[serde(default)]
    pub simulated_camera: bool,
}

fn default_frame_wait() -> f64 {
    1.0
}

/// The longest lock-step wait for a frame, seconds.
pub const MAX_FRAME_WAIT_S: f64 = 10.0;

/// The largest zenoh message a frame needs, bytes: a 4096 × 4096 frame (the largest camera
/// SLAM accepts) is 48 MiB of grey and depth; a bigger cap only lets a peer make the runtime
/// buffer more.
pub const MAX_MESSAGE_BYTES: u64 = 64 * 1024 * 1024;

/// A TurtleBot3's own speed limits (m/s, rad/s).
const TURTLEBOT_MAX_MPS: f64 = 0.26;
const TURTLEBOT_MAX_RADPS: f64 = 1.82;

/// Why configured goals are bounded like goals from the topic: beyond the training goals'
/// band the policy's target input is out of its range, and a mistyped goal would be driven.
const GOAL_BOUND_WHY: &str = "(the policy was trained on 1–5 m goals; goals from the topic are refused beyond it too)";

/// Slowest accepted control period, seconds: anything longer is not closed-loop control.
pub const MAX_PERIOD_S: f64 = 10.0;
/// Fastest accepted control period, seconds (200 Hz): tracking a frame takes 1–5 ms here, so a
/// shorter period would overrun on every frame.
pub const MIN_PERIOD_S: f64 = 0.005;
/// `frame_timeout_s` and `overrun_budget_s` may be at most this many control periods: the
/// stops they trigger are the governor's answer to a stalled camera or loop, and a bound of
/// seconds on a 0.1 s loop (the shipped configs use 1.5–5 periods) would let the robot drive
/// blind for that long.
pub const MAX_SAFETY_TIMEOUT_PERIODS: f64 = 10.0;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuntimeConfig {
    #[serde(rename = "loop")]
    pub control: LoopConfig,
    pub camera: CameraSourceConfig,
    pub drive: DriveSinkConfig,
    /// One goal; or `[mission]` for several, or goals from `ros2.goal_topic`.
    #[serde(default)]
    pub goal: Option<GoalConfig>,
    #[serde(default)]
    pub mission: Option<MissionConfig>,
    pub policy: PolicyConfig,
    pub limits: GovernorConfig,
    #[serde(default)]
    pub zenoh: Option<ZenohConfig>,
    #[serde(default)]
    pub telemetry: TelemetryConfig,
    #[serde(default)]
    pub ros2: Option<Ros2Config>,
}

impl RuntimeConfig {
    /// Reads, resolves relative paths against the file's folder, and validates.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io { file: file.clone(), source })?;
        let mut cfg: Self = parse_toml(&text, &file)?;
        let base = path.parent().unwrap_or(Path::new("."));
        cfg.policy.file = resolve(base, &cfg.policy.file);
        if let Some(z) = cfg.zenoh.as_mut() {
            z.resolve_paths(base);
        }
        cfg.camera.kind_mut().resolve_paths(base);
        cfg.validate(&file)?;
        Ok(cfg)
    }

    pub fn validate(&self, file: &str) -> Result<(), ConfigError> {
        let bad = |key: &str, reason: String| ConfigError::Invalid { file: file.into(), key: key.into(), reason };
        let positive = |key: &str, v: f64| crate::io::positive(key, v).map_err(|p| bad(&p.key, p.reason));
        let c = &self.control;
        positive("loop.period_s", c.period_s)?;
        if c.period_s > MAX_PERIOD_S {
            return Err(bad(
                "loop.period_s",
                format!("{} s is not a control period (at most {MAX_PERIOD_S} s)", c.period_s),
            ));
        }
        if c.period_s < MIN_PERIOD_S {
            return Err(bad(
                "loop.period_s",
                format!(
                    "{} s is faster than the loop can track a frame and decide (at least {MIN_PERIOD_S} s)",
                    c.period_s
                ),
            ));
        }
        positive("loop.max_duration_s", c.max_duration_s)?;
        positive("loop.lost_timeout_s", c.lost_timeout_s)?;
        positive("loop.frame_wait_s", c.frame_wait_s)?;
        if c.frame_wait_s > MAX_FRAME_WAIT_S {
            return Err(bad(
                "loop.frame_wait_s",
                format!(
                    "{} s: at most {MAX_FRAME_WAIT_S} s (the simulator answers within a period; a longer wait only delays noticing that it is gone)",
                    c.frame_wait_s
                ),
            ));
        }
        let (camera, drive) = (self.camera.kind(), self.drive.kind());
        if c.pacing == Pacing::Lockstep && !camera.simulated() && !c.simulated_camera {
            return Err(bad(
                "loop.pacing",
                "\"lockstep\" waits for each frame and drives on it however old it is: only for a simulated camera \
                 (camera.source = \"sim\", a TUM dataset, or loop.simulated_camera = true for `slamnav-sim serve`); \
                 a real camera needs \"realtime\""
                    .into(),
            ));
        }
        if let Some(t) = c.exit_without_frames_s {
            positive("loop.exit_without_frames_s", t)?;
        }
        let l = &self.limits;
        positive("limits.max_linear_mps", l.max_linear_mps)?;
        positive("limits.max_angular_radps", l.max_angular_radps)?;
        positive("limits.max_linear_accel_mps2", l.max_linear_accel_mps2)?;
        positive("limits.max_angular_accel_radps2", l.max_angular_accel_radps2)?;
        // A ramp steeper than the base's top speed within one period ramps nothing: the
        // governor would pass any jump the policy or a bug asks for.
        for (key, accel, top, unit) in [
            ("limits.max_linear_accel_mps2", l.max_linear_accel_mps2, TURTLEBOT_MAX_MPS, "m/s²"),
            ("limits.max_angular_accel_radps2", l.max_angular_accel_radps2, TURTLEBOT_MAX_RADPS, "rad/s²"),
        ] {
            let most = top / c.period_s;
            if accel > most + 1e-9 {
                return Err(bad(
                    key,
                    format!(
                        "{accel} {unit} reaches a TurtleBot's top speed in less than one control period \
                         (at most {most:.3} {unit} at loop.period_s = {}): no ramp at all",
                        c.period_s
                    ),
                ));
            }
        }
        positive("limits.frame_timeout_s", l.frame_timeout_s)?;
        positive("limits.overrun_budget_s", l.overrun_budget_s)?;
        // A timeout far beyond the period disables the stop it exists for; one below a period
        // would stop the robot every period.
        for (key, value) in
            [("limits.frame_timeout_s", l.frame_timeout_s), ("limits.overrun_budget_s", l.overrun_budget_s)]
        {
            let most = MAX_SAFETY_TIMEOUT_PERIODS * c.period_s;
            if value > most + 1e-12 || value < c.period_s - 1e-12 {
                return Err(bad(
                    key,
                    format!(
                        "{value} s must be between one and {MAX_SAFETY_TIMEOUT_PERIODS} control periods \
                         ({} – {most} s at loop.period_s = {})",
                        c.period_s, c.period_s
                    ),
                ));
            }
        }
        if !(l.min_linear_mps.is_finite() && l.min_linear_mps <= 0.0 && l.min_linear_mps > -l.max_linear_mps - 1e-12) {
            return Err(bad(
                "limits.min_linear_mps",
                format!("must be in [−max_linear_mps, 0], got {}", l.min_linear_mps),
            ));
        }
        if l.max_linear_mps > TURTLEBOT_MAX_MPS || l.max_angular_radps > TURTLEBOT_MAX_RADPS {
            return Err(bad(
                "limits",
                format!("above a TurtleBot3's own limits ({TURTLEBOT_MAX_MPS} m/s, {TURTLEBOT_MAX_RADPS} rad/s)"),
            ));
        }
        match (&self.goal, &self.mission) {
            (Some(_), Some(_)) => {
                return Err(bad("goal", "give either [goal] or [mission], not both".into()));
            }
            (Some(g), None) => {
                if !(g.x_m.is_finite() && g.y_m.is_finite()) {
                    return Err(bad("goal", "x_m and y_m must be finite".into()));
                }
                positive("goal.tolerance_m", g.tolerance_m)?;
                let max = default_max_goal_distance();
                let d = g.x_m.hypot(g.y_m);
                if d > max {
                    return Err(bad(
                        "goal",
                        format!("({}, {}) is {d:.2} m from the start, beyond {max} m {GOAL_BOUND_WHY}", g.x_m, g.y_m),
                    ));
                }
            }
            (None, Some(m)) => {
                positive("mission.tolerance_m", m.tolerance_m)?;
                positive("mission.max_goal_distance_m", m.max_goal_distance_m)?;
                // Each leg is driven from the goal before it (the first from the start), so each
                // leg meets the bound that goals from the topic meet from the robot.
                let mut from = (0.0_f64, 0.0_f64);
                for (i, g) in m.goals.iter().enumerate() {
                    let key = format!("mission.goals[{i}]");
                    if !(g.x_m.is_finite() && g.y_m.is_finite()) {
                        return Err(bad(&key, "x_m and y_m must be finite".into()));
                    }
                    let d = (g.x_m - from.0).hypot(g.y_m - from.1);
                    if d > m.max_goal_distance_m {
                        let leg = if i == 0 { "the start".to_string() } else { format!("mission.goals[{}]", i - 1) };
                        return Err(bad(
                            &key,
                            format!(
                                "({}, {}) is {d:.2} m from {leg}, beyond mission.max_goal_distance_m = {} {GOAL_BOUND_WHY}",
                                g.x_m, g.y_m, m.max_goal_distance_m
                            ),
                        ));
                    }
                    from = (g.x_m, g.y_m);
                }
                let listening = self.ros2.as_ref().is_some_and(|r| r.goal_topic.is_some());
                if m.goals.is_empty() && !listening {
                    return Err(bad("mission.goals", "no goals, and no ros2.goal_topic to receive them from".into()));
                }
            }
            (None, None) => {
                return Err(bad("goal", "no goal: give [goal], or [mission] with goals or ros2.goal_topic".into()));
            }
        }
        if self.telemetry.status_every_s < 0.0 || !self.telemetry.status_every_s.is_finite() {
            return Err(bad("telemetry.status_every_s", "must be ≥ 0".into()));
        }
        if let Some(k) = &self.telemetry.status_key {
            check_key(k).map_err(|r| bad("telemetry.status_key", r))?;
        }
        camera
            .validate(&SectionContext { period_s: c.period_s })
            .map_err(|p| bad(&format!("camera.{}", p.key), p.reason))?;
        drive.validate().map_err(|p| bad(&format!("drive.{}", p.key), p.reason))?;
        if camera.brings_its_drive() && !drive.comes_with_the_camera() {
            return Err(bad("drive.sink", "the embedded simulator drives its own robot: use sink = \"sim\"".into()));
        }
        if drive.comes_with_the_camera() && !camera.brings_its_drive() {
            return Err(bad("drive.sink", "\"sim\" needs camera.source = \"sim\"".into()));
        }
        if matches!(self.camera, CameraSourceConfig::Ros2(_)) && self.ros2.is_none() {
            return Err(bad("ros2", "camera.source = \"ros2\" needs a [ros2] section (key_style, domain_id)".into()));
        }
        if let Some(r) = &self.ros2 {
            if r.domain_id > MAX_ROS_DOMAIN_ID {
                return Err(bad("ros2.domain_id", format!("must be 0–{MAX_ROS_DOMAIN_ID}, got {}", r.domain_id)));
            }
            // One ROS graph: with rmw_zenoh keys on both, cmd_vel in another domain than the
            // camera, goals and pose would reach no base.
            crate::io::ros2::check_namespace(&r.namespace).map_err(|reason| bad("ros2.namespace", reason))?;
            if let DriveSinkConfig::Zenoh(ZenohDriveConfig {
                key_style: ZenohKeyStyle::RmwZenoh,
                domain_id: Some(domain_id),
                ..
            }) = &self.drive
                && r.key_style == crate::io::ros2::KeyStyle::RmwZenoh
                && *domain_id != r.domain_id
            {
                return Err(bad(
                    "drive.domain_id",
                    format!(
                        "is {domain_id} but ros2.domain_id is {}: the drive and the node must be in one ROS domain",
                        r.domain_id
                    ),
                ));
            }
            if r.tf == crate::io::ros2::tf::TfMode::MapToOdom && r.base_odom_topic.is_none() {
                return Err(bad(
                    "ros2.base_odom_topic",
                    "tf = \"map-to-odom\" needs the base's odometry topic (TurtleBots: \"odom\"); \
                     or tf = \"map-to-base\" where nothing else publishes a parent of the base frame"
                        .into(),
                ));
            }
            for (key, topic) in [
                ("ros2.base_odom_topic", &r.base_odom_topic),
                ("ros2.goal_topic", &r.goal_topic),
                ("ros2.odom_topic", &r.odom_topic),
                ("ros2.pose_topic", &r.pose_topic),
                ("ros2.status_topic", &r.status_topic),
            ] {
                if let Some(t) = topic {
                    check_topic(t).map_err(|reason| bad(key, reason))?;
                }
            }
            for (key, frame) in [
                ("ros2.map_frame", &r.map_frame),
                ("ros2.base_frame", &r.base_frame),
                ("ros2.odom_frame", &r.odom_frame),
            ] {
                if frame.is_empty() || frame.contains(char::is_whitespace) {
                    return Err(bad(key, format!("\"{frame}\" is not a frame name")));
                }
            }
        }
        let needs_zenoh = camera.uses_zenoh() || drive.uses_zenoh() || self.ros2.is_some();
        match (&self.zenoh, needs_zenoh) {
            (None, true) => {
                return Err(bad("zenoh", "a zenoh camera, drive or [ros2] section needs a [zenoh] section".into()));
            }
            (Some(z), _) if z.mode != "peer" && z.mode != "client" => {
                return Err(bad("zenoh.mode", format!("must be \"peer\" or \"client\", got \"{}\"", z.mode)));
            }
            (Some(z), _) if z.mode == "client" && z.connect.is_empty() => {
                return Err(bad("zenoh.connect", "client mode needs at least one endpoint".into()));
            }
            (Some(z), _) if z.tls.is_none() && z.listen.iter().chain(&z.connect).any(|e| e.starts_with("tls/")) => {
                return Err(bad("zenoh.tls", "tls/ endpoints need a [zenoh.tls] section (certificates)".into()));
            }
            (Some(z), _) if z.tls.is_some() && !z.listen.is_empty() => {
                return Err(bad(
                    "zenoh.listen",
                    format!(
                        "{} beside [zenoh.tls]: whatever connects to this session (a process without a certificate \
                         on a plain endpoint, even on loopback; an operator's certificate on a tls/ one) publishes \
                         through it, and the robot's access control sees the runtime's certificate on that link, so \
                         its cmd_vel would reach the robot; a runtime with TLS connects out only (connect = \
                         [\"tls/…\"]), and other tools connect to the robot's bridge",
                        z.listen.join(", ")
                    ),
                ));
            }
            (Some(z), _) if !z.allow_insecure_listen && z.listen.iter().any(|e| open_plain_endpoint(e)) => {
                return Err(bad(
                    "zenoh.listen",
                    format!(
                        "{}: a plain endpoint reachable from other computers lets anyone on the network connect and \
                         publish cmd_vel through this session; listen on 127.0.0.1, or use [zenoh.tls] and connect \
                         out, or set zenoh.allow_insecure_listen = true on a network you trust",
                        z.listen.join(", ")
                    ),
                ));
            }
            (Some(z), _) if z.max_message_bytes < MIN_MESSAGE_BYTES => {
                return Err(bad(
                    "zenoh.max_message_bytes",
                    format!("{} is below {MIN_MESSAGE_BYTES}, too small for a camera frame", z.max_message_bytes),
                ));
            }
            (Some(z), _) if z.max_message_bytes > MAX_MESSAGE_BYTES => {
                return Err(bad(
                    "zenoh.max_message_bytes",
                    format!(
                        "{} is above {MAX_MESSAGE_BYTES}, more than the largest camera frame needs",
                        z.max_message_bytes
                    ),
                ));
            }
            _ => {}
        }
        Ok(())
    }
}

/// Whether a zenoh endpoint is unencrypted and reachable from other computers.
fn open_plain_endpoint(endpoint: &str) -> bool {
    let Some(address) = endpoint.strip_prefix("tcp/").or_else(|| endpoint.strip_prefix("udp/")) else {
        return false;
    };
    let host = address.split(['#', '?']).next().unwrap_or_default();
    let host = host.rsplit_once(':').map_or(host, |(h, _)| h);
    !(host.starts_with("127.") || host == "localhost" || host == "[::1]")
}

pub use crate::io::{check_key, check_topic};

impl RuntimeConfig {
    /// The goals to drive and the arrival tolerance: `[goal]` as a mission of one.
    pub fn goals(&self) -> (Vec<nalgebra::Point2<f64>>, f64, f64) {
        match (&self.goal, &self.mission) {
            (Some(g), _) => (vec![nalgebra::Point2::new(g.x_m, g.y_m)], g.tolerance_m, default_max_goal_distance()),
            (None, Some(m)) => (
                m.goals.iter().map(|g| nalgebra::Point2::new(g.x_m, g.y_m)).collect(),
                m.tolerance_m,
                m.max_goal_distance_m,
            ),
            (None, None) => (Vec::new(), 0.0, default_max_goal_distance()),
        }
    }

    /// Where `drive.sink = "zenoh"` publishes: `[ros2]`'s graph (domain, distribution,
    /// namespace) in the drive's key style, `drive.domain_id` where given (load refuses one
    /// that disagrees with `ros2.domain_id`). `None` for other sinks.
    pub fn drive_graph(&self) -> Option<crate::io::ros2::Graph> {
        let DriveSinkConfig::Zenoh(z) = &self.drive else { return None };
        let node = self.ros2.as_ref().map(|r| r.graph()).unwrap_or_default();
        Some(crate::io::ros2::Graph { style: z.key_style, domain_id: z.domain_id.unwrap_or(node.domain_id), ..node })
    }
}

/// Deserialises TOML text, reporting the dotted key path and line/column of any error.
pub fn parse_toml<T: DeserializeOwned>(text: &str, file: &str) -> Result<T, ConfigError> {
    let error = |key: &str, e: &toml::de::Error| {
        let offset = e.span().map_or(0, |s| s.start).min(text.len());
        let before = &text[..offset];
        ConfigError::Parse {
            file: file.into(),
            line: before.matches('\n').count() + 1,
            column: before.rfind('\n').map_or(offset + 1, |i| offset - i),
            key: if key.is_empty() || key == "." { "(top level)".into() } else { key.into() },
            message: e.message().trim().into(),
        }
    };
    let de = toml::Deserializer::parse(text).map_err(|e| error("", &e))?;
    serde_path_to_error::deserialize(de).map_err(|e| error(&e.path().to_string(), e.inner()))
}

//! `slamnav-sim serve`: the simulator as a robot on the network. It publishes `RgbdFrame`s
//! on zenoh, takes the ROS 2 `Twist` the runtime sends (as a TurtleBot's bridge would),
//! integrates the robot, and judges the episode from ground truth and the runtime's status.
//!
//! Lock-step pacing advances one period per command, so a run reproduces bit for bit; real-time
//! pacing publishes on the wall clock and the robot keeps moving on its last command, stopping
//! by itself when commands stop arriving (as real bases do).

use super::faults::{FaultConfig, FaultPlan, FrameFate, malformed_message};
use crate::SimError;
use crate::episodes;
use nalgebra::{Isometry2, Point2, Vector2};
use serde::{Deserialize, Serialize};
use slamnav_runtime::config::ZenohConfig;
use slamnav_runtime::io::ros2::{self, KeyStyle};
use slamnav_runtime::io::wire::{self, Twist, TwistStamped};
use slamnav_world::{CameraConfig, RobotConfig, SimRobot, World};
use std::collections::VecDeque;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// How the sim advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ServePacing {
    /// One period per received command (reproducible).
    Lockstep,
    /// Wall-clock periods.
    Realtime,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Keys {
    #[serde(default = "default_camera_key")]
    pub camera: String,
    #[serde(default = "default_cmd_vel_key")]
    pub cmd_vel: String,
    #[serde(default = "default_status_key")]
    pub status: String,
    /// Ground truth, JSON per frame: what a motion-capture system would give on a real robot.
    #[serde(default = "default_truth_key")]
    pub truth: String,
}

fn default_camera_key() -> String {
    "slamnav/camera/rgbd".into()
}
fn default_cmd_vel_key() -> String {
    "cmd_vel".into()
}
fn default_truth_key() -> String {
    "slamnav/sim/truth".into()
}
fn default_status_key() -> String {
    "slamnav/status".into()
}

impl Default for Keys {
    fn default() -> Self {
        Self {
            camera: default_camera_key(),
            cmd_vel: default_cmd_vel_key(),
            status: default_status_key(),
            truth: default_truth_key(),
        }
    }
}

/// The robot side of the link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSide {
    /// The base stops when no command arrived for this long, seconds (TurtleBot3's OpenCR
    /// firmware has such a watchdog).
    pub drive_timeout_s: f64,
    /// The episode ends as `runtime-gone` when no command arrived for this long after the
    /// first, seconds (wall).
    pub runtime_gone_s: f64,
    /// How long to wait for the runtime's first command, seconds (wall).
    pub connect_timeout_s: f64,
    /// Arrival by ground truth, metres (paper: 0.7 m).
    pub arrive_true_m: f64,
}

impl Default for RobotSide {
    fn default() -> Self {
        Self { drive_timeout_s: 0.5, runtime_gone_s: 3.0, connect_timeout_s: 60.0, arrive_true_m: 0.7 }
    }
}

/// The camera as a ROS 2 driver publishes it (`[ros2]` in serve's config): mono8 colour,
/// 16UC1 depth registered to it, and CameraInfo, on rmw_zenoh or bridge keys; cmd_vel is read on
/// the same kind of key. Without it the camera goes out as slamnav's `RgbdFrame`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ros2Camera {
    #[serde(default)]
    pub key_style: slamnav_runtime::io::ros2::KeyStyle,
    #[serde(default)]
    pub domain_id: u32,
    #[serde(default = "default_color_topic")]
    pub color_topic: String,
    #[serde(default = "default_depth_topic")]
    pub depth_topic: String,
    #[serde(default = "default_info_topic")]
    pub info_topic: String,
}

fn default_color_topic() -> String {
    "camera/color/image_raw".into()
}
fn default_depth_topic() -> String {
    "camera/depth/image_raw".into()
}
fn default_info_topic() -> String {
    "camera/color/camera_info".into()
}

/// `serve`'s config file (configs/hil-sim.toml).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServeConfig {
    /// A shipped world name or a world file.
    pub world: String,
    /// Episode of the world's committed evaluation set (start and goal).
    #[serde(default)]
    pub episode: usize,
    pub width: u32,
    pub height: u32,
    pub period_s: f64,
    pub pacing: ServePacing,
    /// End the episode as a timeout after this long (sim time), seconds.
    pub max_duration_s: f64,
    #[serde(default)]
    pub noise_seed: u64,
    #[serde(default)]
    pub keys: Keys,
    pub zenoh: ZenohConfig,
    #[serde(default)]
    pub robot: RobotSide,
    #[serde(default)]
    pub faults: FaultConfig,
    #[serde(default)]
    pub ros2: Option<Ros2Camera>,
}

impl ServeConfig {
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io { path: file.clone(), source })?;
        let mut cfg: Self =
            slamnav_runtime::config::parse_toml(&text, &file).map_err(|e| SimError::Invalid(e.to_string()))?;
        // Certificates and the zenoh config file, relative to this file as in the runtime's.
        cfg.zenoh.resolve_paths(path.parent().unwrap_or(Path::new(".")));
        cfg.validate(&file)?;
        Ok(cfg)
    }

    pub fn validate(&self, file: &str) -> Result<(), SimError> {
        let bad = |k: &str, r: String| SimError::Invalid(format!("{file}: {k}: {r}"));
        for (k, v) in [
            ("period_s", self.period_s),
            ("max_duration_s", self.max_duration_s),
            ("robot.drive_timeout_s", self.robot.drive_timeout_s),
            ("robot.runtime_gone_s", self.robot.runtime_gone_s),
            ("robot.connect_timeout_s", self.robot.connect_timeout_s),
            ("robot.arrive_true_m", self.robot.arrive_true_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(k, format!("must be a positive number, got {v}")));
            }
        }
        if !(16..=4096).contains(&self.width) || !(16..=4096).contains(&self.height) {
            return Err(bad("width", format!("{}×{} is not a camera size (16–4096)", self.width, self.height)));
        }
        if let Some(r) = &self.ros2 {
            if r.domain_id > slamnav_runtime::config::MAX_ROS_DOMAIN_ID {
                return Err(bad("ros2.domain_id", format!("must be 0–232, got {}", r.domain_id)));
            }
            for (k, t) in [
                ("ros2.color_topic", &r.color_topic),
                ("ros2.depth_topic", &r.depth_topic),
                ("ros2.info_topic", &r.info_topic),
            ] {
                slamnav_runtime::config::check_topic(t).map_err(|reason| bad(k, reason))?;
            }
        }
        self.faults.validate(file).map_err(SimError::Invalid)
    }
}

/// How the episode ended, as the sim judges it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ServeOutcome {
    /// The runtime stopped at its goal and ground truth is within `arrive_true_m`.
    Success,
    /// The runtime stopped for its goal, but ground truth is not there (SLAM drifted).
    FalseArrival,
    Collision,
    Timeout,
    /// Commands stopped arriving (the runtime exited or died).
    RuntimeGone,
    /// SIGINT/SIGTERM to `serve`.
    Interrupted,
}

/// Median and 99th percentile, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Latency {
    pub samples: usize,
    pub median_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

fn latency(mut v: Vec<f64>) -> Option<Latency> {
    if v.is_empty() {
        return None;
    }
    let p = slamnav_runtime::control::runner::percentiles(&mut v);
    Some(Latency { samples: v.len(), median_ms: p.median_ms, p99_ms: p.p99_ms, max_ms: p.max_ms })
}

/// How the runtime answered a fault window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultResponse {
    pub fault: String,
    pub start_s: f64,
    pub end_s: f64,
    /// From the window's start to the first zero command, seconds (None: no zero came).
    pub first_zero_after_s: Option<f64>,
    /// Non-zero commands received inside the window after that first zero.
    pub moving_commands_after_stop: u64,
    /// From the window's end to the first non-zero command, seconds.
    pub moving_again_after_s: Option<f64>,
}

/// A received command: sim time at receipt and the velocities.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CommandRecord {
    pub t_s: f64,
    pub linear_mps: f64,
    pub angular_radps: f64,
}

impl CommandRecord {
    fn moving(&self) -> bool {
        self.linear_mps.abs() > MOVING_EPS || self.angular_radps.abs() > MOVING_EPS
    }
}

/// A command below this in both components is a stop (the governor's stops are exact zeros).
const MOVING_EPS: f64 = 1e-9;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServeReport {
    pub outcome: ServeOutcome,
    pub world: String,
    pub episode: usize,
    pub pacing: ServePacing,
    pub periods: u64,
    pub sim_time_s: f64,
    pub wall_s: f64,
    pub frames_published: u64,
    pub frames_dropped: u64,
    pub frames_stalled: u64,
    pub malformed_sent: u64,
    pub publisher_restarts: u64,
    pub commands_received: u64,
    pub malformed_commands: u64,
    /// Periods the base stopped itself for want of commands.
    pub drive_timeout_periods: u64,
    pub last_command: Option<CommandRecord>,
    pub path_length_m: f64,
    pub final_goal_distance_true_m: f64,
    /// SLAM's pose (runtime status) against ground truth at the same frame, at the end, metres.
    pub final_loc_error_m: Option<f64>,
    pub mean_loc_error_m: Option<f64>,
    /// The runtime's last reported stop reason.
    pub runtime_stop: Option<String>,
    pub status_messages: u64,
    /// Frame published → its command received (lock-step, where the pairing is exact).
    pub frame_to_command: Option<Latency>,
    pub faults: Vec<FaultResponse>,
    /// FNV-1a of the received commands' bytes in order, up to the last one that moves the robot:
    /// equal digests, equal runs. The zeros that close a run are left out because their number
    /// depends on timing: the runtime's last command and its goal-reached status travel on two
    /// keys, and the episode ends on whichever the sim reads first.
    pub command_digest: String,
}

/// The start pose (world) and goal (start-pose frame) of the configured episode.
pub fn episode_of(world: &World, index: usize) -> Result<([f64; 3], [f64; 2]), SimError> {
    let set = episodes::resolve(world, None, episodes::Split::Evaluation)?;
    let e = set.episodes.get(index).ok_or_else(|| {
        SimError::Invalid(format!("episode {index}: the set of '{}' has {} episodes", world.name, set.episodes.len()))
    })?;
    let world_from_start = Isometry2::new(Vector2::new(e.start[0], e.start[1]), e.start[2]);
    let goal = world_from_start.inverse() * Point2::new(e.goal[0], e.goal[1]);
    Ok((e.start, [goal.x, goal.y]))
}

/// The runtime's `[camera]` section for this sim camera (printed by `serve` so that a HIL
/// config can be written without guessing).
pub fn runtime_camera_toml(cfg: &ServeConfig, world: &World) -> String {
    let k = CameraConfig::xtion(cfg.width, cfg.height);
    let robot = RobotConfig::default();
    if let Some(r) = &cfg.ros2 {
        // The intrinsics travel in CameraInfo; the runtime needs the topics and the mount.
        return format!(
            "[camera]\nsource = \"ros2\"\ncolor_topic = \"{}\"\ndepth_topic = \"{}\"\ninfo_topic = \"{}\"\nbaseline_m = {}\n\n[camera.mount]\nheight_m = {}\nforward_m = {}\n\n[ros2]\nkey_style = \"{}\"\ndomain_id = {}\n",
            r.color_topic,
            r.depth_topic,
            r.info_topic,
            k.depth.baseline_m,
            world.camera_height_m,
            robot.camera_forward_m,
            match r.key_style {
                KeyStyle::Bridge => "bridge",
                KeyStyle::RmwZenoh => "rmw-zenoh",
            },
            r.domain_id
        );
    }
    format!(
        "[camera]\nsource = \"zenoh\"\nkey = \"{}\"\n\n[camera.intrinsics]\nwidth = {}\nheight = {}\nfx = {}\nfy = {}\ncx = {}\ncy = {}\ndepth_units_per_m = 1000.0\nbaseline_m = {}\n\n[camera.mount]\nheight_m = {}\nforward_m = {}\n",
        cfg.keys.camera,
        k.intrinsics.width,
        k.intrinsics.height,
        k.intrinsics.fx,
        k.intrinsics.fy,
        k.intrinsics.cx,
        k.intrinsics.cy,
        k.depth.baseline_m,
        world.camera_height_m,
        robot.camera_forward_m
    )
}

enum Inbound {
    Command(Instant, Twist),
    Malformed,
}

struct Status {
    frame_timestamp_s: Option<f64>,
    pose: Option<[f64; 3]>,
    stop: Option<String>,
}

/// What the judge needs of the runtime's status message (read as its one type).
fn parse_status(bytes: &[u8]) -> Option<Status> {
    let m = slamnav_runtime::io::Heartbeat::from_json(bytes)?;
    Some(Status { frame_timestamp_s: m.frame_timestamp_s, pose: m.pose, stop: m.stop.map(|r| r.as_str().to_string()) })
}

fn unix_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

fn decode_twist(bytes: &[u8]) -> Option<Twist> {
    wire::from_cdr::<Twist>(bytes)
        .ok()
        .filter(|_| bytes.len() == 52)
        .or_else(|| wire::from_cdr::<TwistStamped>(bytes).ok().map(|m| m.twist))
        .filter(|t| t.linear.x.is_finite() && t.angular.z.is_finite())
}

fn zerr(what: &str, e: impl std::fmt::Display) -> SimError {
    SimError::Invalid(format!("zenoh {what}: {e}"))
}

/// The network side: session, frame publisher, and the two subscriptions.
struct Link {
    session: zenoh::Session,
    /// One publisher per camera channel (the RgbdFrame; or colour, depth and CameraInfo).
    camera: Option<Vec<zenoh::pubsub::Publisher<'static>>>,
    camera_keys: Vec<String>,
    truth: zenoh::pubsub::Publisher<'static>,
    _commands: zenoh::pubsub::Subscriber<()>,
    _status: zenoh::pubsub::Subscriber<()>,
}

impl Link {
    fn open(
        cfg: &ServeConfig,
        inbound: std::sync::mpsc::Sender<Inbound>,
        status: std::sync::mpsc::Sender<Status>,
    ) -> Result<Self, SimError> {
        let session = slamnav_runtime::io::zenoh::open_session(&cfg.zenoh).map_err(|e| zerr("session", e))?;
        let cmd_vel_key = match &cfg.ros2 {
            // Twist or TwistStamped, any type hash.
            Some(r) if r.key_style == KeyStyle::RmwZenoh => {
                format!("{}/{}/*/*", r.domain_id, cfg.keys.cmd_vel.trim_matches('/'))
            }
            _ => cfg.keys.cmd_vel.clone(),
        };
        let commands = session
            .declare_subscriber(cmd_vel_key)
            .callback(move |sample| {
                let at = Instant::now();
                let msg = match decode_twist(&sample.payload().to_bytes()) {
                    Some(t) => Inbound::Command(at, t),
                    None => Inbound::Malformed,
                };
                let _ = inbound.send(msg);
            })
            .wait()
            .map_err(|e| zerr(&cfg.keys.cmd_vel, e))?;
        let status_sub = session
            .declare_subscriber(cfg.keys.status.clone())
            .callback(move |sample| {
                if let Some(s) = parse_status(&sample.payload().to_bytes()) {
                    let _ = status.send(s);
                }
            })
            .wait()
            .map_err(|e| zerr(&cfg.keys.status, e))?;
        let truth = session.declare_publisher(cfg.keys.truth.clone()).wait().map_err(|e| zerr(&cfg.keys.truth, e))?;
        let camera_keys = match &cfg.ros2 {
            None => vec![cfg.keys.camera.clone()],
            Some(r) => {
                let key = |topic: &str, ty| ros2::publish_key(r.key_style, r.domain_id, topic, ty);
                vec![
                    key(&r.color_topic, ros2::IMAGE),
                    key(&r.depth_topic, ros2::IMAGE),
                    key(&r.info_topic, ros2::CAMERA_INFO),
                ]
            }
        };
        let mut link = Self { session, camera: None, camera_keys, truth, _commands: commands, _status: status_sub };
        link.up()?;
        Ok(link)
    }

    fn up(&mut self) -> Result<(), SimError> {
        // Blocking congestion control: on loopback nothing should be lost to the transport, so
        // that every drop in a run is an injected one and counts are exact.
        let mut publishers = Vec::new();
        for key in &self.camera_keys {
            let p = self
                .session
                .declare_publisher(key.clone())
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .wait()
                .map_err(|e| zerr(key, e))?;
            publishers.push(p);
        }
        self.camera = Some(publishers);
        Ok(())
    }

    fn down(&mut self) -> Result<(), SimError> {
        for (p, key) in self.camera.take().unwrap_or_default().into_iter().zip(&self.camera_keys) {
            p.undeclare().wait().map_err(|e| zerr(key, e))?;
        }
        Ok(())
    }

    /// Ground truth of the frame taken at `timestamp_s`: in the start-pose frame (the runtime's
    /// map frame) and in the world.
    fn put_truth(&self, timestamp_s: f64, robot: &Robot) -> Result<(), SimError> {
        let (s, w) = (robot.true_in_start(), robot.sim.world_from_robot());
        let msg = serde_json::json!({
            "timestamp_s": timestamp_s,
            "pose": [s.translation.x, s.translation.y, s.rotation.angle()],
            "world_pose": [w.translation.x, w.translation.y, w.rotation.angle()],
            "goal_distance_m": robot.goal_distance(),
        });
        self.truth.put(msg.to_string()).wait().map_err(|e| zerr("truth", e))
    }

    /// Publishes one frame's messages, each on its channel.
    fn put(&self, frame: Outgoing) -> Result<(), SimError> {
        for (channel, bytes) in frame {
            self.put_on(channel, bytes)?;
        }
        Ok(())
    }

    fn put_on(&self, channel: usize, bytes: Vec<u8>) -> Result<(), SimError> {
        match self.camera.as_ref().and_then(|c| c.get(channel)) {
            Some(p) => p.put(bytes).wait().map_err(|e| zerr(&self.camera_keys[channel], e)),
            None => Ok(()),
        }
    }
}

/// The simulated robot, its camera and the bookkeeping of one episode.
struct Robot {
    /// The world, the camera and the base, as training simulates them.
    sim: SimRobot,
    goal_world: Point2<f64>,
    /// Ground truth in the start frame by frame timestamp (ns), the most recent frames.
    truth: VecDeque<(u64, Isometry2<f64>)>,
    path_m: f64,
}

/// One frame's messages, each with the camera channel it goes out on.
type Outgoing = Vec<(usize, Vec<u8>)>;
/// The RgbdFrame, or the colour image: where malformed messages are injected too.
const CHANNEL_FRAME: usize = 0;
const CHANNEL_DEPTH: usize = 1;
const CHANNEL_INFO: usize = 2;

/// Frames whose ground truth is kept for matching against the runtime's status.
const TRUTH_HISTORY: usize = 512;

impl Robot {
    fn true_in_start(&self) -> Isometry2<f64> {
        self.sim.start_from_robot()
    }

    /// Renders the current pose and encodes it with `timestamp_ns`: one `RgbdFrame`, or (with
    /// `ros2`, the camera's calibration) CameraInfo, colour and depth images.
    fn frame(
        &mut self,
        timestamp_ns: u64,
        width: u32,
        height: u32,
        ros2: Option<&slamnav_runtime::slam::PinholeCamera>,
        frozen: bool,
    ) -> Result<Outgoing, SimError> {
        // A frozen camera sends the image it last took (its noise included) again.
        if !(frozen && self.sim.frames_taken() > 0) {
            self.sim.render();
        }
        let image = self.sim.image();
        let pose = self.true_in_start();
        self.truth.push_back((timestamp_ns, pose));
        if self.truth.len() > TRUTH_HISTORY {
            self.truth.pop_front();
        }
        let Some(camera) = ros2 else {
            let frame =
                wire::encode_rgbd(&wire::rgbd_header(timestamp_ns, width, height, 0), &image.gray, &image.depth_mm)
                    .map_err(|e| SimError::Invalid(e.to_string()))?;
            return Ok(vec![(CHANNEL_FRAME, frame)]);
        };
        let stamp = ros2::time_of(timestamp_ns as f64 * 1e-9);
        let depth: Vec<u8> = image.depth_mm.iter().flat_map(|d| d.to_le_bytes()).collect();
        let message = |encoding, bpp: u32, data| {
            ros2::encode_image(&ros2::ImageView {
                stamp,
                height,
                width,
                encoding,
                is_bigendian: false,
                step: width * bpp,
                data,
            })
        };
        let info = wire::to_cdr(&ros2::camera_info_of(stamp, camera)).map_err(|e| SimError::Invalid(e.to_string()))?;
        Ok(vec![
            (CHANNEL_INFO, info),
            (CHANNEL_FRAME, message("mono8", 1, &image.gray)),
            (CHANNEL_DEPTH, message("16UC1", 2, &depth)),
        ])
    }

    /// Moves one period; true on collision.
    fn step(&mut self, v: f64, w: f64, dt: f64) -> bool {
        let before = self.sim.world_from_robot().translation.vector;
        let out = self.sim.step(v, w, dt);
        self.path_m += (self.sim.world_from_robot().translation.vector - before).norm();
        out.collided
    }

    fn goal_distance(&self) -> f64 {
        (self.goal_world.coords - self.sim.world_from_robot().translation.vector).norm()
    }

    fn loc_error(&self, s: &Status) -> Option<f64> {
        let (pose, t) = (s.pose?, s.frame_timestamp_s?);
        let ns = (t * 1e9).round() as u64;
        let (_, truth) = self.truth.iter().find(|(k, _)| k.abs_diff(ns) < 1000)?;
        Some((Vector2::new(pose[0], pose[1]) - truth.translation.vector).norm())
    }
}

struct Tally {
    commands: Vec<CommandRecord>,
    malformed_commands: u64,
    latencies: Vec<f64>,
    loc_errors: Vec<f64>,
    last_loc_error: Option<f64>,
    runtime_stop: Option<String>,
    status_messages: u64,
}

impl Tally {
    fn command(&mut self, t_s: f64, tw: &Twist) -> CommandRecord {
        let r = CommandRecord { t_s, linear_mps: tw.linear.x, angular_radps: tw.angular.z };
        self.commands.push(r);
        r
    }
}

/// See [`ServeReport::command_digest`].
fn command_digest(commands: &[CommandRecord]) -> u64 {
    const OFFSET_BASIS: u64 = 0xCBF2_9CE4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01B3;
    let moving = commands.iter().rposition(|c| c.linear_mps != 0.0 || c.angular_radps != 0.0).map_or(0, |i| i + 1);
    commands[..moving]
        .iter()
        .flat_map(|c| c.linear_mps.to_le_bytes().into_iter().chain(c.angular_radps.to_le_bytes()))
        .fold(OFFSET_BASIS, |h, b| (h ^ u64::from(b)).wrapping_mul(PRIME))
}

/// Runs one episode. `shutdown` ends it as `Interrupted`. Status lines go to stderr.
pub fn serve(cfg: &ServeConfig, shutdown: &AtomicBool) -> Result<ServeReport, SimError> {
    let world = slamnav_world::load_world(&cfg.world)?;
    let (start, goal) = episode_of(&world, cfg.episode)?;
    let world_from_start = Isometry2::new(Vector2::new(start[0], start[1]), start[2]);
    let goal_world = world_from_start * Point2::new(goal[0], goal[1]);
    eprintln!(
        "serve: '{}' episode {}: start ({:.3}, {:.3}, {:.3}), goal in the start frame ({:.3}, {:.3}); {:?}, {} s periods",
        world.name, cfg.episode, start[0], start[1], start[2], goal[0], goal[1], cfg.pacing, cfg.period_s
    );
    eprintln!("serve: the runtime's camera for this sim:\n{}", runtime_camera_toml(cfg, &world));
    // The noise seed picks the noise stream, as an episode's seed does in training.
    let camera = CameraConfig::xtion(cfg.width, cfg.height);
    let mut robot = Robot {
        sim: SimRobot::new(world, camera, RobotConfig::default(), world_from_start, cfg.noise_seed),
        goal_world,
        truth: VecDeque::new(),
        path_m: 0.0,
    };
    let (tx, commands) = channel();
    let (stx, statuses) = channel();
    let mut link = Link::open(cfg, tx, stx)?;
    let mut tally = Tally {
        commands: Vec::new(),
        malformed_commands: 0,
        latencies: Vec::new(),
        loc_errors: Vec::new(),
        last_loc_error: None,
        runtime_stop: None,
        status_messages: 0,
    };
    let mut plan = FaultPlan::new(cfg.faults.clone(), cfg.period_s);
    let ros2_camera = cfg.ros2.as_ref().map(|_| slamnav_runtime::io::sim::pinhole_of(robot.sim.camera()));
    let run = Episode { cfg, shutdown, commands: &commands, statuses: &statuses, started: Instant::now(), ros2_camera };
    let mut counts = Counts::default();
    let outcome = match cfg.pacing {
        ServePacing::Lockstep => run.lockstep(&mut robot, &mut link, &mut plan, &mut tally, &mut counts)?,
        ServePacing::Realtime => run.realtime(&mut robot, &mut link, &mut plan, &mut tally, &mut counts)?,
    };
    let sim_time_s = counts.periods as f64 * cfg.period_s;
    let faults = fault_responses(cfg, &tally.commands);
    let mean_loc =
        (!tally.loc_errors.is_empty()).then(|| tally.loc_errors.iter().sum::<f64>() / tally.loc_errors.len() as f64);
    Ok(ServeReport {
        outcome,
        world: robot.sim.world().name.clone(),
        episode: cfg.episode,
        pacing: cfg.pacing,
        periods: counts.periods,
        sim_time_s,
        wall_s: run.started.elapsed().as_secs_f64(),
        frames_published: counts.published,
        frames_dropped: counts.dropped,
        frames_stalled: counts.stalled,
        malformed_sent: counts.malformed,
        publisher_restarts: counts.restarts,
        commands_received: tally.commands.len() as u64,
        malformed_commands: tally.malformed_commands,
        drive_timeout_periods: counts.drive_timeouts,
        last_command: tally.commands.last().copied(),
        path_length_m: robot.path_m,
        final_goal_distance_true_m: robot.goal_distance(),
        final_loc_error_m: tally.last_loc_error,
        mean_loc_error_m: mean_loc,
        runtime_stop: tally.runtime_stop.clone(),
        status_messages: tally.status_messages,
        frame_to_command: latency(std::mem::take(&mut tally.latencies)),
        faults,
        command_digest: format!("{:016x}", command_digest(&tally.commands)),
    })
}

#[derive(Default)]
struct Counts {
    periods: u64,
    published: u64,
    dropped: u64,
    stalled: u64,
    malformed: u64,
    restarts: u64,
    drive_timeouts: u64,
}

struct Episode<'a> {
    cfg: &'a ServeConfig,
    shutdown: &'a AtomicBool,
    commands: &'a Receiver<Inbound>,
    statuses: &'a Receiver<Status>,
    started: Instant,
    /// The camera's calibration, when it goes out as ROS 2 messages.
    ros2_camera: Option<slamnav_runtime::slam::PinholeCamera>,
}

/// Where the loop's checks end the episode.
enum Verdict {
    Continue,
    End(ServeOutcome),
}

impl Episode<'_> {
    /// Reads the runtime's status messages; a goal-reached stop ends the episode.
    fn statuses(&self, robot: &Robot, tally: &mut Tally) -> Verdict {
        let mut verdict = Verdict::Continue;
        while let Ok(s) = self.statuses.try_recv() {
            tally.status_messages += 1;
            if let Some(e) = robot.loc_error(&s) {
                tally.loc_errors.push(e);
                tally.last_loc_error = Some(e);
            }
            if s.stop.as_deref() == Some("goal-reached") {
                let arrived = robot.goal_distance() < self.cfg.robot.arrive_true_m;
                verdict = Verdict::End(if arrived { ServeOutcome::Success } else { ServeOutcome::FalseArrival });
            }
            tally.runtime_stop = s.stop;
        }
        verdict
    }

    /// Publishes this period's frame (or what the faults put in its place). Returns whether
    /// the frame itself went out.
    fn publish(
        &self,
        link: &mut Link,
        plan: &mut FaultPlan,
        counts: &mut Counts,
        frame: Outgoing,
        time_s: f64,
        pending: &mut VecDeque<(Instant, Outgoing)>,
    ) -> Result<bool, SimError> {
        let fate = plan.fate(counts.periods, time_s);
        if fate == FrameFate::Down {
            if link.camera.is_some() {
                link.down()?;
                counts.restarts += 1;
                eprintln!("serve: t={time_s:.1}s camera publisher down (fault)");
            }
            return Ok(false);
        }
        if link.camera.is_none() {
            link.up()?;
            eprintln!("serve: t={time_s:.1}s camera publisher back");
        }
        match fate {
            FrameFate::Publish { delay_s } if delay_s > 0.0 => {
                pending.push_back((Instant::now() + Duration::from_secs_f64(delay_s), frame));
                counts.published += 1;
                Ok(true)
            }
            FrameFate::Publish { .. } => {
                link.put(frame)?;
                counts.published += 1;
                Ok(true)
            }
            FrameFate::Dropped => {
                counts.dropped += 1;
                Ok(false)
            }
            FrameFate::Stalled | FrameFate::Down => {
                counts.stalled += 1;
                Ok(false)
            }
            FrameFate::Malformed(n) => {
                let c = plan.config();
                let image = frame.iter().find(|(ch, _)| *ch == CHANNEL_FRAME).map_or(&[][..], |(_, b)| b);
                for i in 0..n {
                    let m = malformed_message(c.malformed_kind, counts.malformed as u32 + i, image, c.seed);
                    link.put_on(CHANNEL_FRAME, m)?;
                }
                counts.malformed += u64::from(n);
                Ok(false)
            }
        }
    }

    fn lockstep(
        &self,
        robot: &mut Robot,
        link: &mut Link,
        plan: &mut FaultPlan,
        tally: &mut Tally,
        counts: &mut Counts,
    ) -> Result<ServeOutcome, SimError> {
        let period = self.cfg.period_s;
        let mut unused = VecDeque::new();
        loop {
            let time_s = counts.periods as f64 * period;
            if time_s >= self.cfg.max_duration_s {
                return Ok(ServeOutcome::Timeout);
            }
            let timestamp_ns = counts.periods * (period * 1e9).round() as u64;
            let frozen = plan.config().frozen(time_s);
            let frame =
                robot.frame(timestamp_ns, self.cfg.width, self.cfg.height, self.ros2_camera.as_ref(), frozen)?;
            link.put_truth(timestamp_ns as f64 * 1e-9, robot)?;
            // Lock-step frames go out at once; a delay would only slow the run down.
            let first = tally.commands.is_empty();
            // Kept only until the runtime answers, to offer the first frame again.
            let resend = first.then(|| frame.clone());
            let published = self.publish(link, plan, counts, frame, time_s, &mut unused)?;
            let mut sent_at = Instant::now();
            // Wait for this period's command, reading status messages meanwhile.
            let waited = Instant::now();
            let command = loop {
                if self.shutdown.load(Ordering::SeqCst) {
                    return Ok(ServeOutcome::Interrupted);
                }
                if let Verdict::End(o) = self.statuses(robot, tally) {
                    return Ok(o);
                }
                match self.commands.recv_timeout(POLL) {
                    Ok(Inbound::Command(at, tw)) => break (at, tw),
                    Ok(Inbound::Malformed) => tally.malformed_commands += 1,
                    Err(RecvTimeoutError::Disconnected) => return Ok(ServeOutcome::RuntimeGone),
                    Err(RecvTimeoutError::Timeout) => {}
                }
                let waiting = waited.elapsed().as_secs_f64();
                if first {
                    // Until the runtime is there, offer the first frame again now and then
                    // (it skips a frame it has already seen).
                    if waiting > self.cfg.robot.connect_timeout_s {
                        return Err(SimError::Invalid(format!(
                            "no command on '{}' within {} s: is the runtime running and connected?",
                            self.cfg.keys.cmd_vel, self.cfg.robot.connect_timeout_s
                        )));
                    }
                    if let Some(f) = resend.as_ref().filter(|_| published && sent_at.elapsed() > RESEND_FIRST_FRAME) {
                        link.put(f.clone())?;
                        sent_at = Instant::now();
                    }
                } else if waiting > self.cfg.robot.runtime_gone_s {
                    return Ok(ServeOutcome::RuntimeGone);
                }
            };
            let (at, tw) = command;
            if published {
                tally.latencies.push(at.saturating_duration_since(sent_at).as_secs_f64() * 1e3);
            }
            let rec = tally.command(time_s + period, &tw);
            counts.periods += 1;
            if robot.step(rec.linear_mps, rec.angular_radps, period) {
                return Ok(ServeOutcome::Collision);
            }
            if counts.periods.is_multiple_of(STATUS_EVERY_PERIODS) {
                self.print_status(robot, counts, tally);
            }
        }
    }

    fn realtime(
        &self,
        robot: &mut Robot,
        link: &mut Link,
        plan: &mut FaultPlan,
        tally: &mut Tally,
        counts: &mut Counts,
    ) -> Result<ServeOutcome, SimError> {
        let period = Duration::from_secs_f64(self.cfg.period_s);
        let mut pending: VecDeque<(Instant, Outgoing)> = VecDeque::new();
        let mut current = (0.0, 0.0);
        let mut last_command_at: Option<Instant> = None;
        let mut next_tick = Instant::now();
        let connect_deadline = Instant::now() + Duration::from_secs_f64(self.cfg.robot.connect_timeout_s);
        loop {
            // One period: the camera takes a frame of the current pose.
            let time_s = counts.periods as f64 * self.cfg.period_s;
            if time_s >= self.cfg.max_duration_s {
                return Ok(ServeOutcome::Timeout);
            }
            // Stamped at capture on the system clock, as a camera driver stamps its images: the
            // runtime ages frames from this, so a delayed link stops the robot.
            let timestamp_ns = unix_now_ns();
            let frozen = plan.config().frozen(time_s);
            let frame =
                robot.frame(timestamp_ns, self.cfg.width, self.cfg.height, self.ros2_camera.as_ref(), frozen)?;
            link.put_truth(timestamp_ns as f64 * 1e-9, robot)?;
            self.publish(link, plan, counts, frame, time_s, &mut pending)?;
            next_tick += period;
            // Until the next tick: publish delayed frames when due, take commands and status.
            loop {
                if self.shutdown.load(Ordering::SeqCst) {
                    return Ok(ServeOutcome::Interrupted);
                }
                while pending.front().is_some_and(|(due, _)| *due <= Instant::now()) {
                    if let Some((_, f)) = pending.pop_front() {
                        link.put(f)?;
                    }
                }
                loop {
                    match self.commands.try_recv() {
                        Ok(Inbound::Command(at, tw)) => {
                            let t = at.saturating_duration_since(self.started).as_secs_f64();
                            let rec = tally.command(t, &tw);
                            current = (rec.linear_mps, rec.angular_radps);
                            last_command_at = Some(at);
                        }
                        Ok(Inbound::Malformed) => tally.malformed_commands += 1,
                        Err(_) => break,
                    }
                }
                if let Verdict::End(o) = self.statuses(robot, tally) {
                    return Ok(o);
                }
                let now = Instant::now();
                if now >= next_tick {
                    break;
                }
                std::thread::sleep((next_tick - now).min(POLL));
            }
            match last_command_at {
                None if Instant::now() > connect_deadline => {
                    return Err(SimError::Invalid(format!(
                        "no command on '{}' within {} s: is the runtime running and connected?",
                        self.cfg.keys.cmd_vel, self.cfg.robot.connect_timeout_s
                    )));
                }
                Some(at) if at.elapsed().as_secs_f64() > self.cfg.robot.runtime_gone_s => {
                    return Ok(ServeOutcome::RuntimeGone);
                }
                _ => {}
            }
            // The base's own watchdog.
            let stale = last_command_at.is_none_or(|at| at.elapsed().as_secs_f64() > self.cfg.robot.drive_timeout_s);
            let (v, w) = if stale {
                counts.drive_timeouts += 1;
                (0.0, 0.0)
            } else {
                current
            };
            counts.periods += 1;
            if robot.step(v, w, self.cfg.period_s) {
                return Ok(ServeOutcome::Collision);
            }
            if counts.periods.is_multiple_of(STATUS_EVERY_PERIODS) {
                self.print_status(robot, counts, tally);
            }
        }
    }

    fn print_status(&self, robot: &Robot, counts: &Counts, tally: &Tally) {
        let p = robot.true_in_start();
        eprintln!(
            "serve: t={:6.1}s true pose ({:.2}, {:.2}) goal {:.2} m, {} commands, loc error {}, runtime stop {}",
            counts.periods as f64 * self.cfg.period_s,
            p.translation.x,
            p.translation.y,
            robot.goal_distance(),
            tally.commands.len(),
            tally.last_loc_error.map_or("-".into(), |e| format!("{e:.3} m")),
            tally.runtime_stop.as_deref().unwrap_or("-"),
        );
    }
}

/// How often the loops look at their channels.
const POLL: Duration = Duration::from_millis(2);
/// Lock-step: how often the first frame is offered again until the runtime answers.
const RESEND_FIRST_FRAME: Duration = Duration::from_millis(500);
/// Periods between `serve`'s status lines (10 s at 0.1 s periods).
const STATUS_EVERY_PERIODS: u64 = 100;

/// The runtime's reaction to each fault window, from the commands received.
fn fault_responses(cfg: &ServeConfig, commands: &[CommandRecord]) -> Vec<FaultResponse> {
    let f = &cfg.faults;
    let windows = [
        ("stall", f.stall_window()),
        ("freeze", f.freeze_window()),
        ("malformed", f.malformed_window(cfg.period_s)),
        ("publisher-restart", f.restart_window()),
    ];
    windows
        .into_iter()
        .filter_map(|(name, w)| w.map(|(a, b)| (name, a, b)))
        .map(|(name, start_s, end_s)| {
            let first_zero = commands.iter().find(|c| c.t_s >= start_s && c.t_s < end_s && !c.moving());
            let moving_after = first_zero
                .map_or(0, |z| commands.iter().filter(|c| c.t_s > z.t_s && c.t_s < end_s && c.moving()).count() as u64);
            FaultResponse {
                fault: name.into(),
                start_s,
                end_s,
                first_zero_after_s: first_zero.map(|z| z.t_s - start_s),
                moving_commands_after_stop: moving_after,
                moving_again_after_s: commands.iter().find(|c| c.t_s >= end_s && c.moving()).map(|c| c.t_s - end_s),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(t_s: f64, v: f64) -> CommandRecord {
        CommandRecord { t_s, linear_mps: v, angular_radps: 0.0 }
    }

    #[test]
    fn fault_response_reads_the_command_timeline() {
        let cfg: ServeConfig = toml::from_str(
            r#"
            world = "env2"
            width = 320
            height = 240
            period_s = 0.1
            pacing = "realtime"
            max_duration_s = 10.0
            [zenoh]
            mode = "peer"
            [faults]
            stall_at_s = 1.0
            stall_s = 1.0
            "#,
        )
        .unwrap();
        cfg.validate("t").unwrap();
        let cmds: Vec<_> =
            (0..30).map(|k| rec(k as f64 * 0.1, if (12..21).contains(&k) { 0.0 } else { 0.05 })).collect();
        let r = fault_responses(&cfg, &cmds);
        assert_eq!(r.len(), 1);
        assert!((r[0].first_zero_after_s.unwrap() - 0.2).abs() < 1e-9);
        assert_eq!(r[0].moving_commands_after_stop, 0);
        assert!(r[0].moving_again_after_s.unwrap().abs() < 1e-9 + 0.1);
    }

    #[test]
    fn twists_and_stamped_twists_decode_garbage_does_not() {
        let t = wire::twist(0.05, -0.02);
        assert_eq!(decode_twist(&wire::to_cdr(&t).unwrap()), Some(t));
        let s = TwistStamped { twist: t, ..Default::default() };
        assert_eq!(decode_twist(&wire::to_cdr(&s).unwrap()), Some(t));
        assert_eq!(decode_twist(&[0u8; 7]), None);
        assert_eq!(decode_twist(&wire::to_cdr(&wire::twist(f64::NAN, 0.0)).unwrap()), None);
    }

    /// The digest covers the commands that move the robot: closing zeros do not change it, a
    /// different command does.
    #[test]
    fn the_command_digest_ignores_the_closing_zeros_only() {
        let log = [rec(0.1, 0.05), rec(0.2, 0.0), rec(0.3, 0.04)];
        let closed = [log[0], log[1], log[2], rec(0.4, 0.0), rec(0.5, 0.0)];
        assert_eq!(command_digest(&log), command_digest(&closed));
        let other = [log[0], log[1], rec(0.3, 0.03)];
        assert_ne!(command_digest(&log), command_digest(&other));
        let without_the_inner_zero = [log[0], log[2]];
        assert_ne!(command_digest(&log), command_digest(&without_the_inner_zero), "only trailing zeros are left out");
    }

    #[test]
    fn status_messages_parse() {
        use slamnav_runtime::control::governor::StopReason;
        use slamnav_runtime::io::DriveCommand;
        use slamnav_runtime::io::Heartbeat;
        let beat = Heartbeat {
            period: 7,
            tracking: slamnav_runtime::slam::TrackingState::Ok,
            tracked_points: 120,
            pose: Some([1.0, 2.0, 0.5]),
            frame_timestamp_s: Some(0.3),
            goal: Some([3.0, 0.0]),
            frames_rejected: slamnav_runtime::io::RejectCounts::default(),
            command: DriveCommand::ZERO,
            stop: Some(StopReason::GoalReached),
            deadline_misses: 0,
            slam_ms: 1.2,
            overhead_ms: 0.05,
        };
        let s = parse_status(beat.to_json().as_bytes()).unwrap();
        assert_eq!((s.pose, s.frame_timestamp_s), (Some([1.0, 2.0, 0.5]), Some(0.3)));
        assert_eq!(s.stop.as_deref(), Some("goal-reached"));
        assert!(parse_status(b"not json").is_none());
        assert!(parse_status(br#"{"pose":[1.0,2.0,0.5]}"#).is_none(), "a partial message is not the message");
    }
}

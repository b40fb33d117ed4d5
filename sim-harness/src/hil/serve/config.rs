//! `serve`'s config file (configs/hil-sim.toml): keys, pacing, the robot side of the link, the
//! camera as a ROS 2 driver publishes it, and the episode it serves.

use super::*;
use std::path::PathBuf;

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

pub(super) fn default_camera_key() -> String {
    "slamnav/camera/rgbd".into()
}
pub(super) fn default_cmd_vel_key() -> String {
    "cmd_vel".into()
}
pub(super) fn default_truth_key() -> String {
    "slamnav/sim/truth".into()
}
pub(super) fn default_status_key() -> String {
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
    /// The base's wheel odometry (`nav_msgs/Odometry`, `odom → base_link`) on this topic, as a
    /// TurtleBot's base publishes it, once per period and whatever the camera does; none when
    /// absent. The runtime config `serve` prints then asks for REP 105's `map → odom`.
    #[serde(default)]
    pub odom_topic: Option<String>,
    /// Where the base's odometry frame lies in the episode's start frame (SLAM's map frame),
    /// [x m, y m, yaw rad]: a base counts from where it booted, not from where SLAM starts, so
    /// the runtime's `map → odom` is this transform.
    #[serde(default)]
    pub start_from_odom: [f64; 3],
}

pub(super) fn default_color_topic() -> String {
    "camera/color/image_raw".into()
}
pub(super) fn default_depth_topic() -> String {
    "camera/depth/image_raw".into()
}
pub(super) fn default_info_topic() -> String {
    "camera/color/camera_info".into()
}

/// `serve`'s config file (configs/hil-sim.toml).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServeConfig {
    /// A shipped world name or a world file.
    pub world: String,
    /// Episode of the world's committed evaluation set (start and goal), or of `set`.
    #[serde(default)]
    pub episode: usize,
    /// An evaluation-set file (JSON, as `slamnav-sim episodes` writes it, of this world) to
    /// take the episode from instead of the committed set; relative to this file.
    #[serde(default)]
    pub set: Option<PathBuf>,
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
        let base = path.parent().unwrap_or(Path::new("."));
        cfg.zenoh.resolve_paths(base);
        if let Some(set) = cfg.set.as_mut()
            && set.is_relative()
        {
            *set = base.join(&*set);
        }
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
            if let Some(t) = &r.odom_topic {
                slamnav_runtime::config::check_topic(t).map_err(|reason| bad("ros2.odom_topic", reason))?;
            }
            if !r.start_from_odom.iter().all(|v| v.is_finite()) {
                return Err(bad("ros2.start_from_odom", "must be three finite numbers".into()));
            }
        }
        self.faults.validate(file).map_err(SimError::Invalid)
    }
}

/// The start pose (world) and goal (start-pose frame) of episode `index` of `set` (a set file,
/// or the world's committed evaluation set).
pub fn episode_of(world: &World, set: Option<&Path>, index: usize) -> Result<([f64; 3], [f64; 2]), SimError> {
    let set = episodes::resolve(world, set, episodes::Split::Evaluation)?;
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
        let tf = r
            .odom_topic
            .as_ref()
            .map_or(String::new(), |t| format!("tf = \"map-to-odom\"\nbase_odom_topic = \"{t}\"\n"));
        return format!(
            "[camera]\nsource = \"ros2\"\ncolor_topic = \"{}\"\ndepth_topic = \"{}\"\ninfo_topic = \"{}\"\nbaseline_m = {}\n\n[camera.mount]\nheight_m = {}\nforward_m = {}\n\n[ros2]\nkey_style = \"{}\"\ndomain_id = {}\n{tf}",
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

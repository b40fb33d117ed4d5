//! `[goal]`, `[mission]`, `[ros2]`, `[policy]` and `[telemetry]`: what the robot drives to, and
//! what it tells the outside world.

use super::*;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalConfig {
    /// Goal in the start-pose frame (x forward, y left), metres.
    pub x_m: f64,
    pub y_m: f64,
    /// Arrived when SLAM puts the robot this close, metres (training: 0.5).
    pub tolerance_m: f64,
}

/// Several goals driven in order (start-pose frame), and the rules for goals that arrive at
/// run time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionConfig {
    #[serde(default)]
    pub goals: Vec<MissionGoal>,
    /// Arrived when SLAM puts the robot this close, metres (training: 0.5).
    pub tolerance_m: f64,
    /// Goals farther than this from the robot are refused (the policy was trained on 1–5 m).
    #[serde(default = "default_max_goal_distance")]
    pub max_goal_distance_m: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionGoal {
    pub x_m: f64,
    pub y_m: f64,
}

/// 1.5 × the training goals' largest distance (5 m).
pub(super) fn default_max_goal_distance() -> f64 {
    7.5
}

/// The runtime as a ROS 2 node over zenoh: how topics map to keys, where goals come from and
/// where the pose goes (crate feature `zenoh`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ros2Config {
    /// `bridge` (zenoh-bridge-ros2dds) or `rmw-zenoh` (ROS 2 nodes on rmw_zenoh_cpp).
    #[serde(default)]
    pub key_style: crate::io::ros2::KeyStyle,
    #[serde(default)]
    pub domain_id: u32,
    /// The robot's ROS 2 distribution (`humble`, `iron`, `jazzy`, `kilted`, `rolling`): with
    /// rmw_zenoh, Humble's keys carry no type hash, so publishers must key for it.
    #[serde(default)]
    pub distro: crate::io::ros2::RosDistro,
    /// The namespace every relative topic name goes under (`robot1`: `cmd_vel` is
    /// `/robot1/cmd_vel`), as a namespaced launch of the robot's own nodes; absolute names
    /// (`/tf`) stay where they are. Empty: the root namespace.
    #[serde(default)]
    pub namespace: String,
    /// `geometry_msgs/PoseStamped` goals (rviz's "2D Goal Pose"); absent: no goals at run time.
    #[serde(default)]
    pub goal_topic: Option<String>,
    /// SLAM's map frame (anchored at the start pose, x forward, y left), and the robot's.
    #[serde(default = "default_map_frame")]
    pub map_frame: String,
    #[serde(default = "default_base_frame")]
    pub base_frame: String,
    /// `nav_msgs/Odometry` of SLAM's pose (absent: not published).
    #[serde(default)]
    pub odom_topic: Option<String>,
    /// `geometry_msgs/PoseStamped` of SLAM's pose.
    #[serde(default)]
    pub pose_topic: Option<String>,
    /// `std_msgs/String` with the status JSON (docs/runtime.md).
    #[serde(default)]
    pub status_topic: Option<String>,
    /// What goes on `/tf`: `off`, `map-to-odom` (REP 105: SLAM's correction of the base's
    /// odometry, `map → odom_frame`; needs `base_odom_topic`) or `map-to-base` (`map →
    /// base_frame`, only where nothing else gives the base frame a parent).
    #[serde(default)]
    pub tf: crate::io::ros2::tf::TfMode,
    /// The base's odometry frame (REP 105's `odom`).
    #[serde(default = "default_odom_frame")]
    pub odom_frame: String,
    /// The base's `nav_msgs/Odometry` (`odom_frame → base_frame`), for `tf = "map-to-odom"`.
    #[serde(default)]
    pub base_odom_topic: Option<String>,
}

impl Ros2Config {
    /// The node's topics: every camera, goal, pose, status and tf key is built from this.
    pub fn graph(&self) -> crate::io::ros2::Graph {
        crate::io::ros2::Graph {
            style: self.key_style,
            domain_id: self.domain_id,
            distro: self.distro,
            // Checked at load; the outer slashes are dropped here as there.
            namespace: self.namespace.trim_matches('/').to_string(),
        }
    }
}

pub(super) fn default_map_frame() -> String {
    "map".into()
}

pub(super) fn default_odom_frame() -> String {
    "odom".into()
}

pub(super) fn default_base_frame() -> String {
    "base_link".into()
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyConfig {
    pub file: PathBuf,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TelemetryConfig {
    /// Seconds between status lines on stderr (0: none).
    pub status_every_s: f64,
    /// zenoh key for a JSON status message every period (with a zenoh drive).
    #[serde(default)]
    pub status_key: Option<String>,
}

impl Default for TelemetryConfig {
    fn default() -> Self {
        Self { status_every_s: 1.0, status_key: None }
    }
}

//! `[camera]`: where frames come from (the simulator, zenoh, ROS 2 topics, a TUM folder), the
//! clock their stamps are on, the intrinsics and the camera's mount on the robot.

use super::*;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "source", rename_all = "kebab-case", deny_unknown_fields)]
pub enum CameraSourceConfig {
    /// The embedded simulator (crate feature `sim`).
    Sim {
        world: String,
        /// Robot start pose in the world [x m, y m, yaw rad].
        start: [f64; 3],
        width: u32,
        height: u32,
        /// The simulated camera's horizontal field of view, degrees (the Xtion's 58° by
        /// default; a wider one is cropped to the policy's view as a real camera would be).
        #[serde(default = "default_sim_hfov_deg")]
        hfov_deg: f64,
        #[serde(default)]
        noise_seed: u64,
    },
    /// RgbdFrame messages on a zenoh key (crate feature `zenoh`).
    Zenoh {
        key: String,
        intrinsics: Intrinsics,
        mount: Mount,
        #[serde(default)]
        clock: StampClock,
    },
    /// A ROS 2 camera driver's `sensor_msgs/Image` (colour and depth registered to it) and
    /// `sensor_msgs/CameraInfo`, over zenoh with the keys of `[ros2]` (crate feature `zenoh`).
    Ros2 {
        color_topic: String,
        depth_topic: String,
        /// The colour camera's calibration: the intrinsics SLAM uses.
        info_topic: String,
        /// Colour and depth images pair when their stamps differ by at most this, seconds.
        #[serde(default = "default_pair_tolerance")]
        pair_tolerance_s: f64,
        /// How long to wait for the first CameraInfo before giving up, seconds.
        #[serde(default = "default_info_timeout")]
        info_timeout_s: f64,
        /// Projector–camera baseline of the depth sensor, metres (CameraInfo has no field for it).
        #[serde(default = "default_baseline")]
        baseline_m: f64,
        mount: Mount,
        #[serde(default)]
        clock: StampClock,
    },
    /// A TUM RGB-D dataset folder replayed at its timestamps (bench and debugging).
    Tum { dataset: PathBuf, mount: Mount },
}

pub use crate::messages::StampClock;

/// The embedded simulator's default camera: the paper's Xtion PRO LIVE, 58° across, degrees.
pub const SIM_DEFAULT_HFOV_DEG: f64 = 58.0;
/// Fields of view the simulated camera may have, degrees: the RGB-D cameras of this class.
pub const SIM_HFOV_RANGE_DEG: std::ops::RangeInclusive<f64> = 30.0..=120.0;

fn default_sim_hfov_deg() -> f64 {
    SIM_DEFAULT_HFOV_DEG
}

pub(super) fn default_pair_tolerance() -> f64 {
    0.02
}

pub(super) fn default_info_timeout() -> f64 {
    30.0
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Depth image units per metre (1000 for millimetres).
    #[serde(default = "default_depth_scale")]
    pub depth_units_per_m: f64,
    /// Projector–camera baseline of the depth sensor, metres (ORB-SLAM2's virtual stereo).
    #[serde(default = "default_baseline")]
    pub baseline_m: f64,
}

impl Intrinsics {
    /// The camera as SLAM uses it (no distortion; the depth sensor's baseline as the virtual
    /// stereo baseline).
    pub fn pinhole(&self) -> slamnav_slam::PinholeCamera {
        slamnav_slam::PinholeCamera {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            distortion: [0.0; 5],
            bf: self.baseline_m * self.fx,
        }
    }
}

pub(super) fn default_depth_scale() -> f64 {
    1000.0
}

/// An Asus Xtion / PrimeSense baseline.
pub(super) fn default_baseline() -> f64 {
    0.075
}

/// Where the camera sits on the robot (level, looking forward).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mount {
    pub height_m: f64,
    #[serde(default)]
    pub forward_m: f64,
}

impl Mount {
    /// `robot_from_camera` for an optical frame (x right, y down, z forward).
    pub fn robot_from_camera(&self) -> nalgebra::Isometry3<f64> {
        let r = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
            0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
        ));
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(self.forward_m, 0.0, self.height_m),
            nalgebra::UnitQuaternion::from_rotation_matrix(&r),
        )
    }
}

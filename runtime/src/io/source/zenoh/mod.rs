//! `camera.source = "zenoh"`: `RgbdFrame` messages on a zenoh key (crate feature `zenoh`), the
//! newest well-formed frame, malformed ones counted.

#[cfg(feature = "zenoh")]
mod subscriber;
#[cfg(feature = "zenoh")]
pub use subscriber::ZenohCamera;

use super::{CAMERA_SIDES_PX, Mount, OpenedCamera, SectionContext, SourceKind, check_mount};
use crate::io::{DriveSink, Edges, Invalid, IoError, StampClock, positive};
use serde::{Deserialize, Serialize};
use slamnav_slam::PinholeCamera;

/// The coarsest depth step accepted, as depth units per metre (1 cm steps): ORB-SLAM2's
/// virtual stereo turns depth into disparity, and coarser steps are larger than the sensor's
/// own noise at the ranges it tracks.
pub const MIN_DEPTH_UNITS_PER_M: f64 = 100.0;
/// The depth a 16-bit depth image must still reach, metres: the far limit of the camera the
/// policies were trained with (the simulated Xtion's 4 m). Units finer than 65535 / 4 m per
/// metre cut every farther depth off.
pub const MIN_DEPTH_REACH_M: f64 = 4.0;

/// `[camera]` with `source = "zenoh"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZenohCameraConfig {
    pub key: String,
    pub intrinsics: Intrinsics,
    pub mount: Mount,
    #[serde(default)]
    pub clock: StampClock,
}

/// `[camera.intrinsics]` of a zenoh camera: the `RgbdFrame`s carry pixels, not a calibration.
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
    pub fn pinhole(&self) -> PinholeCamera {
        PinholeCamera::rgbd(self.width, self.height, [self.fx, self.fy, self.cx, self.cy], None, self.baseline_m)
    }
}

fn default_depth_scale() -> f64 {
    1000.0
}

/// An Asus Xtion / PrimeSense baseline, metres.
pub(crate) fn default_baseline() -> f64 {
    crate::dataset::tum::DEFAULT_BASELINE_M
}

impl SourceKind for ZenohCameraConfig {
    fn validate(&self, _ctx: &SectionContext) -> Result<(), Invalid> {
        crate::io::check_key(&self.key).map_err(|r| Invalid::new("key", r))?;
        let k = &self.intrinsics;
        if !CAMERA_SIDES_PX.contains(&k.width) || !CAMERA_SIDES_PX.contains(&k.height) {
            return Err(Invalid::new(
                "intrinsics.width",
                format!("each side must be {}–{} px", CAMERA_SIDES_PX.start(), CAMERA_SIDES_PX.end()),
            ));
        }
        if let Some((field, reason)) = k.pinhole().intrinsics_problem() {
            return Err(Invalid::new(format!("intrinsics.{field}"), reason));
        }
        positive("intrinsics.depth_units_per_m", k.depth_units_per_m)?;
        let finest = f64::from(u16::MAX) / MIN_DEPTH_REACH_M;
        if !(MIN_DEPTH_UNITS_PER_M..=finest).contains(&k.depth_units_per_m) {
            return Err(Invalid::new(
                "intrinsics.depth_units_per_m",
                format!(
                    "{} must be {MIN_DEPTH_UNITS_PER_M}–{finest:.0} (1000 for millimetres, 5000 for TUM): \
                     coarser than 1 cm steps, or a 16-bit depth image that cannot reach {MIN_DEPTH_REACH_M} m",
                    k.depth_units_per_m
                ),
            ));
        }
        positive("intrinsics.baseline_m", k.baseline_m)?;
        check_mount(&self.mount)
    }

    fn uses_zenoh(&self) -> bool {
        true
    }

    fn model_before_opening(&self) -> Result<Option<PinholeCamera>, IoError> {
        if !cfg!(feature = "zenoh") {
            return Err(not_built());
        }
        Ok(Some(self.intrinsics.pinhole()))
    }

    #[cfg(feature = "zenoh")]
    fn open(&self, edges: &mut Edges, _drive: Option<&mut dyn DriveSink>) -> Result<OpenedCamera, IoError> {
        let k = &self.intrinsics;
        let mut camera = ZenohCamera::new(edges.net.session()?, &self.key, k.width, k.height, k.depth_units_per_m)?;
        camera.set_stamp_clock(self.clock);
        Ok(OpenedCamera {
            source: Box::new(camera),
            model: k.pinhole(),
            robot_from_camera: self.mount.robot_from_camera(),
            drive: None,
            truth: None,
            description: format!("zenoh camera on '{}', {}×{}", self.key, k.width, k.height),
        })
    }

    #[cfg(not(feature = "zenoh"))]
    fn open(&self, _edges: &mut Edges, _drive: Option<&mut dyn DriveSink>) -> Result<OpenedCamera, IoError> {
        Err(not_built())
    }
}

fn not_built() -> IoError {
    IoError::NotBuilt { what: "camera.source = \"zenoh\"".into(), feature: "zenoh" }
}

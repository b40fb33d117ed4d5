//! `camera.source = "sim"`: the embedded simulator (crate feature `sim`), camera, robot and
//! ground truth of one simulated robot, so the runtime runs end to end on any machine.

#[cfg(feature = "sim")]
mod platform;
#[cfg(feature = "sim")]
pub use platform::{SimCamera, SimDrive, SimPlatform, SimTruth, pinhole_of};

use super::{CAMERA_SIDES_PX, OpenedCamera, SectionContext, SourceKind};
use crate::io::{DriveSink, Edges, Invalid, IoError};
use serde::{Deserialize, Serialize};
use slamnav_slam::PinholeCamera;

/// The embedded simulator's default camera: the paper's Xtion PRO LIVE, 58° across, degrees.
pub const SIM_DEFAULT_HFOV_DEG: f64 = 58.0;
/// Fields of view the simulated camera may have, degrees: the RGB-D cameras of this class.
pub const SIM_HFOV_RANGE_DEG: std::ops::RangeInclusive<f64> = 30.0..=120.0;

/// `[camera]` with `source = "sim"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimCameraConfig {
    pub world: String,
    /// Robot start pose in the world [x m, y m, yaw rad].
    pub start: [f64; 3],
    pub width: u32,
    pub height: u32,
    /// The simulated camera's horizontal field of view, degrees (the Xtion's 58° by default; a
    /// wider one is cropped to the policy's view as a real camera would be).
    #[serde(default = "default_sim_hfov_deg")]
    pub hfov_deg: f64,
    #[serde(default)]
    pub noise_seed: u64,
}

fn default_sim_hfov_deg() -> f64 {
    SIM_DEFAULT_HFOV_DEG
}

/// What a runtime without the embedded simulator says of a config that needs it.
#[cfg(not(feature = "sim"))]
fn not_built() -> IoError {
    IoError::NotBuilt { what: "camera.source = \"sim\"".into(), feature: "sim" }
}

impl SourceKind for SimCameraConfig {
    fn validate(&self, _ctx: &SectionContext) -> Result<(), Invalid> {
        let (width, height) = (self.width, self.height);
        if !CAMERA_SIDES_PX.contains(&width) || !CAMERA_SIDES_PX.contains(&height) {
            return Err(Invalid::new(
                "width",
                format!("{width}×{height}: each side must be {}–{} px", CAMERA_SIDES_PX.start(), CAMERA_SIDES_PX.end()),
            ));
        }
        if !SIM_HFOV_RANGE_DEG.contains(&self.hfov_deg) {
            return Err(Invalid::new(
                "hfov_deg",
                format!(
                    "{}: must be {}–{} degrees",
                    self.hfov_deg,
                    SIM_HFOV_RANGE_DEG.start(),
                    SIM_HFOV_RANGE_DEG.end()
                ),
            ));
        }
        if !self.start.iter().all(|v| v.is_finite()) {
            return Err(Invalid::new("start", "must be three finite numbers"));
        }
        Ok(())
    }

    fn simulated(&self) -> bool {
        true
    }

    fn brings_its_drive(&self) -> bool {
        true
    }

    #[cfg(feature = "sim")]
    fn model_before_opening(&self) -> Result<Option<PinholeCamera>, IoError> {
        self.world()?;
        Ok(Some(pinhole_of(&self.camera())))
    }

    #[cfg(not(feature = "sim"))]
    fn model_before_opening(&self) -> Result<Option<PinholeCamera>, IoError> {
        Err(not_built())
    }

    #[cfg(feature = "sim")]
    fn open(&self, edges: &mut Edges, _drive: Option<&mut dyn DriveSink>) -> Result<OpenedCamera, IoError> {
        let world = self.world()?;
        let [x, y, yaw] = self.start;
        let description = format!(
            "embedded simulator: '{}', start ({x:.2}, {y:.2}, {yaw:.2}), {}×{} at {:.0}°",
            world.name, self.width, self.height, self.hfov_deg
        );
        let (camera, drive, truth, model, robot_from_camera) =
            SimPlatform::new(world, self.camera(), self.start, edges.period_s, self.noise_seed);
        Ok(OpenedCamera {
            source: Box::new(camera),
            model,
            robot_from_camera,
            drive: Some(Box::new(drive)),
            truth: Some(Box::new(truth)),
            description,
        })
    }

    #[cfg(not(feature = "sim"))]
    fn open(&self, _edges: &mut Edges, _drive: Option<&mut dyn DriveSink>) -> Result<OpenedCamera, IoError> {
        Err(not_built())
    }
}

impl SimCameraConfig {
    /// The world this section names, or why it does not load (naming `camera.world`).
    #[cfg(feature = "sim")]
    fn world(&self) -> Result<slamnav_world::World, IoError> {
        slamnav_world::load_world(&self.world).map_err(|e| IoError::Unavailable {
            what: format!("camera.world = \"{}\"", self.world),
            reason: e.to_string(),
        })
    }

    /// The simulated camera this section describes.
    #[cfg(feature = "sim")]
    pub fn camera(&self) -> slamnav_world::CameraConfig {
        slamnav_world::CameraConfig::from_hfov(self.width, self.height, self.hfov_deg)
    }
}

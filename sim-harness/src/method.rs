//! Training methods as presets (`configs/train/*.toml`): which observation, pose source and
//! reward a run uses, and the episode rules — the paper's method and its baselines.

use crate::SimError;
use crate::mdp::env::{EpisodeConfig, NavEnv, PoseSource};
use crate::mdp::reward::{RewardConfig, RewardKind};
use serde::{Deserialize, Serialize};
use slamnav_runtime::encode::{ObservationSpec, Variant};
use slamnav_world::{CameraConfig, RobotConfig, load_world};
use std::path::Path;

/// The training camera's horizontal field of view, degrees: the paper's Xtion, the one value the
/// camera's intrinsics and the encoder's field-of-view regions are both made from.
const CAMERA_HFOV_DEG: f64 = slamnav_world::camera::XTION_HFOV_DEG;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MethodConfig {
    /// Preset name (ours-24, np-slam, …), recorded in runs and policy files.
    pub method: String,
    /// Shipped world name or world file.
    pub world: String,
    #[serde(default = "default_width")]
    pub camera_width: u32,
    #[serde(default = "default_height")]
    pub camera_height: u32,
    pub observation: ObservationConfig,
    pub pose_source: PoseSource,
    pub reward: RewardKind,
    #[serde(default)]
    pub reward_constants: RewardConfig,
    #[serde(default)]
    pub episode: EpisodeConfig,
    /// Learner and run settings (defaults in `learn::config::TrainingConfig`).
    #[serde(default)]
    pub training: crate::learn::config::TrainingConfig,
}

fn default_width() -> u32 {
    320
}

fn default_height() -> u32 {
    240
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationConfig {
    pub variant: Variant,
    /// 16, 24 or 36 (ignored by the naive variant).
    #[serde(default = "default_regions")]
    pub regions: usize,
}

fn default_regions() -> usize {
    24
}

/// (file stem, text) of the method presets of `configs/train/` (the build script lists the
/// folder).
pub const SHIPPED_PRESETS: &[(&str, &str)] = include!(concat!(env!("OUT_DIR"), "/shipped_presets.rs"));

impl MethodConfig {
    /// The shipped preset whose `method` is `name` (a policy file records its method's name).
    pub fn shipped(name: &str) -> Option<Self> {
        SHIPPED_PRESETS.iter().find_map(|(stem, text)| {
            let cfg: MethodConfig =
                slamnav_world::config::parse_toml(text, &format!("configs/train/{stem}.toml")).ok()?;
            (cfg.method == name).then_some(cfg)
        })
    }

    pub fn load(path: &Path) -> Result<Self, SimError> {
        let cfg: MethodConfig = slamnav_world::config::load_toml(path)?;
        cfg.validate(&path.display().to_string())?;
        Ok(cfg)
    }

    fn validate(&self, file: &str) -> Result<(), SimError> {
        let bad = |field: &str, reason: String| SimError::Invalid(format!("{file}: {field}: {reason}"));
        if !matches!(self.observation.regions, 16 | 24 | 36) {
            return Err(bad("observation.regions", format!("must be 16, 24 or 36, got {}", self.observation.regions)));
        }
        if !(16..=4096).contains(&self.camera_width) || !(16..=4096).contains(&self.camera_height) {
            return Err(bad("camera_width", "camera size must be 16–4096 pixels".into()));
        }
        if let RewardKind::FixedRpe { threshold_m } = self.reward
            && !(threshold_m.is_finite() && threshold_m > 0.0)
        {
            return Err(bad("reward.threshold_m", format!("must be > 0, got {threshold_m}")));
        }
        let f = self.reward_constants.pose_floor_m;
        if !(f.is_finite() && f >= 0.0) {
            return Err(bad("reward_constants.pose_floor_m", format!("must be ≥ 0, got {f}")));
        }
        let e = &self.episode;
        for (field, v) in [
            ("episode.control_period_s", e.control_period_s),
            ("episode.max_linear_mps", e.max_linear_mps),
            ("episode.max_angular_radps", e.max_angular_radps),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(field, format!("must be > 0, got {v}")));
            }
        }
        if !(1..=crate::mdp::env::MAX_ACTION_REPEAT).contains(&e.action_repeat) {
            return Err(bad(
                "episode.action_repeat",
                format!("must be 1–{}, got {}", crate::mdp::env::MAX_ACTION_REPEAT, e.action_repeat),
            ));
        }
        self.training.validate(file)
    }

    /// The encoder spec this method trains with, built here once and carried whole into the
    /// environment, the exported policy file and (adapted only to a robot camera's field of
    /// view) the runtime: the layout from the preset, the field of view from the method's
    /// camera, the speed limits from its action specification (the same numbers the policy
    /// file's action carries; a file in which they differ is refused at load).
    pub fn observation_spec(&self) -> ObservationSpec {
        let action = self.episode.action_spec();
        ObservationSpec {
            variant: self.observation.variant,
            camera_hfov_deg: CAMERA_HFOV_DEG,
            max_linear_mps: action.max_linear_mps,
            max_angular_radps: action.max_angular_radps,
            ..ObservationSpec::paper(self.observation.regions / 2)
        }
    }

    /// The method's camera: the paper's Xtion at the preset's resolution.
    pub fn camera(&self) -> CameraConfig {
        CameraConfig::from_hfov(self.camera_width, self.camera_height, CAMERA_HFOV_DEG)
    }

    /// A fresh environment for this method.
    pub fn environment(&self) -> Result<NavEnv, SimError> {
        NavEnv::new(
            load_world(&self.world)?,
            self.camera(),
            RobotConfig::default(),
            self.episode,
            self.observation_spec(),
            self.pose_source,
            self.reward,
            self.reward_constants,
        )
    }
}

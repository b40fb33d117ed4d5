//! Training methods as presets (`configs/train/*.toml`): which observation, pose source and
//! reward a run uses, and the episode rules — the paper's method and its baselines.

use crate::SimError;
use crate::mdp::env::{EpisodeConfig, NavEnv, PoseSource};
use crate::mdp::reward::{RewardConfig, RewardKind};
use serde::{Deserialize, Serialize};
use slamnav_runtime::encode::{ObservationSpec, Variant};
use slamnav_world::{CameraConfig, RobotConfig, load_world};
use std::path::Path;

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

impl MethodConfig {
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

    /// The encoder spec this method trains with.
    pub fn observation_spec(&self) -> ObservationSpec {
        let base = ObservationSpec::paper(self.observation.regions / 2);
        ObservationSpec {
            variant: self.observation.variant,
            max_linear_mps: self.episode.max_linear_mps,
            max_angular_radps: self.episode.max_angular_radps,
            ..base
        }
    }

    pub fn camera(&self) -> CameraConfig {
        CameraConfig::xtion(self.camera_width, self.camera_height)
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

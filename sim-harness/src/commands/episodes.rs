//! `slamnav-sim episodes`: a fixed evaluation set — N (start, goal) pairs from the seeded
//! sampler — so that every method is evaluated on the same episodes.

use crate::SimError;
use serde::{Deserialize, Serialize};
use slamnav_world::{EpisodeSampler, EpisodeSpec, RobotConfig, SamplerConfig, World};
use std::path::Path;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationSet {
    pub world: String,
    pub seed_base: u64,
    pub episodes: Vec<EpisodeSpec>,
}

/// Camera size at which a set's starts are checked to initialise SLAM (the training default).
pub const SET_CAMERA_WIDTH: u32 = 320;
pub const SET_CAMERA_HEIGHT: u32 = 240;

/// The first `count` episodes of the world's sampler from `seed_base` on (seeds in order) whose
/// start initialises SLAM at 320×240, as training episodes do.
pub fn generate(world: &World, count: usize, seed_base: u64) -> Result<EvaluationSet, SimError> {
    let sampler = EpisodeSampler::new(world, RobotConfig::default().radius_m, SamplerConfig::default());
    let mut env = crate::commands::rollout::slam_env(
        world.clone(),
        slamnav_world::CameraConfig::xtion(SET_CAMERA_WIDTH, SET_CAMERA_HEIGHT),
    )?;
    let mut next = 0u64;
    let episodes =
        (0..count).map(|_| env.start_episode(&sampler, |k| seed_base + k, &mut next)).collect::<Result<_, _>>()?;
    Ok(EvaluationSet { world: world.name.clone(), seed_base, episodes })
}

pub fn load(path: &Path) -> Result<EvaluationSet, SimError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.display().to_string(), source })?;
    serde_json::from_str(&text).map_err(|e| SimError::Invalid(format!("{}: {e}", path.display())))
}

pub fn save(set: &EvaluationSet, path: &Path) -> Result<(), SimError> {
    let text = serde_json::to_string_pretty(set).map_err(|e| SimError::Invalid(e.to_string()))?;
    std::fs::write(path, text + "\n").map_err(|source| SimError::Io { path: path.display().to_string(), source })
}

/// (world, set JSON) of the committed evaluation sets, embedded like the worlds so that
/// `--world env1` finds its set without the source tree.
pub const SHIPPED_EVAL_SETS: &[(&str, &str)] = &[
    ("gallery", include_str!("../../../configs/eval/gallery.json")),
    ("env1", include_str!("../../../configs/eval/env1.json")),
    ("env2", include_str!("../../../configs/eval/env2.json")),
    ("env3", include_str!("../../../configs/eval/env3.json")),
];

/// The evaluation set from `file` if given, else the committed set of the named world.
pub fn resolve(world: &World, file: Option<&Path>) -> Result<EvaluationSet, SimError> {
    let set = match file {
        Some(path) => load(path)?,
        None => {
            let (_, text) = SHIPPED_EVAL_SETS.iter().find(|(n, _)| *n == world.name).ok_or_else(|| {
                SimError::Invalid(format!(
                    "world '{}' has no committed evaluation set: pass --set FILE (make one with `slamnav-sim episodes`)",
                    world.name
                ))
            })?;
            serde_json::from_str(text)
                .map_err(|e| SimError::Invalid(format!("built-in set of '{}': {e}", world.name)))?
        }
    };
    if set.world != world.name {
        return Err(SimError::Invalid(format!(
            "the evaluation set is for world '{}', not '{}'",
            set.world, world.name
        )));
    }
    Ok(set)
}

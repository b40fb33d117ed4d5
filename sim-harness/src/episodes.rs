//! `slamnav-sim episodes`: a fixed episode set — N (start, goal) pairs from the seeded
//! sampler — so that every method is evaluated on the same episodes.
//!
//! Every shipped world has two: the **evaluation** set (seeds from 1 000 000), on which every
//! reported or compared figure is measured, and the **validation** set (seeds from
//! 2 000 000), on which snapshots and settings are chosen — training's periodic evaluation
//! among them. Choosing on the evaluation set would overstate what was chosen.

use crate::SimError;
use serde::{Deserialize, Serialize};
use slamnav_world::{EpisodeSampler, EpisodeSpec, RobotConfig, SamplerConfig, World};
use std::path::Path;

/// Which of a world's fixed episode sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Split {
    /// For every figure that is reported or compared.
    #[default]
    Evaluation,
    /// For choosing snapshots and settings (training's periodic evaluation).
    Validation,
}

impl Split {
    /// The first sampler seed of the split's sets: far enough apart that the sets never share
    /// a seed (a set of 100 episodes draws a few hundred seeds).
    pub fn seed_base(self) -> u64 {
        match self {
            Self::Evaluation => 1_000_000,
            Self::Validation => 2_000_000,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Evaluation => "evaluation",
            Self::Validation => "validation",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationSet {
    pub world: String,
    #[serde(default)]
    pub split: Split,
    /// The world version the set was drawn in (its starts initialise SLAM in that version).
    #[serde(default = "first_version")]
    pub world_version: u32,
    pub seed_base: u64,
    pub episodes: Vec<EpisodeSpec>,
}

fn first_version() -> u32 {
    1
}

/// Camera size at which a set's starts are checked to initialise SLAM (the training default).
pub const SET_CAMERA_WIDTH: u32 = 320;
pub const SET_CAMERA_HEIGHT: u32 = 240;

/// The first `count` episodes of the world's sampler from `seed_base` on (seeds in order) whose
/// start initialises SLAM at 320×240, as training episodes do.
pub fn generate(world: &World, count: usize, split: Split, seed_base: u64) -> Result<EvaluationSet, SimError> {
    let sampler = EpisodeSampler::new(world, RobotConfig::default().radius_m, SamplerConfig::default());
    let mut env = crate::mdp::env::NavEnv::method_default(
        world.clone(),
        slamnav_world::CameraConfig::xtion(SET_CAMERA_WIDTH, SET_CAMERA_HEIGHT),
    )?;
    let mut next = 0u64;
    let episodes =
        (0..count).map(|_| env.start_episode(&sampler, |k| seed_base + k, &mut next)).collect::<Result<_, _>>()?;
    Ok(EvaluationSet { world: world.name.clone(), split, world_version: world.version, seed_base, episodes })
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

/// (world, split, set JSON) of the committed sets — every `configs/eval/W.json` and
/// `W.validation.json` (the build script lists the folder) — embedded like the worlds so that
/// `--world env1` finds its sets without the source tree.
pub const SHIPPED_EVAL_SETS: &[(&str, Split, &str)] = include!(concat!(env!("OUT_DIR"), "/shipped_sets.rs"));

/// Where a shipped world's set of a split is kept in the source tree.
pub fn shipped_set_path(world: &str, split: Split) -> String {
    match split {
        Split::Evaluation => format!("configs/eval/{world}.json"),
        Split::Validation => format!("configs/eval/{world}.validation.json"),
    }
}

/// The set from `file` if given, else the committed set of the named world for `split`. A
/// file's set must be of `split` too.
pub fn resolve(world: &World, file: Option<&Path>, split: Split) -> Result<EvaluationSet, SimError> {
    let set = match file {
        Some(path) => load(path)?,
        None => {
            let (_, _, text) =
                SHIPPED_EVAL_SETS.iter().find(|(n, sp, _)| *n == world.name && *sp == split).ok_or_else(|| {
                    SimError::Invalid(format!(
                        "world '{}' has no committed {} set: pass --set FILE (make one with `slamnav-sim episodes`)",
                        world.name,
                        split.name()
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
    if set.split != split {
        return Err(SimError::Invalid(format!(
            "the set is a {0} set, but the {1} split was asked for (pass --split {0} to use it)",
            set.split.name(),
            split.name()
        )));
    }
    if set.world_version != world.version {
        return Err(SimError::Invalid(format!(
            "the {} set was drawn in version {} of world '{}', which is now version {}: regenerate it with \
             `slamnav-sim episodes --world {} --split {} --out FILE`",
            split.name(),
            set.world_version,
            world.name,
            world.version,
            world.name,
            split.name()
        )));
    }
    Ok(set)
}

//! `slamnav-sim eval`: a frozen policy on a world's fixed evaluation set — the robot's own
//! inference code (`FrozenActor`) in the training environment — with the paper's outcome
//! rates and localisation errors (eq. 10).

use crate::SimError;
use crate::eval::{self, Controller, EpisodeRecord, PolicyController, Summary};
use crate::mdp::env::{EpisodeConfig, PoseSource};
use serde::Serialize;
use slamnav_runtime::policy::{FrozenActor, PolicyBody};
use slamnav_world::{CameraConfig, EpisodeSpec, World};

#[derive(Debug, Serialize)]
pub struct EvalReport {
    pub world: String,
    pub world_version: u32,
    /// Which of the world's sets the episodes came from (set by the caller that chose it).
    pub split: crate::episodes::Split,
    pub method: String,
    pub training_steps: u64,
    pub pose_source: PoseSource,
    #[serde(flatten)]
    pub summary: Summary,
    pub wall_s: f64,
    /// Each episode's outcome, in the set's order, so that two policies' results can be
    /// compared episode by episode (which goals each reaches, where each fails).
    pub per_episode: Vec<EpisodeOutcome>,
    #[serde(skip)]
    pub records: Vec<EpisodeRecord>,
}

/// One episode of a report: an [`EpisodeRecord`] without its trajectories.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeOutcome {
    pub index: usize,
    pub outcome: crate::mdp::env::Outcome,
    pub steps: u32,
    pub path_length_m: f64,
    pub final_loc_error_m: Option<f64>,
}

impl From<&EpisodeRecord> for EpisodeOutcome {
    fn from(r: &EpisodeRecord) -> Self {
        Self {
            index: r.index,
            outcome: r.outcome,
            steps: r.steps,
            path_length_m: r.path_length_m,
            final_loc_error_m: r.final_loc_error_m,
        }
    }
}

/// The camera an evaluation renders: the policy's, or a wider one cropped to it.
#[derive(Debug, Clone, Copy)]
pub struct EvalCamera {
    /// The policy's camera (its field of view and training image size).
    pub policy: CameraConfig,
    /// A wider camera rendered instead and cropped to `policy` (`NavEnv::through_wider_camera`).
    pub wider: Option<CameraConfig>,
}

#[allow(clippy::too_many_arguments)]
pub fn run(
    policy: &PolicyBody,
    policy_name: &str,
    world: World,
    camera: EvalCamera,
    pose_source: PoseSource,
    set: &[EpisodeSpec],
    threads: usize,
    keep_trajectories: bool,
) -> Result<EvalReport, SimError> {
    let actor = FrozenActor::new(policy, policy_name)?;
    let episode = EpisodeConfig::default().with_action(&policy.action);
    let t0 = std::time::Instant::now();
    let records = eval::run_set(
        set,
        threads,
        keep_trajectories,
        || {
            let env = eval::evaluation_env(&world, camera.policy, episode, policy.observation, pose_source)?;
            match camera.wider {
                Some(wider) => env.through_wider_camera(wider),
                None => Ok(env),
            }
        },
        || Box::new(PolicyController(actor.clone())) as Box<dyn Controller>,
    )?;
    Ok(EvalReport {
        world: world.name.clone(),
        world_version: world.version,
        split: crate::episodes::Split::Evaluation,
        method: policy.provenance.method.clone(),
        training_steps: policy.provenance.training_steps,
        pose_source,
        summary: Summary::of(&records, episode.control_period_s),
        wall_s: t0.elapsed().as_secs_f64(),
        per_episode: records.iter().map(EpisodeOutcome::from).collect(),
        records,
    })
}

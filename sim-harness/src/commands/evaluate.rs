//! `slamnav-sim eval`: a frozen policy on a world's fixed evaluation set — the robot's own
//! inference code (`FrozenActor`) in the training environment — with the paper's outcome
//! rates and localisation errors (eq. 10).

use crate::SimError;
use crate::eval::{self, Controller, EpisodeRecord, Summary};
use crate::learn::train::PolicyController;
use crate::mdp::env::{EpisodeConfig, NavEnv, PoseSource};
use crate::mdp::reward::{RewardConfig, RewardKind};
use serde::Serialize;
use slamnav_runtime::policy::{FrozenActor, PolicyBody};
use slamnav_world::{CameraConfig, EpisodeSpec, RobotConfig, World};

#[derive(Debug, Serialize)]
pub struct EvalReport {
    pub world: String,
    pub method: String,
    pub training_steps: u64,
    pub pose_source: PoseSource,
    #[serde(flatten)]
    pub summary: Summary,
    pub wall_s: f64,
    #[serde(skip)]
    pub records: Vec<EpisodeRecord>,
}

#[allow(clippy::too_many_arguments)]
pub fn run(
    policy: &PolicyBody,
    policy_name: &str,
    world: World,
    camera: CameraConfig,
    pose_source: PoseSource,
    set: &[EpisodeSpec],
    threads: usize,
    keep_trajectories: bool,
) -> Result<EvalReport, SimError> {
    // Refuse a broken policy before starting workers.
    FrozenActor::new(policy, policy_name)?;
    let episode = EpisodeConfig {
        control_period_s: policy.action.control_period_s,
        max_linear_mps: policy.action.max_linear_mps,
        max_angular_radps: policy.action.max_angular_radps,
        ..EpisodeConfig::default()
    };
    let t0 = std::time::Instant::now();
    let records = eval::run_set(
        set,
        threads,
        keep_trajectories,
        || {
            NavEnv::new(
                world.clone(),
                camera,
                RobotConfig::default(),
                episode,
                policy.observation,
                pose_source,
                RewardKind::Naive,
                RewardConfig::default(),
            )
        },
        || match FrozenActor::new(policy, policy_name) {
            Ok(a) => Box::new(PolicyController(a)) as Box<dyn Controller>,
            Err(_) => unreachable_controller(),
        },
    )?;
    Ok(EvalReport {
        world: world.name.clone(),
        method: policy.provenance.method.clone(),
        training_steps: policy.provenance.training_steps,
        pose_source,
        summary: Summary::of(&records, episode.control_period_s),
        wall_s: t0.elapsed().as_secs_f64(),
        records,
    })
}

/// The policy was checked above, so this never drives; it stops the robot if it ever did.
fn unreachable_controller() -> Box<dyn Controller> {
    struct Stop;
    impl Controller for Stop {
        fn act(&mut self, _: &[f32]) -> [f32; 2] {
            [-1.0, 0.0]
        }
    }
    Box::new(Stop)
}

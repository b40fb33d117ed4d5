//! `slamnav-sim baseline`: the greedy controller on a world's fixed evaluation set, driven by
//! the ground-truth or the SLAM pose — how hard the world is to localise in.

use crate::SimError;
use crate::baseline::{GreedyConfig, GreedyController};
use crate::eval::{self, EpisodeRecord, Summary};
use crate::mdp::env::{EpisodeConfig, PoseSource};
use serde::Serialize;
use slamnav_runtime::encode::ObservationSpec;
use slamnav_world::{CameraConfig, World};

#[derive(Debug, Serialize)]
pub struct BaselineReport {
    pub world: String,
    pub controller: String,
    #[serde(flatten)]
    pub summary: Summary,
    pub wall_s: f64,
    pub episodes_detail: Vec<EpisodeRecord>,
}

pub fn run(
    world: World,
    camera: CameraConfig,
    pose_source: PoseSource,
    set: &[slamnav_world::EpisodeSpec],
    threads: usize,
    keep_trajectories: bool,
) -> Result<BaselineReport, SimError> {
    let spec = ObservationSpec::naive();
    let episode = EpisodeConfig::default();
    let t0 = std::time::Instant::now();
    let records = eval::run_set(
        set,
        threads,
        keep_trajectories,
        || eval::evaluation_env(&world, camera, episode, spec, pose_source),
        || Box::new(GreedyController::new(&spec, GreedyConfig::default())),
    )?;
    let controller = match pose_source {
        PoseSource::GroundTruth => "greedy-gt",
        PoseSource::Slam => "greedy-slam",
    };
    Ok(BaselineReport {
        world: world.name.clone(),
        controller: controller.into(),
        summary: Summary::of(&records, episode.control_period_s),
        wall_s: t0.elapsed().as_secs_f64(),
        episodes_detail: records,
    })
}

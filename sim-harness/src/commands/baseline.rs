//! `slamnav-sim baseline`: a hand-written controller on a world's fixed evaluation set — the
//! greedy controller on the ground-truth or the SLAM pose (how hard the world is to localise
//! in), or the SLAM-aware controller (how much of that path choice can win back).

use crate::SimError;
use crate::baseline::{AwareConfig, AwareController, GreedyConfig, GreedyController};
use crate::eval::{self, Controller, EpisodeRecord, Summary};
use crate::mdp::env::{EpisodeConfig, PoseSource};
use serde::Serialize;
use slamnav_runtime::encode::ObservationSpec;
use slamnav_world::{CameraConfig, World};

/// Sectors of the aware controller's map-point state (the method's 24 regions).
const AWARE_SECTORS: usize = 12;

/// The hand-written controllers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BaselineKind {
    /// Greedy on the true pose: the world's obstacles alone.
    GreedyGt,
    /// Greedy on the SLAM pose: obstacles and localisation.
    GreedySlam,
    /// SLAM-aware on the SLAM pose: the map-point state used to keep tracking.
    Aware,
}

impl BaselineKind {
    pub const ALL: [Self; 3] = [Self::GreedyGt, Self::GreedySlam, Self::Aware];

    pub fn name(self) -> &'static str {
        match self {
            Self::GreedyGt => "greedy-gt",
            Self::GreedySlam => "greedy-slam",
            Self::Aware => "aware",
        }
    }

    pub fn pose_source(self) -> PoseSource {
        match self {
            Self::GreedyGt => PoseSource::GroundTruth,
            Self::GreedySlam | Self::Aware => PoseSource::Slam,
        }
    }

    /// The observation the controller reads: the naive one, or the method's for the aware one.
    pub fn observation(self) -> ObservationSpec {
        match self {
            Self::GreedyGt | Self::GreedySlam => ObservationSpec::naive(),
            Self::Aware => ObservationSpec::paper(AWARE_SECTORS),
        }
    }
}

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
    kind: BaselineKind,
    set: &[slamnav_world::EpisodeSpec],
    threads: usize,
    keep_trajectories: bool,
) -> Result<BaselineReport, SimError> {
    let spec = kind.observation();
    let episode = EpisodeConfig::default();
    let aware = match kind {
        BaselineKind::Aware => Some(AwareController::new(&spec, AwareConfig::default())?),
        _ => None,
    };
    let t0 = std::time::Instant::now();
    let records = eval::run_set(
        set,
        threads,
        keep_trajectories,
        || eval::evaluation_env(&world, camera, episode, spec, kind.pose_source()),
        || match &aware {
            Some(a) => Box::new(a.clone()) as Box<dyn Controller>,
            None => Box::new(GreedyController::new(&spec, GreedyConfig::default())),
        },
    )?;
    Ok(BaselineReport {
        world: world.name.clone(),
        controller: kind.name().into(),
        summary: Summary::of(&records, episode.control_period_s),
        wall_s: t0.elapsed().as_secs_f64(),
        episodes_detail: records,
    })
}

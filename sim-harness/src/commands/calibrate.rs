//! `slamnav-sim calibrate-threshold`: the paper's recipe for the pre-set RPE threshold (§4.3)
//! — drive randomly for N steps, rank the per-step RPEs, take the smallest value in the top
//! 10 % (the 90th percentile).

use crate::SimError;
use crate::mdp::env::{EpisodeConfig, NavEnv, PoseSource};
use crate::mdp::reward::{RewardConfig, RewardKind};
use serde::Serialize;
use slamnav_runtime::encode::ObservationSpec;
use slamnav_world::rng::SplitMix64;
use slamnav_world::{CameraConfig, EpisodeSampler, RobotConfig, SamplerConfig, World};

#[derive(Debug, Clone, Serialize)]
pub struct CalibrationReport {
    pub world: String,
    pub steps: usize,
    pub episodes: usize,
    /// RPE samples (steps where SLAM gave a pose before and after).
    pub samples: usize,
    /// The 90th percentile of the RPEs: the fixed-threshold preset's `threshold_m`.
    pub threshold_m: f64,
    pub mean_m: f64,
    pub median_m: f64,
    pub p99_m: f64,
}

pub fn run(world: World, camera: CameraConfig, steps: usize, seed: u64) -> Result<CalibrationReport, SimError> {
    let robot = RobotConfig::default();
    let name = world.name.clone();
    let sampler_world = world.clone();
    let sampler = EpisodeSampler::new(&sampler_world, robot.radius_m, SamplerConfig::default());
    let mut env = NavEnv::new(
        world,
        camera,
        robot,
        EpisodeConfig::default(),
        ObservationSpec::paper(12),
        PoseSource::Slam,
        RewardKind::DynamicRpe,
        RewardConfig::default(),
    )?;
    let mut rng = SplitMix64::new(seed);
    let mut episodes = 1;
    env.reset(&sampler.sample(seed)?);
    let mut rpes = Vec::with_capacity(steps);
    for _ in 0..steps {
        let action = [rng.uniform(-1.0, 1.0) as f32, rng.uniform(-1.0, 1.0) as f32];
        let r = env.step(action);
        if let Some(e) = r.info.rpe_m {
            rpes.push(e);
        }
        if r.terminated || r.truncated {
            episodes += 1;
            env.reset(&sampler.sample(seed.wrapping_add(episodes as u64))?);
        }
    }
    if rpes.is_empty() {
        return Err(SimError::Invalid(format!("no RPE samples in {steps} steps in '{name}': SLAM never tracked")));
    }
    rpes.sort_by(f64::total_cmp);
    let q = |p: f64| rpes[((rpes.len() - 1) as f64 * p).round() as usize];
    Ok(CalibrationReport {
        world: name,
        steps,
        episodes,
        samples: rpes.len(),
        threshold_m: q(0.9),
        mean_m: rpes.iter().sum::<f64>() / rpes.len() as f64,
        median_m: q(0.5),
        p99_m: q(0.99),
    })
}

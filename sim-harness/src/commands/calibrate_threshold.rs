//! `slamnav-sim calibrate-threshold`: the paper's recipe for the pre-set RPE threshold (§4.3)
//! — drive randomly for N steps, rank the per-step RPEs, take the smallest value in the top
//! 10 % (the 90th percentile).

use crate::SimError;
use crate::commands::rollout::random_rollout;
use serde::Serialize;
use slamnav_world::{CameraConfig, World};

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
    let name = world.name.clone();
    let mut rpes = Vec::with_capacity(steps);
    let episodes = random_rollout(world, camera, steps, seed, |r, _| rpes.extend(r.info.rpe_m))?;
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

//! `slamnav-sim bench-env`: environment steps per second on one thread (render + SLAM +
//! encode + reward), with random actions, episodes drawn by the seeded sampler.

use crate::SimError;
use crate::commands::rollout::random_rollout;
use crate::mdp::env::NavEnv;
use serde::Serialize;
use slamnav_util::rng::SplitMix64;
use slamnav_world::{CameraConfig, World};
use std::time::Instant;

#[derive(Debug, Clone, Serialize)]
pub struct BenchEnvReport {
    pub world: String,
    pub envs: usize,
    pub width: u32,
    pub height: u32,
    pub steps: usize,
    pub episodes: usize,
    pub steps_per_s: f64,
    pub median_step_ms: f64,
}

/// Steps `envs` environments in parallel (`steps` in total) with the vectorised stepper.
pub fn run_parallel(
    world: World,
    camera: CameraConfig,
    steps: usize,
    seed: u64,
    envs: usize,
) -> Result<BenchEnvReport, SimError> {
    let name = world.name.clone();
    let make = |_: usize| NavEnv::method_default(world.clone(), camera);
    let mut vec = crate::mdp::vec_env::VecEnv::new(envs, seed, 0, crate::mdp::vec_env::fixed_schedule(), make)?;
    let mut rng = SplitMix64::new(seed);
    let rounds = steps.div_ceil(envs);
    let mut episodes = envs;
    let mut times = Vec::with_capacity(rounds);
    let start = Instant::now();
    for round in 0..rounds {
        let actions: Vec<[f32; 2]> =
            (0..envs).map(|_| [rng.uniform(-1.0, 1.0) as f32, rng.uniform(-1.0, 1.0) as f32]).collect();
        let t = Instant::now();
        // A fixed schedule ignores the clock; count periods as training would.
        let tr = vec.step(&actions, (round * envs) as u64)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        episodes += tr.iter().filter(|x| x.result.terminated || x.result.truncated).count();
    }
    let total = start.elapsed().as_secs_f64();
    Ok(BenchEnvReport {
        world: name,
        envs,
        width: camera.intrinsics.width,
        height: camera.intrinsics.height,
        steps: rounds * envs,
        episodes,
        steps_per_s: (rounds * envs) as f64 / total,
        median_step_ms: crate::commands::median(&mut times),
    })
}

pub fn run(world: World, camera: CameraConfig, steps: usize, seed: u64) -> Result<BenchEnvReport, SimError> {
    let name = world.name.clone();
    let mut times = Vec::with_capacity(steps);
    let start = Instant::now();
    let episodes = random_rollout(world, camera, steps, seed, |_, ms| times.push(ms))?;
    let total = start.elapsed().as_secs_f64();
    Ok(BenchEnvReport {
        world: name,
        envs: 1,
        width: camera.intrinsics.width,
        height: camera.intrinsics.height,
        steps,
        episodes,
        steps_per_s: steps as f64 / total,
        median_step_ms: crate::commands::median(&mut times),
    })
}

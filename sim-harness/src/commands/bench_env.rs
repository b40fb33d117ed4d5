//! `slamnav-sim bench-env`: environment steps per second on one thread (render + SLAM +
//! encode + reward), with random actions, episodes drawn by the seeded sampler.

use crate::SimError;
use crate::mdp::env::{EpisodeConfig, NavEnv, PoseSource};
use crate::mdp::reward::{RewardConfig, RewardKind};
use serde::Serialize;
use slamnav_runtime::encode::ObservationSpec;
use slamnav_world::rng::SplitMix64;
use slamnav_world::{CameraConfig, EpisodeSampler, RobotConfig, SamplerConfig, World};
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
    let make = |_: usize| {
        NavEnv::new(
            world.clone(),
            camera,
            RobotConfig::default(),
            EpisodeConfig::default(),
            ObservationSpec::paper(12),
            PoseSource::Slam,
            RewardKind::DynamicRpe,
            RewardConfig::default(),
        )
    };
    let mut vec = crate::mdp::vec_env::VecEnv::new(envs, seed, make)?;
    let mut rng = SplitMix64::new(seed);
    let rounds = steps.div_ceil(envs);
    let mut episodes = envs;
    let mut times = Vec::with_capacity(rounds);
    let start = Instant::now();
    for _ in 0..rounds {
        let actions: Vec<[f32; 2]> =
            (0..envs).map(|_| [rng.uniform(-1.0, 1.0) as f32, rng.uniform(-1.0, 1.0) as f32]).collect();
        let t = Instant::now();
        let tr = vec.step(&actions)?;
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
    let robot = RobotConfig::default();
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
    let mut times = Vec::with_capacity(steps);
    let start = Instant::now();
    for _ in 0..steps {
        let action = [rng.uniform(-1.0, 1.0) as f32, rng.uniform(-1.0, 1.0) as f32];
        let t = Instant::now();
        let r = env.step(action);
        times.push(t.elapsed().as_secs_f64() * 1e3);
        if r.terminated || r.truncated {
            episodes += 1;
            env.reset(&sampler.sample(seed.wrapping_add(episodes as u64))?);
        }
    }
    let total = start.elapsed().as_secs_f64();
    Ok(BenchEnvReport {
        world: sampler_world.name.clone(),
        envs: 1,
        width: camera.intrinsics.width,
        height: camera.intrinsics.height,
        steps,
        episodes,
        steps_per_s: steps as f64 / total,
        median_step_ms: crate::commands::median(&mut times),
    })
}

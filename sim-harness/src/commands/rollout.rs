//! Random-action rollouts shared by the measuring tools (`bench-env`, `calibrate-threshold`).

use crate::SimError;
use crate::mdp::env::{NavEnv, StepResult};
use slamnav_util::rng::SplitMix64;
use slamnav_world::{CameraConfig, EpisodeSampler, RobotConfig, SamplerConfig, World};
use std::time::Instant;

/// Drives `steps` uniformly random actions, starting a new seeded episode whenever one ends,
/// and hands every step and its duration (ms) to `each`. Returns the number of episodes.
pub fn random_rollout(
    world: World,
    camera: CameraConfig,
    steps: usize,
    seed: u64,
    mut each: impl FnMut(&StepResult, f64),
) -> Result<usize, SimError> {
    let sampler_world = world.clone();
    let sampler = EpisodeSampler::new(&sampler_world, RobotConfig::default().radius_m, SamplerConfig::default());
    let mut env = NavEnv::method_default(world, camera)?;
    let mut rng = SplitMix64::new(seed);
    let mut episodes = 1;
    let mut next = 0u64;
    let seed_of = |k: u64| seed.wrapping_add(k);
    env.start_episode(&sampler, seed_of, &mut next)?;
    for _ in 0..steps {
        let action = [rng.uniform(-1.0, 1.0) as f32, rng.uniform(-1.0, 1.0) as f32];
        let t = Instant::now();
        let r = env.step(action);
        each(&r, t.elapsed().as_secs_f64() * 1e3);
        if r.terminated || r.truncated {
            episodes += 1;
            env.start_episode(&sampler, seed_of, &mut next)?;
        }
    }
    Ok(episodes)
}

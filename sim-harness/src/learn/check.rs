//! Checks of the learner itself: TD3 on Pendulum-v1 against rl-baselines3-zoo's published
//! result, and the time of one update at the paper's network sizes.

use crate::learn::pendulum::{OBSERVATION_DIMS, Pendulum};
use crate::learn::replay::{Batch, ReplayBuffer};
use crate::learn::td3::{Td3, Td3Config};
use serde::Serialize;
use slamnav_util::rng::SplitMix64;
use std::time::Instant;

/// rl-baselines3-zoo's TD3 hyperparameters for Pendulum-v1.
pub fn pendulum_learner() -> Td3Config {
    Td3Config {
        actor_hidden: vec![400, 300],
        critic_hidden: vec![400, 300],
        actor_lr: 1e-3,
        critic_lr: 1e-3,
        gamma: 0.98,
        // rl-zoo's TD3 has no saturation penalty.
        preactivation_penalty: 0.0,
        ..Td3Config::default()
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct PendulumReport {
    pub steps: u64,
    pub warmup_steps: u64,
    pub seed: u64,
    pub wall_s: f64,
    pub median_update_ms: f64,
    /// Deterministic-policy returns of the evaluation episodes.
    pub eval_returns: Vec<f64>,
    pub eval_mean_return: f64,
    pub eval_std_return: f64,
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len().max(1) as f64;
    let m = xs.iter().sum::<f64>() / n;
    (m, (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt())
}

/// Trains TD3 for `steps` environment steps (random actions for `warmup_steps`, then Gaussian
/// exploration σ = 0.1, one update per step) and evaluates `eval_episodes` episodes.
pub fn pendulum(
    steps: u64,
    warmup_steps: u64,
    seed: u64,
    eval_episodes: usize,
    mut on_step: impl FnMut(u64),
) -> PendulumReport {
    const EXPLORATION_SIGMA: f64 = 0.1;
    const BUFFER: usize = 200_000;
    let t0 = Instant::now();
    let config = pendulum_learner();
    let batch_size = config.batch_size;
    let mut agent = Td3::new(config, OBSERVATION_DIMS, 1, seed);
    let mut replay = ReplayBuffer::new(OBSERVATION_DIMS, 1, BUFFER);
    let mut env = Pendulum::new(seed);
    let mut rng = SplitMix64::derive(seed, 0xE4B);
    let mut obs = env.reset();
    let mut batch = Batch::default();
    let mut update_ms = Vec::new();
    for step in 0..steps {
        let a = if step < warmup_steps {
            rng.uniform(-1.0, 1.0) as f32
        } else {
            (f64::from(agent.act(&obs, 1)[0]) + EXPLORATION_SIGMA * rng.normal()).clamp(-1.0, 1.0) as f32
        };
        let (next, reward, truncated) = env.step(a);
        replay.push(&obs, &[a], reward as f32, &next, false);
        obs = if truncated { env.reset() } else { next };
        if step >= warmup_steps && replay.len() >= batch_size {
            replay.sample(batch_size, &mut rng, &mut batch);
            let t = Instant::now();
            agent.update(&batch);
            update_ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
        on_step(step + 1);
    }
    let mut eval_env = Pendulum::new(seed.wrapping_add(0x5EED));
    let eval_returns: Vec<f64> = (0..eval_episodes)
        .map(|_| {
            let mut o = eval_env.reset();
            let mut ret = 0.0;
            loop {
                let (n, r, done) = eval_env.step(agent.act(&o, 1)[0]);
                ret += r;
                o = n;
                if done {
                    return ret;
                }
            }
        })
        .collect();
    let (m, s) = mean_std(&eval_returns);
    PendulumReport {
        steps,
        warmup_steps,
        seed,
        wall_s: t0.elapsed().as_secs_f64(),
        median_update_ms: slamnav_util::stats::median(&mut update_ms),
        eval_returns,
        eval_mean_return: m,
        eval_std_return: s,
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct UpdateBench {
    pub batch_size: usize,
    pub observation_dims: usize,
    pub actor_hidden: Vec<usize>,
    pub critic_hidden: Vec<usize>,
    pub layer_norm: bool,
    pub threads: usize,
    pub updates: usize,
    /// Mean over the updates: the cost per update, since every second one also steps the
    /// actor and the targets (the median of such a two-valued mix sits at either value).
    pub mean_ms: f64,
    pub median_ms: f64,
    pub p90_ms: f64,
}

/// Median time of one TD3 update (critic step every call, actor + targets every second) on
/// random data, after a few warm-up updates.
pub fn bench_update(config: Td3Config, observation_dims: usize, updates: usize) -> UpdateBench {
    const WARMUP_UPDATES: usize = 5;
    let mut agent = Td3::new(config.clone(), observation_dims, 2, 1);
    let mut rng = SplitMix64::new(7);
    let mut replay = ReplayBuffer::new(observation_dims, 2, config.batch_size * 4);
    for _ in 0..config.batch_size * 4 {
        let o: Vec<f32> = (0..observation_dims).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
        let a = [rng.uniform(-1.0, 1.0) as f32, rng.uniform(-1.0, 1.0) as f32];
        replay.push(&o, &a, rng.normal() as f32, &o, rng.next_f64() < 0.01);
    }
    let mut batch = Batch::default();
    let mut times = Vec::with_capacity(updates);
    for k in 0..updates + WARMUP_UPDATES {
        replay.sample(config.batch_size, &mut rng, &mut batch);
        let t = Instant::now();
        agent.update(&batch);
        if k >= WARMUP_UPDATES {
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    let mean_ms = times.iter().sum::<f64>() / times.len().max(1) as f64;
    times.sort_by(f64::total_cmp);
    let p90 = times.get(times.len() * 9 / 10).copied().unwrap_or(0.0);
    UpdateBench {
        batch_size: config.batch_size,
        observation_dims,
        actor_hidden: config.actor_hidden.clone(),
        critic_hidden: config.critic_hidden.clone(),
        layer_norm: config.critic_layer_norm,
        threads: config.threads,
        updates,
        mean_ms,
        median_ms: slamnav_util::stats::median(&mut times),
        p90_ms: p90,
    }
}

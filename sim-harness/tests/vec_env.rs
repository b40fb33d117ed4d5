//! Parallel stepping gives exactly what stepping each environment alone gives.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_sim::learn::config::GoalCurriculum;
use slamnav_sim::mdp::env::{NavEnv, PoseSource};
use slamnav_sim::mdp::vec_env::{VecEnv, fixed_schedule};
use slamnav_sim::method::MethodConfig;
use slamnav_world::{EpisodeSampler, RobotConfig, SamplerConfig};
use std::path::PathBuf;

fn make(_: usize) -> Result<NavEnv, slamnav_sim::SimError> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/train/ours-24.toml");
    let mut m = MethodConfig::load(&path)?;
    m.world = "gallery".into();
    m.camera_width = 160;
    m.camera_height = 120;
    m.pose_source = PoseSource::Slam;
    m.episode.max_steps = 25; // short episodes: resets happen within the test
    m.environment()
}

#[test]
fn parallel_equals_sequential() {
    let actions =
        |t: usize, i: usize| [((t * 7 + i * 3) % 11) as f32 / 5.5 - 1.0, ((t * 5 + i) % 7) as f32 / 3.5 - 1.0];
    let mut vec = VecEnv::new(2, 100, 0, fixed_schedule(), make).unwrap();
    let mut par = vec![vec.initial_observations()];
    let mut par_rewards = Vec::new();
    for t in 0..60 {
        let tr = vec.step(&[actions(t, 0), actions(t, 1)], 2 * t as u64).unwrap();
        par.push(tr.iter().map(|x| x.observation.clone()).collect());
        par_rewards.push(tr.iter().map(|x| (x.result.reward, x.episode_seed)).collect::<Vec<_>>());
    }
    // the same by hand, one environment after the other
    for i in 0..2usize {
        let mut env = make(i).unwrap();
        let world = env.world().clone();
        let sampler = EpisodeSampler::new(&world, RobotConfig::default().radius_m, SamplerConfig::default());
        let seed = |k: u64| 100 + i as u64 + 2 * k;
        let mut next = 0;
        let mut episode = 0;
        let mut current = env.start_episode(&sampler, seed, &mut next).unwrap().seed;
        assert_eq!(env.observation(), &par[0][i][..]);
        for t in 0..60 {
            let r = env.step(actions(t, i));
            let obs = if r.terminated || r.truncated {
                episode += 1;
                current = env.start_episode(&sampler, seed, &mut next).unwrap().seed;
                env.observation().to_vec()
            } else {
                env.observation().to_vec()
            };
            assert_eq!(obs, par[t + 1][i], "env {i} step {t}");
            assert_eq!((r.reward, current), par_rewards[t][i], "env {i} step {t}");
        }
        assert!(episode >= 2, "episodes were reset during the test");
    }
}

#[test]
fn the_goal_curriculum_grows_the_band_with_the_global_step() {
    let c = GoalCurriculum { start_max_goal_m: 1.5, ramp_steps: 1000 };
    assert_eq!(c.sampler_at(0).max_goal_m, 1.5);
    assert!((c.sampler_at(500).max_goal_m - 3.25).abs() < 1e-12);
    assert_eq!(c.sampler_at(5000).max_goal_m, SamplerConfig::default().max_goal_m);
    // The band grows by the global step, which the stepper counts from the run's first step.
    let schedule: slamnav_sim::mdp::vec_env::SamplerSchedule = std::sync::Arc::new(move |s| c.sampler_at(s));
    let resumed = VecEnv::new(2, 100, 400, schedule, make).unwrap();
    assert_eq!(resumed.len(), 2);
}

#[test]
fn the_schedule_reads_the_clock_the_trainer_sends() {
    let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let record = seen.clone();
    let schedule: slamnav_sim::mdp::vec_env::SamplerSchedule = std::sync::Arc::new(move |clock| {
        record.lock().unwrap().push(clock);
        SamplerConfig::default()
    });
    let mut vec = VecEnv::new(2, 100, 1000, schedule, make).unwrap();
    assert!(vec.initial_starts().iter().all(|s| s.clock == 1000));
    let mut starts = Vec::new();
    for t in 0..60u64 {
        // the trainer's clock: control periods over both environments
        let clock = 1000 + 2 * t;
        for tr in vec.step(&[[1.0, 0.3], [0.0, -0.4]], clock).unwrap() {
            if let Some(s) = tr.started {
                starts.push((clock, s.clock));
            }
        }
    }
    assert!(starts.len() >= 2, "25-period episodes end within 60 steps");
    assert!(starts.iter().all(|(sent, drawn)| sent == drawn), "{starts:?}");
    let seen = seen.lock().unwrap();
    assert!(seen.iter().all(|c| *c == 1000 || starts.iter().any(|(s, _)| s == c)), "{seen:?}");
}

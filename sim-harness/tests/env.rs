//! The navigation environment end to end: render → SLAM → encode → reward → termination.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_runtime::encode::ObservationSpec;
use slamnav_sim::mdp::env::{EpisodeConfig, NavEnv, Outcome, PoseSource};
use slamnav_sim::mdp::reward::{RewardCase, RewardConfig, RewardKind};
use slamnav_world::{CameraConfig, EpisodeSpec, RobotConfig, load_world};

fn env(world: &str, source: PoseSource, episode: EpisodeConfig) -> NavEnv {
    env_with(world, source, episode, RewardKind::DynamicRpe)
}

/// Turn towards the goal (true pose), drive when roughly facing it.
fn greedy(env: &NavEnv, goal: [f64; 2]) -> [f32; 2] {
    let p = env.robot().position();
    let err = (goal[1] - p.y).atan2(goal[0] - p.x) - env.robot().yaw();
    let err = err.sin().atan2(err.cos());
    let turn = (2.0 * err).clamp(-1.0, 1.0) as f32;
    let drive = if err.abs() < 0.3 { 1.0 } else { -1.0 };
    [drive, turn]
}

#[test]
fn greedy_episode_in_the_gallery_succeeds_with_slam() {
    let mut e = env("gallery", PoseSource::Slam, EpisodeConfig::default());
    let ep = EpisodeSpec { seed: 1, start: [1.2, 1.0, 0.0], goal: [2.4, 1.0] };
    let obs = e.reset(&ep).to_vec();
    assert_eq!(obs.len(), ObservationSpec::paper(12).dims());
    assert!(obs.iter().all(|v| v.is_finite()));
    // η(T): counts of the four T regions (1, 12 inner; 13, 24 outer) are at 0, 4, 8, 12
    assert!(obs[0] + obs[4] + obs[8] + obs[12] > 0.0, "points are tracked in front at the start");
    let mut total = 0.0;
    let mut last = None;
    for _ in 0..400 {
        let r = e.step(greedy(&e, ep.goal));
        total += r.reward;
        assert!(e.observation().iter().all(|v| v.is_finite()));
        if r.terminated || r.truncated {
            last = r.info.outcome;
            assert_eq!(r.reward, RewardConfig::default().arrive, "the last step earns the arrival reward");
            break;
        }
        assert!(r.info.ate_m.unwrap_or(0.0) < 0.15);
    }
    assert_eq!(last, Some(Outcome::Success), "the goal 1.2 m ahead is reached");
    // 0.7 m of approach at c_r = 100 plus the arrival; occasional RPE penalties (−5) cost some.
    assert!(total > 40.0 && total <= 90.0 + 1.0, "approach rewards plus arrival: {total}");
}

#[test]
fn driving_into_a_wall_ends_in_collision() {
    let mut e = env("gallery", PoseSource::GroundTruth, EpisodeConfig::default());
    // facing the west wall, 0.5 m away; the goal is behind the robot
    let ep = EpisodeSpec { seed: 2, start: [0.7, 2.0, std::f64::consts::PI], goal: [2.5, 2.8] };
    e.reset(&ep);
    let mut outcome = None;
    for _ in 0..200 {
        let r = e.step([1.0, 0.0]);
        if r.terminated {
            outcome = r.info.outcome;
            assert_eq!(r.reward, RewardConfig::default().collision);
            break;
        }
    }
    assert_eq!(outcome, Some(Outcome::Collision));
}

#[test]
fn timeout_truncates_and_episodes_are_deterministic() {
    let short = EpisodeConfig { max_steps: 15, ..EpisodeConfig::default() };
    let ep = EpisodeSpec { seed: 3, start: [1.5, 2.8, 0.3], goal: [3.5, 1.2] };
    let run = || {
        let mut e = env("gallery", PoseSource::Slam, short);
        let mut trace = vec![e.reset(&ep).to_vec()];
        let mut end = None;
        for i in 0..20 {
            let r = e.step([0.2, if i % 2 == 0 { 0.5 } else { -0.5 }]);
            trace.push(e.observation().to_vec());
            trace.push(vec![r.reward as f32]);
            if r.terminated || r.truncated {
                end = Some((r.truncated, r.info.outcome, r.info.step));
                break;
            }
        }
        (trace, end)
    };
    let (a, end) = run();
    assert_eq!(end, Some((true, Some(Outcome::Timeout), 15)));
    let (b, _) = run();
    assert_eq!(a, b, "same episode and actions give identical observations and rewards");
}

fn env_with(world: &str, source: PoseSource, episode: EpisodeConfig, reward: RewardKind) -> NavEnv {
    NavEnv::new(
        load_world(world).unwrap(),
        CameraConfig::xtion(320, 240),
        RobotConfig::default(),
        episode,
        ObservationSpec::paper(12),
        source,
        reward,
        RewardConfig::default(),
    )
    .unwrap()
}

#[test]
fn a_held_action_runs_the_same_periods_and_its_approach_telescopes() {
    let ep = EpisodeSpec { seed: 4, start: [1.2, 1.0, 0.0], goal: [2.6, 1.4] };
    let action = [0.6, 0.3];
    let mut single = env_with("gallery", PoseSource::Slam, EpisodeConfig::default(), RewardKind::Naive);
    single.reset(&ep);
    let rewards: Vec<f64> = (0..12).map(|_| single.step(action).reward).collect();
    let held = EpisodeConfig { action_repeat: 4, ..EpisodeConfig::default() };
    let mut repeated = env_with("gallery", PoseSource::Slam, held, RewardKind::Naive);
    repeated.reset(&ep);
    for k in 0..3 {
        let r = repeated.step(action);
        assert_eq!(r.info.step, 4 * (k + 1), "one decision is four control periods");
        // c_r (d_start − d_end) of the decision is the sum of its periods' c_r (d_{t−1} − d_t).
        let expected: f64 = rewards[4 * k as usize..4 * (k as usize + 1)].iter().sum();
        assert!((r.reward - expected).abs() < 1e-9, "decision {k}: {} vs the periods' approach {expected}", r.reward);
    }
    assert_eq!(repeated.observation(), single.observation(), "same state after the same periods");
    assert_eq!(repeated.robot().world_from_robot, single.robot().world_from_robot);
}

/// The pose case is judged once per decision (the paper's timestep), not once per held period:
/// a decision's reward is one case of eq. 7, never a sum of several periods' penalties.
#[test]
fn a_held_decision_pays_one_reward_case() {
    let held = EpisodeConfig { action_repeat: 5, ..EpisodeConfig::default() };
    let ep = EpisodeSpec { seed: 6, start: [1.2, 1.0, 0.0], goal: [3.4, 2.6] };
    let mut e = env_with("gallery", PoseSource::Slam, held, RewardKind::DynamicRpe);
    e.reset(&ep);
    let c = RewardConfig::default();
    let mut d_prev = ((ep.goal[0] - ep.start[0]).powi(2) + (ep.goal[1] - ep.start[1]).powi(2)).sqrt();
    let mut decisions = 0;
    for i in 0..60 {
        // A weave the gallery tracks through: at ±0.8 of the top turn rate the consistency
        // check declares one of the turns Lost (decision 8, with 208 inliers: the σ limit).
        let r = e.step([0.4, if i % 6 < 3 { 0.5 } else { -0.5 }]);
        decisions += 1;
        let est =
            e.estimated_pose().unwrap_or_else(|| panic!("decision {i}: the gallery keeps tracking: {:?}", r.info));
        let d = ((ep.goal[0] - est.translation.x).powi(2) + (ep.goal[1] - est.translation.y).powi(2)).sqrt();
        assert!(r.info.rpe_m.is_some(), "the decision's RPE, start pose to end pose");
        match r.info.reward_case {
            RewardCase::Pose => assert_eq!(r.reward, c.pose, "one penalty per decision"),
            RewardCase::Approach => {
                assert!((r.reward - c.approach_scale * (d_prev - d)).abs() < 1e-6, "decision {i}: {}", r.reward)
            }
            other => {
                assert!(r.terminated || r.truncated, "{other:?} ends the episode");
                break;
            }
        }
        d_prev = d;
    }
    assert!(decisions >= 20);
}

#[test]
fn a_diverged_pose_pays_the_loss_penalty() {
    // A heading tolerance no SLAM pose can meet: the first period diverges.
    let strict =
        EpisodeConfig { max_heading_error_rad: 1e-12, max_position_error_m: 1e-12, ..EpisodeConfig::default() };
    let mut e = env_with("gallery", PoseSource::Slam, strict, RewardKind::DynamicRpe);
    e.reset(&EpisodeSpec { seed: 7, start: [1.2, 1.0, 0.0], goal: [2.6, 1.4] });
    let r = e.step([0.5, 0.5]);
    assert_eq!(r.info.outcome, Some(Outcome::PoseDiverged));
    assert!(r.terminated);
    assert_eq!((r.reward, r.info.reward_case), (RewardConfig::default().lost, RewardCase::Lost));
}

#[test]
fn a_held_action_stops_at_the_end_of_the_episode() {
    let short = EpisodeConfig { max_steps: 10, action_repeat: 4, ..EpisodeConfig::default() };
    let mut e = env("gallery", PoseSource::Slam, short);
    e.reset(&EpisodeSpec { seed: 5, start: [1.5, 2.8, 0.3], goal: [3.5, 1.2] });
    let steps: Vec<u32> = (0..3).map(|_| e.step([0.0, 0.2]).info.step).collect();
    assert_eq!(steps, [4, 8, 10], "the third decision is cut at the timeout");
}

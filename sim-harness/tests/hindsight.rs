//! Hindsight relabelling against the environment itself: a decision relabelled with another goal
//! must be exactly what the environment returns when that goal is set and the same actions are
//! taken from the same start (same frames, SLAM and map-point state; another O_tgt, approach,
//! arrival and end).

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_runtime::encode::{ObservationSpec, TARGET_DIMS};
use slamnav_sim::mdp::env::{DecisionTrace, EpisodeConfig, NavEnv, PoseSource, StepResult};
use slamnav_sim::mdp::hindsight::{reached, relabel};
use slamnav_sim::mdp::reward::{RewardCase, RewardConfig, RewardKind};
use slamnav_world::{CameraConfig, EpisodeSpec, RobotConfig, load_world};

/// A TurtleBot's top speed rather than the paper's 0.06 m/s, so that a short rollout covers
/// more than the arrival radius.
const MAX_LINEAR_MPS: f64 = 0.26;
/// Control periods a rollout runs at most.
const ROLLOUT_PERIODS: usize = 80;
/// A rollout used for the test must have moved the robot this far (metres) without ending.
const MIN_TRAVEL_M: f64 = 1.0;
const ACTION: [f32; 2] = [1.0, 0.15];

fn env(action_repeat: u32) -> NavEnv {
    let spec = ObservationSpec { max_linear_mps: MAX_LINEAR_MPS, ..ObservationSpec::paper(12) };
    NavEnv::new(
        load_world("env1").unwrap(),
        CameraConfig::xtion(320, 240),
        RobotConfig::default(),
        EpisodeConfig { max_linear_mps: MAX_LINEAR_MPS, action_repeat, ..EpisodeConfig::default() },
        spec,
        PoseSource::Slam,
        RewardKind::DynamicRpe,
        RewardConfig::default(),
    )
    .unwrap()
}

struct Rollout {
    /// Observations before each decision and after the last.
    observations: Vec<Vec<f32>>,
    results: Vec<StepResult>,
    traces: Vec<DecisionTrace>,
}

/// Drives `ACTION` for `ROLLOUT_PERIODS` control periods (in decisions of `repeat`) or until the
/// episode ends.
fn rollout(env: &mut NavEnv, episode: &EpisodeSpec, repeat: u32) -> Rollout {
    let mut r = Rollout { observations: vec![env.reset(episode).to_vec()], results: Vec::new(), traces: Vec::new() };
    let decisions = ROLLOUT_PERIODS.div_ceil(repeat as usize);
    for _ in 0..decisions {
        let result = env.step(ACTION);
        r.observations.push(env.observation().to_vec());
        r.results.push(result);
        r.traces.push(env.last_decision().clone());
        if result.terminated || result.truncated {
            break;
        }
    }
    r
}

/// An evaluation start from which the rollout drives at least `MIN_TRAVEL_M` without ending,
/// with the goal put far behind the robot so that it never arrives by itself.
fn clear_start(env: &mut NavEnv, repeat: u32) -> EpisodeSpec {
    let world = load_world("env1").unwrap();
    let set = slamnav_sim::episodes::resolve(&world, None, slamnav_sim::episodes::Split::Evaluation).unwrap();
    for e in &set.episodes {
        let [x, y, yaw] = e.start;
        let far_behind = [x - 20.0 * yaw.cos(), y - 20.0 * yaw.sin()];
        let episode = EpisodeSpec { goal: far_behind, ..*e };
        let r = rollout(env, &episode, repeat);
        let ended = r.results.iter().any(|s| s.terminated || s.truncated);
        let end = reached(r.traces.last().unwrap()).unwrap();
        if !ended && ((end[0] - x).powi(2) + (end[1] - y).powi(2)).sqrt() >= MIN_TRAVEL_M {
            return episode;
        }
    }
    panic!("no evaluation start of env1 drives {MIN_TRAVEL_M} m clear");
}

/// Relabels every decision of `original` with `goal` and checks each against `rerun`, the same
/// actions with `goal` set, up to where `rerun` ended. Returns the relabelled reward cases and
/// whether each was cut short.
fn check(original: &Rollout, rerun: &Rollout, goal: [f64; 2], spec: &ObservationSpec) -> Vec<(RewardCase, bool)> {
    let k = spec.target_offset();
    let mut cases = Vec::new();
    for (t, result) in rerun.results.iter().enumerate() {
        let r = relabel(&original.traces[t], goal, spec, RewardKind::DynamicRpe, &RewardConfig::default())
            .unwrap_or_else(|| panic!("decision {t} not relabelled"));
        let ended_early = rerun.traces[t].periods.len() < original.traces[t].periods.len();
        assert_eq!(r.cut_short, ended_early, "decision {t}: cut short");
        let mut before = original.observations[t].clone();
        before[k..k + TARGET_DIMS].copy_from_slice(&r.target);
        assert_eq!(before, rerun.observations[t], "decision {t}: observation");
        if !r.cut_short {
            // A decision cut short by arrival ends in an observation that was never stored; the
            // learner does not read a terminal transition's next observation.
            let mut after = original.observations[t + 1].clone();
            after[k..k + TARGET_DIMS].copy_from_slice(&r.next_target);
            assert_eq!(after, rerun.observations[t + 1], "decision {t}: next observation");
        }
        assert_eq!(r.reward, result.reward, "decision {t}: reward ({:?})", r.case);
        assert_eq!(r.case, result.info.reward_case, "decision {t}");
        assert_eq!(r.terminated, result.terminated, "decision {t}");
        assert_eq!(r.outcome, result.info.outcome, "decision {t}");
        cases.push((r.case, r.cut_short));
    }
    cases
}

#[test]
fn a_relabelled_decision_is_what_the_environment_returns_for_that_goal() {
    for repeat in [1, 5] {
        let mut e = env(repeat);
        let spec = ObservationSpec { max_linear_mps: MAX_LINEAR_MPS, ..ObservationSpec::paper(12) };
        let episode = clear_start(&mut e, repeat);
        let original = rollout(&mut e, &episode, repeat);

        // A goal the robot never comes near: every decision relabelled, all of them approaches
        // or pose penalties.
        let [x, y, yaw] = episode.start;
        let aside = [x + 3.0 * (yaw + 1.5).cos(), y + 3.0 * (yaw + 1.5).sin()];
        let rerun = rollout(&mut e, &EpisodeSpec { goal: aside, ..episode }, repeat);
        assert_eq!(rerun.results.len(), original.results.len());
        let cases = check(&original, &rerun, aside, &spec);
        assert!(cases.iter().all(|c| matches!(c, (RewardCase::Approach | RewardCase::Pose, false))), "{cases:?}");

        // HER's goal: the place reached at the end. With it set, the environment ends at the
        // first control period within the arrival radius; relabelling agrees decision by
        // decision up to there, and the last one is that arrival (cut short where it falls
        // inside a decision).
        let goal = reached(original.traces.last().unwrap()).unwrap();
        let rerun = rollout(&mut e, &EpisodeSpec { goal, ..episode }, repeat);
        assert!(rerun.results.len() < original.results.len(), "the robot drove {MIN_TRAVEL_M} m: it arrives earlier");
        assert_eq!(rerun.results.last().unwrap().info.reward_case, RewardCase::Arrive);
        let cases = check(&original, &rerun, goal, &spec);
        let (case, cut_short) = *cases.last().unwrap();
        assert_eq!(case, RewardCase::Arrive);
        if repeat == 1 {
            assert!(!cut_short, "with one period per decision nothing is cut short");
        }
        // Every decision after it arrives too (the robot starts inside the radius).
        for t in rerun.results.len()..original.results.len() {
            let r =
                relabel(&original.traces[t], goal, &spec, RewardKind::DynamicRpe, &RewardConfig::default()).unwrap();
            assert_eq!((r.case, r.terminated), (RewardCase::Arrive, true), "decision {t}");
        }
    }
}

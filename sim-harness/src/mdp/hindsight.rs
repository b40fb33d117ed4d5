//! Hindsight goal relabelling (HER, Andrychowicz et al. 2017, "future" strategy): a decision
//! stored again as if the episode's goal had been a place the robot reached later.
//!
//! Only O_tgt, the approach and arrival rewards and the termination by arrival depend on the
//! goal. The trajectory, SLAM, the map-point state, the pose judgement of the RPE reward and the
//! collision and loss rules do not: the same actions from the same start give the same frames
//! whatever the goal. So a decision's [`DecisionTrace`] (the poses behind its goal-dependent
//! values at each control period, and its goal-independent facts) is enough to compute exactly
//! what the environment would have returned for another goal. Two cases differ:
//!
//! - The new goal is reached before the decision's last control period (the robot moves a few
//!   millimetres a period, so every goal near the robot's path is): the environment would have
//!   ended the decision there, with an arrival. The relabelled decision is that arrival; its next
//!   observation is the one stored (the decision's end), which the learner never reads, since a
//!   terminal transition's target does not bootstrap.
//! - The episode's own goal ended the decision early and the new goal would not have: the
//!   environment would have gone on, so the decision is not relabelled.

use crate::mdp::env::{DecisionTrace, Outcome, period_outcome};
use crate::mdp::reward::{RewardCase, RewardConfig, RewardKind, pay};
use nalgebra::Point3;
use serde::{Deserialize, Serialize};
use slamnav_runtime::encode::{ObservationSpec, TARGET_DIMS};
use slamnav_util::rng::SplitMix64;

/// The relabelling switch of a method's `[training]` table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HindsightConfig {
    /// Relabelled copies stored per decision (HER's k; its authors found 4 to 8 best).
    pub relabelled_per_decision: u32,
}

/// A decision as it would have been with another goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relabelled {
    /// O_tgt of the decision's observation and of the next one.
    pub target: [f32; TARGET_DIMS],
    pub next_target: [f32; TARGET_DIMS],
    pub reward: f64,
    pub case: RewardCase,
    /// The episode would have ended here (arrival, collision, loss); a time limit is not a
    /// termination (it truncates, and the learner bootstraps through it).
    pub terminated: bool,
    pub outcome: Option<Outcome>,
    /// The goal is reached before the decision's last control period: the environment would
    /// have ended the decision earlier (`next_target` is still the stored end's).
    pub cut_short: bool,
}

/// The decision of `trace` with `goal` (world frame, metres) instead of its episode's goal, or
/// `None` where the episode's own goal ended it before that goal would have.
pub fn relabel(
    trace: &DecisionTrace,
    goal: [f64; 2],
    spec: &ObservationSpec,
    kind: RewardKind,
    config: &RewardConfig,
) -> Option<Relabelled> {
    let last = trace.periods.len().checked_sub(1)?;
    let mut outcome = None;
    let mut end = last;
    for (k, p) in trace.periods.iter().enumerate() {
        outcome = period_outcome(p, goal, config, trace.slam_rules);
        if outcome.is_some() {
            // Only an arrival can come before the last period: every other end ended the
            // decision where it happened.
            if k < last && outcome != Some(Outcome::Success) {
                return None;
            }
            end = k;
            break;
        }
    }
    // Ended before its decision period by the episode's own goal: with this one it would have
    // gone on.
    if outcome.is_none() && trace.periods.len() < trace.repeat as usize {
        return None;
    }
    let facts = trace.facts(goal, end, outcome);
    let (reward, case) = pay(kind, config, &facts, trace.pose_bad);
    let goal3 = Point3::new(goal[0], goal[1], 0.0);
    Some(Relabelled {
        target: spec.target(&trace.start_policy_pose, &goal3),
        next_target: spec.target(&trace.periods[last].policy_pose, &goal3),
        reward,
        case,
        terminated: outcome.is_some() && outcome != Some(Outcome::Timeout),
        outcome,
        cut_short: end < last,
    })
}

/// The place reached at the end of a decision: the goal HER's "future" strategy relabels with.
pub fn reached(trace: &DecisionTrace) -> Option<[f64; 2]> {
    trace.periods.last().map(|p| p.true_xy)
}

/// One stored decision of a running episode.
#[derive(Debug, Clone)]
pub struct Stored {
    pub observation: Vec<f32>,
    pub action: [f32; 2],
    pub next_observation: Vec<f32>,
    pub trace: DecisionTrace,
}

/// A relabelled copy ready for the replay buffer.
#[derive(Debug, Clone)]
pub struct RelabelledTransition {
    pub observation: Vec<f32>,
    pub action: [f32; 2],
    pub reward: f32,
    pub next_observation: Vec<f32>,
    pub terminated: bool,
    pub case: RewardCase,
}

/// HER's "future" strategy over one finished episode: for every decision, `k` goals drawn
/// uniformly from the places reached at the end of that decision or a later one, each stored
/// as the environment would have returned it (decisions that goal would have ended at another
/// control period are skipped).
pub fn future_copies(
    episode: &[Stored],
    k: u32,
    spec: &ObservationSpec,
    kind: RewardKind,
    config: &RewardConfig,
    rng: &mut SplitMix64,
) -> Vec<RelabelledTransition> {
    let offset = spec.target_offset();
    let mut out = Vec::new();
    for (t, d) in episode.iter().enumerate() {
        for _ in 0..k {
            let f = t + rng.below((episode.len() - t) as u64) as usize;
            let Some(goal) = reached(&episode[f].trace) else { continue };
            let Some(r) = relabel(&d.trace, goal, spec, kind, config) else { continue };
            let mut observation = d.observation.clone();
            observation[offset..offset + TARGET_DIMS].copy_from_slice(&r.target);
            let mut next_observation = d.next_observation.clone();
            next_observation[offset..offset + TARGET_DIMS].copy_from_slice(&r.next_target);
            out.push(RelabelledTransition {
                observation,
                action: d.action,
                reward: r.reward as f32,
                next_observation,
                terminated: r.terminated,
                case: r.case,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mdp::env::PeriodTrace;
    use nalgebra::{Isometry3, Vector3};

    fn at(x: f64, y: f64) -> PeriodTrace {
        PeriodTrace {
            policy_pose: Isometry3::new(Vector3::new(x, y, 0.0), Vector3::zeros()),
            slam_xy: [x, y],
            true_xy: [x, y],
            collided: false,
            lost: false,
            diverged: false,
            timeout: false,
            sensed: true,
            command: slamnav_runtime::io::DriveCommand::ZERO,
        }
    }

    /// A decision of `n` periods along x from `x0` in steps of `dx`.
    fn decision(x0: f64, dx: f64, n: usize, repeat: u32) -> DecisionTrace {
        DecisionTrace {
            start_policy_pose: Isometry3::new(Vector3::new(x0, 0.0, 0.0), Vector3::zeros()),
            start_slam_xy: [x0, 0.0],
            periods: (1..=n).map(|k| at(x0 + dx * k as f64, 0.0)).collect(),
            repeat,
            ..DecisionTrace::default()
        }
    }

    const KIND: RewardKind = RewardKind::DynamicRpe;

    #[test]
    fn a_goal_reached_at_the_decisions_end_pays_arrival_and_ends_the_episode() {
        let c = RewardConfig::default();
        // 0.45 m short of it at the last period, 0.55 m at the one before.
        let r = relabel(&decision(0.0, 0.1, 5, 5), [0.95, 0.0], &ObservationSpec::paper(12), KIND, &c).unwrap();
        assert_eq!((r.case, r.reward, r.terminated), (RewardCase::Arrive, c.arrive, true));
        assert_eq!((r.outcome, r.cut_short), (Some(Outcome::Success), false));
    }

    #[test]
    fn a_goal_not_reached_pays_the_approach_to_it() {
        let c = RewardConfig::default();
        let r = relabel(&decision(0.0, 0.1, 5, 5), [3.0, 0.0], &ObservationSpec::paper(12), KIND, &c).unwrap();
        assert_eq!(r.case, RewardCase::Approach);
        assert!((r.reward - c.approach_scale * 0.5).abs() < 1e-9, "{}", r.reward);
        assert!(!r.terminated);
        // O_tgt: 3 m ahead at the start, 2.5 m at the end, straight ahead.
        assert!((r.target[0] - 0.6).abs() < 1e-6 && (r.next_target[0] - 0.5).abs() < 1e-6);
        assert_eq!(r.target[1], 0.0);
    }

    #[test]
    fn a_goal_reached_mid_way_is_an_arrival_there() {
        // Within 0.5 m of (0.45, 0.0) from the first period on: the environment would have ended
        // the decision there, with an arrival.
        let c = RewardConfig::default();
        let r = relabel(&decision(0.0, 0.1, 5, 5), [0.45, 0.0], &ObservationSpec::paper(12), KIND, &c).unwrap();
        assert_eq!((r.case, r.terminated, r.cut_short), (RewardCase::Arrive, true, true));
        // A collision after the arrival's period does not count: the episode had ended.
        let mut crashed = decision(0.0, 0.1, 5, 5);
        crashed.periods[4].collided = true;
        let r = relabel(&crashed, [0.45, 0.0], &ObservationSpec::paper(12), KIND, &c).unwrap();
        assert_eq!((r.case, r.outcome), (RewardCase::Arrive, Some(Outcome::Success)));
    }

    #[test]
    fn a_decision_cut_short_by_its_own_goal_is_not_relabelled_with_one_it_does_not_reach() {
        let c = RewardConfig::default();
        // Three periods of five: the episode's goal ended it; a goal far away would not have.
        assert!(relabel(&decision(0.0, 0.1, 3, 5), [3.0, 0.0], &ObservationSpec::paper(12), KIND, &c).is_none());
        // A collision at the same period ends it whatever the goal.
        let mut crashed = decision(0.0, 0.1, 3, 5);
        crashed.periods[2].collided = true;
        let r = relabel(&crashed, [3.0, 0.0], &ObservationSpec::paper(12), KIND, &c).unwrap();
        assert_eq!((r.case, r.terminated), (RewardCase::Collision, true));
    }

    #[test]
    fn the_pose_judgement_and_a_loss_stay_what_they_were() {
        let c = RewardConfig::default();
        let mut bad = decision(0.0, 0.1, 5, 5);
        bad.pose_bad = true;
        let r = relabel(&bad, [3.0, 0.0], &ObservationSpec::paper(12), KIND, &c).unwrap();
        assert_eq!((r.case, r.reward), (RewardCase::Pose, c.pose));
        let mut lost = decision(0.0, 0.1, 5, 5);
        lost.periods[4].lost = true;
        let r = relabel(&lost, [3.0, 0.0], &ObservationSpec::paper(12), KIND, &c).unwrap();
        assert_eq!((r.case, r.terminated, r.outcome), (RewardCase::Lost, true, Some(Outcome::SlamLost)));
        // Arrival comes first, as in the environment.
        let r = relabel(&lost, [0.95, 0.0], &ObservationSpec::paper(12), KIND, &c).unwrap();
        assert_eq!((r.case, r.cut_short), (RewardCase::Arrive, false));
    }

    #[test]
    fn future_goals_come_from_the_same_decision_or_later_ones() {
        let spec = ObservationSpec::naive();
        let c = RewardConfig::default();
        let dims = spec.dims();
        let episode: Vec<Stored> = (0..6)
            .map(|t| Stored {
                observation: vec![0.0; dims],
                action: [0.5, 0.0],
                next_observation: vec![0.0; dims],
                trace: decision(0.5 * t as f64, 0.1, 5, 5),
            })
            .collect();
        let copies = future_copies(&episode, 4, &spec, KIND, &c, &mut SplitMix64::new(3));
        assert!(!copies.is_empty());
        for copy in &copies {
            // Every goal lies at or ahead of the decision's end: distance ahead, never behind.
            let k = spec.target_offset();
            assert!(copy.next_observation[k + 1].abs() < 1e-6, "bearing {}", copy.next_observation[k + 1]);
        }
        // The last decision can only be relabelled with its own end: an arrival, every time (at
        // its first period, 0.4 m short of the end).
        let last = future_copies(&episode[5..], 4, &spec, KIND, &c, &mut SplitMix64::new(3));
        assert_eq!(last.len(), 4);
        assert!(last.iter().all(|c| c.case == RewardCase::Arrive && c.terminated));
    }
}

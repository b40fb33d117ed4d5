//! `slamnav-sim reward-audit`: which case of eq. 7 pays each decision, and how much, for a
//! controller driving a method's environment — how often the RPE penalty fires when the robot
//! stands still, drives greedily or follows a policy. A decision is what the learner stores as
//! one transition: `episode.action_repeat` control periods rewarded once (docs/mdp.md).

use crate::SimError;
use crate::baseline::{GreedyConfig, GreedyController};
use crate::eval::{Controller, PolicyController};
use crate::mdp::env::Outcome;
use crate::mdp::reward::RewardCase;
use crate::method::MethodConfig;
use serde::Serialize;
use slamnav_runtime::policy::FrozenActor;
use slamnav_world::EpisodeSpec;

/// Who drives.
pub enum AuditController {
    /// Zero speed and turn rate every period.
    Still,
    /// The greedy go-to-goal controller of `baseline`.
    Greedy,
    /// A frozen policy.
    Policy(Box<FrozenActor>),
}

struct Still;

impl Controller for Still {
    fn reset(&mut self) {}
    fn act(&mut self, _observation: &[f32]) -> [f32; 2] {
        // a₀ = −1 is zero forward speed.
        [-1.0, 0.0]
    }
}

/// Count and reward sum of one case.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct CaseTotal {
    pub decisions: u64,
    pub share: f64,
    pub reward: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct AuditReport {
    pub world: String,
    pub controller: String,
    pub episodes: usize,
    pub decisions: u64,
    /// Control periods the decisions held their actions for.
    pub periods: u64,
    pub arrive: CaseTotal,
    pub collision: CaseTotal,
    pub pose: CaseTotal,
    pub lost: CaseTotal,
    pub approach: CaseTotal,
    pub mean_return: f64,
    /// Per-decision RPE quantiles (metres): p50, p90, p99, max.
    pub rpe_m: [f64; 4],
    pub outcomes: Vec<Outcome>,
}

/// Drives `episodes` of the method's environment at the preset's decision period, the way
/// training steps it.
pub fn run(
    method: &MethodConfig,
    controller: AuditController,
    episodes: &[EpisodeSpec],
) -> Result<AuditReport, SimError> {
    let mut env = method.environment()?;
    let spec = method.observation_spec();
    let (name, mut c): (&str, Box<dyn Controller>) = match controller {
        AuditController::Still => ("still", Box::new(Still)),
        AuditController::Greedy => ("greedy", Box::new(GreedyController::new(&spec, GreedyConfig::default()))),
        AuditController::Policy(actor) => ("policy", Box::new(PolicyController(*actor))),
    };
    let mut totals = [CaseTotal::default(); 5];
    let mut rpes = Vec::new();
    let mut outcomes = Vec::new();
    let mut total_return = 0.0;
    let mut periods = 0u64;
    for ep in episodes {
        c.reset();
        let mut obs = env.reset(ep).to_vec();
        loop {
            let r = env.step(c.act(&obs));
            let k = match r.info.reward_case {
                RewardCase::Arrive => 0,
                RewardCase::Collision => 1,
                RewardCase::Pose => 2,
                RewardCase::Lost => 3,
                RewardCase::Approach => 4,
            };
            totals[k].decisions += 1;
            totals[k].reward += r.reward;
            total_return += r.reward;
            if let Some(e) = r.info.rpe_m {
                rpes.push(e);
            }
            if let Some(o) = r.info.outcome {
                outcomes.push(o);
                periods += u64::from(r.info.step);
                break;
            }
            obs.copy_from_slice(env.observation());
        }
    }
    let decisions: u64 = totals.iter().map(|t| t.decisions).sum();
    for t in &mut totals {
        t.share = t.decisions as f64 / decisions.max(1) as f64;
    }
    rpes.sort_by(f64::total_cmp);
    let q = |p: f64| rpes.get(((rpes.len().saturating_sub(1)) as f64 * p) as usize).copied().unwrap_or(0.0);
    Ok(AuditReport {
        world: method.world.clone(),
        controller: name.into(),
        episodes: episodes.len(),
        decisions,
        periods,
        arrive: totals[0],
        collision: totals[1],
        pose: totals[2],
        lost: totals[3],
        approach: totals[4],
        mean_return: total_return / episodes.len().max(1) as f64,
        rpe_m: [q(0.5), q(0.9), q(0.99), q(1.0)],
        outcomes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gallery_method(max_steps: u32) -> MethodConfig {
        let text = format!(
            "method = \"ours-24\"\nworld = \"gallery\"\npose_source = \"slam\"\n[observation]\nvariant = \"full\"\n\
             [reward]\nkind = \"dynamic-rpe\"\n[episode]\nmax_steps = {max_steps}\naction_repeat = 3\n"
        );
        toml::from_str(&text).unwrap()
    }

    #[test]
    fn standing_still_earns_no_approach_and_every_decision_is_counted() {
        let ep = EpisodeSpec { seed: 1, start: [1.2, 1.0, 0.0], goal: [2.4, 1.0] };
        let r = run(&gallery_method(60), AuditController::Still, &[ep]).unwrap();
        assert_eq!((r.decisions, r.periods), (20, 60), "a decision holds 3 periods");
        assert_eq!(r.outcomes, vec![Outcome::Timeout]);
        let shares = r.arrive.share + r.collision.share + r.pose.share + r.lost.share + r.approach.share;
        assert!((shares - 1.0).abs() < 1e-9);
        assert!(r.approach.reward.abs() < 1.0, "no motion, no approach: {}", r.approach.reward);
        assert_eq!(r.pose.reward, -5.0 * r.pose.decisions as f64, "one penalty per decision at most");
    }

    #[test]
    fn greedy_driving_towards_a_near_goal_earns_approach() {
        let ep = EpisodeSpec { seed: 1, start: [1.2, 1.0, 0.0], goal: [2.4, 1.0] };
        let r = run(&gallery_method(400), AuditController::Greedy, &[ep]).unwrap();
        assert!(r.approach.reward > 30.0, "0.7 m of approach at c_r = 100: {}", r.approach.reward);
        assert_eq!(r.outcomes, vec![Outcome::Success]);
        assert_eq!(r.arrive.decisions, 1);
    }
}

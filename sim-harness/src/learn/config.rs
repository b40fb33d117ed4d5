//! The learner and run settings of a method preset's `[training]` table: budget, parallel
//! environments, exploration and warm-up schedules, the goal curriculum, evaluation and
//! checkpoint intervals. Every schedule reads the run's global control-period count.

use crate::SimError;
use crate::learn::td3::Td3Config;
use crate::mdp::hindsight::HindsightConfig;
use serde::{Deserialize, Serialize};
use slamnav_world::SamplerConfig;

/// A value whose warm-up spread is below this is scaled by at most 1 / 0.05 = 20 (encoder units,
/// most of which span [0, 1]).
const DEFAULT_OBSERVATION_STD_FLOOR: f64 = 0.05;
/// Most relabelled copies per decision: beyond HER's tested range, and each copy is a replay row.
const MAX_RELABELLED_PER_DECISION: u32 = 16;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainingConfig {
    /// Environment steps over all environments.
    pub total_steps: u64,
    /// Parallel environments (one thread each).
    pub envs: usize,
    pub seed: u64,
    /// Uniformly random actions before the first update.
    pub warmup_steps: u64,
    pub buffer_capacity: usize,
    /// Gradient updates per agent decision, i.e. per environment step (one decision holds its
    /// action for `episode.action_repeat` control periods).
    pub updates_per_step: f64,
    /// Gaussian exploration σ, decayed linearly from start to end over `exploration_decay_steps`.
    pub exploration_noise_start: f64,
    pub exploration_noise_end: f64,
    pub exploration_decay_steps: u64,
    pub checkpoint_every_steps: u64,
    pub eval_every_steps: u64,
    /// Episodes of the world's fixed validation set used by evaluations during training (the
    /// snapshots are chosen on them; 100 by the evaluation protocol, docs/evaluation.md).
    pub eval_episodes: usize,
    /// The validation set those evaluations use, as a file (made with `slamnav-sim episodes
    /// --split validation`; a path relative to the working directory, like a world file's);
    /// the world's committed validation set when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation_set: Option<std::path::PathBuf>,
    /// Goal-distance curriculum for training episodes; off when absent. Evaluation always uses
    /// the fixed set (the full 1–5 m band).
    pub goal_curriculum: Option<GoalCurriculum>,
    /// Time limit of training episodes, control periods; `episode.max_steps` when absent.
    /// Evaluations keep `episode.max_steps` (the paper's 3000). A policy that has learned to
    /// creep spends 3000 periods per episode, so a 50 k-step run sees few dozen starts and
    /// goals; a shorter limit (truncated, not terminal: the critic still bootstraps) shows it
    /// more of them for the same budget.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_episode_steps: Option<u32>,
    /// Standardise each observation value for the networks, with statistics fitted on the
    /// warm-up experience and then frozen (`learn::normalize`); export writes them as a
    /// leading linear layer, so the robot's encoder and policy format are unchanged.
    pub normalize_observations: bool,
    /// Smallest standard deviation an observation value is divided by (encoder units).
    pub observation_std_floor: f64,
    /// Run a decision's learner updates while the environments step the next decision, instead
    /// of after it: the two cores work at once, and the actor that acts is one decision older
    /// than without it (the schedule stays fixed, so a run is still reproducible). Updates due
    /// before an evaluation, a checkpoint or the end are run first, so those see the same
    /// networks either way.
    pub overlap_updates: bool,
    /// How the parallel environments take turns (see [`Stepping`]).
    pub stepping: Stepping,
    /// Hindsight goal relabelling (HER, "future" strategy): every finished episode's decisions
    /// are stored again with goals the robot reached later in it (`mdp::hindsight`).
    pub hindsight: Option<HindsightConfig>,
    /// Who acts during the warm-up: uniform random actions (unset), or a hand-written
    /// controller reading the same observation (`greedy`, or `aware` for the map-point state),
    /// so that the replay buffer starts with arrivals in it.
    pub warmup_controller: Option<WarmupController>,
    pub learner: Td3Config,
}

/// A hand-written controller for the warm-up (`baseline`'s controllers, on the method's own
/// observation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WarmupController {
    /// Head for the goal, turn away from near depth returns.
    Greedy,
    /// Greedy steered by the map-point state (needs the full observation).
    Aware,
}

/// How the trainer steps its parallel environments. Both are reproducible: the order in which
/// results are stored, updates run and actions chosen is fixed, not a race.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stepping {
    /// Every environment steps, all results are stored, the learner updates, then every
    /// environment gets its next action: the fastest waits for the slowest.
    #[default]
    LockStep,
    /// The environments take turns: environment i's result is stored, the learner runs the
    /// updates it earned, and i gets its next action at once, while the others keep stepping.
    /// No barrier, and the learner's updates run beside the other environments' steps.
    RoundRobin,
}

/// Training goals start near and move out to the full band: paper §4.1 reports that early
/// training saw "relatively simple" episodes where a direct path sufficed, and at ≤ 6 mm per
/// step a far goal is hundreds of steps of reward-free wandering for an untrained actor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalCurriculum {
    /// Largest start–goal distance at step 0, metres (the sampler's minimum stays).
    pub start_max_goal_m: f64,
    /// Steps over which the largest distance grows linearly to the sampler's full band.
    pub ramp_steps: u64,
}

impl GoalCurriculum {
    /// The sampler rules at a global training step.
    pub fn sampler_at(&self, step: u64) -> SamplerConfig {
        let full = SamplerConfig::default();
        let f = (step as f64 / self.ramp_steps.max(1) as f64).min(1.0);
        SamplerConfig { max_goal_m: self.start_max_goal_m + (full.max_goal_m - self.start_max_goal_m) * f, ..full }
    }
}

impl Default for TrainingConfig {
    fn default() -> Self {
        Self {
            total_steps: 300_000,
            envs: 2,
            seed: 0,
            warmup_steps: 5_000,
            buffer_capacity: 300_000,
            updates_per_step: 0.25,
            exploration_noise_start: 0.5,
            exploration_noise_end: 0.1,
            exploration_decay_steps: 150_000,
            checkpoint_every_steps: 10_000,
            eval_every_steps: 25_000,
            eval_episodes: 100,
            validation_set: None,
            goal_curriculum: None,
            max_episode_steps: None,
            normalize_observations: false,
            observation_std_floor: DEFAULT_OBSERVATION_STD_FLOOR,
            overlap_updates: false,
            stepping: Stepping::LockStep,
            hindsight: None,
            warmup_controller: None,
            learner: Td3Config::default(),
        }
    }
}

impl TrainingConfig {
    pub fn validate(&self, file: &str) -> Result<(), SimError> {
        let bad = |field: &str, reason: String| SimError::Invalid(format!("{file}: training.{field}: {reason}"));
        if self.envs == 0 || self.envs > 64 {
            return Err(bad("envs", format!("must be 1–64, got {}", self.envs)));
        }
        if !(self.updates_per_step.is_finite() && self.updates_per_step >= 0.0 && self.updates_per_step <= 16.0) {
            return Err(bad("updates_per_step", format!("must be in [0, 16], got {}", self.updates_per_step)));
        }
        if self.buffer_capacity < self.learner.batch_size {
            return Err(bad("buffer_capacity", "must hold at least one batch".into()));
        }
        for (f, v) in [
            ("exploration_noise_start", self.exploration_noise_start),
            ("exploration_noise_end", self.exploration_noise_end),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(f, format!("must be ≥ 0, got {v}")));
            }
        }
        if let Some(c) = &self.goal_curriculum {
            let full = SamplerConfig::default();
            if !(c.start_max_goal_m.is_finite()
                && c.start_max_goal_m > full.min_goal_m
                && c.start_max_goal_m <= full.max_goal_m)
            {
                return Err(bad(
                    "goal_curriculum.start_max_goal_m",
                    format!("must be in ({}, {}] m, got {}", full.min_goal_m, full.max_goal_m, c.start_max_goal_m),
                ));
            }
        }
        if let Some(h) = &self.hindsight
            && !(1..=MAX_RELABELLED_PER_DECISION).contains(&h.relabelled_per_decision)
        {
            return Err(bad(
                "hindsight.relabelled_per_decision",
                format!("must be 1–{MAX_RELABELLED_PER_DECISION}, got {}", h.relabelled_per_decision),
            ));
        }
        if self.max_episode_steps == Some(0) {
            return Err(bad("max_episode_steps", "must be ≥ 1 control period".into()));
        }
        if !(self.observation_std_floor.is_finite() && self.observation_std_floor > 0.0) {
            return Err(bad("observation_std_floor", format!("must be > 0, got {}", self.observation_std_floor)));
        }
        if self.checkpoint_every_steps == 0 || self.eval_every_steps == 0 || self.eval_episodes == 0 {
            return Err(bad("checkpoint_every_steps", "intervals and eval_episodes must be ≥ 1".into()));
        }
        self.learner.validate(file)
    }

    /// What a run of this configuration holds in memory, bytes (f64: a mistyped size must
    /// not overflow the estimate that refuses it): the replay buffer (observation, next
    /// observation, action, reward, terminal per transition, f32) and the networks (actor and
    /// two critics, each with its target, its gradient and Adam's two moments).
    pub fn memory_estimate(&self, obs_dims: usize, act_dims: usize) -> MemoryEstimate {
        const F32_BYTES: f64 = 4.0;
        /// Parameters, target, gradient and Adam's first and second moments.
        const COPIES_PER_PARAMETER: f64 = 5.0;
        let params = |inputs: usize, hidden: &[usize], outputs: usize| -> f64 {
            let mut widths = vec![inputs as f64];
            widths.extend(hidden.iter().map(|&h| h as f64));
            widths.push(outputs as f64);
            widths.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
        };
        let per_transition = (2 * obs_dims + act_dims + 2) as f64;
        let replay = self.buffer_capacity as f64 * per_transition * F32_BYTES;
        let actor = params(obs_dims, &self.learner.actor_hidden, act_dims);
        let critic = params(obs_dims + act_dims, &self.learner.critic_hidden, 1);
        let networks = (actor + 2.0 * critic) * COPIES_PER_PARAMETER * F32_BYTES;
        MemoryEstimate { replay_bytes: replay, network_bytes: networks }
    }

    pub(crate) fn noise_at(&self, step: u64) -> f64 {
        let f = (step as f64 / self.exploration_decay_steps.max(1) as f64).min(1.0);
        self.exploration_noise_start + (self.exploration_noise_end - self.exploration_noise_start) * f
    }
}

/// [`TrainingConfig::memory_estimate`]'s answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryEstimate {
    pub replay_bytes: f64,
    pub network_bytes: f64,
}

impl MemoryEstimate {
    pub fn total_bytes(&self) -> f64 {
        self.replay_bytes + self.network_bytes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The estimate counted by hand for a small learner: 1000 transitions of 2 × 10 + 2 + 2
    /// floats; actor 10-4-2 (54 parameters), critics 12-4-1 (57 each), five copies of each.
    #[test]
    fn the_memory_estimate_counts_the_buffer_and_every_copy_of_the_networks() {
        let mut t = TrainingConfig { buffer_capacity: 1000, ..TrainingConfig::default() };
        t.learner.actor_hidden = vec![4];
        t.learner.critic_hidden = vec![4];
        let e = t.memory_estimate(10, 2);
        assert_eq!(e.replay_bytes, 1000.0 * 24.0 * 4.0);
        assert_eq!(e.network_bytes, (54.0 + 2.0 * 57.0) * 5.0 * 4.0);
        // A mistyped size is estimated, not overflowed.
        t.buffer_capacity = usize::MAX;
        t.learner.actor_hidden = vec![100_000_000];
        assert!(t.memory_estimate(10, 2).total_bytes() > 1e20);
    }
}

//! DDPG with TD3's three fixes, each switchable (paper §3.4 uses target networks and a second
//! critic): clipped double-Q targets, target-policy smoothing, delayed actor updates.

use crate::SimError;
use crate::learn::checkpoint::{self, NETWORKS_FILE};
use crate::learn::mlp::{Adam, DenseWeights, Mlp, OutputActivation, Tape};
use crate::learn::normalize::ObsNormalizer;
use crate::learn::replay::Batch;
use gemm::Parallelism;
use serde::{Deserialize, Serialize};
use slamnav_util::rng::SplitMix64;
use std::path::Path;

/// Learner settings (defaults: the paper's networks, TD3's published constants).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Td3Config {
    /// Hidden widths of the actor (paper: 3 × 512).
    pub actor_hidden: Vec<usize>,
    /// Hidden widths of the critic; the action joins after the first (paper: 512, 512).
    pub critic_hidden: Vec<usize>,
    pub actor_lr: f64,
    pub critic_lr: f64,
    pub gamma: f64,
    /// Polyak factor of the target networks.
    pub tau: f64,
    pub batch_size: usize,
    /// Clipped double-Q: the target uses the smaller of two critics (off: one critic, DDPG).
    pub twin_critics: bool,
    /// Target-policy smoothing noise σ and clip, in action units (σ = 0 switches it off).
    pub target_noise: f64,
    pub target_noise_clip: f64,
    /// Critic updates per actor (and target) update; 1 is DDPG.
    pub policy_delay: u32,
    /// Weight of mean(u²) on the actor's pre-tanh outputs u in the actor loss. Without it the
    /// actor can saturate (|u| ≫ 1) where tanh's gradient vanishes and never leave: on the
    /// navigation task early critics rate "do not move" best, the linear-speed output pins at
    /// −1 and stays there after the critic has learned better. 0 is plain TD3.
    pub preactivation_penalty: f64,
    /// LayerNorm (no gain or bias) on the critics' hidden layers. It bounds how strongly a few
    /// inputs can drive Q, which is what memorising replayed transitions through η(M) needs;
    /// parameter-free, so the weights, the checkpoint layout and the exported actor do not
    /// change with it.
    pub critic_layer_norm: bool,
    /// Threads of an update. With 2 or more, the two critics (their targets, their forward
    /// and backward passes, their Adam steps) run side by side, each product on one thread;
    /// the products of the target actor and of the actor's step, which have nothing beside
    /// them, are split across the threads (docs/training.md, "The learner's implementation").
    pub threads: usize,
}

impl Default for Td3Config {
    fn default() -> Self {
        Self {
            actor_hidden: vec![512, 512, 512],
            critic_hidden: vec![512, 512],
            actor_lr: 1e-4,
            critic_lr: 1e-3,
            gamma: 0.99,
            tau: 0.005,
            batch_size: 256,
            twin_critics: true,
            target_noise: 0.2,
            target_noise_clip: 0.5,
            policy_delay: 2,
            preactivation_penalty: 0.01,
            critic_layer_norm: false,
            threads: 1,
        }
    }
}

impl Td3Config {
    pub fn validate(&self, file: &str) -> Result<(), SimError> {
        let bad = |field: &str, reason: String| SimError::Invalid(format!("{file}: learner.{field}: {reason}"));
        if self.actor_hidden.is_empty() || self.actor_hidden.contains(&0) {
            return Err(bad("actor_hidden", "needs at least one layer, every width ≥ 1".into()));
        }
        if self.critic_hidden.is_empty() || self.critic_hidden.contains(&0) {
            return Err(bad("critic_hidden", "needs at least one layer, every width ≥ 1".into()));
        }
        for (f, v) in [("actor_lr", self.actor_lr), ("critic_lr", self.critic_lr)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(f, format!("must be > 0, got {v}")));
            }
        }
        for (f, v) in [("gamma", self.gamma), ("tau", self.tau)] {
            if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                return Err(bad(f, format!("must be in (0, 1], got {v}")));
            }
        }
        if self.threads == 0 {
            return Err(bad("threads", "must be ≥ 1".into()));
        }
        if self.batch_size == 0 || self.policy_delay == 0 {
            return Err(bad("batch_size", "batch_size and policy_delay must be ≥ 1".into()));
        }
        if !(self.preactivation_penalty.is_finite() && self.preactivation_penalty >= 0.0) {
            return Err(bad("preactivation_penalty", format!("must be ≥ 0, got {}", self.preactivation_penalty)));
        }
        if !(self.target_noise >= 0.0 && self.target_noise_clip >= 0.0) {
            return Err(bad("target_noise", "noise and its clip must be ≥ 0".into()));
        }
        Ok(())
    }
}

/// Losses of one update (the actor's only on updates that moved it).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct UpdateStats {
    pub critic_loss: f32,
    pub actor_loss: Option<f32>,
    pub mean_q: f32,
}

/// File of the Adam moments inside a checkpoint folder.
pub const OPTIMIZER_FILE: &str = "optimizer.safetensors";
/// What a checkpoint of the earlier, burn-based learner holds instead of [`OPTIMIZER_FILE`].
const OLD_OPTIMIZER_FILE: &str = "actor_optimizer.bpk";
/// Stream of the target-policy smoothing noise, derived from the learner's seed.
pub const NOISE_STREAM: u64 = 0x7D3;
/// The critic networks' names in checkpoints, in order.
const CRITIC_NAMES: [&str; 2] = ["q1", "q2"];

/// The buffers of one update, allocated once per batch size.
#[derive(Default)]
struct Workspace {
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    next_act: Vec<f32>,
    target_q: Vec<f32>,
    y: Vec<f32>,
    d_q: [Vec<f32>; 2],
    d_action: Vec<f32>,
    d_actor_pre: Vec<f32>,
    actor_target_tape: Tape,
    critic_target_tapes: [Tape; 2],
    critic_tapes: [Tape; 2],
    actor_tape: Tape,
    actor_critic_tape: Tape,
    critic_grads: [Vec<DenseWeights>; 2],
    actor_grads: Vec<DenseWeights>,
}

/// The TD3 learner: actor, twin critics, their targets and Adam moments, on [`Mlp`]s.
pub struct Td3 {
    config: Td3Config,
    obs_dims: usize,
    act_dims: usize,
    actor: Mlp,
    actor_target: Mlp,
    critics: [Mlp; 2],
    critics_target: [Mlp; 2],
    actor_adam: Adam,
    critic_adam: [Adam; 2],
    updates: u64,
    rng: SplitMix64,
    /// Input standardisation applied before every network; `None` feeds raw observations.
    normalizer: Option<ObsNormalizer>,
    work: Workspace,
}

/// A matrix product on the calling thread (see [`Td3Config::threads`]).
const PRODUCTS: Parallelism = Parallelism::None;

/// Runs `a` and `b` side by side on the thread pool when `split`, else one after the other.
fn both<A: FnOnce() -> RA + Send, B: FnOnce() -> RB + Send, RA: Send, RB: Send>(split: bool, a: A, b: B) -> (RA, RB) {
    if split { rayon::join(a, b) } else { (a(), b()) }
}

/// One critic's forward and backward pass on the batch: its loss mean (Q − y)² and mean Q,
/// with the gradient of that loss in `grads`.
#[allow(clippy::too_many_arguments)]
fn critic_pass(
    critic: &Mlp,
    tape: &mut Tape,
    grads: &mut [DenseWeights],
    d_q: &mut Vec<f32>,
    obs: &[f32],
    actions: &[f32],
    y: &[f32],
    rows: usize,
    par: Parallelism,
) -> (f32, f32) {
    critic.forward(tape, obs, Some(actions), rows, par);
    let q = tape.output();
    let n = rows as f32;
    let mean_q = q.iter().sum::<f32>() / n;
    let loss = q.iter().zip(y).map(|(q, y)| (q - y) * (q - y)).sum::<f32>() / n;
    d_q.clear();
    d_q.extend(q.iter().zip(y).map(|(q, y)| 2.0 * (q - y) / n));
    critic.backward(tape, d_q, Some(grads), par);
    (loss, mean_q)
}

/// Widths of a network: its inputs, its hidden layers, its outputs.
fn layer_sizes(inputs: usize, hidden: &[usize], outputs: usize) -> Vec<usize> {
    let mut sizes = vec![inputs];
    sizes.extend_from_slice(hidden);
    sizes.push(outputs);
    sizes
}

/// The actor as a network of these layers: observation → hidden ReLU layers → tanh action in
/// [−1, 1]^k. What the learner trains and what export checks a frozen policy against.
pub fn actor_network(layers: Vec<DenseWeights>) -> Mlp {
    Mlp { layers, output: OutputActivation::Tanh, layer_norm: false, join_at: 0 }
}

/// Layer at whose input the critic's action joins: observation → first hidden layer; the
/// action joins its output (the paper's 512 → 514); further ReLU layers; a linear Q.
const CRITIC_JOIN_LAYER: usize = 1;

fn shapes(ws: &[DenseWeights]) -> Vec<(usize, usize)> {
    ws.iter().map(|w| (w.inputs, w.outputs)).collect()
}

impl Td3 {
    pub fn new(config: Td3Config, obs_dims: usize, act_dims: usize, seed: u64) -> Self {
        let mut init = SplitMix64::derive(seed, 0x1417);
        let actor = Mlp::new(
            &layer_sizes(obs_dims, &config.actor_hidden, act_dims),
            0,
            0,
            OutputActivation::Tanh,
            false,
            &mut init,
        );
        let critic = |rng: &mut SplitMix64| {
            Mlp::new(
                &layer_sizes(obs_dims, &config.critic_hidden, 1),
                CRITIC_JOIN_LAYER,
                act_dims,
                OutputActivation::Linear,
                config.critic_layer_norm,
                rng,
            )
        };
        let critics = [critic(&mut init), critic(&mut init)];
        Self {
            actor_adam: Adam::new(&actor),
            critic_adam: [Adam::new(&critics[0]), Adam::new(&critics[1])],
            actor_target: actor.clone(),
            critics_target: critics.clone(),
            actor,
            critics,
            config,
            obs_dims,
            act_dims,
            updates: 0,
            rng: SplitMix64::derive(seed, NOISE_STREAM),
            normalizer: None,
            work: Workspace::default(),
        }
    }

    pub fn config(&self) -> &Td3Config {
        &self.config
    }

    pub fn updates(&self) -> u64 {
        self.updates
    }

    pub fn normalizer(&self) -> Option<&ObsNormalizer> {
        self.normalizer.as_ref()
    }

    /// Fixes the input standardisation of every network from here on (see `learn::normalize`).
    pub fn set_normalizer(&mut self, normalizer: ObsNormalizer) -> Result<(), SimError> {
        if normalizer.dims() != self.obs_dims {
            return Err(SimError::Invalid(format!(
                "observation normaliser has {} features, the networks {} inputs",
                normalizer.dims(),
                self.obs_dims
            )));
        }
        self.normalizer = Some(normalizer);
        Ok(())
    }

    /// The networks' view of raw observations, standardised when a normaliser is set.
    fn standardise(normalizer: Option<&ObsNormalizer>, raw: &[f32], out: &mut Vec<f32>) {
        out.clear();
        out.extend_from_slice(raw);
        if let Some(n) = normalizer {
            n.apply(out);
        }
    }

    /// Deterministic actions for `rows` observations (row-major), in [−1, 1].
    pub fn act(&self, observations: &[f32], rows: usize) -> Vec<f32> {
        let mut x = Vec::new();
        Self::standardise(self.normalizer.as_ref(), observations, &mut x);
        let mut tape = Tape::default();
        self.actor.forward(&mut tape, &x, None, rows, PRODUCTS);
        tape.output().to_vec()
    }

    /// One gradient step of the critics, and of the actor and targets every `policy_delay`.
    pub fn update(&mut self, batch: &Batch) -> UpdateStats {
        let c = &self.config;
        let (b, a) = (batch.size, self.act_dims);
        let split = c.twin_critics && c.threads > 1;
        // Products outside the critics' side-by-side passes may use every thread.
        let par = crate::learn::mlp::parallelism(c.threads);
        // Inside the side-by-side passes, each product on its thread.
        let inner = if split { PRODUCTS } else { par };
        let w = &mut self.work;
        Self::standardise(self.normalizer.as_ref(), &batch.observations, &mut w.obs);
        Self::standardise(self.normalizer.as_ref(), &batch.next_observations, &mut w.next_obs);
        if w.actor_grads.is_empty() {
            w.actor_grads = self.actor.zeros_like();
            w.critic_grads = [self.critics[0].zeros_like(), self.critics[1].zeros_like()];
        }

        // Target: r + γ (1 − done) min_i Q'_i(s', clip(π'(s') + ε)).
        self.actor_target.forward(&mut w.actor_target_tape, &w.next_obs, None, b, par);
        w.next_act.clear();
        w.next_act.extend_from_slice(w.actor_target_tape.output());
        if c.target_noise > 0.0 {
            let clip = c.target_noise_clip;
            for v in &mut w.next_act {
                let noise = (self.rng.normal() * c.target_noise).clamp(-clip, clip) as f32;
                *v = (*v + noise).clamp(-1.0, 1.0);
            }
        }
        {
            let [t0, t1] = &self.critics_target;
            let [tape0, tape1] = &mut w.critic_target_tapes;
            let (next_obs, next_act) = (&w.next_obs, &w.next_act);
            both(
                split,
                || t0.forward(tape0, next_obs, Some(next_act), b, inner),
                || {
                    if c.twin_critics {
                        t1.forward(tape1, next_obs, Some(next_act), b, inner);
                    }
                },
            );
        }
        w.target_q.clear();
        w.target_q.extend_from_slice(w.critic_target_tapes[0].output());
        if c.twin_critics {
            for (t, &q2) in w.target_q.iter_mut().zip(w.critic_target_tapes[1].output()) {
                *t = t.min(q2);
            }
        }
        let gamma = c.gamma as f32;
        w.y.clear();
        w.y.extend(
            batch
                .rewards
                .iter()
                .zip(&batch.terminals)
                .zip(&w.target_q)
                .map(|((r, done), q)| r + (1.0 - done) * q * gamma),
        );

        // Critics: mean (Q_i − y)², summed over the critics in use.
        let ((loss_1, mean_q), (loss_2, _)) = {
            let [q0, q1] = &self.critics;
            let [tape0, tape1] = &mut w.critic_tapes;
            let [g0, g1] = &mut w.critic_grads;
            let [d0, d1] = &mut w.d_q;
            let (obs, y, actions) = (&w.obs, &w.y, &batch.actions);
            both(
                split,
                || critic_pass(q0, tape0, g0, d0, obs, actions, y, b, inner),
                || if c.twin_critics { critic_pass(q1, tape1, g1, d1, obs, actions, y, b, inner) } else { (0.0, 0.0) },
            )
        };
        let critic_loss = loss_1 + loss_2;
        {
            let [q0, q1] = &mut self.critics;
            let [a0, a1] = &mut self.critic_adam;
            let [g0, g1] = &w.critic_grads;
            let lr = c.critic_lr as f32;
            both(
                split,
                || a0.step(q0, g0, lr),
                || {
                    if c.twin_critics {
                        a1.step(q1, g1, lr);
                    }
                },
            );
        }
        self.updates += 1;

        let mut actor_loss = None;
        if self.updates.is_multiple_of(u64::from(c.policy_delay)) {
            // Actor: −mean Q_1(s, π(s)) + penalty · mean(u²) on the pre-tanh outputs u.
            self.actor.forward(&mut w.actor_tape, &w.obs, None, b, par);
            let critic = &self.critics[0];
            critic.forward(&mut w.actor_critic_tape, &w.obs, Some(w.actor_tape.output()), b, par);
            let q_mean = w.actor_critic_tape.output().iter().sum::<f32>() / b as f32;
            let pre = w.actor_tape.last_pre_activation();
            let penalty = c.preactivation_penalty as f32;
            let n = (b * a) as f32;
            let pre_square_mean = pre.iter().map(|u| u * u).sum::<f32>() / n;
            actor_loss = Some(-q_mean + if penalty > 0.0 { penalty * pre_square_mean } else { 0.0 });
            let d_q = &mut w.d_q[0];
            d_q.clear();
            d_q.resize(b, -1.0 / b as f32);
            critic.backward(&mut w.actor_critic_tape, d_q, None, par);
            critic.join_gradient(&w.actor_critic_tape, &mut w.d_action);
            w.d_actor_pre.clear();
            w.d_actor_pre.extend(
                w.d_action.iter().zip(w.actor_tape.output()).zip(pre).map(|((g, act), u)| {
                    g * (1.0 - act * act) + if penalty > 0.0 { penalty * 2.0 * u / n } else { 0.0 }
                }),
            );
            self.actor.backward(&mut w.actor_tape, &w.d_actor_pre, Some(&mut w.actor_grads), par);
            let tau = c.tau as f32;
            let (actor, actor_target, actor_adam) = (&mut self.actor, &mut self.actor_target, &mut self.actor_adam);
            let (critics_target, critics) = (&mut self.critics_target, &self.critics);
            both(
                split,
                || {
                    actor_adam.step(actor, &w.actor_grads, c.actor_lr as f32);
                    actor_target.polyak_towards(actor, tau);
                },
                || {
                    for (t, o) in critics_target.iter_mut().zip(critics) {
                        t.polyak_towards(o, tau);
                    }
                },
            );
        }
        UpdateStats { critic_loss, actor_loss, mean_q }
    }

    /// The actor's layers as trained (on standardised inputs when a normaliser is set).
    pub fn actor_weights(&self) -> Vec<DenseWeights> {
        self.actor.layers.clone()
    }

    /// Every network's layers by checkpoint name: actor, actor_target, q1, q2, q1_target,
    /// q2_target.
    pub fn networks(&self) -> Vec<(&'static str, &[DenseWeights])> {
        vec![
            ("actor", &self.actor.layers),
            ("actor_target", &self.actor_target.layers),
            ("q1", &self.critics[0].layers),
            ("q2", &self.critics[1].layers),
            ("q1_target", &self.critics_target[0].layers),
            ("q2_target", &self.critics_target[1].layers),
        ]
    }

    /// Writes networks (safetensors), Adam moments (safetensors) and the learner's counters
    /// into `dir`.
    pub fn save(&self, dir: &Path) -> Result<(), SimError> {
        let named = |groups: Vec<(String, &[DenseWeights])>| -> Vec<(String, DenseWeights)> {
            groups
                .into_iter()
                .flat_map(|(prefix, ws)| ws.iter().enumerate().map(move |(i, w)| (format!("{prefix}.{i}"), w.clone())))
                .collect()
        };
        let networks = named(self.networks().into_iter().map(|(n, w)| (n.to_string(), w)).collect());
        let vectors = self.normalizer.as_ref().map(|n| n.tensors().to_vec()).unwrap_or_default();
        checkpoint::write_safetensors(&dir.join(NETWORKS_FILE), &networks, &vectors)?;
        let mut moments = Vec::new();
        for (name, adam) in self.adams() {
            moments.push((format!("adam.{name}.first"), adam.first.as_slice()));
            moments.push((format!("adam.{name}.second"), adam.second.as_slice()));
        }
        checkpoint::write_safetensors(&dir.join(OPTIMIZER_FILE), &named(moments), &[])?;
        let state = serde_json::json!({
            "updates": self.updates,
            "rng_state": self.rng.state(),
            "adam_steps": self.adams().iter().map(|(n, a)| (n.to_string(), a.steps)).collect::<std::collections::BTreeMap<_, _>>(),
        });
        std::fs::write(dir.join("learner.json"), state.to_string())
            .map_err(|source| SimError::Io { path: dir.join("learner.json").display().to_string(), source })
    }

    fn adams(&self) -> [(&'static str, &Adam); 3] {
        [("actor", &self.actor_adam), ("q1", &self.critic_adam[0]), ("q2", &self.critic_adam[1])]
    }

    /// Restores what [`Self::save`] wrote; the config must describe the same networks.
    pub fn load(config: Td3Config, obs_dims: usize, act_dims: usize, dir: &Path) -> Result<Self, SimError> {
        let mut t = Self::new(config, obs_dims, act_dims, 0);
        if !dir.join(OPTIMIZER_FILE).exists() && dir.join(OLD_OPTIMIZER_FILE).exists() {
            return Err(SimError::Invalid(format!(
                "{}: this checkpoint was written by the earlier burn-based learner (its Adam state is in {OLD_OPTIMIZER_FILE}); \
                 it can still be exported, but training cannot resume from it: start the run again",
                dir.display()
            )));
        }
        let tensors = checkpoint::read_safetensors(&dir.join(NETWORKS_FILE))?;
        let moments = checkpoint::read_safetensors(&dir.join(OPTIMIZER_FILE))?;
        let read =
            |tensors: &checkpoint::Tensors, name: &str, like: &[DenseWeights]| -> Result<Vec<DenseWeights>, SimError> {
                let got = checkpoint::layers(tensors, name)
                    .map_err(|e| SimError::Invalid(format!("{}: {e}", dir.display())))?;
                if shapes(&got) != shapes(like) {
                    return Err(SimError::Invalid(format!(
                        "{}: {name} has layers {:?}, the config describes {:?}",
                        dir.display(),
                        shapes(&got),
                        shapes(like)
                    )));
                }
                Ok(got)
            };
        t.actor.layers = read(&tensors, "actor", &t.actor.layers)?;
        t.actor_target.layers = read(&tensors, "actor_target", &t.actor.layers)?;
        for (i, name) in CRITIC_NAMES.iter().enumerate() {
            t.critics[i].layers = read(&tensors, name, &t.critics[i].layers)?;
            t.critics_target[i].layers = read(&tensors, &format!("{name}_target"), &t.critics[i].layers)?;
        }
        t.normalizer = ObsNormalizer::from_tensors(&tensors, obs_dims)
            .map_err(|e| SimError::Invalid(format!("{}: {e}", dir.display())))?;

        let path = dir.join("learner.json");
        let text = std::fs::read_to_string(&path)
            .map_err(|source| SimError::Io { path: path.display().to_string(), source })?;
        #[derive(Deserialize)]
        struct State {
            updates: u64,
            rng_state: u64,
            adam_steps: std::collections::BTreeMap<String, u64>,
        }
        let state: State =
            serde_json::from_str(&text).map_err(|e| SimError::Invalid(format!("{}: {e}", path.display())))?;
        let steps = |name: &str| -> Result<u64, SimError> {
            state
                .adam_steps
                .get(name)
                .copied()
                .ok_or_else(|| SimError::Invalid(format!("{}: adam_steps has no entry for {name}", path.display())))
        };
        let actor_adam = Adam {
            first: read(&moments, "adam.actor.first", &t.actor.layers)?,
            second: read(&moments, "adam.actor.second", &t.actor.layers)?,
            steps: steps("actor")?,
        };
        t.actor_adam = actor_adam;
        for (i, name) in CRITIC_NAMES.iter().enumerate() {
            t.critic_adam[i] = Adam {
                first: read(&moments, &format!("adam.{name}.first"), &t.critics[i].layers)?,
                second: read(&moments, &format!("adam.{name}.second"), &t.critics[i].layers)?,
                steps: steps(name)?,
            };
        }
        t.updates = state.updates;
        t.rng = SplitMix64::new(state.rng_state);
        Ok(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::replay::ReplayBuffer;

    fn small() -> Td3Config {
        Td3Config { actor_hidden: vec![16, 16], critic_hidden: vec![16, 16], batch_size: 8, ..Td3Config::default() }
    }

    fn filled_replay(rows: usize) -> ReplayBuffer {
        let mut rng = SplitMix64::new(3);
        let mut r = ReplayBuffer::new(4, 2, rows);
        for _ in 0..rows {
            let o: Vec<f32> = (0..4).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
            let n: Vec<f32> = (0..4).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
            r.push(&o, &[rng.uniform(-1.0, 1.0) as f32, 0.3], rng.normal() as f32, &n, rng.next_f64() < 0.1);
        }
        r
    }

    fn train(agent: &mut Td3, replay: &ReplayBuffer, rng: &mut SplitMix64, updates: usize) {
        let mut batch = Batch::default();
        for _ in 0..updates {
            replay.sample(8, rng, &mut batch);
            agent.update(&batch);
        }
    }

    #[test]
    fn two_threads_learn_exactly_what_one_does() {
        // Wide enough that the actor's products are split across the threads.
        let config = |threads| Td3Config {
            actor_hidden: vec![256, 256],
            critic_hidden: vec![256, 256],
            batch_size: 128,
            critic_layer_norm: true,
            threads,
            ..Td3Config::default()
        };
        let replay = filled_replay(256);
        let learn = |threads| {
            let mut agent = Td3::new(config(threads), 4, 2, 11);
            let (mut rng, mut batch) = (SplitMix64::new(5), Batch::default());
            for _ in 0..6 {
                replay.sample(128, &mut rng, &mut batch);
                agent.update(&batch);
            }
            agent
        };
        let (one, two) = (learn(1), learn(2));
        for ((name, a), (_, b)) in one.networks().into_iter().zip(two.networks()) {
            assert!(a == b, "{name} differs between 1 and 2 threads");
        }
        assert_eq!(one.actor_adam, two.actor_adam);
        assert_eq!(one.critic_adam, two.critic_adam);
    }

    #[test]
    fn save_and_load_continue_exactly_where_training_stopped() {
        let replay = filled_replay(64);
        let mut straight = Td3::new(small(), 4, 2, 11);
        let mut rng_a = SplitMix64::new(5);
        train(&mut straight, &replay, &mut rng_a, 12);

        let mut first = Td3::new(small(), 4, 2, 11);
        let mut rng_b = SplitMix64::new(5);
        train(&mut first, &replay, &mut rng_b, 6);
        let dir = tempfile::tempdir().unwrap();
        first.save(dir.path()).unwrap();
        drop(first);
        let mut resumed = Td3::load(small(), 4, 2, dir.path()).unwrap();
        assert_eq!(resumed.updates(), 6);
        train(&mut resumed, &replay, &mut rng_b, 6);

        let (a, b) = (straight.actor_weights(), resumed.actor_weights());
        for (la, lb) in a.iter().zip(&b) {
            for (x, y) in la.weight.iter().zip(&lb.weight) {
                assert!((x - y).abs() < 1e-6, "resumed training diverged: {x} vs {y}");
            }
        }
    }

    #[test]
    fn a_normaliser_is_saved_loaded_and_applied_to_every_input() {
        let replay = filled_replay(64);
        let mut agent = Td3::new(small(), 4, 2, 11);
        let rows: Vec<f32> = (0..40).map(|k| (k % 7) as f32 * 0.1 + (k % 4) as f32).collect();
        agent.set_normalizer(ObsNormalizer::fit(&rows, 4, 0.05).unwrap()).unwrap();
        train(&mut agent, &replay, &mut SplitMix64::new(5), 4);
        let dir = tempfile::tempdir().unwrap();
        agent.save(dir.path()).unwrap();
        let loaded = Td3::load(small(), 4, 2, dir.path()).unwrap();
        assert_eq!(loaded.normalizer(), agent.normalizer());

        let raw = [0.3f32, 1.2, -0.4, 2.5, 0.0, 0.7, 0.1, 3.0];
        let mut standardised = raw;
        loaded.normalizer().unwrap().apply(&mut standardised);
        let net = actor_network(loaded.actor_weights());
        assert_eq!(net, loaded.actor, "actor_network describes the actor the learner trains");
        let run = |x: &[f32]| {
            let mut tape = Tape::default();
            net.forward(&mut tape, x, None, 2, Parallelism::None);
            tape.output().to_vec()
        };
        let (on_std, on_raw) = (run(&standardised), run(&raw));
        for (a, b) in agent.act(&raw, 2).iter().zip(&on_std) {
            assert!((a - b).abs() < 1e-6, "agent {a} vs the network on standardised inputs {b}");
        }
        assert!(on_raw.iter().zip(&on_std).any(|(a, b)| (a - b).abs() > 1e-3), "the normaliser changes the input");
        assert!(agent.set_normalizer(ObsNormalizer::fit(&rows[..30], 3, 0.05).unwrap()).is_err());
    }

    #[test]
    fn loading_a_checkpoint_of_other_networks_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        Td3::new(small(), 4, 2, 1).save(dir.path()).unwrap();
        let other = Td3Config { actor_hidden: vec![32, 16], ..small() };
        let e = Td3::load(other, 4, 2, dir.path()).err().unwrap().to_string();
        assert!(e.contains("actor has layers"), "{e}");
    }

    #[test]
    fn critic_learns_a_constant_reward() {
        // Reward 1 everywhere, never terminal: Q → 1/(1−γ) = 2 (fast targets, τ = 0.5).
        let config = Td3Config { gamma: 0.5, critic_lr: 1e-2, tau: 0.5, ..small() };
        let mut agent = Td3::new(config, 4, 2, 2);
        let mut rng = SplitMix64::new(9);
        let mut r = ReplayBuffer::new(4, 2, 64);
        for _ in 0..64 {
            let o: Vec<f32> = (0..4).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
            r.push(&o, &[0.0, 0.0], 1.0, &o, false);
        }
        let mut batch = Batch::default();
        let mut last = UpdateStats::default();
        for _ in 0..400 {
            r.sample(8, &mut rng, &mut batch);
            last = agent.update(&batch);
        }
        assert!((last.mean_q - 2.0).abs() < 0.3, "Q = {} (expected ≈ 2)", last.mean_q);
    }
}

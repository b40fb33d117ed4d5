//! DDPG with TD3's three fixes, each switchable (paper §3.4 uses target networks and a second
//! critic): clipped double-Q targets, target-policy smoothing, delayed actor updates.

use crate::SimError;
use crate::learn::nets::{Actor, Critic, DenseWeights, TwinCritic};
use crate::learn::normalize::ObsNormalizer;
use crate::learn::replay::Batch;
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};
use slamnav_util::rng::SplitMix64;
use std::collections::HashMap;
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
    /// LayerNorm (no gain or bias) on the critics' hidden layers; see [`Critic::layer_norm`].
    pub critic_layer_norm: bool,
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

pub struct Td3 {
    config: Td3Config,
    device: Device,
    obs_dims: usize,
    act_dims: usize,
    actor: Actor,
    actor_target: Actor,
    critics: TwinCritic,
    critics_target: TwinCritic,
    actor_opt: ModuleOptimizer,
    critic_opt: ModuleOptimizer,
    updates: u64,
    rng: SplitMix64,
    /// Input standardisation applied before every network; `None` feeds raw observations.
    normalizer: Option<ObsNormalizer>,
}

fn tensor2(data: &[f32], rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::<2>::from_data(TensorData::new(data.to_vec(), [rows, cols]), device)
}

impl Td3 {
    pub fn new(config: Td3Config, obs_dims: usize, act_dims: usize, seed: u64) -> Self {
        let device = Device::flex().autodiff();
        device.seed(seed);
        let actor = Actor::new(obs_dims, &config.actor_hidden, act_dims, &device, "actor");
        let critics = TwinCritic {
            q1: Critic::new(obs_dims, act_dims, &config.critic_hidden, config.critic_layer_norm, &device, "q1"),
            q2: Critic::new(obs_dims, act_dims, &config.critic_hidden, config.critic_layer_norm, &device, "q2"),
        };
        let actor_target = Actor::from_weights(&actor.weights(), &device, "actor_target").no_grad();
        let critics_target = TwinCritic {
            q1: Critic::from_weights(&critics.q1.weights(), config.critic_layer_norm, &device, "q1_target"),
            q2: Critic::from_weights(&critics.q2.weights(), config.critic_layer_norm, &device, "q2_target"),
        }
        .no_grad();
        Self {
            actor_opt: AdamConfig::new().init(),
            critic_opt: AdamConfig::new().init(),
            config,
            device,
            obs_dims,
            act_dims,
            actor,
            actor_target,
            critics,
            critics_target,
            updates: 0,
            rng: SplitMix64::derive(seed, 0x7D3),
            normalizer: None,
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

    /// The networks' view of raw observations (a copy, standardised when a normaliser is set).
    fn input(&self, raw: &[f32], rows: usize) -> Tensor<2> {
        let mut x = raw.to_vec();
        if let Some(n) = &self.normalizer {
            n.apply(&mut x);
        }
        Tensor::<2>::from_data(TensorData::new(x, [rows, self.obs_dims]), &self.device)
    }

    /// Deterministic actions for `rows` observations (row-major), in [−1, 1].
    pub fn act(&self, observations: &[f32], rows: usize) -> Vec<f32> {
        let x = self.input(observations, rows);
        self.actor
            .forward(x)
            .detach()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap_or_else(|_| vec![0.0; rows * self.act_dims])
    }

    /// One gradient step of the critics, and of the actor and targets every `policy_delay`.
    pub fn update(&mut self, batch: &Batch) -> UpdateStats {
        let c = &self.config;
        let (b, a) = (batch.size, self.act_dims);
        let dev = &self.device;
        let obs = self.input(&batch.observations, b);
        let act = tensor2(&batch.actions, b, a, dev);
        let next_obs = self.input(&batch.next_observations, b);
        let reward = tensor2(&batch.rewards, b, 1, dev);
        let not_done = tensor2(&batch.terminals.iter().map(|t| 1.0 - t).collect::<Vec<_>>(), b, 1, dev);

        // Target: r + γ (1 − done) min_i Q'_i(s', clip(π'(s') + ε)).
        let mut next_act = self.actor_target.forward(next_obs.clone());
        if c.target_noise > 0.0 {
            let clip = c.target_noise_clip;
            let noise: Vec<f32> =
                (0..b * a).map(|_| (self.rng.normal() * c.target_noise).clamp(-clip, clip) as f32).collect();
            next_act = next_act.add(tensor2(&noise, b, a, dev)).clamp(-1.0, 1.0);
        }
        let tq1 = self.critics_target.q1.forward(next_obs.clone(), next_act.clone());
        let tq = if c.twin_critics { tq1.min_pair(self.critics_target.q2.forward(next_obs, next_act)) } else { tq1 };
        let y = reward.add(not_done.mul(tq).mul_scalar(c.gamma as f32)).detach();

        let q1 = self.critics.q1.forward(obs.clone(), act.clone());
        let mean_q = q1.clone().detach().mean().into_scalar::<f32>();
        let mut critic_loss = q1.sub(y.clone()).square().mean();
        if c.twin_critics {
            critic_loss = critic_loss.add(self.critics.q2.forward(obs.clone(), act).sub(y).square().mean());
        }
        let critic_loss_value = critic_loss.clone().detach().into_scalar::<f32>();
        let grads = GradientsParams::from_grads(critic_loss.backward(), &self.critics);
        self.critics = self.critic_opt.step(c.critic_lr, self.critics.clone(), grads);
        self.updates += 1;

        let mut actor_loss_value = None;
        if self.updates.is_multiple_of(c.policy_delay as u64) {
            let (action, pre) = self.actor.forward_with_preactivation(obs.clone());
            let mut actor_loss = self.critics.q1.forward(obs, action).mean().neg();
            if c.preactivation_penalty > 0.0 {
                actor_loss = actor_loss.add(pre.square().mean().mul_scalar(c.preactivation_penalty as f32));
            }
            actor_loss_value = Some(actor_loss.clone().detach().into_scalar::<f32>());
            let grads = GradientsParams::from_grads(actor_loss.backward(), &self.actor);
            self.actor = self.actor_opt.step(c.actor_lr, self.actor.clone(), grads);
            let tau = c.tau as f32;
            self.actor_target = std::mem::replace(&mut self.actor_target, Actor { layers: Vec::new() })
                .soft_update(&self.actor, tau)
                .no_grad();
            let t = std::mem::replace(
                &mut self.critics_target,
                TwinCritic {
                    q1: Critic { layers: Vec::new(), layer_norm: false },
                    q2: Critic { layers: Vec::new(), layer_norm: false },
                },
            );
            self.critics_target =
                TwinCritic { q1: t.q1.soft_update(&self.critics.q1, tau), q2: t.q2.soft_update(&self.critics.q2, tau) }
                    .no_grad();
        }
        UpdateStats { critic_loss: critic_loss_value, actor_loss: actor_loss_value, mean_q }
    }

    /// The actor's layers as trained (on standardised inputs when a normaliser is set).
    pub fn actor_weights(&self) -> Vec<DenseWeights> {
        self.actor.weights()
    }

    /// Writes networks (safetensors), optimizer states and the learner's counters into `dir`.
    pub fn save(&self, dir: &Path) -> Result<(), SimError> {
        let mut named: Vec<(String, DenseWeights)> = Vec::new();
        let mut add = |prefix: &str, ws: Vec<DenseWeights>| {
            for (i, w) in ws.into_iter().enumerate() {
                named.push((format!("{prefix}.{i}"), w));
            }
        };
        add("actor", self.actor.weights());
        add("actor_target", self.actor_target.weights());
        add("q1", self.critics.q1.weights());
        add("q2", self.critics.q2.weights());
        add("q1_target", self.critics_target.q1.weights());
        add("q2_target", self.critics_target.q2.weights());
        let vectors = self.normalizer.as_ref().map(|n| n.tensors().to_vec()).unwrap_or_default();
        crate::learn::checkpoint::write_safetensors(
            &dir.join(crate::learn::checkpoint::NETWORKS_FILE),
            &named,
            &vectors,
        )?;
        let opt_err = |e: burn::store::RecordError| SimError::Invalid(format!("saving optimizer state: {e}"));
        self.actor_opt.save(dir.join("actor_optimizer.bpk")).map_err(opt_err)?;
        self.critic_opt.save(dir.join("critic_optimizer.bpk")).map_err(opt_err)?;
        let state = serde_json::json!({ "updates": self.updates, "rng_state": self.rng.state() });
        std::fs::write(dir.join("learner.json"), state.to_string())
            .map_err(|source| SimError::Io { path: dir.join("learner.json").display().to_string(), source })
    }

    /// Restores what [`Self::save`] wrote; the config must describe the same networks.
    pub fn load(config: Td3Config, obs_dims: usize, act_dims: usize, dir: &Path) -> Result<Self, SimError> {
        let mut t = Self::new(config, obs_dims, act_dims, 0);
        let tensors = crate::learn::checkpoint::read_safetensors(&dir.join(crate::learn::checkpoint::NETWORKS_FILE))?;
        let group = |prefix: &str| -> Result<Vec<DenseWeights>, SimError> {
            crate::learn::checkpoint::layers(&tensors, prefix)
        };
        let check = |name: &str, got: &[DenseWeights], want: &[DenseWeights]| -> Result<(), SimError> {
            let shape = |ws: &[DenseWeights]| ws.iter().map(|w| (w.inputs, w.outputs)).collect::<Vec<_>>();
            if shape(got) != shape(want) {
                return Err(SimError::Invalid(format!(
                    "{}: {name} has layers {:?}, the config describes {:?}",
                    dir.display(),
                    shape(got),
                    shape(want)
                )));
            }
            Ok(())
        };
        let dev = t.device.clone();
        let actor = group("actor")?;
        check("actor", &actor, &t.actor.weights())?;
        let (q1, q2) = (group("q1")?, group("q2")?);
        check("q1", &q1, &t.critics.q1.weights())?;
        check("q2", &q2, &t.critics.q2.weights())?;
        t.actor = Actor::from_weights(&actor, &dev, "actor");
        t.actor_target = Actor::from_weights(&group("actor_target")?, &dev, "actor_target").no_grad();
        let norm = t.config.critic_layer_norm;
        t.critics = TwinCritic {
            q1: Critic::from_weights(&q1, norm, &dev, "q1"),
            q2: Critic::from_weights(&q2, norm, &dev, "q2"),
        };
        t.critics_target = TwinCritic {
            q1: Critic::from_weights(&group("q1_target")?, norm, &dev, "q1_target"),
            q2: Critic::from_weights(&group("q2_target")?, norm, &dev, "q2_target"),
        }
        .no_grad();
        t.normalizer = ObsNormalizer::from_tensors(&tensors, obs_dims)
            .map_err(|e| SimError::Invalid(format!("{}: {e}", dir.display())))?;
        let opt_err =
            |e: burn::store::RecordError| SimError::Invalid(format!("{}: optimizer state: {e}", dir.display()));
        t.actor_opt = AdamConfig::new().init().load(dir.join("actor_optimizer.bpk")).map_err(opt_err)?;
        t.critic_opt = AdamConfig::new().init().load(dir.join("critic_optimizer.bpk")).map_err(opt_err)?;
        let path = dir.join("learner.json");
        let text = std::fs::read_to_string(&path)
            .map_err(|source| SimError::Io { path: path.display().to_string(), source })?;
        let v: HashMap<String, u64> =
            serde_json::from_str(&text).map_err(|e| SimError::Invalid(format!("{}: {e}", path.display())))?;
        t.updates = v.get("updates").copied().unwrap_or(0);
        t.rng = SplitMix64::new(v.get("rng_state").copied().unwrap_or(0));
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

    fn filled_replay() -> ReplayBuffer {
        let mut rng = SplitMix64::new(3);
        let mut r = ReplayBuffer::new(4, 2, 64);
        for _ in 0..64 {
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
    fn save_and_load_continue_exactly_where_training_stopped() {
        let replay = filled_replay();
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
        let replay = filled_replay();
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
        let device = Device::flex();
        let net = Actor::from_weights(&loaded.actor_weights(), &device, "net");
        let on_std = net.forward(tensor2(&standardised, 2, 4, &device)).into_data().try_to_vec::<f32>().unwrap();
        let on_raw = net.forward(tensor2(&raw, 2, 4, &device)).into_data().try_to_vec::<f32>().unwrap();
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

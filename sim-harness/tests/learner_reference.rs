//! The hand-written TD3 learner (`learn::td3` on `learn::mlp`) against the same algorithm
//! written in burn with autodiff: from the same weights, on the same batches and the same
//! target-smoothing noise, every network of both is the same after several updates (critic
//! steps, delayed actor steps and Polyak updates), with and without the critic's LayerNorm.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use burn::module::{Module, Param, ParamId};
use burn::nn::Linear;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use slamnav_sim::learn::mlp::{DenseWeights, LAYER_NORM_EPSILON};
use slamnav_sim::learn::replay::{Batch, ReplayBuffer};
use slamnav_sim::learn::td3::{NOISE_STREAM, Td3, Td3Config};
use slamnav_util::rng::SplitMix64;

const OBS: usize = 6;
const ACT: usize = 2;
const BATCH: usize = 8;
const SEED: u64 = 17;

fn linear(w: &DenseWeights, device: &Device) -> Linear {
    let weight = Tensor::<2>::from_data(TensorData::new(w.weight.clone(), [w.inputs, w.outputs]), device);
    let bias = Tensor::<1>::from_data(TensorData::new(w.bias.clone(), [w.outputs]), device);
    Linear {
        weight: Param::initialized(ParamId::new(), weight).set_require_grad(true),
        bias: Some(Param::initialized(ParamId::new(), bias).set_require_grad(true)),
    }
}

fn weights(layers: &[Linear]) -> Vec<DenseWeights> {
    layers
        .iter()
        .map(|l| {
            let w = l.weight.val();
            let [inputs, outputs] = w.dims();
            DenseWeights {
                inputs,
                outputs,
                weight: w.into_data().try_to_vec::<f32>().unwrap(),
                bias: l.bias.as_ref().unwrap().val().into_data().try_to_vec::<f32>().unwrap(),
            }
        })
        .collect()
}

#[derive(Module, Debug)]
struct Actor {
    layers: Vec<Linear>,
}

impl Actor {
    fn forward(&self, x: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let last = self.layers.len() - 1;
        let mut x = x;
        for (i, l) in self.layers.iter().enumerate() {
            x = l.forward(x);
            if i == last {
                return (x.clone().tanh(), x);
            }
            x = relu(x);
        }
        unreachable!()
    }
}

#[derive(Module, Debug)]
struct Critic {
    layers: Vec<Linear>,
    layer_norm: bool,
}

impl Critic {
    fn forward(&self, obs: Tensor<2>, act: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        let mut x = obs;
        for (i, l) in self.layers.iter().enumerate() {
            if i == 1 {
                x = Tensor::cat(vec![x, act.clone()], 1);
            }
            x = l.forward(x);
            if i != last {
                if self.layer_norm {
                    let (var, mean) = x.clone().var_mean_bias(1);
                    x = x.sub(mean).div(var.add_scalar(LAYER_NORM_EPSILON).sqrt());
                }
                x = relu(x);
            }
        }
        x
    }
}

#[derive(Module, Debug)]
struct Twin {
    q1: Critic,
    q2: Critic,
}

fn tensor(v: &[f32], rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::<2>::from_data(TensorData::new(v.to_vec(), [rows, cols]), device)
}

fn lerp(target: &[Linear], online: &[Linear], tau: f32, device: &Device) -> Vec<Linear> {
    let (t, o) = (weights(target), weights(online));
    t.iter()
        .zip(&o)
        .map(|(t, o)| {
            let mix = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(a, b)| a * (1.0 - tau) + b * tau).collect();
            linear(
                &DenseWeights {
                    inputs: t.inputs,
                    outputs: t.outputs,
                    weight: mix(&t.weight, &o.weight),
                    bias: mix(&t.bias, &o.bias),
                },
                device,
            )
        })
        .collect()
}

/// TD3 as the learner did it under burn: one critic optimizer over both critics, the actor
/// every `policy_delay`, then the targets.
struct Reference {
    config: Td3Config,
    device: Device,
    actor: Actor,
    actor_target: Vec<Linear>,
    critics: Twin,
    critics_target: (Vec<Linear>, Vec<Linear>),
    actor_opt: ModuleOptimizer,
    critic_opt: ModuleOptimizer,
    updates: u64,
    noise: SplitMix64,
}

impl Reference {
    fn from(learner: &Td3) -> Self {
        let device = Device::flex().autodiff();
        let nets: std::collections::HashMap<_, _> = learner.networks().into_iter().collect();
        let layers = |name: &str| nets[name].iter().map(|w| linear(w, &device)).collect::<Vec<_>>();
        let ln = learner.config().critic_layer_norm;
        Self {
            config: learner.config().clone(),
            actor: Actor { layers: layers("actor") },
            actor_target: layers("actor_target"),
            critics: Twin {
                q1: Critic { layers: layers("q1"), layer_norm: ln },
                q2: Critic { layers: layers("q2"), layer_norm: ln },
            },
            critics_target: (layers("q1_target"), layers("q2_target")),
            actor_opt: AdamConfig::new().init(),
            critic_opt: AdamConfig::new().init(),
            updates: 0,
            noise: SplitMix64::derive(SEED, NOISE_STREAM),
            device,
        }
    }

    fn update(&mut self, b: &Batch) {
        let (c, d) = (self.config.clone(), self.device.clone());
        let n = b.size;
        let obs = tensor(&b.observations, n, OBS, &d);
        let next = tensor(&b.next_observations, n, OBS, &d);
        let ln = c.critic_layer_norm;
        let target_actor = Actor { layers: self.actor_target.clone() };
        let noise: Vec<f32> = (0..n * ACT)
            .map(|_| (self.noise.normal() * c.target_noise).clamp(-c.target_noise_clip, c.target_noise_clip) as f32)
            .collect();
        let next_act = target_actor.forward(next.clone()).0.add(tensor(&noise, n, ACT, &d)).clamp(-1.0, 1.0);
        let tq1 =
            Critic { layers: self.critics_target.0.clone(), layer_norm: ln }.forward(next.clone(), next_act.clone());
        let tq2 = Critic { layers: self.critics_target.1.clone(), layer_norm: ln }.forward(next, next_act);
        let not_done: Vec<f32> = b.terminals.iter().map(|t| 1.0 - t).collect();
        let y = tensor(&b.rewards, n, 1, &d)
            .add(tensor(&not_done, n, 1, &d).mul(tq1.min_pair(tq2)).mul_scalar(c.gamma as f32))
            .detach();
        let act = tensor(&b.actions, n, ACT, &d);
        let loss = self
            .critics
            .q1
            .forward(obs.clone(), act.clone())
            .sub(y.clone())
            .square()
            .mean()
            .add(self.critics.q2.forward(obs.clone(), act).sub(y).square().mean());
        let grads = GradientsParams::from_grads(loss.backward(), &self.critics);
        self.critics = self.critic_opt.step(c.critic_lr, self.critics.clone(), grads);
        self.updates += 1;
        if self.updates.is_multiple_of(u64::from(c.policy_delay)) {
            let (action, pre) = self.actor.forward(obs.clone());
            let loss = self
                .critics
                .q1
                .forward(obs, action)
                .mean()
                .neg()
                .add(pre.square().mean().mul_scalar(c.preactivation_penalty as f32));
            let grads = GradientsParams::from_grads(loss.backward(), &self.actor);
            self.actor = self.actor_opt.step(c.actor_lr, self.actor.clone(), grads);
            let tau = c.tau as f32;
            self.actor_target = lerp(&self.actor_target, &self.actor.layers, tau, &d);
            self.critics_target.0 = lerp(&self.critics_target.0, &self.critics.q1.layers, tau, &d);
            self.critics_target.1 = lerp(&self.critics_target.1, &self.critics.q2.layers, tau, &d);
        }
    }

    fn networks(&self) -> Vec<(&'static str, Vec<DenseWeights>)> {
        vec![
            ("actor", weights(&self.actor.layers)),
            ("actor_target", weights(&self.actor_target)),
            ("q1", weights(&self.critics.q1.layers)),
            ("q2", weights(&self.critics.q2.layers)),
            ("q1_target", weights(&self.critics_target.0)),
            ("q2_target", weights(&self.critics_target.1)),
        ]
    }
}

fn replay() -> ReplayBuffer {
    let mut rng = SplitMix64::new(3);
    let mut r = ReplayBuffer::new(OBS, ACT, 64);
    for _ in 0..64 {
        let o: Vec<f32> = (0..OBS).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
        let n: Vec<f32> = (0..OBS).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
        let a = [rng.uniform(-1.0, 1.0) as f32, rng.uniform(-1.0, 1.0) as f32];
        r.push(&o, &a, rng.normal() as f32, &n, rng.next_f64() < 0.2);
    }
    r
}

/// Largest |Δ| between two sets of networks, and where.
fn largest_difference(a: &[(&str, Vec<DenseWeights>)], b: &[(&str, Vec<DenseWeights>)]) -> (f32, String) {
    let mut worst = (0.0f32, String::new());
    for ((name, x), (_, y)) in a.iter().zip(b) {
        for (l, (x, y)) in x.iter().zip(y).enumerate() {
            for (k, (p, q)) in x.weight.iter().chain(&x.bias).zip(y.weight.iter().chain(&y.bias)).enumerate() {
                if (p - q).abs() > worst.0 {
                    worst = ((p - q).abs(), format!("{name}.{l}[{k}]: {p} vs {q}"));
                }
            }
        }
    }
    worst
}

#[test]
fn the_hand_written_learner_steps_as_the_autodiff_reference() {
    const UPDATES: usize = 8;
    for layer_norm in [false, true] {
        for threads in [1, 2] {
            let config = Td3Config {
                actor_hidden: vec![16, 12],
                critic_hidden: vec![16, 12],
                batch_size: BATCH,
                critic_layer_norm: layer_norm,
                threads,
                ..Td3Config::default()
            };
            let mut learner = Td3::new(config, OBS, ACT, SEED);
            let mut reference = Reference::from(&learner);
            let start: Vec<_> = learner.networks().into_iter().map(|(n, w)| (n, w.to_vec())).collect();
            let replay = replay();
            let mut rng = SplitMix64::new(5);
            let mut batch = Batch::default();
            for _ in 0..UPDATES {
                replay.sample(BATCH, &mut rng, &mut batch);
                learner.update(&batch);
                reference.update(&batch);
            }
            let ours: Vec<_> = learner.networks().into_iter().map(|(n, w)| (n, w.to_vec())).collect();
            let (diff, at) = largest_difference(&ours, &reference.networks());
            assert!(diff < 2e-6, "layer norm {layer_norm}, {threads} threads: largest difference {diff} at {at}");
            // Control: the updates moved every network by far more than that.
            let (moved, _) = largest_difference(&ours, &start);
            assert!(moved > 1e-3, "the networks barely moved ({moved})");
        }
    }
}

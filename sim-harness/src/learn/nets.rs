//! The paper's networks (§3.4) as burn modules, and their weights as plain named f32 arrays —
//! the form checkpoints (safetensors) and the frozen `.policy` file store.

use burn::module::{Module, Param, ParamId};
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};

/// One dense layer's weights: `weight` is row-major [inputs, outputs] (burn's layout), so
/// `y = x · W + b`.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseWeights {
    pub inputs: usize,
    pub outputs: usize,
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
}

fn dense_weights(layer: &Linear) -> DenseWeights {
    let w = layer.weight.val();
    let [inputs, outputs] = w.dims();
    let weight = w.into_data().try_to_vec::<f32>().unwrap_or_default();
    let bias = layer.bias.as_ref().map_or_else(
        || vec![0.0; outputs],
        |b| b.val().into_data().try_to_vec::<f32>().unwrap_or_else(|_| vec![0.0; outputs]),
    );
    DenseWeights { inputs, outputs, weight, bias }
}

/// A parameter id fixed by name, so that a network rebuilt from a checkpoint has the ids its
/// saved optimizer state (Adam moments, keyed by id) refers to.
fn stable_id(net: &str, layer: usize, part: &str) -> ParamId {
    ParamId::from(slamnav_util::hash::fnv1a(format!("{net}.{layer}.{part}").as_bytes()))
}

fn dense_layer(w: &DenseWeights, device: &Device, net: &str, index: usize) -> Linear {
    let weight = Tensor::<2>::from_data(TensorData::new(w.weight.clone(), [w.inputs, w.outputs]), device);
    let bias = Tensor::<1>::from_data(TensorData::new(w.bias.clone(), [w.outputs]), device);
    Linear {
        weight: Param::initialized(stable_id(net, index, "weight"), weight).set_require_grad(true),
        bias: Some(Param::initialized(stable_id(net, index, "bias"), bias).set_require_grad(true)),
    }
}

fn named(layers: Vec<Linear>, net: &str) -> Vec<Linear> {
    layers
        .into_iter()
        .enumerate()
        .map(|(i, l)| Linear {
            weight: Param::initialized(stable_id(net, i, "weight"), l.weight.val()).set_require_grad(true),
            bias: l.bias.map(|b| Param::initialized(stable_id(net, i, "bias"), b.val()).set_require_grad(true)),
        })
        .collect()
}

fn layers_from(weights: &[DenseWeights], device: &Device, net: &str) -> Vec<Linear> {
    weights.iter().enumerate().map(|(i, w)| dense_layer(w, device, net, i)).collect()
}

fn soft_update_layers(target: Vec<Linear>, online: &[Linear], tau: f32) -> Vec<Linear> {
    target.into_iter().zip(online).map(|(t, o)| soft_update_layer(t, o, tau)).collect()
}

/// Interpolates `target ← (1 − τ)·target + τ·online`, parameter ids kept (Polyak averaging).
fn soft_update_layer(target: Linear, online: &Linear, tau: f32) -> Linear {
    let lerp = |t: Tensor<2>, o: Tensor<2>| t.mul_scalar(1.0 - tau).add(o.mul_scalar(tau)).detach();
    let weight = Param::initialized(target.weight.id, lerp(target.weight.val(), online.weight.val().detach()));
    let bias = match (target.bias, &online.bias) {
        (Some(tb), Some(ob)) => {
            let t = tb.val().mul_scalar(1.0 - tau).add(ob.val().detach().mul_scalar(tau)).detach();
            Some(Param::initialized(tb.id, t))
        }
        (tb, _) => tb,
    };
    Linear { weight, bias }
}

/// Actor: observation → hidden ReLU layers → tanh action in [−1, 1]^k.
#[derive(Module, Debug)]
pub struct Actor {
    pub layers: Vec<Linear>,
}

impl Actor {
    /// Freshly initialised; `net` names its parameters (see [`stable_id`]).
    pub fn new(observation_dims: usize, hidden: &[usize], action_dims: usize, device: &Device, net: &str) -> Self {
        let mut sizes = vec![observation_dims];
        sizes.extend_from_slice(hidden);
        sizes.push(action_dims);
        let layers = sizes.windows(2).map(|w| LinearConfig::new(w[0], w[1]).init(device)).collect();
        Self { layers: named(layers, net) }
    }

    pub fn forward(&self, observation: Tensor<2>) -> Tensor<2> {
        self.forward_with_preactivation(observation).0
    }

    /// The action and the output layer's input to tanh (what a saturation penalty acts on).
    pub fn forward_with_preactivation(&self, observation: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let last = self.layers.len().saturating_sub(1);
        let mut x = observation;
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            if i == last {
                return (x.clone().tanh(), x);
            }
            x = relu(x);
        }
        (x.clone(), x)
    }

    pub fn weights(&self) -> Vec<DenseWeights> {
        self.layers.iter().map(dense_weights).collect()
    }

    pub fn from_weights(weights: &[DenseWeights], device: &Device, net: &str) -> Self {
        Self { layers: layers_from(weights, device, net) }
    }

    pub fn soft_update(self, online: &Self, tau: f32) -> Self {
        Self { layers: soft_update_layers(self.layers, &online.layers, tau) }
    }
}

/// Critic: observation → first layer; the action joins after it (the paper's 512 → 514);
/// further ReLU layers; linear Q output.
#[derive(Module, Debug)]
pub struct Critic {
    pub layers: Vec<Linear>,
    /// Standardise every hidden layer's pre-activations across its units (LayerNorm without
    /// gain or bias), a switch: it bounds how far a few inputs can drive the critic, which
    /// limits how well it memorises replayed transitions. Parameter-free, so the weights, the
    /// checkpoint layout and the exported actor do not change with it.
    pub layer_norm: bool,
}

/// Added to the variance before the square root in [`layer_norm`] (PyTorch's default ε).
const LAYER_NORM_EPSILON: f32 = 1e-5;

/// LayerNorm without affine parameters over the last dimension.
fn layer_norm(x: Tensor<2>) -> Tensor<2> {
    let (var, mean) = x.clone().var_mean_bias(1);
    x.sub(mean).div(var.add_scalar(LAYER_NORM_EPSILON).sqrt())
}

impl Critic {
    /// `hidden` has at least one width: the first is the observation layer.
    pub fn new(
        observation_dims: usize,
        action_dims: usize,
        hidden: &[usize],
        layer_norm: bool,
        device: &Device,
        net: &str,
    ) -> Self {
        let mut layers = Vec::with_capacity(hidden.len() + 1);
        let mut input = observation_dims;
        for (i, &h) in hidden.iter().enumerate() {
            let extra = if i == 1 { action_dims } else { 0 };
            layers.push(LinearConfig::new(input + extra, h).init(device));
            input = h;
        }
        let extra = if hidden.len() == 1 { action_dims } else { 0 };
        layers.push(LinearConfig::new(input + extra, 1).init(device));
        Self { layers: named(layers, net), layer_norm }
    }

    pub fn forward(&self, observation: Tensor<2>, action: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len().saturating_sub(1);
        let mut x = observation;
        let mut action = Some(action);
        for (i, layer) in self.layers.iter().enumerate() {
            if i == 1
                && let Some(a) = action.take()
            {
                x = Tensor::cat(vec![x, a], 1);
            }
            x = layer.forward(x);
            if i != last {
                if self.layer_norm {
                    x = layer_norm(x);
                }
                x = relu(x);
            }
        }
        x
    }

    pub fn weights(&self) -> Vec<DenseWeights> {
        self.layers.iter().map(dense_weights).collect()
    }

    pub fn from_weights(weights: &[DenseWeights], layer_norm: bool, device: &Device, net: &str) -> Self {
        Self { layers: layers_from(weights, device, net), layer_norm }
    }

    pub fn soft_update(self, online: &Self, tau: f32) -> Self {
        Self { layers: soft_update_layers(self.layers, &online.layers, tau), layer_norm: self.layer_norm }
    }
}

/// The two critics of TD3 as one module, so one optimizer steps both.
#[derive(Module, Debug)]
pub struct TwinCritic {
    pub q1: Critic,
    pub q2: Critic,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_and_weight_round_trip() {
        let device = Device::flex();
        let actor = Actor::new(5, &[8, 8], 2, &device, "a");
        let x = Tensor::<2>::from_data(TensorData::new(vec![0.1f32; 15], [3, 5]), &device);
        let y = actor.forward(x.clone());
        assert_eq!(y.dims(), [3, 2]);
        let back = Actor::from_weights(&actor.weights(), &device, "b");
        let a = y.into_data().try_to_vec::<f32>().unwrap();
        let b = back.forward(x.clone()).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(a, b);
        assert!(a.iter().all(|v| v.abs() <= 1.0));

        let critic = Critic::new(5, 2, &[8, 6], false, &device, "c");
        let shapes: Vec<_> = critic.weights().iter().map(|w| (w.inputs, w.outputs)).collect();
        assert_eq!(shapes, vec![(5, 8), (10, 6), (6, 1)], "action joins after the first layer");
        let q = critic.forward(x, Tensor::<2>::zeros([3, 2], &device));
        assert_eq!(q.dims(), [3, 1]);
    }

    /// LayerNorm makes a hidden layer's scale irrelevant: multiplying the first layer's weights
    /// and bias by 10 leaves Q unchanged with it and changes Q without it.
    #[test]
    fn critic_layer_norm_removes_the_first_layers_scale() {
        let device = Device::flex();
        let obs: Vec<f32> = (0..15).map(|i| (i as f32 * 0.37).sin()).collect();
        let x = Tensor::<2>::from_data(TensorData::new(obs, [3, 5]), &device);
        let act = Tensor::<2>::from_data(TensorData::new(vec![0.3f32, -0.7, 0.1, 0.9, -0.2, 0.5], [3, 2]), &device);
        for layer_norm in [true, false] {
            let critic = Critic::new(5, 2, &[8, 6], layer_norm, &device, "c");
            let mut weights = critic.weights();
            weights[0].weight.iter_mut().for_each(|w| *w *= 10.0);
            weights[0].bias.iter_mut().for_each(|b| *b *= 10.0);
            let scaled = Critic::from_weights(&weights, layer_norm, &device, "c");
            let q = critic.forward(x.clone(), act.clone()).into_data().try_to_vec::<f32>().unwrap();
            let q_scaled = scaled.forward(x.clone(), act.clone()).into_data().try_to_vec::<f32>().unwrap();
            let largest_change = q.iter().zip(&q_scaled).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
            if layer_norm {
                assert!(largest_change < 1e-4, "with LayerNorm Q moved by {largest_change}");
            } else {
                assert!(largest_change > 1e-3, "without LayerNorm Q should move, moved {largest_change}");
            }
        }
    }

    #[test]
    fn soft_update_interpolates() {
        let device = Device::flex();
        let a = Actor::new(3, &[4], 1, &device, "a");
        let b = Actor::new(3, &[4], 1, &device, "b");
        let (wa, wb) = (a.weights(), b.weights());
        let mixed = a.soft_update(&b, 0.25).weights();
        for ((m, x), y) in mixed.iter().zip(&wa).zip(&wb) {
            for k in 0..m.weight.len() {
                let want = 0.75 * x.weight[k] + 0.25 * y.weight[k];
                assert!((m.weight[k] - want).abs() < 1e-6);
            }
        }
    }
}

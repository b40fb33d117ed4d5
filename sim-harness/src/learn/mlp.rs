//! The learner's dense networks: ReLU multilayer perceptrons with hand-written forward and
//! backward passes on the `gemm` crate's matrix kernels, plus in-place Adam and Polyak updates.
//!
//! Why not an autodiff framework: TD3 at the sizes that fit 2 cores (3 × 256 actor, 256-256
//! critics, batch 128) is a handful of small matrix products per update. Under a framework,
//! building the graph, allocating every intermediate, scalar ops as separate kernels and
//! thread-pool wake-ups cost about as much as the products themselves. Here every buffer is
//! allocated once (per batch size) and reused, and the only multithreaded work is the products.
//!
//! Layout: activations are row-major `rows × units`; a layer's weight is row-major
//! `[inputs, outputs]`, so `Z = X · W + b` (the layout of checkpoints and `.policy` files).

use gemm::Parallelism;
use slamnav_util::rng::SplitMix64;

/// One dense layer's weights: `weight` is row-major [inputs, outputs], so `y = x · W + b`.
/// Also the shape of its gradient and of its Adam moments.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseWeights {
    pub inputs: usize,
    pub outputs: usize,
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
}

impl DenseWeights {
    pub fn zeros(inputs: usize, outputs: usize) -> Self {
        Self { inputs, outputs, weight: vec![0.0; inputs * outputs], bias: vec![0.0; outputs] }
    }

    /// Weights and biases uniform in ±1/√inputs (PyTorch's and burn's default for linear
    /// layers: Kaiming-uniform with gain 1/√3).
    pub fn initialised(inputs: usize, outputs: usize, rng: &mut SplitMix64) -> Self {
        let bound = 1.0 / (inputs.max(1) as f64).sqrt();
        let mut draw = |n: usize| (0..n).map(|_| rng.uniform(-bound, bound) as f32).collect::<Vec<_>>();
        let weight = draw(inputs * outputs);
        let bias = draw(outputs);
        Self { inputs, outputs, weight, bias }
    }
}

/// How many threads the matrix products may use (1: the calling thread only).
pub fn parallelism(threads: usize) -> Parallelism {
    if threads <= 1 { Parallelism::None } else { Parallelism::Rayon(threads) }
}

/// `dst (m × n) = op(a) · op(b)`, or `dst += op(a) · op(b)` with `accumulate`; every matrix is
/// row-major, `op(a)` is m × k (`a` stored k × m when `a_transposed`), `op(b)` is k × n (`b`
/// stored n × k when `b_transposed`).
#[allow(clippy::too_many_arguments)]
pub fn matmul(
    dst: &mut [f32],
    (m, n, k): (usize, usize, usize),
    a: &[f32],
    a_transposed: bool,
    b: &[f32],
    b_transposed: bool,
    accumulate: bool,
    par: Parallelism,
) {
    assert!(dst.len() == m * n && a.len() == m * k && b.len() == k * n, "matmul: shapes do not match the buffers");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            dst.fill(0.0);
        }
        return;
    }
    let s = |x: usize| x as isize;
    // (row stride, column stride) of op(a) and op(b) in their stored buffers.
    let (a_rs, a_cs) = if a_transposed { (1, s(m)) } else { (s(k), 1) };
    let (b_rs, b_cs) = if b_transposed { (1, s(k)) } else { (s(n), 1) };
    // SAFETY: the assertion above makes every index the strides reach lie inside its buffer
    // (op(a) is m × k over a.len() = m·k values, op(b) k × n over k·n, dst m × n over m·n), and
    // `dst` is a unique borrow that aliases neither input. gemm computes
    // dst := alpha·dst + beta·lhs·rhs, reading dst only when `read_dst`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            s(n),
            accumulate,
            a.as_ptr(),
            a_cs,
            a_rs,
            b.as_ptr(),
            b_cs,
            b_rs,
            1.0,
            1.0,
            false,
            false,
            false,
            par,
        );
    }
}

/// What the last layer's pre-activations go through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputActivation {
    /// Q values.
    Linear,
    /// Actions in [−1, 1].
    Tanh,
}

/// Added to the variance before the square root in the hidden layers' LayerNorm (PyTorch's
/// default ε).
pub const LAYER_NORM_EPSILON: f32 = 1e-5;

/// A multilayer perceptron: ReLU hidden layers (each optionally LayerNorm-ed first, without
/// gain or bias), and an extra input (the critic's action) that joins the input of layer
/// `join_at`.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    pub layers: Vec<DenseWeights>,
    pub output: OutputActivation,
    pub layer_norm: bool,
    /// The layer whose input is `[previous layer's output, joined input]`; 0 means none.
    pub join_at: usize,
}

/// The activations of one forward pass, kept for the backward pass, and the backward pass's
/// buffers: allocated for a batch size once and reused.
#[derive(Debug, Default, Clone)]
pub struct Tape {
    rows: usize,
    /// Input of every layer (rows × inputs); the joined columns sit after the previous output.
    inputs: Vec<Vec<f32>>,
    /// Pre-activations (rows × outputs).
    pre: Vec<Vec<f32>>,
    /// LayerNorm outputs x̂ of the hidden layers (rows × outputs), when LayerNorm is on.
    normed: Vec<Vec<f32>>,
    /// 1/√(var + ε) per row of each hidden layer, when LayerNorm is on.
    inv_std: Vec<Vec<f32>>,
    output: Vec<f32>,
    /// The (inputs, outputs) of every layer the buffers were sized for.
    shapes: Vec<(usize, usize)>,
    /// Gradient with respect to each layer's pre-activations.
    d_pre: Vec<Vec<f32>>,
    /// Gradient with respect to each layer's input.
    d_inputs: Vec<Vec<f32>>,
}

impl Tape {
    pub fn output(&self) -> &[f32] {
        &self.output
    }

    /// The last layer's pre-activations (the actor's input to tanh).
    pub fn last_pre_activation(&self) -> &[f32] {
        self.pre.last().map_or(&[], Vec::as_slice)
    }
}

/// ReLU of `src` row by row into the first `cols` columns of `dst` (row stride `stride`).
fn relu_into(dst: &mut [f32], stride: usize, src: &[f32], cols: usize) {
    for (d, s) in dst.chunks_exact_mut(stride).zip(src.chunks_exact(cols)) {
        for (d, &s) in d[..cols].iter_mut().zip(s) {
            *d = s.max(0.0);
        }
    }
}

impl Mlp {
    /// Freshly initialised layers of the given widths (`sizes[0]` inputs, then each layer's
    /// outputs); `join_dims` extra inputs join layer `join_at` (0: none).
    pub fn new(
        sizes: &[usize],
        join_at: usize,
        join_dims: usize,
        output: OutputActivation,
        layer_norm: bool,
        rng: &mut SplitMix64,
    ) -> Self {
        let layers = sizes
            .windows(2)
            .enumerate()
            .map(|(i, w)| {
                let extra = if join_at != 0 && i == join_at { join_dims } else { 0 };
                DenseWeights::initialised(w[0] + extra, w[1], rng)
            })
            .collect();
        Self { layers, output, layer_norm, join_at }
    }

    pub fn input_dims(&self) -> usize {
        self.layers.first().map_or(0, |l| l.inputs)
    }

    pub fn output_dims(&self) -> usize {
        self.layers.last().map_or(0, |l| l.outputs)
    }

    /// Gradient buffers of the same shapes, zeroed.
    pub fn zeros_like(&self) -> Vec<DenseWeights> {
        self.layers.iter().map(|l| DenseWeights::zeros(l.inputs, l.outputs)).collect()
    }

    fn prepare(&self, tape: &mut Tape, rows: usize) {
        let same_shapes = tape.shapes.len() == self.layers.len()
            && tape.shapes.iter().zip(&self.layers).all(|(&s, l)| s == (l.inputs, l.outputs));
        if tape.rows == rows && same_shapes && tape.normed.is_empty() != self.layer_norm {
            return;
        }
        let per = |f: &dyn Fn(&DenseWeights) -> usize| -> Vec<Vec<f32>> {
            self.layers.iter().map(|l| vec![0.0; rows * f(l)]).collect()
        };
        *tape = Tape {
            rows,
            inputs: per(&|l| l.inputs),
            pre: per(&|l| l.outputs),
            normed: if self.layer_norm { per(&|l| l.outputs) } else { Vec::new() },
            inv_std: if self.layer_norm { per(&|_| 1) } else { Vec::new() },
            output: vec![0.0; rows * self.output_dims()],
            shapes: self.layers.iter().map(|l| (l.inputs, l.outputs)).collect(),
            d_pre: per(&|l| l.outputs),
            d_inputs: per(&|l| l.inputs),
        };
    }

    /// Forward pass of `rows` inputs (row-major), `join` the joined input (rows × join dims)
    /// when the network has one. The result is `tape.output()`.
    pub fn forward(&self, tape: &mut Tape, x: &[f32], join: Option<&[f32]>, rows: usize, par: Parallelism) {
        self.prepare(tape, rows);
        let last = self.layers.len().saturating_sub(1);
        tape.inputs[0].copy_from_slice(x);
        for (i, layer) in self.layers.iter().enumerate() {
            let (inputs, outputs) = (layer.inputs, layer.outputs);
            let z = &mut tape.pre[i];
            for row in z.chunks_exact_mut(outputs) {
                row.copy_from_slice(&layer.bias);
            }
            matmul(z, (rows, outputs, inputs), &tape.inputs[i], false, &layer.weight, false, true, par);
            if i == last {
                match self.output {
                    OutputActivation::Linear => tape.output.copy_from_slice(z),
                    OutputActivation::Tanh => {
                        for (o, &u) in tape.output.iter_mut().zip(z.iter()) {
                            *o = u.tanh();
                        }
                    }
                }
                break;
            }
            let activation_source: &[f32] = if self.layer_norm {
                let (normed, inv_std) = (&mut tape.normed[i], &mut tape.inv_std[i]);
                for ((zr, nr), s) in
                    z.chunks_exact(outputs).zip(normed.chunks_exact_mut(outputs)).zip(inv_std.iter_mut())
                {
                    let mean = zr.iter().sum::<f32>() / outputs as f32;
                    let var = zr.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / outputs as f32;
                    *s = 1.0 / (var + LAYER_NORM_EPSILON).sqrt();
                    for (n, &v) in nr.iter_mut().zip(zr) {
                        *n = (v - mean) * *s;
                    }
                }
                &tape.normed[i]
            } else {
                &tape.pre[i]
            };
            let next_inputs = self.layers[i + 1].inputs;
            let next = &mut tape.inputs[i + 1];
            relu_into(next, next_inputs, activation_source, outputs);
            if i + 1 == self.join_at
                && let Some(join) = join
            {
                let dims = next_inputs - outputs;
                for (d, s) in next.chunks_exact_mut(next_inputs).zip(join.chunks_exact(dims)) {
                    d[outputs..].copy_from_slice(s);
                }
            }
        }
    }

    /// Backward pass from `d_last_pre`, the loss's gradient with respect to the last layer's
    /// pre-activations (rows × outputs), through the activations of the last `forward` on this
    /// tape. With `grads`, writes the gradient of every weight and bias there; without, it only
    /// carries the gradient down to the joined input (see [`Self::join_gradient`]).
    pub fn backward(
        &self,
        tape: &mut Tape,
        d_last_pre: &[f32],
        mut grads: Option<&mut [DenseWeights]>,
        par: Parallelism,
    ) {
        let rows = tape.rows;
        let Some(last) = self.layers.len().checked_sub(1) else { return };
        tape.d_pre[last].copy_from_slice(d_last_pre);
        for i in (0..=last).rev() {
            let layer = &self.layers[i];
            let (inputs, outputs) = (layer.inputs, layer.outputs);
            if let Some(g) = grads.as_deref_mut() {
                let g = &mut g[i];
                matmul(
                    &mut g.weight,
                    (inputs, outputs, rows),
                    &tape.inputs[i],
                    true,
                    &tape.d_pre[i],
                    false,
                    false,
                    par,
                );
                g.bias.fill(0.0);
                for row in tape.d_pre[i].chunks_exact(outputs) {
                    for (b, &d) in g.bias.iter_mut().zip(row) {
                        *b += d;
                    }
                }
            }
            if i == 0 {
                break;
            }
            matmul(
                &mut tape.d_inputs[i],
                (rows, inputs, outputs),
                &tape.d_pre[i],
                false,
                &layer.weight,
                true,
                false,
                par,
            );
            if grads.is_none() && i == self.join_at {
                break;
            }
            // Through the ReLU (and LayerNorm) of layer i − 1 into its pre-activations.
            let prev = self.layers[i - 1].outputs;
            let d_prev = &mut tape.d_pre[i - 1];
            let activation_source = if self.layer_norm { &tape.normed[i - 1] } else { &tape.pre[i - 1] };
            for (r, (dp, a)) in d_prev.chunks_exact_mut(prev).zip(activation_source.chunks_exact(prev)).enumerate() {
                let dx = &tape.d_inputs[i][r * inputs..r * inputs + prev];
                for ((d, &g), &a) in dp.iter_mut().zip(dx).zip(a) {
                    *d = if a > 0.0 { g } else { 0.0 };
                }
                if self.layer_norm {
                    // y = (z − μ)·s: dz = s·(dy − mean(dy) − y·mean(dy·y)).
                    let s = tape.inv_std[i - 1][r];
                    let mean_g = dp.iter().sum::<f32>() / prev as f32;
                    let mean_gy = dp.iter().zip(a).map(|(g, y)| g * y).sum::<f32>() / prev as f32;
                    for (d, &y) in dp.iter_mut().zip(a) {
                        *d = s * (*d - mean_g - y * mean_gy);
                    }
                }
            }
        }
    }

    /// The gradient with respect to the joined input (rows × join dims, row-major) of the last
    /// `backward`, written into `out`.
    pub fn join_gradient(&self, tape: &Tape, out: &mut Vec<f32>) {
        out.clear();
        let Some(layer) = self.layers.get(self.join_at).filter(|_| self.join_at != 0) else { return };
        let own = self.layers[self.join_at - 1].outputs;
        for row in tape.d_inputs[self.join_at].chunks_exact(layer.inputs) {
            out.extend_from_slice(&row[own..]);
        }
    }

    /// `self ← (1 − τ)·self + τ·online` in place (Polyak averaging of a target network).
    pub fn polyak_towards(&mut self, online: &Self, tau: f32) {
        // Slice by slice (weights, then biases) rather than over one chained iterator, so
        // that the compiler vectorises the loop.
        let blend = |t: &mut [f32], o: &[f32]| {
            for (t, &o) in t.iter_mut().zip(o) {
                *t = *t * (1.0 - tau) + o * tau;
            }
        };
        for (t, o) in self.layers.iter_mut().zip(&online.layers) {
            blend(&mut t.weight, &o.weight);
            blend(&mut t.bias, &o.bias);
        }
    }
}

/// Adam's constants (burn's defaults, so that a learner of either implementation steps alike).
pub const ADAM_BETA_1: f32 = 0.9;
pub const ADAM_BETA_2: f32 = 0.999;
pub const ADAM_EPSILON: f32 = 1e-5;

/// Adam's moments for one network, updated in place.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    pub first: Vec<DenseWeights>,
    pub second: Vec<DenseWeights>,
    /// Steps taken.
    pub steps: u64,
}

impl Adam {
    pub fn new(net: &Mlp) -> Self {
        Self { first: net.zeros_like(), second: net.zeros_like(), steps: 0 }
    }

    /// One step of every parameter of `net` along `grads`, with learning rate `lr`.
    pub fn step(&mut self, net: &mut Mlp, grads: &[DenseWeights], lr: f32) {
        self.steps += 1;
        let t = i32::try_from(self.steps).unwrap_or(i32::MAX);
        let correction2 = (1.0 - ADAM_BETA_2.powi(t)).sqrt();
        let scale = lr * correction2 / (1.0 - ADAM_BETA_1.powi(t));
        let epsilon = ADAM_EPSILON * correction2;
        // Slice by slice (weights, then biases), so that the compiler vectorises the loop.
        let step = |p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]| {
            for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                *m = *m * ADAM_BETA_1 + g * (1.0 - ADAM_BETA_1);
                *v = *v * ADAM_BETA_2 + g * g * (1.0 - ADAM_BETA_2);
                *p -= scale * *m / (v.sqrt() + epsilon);
            }
        };
        for (((p, g), m), v) in net.layers.iter_mut().zip(grads).zip(&mut self.first).zip(&mut self.second) {
            step(&mut p.weight, &g.weight, &mut m.weight, &mut v.weight);
            step(&mut p.bias, &g.bias, &mut m.bias, &mut v.bias);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(m: usize, n: usize, k: usize, a: &[f32], at: bool, b: &[f32], bt: bool) -> Vec<f32> {
        let mut out = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                for l in 0..k {
                    let x = if at { a[l * m + i] } else { a[i * k + l] };
                    let y = if bt { b[j * k + l] } else { b[l * n + j] };
                    out[i * n + j] += x * y;
                }
            }
        }
        out
    }

    #[test]
    fn matmul_matches_the_definition_for_every_transpose() {
        let mut rng = SplitMix64::new(4);
        let (m, n, k) = (7, 5, 9);
        let a: Vec<f32> = (0..m * k).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
        let b: Vec<f32> = (0..k * n).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
        for at in [false, true] {
            for bt in [false, true] {
                for par in [parallelism(1), parallelism(2)] {
                    let want = naive(m, n, k, &a, at, &b, bt);
                    let mut got = vec![f32::NAN; m * n];
                    matmul(&mut got, (m, n, k), &a, at, &b, bt, false, par);
                    let mut acc = vec![1.0; m * n];
                    matmul(&mut acc, (m, n, k), &a, at, &b, bt, true, par);
                    for i in 0..m * n {
                        assert!((got[i] - want[i]).abs() < 1e-5, "{at} {bt}: {} vs {}", got[i], want[i]);
                        assert!((acc[i] - want[i] - 1.0).abs() < 1e-5, "accumulate {at} {bt}");
                    }
                }
            }
        }
    }

    /// Loss = Σ c ⊙ output for fixed random c, so dL/d(output) = c.
    fn loss(net: &Mlp, x: &[f32], join: Option<&[f32]>, rows: usize, c: &[f32]) -> f64 {
        let mut tape = Tape::default();
        net.forward(&mut tape, x, join, rows, Parallelism::None);
        tape.output().iter().zip(c).map(|(o, c)| f64::from(o * c)).sum()
    }

    fn d_last_pre(net: &Mlp, tape: &Tape, c: &[f32]) -> Vec<f32> {
        match net.output {
            OutputActivation::Linear => c.to_vec(),
            OutputActivation::Tanh => tape.output().iter().zip(c).map(|(a, c)| c * (1.0 - a * a)).collect(),
        }
    }

    /// Every analytic gradient (weights, biases, joined input) against central differences, for
    /// a critic-shaped net with and without LayerNorm and a tanh actor.
    #[test]
    fn backward_matches_finite_differences() {
        // Small enough that no ReLU kink lies within ±H of these inputs, large enough for f32.
        const H: f32 = 1e-3;
        let rows = 4;
        for (join_at, output, layer_norm) in [
            (1, OutputActivation::Linear, true),
            (1, OutputActivation::Linear, false),
            (0, OutputActivation::Tanh, false),
        ] {
            let mut rng = SplitMix64::new(21);
            let join_dims = if join_at == 0 { 0 } else { 2 };
            let net = Mlp::new(&[5, 6, 4, 3], join_at, join_dims, output, layer_norm, &mut rng);
            let x: Vec<f32> = (0..rows * 5).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
            let j: Vec<f32> = (0..rows * join_dims).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
            let join = (join_dims > 0).then_some(j.as_slice());
            let c: Vec<f32> = (0..rows * 3).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();

            let mut tape = Tape::default();
            net.forward(&mut tape, &x, join, rows, Parallelism::None);
            let d = d_last_pre(&net, &tape, &c);
            let mut grads = net.zeros_like();
            net.backward(&mut tape, &d, Some(&mut grads), Parallelism::None);
            let check = |analytic: f32, numeric: f64, what: &str| {
                let tol = 2e-3 + 2e-2 * numeric.abs();
                assert!((f64::from(analytic) - numeric).abs() < tol, "{what}: analytic {analytic}, numeric {numeric}");
            };
            for (l, grad) in grads.iter().enumerate() {
                for k in (0..grad.weight.len()).step_by(3) {
                    let (mut plus, mut minus) = (net.clone(), net.clone());
                    plus.layers[l].weight[k] += H;
                    minus.layers[l].weight[k] -= H;
                    let numeric =
                        (loss(&plus, &x, join, rows, &c) - loss(&minus, &x, join, rows, &c)) / f64::from(2.0 * H);
                    check(grad.weight[k], numeric, &format!("layer {l} weight {k} (ln {layer_norm})"));
                }
                for k in 0..grad.bias.len() {
                    let (mut plus, mut minus) = (net.clone(), net.clone());
                    plus.layers[l].bias[k] += H;
                    minus.layers[l].bias[k] -= H;
                    let numeric =
                        (loss(&plus, &x, join, rows, &c) - loss(&minus, &x, join, rows, &c)) / f64::from(2.0 * H);
                    check(grad.bias[k], numeric, &format!("layer {l} bias {k}"));
                }
            }
            if join_dims > 0 {
                // The join gradient alone (no weight gradients) equals the full pass's.
                let mut only = Tape::default();
                net.forward(&mut only, &x, join, rows, Parallelism::None);
                net.backward(&mut only, &d, None, Parallelism::None);
                let mut dj = Vec::new();
                net.join_gradient(&only, &mut dj);
                for k in 0..j.len() {
                    let (mut plus, mut minus) = (j.clone(), j.clone());
                    plus[k] += H;
                    minus[k] -= H;
                    let numeric = (loss(&net, &x, Some(&plus), rows, &c) - loss(&net, &x, Some(&minus), rows, &c))
                        / f64::from(2.0 * H);
                    check(dj[k], numeric, &format!("joined input {k}"));
                }
            }
        }
    }

    #[test]
    fn polyak_interpolates_and_adam_takes_its_first_step_of_size_lr() {
        let mut rng = SplitMix64::new(2);
        let a = Mlp::new(&[3, 4, 1], 0, 0, OutputActivation::Linear, false, &mut rng);
        let b = Mlp::new(&[3, 4, 1], 0, 0, OutputActivation::Linear, false, &mut rng);
        let mut mixed = a.clone();
        mixed.polyak_towards(&b, 0.25);
        for ((m, x), y) in mixed.layers.iter().zip(&a.layers).zip(&b.layers) {
            for k in 0..m.weight.len() {
                assert!((m.weight[k] - (0.75 * x.weight[k] + 0.25 * y.weight[k])).abs() < 1e-6);
            }
        }
        // Adam's first step moves every parameter by lr·sign(g) (up to ε).
        let mut net = a.clone();
        let mut grads = net.zeros_like();
        grads.iter_mut().for_each(|g| g.weight.iter_mut().enumerate().for_each(|(i, w)| *w = i as f32 - 3.5));
        let mut adam = Adam::new(&net);
        adam.step(&mut net, &grads, 0.01);
        for ((n, o), g) in net.layers.iter().zip(&a.layers).zip(&grads) {
            for k in 0..n.weight.len() {
                let moved = o.weight[k] - n.weight[k];
                assert!((moved - 0.01 * g.weight[k].signum()).abs() < 1e-4, "moved {moved}, g {}", g.weight[k]);
            }
            assert_eq!(n.bias, o.bias, "zero gradient, no move");
        }
        assert_eq!(adam.steps, 1);
    }
}

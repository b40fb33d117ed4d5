//! The frozen actor: a plain-f32 MLP laid out so that one call reads as little memory as it can.
//!
//! At the paper's size (136 → 3 × 512 → 2) the weights are 2.4 MB — more than a core's L2 — so
//! a forward pass is bound by memory bandwidth, not arithmetic. Weights are kept row-major
//! [inputs, outputs] (rows padded to 8 values) and a layer is computed as a sum of rows,
//! `y = b + Σᵢ xᵢ·W[i, :]`, over the *non-zero* inputs only: after a ReLU about half of them are
//! zero, and empty map regions make many observation values zero, so whole rows are never read.
//! Outputs are computed in blocks of 64 that stay in registers. On x86-64 an explicit AVX2 + FMA
//! kernel is chosen at load time when the CPU has it; elsewhere the portable loop is vectorised
//! by the compiler. Sums run in input order in both, and no call allocates.

use super::{Activation, PolicyBody, PolicyError};

/// Widest layer accepted (a sanity bound on files, far above the paper's 512).
pub const MAX_LAYER_WIDTH: usize = 8192;
const LANES: usize = 8;
/// Outputs accumulated together in registers (8 AVX vectors: enough independent FMAs to hide latency).
const BLOCK: usize = 64;

fn round_up(n: usize, m: usize) -> usize {
    n.div_ceil(m) * m
}

#[derive(Clone)]
struct PackedLayer {
    inputs: usize,
    outputs: usize,
    /// Row stride: outputs rounded up to 8.
    stride: usize,
    activation: Activation,
    /// [inputs, stride], zero padding.
    weight: Vec<f32>,
    bias: Vec<f32>,
}

#[derive(Clone)]
pub struct FrozenActor {
    layers: Vec<PackedLayer>,
    input_dims: usize,
    scratch_a: Vec<f32>,
    scratch_b: Vec<f32>,
    /// Indices of the non-zero inputs of the layer being computed.
    nonzero: Vec<u32>,
    #[cfg(target_arch = "x86_64")]
    avx2_fma: bool,
}

impl std::fmt::Debug for FrozenActor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let shape: Vec<_> = self.layers.iter().map(|l| (l.inputs, l.outputs, l.activation)).collect();
        f.debug_struct("FrozenActor").field("layers", &shape).finish()
    }
}

impl FrozenActor {
    /// Builds the actor, checking that the layers chain from the observation size to 2 outputs.
    pub fn new(body: &PolicyBody, path: &str) -> Result<Self, PolicyError> {
        let invalid = |field: String, reason: String| PolicyError::Invalid { path: path.into(), field, reason };
        let input_dims = body.observation.dims();
        if body.layers.is_empty() {
            return Err(invalid("layers".into(), "no layers".into()));
        }
        let mut expect = input_dims;
        let mut layers = Vec::with_capacity(body.layers.len());
        let mut widest = input_dims;
        for (i, l) in body.layers.iter().enumerate() {
            let (n_in, n_out) = (l.inputs as usize, l.outputs as usize);
            let field = |f: &str| format!("layers[{i}].{f}");
            if n_in != expect {
                return Err(invalid(field("inputs"), format!("{n_in}, but the previous stage gives {expect}")));
            }
            if n_out == 0 || n_out > MAX_LAYER_WIDTH {
                return Err(invalid(field("outputs"), format!("{n_out} is outside 1..={MAX_LAYER_WIDTH}")));
            }
            if l.weight.len() != n_in * n_out {
                return Err(invalid(field("weight"), format!("{} values, expected {n_in}×{n_out}", l.weight.len())));
            }
            if l.bias.len() != n_out {
                return Err(invalid(field("bias"), format!("{} values, expected {n_out}", l.bias.len())));
            }
            if let Some(k) = l.weight.iter().chain(&l.bias).position(|v| !v.is_finite()) {
                return Err(invalid(field("weight"), format!("value {k} is not finite")));
            }
            let stride = round_up(n_out, LANES);
            let mut weight = vec![0.0f32; n_in * stride];
            for (dst, src) in weight.chunks_exact_mut(stride).zip(l.weight.chunks_exact(n_out)) {
                dst[..n_out].copy_from_slice(src);
            }
            let mut bias = vec![0.0f32; stride];
            bias[..n_out].copy_from_slice(&l.bias);
            widest = widest.max(stride).max(n_in);
            layers.push(PackedLayer { inputs: n_in, outputs: n_out, stride, activation: l.activation, weight, bias });
            expect = n_out;
        }
        if expect != 2 {
            return Err(invalid(
                "layers".into(),
                format!("the last layer gives {expect} outputs, a drive action is 2"),
            ));
        }
        Ok(Self {
            layers,
            input_dims,
            scratch_a: vec![0.0; widest],
            scratch_b: vec![0.0; widest],
            nonzero: vec![0; widest],
            #[cfg(target_arch = "x86_64")]
            avx2_fma: std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
        })
    }

    /// Uses the portable kernel even where AVX2 is available (so tests cover both).
    #[cfg(test)]
    pub(crate) fn force_portable(&mut self) {
        #[cfg(target_arch = "x86_64")]
        {
            self.avx2_fma = false;
        }
    }

    pub fn input_dims(&self) -> usize {
        self.input_dims
    }

    /// The action in [−1, 1]² (for a tanh output) for one observation. `observation` must have
    /// [`Self::input_dims`] values; a wrong length or a non-finite value gives `None`.
    pub fn act(&mut self, observation: &[f32]) -> Option<[f32; 2]> {
        if observation.len() != self.input_dims || !observation.iter().all(|v| v.is_finite()) {
            return None;
        }
        let (mut x, mut y) = (&mut self.scratch_a, &mut self.scratch_b);
        x[..observation.len()].copy_from_slice(observation);
        for layer in &self.layers {
            // Branch-free compaction of the non-zero inputs.
            let mut nnz = 0;
            for (i, &v) in x[..layer.inputs].iter().enumerate() {
                self.nonzero[nnz] = i as u32;
                nnz += usize::from(v != 0.0);
            }
            let active = &self.nonzero[..nnz];
            #[cfg(target_arch = "x86_64")]
            {
                if self.avx2_fma {
                    // SAFETY: the CPU was checked for AVX2 and FMA when the actor was built.
                    unsafe { dense_avx2_fma(layer, active, x, y) };
                } else {
                    dense(layer, active, x, y);
                }
            }
            #[cfg(not(target_arch = "x86_64"))]
            dense(layer, active, x, y);
            let out = &mut y[..layer.outputs];
            match layer.activation {
                Activation::Relu => out.iter_mut().for_each(|v| *v = v.max(0.0)),
                Activation::Tanh => out.iter_mut().for_each(|v| *v = v.tanh()),
                Activation::Linear => {}
            }
            std::mem::swap(&mut x, &mut y);
        }
        Some([x[0], x[1]])
    }
}

/// The AVX2 + FMA kernel: [`dense`] with explicit 256-bit vectors (the auto-vectoriser splits
/// the portable loop into 128-bit pieces).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn dense_avx2_fma(layer: &PackedLayer, active: &[u32], x: &[f32], y: &mut [f32]) {
    use std::arch::x86_64::{__m256, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_set1_ps, _mm256_storeu_ps};
    const VECTORS: usize = BLOCK / LANES;
    let stride = layer.stride;
    // Proven by construction (scratch and index buffers are sized for the widest layer, and
    // `active` holds indices < inputs); checked because the loads below rely on it.
    assert!(y.len() >= stride && layer.bias.len() == stride && layer.weight.len() == layer.inputs * stride);
    assert!(active.iter().all(|&i| (i as usize) < layer.inputs && (i as usize) < x.len()));
    let w = layer.weight.as_ptr();
    let mut start = 0;
    while start < stride {
        let width = (stride - start).min(BLOCK);
        if width == BLOCK {
            let mut acc: [__m256; VECTORS] =
                // SAFETY: start + 64 ≤ stride = bias.len().
                std::array::from_fn(|k| unsafe { _mm256_loadu_ps(layer.bias.as_ptr().add(start + k * LANES)) });
            for &i in active {
                let xv = _mm256_set1_ps(x[i as usize]);
                // SAFETY: i < inputs, so row i spans [i·stride, (i+1)·stride) ⊂ weight, and
                // start + 64 ≤ stride.
                let row = unsafe { w.add(i as usize * stride + start) };
                for (k, a) in acc.iter_mut().enumerate() {
                    // SAFETY: see `row`.
                    *a = _mm256_fmadd_ps(unsafe { _mm256_loadu_ps(row.add(k * LANES)) }, xv, *a);
                }
            }
            for (k, a) in acc.iter().enumerate() {
                // SAFETY: start + 64 ≤ stride ≤ y.len().
                unsafe { _mm256_storeu_ps(y.as_mut_ptr().add(start + k * LANES), *a) };
            }
        } else {
            // Tail of fewer than 64 outputs, one vector at a time (width is a multiple of 8).
            let mut v = 0;
            while v < width {
                let off = start + v;
                // SAFETY: off + 8 ≤ stride.
                let mut a = unsafe { _mm256_loadu_ps(layer.bias.as_ptr().add(off)) };
                for &i in active {
                    // SAFETY: as above, off + 8 ≤ stride.
                    let wv = unsafe { _mm256_loadu_ps(w.add(i as usize * stride + off)) };
                    a = _mm256_fmadd_ps(wv, _mm256_set1_ps(x[i as usize]), a);
                }
                // SAFETY: off + 8 ≤ stride ≤ y.len().
                unsafe { _mm256_storeu_ps(y.as_mut_ptr().add(off), a) };
                v += LANES;
            }
        }
        start += width;
    }
}

/// y[..stride] = b + Σ_{i ∈ active} x[i]·W[i, :] (portable; vectorised by the compiler).
fn dense(layer: &PackedLayer, active: &[u32], x: &[f32], y: &mut [f32]) {
    let stride = layer.stride;
    let y = &mut y[..stride];
    for (out, b) in y.chunks_mut(BLOCK).zip(layer.bias.chunks(BLOCK)) {
        out.copy_from_slice(b);
    }
    let mut start = 0;
    while start < stride {
        let width = (stride - start).min(BLOCK);
        if width == BLOCK {
            let mut acc = [0.0f32; BLOCK];
            acc.copy_from_slice(&layer.bias[start..start + BLOCK]);
            for &i in active {
                let xi = x[i as usize];
                let row = &layer.weight[i as usize * stride + start..i as usize * stride + start + BLOCK];
                for (a, w) in acc.iter_mut().zip(row) {
                    *a += xi * w;
                }
            }
            y[start..start + BLOCK].copy_from_slice(&acc);
        } else {
            for &i in active {
                let xi = x[i as usize];
                let row = &layer.weight[i as usize * stride + start..i as usize * stride + start + width];
                for (a, w) in y[start..start + width].iter_mut().zip(row) {
                    *a += xi * w;
                }
            }
        }
        start += width;
    }
}

//! Per-feature observation standardisation for the learner, exported as a leading diagonal
//! linear layer of the policy so that the robot's frozen actor and the `.policy` format stay as
//! they are.
//!
//! The encoder's values already lie in roughly [0, 1], but their spreads differ by more than an
//! order of magnitude: the 112 map-point values of `ours-24` (counts and variances, up to 4)
//! outweigh the four goal and velocity values the task turns on, and most of them barely move.
//! Standardising gives every input the same footing at the first layer.
//!
//! The statistics are fitted once, on the warm-up experience, and then frozen: the networks see
//! one fixed input transform for the whole run (a running estimate would shift under the
//! critic's feet).
//!
//! Why a layer of its own and not folded into the first one (W′ = s·W, b′ = b − Σ μ·s·W, which
//! is the same function): in f32 the folded sum cancels large terms differently from the
//! trained one, and at the paper's width the exported actor then differs from the checkpoint by
//! 1.7e-5, above `verify`'s 1e-5. The diagonal layer rounds each standardised input once, as
//! training does, and costs the robot a 136-wide layer whose rows are read only for non-zero
//! inputs.

use crate::SimError;
use crate::learn::checkpoint::Tensors;
use crate::learn::mlp::DenseWeights;

/// Tensor names of the statistics inside `networks.safetensors`.
pub const MEAN_TENSOR: &str = "obs_norm.mean";
pub const SCALE_TENSOR: &str = "obs_norm.scale";

/// `x ↦ (x − mean) · scale`, per feature.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsNormalizer {
    pub mean: Vec<f32>,
    /// 1 / max(σ, floor).
    pub scale: Vec<f32>,
}

impl ObsNormalizer {
    /// Mean and spread of the rows of `observations` (row-major, `dims` per row). A feature whose
    /// standard deviation is below `std_floor` is divided by the floor instead: near-constant
    /// inputs (a region the robot has never looked at) are centred but not blown up into noise.
    pub fn fit(observations: &[f32], dims: usize, std_floor: f64) -> Result<Self, SimError> {
        let rows = observations.len().checked_div(dims).unwrap_or(0);
        if rows < 2 || observations.len() != rows * dims {
            return Err(SimError::Invalid(format!(
                "fitting the observation normaliser needs ≥ 2 rows of {dims} values, got {} values",
                observations.len()
            )));
        }
        let mut mean = vec![0.0f64; dims];
        for row in observations.chunks_exact(dims) {
            for (m, &x) in mean.iter_mut().zip(row) {
                *m += f64::from(x);
            }
        }
        mean.iter_mut().for_each(|m| *m /= rows as f64);
        let mut var = vec![0.0f64; dims];
        for row in observations.chunks_exact(dims) {
            for ((v, &x), m) in var.iter_mut().zip(row).zip(&mean) {
                *v += (f64::from(x) - m).powi(2);
            }
        }
        let scale = var.iter().map(|v| (1.0 / (v / (rows - 1) as f64).sqrt().max(std_floor)) as f32).collect();
        Ok(Self { mean: mean.into_iter().map(|m| m as f32).collect(), scale })
    }

    pub fn dims(&self) -> usize {
        self.mean.len()
    }

    /// Standardises every row of `rows` (row-major) in place.
    pub fn apply(&self, rows: &mut [f32]) {
        for row in rows.chunks_exact_mut(self.dims()) {
            for ((x, m), s) in row.iter_mut().zip(&self.mean).zip(&self.scale) {
                *x = (*x - m) * s;
            }
        }
    }

    /// The transform as a dense layer on raw inputs: diagonal weights `scale`, bias
    /// `−mean·scale` (to be run with a linear activation).
    pub fn as_layer(&self) -> DenseWeights {
        let dims = self.dims();
        let mut weight = vec![0.0f32; dims * dims];
        for (i, s) in self.scale.iter().enumerate() {
            weight[i * dims + i] = *s;
        }
        let bias = self.mean.iter().zip(&self.scale).map(|(m, s)| -m * s).collect();
        DenseWeights { inputs: dims, outputs: dims, weight, bias }
    }

    /// The named vectors a checkpoint stores.
    pub fn tensors(&self) -> [(String, Vec<f32>); 2] {
        [(MEAN_TENSOR.into(), self.mean.clone()), (SCALE_TENSOR.into(), self.scale.clone())]
    }

    /// The normaliser stored in a checkpoint's tensors; `None` when the run trained without one.
    pub fn from_tensors(tensors: &Tensors, dims: usize) -> Result<Option<Self>, SimError> {
        match (tensors.get(MEAN_TENSOR), tensors.get(SCALE_TENSOR)) {
            (None, None) => Ok(None),
            (Some((ms, mean)), Some((ss, scale))) => {
                if ms.as_slice() != [dims] || ss.as_slice() != [dims] {
                    return Err(SimError::Invalid(format!(
                        "{MEAN_TENSOR} {ms:?} / {SCALE_TENSOR} {ss:?}: expected [{dims}] (the observation's size)"
                    )));
                }
                if let Some(bad) = scale.iter().chain(mean).find(|v| !v.is_finite()) {
                    return Err(SimError::Invalid(format!("observation normaliser holds a non-finite value {bad}")));
                }
                Ok(Some(Self { mean: mean.clone(), scale: scale.clone() }))
            }
            _ => {
                Err(SimError::Invalid(format!("a checkpoint needs both {MEAN_TENSOR} and {SCALE_TENSOR}, or neither")))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use slamnav_util::rng::SplitMix64;

    fn rows(n: usize, dims: usize, seed: u64) -> Vec<f32> {
        let mut rng = SplitMix64::new(seed);
        (0..n * dims).map(|k| (rng.normal() * (0.01 + k as f64 % dims as f64) + 0.3) as f32).collect()
    }

    #[test]
    fn fitted_rows_have_zero_mean_and_unit_spread() {
        let mut data = rows(4000, 3, 1);
        // Feature 0 has σ = 0.01, below the floor: centred, but scaled by 1 / floor.
        let n = ObsNormalizer::fit(&data, 3, 0.05).unwrap();
        n.apply(&mut data);
        for f in 0..3 {
            let col: Vec<f64> = data.iter().skip(f).step_by(3).map(|&x| f64::from(x)).collect();
            let mean = col.iter().sum::<f64>() / col.len() as f64;
            let sd = (col.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / col.len() as f64).sqrt();
            assert!(mean.abs() < 1e-4, "feature {f}: mean {mean}");
            let want = if f == 0 { 0.01 / 0.05 } else { 1.0 };
            assert!((sd - want).abs() < 0.03, "feature {f}: sd {sd}, want {want}");
        }
    }

    #[test]
    fn the_layer_form_equals_normalising() {
        let dims = 5;
        let n = ObsNormalizer::fit(&rows(500, dims, 2), dims, 0.05).unwrap();
        let layer = n.as_layer();
        let mut rng = SplitMix64::new(3);
        for _ in 0..50 {
            let x: Vec<f32> = (0..dims).map(|_| rng.uniform(-1.0, 2.0) as f32).collect();
            let mut z = x.clone();
            n.apply(&mut z);
            for (j, want) in z.iter().enumerate() {
                let got = layer.bias[j] + (0..dims).map(|i| x[i] * layer.weight[i * dims + j]).sum::<f32>();
                assert!((got - want).abs() <= 1e-6 * want.abs().max(1.0), "{got} vs {want}");
            }
        }
    }

    #[test]
    fn checkpoint_tensors_round_trip_and_bad_ones_are_named() {
        let n = ObsNormalizer::fit(&rows(10, 2, 4), 2, 0.05).unwrap();
        let tensors: Tensors = n.tensors().into_iter().map(|(k, v)| (k, (vec![v.len()], v))).collect();
        assert_eq!(ObsNormalizer::from_tensors(&tensors, 2).unwrap(), Some(n));
        assert_eq!(ObsNormalizer::from_tensors(&Tensors::new(), 2).unwrap(), None);
        let e = ObsNormalizer::from_tensors(&tensors, 3).unwrap_err().to_string();
        assert!(e.contains("expected [3]"), "{e}");
        let mut half = tensors.clone();
        half.remove(SCALE_TENSOR);
        assert!(ObsNormalizer::from_tensors(&half, 2).unwrap_err().to_string().contains("both"));
        assert!(ObsNormalizer::fit(&[1.0, 2.0], 2, 0.05).is_err(), "one row has no spread");
    }
}

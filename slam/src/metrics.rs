//! Trajectory error metrics (Sturm et al. 2012): absolute trajectory error and relative pose
//! error, on timestamp-associated pose pairs.

use crate::align::rigid_align;
use nalgebra::{Isometry3, Point3};

/// RMSE of the position differences between estimated and true poses (already in one frame).
pub fn ate_rmse(pairs: &[(Isometry3<f64>, Isometry3<f64>)]) -> f64 {
    rmse(pairs.iter().map(|(e, g)| (e.translation.vector - g.translation.vector).norm()))
}

/// ATE after the rigid (Horn) alignment of the estimated positions onto the true ones.
pub fn ate_rmse_aligned(pairs: &[(Isometry3<f64>, Isometry3<f64>)]) -> Option<f64> {
    let est: Vec<Point3<f64>> = pairs.iter().map(|(e, _)| Point3::from(e.translation.vector)).collect();
    let gt: Vec<Point3<f64>> = pairs.iter().map(|(_, g)| Point3::from(g.translation.vector)).collect();
    let t = rigid_align(&est, &gt)?;
    Some(rmse(est.iter().zip(&gt).map(|(e, g)| (t * e - g).norm())))
}

/// Translational RPE over consecutive pairs (Δ = 1): ‖trans((Q₀⁻¹Q₁)⁻¹ (P₀⁻¹P₁))‖.
pub fn rpe_trans_rmse(pairs: &[(Isometry3<f64>, Isometry3<f64>)]) -> f64 {
    rmse(pairs.windows(2).map(|w| {
        let (p0, q0) = w[0];
        let (p1, q1) = w[1];
        let e = (q0.inverse() * q1).inverse() * (p0.inverse() * p1);
        e.translation.vector.norm()
    }))
}

/// A relocalisation farther than this from the truth is wrong (a pose that would end a
/// training episode as diverged: the paper's 0.15 m limit).
pub const WRONG_RELOCALISATION_M: f64 = 0.15;
/// The error bounds whose exceedance [`AccuracyReport`] counts, metres.
pub const ERROR_BOUNDS_M: [f64; 2] = [0.10, 0.15];

/// What tracking said of one frame, beside the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameVerdict {
    /// The pose SLAM reported Ok (None: lost or not initialised).
    pub estimate: Option<Isometry3<f64>>,
    pub truth: Option<Isometry3<f64>>,
    pub lost: bool,
    pub relocalised: bool,
}

/// Every Ok pose compared with the truth: how often tracking is wrong while it says Ok, not
/// only how often it says Ok.
#[derive(Debug, Clone, Default)]
pub struct AccuracyCheck {
    frames: usize,
    ok: usize,
    lost: usize,
    relocalisations: usize,
    wrong_relocalisations: usize,
    errors: Vec<f64>,
    pairs: Vec<(Isometry3<f64>, Isometry3<f64>)>,
}

/// [`AccuracyCheck`]'s figures.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AccuracyReport {
    pub frames: usize,
    pub ok_frames: usize,
    pub lost_frames: usize,
    pub relocalisations: usize,
    /// Relocalisations more than [`WRONG_RELOCALISATION_M`] from the truth.
    pub wrong_relocalisations: usize,
    /// ATE RMSE after a rigid alignment of the Ok poses onto the truth.
    pub ate_aligned_m: Option<f64>,
    /// Position error of the Ok poses as reported (no alignment): median and worst.
    pub median_ok_error_m: Option<f64>,
    pub worst_ok_error_m: Option<f64>,
    /// Share of the Ok frames (with a truth) more than 10 and 15 cm off.
    pub ok_over_10cm: f64,
    pub ok_over_15cm: f64,
}

impl AccuracyCheck {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn push(&mut self, v: &FrameVerdict) {
        self.frames += 1;
        self.lost += usize::from(v.lost);
        let Some(est) = v.estimate else { return };
        self.ok += 1;
        self.relocalisations += usize::from(v.relocalised);
        let Some(truth) = v.truth else { return };
        let e = (est.translation.vector - truth.translation.vector).norm();
        self.wrong_relocalisations += usize::from(v.relocalised && e > WRONG_RELOCALISATION_M);
        self.errors.push(e);
        self.pairs.push((est, truth));
    }

    pub fn report(&self) -> AccuracyReport {
        let mut sorted = self.errors.clone();
        sorted.sort_by(f64::total_cmp);
        let share = |bound: f64| {
            if sorted.is_empty() {
                0.0
            } else {
                sorted.iter().filter(|e| **e > bound).count() as f64 / sorted.len() as f64
            }
        };
        AccuracyReport {
            frames: self.frames,
            ok_frames: self.ok,
            lost_frames: self.lost,
            relocalisations: self.relocalisations,
            wrong_relocalisations: self.wrong_relocalisations,
            ate_aligned_m: ate_rmse_aligned(&self.pairs),
            median_ok_error_m: (!sorted.is_empty()).then(|| sorted[(sorted.len() - 1) / 2]),
            worst_ok_error_m: sorted.last().copied(),
            ok_over_10cm: share(ERROR_BOUNDS_M[0]),
            ok_over_15cm: share(ERROR_BOUNDS_M[1]),
        }
    }
}

fn rmse(errors: impl Iterator<Item = f64>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for e in errors {
        sum += e * e;
        n += 1;
    }
    if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn metrics_on_known_errors() {
        let gt: Vec<Isometry3<f64>> = (0..10)
            .map(|i| Isometry3::new(Vector3::new(i as f64 * 0.1, (i % 3) as f64 * 0.2, 0.0), Vector3::zeros()))
            .collect();
        let est: Vec<Isometry3<f64>> = gt
            .iter()
            .map(|g| Isometry3::new(g.translation.vector + Vector3::new(0.0, 0.02, 0.0), Vector3::zeros()))
            .collect();
        let pairs: Vec<_> = est.into_iter().zip(gt).collect();
        assert!((ate_rmse(&pairs) - 0.02).abs() < 1e-12);
        assert!(ate_rmse_aligned(&pairs).unwrap_or(1.0) < 1e-9, "a constant offset aligns away");
        assert!(rpe_trans_rmse(&pairs) < 1e-12, "a constant offset has no relative error");
    }

    #[test]
    fn the_accuracy_check_counts_what_ok_frames_got_wrong() {
        let at = |x: f64| Isometry3::new(Vector3::new(x, 0.0, 0.0), Vector3::zeros());
        let mut check = AccuracyCheck::new();
        // Ok and right, Ok and 12 cm off, a relocalisation 20 cm off, a lost frame.
        for (est, truth, reloc) in [(0.0, 0.0, false), (1.12, 1.0, false), (2.2, 2.0, true)] {
            check.push(&FrameVerdict {
                estimate: Some(at(est)),
                truth: Some(at(truth)),
                lost: false,
                relocalised: reloc,
            });
        }
        check.push(&FrameVerdict { estimate: None, truth: Some(at(3.0)), lost: true, relocalised: false });
        let r = check.report();
        assert_eq!((r.frames, r.ok_frames, r.lost_frames), (4, 3, 1));
        assert_eq!((r.relocalisations, r.wrong_relocalisations), (1, 1));
        assert!((r.worst_ok_error_m.unwrap() - 0.2).abs() < 1e-9);
        assert!((r.median_ok_error_m.unwrap() - 0.12).abs() < 1e-9);
        assert!((r.ok_over_10cm - 2.0 / 3.0).abs() < 1e-12 && (r.ok_over_15cm - 1.0 / 3.0).abs() < 1e-12);
    }
}

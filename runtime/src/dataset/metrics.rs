//! Trajectory error metrics (Sturm et al. 2012): absolute trajectory error and relative pose
//! error, on timestamp-associated pose pairs.

use crate::slam::align::rigid_align;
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
}

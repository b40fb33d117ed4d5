//! Rigid alignment of point sets (Kabsch/Horn): relocalisation hypotheses and trajectory
//! evaluation both need "the rotation and translation that best map these points onto those".

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion};

/// The rigid transform T minimising Σ‖T·src_i − dst_i‖² (no scale). None for fewer than three
/// points or a degenerate (collinear) configuration.
pub fn rigid_align(src: &[Point3<f64>], dst: &[Point3<f64>]) -> Option<Isometry3<f64>> {
    let n = src.len();
    if n < 3 || dst.len() != n {
        return None;
    }
    let cs = src.iter().fold(Point3::origin(), |a, p| a + p.coords) / n as f64;
    let cd = dst.iter().fold(Point3::origin(), |a, p| a + p.coords) / n as f64;
    let mut h = Matrix3::zeros();
    for (s, d) in src.iter().zip(dst) {
        h += (s - cs) * (d - cd).transpose();
    }
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    // Degenerate when the second singular value vanishes (points on a line).
    let sv = svd.singular_values;
    let mut sorted = [sv[0], sv[1], sv[2]];
    sorted.sort_by(|a, b| b.total_cmp(a));
    if sorted[1] <= 1e-9 * sorted[0].max(1e-12) {
        return None;
    }
    let mut r = v_t.transpose() * u.transpose();
    if r.determinant() < 0.0 {
        // Reflection: flip the axis of the smallest singular value (nalgebra does not sort
        // them, and for coplanar points that axis is the plane normal).
        let k = (0..3).min_by(|&a, &b| sv[a].total_cmp(&sv[b])).unwrap_or(2);
        let mut d = Matrix3::identity();
        d[(k, k)] = -1.0;
        r = v_t.transpose() * d * u.transpose();
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t = cd.coords - rot * cs.coords;
    Some(Isometry3::from_parts(Translation3::from(t), rot))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn recovers_a_known_transform() {
        let t = Isometry3::new(Vector3::new(1.0, -2.0, 0.5), Vector3::new(0.3, -0.2, 1.1));
        let src: Vec<Point3<f64>> =
            (0..20).map(|i| Point3::new(i as f64 * 0.3, (i * i % 7) as f64, (i % 3) as f64 - 1.0)).collect();
        let dst: Vec<Point3<f64>> = src.iter().map(|p| t * p).collect();
        let est = rigid_align(&src, &dst).unwrap();
        assert!((est.translation.vector - t.translation.vector).norm() < 1e-9);
        assert!(est.rotation.angle_to(&t.rotation) < 1e-9);
    }

    #[test]
    fn coplanar_points_align_without_reflection() {
        let t = Isometry3::new(Vector3::new(0.2, 0.1, 0.0), Vector3::new(0.0, 0.0, 0.4));
        let src: Vec<Point3<f64>> = (0..12).map(|i| Point3::new(i as f64 * 0.1, (i % 3) as f64 * 0.2, 0.0)).collect();
        let dst: Vec<Point3<f64>> = src.iter().map(|p| t * p).collect();
        let est = rigid_align(&src, &dst).unwrap();
        for (s, d) in src.iter().zip(&dst) {
            assert!((est * s - d).norm() < 1e-9);
        }
    }

    #[test]
    fn collinear_points_are_degenerate() {
        let src: Vec<Point3<f64>> = (0..5).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
        assert!(rigid_align(&src, &src).is_none());
        assert!(rigid_align(&src[..2], &src[..2]).is_none());
    }
}

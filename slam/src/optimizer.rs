//! Motion-only bundle adjustment (paper eqs. 1–2): the camera pose minimising the robust sum of
//! information-weighted reprojection errors of matched map points, with χ² outlier rejection.
//!
//! Levenberg–Marquardt on SE(3) with nalgebra; the update is applied on the left,
//! `T ← exp(δ) · T`, with δ = (υ, ω). A 6 × 6 system per iteration is too small for a general
//! solver crate to pay off; a Cholesky factorisation does it.

use crate::camera::PinholeCamera;
use nalgebra::{Isometry3, Matrix3, Matrix6, Point3, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// One matched map point as seen in the frame.
#[derive(Debug, Clone, Copy)]
pub struct PoseObservation {
    pub point: Point3<f64>,
    pub u: f64,
    pub v: f64,
    /// Virtual right coordinate; negative when the keypoint has no depth (monocular edge).
    pub u_right: f64,
    /// 1/σ² of the keypoint's pyramid level (for u and v).
    pub inv_sigma2: f64,
    /// 1/σ² of the disparity residual (u − u_R against bf/z).
    pub inv_sigma2_disparity: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PoseOptConfig {
    pub rounds: usize,
    pub iterations: usize,
    /// χ² (95 %) for 3-DoF (u, v, u_R) and 2-DoF (u, v) observations.
    pub chi2_stereo: f64,
    pub chi2_mono: f64,
    /// Stop when fewer inlier edges remain.
    pub min_edges: usize,
}

impl Default for PoseOptConfig {
    fn default() -> Self {
        Self { rounds: 4, iterations: 10, chi2_stereo: 7.815, chi2_mono: 5.991, min_edges: 10 }
    }
}

/// Result of a pose optimisation.
#[derive(Debug, Clone, Copy)]
pub struct PoseEstimate {
    pub camera_from_world: Isometry3<f64>,
    pub inliers: usize,
    /// Standard deviation of the camera position along its worst-determined axis, metres, from
    /// the inverse information matrix of the inlier observations (pixel noise σ = scale of the
    /// keypoint's level). Infinite when the pose is not determined at all.
    pub position_sigma_m: f64,
}

/// Worst-axis position σ from the information matrix of the (υ, ω) parametrisation: to first
/// order the camera centre moves by −Rᵀυ, so its covariance is the υ block of H⁻¹ rotated.
fn position_sigma(h: &Matrix6<f64>) -> f64 {
    let Some(cov) = h.try_inverse() else { return f64::INFINITY };
    let block = cov.fixed_view::<3, 3>(0, 0).into_owned();
    let eig = nalgebra::SymmetricEigen::new((block + block.transpose()) * 0.5);
    let max = eig.eigenvalues.iter().cloned().fold(0.0f64, f64::max);
    if max.is_finite() { max.max(0.0).sqrt() } else { f64::INFINITY }
}

fn information(
    camera: &PinholeCamera,
    pose: &Isometry3<f64>,
    obs: &[PoseObservation],
    outlier: &[bool],
) -> Matrix6<f64> {
    let mut h = Matrix6::<f64>::zeros();
    for (ob, _) in obs.iter().zip(outlier).filter(|(_, o)| !**o) {
        let e = edge(camera, pose, ob);
        if !e.valid {
            continue;
        }
        let rows = if e.stereo { 3 } else { 2 };
        for r in 0..rows {
            let info = if r == 2 { ob.inv_sigma2_disparity } else { ob.inv_sigma2 };
            let jr = Vector6::from_row_slice(&e.j[r]);
            h += info * jr * jr.transpose();
        }
    }
    h
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// exp of a twist (υ, ω) as an isometry (first-order exact translation: a retraction).
pub fn exp_se3(d: &Vector6<f64>) -> Isometry3<f64> {
    let w = Vector3::new(d[3], d[4], d[5]);
    let r = Rotation3::new(w);
    Isometry3::from_parts(Translation3::new(d[0], d[1], d[2]), UnitQuaternion::from_rotation_matrix(&r))
}

struct Edge {
    /// Residual dimension 2 or 3, squared error and Jacobian rows.
    chi2: f64,
    e: [f64; 3],
    j: [[f64; 6]; 3],
    stereo: bool,
    valid: bool,
}

fn edge(camera: &PinholeCamera, pose: &Isometry3<f64>, o: &PoseObservation) -> Edge {
    let pc = pose * o.point;
    let stereo = o.u_right >= 0.0;
    if pc.z <= 1e-6 {
        return Edge { chi2: f64::INFINITY, e: [0.0; 3], j: [[0.0; 6]; 3], stereo, valid: false };
    }
    let (x, y, z) = (pc.x, pc.y, pc.z);
    let iz = 1.0 / z;
    let iz2 = iz * iz;
    let u = camera.fx * x * iz + camera.cx;
    let v = camera.fy * y * iz + camera.cy;
    // Depth enters as disparity bf/z, whose noise (the sensor's) is far below a keypoint's
    // pixel noise: it gets its own information rather than sharing the level's.
    let disparity = camera.bf * iz;
    let e = [o.u - u, o.v - v, if stereo { (o.u - o.u_right) - disparity } else { 0.0 }];
    // d(proj)/d(pc)
    let du = [camera.fx * iz, 0.0, -camera.fx * x * iz2];
    let dv = [0.0, camera.fy * iz, -camera.fy * y * iz2];
    let dur = [0.0, 0.0, -camera.bf * iz2];
    // d(pc)/d(δ) = [I | −[pc]×]; residual Jacobian = −d(proj)/d(δ)
    let s = skew(&pc.coords);
    let row = |d: [f64; 3]| -> [f64; 6] {
        let mut r = [0.0; 6];
        for k in 0..3 {
            r[k] = -d[k];
        }
        for c in 0..3 {
            let mut acc = 0.0;
            for k in 0..3 {
                acc += d[k] * -s[(k, c)];
            }
            r[3 + c] = -acc;
        }
        r
    };
    let j = [row(du), row(dv), row(dur)];
    let chi2 =
        o.inv_sigma2 * (e[0] * e[0] + e[1] * e[1]) + if stereo { o.inv_sigma2_disparity * e[2] * e[2] } else { 0.0 };
    Edge { chi2, e, j, stereo, valid: true }
}

/// The χ² of one observation at `pose` (no Jacobian): None when behind the camera.
#[inline]
fn chi2_only(camera: &PinholeCamera, pose: &Isometry3<f64>, o: &PoseObservation) -> Option<(f64, bool)> {
    let pc = pose * o.point;
    if pc.z <= 1e-6 {
        return None;
    }
    let iz = 1.0 / pc.z;
    let u = camera.fx * pc.x * iz + camera.cx;
    let v = camera.fy * pc.y * iz + camera.cy;
    let stereo = o.u_right >= 0.0;
    let mut chi2 = o.inv_sigma2 * ((o.u - u).powi(2) + (o.v - v).powi(2));
    if stereo {
        chi2 += o.inv_sigma2_disparity * ((o.u - o.u_right) - camera.bf * iz).powi(2);
    }
    Some((chi2, stereo))
}

/// Huber weight for a squared error `chi2` with threshold `delta` on the error's norm.
fn huber_weight(chi2: f64, delta: f64) -> f64 {
    let r = chi2.sqrt();
    if r <= delta { 1.0 } else { delta / r }
}

fn robust_cost(chi2: f64, delta: Option<f64>) -> f64 {
    match delta {
        None => chi2,
        Some(d) => {
            let r = chi2.sqrt();
            if r <= d { chi2 } else { 2.0 * d * r - d * d }
        }
    }
}

/// Optimises `initial` against `obs`; `outlier` (same length) receives the final labels.
pub fn optimize_pose(
    camera: &PinholeCamera,
    initial: &Isometry3<f64>,
    obs: &[PoseObservation],
    outlier: &mut [bool],
    config: &PoseOptConfig,
) -> PoseEstimate {
    let mut pose = *initial;
    outlier.iter_mut().for_each(|o| *o = false);
    if obs.len() < config.min_edges.max(3) {
        return PoseEstimate { camera_from_world: pose, inliers: 0, position_sigma_m: f64::INFINITY };
    }
    let delta_stereo = config.chi2_stereo.sqrt();
    let delta_mono = config.chi2_mono.sqrt();
    for round in 0..config.rounds {
        let robust = round + 1 < config.rounds; // the last round drops the kernel
        let total = |p: &Isometry3<f64>, out: &[bool]| -> f64 {
            obs.iter()
                .zip(out)
                .filter(|(_, o)| !**o)
                .map(|(ob, _)| match chi2_only(camera, p, ob) {
                    Some((chi2, stereo)) => {
                        robust_cost(chi2, robust.then_some(if stereo { delta_stereo } else { delta_mono }))
                    }
                    None => 1e9,
                })
                .sum()
        };
        let mut lambda = 1e-5;
        let mut cost = total(&pose, outlier);
        for _ in 0..config.iterations {
            let mut h = Matrix6::<f64>::zeros();
            let mut b = Vector6::<f64>::zeros();
            for (ob, _) in obs.iter().zip(outlier.iter()).filter(|(_, o)| !**o) {
                let e = edge(camera, &pose, ob);
                if !e.valid {
                    continue;
                }
                let delta = if e.stereo { delta_stereo } else { delta_mono };
                let robust_w = if robust { huber_weight(e.chi2, delta) } else { 1.0 };
                let rows = if e.stereo { 3 } else { 2 };
                for r in 0..rows {
                    let info = if r == 2 { ob.inv_sigma2_disparity } else { ob.inv_sigma2 };
                    let w = info * robust_w;
                    let jr = Vector6::from_row_slice(&e.j[r]);
                    h += w * jr * jr.transpose();
                    b -= w * jr * e.e[r];
                }
            }
            let mut step = None;
            for _ in 0..8 {
                let mut a = h;
                for k in 0..6 {
                    a[(k, k)] += lambda * h[(k, k)].max(1e-9);
                }
                let Some(chol) = a.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let d = chol.solve(&b);
                let candidate = exp_se3(&d) * pose;
                let c = total(&candidate, outlier);
                if c < cost {
                    lambda = (lambda / 10.0).max(1e-9);
                    step = Some((candidate, c, d.norm()));
                    break;
                }
                lambda *= 10.0;
            }
            match step {
                Some((p, c, n)) => {
                    let gain = cost - c;
                    pose = p;
                    cost = c;
                    // Converged: a negligible step or relative decrease.
                    if n < 1e-10 || gain < 1e-6 * cost {
                        break;
                    }
                }
                None => break,
            }
        }
        // Re-label every edge against the χ² test at the current pose.
        let mut inliers = 0;
        for (ob, out) in obs.iter().zip(outlier.iter_mut()) {
            let e = edge(camera, &pose, ob);
            let th = if e.stereo { config.chi2_stereo } else { config.chi2_mono };
            *out = !e.valid || e.chi2 > th;
            inliers += (!*out) as usize;
        }
        if inliers < config.min_edges {
            break;
        }
    }
    let inliers = outlier.iter().filter(|o| !**o).count();
    let position_sigma_m = position_sigma(&information(camera, &pose, obs, outlier));
    PoseEstimate { camera_from_world: pose, inliers, position_sigma_m }
}

#[cfg(test)]
mod tests {
    use super::*;
    use slamnav_util::rng::SplitMix64;

    fn scene(n: usize, pose: &Isometry3<f64>, cam: &PinholeCamera, rng: &mut SplitMix64) -> Vec<PoseObservation> {
        (0..n)
            .map(|_| {
                // points 1–4 m ahead, spread over the view
                let z = 1.0 + 3.0 * rng.next_f64();
                let u = rng.next_f64() * (cam.width as f64 - 1.0);
                let v = rng.next_f64() * (cam.height as f64 - 1.0);
                let pc = cam.unproject(u, v, z);
                let pw = pose.inverse() * pc;
                let noise = |r: &mut SplitMix64| r.normal() * 0.5;
                PoseObservation {
                    point: pw,
                    u: u + noise(rng),
                    v: v + noise(rng),
                    u_right: u - cam.bf / z + noise(rng),
                    inv_sigma2: 1.0,
                    inv_sigma2_disparity: 1.0,
                }
            })
            .collect()
    }

    #[test]
    fn converges_from_a_perturbed_pose_despite_outliers() {
        let cam = PinholeCamera::from_hfov(640, 480, 58.0, 0.075);
        let truth = Isometry3::new(Vector3::new(0.3, -0.1, 0.5), Vector3::new(0.05, 0.4, -0.02));
        let mut rng = SplitMix64::new(3);
        let mut obs = scene(300, &truth, &cam, &mut rng);
        // 20 % gross outliers: wrong pixel positions.
        for o in obs.iter_mut().take(60) {
            o.u = rng.next_f64() * 639.0;
            o.v = rng.next_f64() * 479.0;
        }
        let start = exp_se3(&Vector6::new(0.08, -0.05, 0.1, 0.03, -0.05, 0.02)) * truth;
        let mut outlier = vec![false; obs.len()];
        let est = optimize_pose(&cam, &start, &obs, &mut outlier, &PoseOptConfig::default());
        let err = est.camera_from_world * truth.inverse();
        assert!(err.translation.vector.norm() < 0.005, "translation error {}", err.translation.vector.norm());
        assert!(err.rotation.angle() < 0.002, "rotation error {}", err.rotation.angle());
        let flagged = outlier.iter().take(60).filter(|o| **o).count();
        assert!(flagged >= 55, "{flagged} of 60 outliers rejected");
        let false_rejects = outlier.iter().skip(60).filter(|o| **o).count();
        assert!(false_rejects < 20, "{false_rejects} inliers rejected");
        assert_eq!(est.inliers, outlier.iter().filter(|o| !**o).count());
    }

    #[test]
    fn monocular_edges_work_too() {
        let cam = PinholeCamera::from_hfov(320, 240, 58.0, 0.075);
        let truth = Isometry3::new(Vector3::new(-0.2, 0.05, 0.1), Vector3::new(0.0, -0.3, 0.0));
        let mut rng = SplitMix64::new(9);
        let mut obs = scene(120, &truth, &cam, &mut rng);
        obs.iter_mut().for_each(|o| o.u_right = -1.0);
        let start = exp_se3(&Vector6::new(0.03, 0.02, -0.03, 0.01, 0.02, -0.01)) * truth;
        let mut outlier = vec![false; obs.len()];
        let est = optimize_pose(&cam, &start, &obs, &mut outlier, &PoseOptConfig::default());
        let err = est.camera_from_world * truth.inverse();
        assert!(err.translation.vector.norm() < 0.02, "{}", err.translation.vector.norm());
    }

    #[test]
    fn too_few_observations_report_zero_inliers() {
        let cam = PinholeCamera::from_hfov(320, 240, 58.0, 0.075);
        let mut rng = SplitMix64::new(1);
        let obs = scene(5, &Isometry3::identity(), &cam, &mut rng);
        let mut outlier = vec![false; 5];
        let est = optimize_pose(&cam, &Isometry3::identity(), &obs, &mut outlier, &PoseOptConfig::default());
        assert_eq!(est.inliers, 0);
    }
}

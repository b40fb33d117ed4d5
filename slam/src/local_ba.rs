//! Local bundle adjustment (ORB-SLAM2's `Optimizer::LocalBundleAdjustment`): the poses of a
//! keyframe neighbourhood and the points they see, refined together against every
//! observation of those points, with the keyframes outside the neighbourhood that also see them
//! held fixed.
//!
//! Levenberg–Marquardt on the joint problem with the Schur complement over the points: each
//! point couples only the few keyframes that see it, so the points' 3 × 3 blocks are inverted
//! one by one and the system left to factorise is the free poses' (6 per keyframe, a few
//! hundred unknowns at most), solved densely by Cholesky. Residuals are those of the pose
//! optimisation (`optimizer`): pixel (u, v) with the level's information, and for keypoints
//! with depth the disparity residual with its own information, under Huber kernels;
//! observations beyond χ² (95 %) after the first rounds are outliers and the rest is refined
//! without the kernel, as ORB-SLAM2 does (5 iterations, re-label, 10 more).
//!
//! A hand-written solver rather than a general one: the problem's shape (3-D points, SE(3)
//! poses, a left-multiplied twist as the pose update) and its size are fixed, the Schur
//! complement is what makes it cheap, and everything here is deterministic — the same input
//! gives the same bits, on the robot and in training.

use crate::camera::PinholeCamera;
use crate::optimizer::exp_se3;
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Matrix6, Matrix6x3, Point3, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// One keyframe pose of the problem.
#[derive(Debug, Clone, Copy)]
pub struct BaPose {
    pub camera_from_world: Isometry3<f64>,
    /// Held where it is (a keyframe outside the neighbourhood, or the map's first).
    pub fixed: bool,
}

/// One observation: point `point` seen by pose `pose` at keypoint (u, v), with the virtual
/// right coordinate `u_right` (negative: no depth, a 2-D observation).
#[derive(Debug, Clone, Copy)]
pub struct BaObservation {
    pub pose: usize,
    pub point: usize,
    pub u: f64,
    pub v: f64,
    pub u_right: f64,
    /// 1/σ² of the keypoint's pyramid level (u, v) and of the disparity residual.
    pub inv_sigma2: f64,
    pub inv_sigma2_disparity: f64,
}

/// The problem: poses, points and observations, refined in place by [`local_bundle_adjust`].
#[derive(Debug, Clone, Default)]
pub struct BaProblem {
    pub poses: Vec<BaPose>,
    pub points: Vec<Point3<f64>>,
    pub observations: Vec<BaObservation>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LocalBaConfig {
    /// LM iterations with the robust kernel, then (after outliers are re-labelled) without.
    pub robust_iterations: usize,
    pub refine_iterations: usize,
    /// χ² (95 %) for 3-DoF (u, v, u_R) and 2-DoF (u, v) observations.
    pub chi2_stereo: f64,
    pub chi2_mono: f64,
    /// Converged when an accepted step lowers the cost by less than this share of it: a
    /// keyframe's neighbourhood starts close to its optimum, and the last digits of the cost
    /// are not worth an iteration each.
    pub relative_gain: f64,
}

impl Default for LocalBaConfig {
    fn default() -> Self {
        Self { robust_iterations: 5, refine_iterations: 10, chi2_stereo: 7.815, chi2_mono: 5.991, relative_gain: 1e-3 }
    }
}

/// What an adjustment did.
#[derive(Debug, Clone, PartialEq)]
pub struct BaSummary {
    /// Per observation: beyond χ² (or behind its camera) at the end.
    pub outlier: Vec<bool>,
    /// Robust cost before and after.
    pub initial_cost: f64,
    pub final_cost: f64,
    pub iterations: usize,
}

/// Residual, χ² and Jacobians (w.r.t. the pose twist and the point) of one observation.
struct Linearised {
    rows: usize,
    e: [f64; 3],
    chi2: f64,
    j_pose: [[f64; 6]; 3],
    j_point: [[f64; 3]; 3],
}

fn project_residual(
    camera: &PinholeCamera,
    pose: &Isometry3<f64>,
    x: &Point3<f64>,
    o: &BaObservation,
) -> Option<([f64; 3], f64, bool)> {
    let pc = pose * x;
    if pc.z <= 1e-6 {
        return None;
    }
    let iz = 1.0 / pc.z;
    let u = camera.fx * pc.x * iz + camera.cx;
    let v = camera.fy * pc.y * iz + camera.cy;
    let stereo = o.u_right >= 0.0;
    let e = [o.u - u, o.v - v, if stereo { (o.u - o.u_right) - camera.bf * iz } else { 0.0 }];
    let chi2 =
        o.inv_sigma2 * (e[0] * e[0] + e[1] * e[1]) + if stereo { o.inv_sigma2_disparity * e[2] * e[2] } else { 0.0 };
    Some((e, chi2, stereo))
}

/// `rotation` is `pose`'s, as a matrix (computed once per pose, not per observation).
fn linearise(
    camera: &PinholeCamera,
    pose: &Isometry3<f64>,
    rotation: &Matrix3<f64>,
    x: &Point3<f64>,
    o: &BaObservation,
) -> Option<Linearised> {
    let (e, chi2, stereo) = project_residual(camera, pose, x, o)?;
    let pc = pose * x;
    let (px, py, pz) = (pc.x, pc.y, pc.z);
    let iz = 1.0 / pz;
    let iz2 = iz * iz;
    // d(u, v, disparity)/d(pc)
    let d = [
        [camera.fx * iz, 0.0, -camera.fx * px * iz2],
        [0.0, camera.fy * iz, -camera.fy * py * iz2],
        [0.0, 0.0, -camera.bf * iz2],
    ];
    let r = rotation;
    let rows = if stereo { 3 } else { 2 };
    let mut j_pose = [[0.0; 6]; 3];
    let mut j_point = [[0.0; 3]; 3];
    for (k, dk) in d.iter().enumerate().take(rows) {
        // d(pc)/d(υ, ω) = [I | −[pc]×], whose ω columns are (0, −pz, py), (pz, 0, −px) and
        // (−py, px, 0); the residual (observed − projected) has the negated Jacobian.
        let dw = [dk[1] * pz - dk[2] * py, -dk[0] * pz + dk[2] * px, dk[0] * py - dk[1] * px];
        j_pose[k] = [-dk[0], -dk[1], -dk[2], dw[0], dw[1], dw[2]];
        for c in 0..3 {
            j_point[k][c] = -(dk[0] * r[(0, c)] + dk[1] * r[(1, c)] + dk[2] * r[(2, c)]);
        }
    }
    Some(Linearised { rows, e, chi2, j_pose, j_point })
}

fn huber(chi2: f64, delta: f64) -> (f64, f64) {
    // (robust cost, weight)
    let r = chi2.sqrt();
    if r <= delta { (chi2, 1.0) } else { (2.0 * delta * r - delta * delta, delta / r) }
}

/// Refines the free poses and every point of `problem` in place; returns the outlier labels.
pub fn local_bundle_adjust(camera: &PinholeCamera, problem: &mut BaProblem, config: &LocalBaConfig) -> BaSummary {
    let n_obs = problem.observations.len();
    let mut outlier = vec![false; n_obs];
    // Free pose index per pose (None: fixed).
    let mut free_index = vec![None; problem.poses.len()];
    let mut n_free = 0;
    for (i, p) in problem.poses.iter().enumerate() {
        if !p.fixed {
            free_index[i] = Some(n_free);
            n_free += 1;
        }
    }
    let deltas = (config.chi2_stereo.sqrt(), config.chi2_mono.sqrt());
    let initial_cost =
        total_cost(camera, &problem.poses, &problem.points, &problem.observations, &outlier, Some(deltas));
    let mut iterations = 0;
    if n_free == 0 && problem.points.is_empty() {
        return BaSummary { outlier, initial_cost, final_cost: initial_cost, iterations };
    }
    for (robust, max_iterations) in [(true, config.robust_iterations), (false, config.refine_iterations)] {
        let kernel = robust.then_some(deltas);
        iterations += levenberg_marquardt(
            camera,
            problem,
            &outlier,
            &free_index,
            n_free,
            kernel,
            Stopping { max_iterations, relative_gain: config.relative_gain },
        );
        // Re-label every observation against χ² at the current estimate.
        for (o, out) in problem.observations.iter().zip(outlier.iter_mut()) {
            let pose = &problem.poses[o.pose].camera_from_world;
            *out = match project_residual(camera, pose, &problem.points[o.point], o) {
                Some((_, chi2, stereo)) => chi2 > if stereo { config.chi2_stereo } else { config.chi2_mono },
                None => true,
            };
        }
    }
    let final_cost = total_cost(camera, &problem.poses, &problem.points, &problem.observations, &outlier, None);
    BaSummary { outlier, initial_cost, final_cost, iterations }
}

fn total_cost(
    camera: &PinholeCamera,
    poses: &[BaPose],
    points: &[Point3<f64>],
    observations: &[BaObservation],
    outlier: &[bool],
    kernel: Option<(f64, f64)>,
) -> f64 {
    observations
        .iter()
        .zip(outlier)
        .filter(|(_, out)| !**out)
        .map(|(o, _)| {
            let pose = &poses[o.pose].camera_from_world;
            match project_residual(camera, pose, &points[o.point], o) {
                Some((_, chi2, stereo)) => match kernel {
                    Some((ds, dm)) => huber(chi2, if stereo { ds } else { dm }).0,
                    None => chi2,
                },
                // Behind the camera: a wall the step must not cross.
                None => 1e12,
            }
        })
        .sum()
}

/// When Levenberg–Marquardt stops: after this many iterations, or when an accepted step gains
/// less than `relative_gain` of the cost.
#[derive(Debug, Clone, Copy)]
struct Stopping {
    max_iterations: usize,
    relative_gain: f64,
}

/// Damped Gauss–Newton steps with the Schur complement; returns the iterations taken.
fn levenberg_marquardt(
    camera: &PinholeCamera,
    problem: &mut BaProblem,
    outlier: &[bool],
    free_index: &[Option<usize>],
    n_free: usize,
    kernel: Option<(f64, f64)>,
    stop: Stopping,
) -> usize {
    let Stopping { max_iterations, relative_gain } = stop;
    let n_points = problem.points.len();
    let mut lambda = 1e-4;
    let mut cost = total_cost(camera, &problem.poses, &problem.points, &problem.observations, outlier, kernel);
    // Observations per point (indices), built once.
    let mut by_point: Vec<Vec<usize>> = vec![Vec::new(); n_points];
    for (k, o) in problem.observations.iter().enumerate() {
        if !outlier[k] {
            by_point[o.point].push(k);
        }
    }
    // Blocks of the normal equations, and W_ij per observation with a free pose (the
    // pose-point coupling): allocated once, refilled every iteration.
    let mut u = vec![Matrix6::<f64>::zeros(); n_free];
    let mut bp = vec![Vector6::<f64>::zeros(); n_free];
    let mut v = vec![Matrix3::<f64>::zeros(); n_points];
    let mut bx = vec![Vector3::<f64>::zeros(); n_points];
    let mut w: Vec<Option<Matrix6x3<f64>>> = vec![None; problem.observations.len()];
    let mut taken = 0;
    for _ in 0..max_iterations {
        taken += 1;
        u.fill(Matrix6::zeros());
        bp.fill(Vector6::zeros());
        v.fill(Matrix3::zeros());
        bx.fill(Vector3::zeros());
        w.fill(None);
        let rotations: Vec<Matrix3<f64>> =
            problem.poses.iter().map(|p| p.camera_from_world.rotation.to_rotation_matrix().into_inner()).collect();
        for (k, o) in problem.observations.iter().enumerate() {
            if outlier[k] {
                continue;
            }
            let pose = &problem.poses[o.pose].camera_from_world;
            let Some(l) = linearise(camera, pose, &rotations[o.pose], &problem.points[o.point], o) else { continue };
            let robust_w = match kernel {
                Some((ds, dm)) => huber(l.chi2, if l.rows == 3 { ds } else { dm }).1,
                None => 1.0,
            };
            let fi = free_index[o.pose];
            let mut wij = Matrix6x3::<f64>::zeros();
            for r in 0..l.rows {
                let info = robust_w * if r == 2 { o.inv_sigma2_disparity } else { o.inv_sigma2 };
                let jp = Vector6::from_row_slice(&l.j_pose[r]);
                let jx = Vector3::from_row_slice(&l.j_point[r]);
                v[o.point] += info * jx * jx.transpose();
                bx[o.point] -= info * jx * l.e[r];
                if let Some(f) = fi {
                    u[f] += info * jp * jp.transpose();
                    bp[f] -= info * jp * l.e[r];
                    wij += info * jp * jx.transpose();
                }
            }
            if fi.is_some() {
                w[k] = Some(wij);
            }
        }
        let mut step = None;
        for _ in 0..8 {
            match solve_damped(&u, &bp, &v, &bx, &w, &by_point, problem, free_index, n_free, lambda) {
                Some((dp, dx)) => {
                    let candidate = apply(problem, free_index, &dp, &dx);
                    let c = total_cost(camera, &candidate.0, &candidate.1, &problem.observations, outlier, kernel);
                    if c < cost {
                        let norm = dp.norm() + dx.iter().map(|d| d.norm_squared()).sum::<f64>().sqrt();
                        step = Some((candidate, c, norm));
                        lambda = (lambda / 10.0).max(1e-9);
                        break;
                    }
                    lambda *= 10.0;
                }
                None => lambda *= 10.0,
            }
        }
        match step {
            Some(((poses, points), c, norm)) => {
                let gain = cost - c;
                problem.poses = poses;
                problem.points = points;
                cost = c;
                if norm < 1e-10 || gain < relative_gain * cost {
                    break;
                }
            }
            None => break,
        }
    }
    taken
}

/// One damped step: the points eliminated (Schur complement), the poses solved, the points
/// back-substituted. None when a block is singular at this damping.
#[allow(clippy::too_many_arguments)]
fn solve_damped(
    u: &[Matrix6<f64>],
    bp: &[Vector6<f64>],
    v: &[Matrix3<f64>],
    bx: &[Vector3<f64>],
    w: &[Option<Matrix6x3<f64>>],
    by_point: &[Vec<usize>],
    problem: &BaProblem,
    free_index: &[Option<usize>],
    n_free: usize,
    lambda: f64,
) -> Option<(DVector<f64>, Vec<Vector3<f64>>)> {
    let damp3 = |m: &Matrix3<f64>| {
        let mut d = *m;
        for k in 0..3 {
            d[(k, k)] += lambda * m[(k, k)].max(1e-9);
        }
        d
    };
    // V_j⁻¹ (damped); a point seen too weakly to invert is held still (δx = 0).
    let v_inv: Vec<Option<Matrix3<f64>>> = v.iter().map(|m| damp3(m).try_inverse()).collect();
    let dim = 6 * n_free;
    // Cholesky reads only the lower triangle of S (nalgebra's `Cholesky::new`), so only the
    // blocks (a, b) with b ≤ a are formed: half the pairs, and the same bits in what is read.
    let mut s = DMatrix::<f64>::zeros(dim, dim);
    let mut rhs = DVector::<f64>::zeros(dim);
    for (f, (uf, bf)) in u.iter().zip(bp).enumerate() {
        let mut d = *uf;
        for k in 0..6 {
            d[(k, k)] += lambda * uf[(k, k)].max(1e-9);
        }
        s.fixed_view_mut::<6, 6>(6 * f, 6 * f).copy_from(&d);
        rhs.fixed_rows_mut::<6>(6 * f).copy_from(bf);
    }
    let mut couplings: Vec<(usize, Matrix6x3<f64>)> = Vec::new();
    for (j, obs) in by_point.iter().enumerate() {
        let Some(vi) = v_inv[j] else { continue };
        couplings.clear();
        couplings.extend(obs.iter().filter_map(|&k| Some((free_index[problem.observations[k].pose]?, w[k]?))));
        for &(a, wa) in &couplings {
            let wa_vi = wa * vi;
            let r = wa_vi * bx[j];
            let mut block = rhs.fixed_rows_mut::<6>(6 * a);
            block -= r;
            for &(b, wb) in couplings.iter().filter(|(b, _)| *b <= a) {
                let mut sb = s.fixed_view_mut::<6, 6>(6 * a, 6 * b);
                sb -= wa_vi * wb.transpose();
            }
        }
    }
    let dp = if dim > 0 { s.cholesky()?.solve(&rhs) } else { DVector::zeros(0) };
    let dx = by_point
        .iter()
        .enumerate()
        .map(|(j, obs)| {
            let Some(vi) = v_inv[j] else { return Vector3::zeros() };
            let mut r = bx[j];
            for &k in obs {
                if let (Some(f), Some(wk)) = (free_index[problem.observations[k].pose], w[k]) {
                    r -= wk.transpose() * dp.fixed_rows::<6>(6 * f);
                }
            }
            vi * r
        })
        .collect();
    Some((dp, dx))
}

/// The poses and points after a step (the observations do not change).
fn apply(
    problem: &BaProblem,
    free_index: &[Option<usize>],
    dp: &DVector<f64>,
    dx: &[Vector3<f64>],
) -> (Vec<BaPose>, Vec<Point3<f64>>) {
    let mut poses = problem.poses.clone();
    for (pose, fi) in poses.iter_mut().zip(free_index) {
        if let Some(f) = fi {
            let d = Vector6::from_iterator(dp.fixed_rows::<6>(6 * f).iter().copied());
            pose.camera_from_world = exp_se3(&d) * pose.camera_from_world;
        }
    }
    let points = problem.points.iter().zip(dx).map(|(x, d)| x + d).collect();
    (poses, points)
}

#[cfg(test)]
mod tests {
    use super::*;
    use slamnav_util::rng::SplitMix64;

    /// Five keyframes along a corridor looking at a cloud of points 1–4 m ahead; noise-free
    /// projections. Points are kept when at least three keyframes see them, and as in the map a
    /// point's first observation has depth (it was created from it); every third later one has
    /// none (a keypoint beyond the sensor's range, say).
    fn scene(cam: &PinholeCamera, rng: &mut SplitMix64) -> (Vec<Isometry3<f64>>, Vec<Point3<f64>>, Vec<BaObservation>) {
        let poses: Vec<Isometry3<f64>> = (0..5)
            .map(|k| {
                let world_from_camera = Isometry3::new(
                    Vector3::new(0.15 * k as f64, 0.02 * k as f64, 0.0),
                    Vector3::new(0.0, 0.04 * k as f64, 0.0),
                );
                world_from_camera.inverse()
            })
            .collect();
        let mut points = Vec::new();
        let mut obs = Vec::new();
        while points.len() < 300 {
            let x = Point3::new(rng.next_f64() * 3.0 - 1.0, rng.next_f64() * 1.6 - 0.8, 1.0 + 3.0 * rng.next_f64());
            let seen: Vec<(usize, nalgebra::Point2<f64>, f64)> = poses
                .iter()
                .enumerate()
                .filter_map(|(i, pose)| {
                    let pc = pose * x;
                    let uv = cam.project(&pc);
                    (pc.z > 0.1 && cam.in_image(uv.x, uv.y)).then_some((i, uv, pc.z))
                })
                .collect();
            if seen.len() < 3 {
                continue;
            }
            let j = points.len();
            points.push(x);
            for (n, (i, uv, z)) in seen.into_iter().enumerate() {
                let u_right = if n > 0 && (i + j) % 3 == 0 { -1.0 } else { uv.x - cam.bf / z };
                obs.push(BaObservation {
                    pose: i,
                    point: j,
                    u: uv.x,
                    v: uv.y,
                    u_right,
                    inv_sigma2: 1.0,
                    inv_sigma2_disparity: 4.0,
                });
            }
        }
        (poses, points, obs)
    }

    #[test]
    fn recovers_known_poses_and_points_from_perturbed_starts() {
        let cam = PinholeCamera::from_hfov(640, 480, 58.0, 0.075);
        let mut rng = SplitMix64::new(11);
        let (poses, points, obs) = scene(&cam, &mut rng);
        let mut problem = BaProblem {
            // The first two are held (the gauge: ORB-SLAM2 fixes keyframes outside the window).
            poses: poses
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let nudge = if i < 2 {
                        Vector6::zeros()
                    } else {
                        Vector6::new(0.03, -0.02, 0.04, 0.01, -0.015, 0.008) * (i as f64 / 4.0)
                    };
                    BaPose { camera_from_world: exp_se3(&nudge) * p, fixed: i < 2 }
                })
                .collect(),
            points: points.iter().map(|x| x + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.03).collect(),
            observations: obs.clone(),
        };
        let summary = local_bundle_adjust(&cam, &mut problem, &LocalBaConfig::default());
        assert!(summary.final_cost < 1e-6 * summary.initial_cost.max(1.0), "{summary:?}");
        for (k, (got, want)) in problem.poses.iter().zip(&poses).enumerate() {
            let d = got.camera_from_world * want.inverse();
            assert!(d.translation.vector.norm() < 1e-5 && d.rotation.angle() < 1e-6, "pose {k}: {d:?}");
        }
        let worst = problem.points.iter().zip(&points).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        assert!(worst < 1e-4, "worst point error {worst}");
        assert!(summary.outlier.iter().all(|o| !o), "no outliers in noise-free data");
    }

    #[test]
    fn gross_outliers_are_labelled_and_do_not_pull_the_solution() {
        let cam = PinholeCamera::from_hfov(320, 240, 58.0, 0.075);
        let mut rng = SplitMix64::new(5);
        let (poses, points, mut obs) = scene(&cam, &mut rng);
        for o in obs.iter_mut() {
            o.u += 0.3 * rng.normal();
            o.v += 0.3 * rng.normal();
        }
        // 5 % of the observations 20–40 px off.
        let n = obs.len();
        let bad: Vec<usize> = (0..n).filter(|k| k % 20 == 7).collect();
        for &k in &bad {
            obs[k].u += 20.0 + 20.0 * rng.next_f64();
        }
        let mut problem = BaProblem {
            poses: poses.iter().enumerate().map(|(i, p)| BaPose { camera_from_world: *p, fixed: i < 2 }).collect(),
            points: points.clone(),
            observations: obs,
        };
        let summary = local_bundle_adjust(&cam, &mut problem, &LocalBaConfig::default());
        assert!(bad.iter().all(|&k| summary.outlier[k]), "every gross outlier labelled");
        let flagged_good = (0..n).filter(|k| !bad.contains(k) && summary.outlier[*k]).count();
        assert!(flagged_good * 50 < n, "{flagged_good} good observations labelled outliers of {n}");
        for (got, want) in problem.poses.iter().zip(&poses) {
            let d = got.camera_from_world * want.inverse();
            assert!(d.translation.vector.norm() < 0.01, "{d:?}");
        }
    }

    #[test]
    fn the_same_input_gives_the_same_bits() {
        let cam = PinholeCamera::from_hfov(320, 240, 58.0, 0.075);
        let mut rng = SplitMix64::new(2);
        let (poses, points, obs) = scene(&cam, &mut rng);
        let problem = BaProblem {
            poses: poses
                .iter()
                .enumerate()
                .map(|(i, p)| BaPose {
                    camera_from_world: exp_se3(&(Vector6::repeat(0.004) * i as f64)) * p,
                    fixed: i == 0,
                })
                .collect(),
            points,
            observations: obs,
        };
        let (mut a, mut b) = (problem.clone(), problem);
        local_bundle_adjust(&cam, &mut a, &LocalBaConfig::default());
        local_bundle_adjust(&cam, &mut b, &LocalBaConfig::default());
        for (x, y) in a.poses.iter().zip(&b.poses) {
            assert_eq!(x.camera_from_world.to_homogeneous(), y.camera_from_world.to_homogeneous());
        }
        assert_eq!(a.points, b.points);
    }
}

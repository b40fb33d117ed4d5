//! Camera pose from 2-D–3-D matches: SQPnP (the `sqpnp_simple` crate) inside RANSAC, the
//! hypothesis generator of relocalisation (ORB-SLAM2 uses EPnP there).
//!
//! SQPnP is globally optimal for any number of points from three on and, unlike EPnP, has no
//! degenerate case for coplanar points — the common case here, where a relocalising view often
//! sees one wall. Unlike a rigid 3-D–3-D alignment it needs no depth at the keypoint, so matches
//! beyond the sensor's range count too.

use crate::camera::PinholeCamera;
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use slamnav_util::rng::SplitMix64;

/// One match: a map point and the (undistorted) keypoint it was matched to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PnpMatch {
    pub world: Point3<f64>,
    pub pixel: Point2<f64>,
    /// Pyramid level of the keypoint (its pixel noise grows with the level's scale).
    pub level: u8,
}

/// RANSAC settings; defaults are ORB-SLAM2's relocalisation values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PnpRansacConfig {
    /// Probability of drawing at least one all-inlier sample, for the adaptive iteration count.
    pub confidence: f64,
    pub max_iterations: usize,
    /// Matches per hypothesis (SQPnP needs three; a fourth removes P3P's ambiguity).
    pub sample_size: usize,
    /// Inliers a hypothesis needs to be accepted.
    pub min_inliers: usize,
    /// χ² bound of an inlier's squared reprojection error over its level's variance (2 DOF,
    /// 95 %).
    pub chi2: f64,
}

impl Default for PnpRansacConfig {
    fn default() -> Self {
        Self { confidence: 0.99, max_iterations: 300, sample_size: 4, min_inliers: 10, chi2: 5.991 }
    }
}

/// A pose hypothesis and which matches agree with it.
#[derive(Debug, Clone, PartialEq)]
pub struct PnpSolution {
    pub camera_from_world: Isometry3<f64>,
    pub inliers: Vec<bool>,
    pub inlier_count: usize,
    /// Hypotheses drawn before the adaptive stop (or the cap).
    pub iterations: usize,
}

/// SQPnP on all `matches`: the camera pose that minimises their squared reprojection errors in
/// normalised image coordinates; None for fewer than three matches or a degenerate set.
pub fn solve_pnp(camera: &PinholeCamera, matches: &[&PnpMatch]) -> Option<Isometry3<f64>> {
    if matches.len() < 3 {
        return None;
    }
    let world: Vec<(f64, f64, f64)> = matches.iter().map(|m| (m.world.x, m.world.y, m.world.z)).collect();
    let normalised: Vec<(f64, f64)> =
        matches.iter().map(|m| ((m.pixel.x - camera.cx) / camera.fx, (m.pixel.y - camera.cy) / camera.fy)).collect();
    let ((rx, ry, rz), (tx, ty, tz)) = sqpnp_simple::sqpnp_solve(&world, &normalised)?;
    let pose = Isometry3::from_parts(
        Translation3::new(tx, ty, tz),
        UnitQuaternion::from_scaled_axis(Vector3::new(rx, ry, rz)),
    );
    (pose.translation.vector.iter().chain(pose.rotation.coords.iter()).all(|v| v.is_finite())).then_some(pose)
}

/// Marks the matches whose reprojection under `pose` is within the χ² bound; returns the count.
fn score(
    camera: &PinholeCamera,
    matches: &[PnpMatch],
    inv_sigma2: &[f64],
    chi2: f64,
    pose: &Isometry3<f64>,
    inliers: &mut [bool],
) -> usize {
    let mut n = 0;
    for (m, inlier) in matches.iter().zip(inliers.iter_mut()) {
        let pc = pose * m.world;
        *inlier = pc.z > 0.0 && {
            let e = camera.project(&pc) - m.pixel;
            let w = inv_sigma2.get(m.level as usize).copied().unwrap_or(1.0);
            e.norm_squared() * w < chi2
        };
        n += usize::from(*inlier);
    }
    n
}

/// RANSAC over SQPnP hypotheses from `sample_size` matches, stopped adaptively at the
/// requested confidence, then SQPnP refit on the best hypothesis's inliers. `inv_sigma2[l]` is
/// 1/σ² of a keypoint at level l (pixels⁻²). Deterministic for a given `seed`.
pub fn ransac_pnp(
    camera: &PinholeCamera,
    matches: &[PnpMatch],
    inv_sigma2: &[f64],
    config: &PnpRansacConfig,
    seed: u64,
) -> Option<PnpSolution> {
    let mut rng = SplitMix64::new(seed);
    let sample_size = config.sample_size.max(3);
    let n = matches.len();
    if n < sample_size.max(config.min_inliers) {
        return None;
    }
    let mut best: Option<(usize, Isometry3<f64>)> = None;
    let mut inliers = vec![false; n];
    let mut needed = config.max_iterations;
    let mut iterations = 0;
    let mut sample: Vec<usize> = Vec::with_capacity(sample_size);
    while iterations < needed.min(config.max_iterations) {
        iterations += 1;
        sample.clear();
        while sample.len() < sample_size {
            let i = rng.below(n as u64) as usize;
            if !sample.contains(&i) {
                sample.push(i);
            }
        }
        let chosen: Vec<&PnpMatch> = sample.iter().map(|&i| &matches[i]).collect();
        let Some(pose) = solve_pnp(camera, &chosen) else { continue };
        let count = score(camera, matches, inv_sigma2, config.chi2, &pose, &mut inliers);
        if best.is_none_or(|(b, _)| count > b) {
            best = Some((count, pose));
            // Iterations for `confidence` of one all-inlier sample at this inlier ratio.
            let w = (count as f64 / n as f64).powi(sample_size as i32);
            needed = if w >= 1.0 {
                iterations
            } else if w <= 0.0 {
                config.max_iterations
            } else {
                ((1.0 - config.confidence).ln() / (1.0 - w).ln()).ceil().max(1.0) as usize
            };
        }
    }
    let (count, pose) = best?;
    if count < config.min_inliers {
        return None;
    }
    // Refit on the consensus and keep the refit only if it explains at least as many matches.
    score(camera, matches, inv_sigma2, config.chi2, &pose, &mut inliers);
    let consensus: Vec<&PnpMatch> = matches.iter().zip(&inliers).filter(|(_, i)| **i).map(|(m, _)| m).collect();
    let mut solution =
        PnpSolution { camera_from_world: pose, inliers: inliers.clone(), inlier_count: count, iterations };
    if let Some(refit) = solve_pnp(camera, &consensus) {
        let refit_count = score(camera, matches, inv_sigma2, config.chi2, &refit, &mut inliers);
        if refit_count >= count {
            solution = PnpSolution { camera_from_world: refit, inliers, inlier_count: refit_count, iterations };
        }
    }
    Some(solution)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> PinholeCamera {
        PinholeCamera::from_hfov(640, 480, 58.0, 0.075)
    }

    fn truth() -> Isometry3<f64> {
        Isometry3::new(Vector3::new(0.3, -0.2, 0.5), Vector3::new(0.05, -0.4, 0.1))
    }

    /// Matches of points seen by `truth()`, with `outliers` of every `of` replaced by a wrong
    /// pixel, and pixel noise of `noise_px`.
    fn matches(planar: bool, count: usize, outliers: usize, of: usize, noise_px: f64, seed: u64) -> Vec<PnpMatch> {
        let (cam, pose) = (camera(), truth());
        let mut rng = SplitMix64::new(seed);
        let mut out = Vec::new();
        while out.len() < count {
            let (u, v) = (rng.next_f64() * 620.0 + 10.0, rng.next_f64() * 460.0 + 10.0);
            // A wall 2.5 m in front, or points spread over 1–4 m of depth.
            let z = if planar { 2.5 } else { 1.0 + 3.0 * rng.next_f64() };
            let world = pose.inverse() * cam.unproject(u, v, z);
            let i = out.len();
            let pixel = if i % of < outliers {
                Point2::new(rng.next_f64() * 640.0, rng.next_f64() * 480.0)
            } else {
                Point2::new(u + noise_px * rng.normal(), v + noise_px * rng.normal())
            };
            out.push(PnpMatch { world, pixel, level: (i % 3) as u8 });
        }
        out
    }

    fn errors(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
        let d = a.inverse() * b;
        (d.translation.vector.norm(), d.rotation.angle().to_degrees())
    }

    const INV_SIGMA2: [f64; 3] = [1.0, 1.0 / 1.44, 1.0 / 2.0736];

    #[test]
    fn exact_matches_give_the_pose() {
        for planar in [false, true] {
            let m = matches(planar, 30, 0, 1, 0.0, 1);
            let refs: Vec<&PnpMatch> = m.iter().collect();
            let pose = solve_pnp(&camera(), &refs).expect("a pose");
            let (t, r) = errors(&pose, &truth());
            assert!(t < 1e-6 && r < 1e-6, "planar {planar}: {t} m, {r}°");
        }
    }

    #[test]
    fn ransac_finds_the_pose_among_forty_percent_outliers() {
        for (planar, seed) in [(false, 2), (true, 3), (false, 4), (true, 5)] {
            let m = matches(planar, 100, 2, 5, 0.7, seed);
            let s = ransac_pnp(&camera(), &m, &INV_SIGMA2, &PnpRansacConfig::default(), seed).expect("a pose");
            let (t, r) = errors(&s.camera_from_world, &truth());
            assert!(t < 0.02 && r < 0.3, "planar {planar}: {t:.4} m, {r:.3}°");
            // the inliers are the true matches (a random pixel can land near its true place)
            let wrong = (0..m.len()).filter(|&i| s.inliers[i] != (i % 5 >= 2)).count();
            assert!(wrong <= 2, "planar {planar}: {wrong} matches misclassified");
            assert!(s.iterations < 300, "adaptive stop: {} iterations", s.iterations);
        }
    }

    #[test]
    fn too_few_matches_or_no_consensus_gives_none() {
        let m = matches(false, 8, 0, 1, 0.0, 6);
        assert!(ransac_pnp(&camera(), &m, &INV_SIGMA2, &PnpRansacConfig::default(), 0).is_none());
        // every match wrong: no hypothesis gathers ten inliers
        let m = matches(false, 60, 1, 1, 0.0, 7);
        assert!(ransac_pnp(&camera(), &m, &INV_SIGMA2, &PnpRansacConfig::default(), 0).is_none());
        assert!(solve_pnp(&camera(), &[]).is_none());
    }

    #[test]
    fn deterministic_for_a_seed() {
        let m = matches(true, 80, 1, 4, 0.5, 8);
        let run = || ransac_pnp(&camera(), &m, &INV_SIGMA2, &PnpRansacConfig::default(), 9);
        assert_eq!(run(), run());
    }
}

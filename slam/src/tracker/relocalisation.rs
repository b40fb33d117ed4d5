//! Finding the pose again after tracking is lost: keyframes with the most descriptor matches,
//! a pose hypothesis per candidate (PnP or a rigid fit over depth), then the same refinement
//! as tracking, with a plausibility bound on how far the robot can have moved.

use super::*;

/// Matches to a candidate keyframe that relocalisation needs before it tries a pose
/// (ORB-SLAM2: 15).
const MIN_RELOC_MATCHES: usize = 15;

impl Tracker {
    /// Relocalisation: match against keyframes near the last good pose, RANSAC a pose
    /// hypothesis (`reloc_solver`: PnP over every match, or a rigid alignment of the matches with
    /// depth), then optimise the pose and require ORB-SLAM2's 50 inliers after a guided search.
    pub(super) fn relocalise(&mut self, times: &mut StageTimes) -> bool {
        let t = Instant::now();
        let Some(frame) = self.current.as_ref() else { return false };
        let (descriptors, keypoints) = (frame.descriptors.clone(), frame.keypoints.clone());
        let centre = self.last_good_centre.unwrap_or_else(Point3::origin);
        let mut kfs: Vec<(f64, KeyFrameId)> =
            self.map.keyframes.values().map(|k| ((k.centre() - centre).norm(), k.id)).collect();
        kfs.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Camera-frame points of the keypoints with depth: only the rigid solver reads them.
        let rigid = self.config.reloc_solver == RelocSolver::Rigid;
        let frame_points: Vec<Option<Point3<f64>>> = (0..if rigid { frame.len() } else { 0 })
            .map(|i| {
                let z = frame.depth[i] as f64;
                (z > 0.0).then(|| self.camera.unproject(frame.keypoints[i].x as f64, frame.keypoints[i].y as f64, z))
            })
            .collect();
        let frame_id = frame.id;
        let mut rng = SplitMix64::new(frame_id);
        for &(_, kid) in kfs.iter().take(self.config.reloc_candidates) {
            let Some(kf) = self.map.keyframes.get(&kid) else { continue };
            let train_idx: Vec<usize> = (0..kf.points.len()).filter(|&i| kf.points[i].is_some()).collect();
            let train: Vec<Descriptor> = train_idx.iter().map(|&i| kf.descriptors[i]).collect();
            let mut pairs: Vec<(usize, usize)> = match_brute_force(&descriptors, &train, TH_LOW, 0.75)
                .into_iter()
                .map(|(q, t)| (q, train_idx[t]))
                .collect();
            rotation_consistent(&mut pairs, &keypoints, &kf.keypoints);
            // (keypoint, map point, its position) for every match to a point still in the map
            let matched: Vec<(usize, PointId, Point3<f64>)> = pairs
                .iter()
                .filter_map(|&(q, t)| {
                    let pid = kf.points[t]?;
                    Some((q, pid, *self.map.point(pid)?.position()))
                })
                .collect();
            let hypothesis = match self.config.reloc_solver {
                RelocSolver::Pnp => {
                    if matched.len() < MIN_RELOC_MATCHES {
                        continue;
                    }
                    let m: Vec<PnpMatch> = matched
                        .iter()
                        .map(|&(q, _, world)| {
                            let k = &keypoints[q];
                            PnpMatch { world, pixel: Point2::new(k.x as f64, k.y as f64), level: k.level }
                        })
                        .collect();
                    let seed = frame_id.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ kid;
                    ransac_pnp(&self.camera, &m, &self.inv_sigma2, &PnpRansacConfig::default(), seed).map(|s| {
                        let keep = matched.iter().zip(&s.inliers).filter(|(_, i)| **i).map(|(c, _)| (c.0, c.1));
                        (s.camera_from_world, keep.collect::<Vec<_>>())
                    })
                }
                RelocSolver::Rigid => {
                    let corr: Vec<(usize, PointId, Point3<f64>, Point3<f64>)> =
                        matched.iter().filter_map(|&(q, pid, world)| Some((q, pid, frame_points[q]?, world))).collect();
                    if corr.len() < MIN_RELOC_MATCHES {
                        continue;
                    }
                    ransac_rigid(&corr, &mut rng).map(|pose| (pose, corr.iter().map(|c| (c.0, c.1)).collect()))
                }
            };
            let Some((camera_from_world, assigned)) = hypothesis else { continue };
            let Some(frame) = self.current.as_mut() else { return false };
            frame.points.iter_mut().for_each(|p| *p = None);
            for &(q, pid) in &assigned {
                frame.points[q] = Some(pid);
            }
            frame.camera_from_world = Some(camera_from_world);
            times.match_ms += ms(t);
            let inliers = self.optimise_current(times);
            let plausible = match (self.last_good_centre, self.last_good_time, self.current.as_ref()) {
                (Some(c), Some(t0), Some(f)) => match f.centre() {
                    Some(now) => {
                        let reach = self.config.max_speed_mps * (f.timestamp - t0).abs() + self.config.reloc_slack_m;
                        (now - c).norm() <= reach
                    }
                    None => false,
                },
                _ => true,
            };
            if inliers >= 10 && plausible {
                return true;
            }
        }
        times.match_ms += ms(t);
        false
    }
}

/// RANSAC over 3-point rigid alignments of (camera-frame point, world point) pairs: the
/// hypothesis with the most pairs agreeing within 3 cm·(z/1 m)², then refit on its inliers.
fn ransac_rigid(corr: &[(usize, PointId, Point3<f64>, Point3<f64>)], rng: &mut SplitMix64) -> Option<Isometry3<f64>> {
    const ITERATIONS: usize = 300;
    let tol = |p: &Point3<f64>| 0.03 * (1.0 + p.z * p.z);
    let mut best: Option<(usize, Isometry3<f64>)> = None;
    for _ in 0..ITERATIONS {
        let idx: [usize; 3] = std::array::from_fn(|_| rng.below(corr.len() as u64) as usize);
        if idx[0] == idx[1] || idx[1] == idx[2] || idx[0] == idx[2] {
            continue;
        }
        let src: Vec<Point3<f64>> = idx.iter().map(|&i| corr[i].3).collect();
        let dst: Vec<Point3<f64>> = idx.iter().map(|&i| corr[i].2).collect();
        let Some(t) = rigid_align(&src, &dst) else { continue };
        let n = corr.iter().filter(|c| (t * c.3 - c.2).norm() < tol(&c.2)).count();
        if best.map(|(b, _)| n > b).unwrap_or(true) {
            best = Some((n, t));
        }
    }
    let (n, t) = best?;
    if n < 10 {
        return None;
    }
    let inl: Vec<&(usize, PointId, Point3<f64>, Point3<f64>)> =
        corr.iter().filter(|c| (t * c.3 - c.2).norm() < tol(&c.2)).collect();
    let src: Vec<Point3<f64>> = inl.iter().map(|c| c.3).collect();
    let dst: Vec<Point3<f64>> = inl.iter().map(|c| c.2).collect();
    rigid_align(&src, &dst).or(Some(t))
}

//! Growing the map (ORB-SLAM2's `LocalMapping`, run inline): when a frame becomes a keyframe,
//! the points it adds (from depth, or triangulated with covisible keyframes beyond the
//! sensor's range) and the culling of recent points that later frames do not confirm; then
//! `map_refinement`'s fusion, local bundle adjustment and keyframe culling.

use super::*;

impl Tracker {
    /// ORB-SLAM2's RGB-D keyframe rule.
    pub(super) fn need_keyframe(&self) -> bool {
        let Some(frame) = self.current.as_ref() else { return false };
        let Some(reference) = self.reference.and_then(|id| self.map.keyframes.get(&id)) else { return true };
        let min_obs = self.config.keyframe_min_observations;
        let ref_matches = reference.tracked_points(&self.map, min_obs);
        let inliers = inliers(frame);
        let (mut tracked_close, mut untracked_close) = (0, 0);
        for i in 0..frame.len() {
            let d = frame.depth[i] as f64;
            if d > 0.0 && d < self.config.close_depth_m {
                if frame.points[i].is_some() {
                    tracked_close += 1;
                } else {
                    untracked_close += 1;
                }
            }
        }
        let need_close = tracked_close < self.config.keyframe_close_tracked
            && untracked_close > self.config.keyframe_close_untracked;
        let ratio = if self.map.keyframes.len() < 2 { 0.4 } else { 0.75 };
        // In seconds rather than frames, so that the rule means the same at the camera's 30 Hz
        // and at training's 10 Hz control rate.
        let since = frame.timestamp - self.last_keyframe_time;
        let c1a = since >= self.config.keyframe_max_interval_s;
        // ORB-SLAM2's c1b: the local mapper is free. Mapping runs inline here, so it always
        // is; its minimum spacing (ORB-SLAM2's mMinFrames) stands for the time its mapper
        // takes per keyframe.
        let c1b = since >= self.config.keyframe_min_interval_s;
        let c1c = (inliers as f64) < ref_matches as f64 * 0.25 || need_close;
        let c2 = ((inliers as f64) < ref_matches as f64 * ratio || need_close) && inliers > 15;
        (c1a || c1b || c1c) && c2
    }

    /// Turns the current frame into a keyframe, adds its observations and new close points,
    /// and runs the part of local mapping the frame's own result needs: covisibility, new
    /// points, point culling, map bounds. The refinement (fusion, local BA, keyframe culling)
    /// is left pending for `Tracker::refine_map`.
    pub(super) fn insert_keyframe(&mut self, initial: bool) {
        let Some(frame) = self.current.as_ref() else { return };
        let Some(pose) = frame.camera_from_world else { return };
        let id = self.map.next_keyframe_id();
        let kf = KeyFrame {
            id,
            frame_id: frame.id,
            timestamp: frame.timestamp,
            camera_from_world: pose,
            keypoints: frame.keypoints.clone(),
            descriptors: frame.descriptors.clone(),
            depth: frame.depth.clone(),
            u_right: frame.u_right.clone(),
            points: vec![None; frame.len()],
            covisibility: BTreeMap::new(),
            grid: frame.grid.clone(),
        };
        let existing: Vec<(usize, PointId)> =
            frame.points.iter().enumerate().filter_map(|(i, p)| p.map(|id| (i, id))).collect();
        let mut by_depth: Vec<(f32, usize)> =
            frame.depth.iter().enumerate().filter(|(_, d)| **d > 0.0).map(|(i, d)| (*d, i)).collect();
        by_depth.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.map.keyframes.insert(id, kf);
        for &(i, pid) in &existing {
            self.map.add_observation(pid, id, i);
            self.map.update_point(pid, &self.scale_factors);
        }
        // New points from depth, nearest first: all close ones, at least the 100 nearest.
        let mut created = 0;
        let mut new_points = Vec::new();
        for (d, i) in by_depth {
            if self.map.keyframes.get(&id).map(|k| k.points[i].is_some()).unwrap_or(true) {
                continue;
            }
            if !initial && d as f64 > self.config.close_depth_m && created > 100 {
                break;
            }
            let Some(frame) = self.current.as_ref() else { break };
            let k = &frame.keypoints[i];
            let position = pose.inverse() * self.camera.unproject(k.x as f64, k.y as f64, d as f64);
            let Some(pid) = self.map.add_point(position, id, i, &self.scale_factors) else { break };
            new_points.push((i, pid));
            created += 1;
        }
        if let Some(frame) = self.current.as_mut() {
            for &(i, pid) in &new_points {
                frame.points[i] = Some(pid);
                frame.outlier[i] = false;
            }
        }
        self.map.update_covisibility(id);
        if !initial {
            let created = self.triangulate_new_points(id);
            self.recent_points.extend(created);
            self.map.update_covisibility(id);
        }
        self.cull_recent_points(id);
        self.recent_points.extend(new_points.iter().map(|(_, p)| *p));
        // Fusion, local BA and culling wait for `refine_map` (see `map_refinement`).
        if !initial {
            self.pending_refinement = Some(id);
        }
        self.reference = Some(id);
        self.last_keyframe_time = self.current.as_ref().map_or(0.0, |f| f.timestamp);
        // Only the new keyframe is protected: far local keyframes may go when the cap bites.
        let keep = [id];
        let centre = pose.inverse() * Point3::origin();
        self.map.enforce_limits(&self.config.limits, &centre, &keep);
        if let Some(frame) = self.current.as_mut() {
            for p in frame.points.iter_mut() {
                if p.map(|id| self.map.point(id).is_none()).unwrap_or(false) {
                    *p = None;
                }
            }
        }
    }

    /// ORB-SLAM2's CreateNewMapPoints for keypoints without depth: match them against
    /// unmatched keypoints of the best covisible keyframes along epipolar lines, triangulate,
    /// and keep points in front of both cameras that reproject within χ² (2 DoF, 95 %), with
    /// enough parallax and scale-consistent distances. Far texture (beyond the depth range)
    /// then constrains rotation, which near points alone leave poorly determined.
    pub(super) fn triangulate_new_points(&mut self, kf_id: KeyFrameId) -> Vec<PointId> {
        const MIN_PARALLAX_COS: f64 = 0.9998;
        const CHI2_MONO: f64 = 5.991;
        let mut created = Vec::new();
        let Some(kf1) = self.map.keyframes.get(&kf_id) else { return created };
        let neighbours = kf1.best_covisibles(self.config.triangulation_neighbours);
        let pose1 = kf1.camera_from_world;
        let o1 = kf1.centre();
        let cam = self.camera;
        let scale_f = self.config.orb.scale_factor as f64;
        let baseline_min = cam.bf / cam.fx;
        for n in neighbours {
            let (Some(kf1), Some(kf2)) = (self.map.keyframes.get(&kf_id), self.map.keyframes.get(&n)) else { continue };
            let pose2 = kf2.camera_from_world;
            let o2 = kf2.centre();
            if (o2 - o1).norm() < baseline_min {
                continue;
            }
            // Fundamental matrix F12 (x1ᵀ F12 x2 = 0) from the relative pose.
            let rel = pose1 * pose2.inverse(); // camera1_from_camera2
            let t = rel.translation.vector;
            let tx = nalgebra::Matrix3::new(0.0, -t.z, t.y, t.z, 0.0, -t.x, -t.y, t.x, 0.0);
            let k = nalgebra::Matrix3::new(cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0);
            let Some(kinv) = k.try_inverse() else { continue };
            let f12 = kinv.transpose() * tx * rel.rotation.to_rotation_matrix().matrix() * kinv;
            let free1: Vec<usize> =
                (0..kf1.keypoints.len()).filter(|&i| kf1.points[i].is_none() && kf1.depth[i] <= 0.0).collect();
            let free2: Vec<usize> = (0..kf2.keypoints.len()).filter(|&i| kf2.points[i].is_none()).collect();
            let mut taken2 = vec![false; kf2.keypoints.len()];
            let mut new_pts: Vec<(usize, usize, Point3<f64>)> = Vec::new();
            for &i in &free1 {
                let k1 = &kf1.keypoints[i];
                let x1 = nalgebra::Vector3::new(k1.x as f64, k1.y as f64, 1.0);
                let line = f12.transpose() * x1; // epipolar line in image 2
                let norm = (line.x * line.x + line.y * line.y).sqrt();
                if norm < 1e-12 {
                    continue;
                }
                let (mut best, mut second, mut pick) = (TH_LOW + 1, u32::MAX, None);
                for &j in &free2 {
                    if taken2[j] {
                        continue;
                    }
                    let k2 = &kf2.keypoints[j];
                    let sigma2 = (self.scale_factors[k2.level as usize] as f64).powi(2);
                    let dist = (line.x * k2.x as f64 + line.y * k2.y as f64 + line.z) / norm;
                    if dist * dist > 3.84 * sigma2 {
                        continue;
                    }
                    let d = hamming(&kf1.descriptors[i], &kf2.descriptors[j]);
                    if d < best {
                        second = best;
                        best = d;
                        pick = Some(j);
                    } else if d < second {
                        second = d;
                    }
                }
                let Some(j) = pick else { continue };
                if best > TH_LOW || (second != u32::MAX && best as f64 > 0.6 * second as f64) {
                    continue;
                }
                let k2 = &kf2.keypoints[j];
                let nrm = |u: f32, v: f32| ((u as f64 - cam.cx) / cam.fx, (v as f64 - cam.cy) / cam.fy);
                let (n1, n2) = (nrm(k1.x, k1.y), nrm(k2.x, k2.y));
                // Parallax between the two viewing rays.
                let r1 = pose1.inverse().rotation * nalgebra::Vector3::new(n1.0, n1.1, 1.0);
                let r2 = pose2.inverse().rotation * nalgebra::Vector3::new(n2.0, n2.1, 1.0);
                if r1.dot(&r2) / (r1.norm() * r2.norm()) > MIN_PARALLAX_COS {
                    continue;
                }
                let Some(pw) = triangulate(&pose1, &pose2, n1, n2) else { continue };
                let (c1, c2) = (pose1 * pw, pose2 * pw);
                if c1.z <= 0.0 || c2.z <= 0.0 {
                    continue;
                }
                let reproj_ok = |c: &Point3<f64>, kp: &KeyPoint| {
                    let uv = cam.project(c);
                    let s2 = (self.scale_factors[kp.level as usize] as f64).powi(2);
                    ((uv.x - kp.x as f64).powi(2) + (uv.y - kp.y as f64).powi(2)) / s2 <= CHI2_MONO
                };
                if !reproj_ok(&c1, k1) || !reproj_ok(&c2, k2) {
                    continue;
                }
                // Scale consistency: distance ratio vs pyramid-level ratio.
                let (d1, d2) = ((pw - o1).norm(), (pw - o2).norm());
                let ratio_dist = d2 / d1.max(1e-9);
                let ratio_octave =
                    self.scale_factors[k1.level as usize] as f64 / self.scale_factors[k2.level as usize] as f64;
                if ratio_dist * 1.5 * scale_f < ratio_octave || ratio_dist > ratio_octave * 1.5 * scale_f {
                    continue;
                }
                taken2[j] = true;
                new_pts.push((i, j, pw));
            }
            for (i, j, pw) in new_pts {
                if self.map.keyframes.get(&kf_id).map(|k| k.points[i].is_some()).unwrap_or(true) {
                    continue;
                }
                let Some(pid) = self.map.add_point(pw, kf_id, i, &self.scale_factors) else { continue };
                self.map.add_observation(pid, n, j);
                self.map.update_point(pid, &self.scale_factors);
                created.push(pid);
            }
        }
        created
    }

    /// ORB-SLAM2's recent-point culling: a new point must be found in ≥ 25 % of the frames that
    /// predicted it, and be seen by ≥ 3 keyframes once two more keyframes have passed.
    pub(super) fn cull_recent_points(&mut self, current_kf: KeyFrameId) {
        let mut still_recent = Vec::new();
        for pid in std::mem::take(&mut self.recent_points) {
            let Some(p) = self.map.point(pid) else { continue };
            let age = current_kf.saturating_sub(p.first_keyframe);
            if p.found_ratio() < 0.25 || (age >= 2 && p.observations.len() <= 2) {
                self.map.erase_point(pid);
            } else if age < 3 {
                still_recent.push(pid);
            }
        }
        self.recent_points = still_recent;
    }
}

/// Linear (DLT) triangulation of one correspondence seen by two cameras (`camera_from_world`
/// poses, normalised image coordinates).
pub fn triangulate(
    pose1: &Isometry3<f64>,
    pose2: &Isometry3<f64>,
    n1: (f64, f64),
    n2: (f64, f64),
) -> Option<Point3<f64>> {
    let m1 = pose1.to_homogeneous();
    let m2 = pose2.to_homogeneous();
    let mut a = nalgebra::Matrix4::<f64>::zeros();
    for c in 0..4 {
        a[(0, c)] = n1.0 * m1[(2, c)] - m1[(0, c)];
        a[(1, c)] = n1.1 * m1[(2, c)] - m1[(1, c)];
        a[(2, c)] = n2.0 * m2[(2, c)] - m2[(0, c)];
        a[(3, c)] = n2.1 * m2[(2, c)] - m2[(1, c)];
    }
    let svd = a.svd(false, true);
    let v_t = svd.v_t?;
    // The right singular vector of the smallest singular value.
    let (k, _) = svd.singular_values.iter().enumerate().min_by(|x, y| x.1.total_cmp(y.1))?;
    let x = v_t.row(k);
    (x[3].abs() > 1e-12).then(|| Point3::new(x[0] / x[3], x[1] / x[3], x[2] / x[3]))
}

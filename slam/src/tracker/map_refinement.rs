//! Refining the map around a new keyframe (the rest of ORB-SLAM2's `LocalMapping`, after point
//! creation): neighbour fusion (`SearchInNeighbors` / `Fuse`), local bundle adjustment, and the
//! culling of redundant keyframes (`KeyFrameCulling`).
//!
//! ORB-SLAM2 runs this on its own thread, so the frame that made the keyframe is answered
//! without waiting for it, and the map changes under tracking whenever the thread gets there.
//! Here it runs between frames: the keyframe's frame is answered from the map as tracking left
//! it, and the refinement is done before the next frame is tracked — by `Tracker::refine_map`
//! when the caller has time for it (the robot's loop, once the command is sent), else at the
//! start of the next `track`. Either way the next frame meets the same refined map, so training
//! (which never calls it) and the robot see the same SLAM bit for bit, and the robot's
//! frame-to-command latency does not carry the refinement.

use super::tracking::{PointView, view_of};
use super::*;
use crate::local_ba::{BaObservation, BaPose, BaProblem, local_bundle_adjust};

/// Fusion accepts a projected point's match within this many pixels (× the level's scale),
/// ORB-SLAM2's `Fuse` threshold.
const FUSE_WINDOW_PX: f64 = 3.0;
/// χ² (95 %) of a fused match: 3 DoF with depth (u, v, u_R), 2 without.
const FUSE_CHI2_STEREO: f64 = 7.8;
const FUSE_CHI2_MONO: f64 = 5.99;
/// A keyframe's point is redundant when this many other keyframes see it at the same or a finer
/// scale (ORB-SLAM2: 3).
const REDUNDANT_OBSERVERS: usize = 3;

impl Tracker {
    /// Whether a keyframe's refinement is waiting for `refine_map`.
    pub fn refinement_pending(&self) -> bool {
        self.pending_refinement.is_some()
    }

    /// Refines the map around the last keyframe, if that is still to do: fusion, local BA and
    /// keyframe culling. Returns whether there was anything to refine. The next `track` does
    /// it first otherwise; calling it earlier changes when the time is spent, not the result.
    pub fn refine_map(&mut self) -> bool {
        let Some(id) = self.pending_refinement.take() else { return false };
        let merged = self.search_in_neighbours(id);
        self.redirect(&merged);
        self.local_bundle_adjustment(id);
        self.cull_keyframes(id);
        // Points merged away or gone with a culled keyframe no longer belong to the frames the
        // next one is tracked from.
        for frame in [self.current.as_mut(), self.last.as_mut()].into_iter().flatten() {
            for p in frame.points.iter_mut() {
                if p.is_some_and(|id| self.map.point(id).is_none()) {
                    *p = None;
                }
            }
        }
        true
    }

    /// ORB-SLAM2's `SearchInNeighbors`: the new keyframe's points are projected into its
    /// neighbours (the best covisibles and theirs) and theirs into it; a match to a keypoint
    /// without a point adds an observation, a match to one with another point merges the two
    /// (the one with fewer observations goes). Duplicates left by tracking loss and by separate
    /// keyframes creating a point for one landmark become one, so observation counts mean what
    /// ORB-SLAM2's mean (the keyframe rule and culling read them).
    pub(super) fn search_in_neighbours(&mut self, kf_id: KeyFrameId) -> Vec<(PointId, PointId)> {
        let mut merged = Vec::new();
        let first = self.config.fusion_neighbours;
        if first == 0 {
            return merged;
        }
        let Some(kf) = self.map.keyframes.get(&kf_id) else { return merged };
        let mut targets: Vec<KeyFrameId> = kf.best_covisibles(first);
        let mut seen: BTreeSet<KeyFrameId> = targets.iter().copied().collect();
        seen.insert(kf_id);
        for t in targets.clone() {
            if let Some(k) = self.map.keyframes.get(&t) {
                for n in k.best_covisibles(self.config.fusion_second_neighbours) {
                    if seen.insert(n) {
                        targets.push(n);
                    }
                }
            }
        }
        // The new keyframe's points into each neighbour.
        for &t in &targets {
            let points = self.map.keyframe_points(kf_id);
            merged.extend(self.fuse(t, &points));
        }
        // The neighbours' points into the new keyframe.
        let candidates = self.map.points_of_keyframes(&targets);
        merged.extend(self.fuse(kf_id, &candidates));
        // Descriptors and viewing statistics of every point the new keyframe now holds.
        for pid in self.map.keyframe_points(kf_id) {
            self.map.update_point(pid, &self.scale_factors);
        }
        self.map.update_covisibility(kf_id);
        merged
    }

    /// ORB-SLAM2's `Fuse`: projects `points` into keyframe `kf_id` and adds or merges matches.
    /// Returns the merges made, (gone, kept).
    fn fuse(&mut self, kf_id: KeyFrameId, points: &[PointId]) -> Vec<(PointId, PointId)> {
        let mut merged = Vec::new();
        let Some(kf) = self.map.keyframes.get(&kf_id) else { return merged };
        let pose = kf.camera_from_world;
        let centre = kf.centre();
        let cam = self.camera;
        let levels = self.scale_factors.len();
        let scale_factor = f64::from(self.config.orb.scale_factor);
        // Decide every match against the keyframe as it is, then apply them.
        let mut adds: Vec<(PointId, usize)> = Vec::new();
        let mut merges: Vec<(PointId, PointId)> = Vec::new();
        let mut taken: BTreeSet<usize> = BTreeSet::new();
        let mut scratch = Vec::new();
        for &pid in points {
            let Some(p) = self.map.point(pid) else { continue };
            if p.observations.contains_key(&kf_id) {
                continue;
            }
            let Some(PointView { in_camera: pc, pixel: uv, level }) =
                view_of(&cam, &pose, &centre, p, scale_factor, levels)
            else {
                continue;
            };
            let radius = FUSE_WINDOW_PX * f64::from(self.scale_factors[level as usize]);
            kf.grid.in_area(&kf.keypoints, uv.x, uv.y, radius, level.saturating_sub(1), level, &mut scratch);
            let ur = uv.x - cam.bf / pc.z;
            let (mut best, mut pick) = (TH_LOW + 1, None);
            for &j in &scratch {
                let j = j as usize;
                let k = &kf.keypoints[j];
                let (ex, ey) = (uv.x - f64::from(k.x), uv.y - f64::from(k.y));
                let inv_sigma2 = self.inv_sigma2[k.level as usize];
                let chi2_ok = if kf.u_right[j] >= 0.0 {
                    let er = ur - f64::from(kf.u_right[j]);
                    (ex * ex + ey * ey + er * er) * inv_sigma2 <= FUSE_CHI2_STEREO
                } else {
                    (ex * ex + ey * ey) * inv_sigma2 <= FUSE_CHI2_MONO
                };
                if !chi2_ok {
                    continue;
                }
                let d = hamming(&p.descriptor, &kf.descriptors[j]);
                if d < best {
                    best = d;
                    pick = Some(j);
                }
            }
            let Some(j) = pick else { continue };
            if !taken.insert(j) {
                continue;
            }
            match kf.points[j] {
                Some(other) if other != pid => {
                    let (n_p, n_o) = (p.observations.len(), self.map.point(other).map_or(0, |o| o.observations.len()));
                    merges.push(if n_o > n_p { (pid, other) } else { (other, pid) });
                }
                Some(_) => {}
                None => adds.push((pid, j)),
            }
        }
        for (pid, j) in adds {
            if self.map.point(pid).is_some() {
                self.map.add_observation(pid, kf_id, j);
            }
        }
        for (gone, kept) in merges {
            if self.map.point(gone).is_some() && self.map.point(kept).is_some() {
                self.map.replace_point(gone, kept, &self.scale_factors);
                merged.push((gone, kept));
            }
        }
        merged
    }

    /// ORB-SLAM2's `LocalBundleAdjustment`: the new keyframe and its covisible keyframes (the
    /// best `local_ba_keyframes` of them) are free, every point they see is free, and the other
    /// keyframes that see those points hold the solution in place. Outlier observations are
    /// forgotten afterwards.
    pub(super) fn local_bundle_adjustment(&mut self, kf_id: KeyFrameId) {
        let cap = self.config.local_ba_keyframes;
        if cap == 0 {
            return;
        }
        let Some(kf) = self.map.keyframes.get(&kf_id) else { return };
        let mut local: Vec<KeyFrameId> = vec![kf_id];
        local.extend(kf.best_covisibles(cap.saturating_sub(1)));
        let local_set: BTreeSet<KeyFrameId> = local.iter().copied().collect();
        let mut point_ids = self.map.points_of_keyframes(&local);
        point_ids.retain(|p| self.map.point(*p).is_some());
        if point_ids.is_empty() {
            return;
        }
        // Keyframes outside the window that see the window's points: fixed.
        let mut fixed: BTreeSet<KeyFrameId> = BTreeSet::new();
        for pid in &point_ids {
            if let Some(p) = self.map.point(*pid) {
                fixed.extend(p.observations.keys().filter(|k| !local_set.contains(k)));
            }
        }
        // The map's anchor never moves: without any fixed keyframe the oldest local one is held.
        let anchor = self.map.keyframes.keys().next().copied();
        let mut pose_ids: Vec<KeyFrameId> = local.clone();
        pose_ids.extend(fixed.iter().copied());
        let any_fixed = !fixed.is_empty() || anchor.is_some_and(|a| local_set.contains(&a));
        let oldest_local = local.iter().min().copied();
        let pose_index: BTreeMap<KeyFrameId, usize> = pose_ids.iter().enumerate().map(|(i, k)| (*k, i)).collect();
        let point_index: BTreeMap<PointId, usize> = point_ids.iter().enumerate().map(|(i, p)| (*p, i)).collect();
        let inv_sigma2_disparity = 1.0 / (self.config.disparity_sigma_px * self.config.disparity_sigma_px);
        let mut problem = BaProblem::default();
        for k in &pose_ids {
            let Some(kf) = self.map.keyframes.get(k) else { continue };
            let held = !local_set.contains(k) || Some(*k) == anchor || (!any_fixed && Some(*k) == oldest_local);
            problem.poses.push(BaPose { camera_from_world: kf.camera_from_world, fixed: held });
        }
        if problem.poses.len() != pose_ids.len() {
            return;
        }
        // (keyframe, point) of each observation, to forget the outliers afterwards.
        let mut edges: Vec<(KeyFrameId, PointId)> = Vec::new();
        for (j, pid) in point_ids.iter().enumerate() {
            let Some(p) = self.map.point(*pid) else { continue };
            problem.points.push(*p.position());
            for (k, &idx) in &p.observations {
                let (Some(&i), Some(kf)) = (pose_index.get(k), self.map.keyframes.get(k)) else { continue };
                let Some(kp) = kf.keypoints.get(idx) else { continue };
                problem.observations.push(BaObservation {
                    pose: i,
                    point: j,
                    u: f64::from(kp.x),
                    v: f64::from(kp.y),
                    u_right: f64::from(kf.u_right[idx]),
                    inv_sigma2: self.inv_sigma2[kp.level as usize],
                    inv_sigma2_disparity,
                });
                edges.push((*k, *pid));
            }
        }
        let summary = local_bundle_adjust(&self.camera, &mut problem, &self.config.local_ba);
        for (k, i) in &pose_index {
            if local_set.contains(k)
                && !problem.poses[*i].fixed
                && let Some(kf) = self.map.keyframes.get_mut(k)
            {
                kf.camera_from_world = problem.poses[*i].camera_from_world;
            }
        }
        for (pid, j) in &point_index {
            self.map.set_position(*pid, problem.points[*j]);
        }
        let mut touched: BTreeSet<KeyFrameId> = BTreeSet::new();
        for ((k, pid), out) in edges.iter().zip(&summary.outlier) {
            if *out {
                self.map.erase_observation(*pid, *k);
                touched.insert(*k);
            }
        }
        for pid in &point_ids {
            self.map.update_normal_and_depth(*pid, &self.scale_factors);
        }
        for k in touched {
            self.map.update_covisibility(k);
        }
    }

    /// ORB-SLAM2's `KeyFrameCulling`: a covisible keyframe whose close points are ≥
    /// `culling_redundancy` seen by at least three other keyframes at the same or a finer
    /// scale adds nothing and goes. Never the map's first keyframe or the new one.
    pub(super) fn cull_keyframes(&mut self, kf_id: KeyFrameId) {
        let redundancy = self.config.culling_redundancy;
        if redundancy <= 0.0 {
            return;
        }
        let Some(kf) = self.map.keyframes.get(&kf_id) else { return };
        let anchor = self.map.keyframes.keys().next().copied();
        let neighbours: Vec<KeyFrameId> = kf.covisibility.keys().copied().collect();
        for k in neighbours {
            if Some(k) == anchor || k == kf_id {
                continue;
            }
            let Some(candidate) = self.map.keyframes.get(&k) else { continue };
            let (mut points, mut redundant) = (0usize, 0usize);
            for (i, pid) in candidate.points.iter().enumerate() {
                let Some(p) = pid.and_then(|id| self.map.point(id)) else { continue };
                let d = f64::from(candidate.depth[i]);
                if d <= 0.0 || d > self.config.close_depth_m {
                    continue;
                }
                points += 1;
                if p.observations.len() <= REDUNDANT_OBSERVERS {
                    continue;
                }
                let level = candidate.keypoints[i].level;
                let finer = p
                    .observations
                    .iter()
                    .filter(|(other, _)| **other != k)
                    .filter(|(other, idx)| {
                        self.map
                            .keyframes
                            .get(other)
                            .and_then(|o| o.keypoints.get(**idx))
                            .is_some_and(|kp| kp.level <= level + 1)
                    })
                    // Enough is enough (ORB-SLAM2 stops counting there too).
                    .take(REDUNDANT_OBSERVERS)
                    .count();
                redundant += usize::from(finer >= REDUNDANT_OBSERVERS);
            }
            if points > 0 && redundant as f64 > redundancy * points as f64 {
                self.erase_keyframe(k);
            }
        }
    }

    /// Points merged away by fusion are the kept ones in the frames the tracker holds.
    pub(super) fn redirect(&mut self, merged: &[(PointId, PointId)]) {
        if merged.is_empty() {
            return;
        }
        let to: BTreeMap<PointId, PointId> = merged.iter().copied().collect();
        // Follow chains (a kept point merged away later in the same fusion).
        let resolve = |mut p: PointId| {
            for _ in 0..merged.len() {
                match to.get(&p) {
                    Some(&q) => p = q,
                    None => break,
                }
            }
            p
        };
        for frame in [self.current.as_mut(), self.last.as_mut()].into_iter().flatten() {
            for p in frame.points.iter_mut().flatten() {
                *p = resolve(*p);
            }
        }
        for p in self.recent_points.iter_mut() {
            *p = resolve(*p);
        }
        self.recent_points.sort_unstable();
        self.recent_points.dedup();
    }

    /// Takes a keyframe out of the map and out of the tracker's own references to it.
    fn erase_keyframe(&mut self, k: KeyFrameId) {
        let neighbours: Vec<KeyFrameId> =
            self.map.keyframes.get(&k).map_or(Vec::new(), |kf| kf.covisibility.keys().copied().collect());
        self.map.erase_keyframe(k);
        for n in neighbours {
            self.map.update_covisibility(n);
        }
        self.local_keyframes.retain(|l| *l != k);
        if self.reference == Some(k) {
            self.reference = self.map.keyframes.keys().next_back().copied();
        }
    }
}

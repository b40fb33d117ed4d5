//! Tracking a frame against what the map already holds (ORB-SLAM2's `Tracking`): the
//! constant-velocity motion model, the reference keyframe when the model fails, and the
//! local map (the keyframes that share points with this frame) to refine the pose.

use super::*;
use crate::map::MapPoint;

impl Tracker {
    pub(super) fn track_motion_model(&mut self, times: &mut StageTimes) -> bool {
        let t = Instant::now();
        let (Some(velocity), Some(last)) = (self.velocity, self.last.as_ref()) else { return false };
        let Some(last_pose) = last.camera_from_world else { return false };
        let predicted = velocity * last_pose;
        let last_points: Vec<(usize, PointId)> =
            last.points.iter().enumerate().filter_map(|(i, p)| p.map(|id| (i, id))).collect();
        let last_kps = last.keypoints.clone();
        let Some(frame) = self.current.as_mut() else { return false };
        frame.camera_from_world = Some(predicted);
        let mut matches = 0;
        for window in [self.config.motion_window_px, 2.0 * self.config.motion_window_px] {
            let Some(frame) = self.current.as_mut() else { return false };
            frame.points.iter_mut().for_each(|p| *p = None);
            matches = project_and_match(
                frame,
                &self.map,
                &self.camera,
                &predicted,
                last_points.iter().map(|&(i, id)| (id, last_kps[i].level, Some(i))),
                window,
                &self.scale_factors,
                &last_kps,
                &mut self.scratch,
            );
            if matches >= 20 {
                break;
            }
        }
        times.match_ms += ms(t);
        if matches < 20 {
            return false;
        }
        // The prediction places the search windows; the optimisation starts from the last
        // pose. In poorly conditioned views (one oblique textured plane, far texture without
        // depth) the cost is nearly flat along a translation–rotation valley and the start
        // leaks into the estimate: an extrapolated start compounds frame over frame (measured
        // in the gallery: the error doubled every frame), a stationary one does not.
        if let Some(f) = self.current.as_mut() {
            f.camera_from_world = Some(last_pose);
        }
        self.optimise_current(times) >= 10
    }

    pub(super) fn track_reference_keyframe(&mut self, times: &mut StageTimes) -> bool {
        let t = Instant::now();
        let Some(kf) = self.reference.and_then(|id| self.map.keyframes.get(&id)) else { return false };
        let train_idx: Vec<usize> = (0..kf.points.len()).filter(|&i| kf.points[i].is_some()).collect();
        let train: Vec<Descriptor> = train_idx.iter().map(|&i| kf.descriptors[i]).collect();
        let Some(frame) = self.current.as_mut() else { return false };
        let mut pairs: Vec<(usize, usize)> = match_brute_force(&frame.descriptors, &train, TH_LOW, 0.7)
            .into_iter()
            .map(|(q, t)| (q, train_idx[t]))
            .collect();
        rotation_consistent(&mut pairs, &frame.keypoints, &kf.keypoints);
        times.match_ms += ms(t);
        if pairs.len() < 15 {
            return false;
        }
        frame.points.iter_mut().for_each(|p| *p = None);
        for &(q, t) in &pairs {
            frame.points[q] = kf.points[t];
        }
        let start = self.last.as_ref().and_then(|l| l.camera_from_world).unwrap_or(kf.camera_from_world);
        frame.camera_from_world = Some(start);
        self.optimise_current(times) >= 10
    }

    pub(super) fn update_local_keyframes(&mut self) {
        let Some(frame) = self.current.as_ref() else { return };
        let mut seen_by: Vec<KeyFrameId> = Vec::new();
        for pid in frame.points.iter().flatten() {
            if let Some(p) = self.map.point(*pid) {
                seen_by.extend(p.observations.keys());
            }
        }
        if seen_by.is_empty() {
            return;
        }
        seen_by.sort_unstable();
        let mut ranked: Vec<(usize, KeyFrameId)> = Vec::new();
        for run in seen_by.chunk_by(|a, b| a == b) {
            ranked.push((run.len(), run[0]));
        }
        ranked.sort_by(|a, b| b.cmp(a));
        self.reference = Some(ranked[0].1);
        let cap = self.config.local_keyframes.max(1);
        let mut local: Vec<KeyFrameId> = ranked.iter().map(|(_, k)| *k).take(cap).collect();
        let mut seen: BTreeSet<KeyFrameId> = local.iter().copied().collect();
        let firsts = local.clone();
        for k in firsts {
            if local.len() >= cap {
                break;
            }
            if let Some(kf) = self.map.keyframes.get(&k) {
                for n in kf.best_covisibles(10) {
                    if local.len() < cap && seen.insert(n) {
                        local.push(n);
                    }
                }
            }
        }
        self.local_keyframes = local;
    }

    pub(super) fn track_local_map(&mut self, times: &mut StageTimes) -> bool {
        let t = Instant::now();
        self.update_local_keyframes();
        let Some(frame) = self.current.as_ref() else { return false };
        let Some(pose) = frame.camera_from_world else { return false };
        // Sorted vectors rather than sets: this runs every frame over thousands of ids.
        let mut matched: Vec<PointId> = frame.points.iter().flatten().copied().collect();
        matched.sort_unstable();
        let mut candidates: Vec<PointId> = Vec::new();
        for k in &self.local_keyframes {
            if let Some(kf) = self.map.keyframes.get(k) {
                candidates.extend(kf.points.iter().flatten().filter(|p| matched.binary_search(p).is_err()));
            }
        }
        candidates.sort_unstable();
        candidates.dedup();
        let recently_relocalised = self.last_reloc_frame.map(|r| frame.id < r + 2).unwrap_or(false);
        let window = if recently_relocalised { self.config.local_window_reloc_px } else { self.config.local_window_px };
        let centre = pose.inverse() * Point3::origin();
        let frame_id = frame.id;
        // Visibility: in front, inside the image, within the scale-invariance range and seen
        // from less than 60° off its mean viewing direction.
        let mut visible: Vec<(PointId, u8)> = Vec::new();
        let (scale_factor, levels) = (f64::from(self.config.orb.scale_factor), self.scale_factors.len());
        for pid in &candidates {
            let Some(p) = self.map.point(*pid) else { continue };
            if let Some(view) = view_of(&self.camera, &pose, &centre, p, scale_factor, levels) {
                visible.push((*pid, view.level));
            }
        }
        for (pid, _) in &visible {
            if let Some(p) = self.map.point_mut(*pid) {
                p.visible += 1;
            }
        }
        let Some(frame) = self.current.as_mut() else { return false };
        project_and_match(
            frame,
            &self.map,
            &self.camera,
            &pose,
            visible.iter().map(|&(id, level)| (id, level, None)),
            window,
            &self.scale_factors,
            &[],
            &mut self.scratch,
        );
        times.match_ms += ms(t);
        let inliers = self.optimise_current(times);
        // Statistics for culling.
        if let Some(frame) = self.current.as_ref() {
            for pid in frame.points.iter().flatten() {
                if let Some(p) = self.map.point_mut(*pid) {
                    p.found += 1;
                    p.last_frame_seen = frame_id;
                }
            }
        }
        let recent = self.last_reloc_frame.map(|r| frame_id < r + self.config.fps as u64).unwrap_or(false);
        let (need, max_sigma) = if recent {
            (self.config.min_inliers_after_reloc, self.config.max_position_sigma_reloc_m)
        } else {
            (self.config.min_tracked_inliers, self.config.max_position_sigma_m)
        };
        // The consistency check: enough inliers, and a position they determine — at once after
        // a relocalisation, else for all but the last `sigma_alarm_frames − 1` frames.
        let determined = self.last_sigma <= max_sigma;
        self.poorly_determined = if determined { 0 } else { self.poorly_determined.saturating_add(1) };
        let tolerated = !recent && self.poorly_determined < self.config.sigma_alarm_frames;
        inliers >= need && (determined || tolerated)
    }
}

/// Where a view sees a map point, when it can: the point in the camera frame, its pixel and the
/// pyramid level it is predicted at.
pub(super) struct PointView {
    pub(super) in_camera: Point3<f64>,
    pub(super) pixel: Point2<f64>,
    pub(super) level: u8,
}

/// ORB-SLAM2's frustum test, shared by local-map tracking and neighbour fusion: the point is in
/// front of the camera at `camera_from_world` (centre `centre`), projects inside the image, lies
/// within its scale-invariance range and is seen less than 60° off its mean viewing direction.
pub(super) fn view_of(
    camera: &PinholeCamera,
    camera_from_world: &Isometry3<f64>,
    centre: &Point3<f64>,
    p: &MapPoint,
    scale_factor: f64,
    levels: usize,
) -> Option<PointView> {
    let in_camera = camera_from_world * p.position();
    if in_camera.z <= 0.0 {
        return None;
    }
    let pixel = camera.project(&in_camera);
    if !camera.in_image(pixel.x, pixel.y) {
        return None;
    }
    let offset = p.position() - centre;
    let dist = offset.norm();
    if dist < 0.8 * p.min_distance || dist > 1.2 * p.max_distance || offset.dot(&p.normal) < 0.5 * dist {
        return None;
    }
    Some(PointView { in_camera, pixel, level: p.predict_level(dist, scale_factor, levels) })
}

/// Projects map points into `frame` at `pose` and matches each to the closest unmatched
/// keypoint (by descriptor) in a window around its projection. `source` yields (point,
/// expected level, index of the keypoint it was matched to in the previous frame, if any).
/// With previous keypoints given, a rotation-consistency check runs on the result.
#[allow(clippy::too_many_arguments)]
fn project_and_match(
    frame: &mut Frame,
    map: &Map,
    camera: &PinholeCamera,
    pose: &Isometry3<f64>,
    source: impl Iterator<Item = (PointId, u8, Option<usize>)>,
    window_px: f64,
    scale_factors: &[f32],
    previous: &[KeyPoint],
    scratch: &mut Vec<u32>,
) -> usize {
    let max_level = scale_factors.len() as u8 - 1;
    // best match per keypoint: (distance, point, previous keypoint)
    let mut best: Vec<Option<(u32, PointId, Option<usize>)>> = vec![None; frame.len()];
    for (pid, level, prev) in source {
        let Some(p) = map.point(pid) else { continue };
        let pc = pose * p.position();
        if pc.z <= 0.0 {
            continue;
        }
        let uv = camera.project(&pc);
        if !camera.in_image(uv.x, uv.y) {
            continue;
        }
        let r = window_px * scale_factors[level as usize] as f64;
        let lo = level.saturating_sub(1);
        let hi = if prev.is_some() { (level + 1).min(max_level) } else { level };
        frame.grid.in_area(&frame.keypoints, uv.x, uv.y, r, lo, hi, scratch);
        let ur = uv.x - camera.bf / pc.z;
        let (mut d1, mut d2, mut pick) = (u32::MAX, u32::MAX, None);
        for &j in scratch.iter() {
            let j = j as usize;
            if frame.points[j].is_some() {
                continue; // already matched by an earlier stage
            }
            if frame.u_right[j] >= 0.0 && (ur - frame.u_right[j] as f64).abs() > r {
                continue;
            }
            let d = hamming(&p.descriptor, &frame.descriptors[j]);
            if d < d1 {
                d2 = d1;
                d1 = d;
                pick = Some(j);
            } else if d < d2 {
                d2 = d;
            }
        }
        let Some(j) = pick else { continue };
        // Local-map search uses a ratio test (ORB-SLAM2: 0.8); the motion model does not.
        if d1 > TH_HIGH || (d2 != u32::MAX && d1 as f32 > 0.8 * d2 as f32) {
            continue;
        }
        if best[j].map(|(b, ..)| d1 < b).unwrap_or(true) {
            best[j] = Some((d1, pid, prev));
        }
    }
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    let mut assigned = 0;
    for (j, b) in best.iter().enumerate() {
        if let Some((_, pid, prev)) = b {
            frame.points[j] = Some(*pid);
            assigned += 1;
            if let Some(i) = prev {
                pairs.push((j, *i));
            }
        }
    }
    if !previous.is_empty() && !pairs.is_empty() {
        let before: BTreeSet<usize> = pairs.iter().map(|p| p.0).collect();
        rotation_consistent(&mut pairs, &frame.keypoints, previous);
        let kept: BTreeSet<usize> = pairs.iter().map(|p| p.0).collect();
        for j in before.difference(&kept) {
            frame.points[*j] = None;
            assigned -= 1;
        }
    }
    assigned
}

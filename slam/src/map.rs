//! The map: keyframes and map points, bounded in size so that memory stays flat on a robot
//! that runs for hours.

use crate::frame::FeatureGrid;
pub use crate::frame::PointId;
use crate::orb::{Descriptor, KeyPoint, hamming};
use nalgebra::{Isometry3, Point3, Vector3};
use std::collections::BTreeMap;

pub type KeyFrameId = u64;

/// A 3-D landmark.
#[derive(Debug, Clone)]
pub struct MapPoint {
    pub id: PointId,
    /// World frame, metres. Fixed at creation; a change must go through the map, which keeps
    /// a dense copy of every position (see [`Map::positions`]).
    position: Point3<f64>,
    /// Index of this point in the map's dense position array.
    slot: usize,
    /// The observation descriptor with the least median distance to the others.
    pub descriptor: Descriptor,
    /// Keyframe → keypoint index.
    pub observations: BTreeMap<KeyFrameId, usize>,
    /// Mean viewing direction (unit, world frame).
    pub normal: Vector3<f64>,
    /// Scale-invariance distance range, metres.
    pub min_distance: f64,
    pub max_distance: f64,
    /// Frames in which it was predicted visible / actually matched.
    pub visible: u32,
    pub found: u32,
    /// Keyframe that created it.
    pub first_keyframe: KeyFrameId,
    /// Last frame it was matched in (avoids double matching in local-map search).
    pub last_frame_seen: u64,
}

impl MapPoint {
    pub fn position(&self) -> &Point3<f64> {
        &self.position
    }

    pub fn found_ratio(&self) -> f64 {
        self.found as f64 / self.visible.max(1) as f64
    }

    /// Predicted pyramid level of a keypoint of this point seen from `distance`.
    pub fn predict_level(&self, distance: f64, scale_factor: f64, levels: usize) -> u8 {
        let ratio = self.max_distance / distance.max(1e-9);
        let level = (ratio.ln() / scale_factor.ln()).ceil();
        level.clamp(0.0, levels as f64 - 1.0) as u8
    }
}

/// A keyframe: a frame kept in the map.
#[derive(Debug, Clone)]
pub struct KeyFrame {
    pub id: KeyFrameId,
    pub frame_id: u64,
    pub timestamp: f64,
    pub camera_from_world: Isometry3<f64>,
    pub keypoints: Vec<KeyPoint>,
    pub descriptors: Vec<Descriptor>,
    pub depth: Vec<f32>,
    pub u_right: Vec<f32>,
    pub points: Vec<Option<PointId>>,
    /// Covisible keyframe → number of shared map points.
    pub covisibility: BTreeMap<KeyFrameId, usize>,
    /// Radius search over the keypoints (fusion projects points into keyframes).
    pub grid: FeatureGrid,
}

impl KeyFrame {
    pub fn centre(&self) -> Point3<f64> {
        self.camera_from_world.inverse() * Point3::origin()
    }

    /// Covisible keyframes, most shared points first.
    pub fn best_covisibles(&self, n: usize) -> Vec<KeyFrameId> {
        let mut v: Vec<_> = self.covisibility.iter().map(|(&k, &w)| (w, k)).collect();
        v.sort_by(|a, b| b.cmp(a));
        v.into_iter().take(n).map(|(_, k)| k).collect()
    }

    /// Map points with at least `min_obs` observations.
    pub fn tracked_points(&self, map: &Map, min_obs: usize) -> usize {
        self.points
            .iter()
            .flatten()
            .filter(|id| map.point(**id).map(|p| p.observations.len() >= min_obs).unwrap_or(false))
            .count()
    }
}

/// Caps that keep the map bounded.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapLimits {
    pub max_keyframes: usize,
    pub max_points: usize,
}

impl Default for MapLimits {
    fn default() -> Self {
        Self { max_keyframes: 150, max_points: 30_000 }
    }
}

/// Keyframes and points, keyed by id (ordered maps: deterministic iteration).
///
/// Points are added and removed only through the map's methods, which also keep every
/// position in one dense array: the state encoder bins all of them every control period, and
/// walking 30 000 large records in a tree cost it more than the binning.
#[derive(Debug, Clone, Default)]
pub struct Map {
    pub keyframes: BTreeMap<KeyFrameId, KeyFrame>,
    points: BTreeMap<PointId, MapPoint>,
    /// `positions[i]` is the position of point `position_ids[i]`; order is that of insertion,
    /// with removals filled from the end (deterministic for a given sequence of edits).
    positions: Vec<Point3<f64>>,
    position_ids: Vec<PointId>,
    next_point: PointId,
    next_keyframe: KeyFrameId,
}

impl Map {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn points(&self) -> &BTreeMap<PointId, MapPoint> {
        &self.points
    }

    pub fn point(&self, id: PointId) -> Option<&MapPoint> {
        self.points.get(&id)
    }

    /// A point's statistics to update (its position stays the map's to change).
    pub fn point_mut(&mut self, id: PointId) -> Option<&mut MapPoint> {
        self.points.get_mut(&id)
    }

    /// Every stored point's position, densely (the paper's M), in no particular order.
    pub fn positions(&self) -> &[Point3<f64>] {
        &self.positions
    }

    pub fn next_keyframe_id(&mut self) -> KeyFrameId {
        let id = self.next_keyframe;
        self.next_keyframe += 1;
        id
    }

    /// Adds a point observed by keyframe `kf` at keypoint `idx` (which must exist).
    pub fn add_point(
        &mut self,
        position: Point3<f64>,
        kf: KeyFrameId,
        idx: usize,
        scale_factors: &[f32],
    ) -> Option<PointId> {
        let k = self.keyframes.get(&kf)?;
        let (centre, level, descriptor, frame_id) =
            (k.centre(), k.keypoints.get(idx)?.level as usize, k.descriptors[idx], k.frame_id);
        let id = self.next_point;
        self.next_point += 1;
        let dist = (position - centre).norm();
        let max_distance = dist * scale_factors[level] as f64;
        let min_distance = max_distance / scale_factors[scale_factors.len() - 1] as f64;
        let mut observations = BTreeMap::new();
        observations.insert(kf, idx);
        let slot = self.positions.len();
        self.positions.push(position);
        self.position_ids.push(id);
        self.points.insert(
            id,
            MapPoint {
                id,
                position,
                slot,
                descriptor,
                observations,
                normal: (position - centre) / dist.max(1e-9),
                min_distance,
                max_distance,
                visible: 1,
                found: 1,
                first_keyframe: kf,
                last_frame_seen: frame_id,
            },
        );
        if let Some(k) = self.keyframes.get_mut(&kf) {
            k.points[idx] = Some(id);
        }
        Some(id)
    }

    /// Records that keyframe `kf` observes point `pid` at keypoint `idx`.
    pub fn add_observation(&mut self, pid: PointId, kf: KeyFrameId, idx: usize) {
        if let Some(p) = self.points.get_mut(&pid) {
            p.observations.insert(kf, idx);
        }
        if let Some(k) = self.keyframes.get_mut(&kf)
            && idx < k.points.len()
        {
            k.points[idx] = Some(pid);
        }
    }

    /// Recomputes a point's representative descriptor and viewing statistics.
    pub fn update_point(&mut self, pid: PointId, scale_factors: &[f32]) {
        let Some(p) = self.points.get(&pid) else { return };
        let descs: Vec<Descriptor> = p
            .observations
            .iter()
            .filter_map(|(kf, &idx)| self.keyframes.get(kf).and_then(|k| k.descriptors.get(idx)).copied())
            .collect();
        if descs.is_empty() {
            return;
        }
        // The descriptor with the least median distance to the others (ORB-SLAM2's choice).
        let best = (0..descs.len())
            .min_by_key(|&i| {
                let mut d: Vec<u32> = descs.iter().map(|o| hamming(&descs[i], o)).collect();
                d.sort_unstable();
                d[(d.len() - 1) / 2]
            })
            .unwrap_or(0);
        let desc = descs[best];
        if let Some(p) = self.points.get_mut(&pid) {
            p.descriptor = desc;
        }
        self.update_normal_and_depth(pid, scale_factors);
    }

    /// Recomputes a point's mean viewing direction and scale-invariance range (after it or the
    /// keyframes that see it moved; its descriptor does not change with that).
    pub fn update_normal_and_depth(&mut self, pid: PointId, scale_factors: &[f32]) {
        let Some(p) = self.points.get(&pid) else { return };
        let mut normal = Vector3::zeros();
        let mut newest: Option<(KeyFrameId, usize)> = None;
        for (&kf, &idx) in &p.observations {
            if let Some(k) = self.keyframes.get(&kf) {
                normal += (p.position - k.centre()).normalize();
                newest = Some((kf, idx));
            }
        }
        let Some((kf, idx)) = newest else { return };
        let reference = self.keyframes.get(&p.first_keyframe).or_else(|| self.keyframes.get(&kf));
        let (min_d, max_d) = match reference {
            Some(k) => {
                let i = p.observations.get(&k.id).copied().unwrap_or(idx);
                let dist = (p.position - k.centre()).norm();
                let level = k.keypoints.get(i).map(|kp| kp.level as usize).unwrap_or(0);
                let max_d = dist * scale_factors[level] as f64;
                (max_d / scale_factors[scale_factors.len() - 1] as f64, max_d)
            }
            None => (p.min_distance, p.max_distance),
        };
        let n = normal.norm();
        if let Some(p) = self.points.get_mut(&pid) {
            if n > 0.0 {
                p.normal = normal / n;
            }
            p.min_distance = min_d;
            p.max_distance = max_d;
        }
    }

    /// Recomputes the covisibility weights of `kf` (both directions).
    pub fn update_covisibility(&mut self, kf: KeyFrameId) {
        let Some(k) = self.keyframes.get(&kf) else { return };
        let mut counts: BTreeMap<KeyFrameId, usize> = BTreeMap::new();
        for pid in k.points.iter().flatten() {
            if let Some(p) = self.points.get(pid) {
                for &other in p.observations.keys() {
                    if other != kf {
                        *counts.entry(other).or_default() += 1;
                    }
                }
            }
        }
        // ORB-SLAM2 links keyframes sharing ≥ 15 points (or the best one if none reaches it).
        const MIN_SHARED: usize = 15;
        let mut links: BTreeMap<KeyFrameId, usize> =
            counts.iter().filter(|(_, c)| **c >= MIN_SHARED).map(|(k, c)| (*k, *c)).collect();
        if links.is_empty()
            && let Some((&k, &c)) = counts.iter().max_by_key(|(_, c)| **c)
        {
            links.insert(k, c);
        }
        for (&other, &w) in &links {
            if let Some(o) = self.keyframes.get_mut(&other) {
                o.covisibility.insert(kf, w);
            }
        }
        if let Some(k) = self.keyframes.get_mut(&kf) {
            k.covisibility = links;
        }
    }

    /// The points keyframe `kf` holds, in keypoint order (none for an unknown keyframe).
    pub fn keyframe_points(&self, kf: KeyFrameId) -> Vec<PointId> {
        self.keyframes.get(&kf).map_or(Vec::new(), |k| k.points.iter().flatten().copied().collect())
    }

    /// Every point any of `kfs` holds, once each, in id order.
    pub fn points_of_keyframes(&self, kfs: &[KeyFrameId]) -> Vec<PointId> {
        let mut ids: Vec<PointId> =
            kfs.iter().filter_map(|k| self.keyframes.get(k)).flat_map(|k| k.points.iter().flatten().copied()).collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    /// Moves a point (bundle adjustment): the position and its dense copy together.
    pub fn set_position(&mut self, pid: PointId, position: Point3<f64>) {
        if let Some(p) = self.points.get_mut(&pid) {
            p.position = position;
            self.positions[p.slot] = position;
        }
    }

    /// Forgets that keyframe `kf` observes `pid` (an outlier observation); a point left with
    /// no observation goes.
    pub fn erase_observation(&mut self, pid: PointId, kf: KeyFrameId) {
        let Some(p) = self.points.get_mut(&pid) else { return };
        let Some(idx) = p.observations.remove(&kf) else { return };
        let orphan = p.observations.is_empty();
        if let Some(k) = self.keyframes.get_mut(&kf)
            && k.points.get(idx).copied().flatten() == Some(pid)
        {
            k.points[idx] = None;
        }
        if orphan {
            self.remove_point(pid);
        }
    }

    /// Merges point `old` into `new` (two points found to be one landmark): every keyframe that
    /// observed `old` observes `new` instead, unless it already does; `old` goes. ORB-SLAM2's
    /// `MapPoint::Replace`.
    pub fn replace_point(&mut self, old: PointId, new: PointId, scale_factors: &[f32]) {
        if old == new || !self.points.contains_key(&new) {
            return;
        }
        let Some(p) = self.remove_point(old) else { return };
        for (kf, idx) in p.observations {
            let already = self.points.get(&new).is_some_and(|q| q.observations.contains_key(&kf));
            let Some(k) = self.keyframes.get_mut(&kf) else { continue };
            if k.points.get(idx).copied().flatten() != Some(old) {
                continue;
            }
            if already {
                k.points[idx] = None;
            } else {
                k.points[idx] = Some(new);
                if let Some(q) = self.points.get_mut(&new) {
                    q.observations.insert(kf, idx);
                }
            }
        }
        if let Some(q) = self.points.get_mut(&new) {
            q.visible += p.visible;
            q.found += p.found;
        }
        self.update_point(new, scale_factors);
    }

    /// Removes a point and every reference to it.
    pub fn erase_point(&mut self, pid: PointId) {
        if let Some(p) = self.remove_point(pid) {
            for (kf, idx) in p.observations {
                if let Some(k) = self.keyframes.get_mut(&kf)
                    && k.points.get(idx).copied().flatten() == Some(pid)
                {
                    k.points[idx] = None;
                }
            }
        }
    }

    /// Takes a point out of the tree and the dense array (the last dense entry fills the gap).
    fn remove_point(&mut self, pid: PointId) -> Option<MapPoint> {
        let p = self.points.remove(&pid)?;
        self.positions.swap_remove(p.slot);
        self.position_ids.swap_remove(p.slot);
        if let Some(&moved) = self.position_ids.get(p.slot)
            && let Some(m) = self.points.get_mut(&moved)
        {
            m.slot = p.slot;
        }
        Some(p)
    }

    /// Removes a keyframe, its observations, and the points it leaves with no observation.
    pub fn erase_keyframe(&mut self, kf: KeyFrameId) {
        let Some(k) = self.keyframes.remove(&kf) else { return };
        for pid in k.points.iter().flatten() {
            let orphan = match self.points.get_mut(pid) {
                Some(p) => {
                    p.observations.remove(&kf);
                    p.observations.is_empty()
                }
                None => false,
            };
            if orphan {
                self.remove_point(*pid);
            }
        }
        for other in k.covisibility.keys() {
            if let Some(o) = self.keyframes.get_mut(other) {
                o.covisibility.remove(&kf);
            }
        }
    }

    /// Enforces the caps: evicts the keyframes farthest from `centre` (never those in `keep`),
    /// then the weakest points (fewest observations, lowest found ratio, farthest).
    pub fn enforce_limits(&mut self, limits: &MapLimits, centre: &Point3<f64>, keep: &[KeyFrameId]) {
        while self.keyframes.len() > limits.max_keyframes.max(1) {
            let victim = self
                .keyframes
                .values()
                .filter(|k| !keep.contains(&k.id))
                .max_by(|a, b| (a.centre() - centre).norm().total_cmp(&(b.centre() - centre).norm()))
                .map(|k| k.id);
            match victim {
                Some(id) => self.erase_keyframe(id),
                None => break,
            }
        }
        if self.points.len() > limits.max_points {
            let mut scored: Vec<(PointId, usize, f64, f64)> = self
                .points
                .values()
                .map(|p| (p.id, p.observations.len(), p.found_ratio(), (p.position - centre).norm()))
                .collect();
            // weakest first: fewest observations, then lowest found ratio, then farthest
            scored.sort_by(|a, b| a.1.cmp(&b.1).then(a.2.total_cmp(&b.2)).then(b.3.total_cmp(&a.3)));
            let excess = self.points.len() - limits.max_points;
            for (pid, ..) in scored.into_iter().take(excess) {
                self.erase_point(pid);
            }
        }
    }
}

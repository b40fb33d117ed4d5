//! ORB-SLAM2's RGB-D tracking: initialise from one frame, track with a constant-velocity motion
//! model (falling back to the reference keyframe), refine against the local map, insert
//! keyframes, and relocalise when lost.

use super::align::rigid_align;
use super::camera::PinholeCamera;
use super::frame::Frame;
use super::image::GrayImage;
use super::map::{KeyFrame, KeyFrameId, Map, MapLimits, PointId};
use super::matcher::{TH_HIGH, TH_LOW, match_brute_force, rotation_consistent};
use super::optimizer::{PoseObservation, PoseOptConfig, optimize_pose};
use super::orb::{Descriptor, KeyPoint, OrbConfig, OrbExtractor, hamming};
use super::pnp::{PnpMatch, PnpRansacConfig, ransac_pnp};
use crate::Error;
use nalgebra::{Isometry3, Point2, Point3};
use serde::{Deserialize, Serialize};
use slamnav_util::rng::SplitMix64;
use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

/// Matches to a candidate keyframe that relocalisation needs before it tries a pose
/// (ORB-SLAM2: 15).
const MIN_RELOC_MATCHES: usize = 15;

/// How relocalisation forms its pose hypotheses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RelocSolver {
    /// SQPnP inside RANSAC over every match, ORB-SLAM2's PnP RANSAC: needs no depth at the
    /// keypoint, so matches beyond the sensor's range count.
    #[default]
    Pnp,
    /// A 3-point rigid alignment inside RANSAC over the matches with depth (RGB-D gives 3-D to
    /// 3-D correspondences): cheaper, blind beyond the depth range.
    Rigid,
}

/// Tracker settings; defaults are ORB-SLAM2's RGB-D values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    pub orb: OrbConfig,
    /// Keypoints a frame needs to initialise the map (ORB-SLAM2: 500 of 1000).
    pub min_init_features: usize,
    /// Tracking is lost below this many inlier map points after local-map tracking.
    pub min_tracked_inliers: usize,
    /// The stricter inlier requirement during the first second after a relocalisation.
    pub min_inliers_after_reloc: usize,
    /// Depth below which a point counts as "close" (reliable), metres (ORB-SLAM2: bf·ThDepth/fx).
    pub close_depth_m: f64,
    /// Search windows, pixels at level 0 (scaled by the level's scale factor).
    pub motion_window_px: f64,
    pub local_window_px: f64,
    pub local_window_reloc_px: f64,
    /// Camera rate, frames per second (keyframe spacing and the relocalisation grace period).
    pub fps: f64,
    /// Most keyframes in the local map.
    pub local_keyframes: usize,
    /// Keyframes tried per relocalisation attempt.
    pub reloc_candidates: usize,
    /// The keyframe rule compares inliers with the reference keyframe's points seen by at least
    /// this many keyframes. ORB-SLAM2 uses 3, reached through its local mapper's neighbour
    /// fusion, which this tracker does not run; counting all of them keeps keyframes frequent
    /// enough (gallery sequence, measured: ATE 8.2 cm with 3, 3.5 cm with 2, 2.0 cm with 1).
    pub keyframe_min_observations: usize,
    /// Standard deviation of the disparity residual (observed u − u_R against bf/z), pixels of
    /// this camera. Structured-light depth has constant noise in disparity (Xtion/Kinect:
    /// ≈ 0.1 px at 640 px with quantisation, and a map point's own depth as much again), far
    /// below a keypoint's pixel noise; ORB-SLAM2 nevertheless weights it like a pixel
    /// coordinate, which leaves translation poorly determined when the textured points are
    /// far. 0.5 px at 640 (scaled with the width) was measured best among 0.13 / 0.25 / 0.5 /
    /// 1 (ORB-SLAM2's): turning onto env1's plain corridor, the worst Ok error fell from 12 to
    /// 7.6 cm, and gallery ATE stayed ≤ 0.7 cm at 640 × 480 and fell to 1.9 cm at 320 × 240.
    pub disparity_sigma_px: f64,
    /// Fastest plausible camera motion, m/s: a relocalisation farther from the last good pose
    /// than this speed allows in the time lost (plus `reloc_slack_m`) is rejected as aliasing
    /// (a robot cannot teleport; repeated texture can fool descriptor matching).
    pub max_speed_mps: f64,
    pub reloc_slack_m: f64,
    /// How relocalisation forms pose hypotheses from a candidate keyframe's matches.
    pub reloc_solver: RelocSolver,
    /// Covisible keyframes used to triangulate points that have no depth (beyond the sensor's
    /// range); 0 disables triangulation.
    pub triangulation_neighbours: usize,
    pub pose: PoseOptConfig,
    pub limits: MapLimits,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            orb: OrbConfig::default(),
            min_init_features: 500,
            min_tracked_inliers: 30,
            min_inliers_after_reloc: 50,
            close_depth_m: 3.1,
            motion_window_px: 7.0,
            local_window_px: 3.0,
            local_window_reloc_px: 5.0,
            fps: 30.0,
            local_keyframes: 30,
            reloc_candidates: 8,
            triangulation_neighbours: 4,
            keyframe_min_observations: 1,
            disparity_sigma_px: 0.5,
            max_speed_mps: 1.0,
            reloc_slack_m: 0.3,
            reloc_solver: RelocSolver::Pnp,
            pose: PoseOptConfig::default(),
            limits: MapLimits::default(),
        }
    }
}

impl TrackerConfig {
    /// Defaults sized for an image: 1000 features at 640 × 480, 500 at 320 × 240 and below.
    /// Below 640 pixels across, each inlier's pixel noise is a larger angle, so loss is declared
    /// at 50 inliers instead of 30 (measured on env1: with 30, poses up to 12 cm off were
    /// still reported Ok at 31–42 inliers while turning onto a plain corridor).
    pub fn for_image(width: u32) -> Self {
        let features = if width >= 640 { 1000 } else { 500 };
        let min_tracked_inliers = if width >= 640 { 30 } else { 50 };
        Self {
            orb: OrbConfig { features, ..OrbConfig::default() },
            min_init_features: features / 2,
            min_tracked_inliers,
            disparity_sigma_px: 0.5 * width as f64 / 640.0,
            ..Self::default()
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrackingState {
    NotInitialised,
    Ok,
    Lost,
}

/// Time spent per stage of the last frame, milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StageTimes {
    pub extract_ms: f64,
    pub match_ms: f64,
    pub optimise_ms: f64,
    pub map_ms: f64,
}

/// What tracking one frame produced.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrackingResult {
    pub state: TrackingState,
    /// Camera pose in the map frame (anchored at the caller's initial pose); None unless Ok.
    pub world_from_camera: Option<Isometry3<f64>>,
    /// Inlier map points matched in this frame (the paper's T).
    pub tracked: usize,
    /// Worst-axis position σ of the final pose optimisation, metres (see `max_position_sigma_m`).
    pub position_sigma_m: f64,
    pub keypoints: usize,
    pub relocalised: bool,
    pub keyframe_inserted: bool,
    pub times: StageTimes,
}

/// The tracker; owns the map.
pub struct Tracker {
    config: TrackerConfig,
    camera: PinholeCamera,
    extractor: OrbExtractor,
    scale_factors: Vec<f32>,
    inv_sigma2: Vec<f64>,
    map: Map,
    state: TrackingState,
    current: Option<Frame>,
    last: Option<Frame>,
    velocity: Option<Isometry3<f64>>,
    reference: Option<KeyFrameId>,
    last_keyframe_frame: u64,
    last_reloc_frame: Option<u64>,
    frames: u64,
    initial_world_from_camera: Isometry3<f64>,
    local_keyframes: Vec<KeyFrameId>,
    recent_points: Vec<PointId>,
    last_good_centre: Option<Point3<f64>>,
    kps: Vec<KeyPoint>,
    descs: Vec<Descriptor>,
    scratch: Vec<u32>,
    last_sigma: f64,
    last_good_time: Option<f64>,
    /// Positions of the last frame's inlier map points, gathered at the end of `track` while
    /// the map is hot in cache: the encoder reads them every period, and a map lookup per
    /// tracked point there costs it a cache miss each.
    tracked_positions: Vec<Point3<f64>>,
}

impl Tracker {
    pub fn new(camera: PinholeCamera, config: TrackerConfig) -> Self {
        let extractor = OrbExtractor::new(config.orb);
        let scale_factors = extractor.scales().to_vec();
        let inv_sigma2 = scale_factors.iter().map(|s| 1.0 / (*s as f64 * *s as f64)).collect();
        Self {
            config,
            camera,
            extractor,
            scale_factors,
            inv_sigma2,
            map: Map::new(),
            state: TrackingState::NotInitialised,
            current: None,
            last: None,
            velocity: None,
            reference: None,
            last_keyframe_frame: 0,
            last_reloc_frame: None,
            frames: 0,
            initial_world_from_camera: Isometry3::identity(),
            local_keyframes: Vec::new(),
            recent_points: Vec::new(),
            last_good_centre: None,
            kps: Vec::new(),
            descs: Vec::new(),
            scratch: Vec::new(),
            last_sigma: f64::INFINITY,
            tracked_positions: Vec::new(),
            last_good_time: None,
        }
    }

    /// Anchors the map frame: the first tracked frame gets this pose (e.g. the robot's true
    /// start pose in simulation, identity on a robot). Takes effect at initialisation.
    pub fn set_initial_pose(&mut self, world_from_camera: Isometry3<f64>) {
        self.initial_world_from_camera = world_from_camera;
    }

    pub fn state(&self) -> TrackingState {
        self.state
    }

    pub fn camera(&self) -> &PinholeCamera {
        &self.camera
    }

    pub fn map(&self) -> &Map {
        &self.map
    }

    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// Positions of the map points matched (as inliers) in the last frame — the paper's T.
    pub fn tracked_points(&self) -> impl Iterator<Item = &Point3<f64>> + '_ {
        self.tracked_positions.iter()
    }

    /// Refills `tracked_positions` from the current frame (no allocation once it has grown).
    fn gather_tracked_positions(&mut self) {
        self.tracked_positions.clear();
        let Some(frame) = self.current.as_ref() else { return };
        let positions = inlier_points(frame).filter_map(|id| self.map.point(id)).map(|mp| *mp.position());
        self.tracked_positions.extend(positions);
    }

    /// Positions of all stored map points — the paper's M.
    pub fn map_points(&self) -> impl Iterator<Item = &Point3<f64>> + '_ {
        self.map.positions().iter()
    }

    /// Forgets the map and starts over (next frame initialises).
    pub fn reset(&mut self) {
        *self = Self::new(self.camera, self.config);
    }

    /// Tracks one frame: grey image and depth in metres (≤ 0, NaN: invalid), both of the
    /// camera's size.
    pub fn track(&mut self, gray: &GrayImage, depth_m: &[f32], timestamp: f64) -> Result<TrackingResult, Error> {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        if gray.width != w || gray.height != h || gray.data.len() != w * h {
            return Err(Error::Slam(format!("image is {}x{}, the camera is {w}x{h}", gray.width, gray.height)));
        }
        if depth_m.len() != w * h {
            return Err(Error::Slam(format!("depth has {} values, the camera needs {}", depth_m.len(), w * h)));
        }
        let mut times = StageTimes::default();
        let t0 = Instant::now();
        self.extractor.extract(gray, &mut self.kps, &mut self.descs);
        times.extract_ms = ms(t0);
        let id = self.frames;
        self.frames += 1;
        // The previous frame becomes the motion model's last frame (moved, not copied).
        if let Some(previous) = self.current.take() {
            self.last = Some(previous);
        }
        let frame = Frame::new(
            id,
            timestamp,
            &self.camera,
            std::mem::take(&mut self.kps),
            std::mem::take(&mut self.descs),
            depth_m,
        );
        self.current = Some(frame);

        let mut relocalised = false;
        let mut keyframe_inserted = false;
        let ok = match self.state {
            TrackingState::NotInitialised => {
                let t = Instant::now();
                let ok = self.initialise();
                times.map_ms += ms(t);
                keyframe_inserted = ok;
                ok
            }
            TrackingState::Ok => {
                let mut ok = false;
                if self.velocity.is_some() {
                    ok = self.track_motion_model(&mut times);
                }
                if !ok {
                    ok = self.track_reference_keyframe(&mut times);
                }
                ok && self.track_local_map(&mut times)
            }
            TrackingState::Lost => {
                relocalised = self.relocalise(&mut times);
                relocalised && self.track_local_map(&mut times)
            }
        };
        let relocalised = relocalised && ok;
        if relocalised {
            self.last_reloc_frame = Some(id);
        }
        if self.state != TrackingState::NotInitialised || ok {
            self.state = if ok { TrackingState::Ok } else { TrackingState::Lost };
        }
        if ok && self.state == TrackingState::Ok && !keyframe_inserted {
            let t = Instant::now();
            if self.need_keyframe() {
                self.insert_keyframe(false);
                keyframe_inserted = true;
            }
            times.map_ms += ms(t);
        }
        // Motion model from the last two good poses.
        let pose = self.current.as_ref().and_then(|f| f.camera_from_world);
        self.velocity = match (ok, pose, self.last.as_ref().and_then(|f| f.camera_from_world)) {
            (true, Some(cur), Some(last)) if self.last.as_ref().map(|l| l.id + 1 == id).unwrap_or(false) => {
                Some(cur * last.inverse())
            }
            _ => None,
        };
        if ok && let Some(p) = pose {
            self.last_good_centre = Some(p.inverse() * Point3::origin());
            self.last_good_time = Some(timestamp);
        }
        self.gather_tracked_positions();
        let tracked = self.current.as_ref().map(inliers).unwrap_or(0);
        let keypoints = self.current.as_ref().map(|f| f.len()).unwrap_or(0);
        // A frame that was not tracked must not seed the next motion model.
        if !ok && let Some(f) = self.current.as_mut() {
            f.camera_from_world = None;
        }
        Ok(TrackingResult {
            state: self.state,
            world_from_camera: if ok { pose.map(|p| p.inverse()) } else { None },
            tracked,
            position_sigma_m: self.last_sigma,
            keypoints,
            relocalised,
            keyframe_inserted,
            times,
        })
    }

    fn initialise(&mut self) -> bool {
        let Some(frame) = self.current.as_mut() else { return false };
        let with_depth = frame.depth.iter().filter(|d| **d > 0.0).count();
        if frame.len() < self.config.min_init_features || with_depth < self.config.min_tracked_inliers {
            return false;
        }
        frame.camera_from_world = Some(self.initial_world_from_camera.inverse());
        self.insert_keyframe(true);
        self.local_keyframes = self.reference.into_iter().collect();
        true
    }

    /// Observations for pose optimisation from the current frame's matches.
    fn observations(&self, frame: &Frame) -> (Vec<PoseObservation>, Vec<usize>) {
        let mut obs = Vec::new();
        let mut idx = Vec::new();
        for (i, p) in frame.points.iter().enumerate() {
            if let Some(mp) = p.and_then(|id| self.map.point(id)) {
                let k = &frame.keypoints[i];
                obs.push(PoseObservation {
                    point: *mp.position(),
                    u: k.x as f64,
                    v: k.y as f64,
                    u_right: frame.u_right[i] as f64,
                    inv_sigma2: self.inv_sigma2[k.level as usize],
                    inv_sigma2_disparity: 1.0 / (self.config.disparity_sigma_px * self.config.disparity_sigma_px),
                });
                idx.push(i);
            }
        }
        (obs, idx)
    }

    /// Pose optimisation of the current frame; outliers lose their match. Returns inliers.
    fn optimise_current(&mut self, times: &mut StageTimes) -> usize {
        let t = Instant::now();
        let Some(frame) = self.current.as_ref() else { return 0 };
        let Some(initial) = frame.camera_from_world else { return 0 };
        let (obs, idx) = self.observations(frame);
        let mut outlier = vec![false; obs.len()];
        let est = optimize_pose(&self.camera, &initial, &obs, &mut outlier, &self.config.pose);
        self.last_sigma = est.position_sigma_m;
        let Some(frame) = self.current.as_mut() else { return 0 };
        frame.camera_from_world = Some(est.camera_from_world);
        frame.outlier.iter_mut().for_each(|o| *o = false);
        for (k, &i) in idx.iter().enumerate() {
            if outlier[k] {
                frame.points[i] = None;
            }
        }
        times.optimise_ms += ms(t);
        est.inliers
    }

    fn track_motion_model(&mut self, times: &mut StageTimes) -> bool {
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

    fn track_reference_keyframe(&mut self, times: &mut StageTimes) -> bool {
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

    fn update_local_keyframes(&mut self) {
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

    fn track_local_map(&mut self, times: &mut StageTimes) -> bool {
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
        for pid in &candidates {
            let Some(p) = self.map.point(*pid) else { continue };
            let pc = pose * p.position();
            if pc.z <= 0.0 {
                continue;
            }
            let uv = self.camera.project(&pc);
            if !self.camera.in_image(uv.x, uv.y) {
                continue;
            }
            let dist = (p.position() - centre).norm();
            if dist < 0.8 * p.min_distance || dist > 1.2 * p.max_distance {
                continue;
            }
            if (p.position() - centre).dot(&p.normal) < 0.5 * dist {
                continue;
            }
            let level = p.predict_level(dist, self.config.orb.scale_factor as f64, self.scale_factors.len());
            visible.push((*pid, level));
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
        let need = if recent { self.config.min_inliers_after_reloc } else { self.config.min_tracked_inliers };
        inliers >= need
    }

    /// ORB-SLAM2's RGB-D keyframe rule.
    fn need_keyframe(&self) -> bool {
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
        let need_close = tracked_close < 100 && untracked_close > 70;
        let ratio = if self.map.keyframes.len() < 2 { 0.4 } else { 0.75 };
        let max_frames = self.config.fps as u64;
        let c1a = frame.id >= self.last_keyframe_frame + max_frames;
        // Mapping runs synchronously here, so it is always idle (ORB-SLAM2's c1b).
        let c1b = true;
        let c1c = (inliers as f64) < ref_matches as f64 * 0.25 || need_close;
        let c2 = ((inliers as f64) < ref_matches as f64 * ratio || need_close) && inliers > 15;
        (c1a || c1b || c1c) && c2
    }

    /// Turns the current frame into a keyframe, adds its observations and new close points,
    /// and runs the (synchronous) local mapping: covisibility, point culling, map bounds.
    fn insert_keyframe(&mut self, initial: bool) {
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
        self.reference = Some(id);
        self.last_keyframe_frame = self.current.as_ref().map(|f| f.id).unwrap_or(0);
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
    fn triangulate_new_points(&mut self, kf_id: KeyFrameId) -> Vec<PointId> {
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
    fn cull_recent_points(&mut self, current_kf: KeyFrameId) {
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

    /// Relocalisation: match against keyframes near the last good pose, RANSAC a pose
    /// hypothesis (`reloc_solver`: PnP over every match, or a rigid alignment of the matches with
    /// depth), then optimise the pose and require ORB-SLAM2's 50 inliers after a guided search.
    fn relocalise(&mut self, times: &mut StageTimes) -> bool {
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

/// The map points the frame matched and the pose optimisation kept.
fn inlier_points(frame: &Frame) -> impl Iterator<Item = PointId> + '_ {
    frame.points.iter().zip(&frame.outlier).filter(|(_, o)| !**o).filter_map(|(p, _)| *p)
}

fn inliers(frame: &Frame) -> usize {
    inlier_points(frame).count()
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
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

//! ORB-SLAM2's RGB-D tracking: initialise from one frame, track with a constant-velocity motion
//! model (falling back to the reference keyframe), refine against the local map, insert
//! keyframes, and relocalise when lost.
//!
//! Split along ORB-SLAM2's seams: this module holds the tracker's state and the per-frame
//! state machine; `tracking` the stages that localise a frame against the map, `local_mapping`
//! keyframe insertion and point creation and culling, `relocalisation` the recovery when lost.

mod local_mapping;
mod map_refinement;
mod relocalisation;
mod tracking;

pub use local_mapping::triangulate;

use crate::SlamError;
use crate::align::rigid_align;
use crate::camera::PinholeCamera;
use crate::frame::Frame;
use crate::image::GrayImage;
use crate::local_ba::LocalBaConfig;
use crate::map::{KeyFrame, KeyFrameId, Map, MapLimits, PointId};
use crate::matcher::{TH_HIGH, TH_LOW, match_brute_force, rotation_consistent};
use crate::optimizer::{PoseObservation, PoseOptConfig, optimize_pose};
use crate::orb::{Descriptor, KeyPoint, OrbConfig, OrbExtractor, hamming};
use crate::pnp::{PnpMatch, PnpRansacConfig, ransac_pnp};
use nalgebra::{Isometry3, Point2, Point3};
use serde::{Deserialize, Serialize};
use slamnav_util::rng::SplitMix64;
use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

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
    /// Keypoints with depth the first frame needs: the map starts with them, and a map of
    /// barely more points than the loss rule asks for is lost on the next frame (ORB-SLAM2
    /// asks only for the keypoints; measured: env3's tour at 640 × 480 initialised on 37 points
    /// and was lost from its second frame).
    pub min_init_points: usize,
    /// Tracking is lost below this many inlier map points after local-map tracking
    /// (ORB-SLAM2: 30).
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
    /// this many keyframes. ORB-SLAM2 uses 3; counting all of them keeps keyframes frequent
    /// enough. Before neighbour fusion ran (gallery: ATE 8.2 cm with 3, 2.0 cm with 1) and with
    /// it (gallery at 320 px: 26 keyframes and ATE 5.1 cm with 3, 85 and 1.1 cm with 1).
    pub keyframe_min_observations: usize,
    /// The keyframe rule's close-point clause (RGB-D): a keyframe is wanted when fewer than
    /// `keyframe_close_tracked` close points are tracked while more than
    /// `keyframe_close_untracked` close keypoints are not. ORB-SLAM2's 100 and 70 are counts for
    /// its 1000 features; `for_image` scales them with the feature budget, or a 500-feature
    /// frame would ask for a keyframe nearly every frame (measured on env2's tour at 320 × 240:
    /// 342 keyframes in 600 frames).
    pub keyframe_close_tracked: usize,
    pub keyframe_close_untracked: usize,
    /// A keyframe is due after this long without one (ORB-SLAM2: one second of frames), and
    /// allowed no sooner than this after the last unless tracking is weak (ORB-SLAM2's
    /// mMinFrames, 0 there: its mapper's own time per keyframe spaces them). Inline mapping is
    /// always free, so without a spacing every frame whose view has changed by a quarter
    /// becomes a keyframe (measured: 40–50 % of a tour's frames), and each costs a local
    /// bundle adjustment.
    pub keyframe_max_interval_s: f64,
    pub keyframe_min_interval_s: f64,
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
    /// The same reach between consecutive tracked frames: a pose farther from the last
    /// frame's than `max_speed_mps` allows in the time between them, plus this slack, is Lost.
    /// Tracking can snap onto mismatched points in one frame (measured on env1's tour at
    /// 640 × 480: 2.7 → 21 cm off from one frame to the next, 60 → 240 inliers, and the
    /// pose's σ back below the consistency check's bound two frames later), a jump no robot
    /// makes; a well-tracked pose moves a few millimetres a frame more than the robot did.
    /// 10 cm: at 5 cm the check also fired on env3's tour at 320 × 240 where a pose 7 cm off
    /// snapped back towards the truth, and lost the rest of the tour.
    pub frame_jump_slack_m: f64,
    /// A relocalised pose is reported only after this many consecutive frames have tracked the
    /// local map from it (until then the state stays Lost and nothing is mapped): a pose found
    /// by descriptor matching alone may be an alias, which the next frames do not confirm.
    pub reloc_confirm_frames: u32,
    /// The consistency check: a pose whose position is this poorly determined (worst-axis σ
    /// of the pose optimisation, metres) for `sigma_alarm_frames` frames in a row is not
    /// trusted — the frame is Lost however many inliers it has. Few or badly spread points (one
    /// plane seen obliquely, texture only far away) leave a direction unconstrained, and a pose
    /// estimated along it drifts while every frame reports Ok. 12 mm at 640 px across;
    /// `for_image` scales it with the square of the pixel's angle (48 mm at 320), a fit to the
    /// two sizes measured on the tours (3 seeds × 900 frames, with the persistence rule): at
    /// 640 px, 12 mm keeps every Ok pose within 10 cm (env1-harsh's plain corridor), while 24 mm
    /// let it drift to 59 cm; at 320 px, 24 mm lost good poses — greedy go-to-goal episodes on
    /// env1 ended lost at σ 28–45 mm with 70–100 inliers and a 2 cm error, frame after frame —
    /// and 48 mm keeps every Ok pose within 9.5 cm while env1-harsh's corridor loses 43 % of
    /// its tour instead of 71 %. Before the check and local mapping, the corridor's Ok poses
    /// were up to 2.7 m off (docs/slam.md).
    pub max_position_sigma_m: f64,
    /// The same check, stricter, for the second after a relocalisation (8 mm at 640 px, 16 at
    /// 320): a relocalised pose jumps to where descriptor matching put it, and an alias of a
    /// repeated texture is only ever poorly determined, never far off in a way σ shows less.
    /// Measured: spinning in place in env1's living room at 320 px, a relocalisation 2.4 m off
    /// passed three confirming frames at σ 16–24 mm.
    pub max_position_sigma_reloc_m: f64,
    /// Consecutive frames the position must stay poorly determined (σ above
    /// `max_position_sigma_m`, with enough inliers) before tracking is declared lost. Drift
    /// along an unconstrained direction builds up over many frames; a single frame over the
    /// bound is more often a good pose whose points are momentarily far or one-sided (measured
    /// on env1 at 320 px: greedy go-to-goal episodes ended lost with 190 inliers and a 7 mm
    /// error). 1: every such frame is lost. The stricter check after a relocalisation always
    /// acts at once.
    pub sigma_alarm_frames: u32,
    /// How relocalisation forms pose hypotheses from a candidate keyframe's matches.
    pub reloc_solver: RelocSolver,
    /// Covisible keyframes used to triangulate points that have no depth (beyond the sensor's
    /// range); 0 disables triangulation. ORB-SLAM2's 10: with 4, env3's tour at 320 × 240
    /// faced far texture for 11 s on few points and drifted to 16 cm while Ok (3 noise seeds;
    /// 13.4 cm with 10, and 1.1 → 1.0 cm ATE in the textured rooms).
    pub triangulation_neighbours: usize,
    /// Neighbour fusion after each keyframe: its best covisibles, and theirs (ORB-SLAM2: 10
    /// and 5 for RGB-D); 0 disables fusion.
    pub fusion_neighbours: usize,
    pub fusion_second_neighbours: usize,
    /// Local bundle adjustment after each keyframe over it and its best covisibles, this many
    /// keyframes in all (ORB-SLAM2: every covisible one); 0 disables it.
    pub local_ba_keyframes: usize,
    pub local_ba: LocalBaConfig,
    /// Keyframe culling: a covisible keyframe goes when more than this share of its close
    /// points is seen by three other keyframes at the same or a finer scale (ORB-SLAM2: 0.9);
    /// 0 disables culling.
    pub culling_redundancy: f64,
    pub pose: PoseOptConfig,
    pub limits: MapLimits,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            orb: OrbConfig::default(),
            min_init_features: 500,
            min_init_points: 100,
            min_tracked_inliers: 30,
            min_inliers_after_reloc: 50,
            close_depth_m: 3.1,
            motion_window_px: 7.0,
            local_window_px: 3.0,
            local_window_reloc_px: 5.0,
            fps: 30.0,
            local_keyframes: 30,
            reloc_candidates: 8,
            triangulation_neighbours: 10,
            fusion_neighbours: 10,
            fusion_second_neighbours: 5,
            local_ba_keyframes: 20,
            local_ba: LocalBaConfig::default(),
            culling_redundancy: 0.9,
            keyframe_min_observations: 1,
            keyframe_close_tracked: 100,
            keyframe_close_untracked: 70,
            keyframe_max_interval_s: 1.0,
            keyframe_min_interval_s: 0.2,
            disparity_sigma_px: 0.5,
            max_speed_mps: 1.0,
            reloc_slack_m: 0.3,
            frame_jump_slack_m: 0.1,
            reloc_confirm_frames: 3,
            max_position_sigma_m: 0.012,
            max_position_sigma_reloc_m: 0.008,
            sigma_alarm_frames: 3,
            reloc_solver: RelocSolver::Pnp,
            pose: PoseOptConfig::default(),
            limits: MapLimits::default(),
        }
    }
}

/// FAST thresholds (cell, retry) for images narrower than 640 px. ORB-SLAM2's 20 and 7 are
/// tuned at 640 × 480; at half the width a corner's contrast over the 16-pixel circle is
/// spread over a quarter of the pixels and blurred alike, so fewer cells reach either
/// threshold. Measured on env2's textured start at 320 × 240: 20/7 gives 271 of the 500
/// keypoints asked for, 75 with depth, and tracking is lost from frame 3; 12/5 fills the
/// budget and the tour is tracked to its end, while in textured rooms the error is as at 20/7.
pub const SMALL_IMAGE_FAST_THRESHOLDS: (u8, u8) = (12, 5);

impl TrackerConfig {
    /// Defaults sized for an image: 1000 features at 640 × 480, 500 at 320 × 240 and below,
    /// with the FAST thresholds of [`SMALL_IMAGE_FAST_THRESHOLDS`] below 640 px across.
    pub fn for_image(width: u32) -> Self {
        let features = if width >= 640 { 1000 } else { 500 };
        let d = Self::default();
        let per_budget = |n: usize| n * features / d.orb.features;
        let (fast_threshold, fast_min_threshold) =
            if width >= 640 { (d.orb.fast_threshold, d.orb.fast_min_threshold) } else { SMALL_IMAGE_FAST_THRESHOLDS };
        Self {
            orb: OrbConfig { features, fast_threshold, fast_min_threshold, ..OrbConfig::default() },
            min_init_features: features / 2,
            disparity_sigma_px: 0.5 * width as f64 / 640.0,
            max_position_sigma_m: d.max_position_sigma_m * (640.0 / f64::from(width.max(1))).powi(2),
            max_position_sigma_reloc_m: d.max_position_sigma_reloc_m * 640.0 / f64::from(width.max(1)),
            keyframe_close_tracked: per_budget(d.keyframe_close_tracked),
            keyframe_close_untracked: per_budget(d.keyframe_close_untracked),
            ..d
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrackingState {
    NotInitialised,
    Ok,
    Lost,
}

impl TrackingState {
    /// The state as the status message and the console spell it.
    pub fn name(self) -> &'static str {
        match self {
            Self::NotInitialised => "not-initialised",
            Self::Ok => "ok",
            Self::Lost => "lost",
        }
    }
}

/// Time spent per stage of the last frame, milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StageTimes {
    pub extract_ms: f64,
    pub match_ms: f64,
    pub optimise_ms: f64,
    pub map_ms: f64,
    /// The last keyframe's refinement, when the caller left it to this frame (see
    /// `Tracker::refine_map`); 0 when it was done between the frames.
    pub refine_ms: f64,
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
    /// Keypoints with a valid depth: the ones that can become map points without parallax.
    pub keypoints_with_depth: usize,
    /// This frame's pose is a relocalisation's, now confirmed by the frames since (the first
    /// trusted frame after the loss).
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
    last_keyframe_time: f64,
    last_reloc_frame: Option<u64>,
    /// Frames a relocalisation still needs to track before it is trusted (0: none pending).
    confirming: u32,
    frames: u64,
    initial_world_from_camera: Isometry3<f64>,
    local_keyframes: Vec<KeyFrameId>,
    recent_points: Vec<PointId>,
    last_good_centre: Option<Point3<f64>>,
    kps: Vec<KeyPoint>,
    descs: Vec<Descriptor>,
    scratch: Vec<u32>,
    last_sigma: f64,
    /// Consecutive tracked frames whose position σ exceeded the bound (see
    /// `sigma_alarm_frames`).
    poorly_determined: u32,
    last_good_time: Option<f64>,
    /// Positions of the last frame's inlier map points, gathered at the end of `track` while
    /// the map is hot in cache: the encoder reads them every period, and a map lookup per
    /// tracked point there costs it a cache miss each.
    tracked_positions: Vec<Point3<f64>>,
    /// The keyframe whose fusion, local BA and culling `refine_map` has still to do.
    pending_refinement: Option<KeyFrameId>,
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
            last_keyframe_time: 0.0,
            last_reloc_frame: None,
            confirming: 0,
            frames: 0,
            initial_world_from_camera: Isometry3::identity(),
            local_keyframes: Vec::new(),
            recent_points: Vec::new(),
            last_good_centre: None,
            kps: Vec::new(),
            descs: Vec::new(),
            scratch: Vec::new(),
            last_sigma: f64::INFINITY,
            poorly_determined: 0,
            tracked_positions: Vec::new(),
            last_good_time: None,
            pending_refinement: None,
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

    /// The map as the last `track` left it: a new keyframe's fusion, local BA and culling are
    /// in it once `refine_map` (or the next `track`) has run.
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

    /// Whether the current pose is within the robot's reach of the last frame's (true when
    /// the last frame was not tracked: relocalisation has its own bound).
    fn reachable_from_last_frame(&self) -> bool {
        let (Some(current), Some(last)) = (self.current.as_ref(), self.last.as_ref()) else { return true };
        let (Some(now), Some(before)) = (current.camera_from_world, last.camera_from_world) else { return true };
        let moved = (now.inverse() * Point3::origin() - before.inverse() * Point3::origin()).norm();
        let dt = (current.timestamp - last.timestamp).abs();
        moved <= self.config.max_speed_mps * dt + self.config.frame_jump_slack_m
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
    pub fn track(&mut self, gray: &GrayImage, depth_m: &[f32], timestamp: f64) -> Result<TrackingResult, SlamError> {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        if gray.width != w || gray.height != h || gray.data.len() != w * h {
            return Err(SlamError::ImageSize { got_width: gray.width, got_height: gray.height, width: w, height: h });
        }
        if depth_m.len() != w * h {
            return Err(SlamError::DepthSize { got: depth_m.len(), need: w * h });
        }
        let t0 = Instant::now();
        self.extractor.extract(gray, &mut self.kps, &mut self.descs);
        let extract_ms = ms(t0);
        let (keypoints, descriptors) = (std::mem::take(&mut self.kps), std::mem::take(&mut self.descs));
        let mut result = self.track_features(keypoints, descriptors, depth_m, timestamp);
        result.times.extract_ms = extract_ms;
        Ok(result)
    }

    /// Everything after feature extraction: localise the frame (initialise, track or
    /// relocalise), grow the map, update the motion model. Separate from `track` so that the
    /// stages can be tested on constructed features.
    fn track_features(
        &mut self,
        keypoints: Vec<KeyPoint>,
        descriptors: Vec<Descriptor>,
        depth_m: &[f32],
        timestamp: f64,
    ) -> TrackingResult {
        let mut times = StageTimes::default();
        let t = Instant::now();
        if self.refine_map() {
            times.refine_ms = ms(t);
        }
        let id = self.frames;
        self.frames += 1;
        // The previous frame becomes the motion model's last frame (moved, not copied).
        if let Some(previous) = self.current.take() {
            self.last = Some(previous);
        }
        self.current = Some(Frame::new(id, timestamp, &self.camera, keypoints, descriptors, depth_m));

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
                ok && self.track_local_map(&mut times) && self.reachable_from_last_frame()
            }
            TrackingState::Lost => {
                relocalised = self.relocalise(&mut times);
                relocalised && self.track_local_map(&mut times)
            }
        };
        let relocalised = relocalised && ok;
        if relocalised {
            self.last_reloc_frame = Some(id);
            self.confirming = self.config.reloc_confirm_frames;
        } else if ok && self.confirming > 0 {
            self.confirming -= 1;
        } else if !ok {
            self.confirming = 0;
        }
        if self.state != TrackingState::NotInitialised || ok {
            self.state = if ok { TrackingState::Ok } else { TrackingState::Lost };
        }
        // Tracked, and not a relocalisation still to be confirmed: the pose is trusted.
        let trusted = ok && self.confirming == 0;
        if trusted && !keyframe_inserted {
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
        if trusted && let Some(p) = pose {
            self.last_good_centre = Some(p.inverse() * Point3::origin());
            self.last_good_time = Some(timestamp);
        }
        self.gather_tracked_positions();
        let tracked = self.current.as_ref().map(inliers).unwrap_or(0);
        let keypoints = self.current.as_ref().map(|f| f.len()).unwrap_or(0);
        let keypoints_with_depth = self.current.as_ref().map_or(0, |f| f.depth.iter().filter(|&&d| d > 0.0).count());
        // A frame that was not tracked must not seed the next motion model.
        if !ok && let Some(f) = self.current.as_mut() {
            f.camera_from_world = None;
        }
        TrackingResult {
            // A relocalisation being confirmed is reported as still lost.
            state: if self.state == TrackingState::Ok && !trusted { TrackingState::Lost } else { self.state },
            world_from_camera: if trusted { pose.map(|p| p.inverse()) } else { None },
            tracked,
            position_sigma_m: self.last_sigma,
            keypoints,
            keypoints_with_depth,
            // Reported when the relocalisation is confirmed: the first trusted frame after it.
            relocalised: trusted
                && self.last_reloc_frame.is_some_and(|r| id == r + u64::from(self.config.reloc_confirm_frames)),
            keyframe_inserted,
            times,
        }
    }

    fn initialise(&mut self) -> bool {
        let Some(frame) = self.current.as_mut() else { return false };
        let with_depth = frame.depth.iter().filter(|d| **d > 0.0).count();
        if frame.len() < self.config.min_init_features || with_depth < self.config.min_init_points {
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

#[cfg(test)]
mod tests;

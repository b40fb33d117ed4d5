//! `slamnav-sim slam-check`: SLAM on a world's tour, every Ok pose against the truth.
//!
//! The tour is driven as `record` drives it (30 Hz, the world's `[tour]` or a waypoint file)
//! and tracked in memory by the runtime's own tracker, so a world, a resolution and a noise
//! seed are checked in seconds, without writing a dataset. What it reports is what the method
//! needs of SLAM: not how often it says Ok, but how often Ok is wrong.

use crate::SimError;
use crate::commands::record::{CAMERA_RATE_HZ, PathSource};
use crate::tour::{TourDrive, TourFollower, read_waypoints};
use serde::Serialize;
use slamnav_slam::image::GrayImage;
use slamnav_slam::metrics::{AccuracyCheck, AccuracyReport, FrameVerdict};
use slamnav_slam::timing::{SequenceTimer, SequenceTimes};
use slamnav_slam::{Tracker, TrackerConfig, TrackingState};
use slamnav_world::{CameraConfig, Renderer, RobotConfig, World};

/// One tour's settings.
pub struct SlamCheckOptions {
    pub frames: usize,
    pub path: PathSource,
    /// Seed of the depth noise.
    pub seed: u64,
    pub camera: CameraConfig,
    pub robot: RobotConfig,
    pub drive: TourDrive,
    /// The tracker's settings (default: `TrackerConfig::for_image` of the camera's width, with the
    /// tour's speed as the robot's top speed).
    pub tracker: Option<TrackerConfig>,
    /// Write one line per frame here (CSV: frame, state, keypoints, keypoints with depth,
    /// tracked, position σ, error against the truth, relocalised, keyframe).
    pub frames_out: Option<std::path::PathBuf>,
}

/// One tour's figures.
#[derive(Debug, Clone, Serialize)]
pub struct SlamCheckReport {
    pub world: String,
    pub width: u32,
    pub height: u32,
    pub seed: u64,
    #[serde(flatten)]
    pub accuracy: AccuracyReport,
    pub keyframes: usize,
    pub map_points: usize,
    /// Tracking and map refinement times, each refinement run after its frame's pose is out
    /// as the robot's loop runs it.
    #[serde(flatten)]
    pub times: SequenceTimes,
}

/// `TrackerConfig::for_image(width)` with the keys of a TOML text over it (any subset of the
/// tracker's settings, tables as in `TrackerConfig`), so that one setting can be tried at a
/// time against the defaults of that image size.
pub fn tracker_config(width: u32, overrides: &str, origin: &str) -> Result<TrackerConfig, SimError> {
    let base = toml::Value::try_from(TrackerConfig::for_image(width))
        .map_err(|e| SimError::Invalid(format!("tracker defaults: {e}")))?;
    let over: toml::Value = toml::from_str(overrides).map_err(|e| SimError::Invalid(format!("{origin}: {e}")))?;
    fn merge(base: &mut toml::Value, over: toml::Value) {
        match (base, over) {
            (toml::Value::Table(b), toml::Value::Table(o)) => {
                for (k, v) in o {
                    match b.get_mut(&k) {
                        Some(slot) => merge(slot, v),
                        None => {
                            b.insert(k, v);
                        }
                    }
                }
            }
            (slot, v) => *slot = v,
        }
    }
    let mut merged = base;
    merge(&mut merged, over);
    merged.try_into().map_err(|e| SimError::Invalid(format!("{origin}: {e}")))
}

pub fn run(world: &World, opts: &SlamCheckOptions) -> Result<SlamCheckReport, SimError> {
    let (points, closed) = match &opts.path {
        PathSource::Loop => world
            .tour
            .clone()
            .ok_or_else(|| SimError::Invalid(format!("world '{}' has no [tour]; pass --path FILE", world.name)))?,
        PathSource::File(p) => (read_waypoints(p)?, false),
    };
    let mut camera = opts.camera;
    camera.noise_seed = opts.seed;
    let mut renderer = Renderer::new(camera);
    let mut img = renderer.new_image();
    let pinhole = slamnav_runtime::io::source::sim::pinhole_of(&camera);
    // The tour's speed is the robot's top speed (the relocalisation's reach).
    let config = opts.tracker.unwrap_or_else(|| TrackerConfig {
        max_speed_mps: opts.drive.linear_mps,
        ..TrackerConfig::for_image(pinhole.width)
    });
    let mut tracker = Tracker::new(pinhole, config);
    let mut follower = TourFollower::new(points, closed, opts.robot, opts.drive);
    let (w, h) = (img.width as usize, img.height as usize);
    let mut gray = GrayImage::new(w, h);
    let mut depth = vec![0.0f32; w * h];
    let dt = 1.0 / CAMERA_RATE_HZ;
    let mut check = AccuracyCheck::new();
    let mut timer = SequenceTimer::with_capacity(opts.frames);
    let mut lines =
        String::from("frame,state,keypoints,keypoints_with_depth,tracked,sigma_m,error_m,relocalised,keyframe\n");
    for i in 0..opts.frames {
        if i > 0 {
            follower.step(world, dt)?;
            if follower.finished() {
                break;
            }
        }
        let truth = follower.robot.world_from_camera(world);
        renderer.render(world, &truth, i as u64, &mut img);
        gray.data.copy_from_slice(&img.gray);
        for (d, mm) in depth.iter_mut().zip(&img.depth_mm) {
            *d = f32::from(*mm) / 1000.0;
        }
        if tracker.state() == TrackingState::NotInitialised {
            tracker.set_initial_pose(truth);
        }
        let r = timer
            .track(&mut tracker, &gray, &depth, i as f64 * dt)
            .map_err(|e| SimError::Invalid(format!("tracking frame {i}: {e}")))?;
        if opts.frames_out.is_some() {
            let error =
                r.world_from_camera.map_or(f64::NAN, |p| (p.translation.vector - truth.translation.vector).norm());
            lines.push_str(&format!(
                "{i},{},{},{},{},{:.5},{error:.4},{},{}\n",
                r.state.name(),
                r.keypoints,
                r.keypoints_with_depth,
                r.tracked,
                r.position_sigma_m,
                u8::from(r.relocalised),
                u8::from(r.keyframe_inserted)
            ));
        }
        check.push(&FrameVerdict {
            estimate: r.world_from_camera.filter(|_| r.state == TrackingState::Ok),
            truth: Some(truth),
            lost: r.state == TrackingState::Lost,
            relocalised: r.relocalised,
        });
    }
    if let Some(path) = &opts.frames_out {
        std::fs::write(path, lines).map_err(|source| SimError::Io { path: path.display().to_string(), source })?;
    }
    Ok(SlamCheckReport {
        world: world.name.clone(),
        width: camera.intrinsics.width,
        height: camera.intrinsics.height,
        seed: opts.seed,
        accuracy: check.report(),
        keyframes: tracker.map().keyframes.len(),
        map_points: tracker.map().points().len(),
        times: timer.summary(),
    })
}

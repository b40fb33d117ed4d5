//! `slamnav-sim record`: a scripted drive written as a TUM RGB-D sequence.

use crate::SimError;
use crate::mapview::MapView;
use crate::tour::{TourDrive, TourFollower, read_waypoints};
use nalgebra::Point2;
use serde::Serialize;
use slamnav_runtime::dataset::tum::TumWriter;
use slamnav_world::{CameraConfig, Renderer, RobotConfig, World};
use std::path::{Path, PathBuf};

/// Frame rate of the Xtion, Hz.
pub const CAMERA_RATE_HZ: f64 = 30.0;

/// Which path the recording robot drives.
#[derive(Debug, Clone)]
pub enum PathSource {
    /// The world's own `[tour]`.
    Loop,
    /// Waypoints from a file.
    File(PathBuf),
}

#[derive(Debug, Clone, Serialize)]
pub struct RecordReport {
    pub world: String,
    pub frames: usize,
    pub duration_s: f64,
    pub path_length_m: f64,
    pub out: String,
}

pub struct RecordOptions {
    pub frames: usize,
    pub path: PathSource,
    pub seed: u64,
    pub camera: CameraConfig,
    pub robot: RobotConfig,
    pub drive: TourDrive,
}

pub fn run(world: &World, opts: &RecordOptions, out: &Path) -> Result<RecordReport, SimError> {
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
    let mut follower = TourFollower::new(points, closed, opts.robot, opts.drive);
    let description =
        format!("slamnav-sim record: world {} seed {} ({}x{})", world.name, opts.seed, img.width, img.height);
    let mut writer = TumWriter::create(out, &description)?;
    let dt = 1.0 / CAMERA_RATE_HZ;
    let mut trail: Vec<Point2<f64>> = Vec::with_capacity(opts.frames);
    let mut length = 0.0;
    for i in 0..opts.frames {
        if i > 0 {
            let before = follower.robot.position();
            follower.step(world, dt)?;
            length += (follower.robot.position() - before).norm();
            if follower.finished() {
                break;
            }
        }
        let pose = follower.robot.world_from_camera(world);
        renderer.render(world, &pose, i as u64, &mut img);
        writer.push(i as f64 * dt, img.width, img.height, &img.rgb, &img.depth_mm, &pose)?;
        trail.push(follower.robot.position());
    }
    let frames = writer.frames();
    writer.finish()?;
    std::fs::write(out.join("camera.toml"), camera_toml(&camera, world))
        .map_err(|source| SimError::Io { path: out.join("camera.toml").display().to_string(), source })?;
    let mut map = MapView::new(world)?;
    map.polyline(&trail, [220, 60, 40, 255], 2.0);
    map.save(&out.join("map.png"))?;
    Ok(RecordReport {
        world: world.name.clone(),
        frames,
        duration_s: frames.saturating_sub(1) as f64 * dt,
        path_length_m: length,
        out: out.display().to_string(),
    })
}

/// The intrinsics file that travels with a sequence (read by `slamnav-runtime slam`).
fn camera_toml(camera: &CameraConfig, world: &World) -> String {
    let k = &camera.intrinsics;
    let d = &camera.depth;
    format!(
        "# Camera of this sequence (pinhole, no distortion). Depth PNGs: value = metres x depth_factor.\n\
         world = \"{}\"\nrate_hz = {CAMERA_RATE_HZ}\ndepth_factor = 5000.0\n\n\
         [intrinsics]\nwidth = {}\nheight = {}\nfx = {:.6}\nfy = {:.6}\ncx = {:.6}\ncy = {:.6}\n\n\
         [depth]\nmin_m = {}\nmax_m = {}\nbaseline_m = {}\nfocal_px = {:.6}\nsubpixel = {}\ndisparity_sigma_px = {}\n",
        world.name,
        k.width,
        k.height,
        k.fx,
        k.fy,
        k.cx,
        k.cy,
        d.min_m,
        d.max_m,
        d.baseline_m,
        d.focal_px,
        d.subpixel,
        d.disparity_sigma_px
    )
}

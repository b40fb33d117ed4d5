//! `slamnav-sim render`: one RGB-D frame and a top-down map of where it was taken.

use crate::SimError;
use crate::commands::median;
use crate::mapview::MapView;
use nalgebra::Isometry2;
use serde::Serialize;
use slamnav_runtime::dataset::png_io;
use slamnav_world::{CameraConfig, DiffDrive, Renderer, RobotConfig, World};
use std::path::Path;
use std::time::Instant;

/// Timed renders per call; the reported time is their median.
const TIMED_RENDERS: usize = 7;

#[derive(Debug, Clone, Serialize)]
pub struct RenderReport {
    pub world: String,
    pub width: u32,
    pub height: u32,
    pub render_ms: f64,
    pub valid_depth_fraction: f64,
    pub in_collision: bool,
}

pub fn run(
    world: &World,
    pose: Isometry2<f64>,
    camera: CameraConfig,
    robot: RobotConfig,
    out: &Path,
) -> Result<RenderReport, SimError> {
    std::fs::create_dir_all(out).map_err(|source| SimError::Io { path: out.display().to_string(), source })?;
    let robot = DiffDrive::new(robot, pose);
    let cam_pose = robot.world_from_camera(world);
    let mut renderer = Renderer::new(camera);
    let mut img = renderer.new_image();
    renderer.render(world, &cam_pose, 0, &mut img);
    let mut times = Vec::with_capacity(TIMED_RENDERS);
    for _ in 0..TIMED_RENDERS {
        let t = Instant::now();
        renderer.render(world, &cam_pose, 0, &mut img);
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let (w, h) = (img.width, img.height);
    png_io::write_rgb8(&out.join("rgb.png"), w, h, &img.rgb)?;
    png_io::write_gray16(&out.join("depth.png"), w, h, &img.depth_mm)?;
    let mut map = MapView::new(world)?;
    map.robot(&pose, robot.config.radius_m, camera.intrinsics.hfov_rad(), [220, 60, 40, 255]);
    map.save(&out.join("map.png"))?;
    Ok(RenderReport {
        world: world.name.clone(),
        width: w,
        height: h,
        render_ms: median(&mut times),
        valid_depth_fraction: img.valid_depth_fraction(),
        in_collision: robot.in_collision(world, &pose),
    })
}

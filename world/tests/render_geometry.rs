//! The renderer against analytic geometry.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

mod common;

use nalgebra::{Isometry2, Point2, Point3, Vector2};
use slamnav_world::robot::se2_to_se3;
use slamnav_world::{CameraConfig, DepthModel, DiffDrive, Renderer, RobotConfig, load_world};

const H_CAM: f64 = 0.45;

fn camera_at(x: f64, y: f64, yaw: f64) -> nalgebra::Isometry3<f64> {
    se2_to_se3(&Isometry2::new(Vector2::new(x, y), yaw)) * RobotConfig::default().robot_from_camera(H_CAM)
}

/// A wall 3 m ahead (plane x = 3) seen at 20° off its normal: depth along the optical axis
/// is 3 / (cos θ + x_n sin θ) for column u with x_n = (u − cx)/fx.
#[test]
fn wall_depth_matches_analytic_value_within_noise_model() {
    let world = common::hall(
        r#"
[[walls]]
start = [3.0, 8.0]
end = [3.0, -8.0]
surface = "wall"
"#,
    );
    let yaw = 20f64.to_radians();
    for model in [DepthModel::ideal(), DepthModel::default()] {
        let camera = CameraConfig { depth: model, ..CameraConfig::xtion(640, 480) };
        let k = camera.intrinsics;
        let mut r = Renderer::new(camera);
        let mut img = r.new_image();
        r.render(&world, &camera_at(0.0, 0.0, yaw), 7, &mut img);
        let mut checked = 0;
        let mut sum_err = 0.0;
        for u in (0..k.width).step_by(7) {
            let xn = (u as f64 - k.cx) / k.fx;
            let z = 3.0 / (yaw.cos() + xn * yaw.sin());
            if z > model.max_m - 4.0 * model.sigma_m(model.max_m) - model.quantum_m(model.max_m) {
                continue; // noise may legitimately push it out of range
            }
            // rows well inside the wall (between floor line and 2.0 m height)
            let v_top = (k.cy + k.fy * (H_CAM - 2.0) / z).ceil().max(0.0) as u32;
            let v_bot = (k.cy + k.fy * H_CAM / z).floor().min(k.height as f64 - 1.0) as u32;
            for v in (v_top..v_bot).step_by(5) {
                let d = img.depth_mm[(v * k.width + u) as usize];
                assert_ne!(d, 0, "wall at {z:.3} m is inside the valid range (u {u}, v {v})");
                let err = d as f64 / 1000.0 - z;
                let bound = if model == DepthModel::ideal() {
                    0.0006
                } else {
                    4.0 * model.sigma_m(z) + model.quantum_m(z) + 0.0006
                };
                assert!(err.abs() <= bound, "u {u} v {v}: depth {d} mm vs analytic {:.1} mm", z * 1000.0);
                sum_err += err;
                checked += 1;
            }
        }
        assert!(checked > 500, "checked {checked} pixels");
        // Noise is zero-mean: the average error over many pixels is far below one σ at 3 m.
        assert!((sum_err / checked as f64).abs() < 0.004, "mean error {}", sum_err / checked as f64);
    }
}

/// The top-left corner of a box whose front face is perpendicular to the optical axis lands
/// exactly between the analytic pixel's neighbours.
#[test]
fn box_corner_projects_to_analytic_pixel() {
    let world = common::hall(
        r#"
[surfaces.crate]
kind = "abstract"
[[boxes]]
rect = { centre = [2.4, 0.0], size = [0.8, 1.0] }
height_m = 0.3
surface = "crate"
"#,
    );
    let camera = CameraConfig { depth: DepthModel::ideal(), ..CameraConfig::xtion(640, 480) };
    let k = camera.intrinsics;
    let mut r = Renderer::new(camera);
    let mut img = r.new_image();
    r.render(&world, &camera_at(0.0, 0.0, 0.0), 0, &mut img);
    // Front face at x = 2.0; its left top corner is world (2.0, 0.5, 0.3): camera X = −0.5
    // (optical x points to the robot's right), Y = 0.45 − 0.3 = 0.15 (down), Z = 2.0.
    let (u, v) = (k.cx + k.fx * (-0.5 / 2.0), k.cy + k.fy * (0.15 / 2.0));
    let depth = |uu: f64, vv: f64| img.depth_mm[(vv as u32 * k.width + uu as u32) as usize];
    let (ui, uo) = (u.ceil(), u.floor());
    let (vi, vo) = (v.ceil(), v.floor());
    assert_eq!(depth(ui, vi), 2000, "first pixel inside the corner sees the front face");
    assert_eq!(depth(ui + 5.0, vi + 5.0), 2000);
    assert_ne!(depth(uo, vi + 5.0), 2000, "pixel left of the corner misses the box");
    let above = depth(ui + 5.0, vo);
    assert!(above > 2000 && above < 2800, "pixel above the front edge sees the box top: {above}");
}

/// Back-projecting rendered depth with the ground-truth camera pose lands on the geometry.
#[test]
fn rendered_pixels_back_project_onto_the_world() {
    let world = load_world("gallery").expect("gallery ships");
    let camera = CameraConfig { depth: DepthModel::ideal(), ..CameraConfig::xtion(320, 240) };
    let k = camera.intrinsics;
    let mut r = Renderer::new(camera);
    let mut img = r.new_image();
    let robot = RobotConfig::default();
    let poses = [(1.2, 1.0, 0.3), (3.8, 3.0, 2.5), (1.5, 2.8, -1.2), (3.9, 1.3, 1.9)];
    for &(x, y, yaw) in &poses {
        let drive = DiffDrive::new(robot, Isometry2::new(Vector2::new(x, y), yaw));
        let pose = drive.world_from_camera(&world);
        r.render(&world, &pose, 0, &mut img);
        let mut checked = 0;
        for v in (0..k.height).step_by(4) {
            for u in (0..k.width).step_by(4) {
                let d = img.depth_mm[(v * k.width + u) as usize];
                if d == 0 {
                    continue;
                }
                let z = d as f64 / 1000.0;
                let p_cam = Point3::new(z * (u as f64 - k.cx) / k.fx, z * (v as f64 - k.cy) / k.fy, z);
                let p = pose * p_cam;
                let on_plane = p.z.abs() < 0.01 || (p.z - world.ceiling_height_m).abs() < 0.01;
                let q = Point2::new(p.x, p.y);
                let near_wall = world.clearance(&q) < 0.01;
                let on_box_top = world.furniture.iter().any(|f| (p.z - f.height_m).abs() < 0.01);
                assert!(
                    on_plane || near_wall || on_box_top,
                    "pose {x},{y},{yaw} pixel ({u},{v}) depth {d} mm back-projects to {p} off all geometry"
                );
                checked += 1;
            }
        }
        assert!(checked > 2000, "checked {checked}");
    }
}

#[test]
fn same_seed_same_bytes_and_noise_varies_per_frame() {
    let world = load_world("gallery").expect("gallery ships");
    let pose = camera_at(2.0, 2.0, 0.7);
    let mut a = Renderer::new(CameraConfig::xtion(320, 240));
    let mut b = Renderer::new(CameraConfig::xtion(320, 240));
    let (mut ia, mut ib) = (a.new_image(), b.new_image());
    a.render(&world, &pose, 3, &mut ia);
    b.render(&world, &pose, 3, &mut ib);
    assert_eq!(ia, ib, "same pose and frame index render identical bytes");
    b.render(&world, &pose, 4, &mut ib);
    assert_eq!(ia.rgb, ib.rgb, "colour has no per-frame noise");
    assert_ne!(ia.depth_mm, ib.depth_mm, "depth noise differs from frame to frame");
    let other_seed = CameraConfig { noise_seed: 99, ..CameraConfig::xtion(320, 240) };
    let mut c = Renderer::new(other_seed);
    let mut ic = c.new_image();
    c.render(&world, &pose, 3, &mut ic);
    assert_ne!(ia.depth_mm, ic.depth_mm, "the camera's noise seed changes the noise");
}

#[test]
fn depth_outside_valid_range_is_zero() {
    let world = common::hall("");
    let camera = CameraConfig { depth: DepthModel::ideal(), ..CameraConfig::xtion(160, 120) };
    let mut r = Renderer::new(camera);
    let mut img = r.new_image();
    // Looking across the 20 m hall: the far wall is beyond 4 m, so the horizon rows are invalid,
    // while the floor just ahead (z ≥ 0.5 m) is valid.
    r.render(&world, &camera_at(0.0, 0.0, 0.0), 0, &mut img);
    let k = r.intrinsics();
    let mid = (k.height / 2) as usize * k.width as usize + k.width as usize / 2;
    assert_eq!(img.depth_mm[mid], 0);
    let bottom = (k.height as usize - 1) * k.width as usize + k.width as usize / 2;
    assert!(img.depth_mm[bottom] >= 500 && img.depth_mm[bottom] < 1500, "{}", img.depth_mm[bottom]);
    assert!(img.depth_mm.iter().all(|&d| d == 0 || (500..=4000).contains(&d)));
}

//! A wider camera cropped to the policy's view sees what the policy's camera sees: the
//! simulator renders the same poses through the paper's 58° camera at 320 × 240 and through a
//! 69° (RealSense D435 colour, OAK-D class) and an 87° (D435 depth class) camera at 640 × 480,
//! and the runtime's crop (`io::source::crop`) turns the wide frames into the policy's.
//!
//! Tolerances, for noise-free depth (the geometry, not the noise draw, is compared):
//! - colour: mean absolute difference ≤ 3 grey levels of 255 (measured ≤ 1.4: resampling a finer render);
//! - depth: ≥ 97 % of the pixels valid in both agree within 2 cm (measured 97.4–99.7 %);
//! - the observation's depth pseudo-scan (eq. 5, the part of the state the image decides
//!   without SLAM): every value within 0.01 of the 58° camera's (measured ≤ 0.003).

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use nalgebra::{Isometry2, Point3, Vector2};
use slamnav_runtime::encode::{Encoder, EncoderInput, ObservationSpec};
use slamnav_runtime::io::source::crop::{FovCrop, hfov_deg};
use slamnav_runtime::io::source::sim::pinhole_of;
use slamnav_slam::image::GrayImage;
use slamnav_world::{CameraConfig, DepthModel, RobotConfig, SimRobot, World, load_world};

const POLICY_SIZE: (u32, u32) = (320, 240);
const WIDE_SIZE: (u32, u32) = (640, 480);
const GRAY_MEAN_TOLERANCE: f64 = 3.0;
const DEPTH_AGREE_M: f32 = 0.02;
const DEPTH_AGREE_FRACTION: f64 = 0.97;
const SCAN_TOLERANCE: f32 = 0.01;

fn ideal(mut camera: CameraConfig) -> CameraConfig {
    camera.depth = DepthModel::ideal();
    camera
}

/// One frame at `start` through `camera` (gray, depth).
fn frame(world: &World, camera: CameraConfig, start: [f64; 3]) -> (GrayImage, Vec<f32>) {
    let pose = Isometry2::new(Vector2::new(start[0], start[1]), start[2]);
    let mut robot = SimRobot::new(world.clone(), camera, RobotConfig::default(), pose, 7);
    let k = camera.intrinsics;
    let mut gray = GrayImage::new(k.width as usize, k.height as usize);
    gray.data.copy_from_slice(&robot.render().gray);
    let mut depth = vec![0.0; k.pixel_count()];
    robot.depth_m(&mut depth);
    (gray, depth)
}

/// The observation with no map (only the image decides it: the pseudo-scan and the goal).
fn observation(spec: ObservationSpec, depth: &[f32], width: usize, height: usize) -> Vec<f32> {
    let mut encoder = Encoder::new(spec).unwrap();
    let mut out = vec![0.0; encoder.dims()];
    let none: [Point3<f64>; 0] = [];
    encoder
        .encode(
            EncoderInput {
                world_from_robot: nalgebra::Isometry3::identity(),
                goal: Point3::new(2.0, 1.0, 0.0),
                tracked: none.iter(),
                map: none.iter(),
                depth_m: depth,
                depth_width: width,
                depth_height: height,
                last_command: (0.0, 0.0),
            },
            &mut out,
        )
        .unwrap();
    out
}

fn compare(world: &World, wide_hfov: f64, starts: &[[f64; 3]]) {
    let policy = ideal(CameraConfig::xtion(POLICY_SIZE.0, POLICY_SIZE.1));
    let wide = ideal(CameraConfig::from_hfov(WIDE_SIZE.0, WIDE_SIZE.1, wide_hfov));
    let spec = ObservationSpec::paper(12);
    let crop = FovCrop::for_policy(&pinhole_of(&wide), spec.camera_hfov_deg, Some(POLICY_SIZE)).unwrap().unwrap();
    let out = crop.output();
    assert_eq!((out.width, out.height), POLICY_SIZE);
    assert!((hfov_deg(out) - 58.0).abs() < 1e-9);
    let (mut gray_c, mut depth_c) = (GrayImage::new(1, 1), Vec::new());
    for start in starts {
        let (gray_p, depth_p) = frame(world, policy, *start);
        let (gray_w, depth_w) = frame(world, wide, *start);
        crop.apply(&gray_w, &depth_w, &mut gray_c, &mut depth_c);
        let n = gray_p.data.len() as f64;
        let gray_mad = gray_p.data.iter().zip(&gray_c.data).map(|(&a, &b)| f64::from(a.abs_diff(b))).sum::<f64>() / n;
        let both: Vec<f32> =
            depth_p.iter().zip(&depth_c).filter(|(a, b)| **a > 0.0 && **b > 0.0).map(|(a, b)| (a - b).abs()).collect();
        let agree = both.iter().filter(|&&d| d <= DEPTH_AGREE_M).count() as f64 / both.len().max(1) as f64;
        let (w, h) = (POLICY_SIZE.0 as usize, POLICY_SIZE.1 as usize);
        let obs_p = observation(spec, &depth_p, w, h);
        let obs_c = observation(spec, &depth_c, w, h);
        let scan_diff = obs_p.iter().zip(&obs_c).map(|(a, b)| (a - b).abs()).fold(0.0_f32, f32::max);
        println!(
            "{} at {start:?}, {wide_hfov}°: grey MAD {gray_mad:.2}, depth agree {:.1} % of {}, observation max diff {scan_diff:.3}",
            world.name,
            100.0 * agree,
            both.len()
        );
        assert!(gray_mad <= GRAY_MEAN_TOLERANCE, "{start:?}: grey MAD {gray_mad:.2}");
        assert!(both.len() as f64 > 0.5 * n, "{start:?}: too few valid depths to compare ({})", both.len());
        assert!(agree >= DEPTH_AGREE_FRACTION, "{start:?}: depth agrees on {:.1} %", 100.0 * agree);
        assert!(scan_diff <= SCAN_TOLERANCE, "{start:?}: observation differs by {scan_diff}");
    }
}

/// The first starts of the world's evaluation set: where the policy is evaluated from.
fn starts(world: &World, count: usize) -> Vec<[f64; 3]> {
    let set = slamnav_sim::episodes::resolve(world, None, slamnav_sim::episodes::Split::Evaluation).unwrap();
    set.episodes.iter().take(count).map(|e| e.start).collect()
}

#[test]
fn a_69_degree_camera_cropped_sees_what_the_58_degree_camera_sees() {
    let world = load_world("env1").unwrap();
    compare(&world, 69.0, &starts(&world, 6));
}

#[test]
fn an_87_degree_camera_cropped_sees_what_the_58_degree_camera_sees() {
    let world = load_world("env1").unwrap();
    compare(&world, 87.0, &starts(&world, 6));
}

#[test]
fn an_environment_through_a_69_degree_camera_tracks_and_observes_like_the_policy_camera() {
    use slamnav_sim::mdp::env::NavEnv;
    let world = load_world("env1").unwrap();
    let set = slamnav_sim::episodes::resolve(&world, None, slamnav_sim::episodes::Split::Evaluation).unwrap();
    let policy = CameraConfig::xtion(POLICY_SIZE.0, POLICY_SIZE.1);
    let mut narrow = NavEnv::method_default(world.clone(), policy).unwrap();
    let mut wide = NavEnv::method_default(world, policy)
        .unwrap()
        .through_wider_camera(CameraConfig::from_hfov(WIDE_SIZE.0, WIDE_SIZE.1, 69.0))
        .unwrap();
    let episode = &set.episodes[0];
    let (o_n, o_w) = (narrow.reset(episode).to_vec(), wide.reset(episode).to_vec());
    assert_eq!(o_n.len(), o_w.len());
    // A few slow straight periods: both track, and the cropped camera's pose is as good.
    for _ in 0..10 {
        let (a, b) = (narrow.step([-0.5, 0.0]), wide.step([-0.5, 0.0]));
        println!("58°: {:?}\n69°: {:?}", a.info, b.info);
        let (Some(e_n), Some(e_w)) = (a.info.ate_m, b.info.ate_m) else {
            panic!("lost: {:?} vs {:?}", a.info, b.info);
        };
        assert!(e_n < 0.05 && e_w < 0.05, "pose error {e_n} vs {e_w}");
        if a.terminated || b.terminated {
            break;
        }
    }
}

#[test]
fn a_narrower_camera_than_the_policy_is_refused_by_the_environment() {
    use slamnav_sim::mdp::env::NavEnv;
    let world = load_world("env1").unwrap();
    let policy = CameraConfig::xtion(POLICY_SIZE.0, POLICY_SIZE.1);
    let e = NavEnv::method_default(world, policy)
        .unwrap()
        .through_wider_camera(CameraConfig::from_hfov(640, 480, 50.0))
        .err()
        .unwrap();
    assert!(e.to_string().contains("50.0° camera for a 58.0° policy"), "{e}");
}

//! The tracker on rendered worlds: accuracy, loss on textureless walls, relocalisation,
//! determinism, bounded maps and bad input.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

mod common;

use nalgebra::{Isometry2, Isometry3, Vector2};
use slamnav_slam::image::GrayImage;
use slamnav_slam::map::MapLimits;
use slamnav_slam::{PinholeCamera, RelocSolver, Tracker, TrackerConfig, TrackingResult, TrackingState};
use slamnav_world::{CameraConfig, DiffDrive, Renderer, RobotConfig, World, load_world};

const DT: f64 = 1.0 / 30.0;

struct Rig {
    world: World,
    renderer: Renderer,
    robot: DiffDrive,
    camera: PinholeCamera,
    frame: u64,
}

impl Rig {
    fn new(world: &str, x: f64, y: f64, yaw: f64) -> Self {
        Self::with_size(world, x, y, yaw, 320)
    }

    fn with_size(world: &str, x: f64, y: f64, yaw: f64, width: u32) -> Self {
        Self::with_seed(world, x, y, yaw, width, 0)
    }

    fn with_seed(world: &str, x: f64, y: f64, yaw: f64, width: u32, noise_seed: u64) -> Self {
        let world = load_world(world).expect("shipped world");
        let cfg = CameraConfig { noise_seed, ..CameraConfig::xtion(width, width * 3 / 4) };
        let camera = common::pinhole_of(&cfg);
        let robot = DiffDrive::new(RobotConfig::default(), Isometry2::new(Vector2::new(x, y), yaw));
        Self { world, renderer: Renderer::new(cfg), robot, camera, frame: 0 }
    }

    /// Renders the current view: grey image, depth in metres and the true camera pose.
    fn view(&mut self) -> (GrayImage, Vec<f32>, Isometry3<f64>) {
        let pose = self.robot.world_from_camera(&self.world);
        let mut img = self.renderer.new_image();
        self.renderer.render(&self.world, &pose, self.frame, &mut img);
        self.frame += 1;
        let depth = img.depth_mm.iter().map(|&d| d as f32 / 1000.0).collect();
        let (w, h) = (img.width as usize, img.height as usize);
        (GrayImage::from_vec(w, h, img.gray).expect("size"), depth, pose)
    }

    fn track(&mut self, tracker: &mut Tracker) -> (TrackingResult, Isometry3<f64>) {
        let (gray, depth, pose) = self.view();
        if tracker.state() == TrackingState::NotInitialised {
            tracker.set_initial_pose(pose);
        }
        let r = tracker.track(&gray, &depth, self.frame as f64 * DT).expect("valid frame");
        (r, pose)
    }

    fn drive(&mut self, v: f64, w: f64) {
        assert!(!self.robot.step(&self.world, v, w, DT).collided, "test path collides");
    }
}

fn error_m(r: &TrackingResult, truth: &Isometry3<f64>) -> Option<f64> {
    r.world_from_camera.map(|p| (p.translation.vector - truth.translation.vector).norm())
}

/// A lap of the gallery: never lost, centimetre accuracy. 2 cm at the Xtion's 640 × 480 (the
/// issue's bound, also checked by CI on a recorded 600-frame sequence); 3 cm at the 320 × 240
/// training resolution, where each pixel is twice the angle.
#[test]
fn gallery_lap_is_tracked_accurately() {
    for (width, bound) in [(640u32, 0.02), (320, 0.03)] {
        let mut rig = Rig::with_size("gallery", 1.2, 1.0, 0.0, width);
        let mut tracker = Tracker::new(rig.camera, TrackerConfig::for_image(width));
        let mut sq = 0.0;
        for i in 0..240 {
            if i > 0 {
                // forward along the south wall, then a gentle left arc
                if i < 150 { rig.drive(0.3, 0.0) } else { rig.drive(0.2, 0.4) }
            }
            let (r, truth) = rig.track(&mut tracker);
            assert_eq!(r.state, TrackingState::Ok, "{width} px, frame {i}: tracking lost in the gallery");
            let e = error_m(&r, &truth).expect("pose when Ok");
            sq += e * e;
        }
        let ate = (sq / 240.0).sqrt();
        assert!(ate < bound, "{width} px: ATE RMSE {ate:.4} m");
        assert!(tracker.map().keyframes.len() > 3);
    }
}

/// Turning from a poster wall to a plain corridor (in place at 0.3 rad/s, three times the
/// paper's limit, then driving on): the tracker goes Lost rather than reporting a wrong pose,
/// and whenever it says Ok the pose is within 10 cm.
#[test]
fn plain_corridor_loses_tracking_instead_of_lying() {
    // Three depth-noise realisations: the property must not hinge on one.
    for seed in 0..3 {
        // The living room of env1-harsh (env1 before it became a home-scale flat), facing the
        // poster wall to the south; the turn ends facing its plain corridor.
        let mut rig = Rig::with_seed("env1-harsh", 1.8, 2.9, -std::f64::consts::FRAC_PI_2, 320, seed);
        let mut tracker = Tracker::new(rig.camera, TrackerConfig::for_image(320));
        let mut states = Vec::new();
        for i in 0..460 {
            if i > 0 {
                if i <= 330 { rig.drive(0.0, 0.3) } else { rig.drive(0.15, 0.0) }
            }
            let (r, truth) = rig.track(&mut tracker);
            if let Some(e) = error_m(&r, &truth) {
                assert!(e <= 0.10, "seed {seed}, frame {i}: Ok with {e:.3} m error");
            }
            states.push(r.state);
        }
        assert_eq!(states[0], TrackingState::Ok, "initialises on the posters");
        assert!(states.contains(&TrackingState::Lost), "seed {seed}: a plain corridor wall must lose tracking");
    }
}

/// Blind frames make it Lost; back at a mapped place it relocalises to the right pose, with
/// either hypothesis solver.
#[test]
fn relocalises_on_a_revisited_place() {
    for solver in [RelocSolver::Pnp, RelocSolver::Rigid] {
        relocalises_with(solver);
    }
}

fn relocalises_with(solver: RelocSolver) {
    let mut rig = Rig::new("gallery", 1.2, 1.0, 0.0);
    let mut tracker = Tracker::new(rig.camera, TrackerConfig { reloc_solver: solver, ..TrackerConfig::for_image(320) });
    for i in 0..60 {
        if i > 0 {
            rig.drive(0.3, 0.0);
        }
        assert_eq!(rig.track(&mut tracker).0.state, TrackingState::Ok);
    }
    let blind = GrayImage::new(320, 240);
    let no_depth = vec![0.0f32; 320 * 240];
    for _ in 0..5 {
        let r = tracker.track(&blind, &no_depth, 0.0).expect("valid sizes");
        assert_eq!(r.state, TrackingState::Lost);
        assert!(r.world_from_camera.is_none());
    }
    // Back near the start: a place that is in the map.
    rig.robot = DiffDrive::new(RobotConfig::default(), Isometry2::new(Vector2::new(1.4, 1.05), 0.05));
    let mut relocalised = None;
    for i in 0..10 {
        let (r, truth) = rig.track(&mut tracker);
        if r.relocalised {
            let e = error_m(&r, &truth).expect("pose after relocalisation");
            assert!(e < 0.05, "{solver:?}: relocalised {e:.3} m off");
            relocalised = Some(i);
            break;
        }
    }
    assert!(relocalised.is_some(), "{solver:?}: no relocalisation at a mapped place");
}

#[test]
fn same_input_same_trajectory() {
    let run = || {
        let mut rig = Rig::new("gallery", 1.2, 1.0, 0.0);
        let mut tracker = Tracker::new(rig.camera, TrackerConfig::for_image(320));
        (0..40)
            .map(|i| {
                if i > 0 {
                    rig.drive(0.3, 0.1);
                }
                rig.track(&mut tracker).0.world_from_camera.map(|p| p.to_homogeneous())
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}

/// The robot refines the map after each command (`refine_map` between frames); training leaves
/// it to the next `track`. Both must give the same tour, pose for pose and map for map — and the
/// keyframe's own frame must be answered before its refinement, in both.
#[test]
fn refining_between_frames_or_in_the_next_one_gives_the_same_tour() {
    let run = |between: bool| {
        let mut rig = Rig::new("gallery", 1.2, 1.0, 0.0);
        let mut tracker = Tracker::new(rig.camera, TrackerConfig::for_image(320));
        let mut refined = 0;
        let frames: Vec<_> = (0..150)
            .map(|i| {
                if i > 0 {
                    if i < 90 { rig.drive(0.3, 0.0) } else { rig.drive(0.2, 0.4) }
                }
                let was_pending = tracker.refinement_pending();
                let (r, _) = rig.track(&mut tracker);
                // Left to this frame, the last keyframe's refinement is done first and timed.
                assert_eq!(r.times.refine_ms > 0.0, was_pending, "frame {i}");
                // A later keyframe (not the initial one) leaves its refinement pending.
                assert_eq!(tracker.refinement_pending(), r.keyframe_inserted && i > 0, "frame {i}");
                let tracked: Vec<_> = tracker.tracked_points().map(|p| p.coords).collect();
                if between {
                    refined += usize::from(tracker.refine_map());
                    assert!(!tracker.refinement_pending());
                }
                (r.state, r.world_from_camera.map(|p| p.to_homogeneous()), r.tracked, r.keyframe_inserted, tracked)
            })
            .collect();
        tracker.refine_map();
        let map: Vec<_> = tracker.map_points().map(|p| p.coords).collect();
        (frames, map, refined)
    };
    let (between, between_map, refinements) = run(true);
    let (next, next_map, _) = run(false);
    assert!(refinements >= 3, "the tour makes keyframes to refine: {refinements}");
    assert_eq!(between.len(), next.len());
    for (i, (a, b)) in between.iter().zip(&next).enumerate() {
        assert_eq!(a, b, "frame {i}");
    }
    assert_eq!(between_map, next_map, "the final maps");
}

#[test]
fn map_stays_within_its_limits() {
    let mut rig = Rig::new("gallery", 1.2, 1.0, 0.0);
    let limits = MapLimits { max_keyframes: 8, max_points: 1500 };
    let mut tracker = Tracker::new(rig.camera, TrackerConfig { limits, ..TrackerConfig::for_image(320) });
    for i in 0..200 {
        if i > 0 {
            rig.drive(0.2, 0.5);
        }
        let (result, _) = rig.track(&mut tracker);
        assert!(tracker.map().keyframes.len() <= 8, "frame {i}: {} keyframes", tracker.map().keyframes.len());
        // a keyframe insertion may add its points before the next culling
        assert!(tracker.map().points().len() <= 1500 + 500, "frame {i}: {} points", tracker.map().points().len());
        // The dense position array the encoder reads stays the tree's points through every
        // insertion and eviction.
        let key = |p: &nalgebra::Point3<f64>| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        let mut dense: Vec<_> = tracker.map().positions().iter().map(key).collect();
        let mut tree: Vec<_> = tracker.map().points().values().map(|p| key(p.position())).collect();
        dense.sort_unstable();
        tree.sort_unstable();
        assert_eq!(dense, tree, "frame {i}: dense positions differ from the map's points");
        // The tracked set T the encoder reads is made of stored points, one per inlier at most
        // (gathered inside `track`, so an eviction there cannot leave a stale position).
        let tracked: Vec<_> = tracker.tracked_points().map(key).collect();
        assert!(
            tracked.len() <= result.tracked,
            "frame {i}: {} tracked positions, {} inliers",
            tracked.len(),
            result.tracked
        );
        assert!(
            tracked.iter().all(|k| dense.binary_search(k).is_ok()),
            "frame {i}: a tracked position is not in the map"
        );
        if result.state == TrackingState::Ok {
            assert!(tracked.len() >= 10, "frame {i}: tracking Ok with {} tracked positions", tracked.len());
        }
    }
    assert!(tracker.map_points().count() > 100);
}

#[test]
fn bad_frames_are_errors_or_lost_never_panics() {
    let rig = Rig::new("gallery", 1.2, 1.0, 0.0);
    let mut tracker = Tracker::new(rig.camera, TrackerConfig::for_image(320));
    // size mismatch: an error naming both sizes
    let err = tracker.track(&GrayImage::new(100, 100), &vec![0.0; 10_000], 0.0).unwrap_err().to_string();
    assert!(err.contains("100x100") && err.contains("320x240"), "{err}");
    let err = tracker.track(&GrayImage::new(320, 240), &[1.0; 5], 0.0).unwrap_err().to_string();
    assert!(err.contains("depth"), "{err}");
    // all-zero and NaN depth: no map can start
    let mut rig = Rig::new("gallery", 1.2, 1.0, 0.0);
    let (gray, _, _) = rig.view();
    let r = tracker.track(&gray, &vec![0.0; 320 * 240], 0.0).unwrap();
    assert_eq!(r.state, TrackingState::NotInitialised);
    let r = tracker.track(&gray, &vec![f32::NAN; 320 * 240], 0.0).unwrap();
    assert_eq!(r.state, TrackingState::NotInitialised);
    let r = tracker.track(&gray, &vec![f32::INFINITY; 320 * 240], 0.0).unwrap();
    assert_eq!(r.state, TrackingState::NotInitialised);
    // then real frames initialise
    let (gray, depth, _) = rig.view();
    assert_eq!(tracker.track(&gray, &depth, 0.1).unwrap().state, TrackingState::Ok);
}

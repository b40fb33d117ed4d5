//! The tracking stages on constructed frames: a known cloud of points with fixed descriptors,
//! projected exactly into a camera whose true pose is known, so that each stage's result can
//! be checked against the truth without the ORB extractor or a renderer in the way.

use super::*;
use nalgebra::{Translation3, UnitQuaternion, Vector3};

const WIDTH: u32 = 320;
const HEIGHT: u32 = 240;
/// Points of the constructed scene (most of them in view of every pose the tests use).
const SCENE_POINTS: usize = 1500;
/// Keypoints this close to the image border are not kept (the extractor's own margin).
const BORDER_PX: f64 = 8.0;
const FPS: f64 = 30.0;

/// The simulated Xtion at 320 × 240 (58° horizontal field of view).
fn camera() -> PinholeCamera {
    let f = (f64::from(WIDTH) / 2.0) / 29f64.to_radians().tan();
    PinholeCamera {
        width: WIDTH,
        height: HEIGHT,
        fx: f,
        fy: f,
        cx: f64::from(WIDTH) / 2.0,
        cy: f64::from(HEIGHT) / 2.0,
        distortion: [0.0; 5],
        bf: 0.075 * f,
    }
}

/// A textured wall 2 m ahead (optical frame: z forward) and a second one 3 m ahead, each point
/// with its own random descriptor.
struct Scene {
    points: Vec<(Point3<f64>, Descriptor)>,
}

impl Scene {
    fn new(seed: u64) -> Self {
        let mut rng = SplitMix64::new(seed);
        let points = (0..SCENE_POINTS)
            .map(|i| {
                let z = if i % 3 == 0 { 3.0 } else { 2.0 };
                let p = Point3::new(rng.uniform(-4.0, 4.0), rng.uniform(-1.0, 1.0), z + rng.uniform(-0.05, 0.05));
                let d = [rng.next_u64(), rng.next_u64(), rng.next_u64(), rng.next_u64()];
                (p, d)
            })
            .collect();
        Self { points }
    }

    /// What the camera at `world_from_camera` sees: keypoints at the exact projections (one per
    /// pixel), their descriptors and a depth image holding each point's depth at its pixel.
    fn view(&self, world_from_camera: &Isometry3<f64>) -> (Vec<KeyPoint>, Vec<Descriptor>, Vec<f32>) {
        let cam = camera();
        let camera_from_world = world_from_camera.inverse();
        let (w, h) = (WIDTH as usize, HEIGHT as usize);
        let mut depth = vec![0.0f32; w * h];
        let (mut kps, mut descs) = (Vec::new(), Vec::new());
        for (p, d) in &self.points {
            let pc = camera_from_world * p;
            if pc.z < 0.1 {
                continue;
            }
            let uv = cam.project(&pc);
            let inside = |x: f64, size: usize| x >= BORDER_PX && x < size as f64 - BORDER_PX;
            if !inside(uv.x, w) || !inside(uv.y, h) {
                continue;
            }
            let pixel = uv.y.round() as usize * w + uv.x.round() as usize;
            if depth[pixel] > 0.0 {
                continue;
            }
            depth[pixel] = pc.z as f32;
            kps.push(KeyPoint { x: uv.x as f32, y: uv.y as f32, level: 0, angle: 0.0, response: 1.0 });
            descs.push(*d);
        }
        (kps, descs, depth)
    }
}

/// A camera pose: `x_m` to the right, `z_m` forward, `yaw_deg` about the vertical (optical −y).
fn pose(x_m: f64, z_m: f64, yaw_deg: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x_m, 0.0, z_m),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), yaw_deg.to_radians()),
    )
}

fn tracker() -> Tracker {
    Tracker::new(camera(), TrackerConfig::for_image(WIDTH))
}

fn track(t: &mut Tracker, scene: &Scene, world_from_camera: &Isometry3<f64>, frame: u32) -> TrackingResult {
    let (kps, descs, depth) = scene.view(world_from_camera);
    t.track_features(kps, descs, &depth, f64::from(frame) / FPS)
}

/// Position and heading error of an estimate against the truth: metres, degrees.
fn error(estimate: Option<Isometry3<f64>>, truth: &Isometry3<f64>) -> (f64, f64) {
    let Some(e) = estimate else { return (f64::INFINITY, f64::INFINITY) };
    let d = truth.inverse() * e;
    (d.translation.vector.norm(), d.rotation.angle().to_degrees())
}

/// Puts the next constructed frame in place as `track_features` does, without running a stage,
/// so that a test can run one stage on it.
fn stage_frame(t: &mut Tracker, scene: &Scene, world_from_camera: &Isometry3<f64>) {
    let (kps, descs, depth) = scene.view(world_from_camera);
    let id = t.frames;
    t.frames += 1;
    t.last = t.current.take();
    t.current = Some(Frame::new(id, id as f64 / FPS, &t.camera, kps, descs, &depth));
}

#[test]
fn a_frame_with_too_few_features_does_not_initialise() {
    let scene = Scene::new(1);
    let (kps, descs, depth) = scene.view(&Isometry3::identity());
    let few = TrackerConfig::for_image(WIDTH).min_init_features - 1;
    let mut t = tracker();
    let r = t.track_features(kps[..few].to_vec(), descs[..few].to_vec(), &depth, 0.0);
    assert_eq!(r.state, TrackingState::NotInitialised);
    assert_eq!(t.map().positions().len(), 0);
    assert!(r.world_from_camera.is_none());
}

#[test]
fn the_first_frame_builds_the_map_at_the_anchor_pose() {
    let scene = Scene::new(2);
    let anchor = pose(0.3, -0.2, 10.0);
    let mut t = tracker();
    t.set_initial_pose(anchor);
    let (kps, _, _) = scene.view(&anchor);
    let r = track(&mut t, &scene, &anchor, 0);
    assert_eq!(r.state, TrackingState::Ok);
    assert!(r.keyframe_inserted);
    let (dp, da) = error(r.world_from_camera, &anchor);
    assert!(dp < 1e-9 && da < 1e-9, "initial pose off by {dp} m, {da}°");
    // Every keypoint has depth within the close range: each becomes a map point, where the
    // scene has it.
    assert!(t.map().positions().len() >= kps.len() * 9 / 10, "{} points of {}", t.map().positions().len(), kps.len());
    let worst = t
        .map_points()
        .map(|m| scene.points.iter().map(|(p, _)| (p - m).norm()).fold(f64::INFINITY, f64::min))
        .fold(0.0, f64::max);
    assert!(worst < 1e-3, "a map point is {worst} m from every scene point");
}

#[test]
fn the_motion_model_follows_a_constant_velocity_and_turn() {
    let scene = Scene::new(3);
    let mut t = tracker();
    for k in 0..12 {
        let truth = pose(0.01 * f64::from(k), 0.005 * f64::from(k), 0.5 * f64::from(k));
        let r = track(&mut t, &scene, &truth, k);
        assert_eq!(r.state, TrackingState::Ok, "frame {k}");
        let (dp, da) = error(r.world_from_camera, &truth);
        assert!(dp < 2e-3 && da < 0.1, "frame {k}: {dp} m, {da}°");
        if k >= 1 {
            assert!(t.velocity.is_some(), "frame {k}: no motion model");
            assert!(r.tracked >= t.config.min_tracked_inliers, "frame {k}: {} inliers", r.tracked);
        }
    }
}

#[test]
fn the_reference_keyframe_takes_over_when_the_motion_model_predicts_wrong() {
    let scene = Scene::new(4);
    let mut t = tracker();
    // 20 cm sideways per frame, then a sudden stop: the model predicts 20 cm (≈ 29 px at 2 m)
    // from where the camera is, beyond its search window. A camera this fast (6 m/s) is
    // declared to the frame-to-frame reach check, which is tested on its own below.
    t.config.max_speed_mps = 10.0;
    for k in 0..2 {
        assert_eq!(track(&mut t, &scene, &pose(0.2 * f64::from(k), 0.0, 0.0), k).state, TrackingState::Ok);
    }
    let stopped = pose(0.2, 0.0, 0.0);
    stage_frame(&mut t, &scene, &stopped);
    let mut times = StageTimes::default();
    assert!(!t.track_motion_model(&mut times), "the motion model claimed a frame it mispredicted by 20 cm");
    assert!(t.track_reference_keyframe(&mut times), "the reference keyframe did not take over");
    let estimate = t.current.as_ref().and_then(|f| f.camera_from_world).map(|p| p.inverse());
    let (dp, da) = error(estimate, &stopped);
    assert!(dp < 2e-3 && da < 0.1, "{dp} m, {da}°");
    assert!(t.track_local_map(&mut times), "local-map refinement failed after the reference keyframe");
}

#[test]
fn a_frame_without_features_loses_tracking_and_a_seen_view_relocalises() {
    let scene = Scene::new(5);
    let mut t = tracker();
    for k in 0..3 {
        assert_eq!(track(&mut t, &scene, &pose(0.02 * f64::from(k), 0.0, 0.0), k).state, TrackingState::Ok);
    }
    let blind = t.track_features(Vec::new(), Vec::new(), &vec![0.0; (WIDTH * HEIGHT) as usize], 3.0 / FPS);
    assert_eq!(blind.state, TrackingState::Lost);
    assert!(blind.world_from_camera.is_none());
    assert!(t.velocity.is_none(), "a lost frame must not leave a motion model");
    // Back at the first keyframe's view, a little off: relocalisation finds the pose, and
    // reports it once the next frames have tracked from it.
    let back = pose(0.01, 0.01, 1.0);
    let first = track(&mut t, &scene, &back, 4);
    assert_eq!(first.state, TrackingState::Lost, "an unconfirmed relocalisation is not reported");
    assert!(first.world_from_camera.is_none() && !first.relocalised);
    let confirm = t.config.reloc_confirm_frames;
    for k in 1..confirm {
        assert_eq!(track(&mut t, &scene, &back, 4 + k).state, TrackingState::Lost, "confirming, frame {k}");
    }
    let r = track(&mut t, &scene, &back, 4 + confirm);
    assert_eq!(r.state, TrackingState::Ok);
    assert!(r.relocalised, "the first trusted frame after the loss says so");
    let (dp, da) = error(r.world_from_camera, &back);
    assert!(dp < 2e-3 && da < 0.1, "{dp} m, {da}°");
}

#[test]
fn relocalisation_refuses_a_pose_farther_than_the_robot_can_have_moved() {
    let scene = Scene::new(6);
    let mut t = tracker();
    t.set_initial_pose(pose(0.0, 0.0, 0.0));
    assert_eq!(track(&mut t, &scene, &Isometry3::identity(), 0).state, TrackingState::Ok);
    assert_eq!(t.track_features(Vec::new(), Vec::new(), &[], 1.0 / FPS).state, TrackingState::Lost);
    // The same view, but its features all moved 1.5 m: matching finds the pose 1.5 m away one
    // frame later, which no robot drives (1 m/s + 0.3 m slack allows ≈ 0.33 m).
    let shifted = Scene { points: scene.points.iter().map(|(p, d)| (p + Vector3::new(1.5, 0.0, 0.0), *d)).collect() };
    let r = track(&mut t, &shifted, &Isometry3::identity(), 2);
    assert_eq!(r.state, TrackingState::Lost, "relocalised {:?}", r.world_from_camera);
    assert!(!r.relocalised);
}

#[test]
fn keyframes_are_inserted_as_the_view_changes_and_not_while_it_stays() {
    let scene = Scene::new(7);
    let mut t = tracker();
    for k in 0..10 {
        track(&mut t, &scene, &Isometry3::identity(), k);
    }
    assert_eq!(t.map().keyframes.len(), 1, "a still camera added keyframes");
    // 1.8 m sideways: the view 2 m ahead is 2.2 m wide, so the reference keyframe's points
    // fall below the rule's 40 % of inliers after about 1.3 m.
    let mut inserted = 0;
    for k in 10..40 {
        let r = track(&mut t, &scene, &pose(0.06 * f64::from(k - 9), 0.0, 0.0), k);
        assert_eq!(r.state, TrackingState::Ok, "frame {k}");
        inserted += usize::from(r.keyframe_inserted);
    }
    assert!(inserted >= 1, "no keyframe over 1.8 m sideways");
    assert_eq!(t.map().keyframes.len(), 1 + inserted);
}

/// A tracker that has initialised at the identity and tracked (and made a keyframe of) a
/// second frame 10 cm to the side.
fn two_keyframes(scene: &Scene) -> (Tracker, KeyFrameId, KeyFrameId) {
    let mut t = tracker();
    assert_eq!(track(&mut t, scene, &Isometry3::identity(), 0).state, TrackingState::Ok);
    let second = pose(0.1, 0.0, 0.0);
    assert_eq!(track(&mut t, scene, &second, 1).state, TrackingState::Ok);
    if t.map.keyframes.len() < 2 {
        t.insert_keyframe(false);
    }
    let ids: Vec<KeyFrameId> = t.map.keyframes.keys().copied().collect();
    (t, ids[0], ids[ids.len() - 1])
}

#[test]
fn fusion_merges_points_created_twice_for_one_landmark() {
    let scene = Scene::new(8);
    let (mut t, first, second) = two_keyframes(&scene);
    // Split 40 shared points in two: the second keyframe observes a copy of each instead (what
    // a keyframe creating a point from depth for a landmark tracking missed leaves behind).
    let shared: Vec<(PointId, usize)> = t.map.keyframes[&second]
        .points
        .iter()
        .enumerate()
        .filter_map(|(i, p)| {
            p.filter(|id| t.map.point(*id).is_some_and(|mp| mp.observations.contains_key(&first))).map(|id| (id, i))
        })
        .take(40)
        .collect();
    assert_eq!(shared.len(), 40);
    let points_before = t.map.points().len();
    for &(pid, i) in &shared {
        let position = *t.map.point(pid).unwrap().position();
        t.map.erase_observation(pid, second);
        t.map.add_point(position, second, i, &t.scale_factors).unwrap();
    }
    assert_eq!(t.map.points().len(), points_before + 40, "40 duplicates made");
    let merged = t.search_in_neighbours(second);
    assert_eq!(merged.len(), 40, "every duplicate merged");
    assert_eq!(t.map.points().len(), points_before, "one point per landmark again");
    for &(_, i) in &shared {
        let kept = t.map.keyframes[&second].points[i].unwrap();
        let obs = &t.map.point(kept).unwrap().observations;
        assert!(obs.contains_key(&first) && obs.contains_key(&second), "the kept point is seen by both");
    }
}

#[test]
fn culling_removes_keyframes_whose_points_others_see() {
    let scene = Scene::new(9);
    let mut t = tracker();
    // Culling is what is tested: none while the keyframes are made.
    t.config.culling_redundancy = 0.0;
    // Five keyframes of the same view: each one's points are all seen by the four others.
    for k in 0..5u32 {
        track(&mut t, &scene, &pose(0.002 * f64::from(k), 0.0, 0.0), k);
        if t.map.keyframes.len() < (k + 1) as usize {
            t.insert_keyframe(false);
        }
    }
    assert_eq!(t.map.keyframes.len(), 5);
    t.config.culling_redundancy = TrackerConfig::default().culling_redundancy;
    let newest = *t.map.keyframes.keys().next_back().unwrap();
    t.cull_keyframes(newest);
    // Culled one by one: once two have gone, each point is seen by three keyframes, and a
    // keyframe needs three others to see its points to go.
    let left: Vec<KeyFrameId> = t.map.keyframes.keys().copied().collect();
    assert_eq!(left.len(), 3, "two of the five redundant keyframes go: {left:?}");
    assert!(left.contains(&0) && left.contains(&newest), "never the anchor or the newest: {left:?}");
    // A keyframe that sees what no other does stays.
    let far = Scene::new(10);
    let (mut u, _, newest) = two_keyframes(&far);
    u.cull_keyframes(newest);
    assert_eq!(u.map.keyframes.len(), 2, "two keyframes with their own points are not redundant");
}

#[test]
fn the_consistency_check_loses_a_pose_that_the_points_do_not_determine() {
    let scene = Scene::new(11);
    // A well-spread, close scene determines the position to millimetres: Ok.
    let mut t = tracker();
    track(&mut t, &scene, &Isometry3::identity(), 0);
    let r = track(&mut t, &scene, &pose(0.01, 0.0, 0.0), 1);
    assert_eq!(r.state, TrackingState::Ok);
    assert!(r.position_sigma_m < t.config.max_position_sigma_m, "σ {} m", r.position_sigma_m);
    // The same frame judged by a stricter bound than its σ: Lost, however many inliers.
    let bound = r.position_sigma_m / 2.0;
    let mut strict = tracker();
    strict.config.max_position_sigma_m = bound;
    strict.config.sigma_alarm_frames = 1;
    track(&mut strict, &scene, &Isometry3::identity(), 0);
    let r = track(&mut strict, &scene, &pose(0.01, 0.0, 0.0), 1);
    assert!(r.tracked >= strict.config.min_tracked_inliers, "{} inliers", r.tracked);
    assert_eq!(r.state, TrackingState::Lost, "a poorly determined pose is not trusted");
    assert!(r.world_from_camera.is_none());
    // With the default persistence, the first frames over the bound are kept, and the pose is
    // lost once it stays poorly determined for `sigma_alarm_frames` frames in a row.
    let mut patient = tracker();
    patient.config.max_position_sigma_m = bound;
    let frames = patient.config.sigma_alarm_frames;
    assert!(frames > 1);
    track(&mut patient, &scene, &Isometry3::identity(), 0);
    for k in 1..=frames {
        let r = track(&mut patient, &scene, &pose(0.01 * f64::from(k), 0.0, 0.0), k);
        let expected = if k < frames { TrackingState::Ok } else { TrackingState::Lost };
        assert_eq!(r.state, expected, "frame {k} of {frames} over the bound");
    }
    // An ill-conditioned view: a thin band of points far away (20–21 m), without depth. Its
    // σ is far beyond the bound.
    let cam = camera();
    let truth = Isometry3::identity();
    let mut rng = SplitMix64::new(12);
    let obs: Vec<PoseObservation> = (0..200)
        .map(|_| {
            let p = Point3::new(rng.uniform(-0.5, 0.5), rng.uniform(-0.05, 0.05), rng.uniform(20.0, 21.0));
            let uv = cam.project(&p);
            PoseObservation { point: p, u: uv.x, v: uv.y, u_right: -1.0, inv_sigma2: 1.0, inv_sigma2_disparity: 1.0 }
        })
        .collect();
    let mut outlier = vec![false; obs.len()];
    let est = optimize_pose(&cam, &truth, &obs, &mut outlier, &PoseOptConfig::default());
    assert!(est.inliers >= 30);
    assert!(
        est.position_sigma_m > 5.0 * TrackerConfig::for_image(WIDTH).max_position_sigma_m,
        "σ {} m for a view that cannot place the camera",
        est.position_sigma_m
    );
}

#[test]
fn a_pose_that_jumps_farther_than_the_robot_can_move_in_a_frame_is_lost() {
    let scene = Scene::new(13);
    // 1 m/s at 30 frames per second with 10 cm of slack reaches 13 cm in one frame.
    let reach = |t: &Tracker| t.config.max_speed_mps / FPS + t.config.frame_jump_slack_m;
    let mut t = tracker();
    assert!((reach(&t) - 0.1333).abs() < 1e-3);
    assert_eq!(track(&mut t, &scene, &Isometry3::identity(), 0).state, TrackingState::Ok);
    // Within reach: tracked, whatever stage found the pose.
    let r = track(&mut t, &scene, &pose(0.1, 0.0, 0.0), 1);
    assert_eq!(r.state, TrackingState::Ok);
    // 40 cm in one frame: the reference keyframe's descriptors place it exactly (the views
    // are exact), yet no robot moved so: Lost, and not a pose to build on.
    let r = track(&mut t, &scene, &pose(0.5, 0.0, 0.0), 2);
    assert_eq!(r.state, TrackingState::Lost, "a 40 cm jump in one frame was reported Ok");
    assert!(r.world_from_camera.is_none());
    // The same frames with the check off: the jump is tracked (so it is the check that lost it).
    let mut unchecked = tracker();
    unchecked.config.frame_jump_slack_m = f64::INFINITY;
    for (k, x) in [0.0, 0.1, 0.5].into_iter().enumerate() {
        let r = track(&mut unchecked, &scene, &pose(x, 0.0, 0.0), k as u32);
        assert_eq!(r.state, TrackingState::Ok, "frame {k} at {x} m");
    }
}

use super::*;
use nalgebra::{Isometry3, Point3, Vector3};
use proptest::prelude::*;

fn planar(x: f64, y: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::new(Vector3::new(x, y, 0.0), Vector3::new(0.0, 0.0, yaw))
}

fn polar(r: f64, deg: f64, z: f64) -> Point3<f64> {
    let a = deg.to_radians();
    Point3::new(r * a.cos(), r * a.sin(), z)
}

fn encode_points(spec: ObservationSpec, pose: Isometry3<f64>, t: &[Point3<f64>], m: &[Point3<f64>]) -> Vec<f32> {
    let mut enc = Encoder::new(spec).unwrap();
    let depth = vec![1.0f32; 40 * 20];
    let mut out = vec![0.0; enc.dims()];
    enc.encode(
        EncoderInput {
            world_from_robot: pose,
            goal: Point3::new(3.0, 0.0, 0.0),
            tracked: t.iter(),
            map: m.iter(),
            depth_m: &depth,
            depth_width: 40,
            depth_height: 20,
            last_command: (0.03, -0.05),
        },
        &mut out,
    )
    .unwrap();
    out
}

#[test]
fn t_regions_follow_the_field_of_view() {
    // 1-based as in the paper: 1, 12, 13, 24 for 24 regions.
    let one_based = |s: &ObservationSpec| s.t_regions().iter().map(|r| r + 1).collect::<Vec<_>>();
    assert_eq!(one_based(&ObservationSpec::paper(12)), vec![1, 12, 13, 24]);
    assert_eq!(one_based(&ObservationSpec::paper(8)), vec![1, 8, 9, 16]);
    assert_eq!(one_based(&ObservationSpec::paper(18)), vec![1, 2, 17, 18, 19, 20, 35, 36]);
    // a narrower camera still sees the two sectors either side of straight ahead
    let narrow = ObservationSpec { camera_hfov_deg: 20.0, ..ObservationSpec::paper(12) };
    assert_eq!(one_based(&narrow), vec![1, 12, 13, 24]);
    // a wide one sees more
    let wide = ObservationSpec { camera_hfov_deg: 90.0, ..ObservationSpec::paper(12) };
    assert_eq!(one_based(&wide), vec![1, 2, 11, 12, 13, 14, 23, 24]);
}

#[test]
fn dimensions_match_the_paper() {
    assert_eq!(ObservationSpec::paper(12).dims(), 4 * 4 + 24 * 4 + 2 + 20 + 2); // 112 + 24
    assert_eq!(ObservationSpec::paper(18).dims(), 32 + 144 + 24); // 176 + 24
    assert_eq!(ObservationSpec::paper(8).dims(), 16 + 64 + 24);
    assert_eq!(ObservationSpec::naive().dims(), 24);
}

#[test]
fn regions_on_sector_borders_and_the_ring_boundary() {
    let enc = Encoder::new(ObservationSpec::paper(12)).unwrap();
    let eps = 1e-9;
    assert_eq!(enc.region_of(&polar(1.0, 0.0, 0.0)), Some(0), "straight ahead is region 1");
    assert_eq!(enc.region_of(&polar(1.0, -eps, 0.0)), Some(11), "just right of ahead is region 12");
    assert_eq!(enc.region_of(&polar(1.0, 30.0 - 1e-6, 0.0)), Some(0));
    assert_eq!(enc.region_of(&polar(1.0, 30.0 + 1e-6, 0.0)), Some(1));
    assert_eq!(enc.region_of(&polar(1.0, 90.0 + 1e-6, 0.0)), Some(3), "left is region 4");
    assert_eq!(enc.region_of(&polar(1.0, 180.0 + 1e-6, 0.0)), Some(6), "behind");
    assert_eq!(enc.region_of(&polar(1.5 - eps, 10.0, 0.0)), Some(0), "inner ring below the radius");
    assert_eq!(enc.region_of(&polar(1.5 + eps, 10.0, 0.0)), Some(12), "outer ring from the radius on");
    assert_eq!(enc.region_of(&polar(7.9, 350.0, 0.0)), Some(23));
    assert_eq!(enc.region_of(&polar(8.1, 10.0, 0.0)), None, "beyond max range");
    assert_eq!(enc.region_of(&Point3::new(0.0, 0.0, 1.0)), None, "on the robot's axis");
}

#[test]
fn eta_counts_and_variances() {
    let spec = ObservationSpec::paper(12);
    // Three points in region 1 (inner ring, 0–30°), one in region 4, all in the map; the first
    // two also tracked.
    let m =
        [Point3::new(1.0, 0.1, 0.2), Point3::new(1.2, 0.3, 0.6), Point3::new(0.8, 0.2, 0.4), polar(1.0, 100.0, 0.0)];
    let out = encode_points(spec, Isometry3::identity(), &m[..2], &m);
    let n = |k: f64| ((k.ln_1p()) / spec.count_ref.ln_1p()) as f32;
    // η(T) over T regions [1, 12, 13, 24]: region 1 holds the two tracked points.
    let t1 = &out[0..4];
    assert!((t1[0] - n(2.0)).abs() < 1e-6);
    assert!((t1[1] - 0.01).abs() < 1e-6, "var x of 1.0, 1.2 is 0.01: {}", t1[1]);
    assert!((t1[2] - 0.01).abs() < 1e-6);
    assert!((t1[3] - 0.04).abs() < 1e-6);
    assert!(out[4..16].iter().all(|&v| v == 0.0), "other T regions are empty");
    // η(M) starts after the 4 T regions: region 1 has three points, region 4 one.
    let m1 = &out[16..20];
    assert!((m1[0] - n(3.0)).abs() < 1e-6);
    let var = |xs: [f64; 3]| {
        let mu = xs.iter().sum::<f64>() / 3.0;
        xs.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / 3.0
    };
    assert!((m1[1] as f64 - var([1.0, 1.2, 0.8])).abs() < 1e-6);
    assert!((m1[3] as f64 - var([0.2, 0.6, 0.4])).abs() < 1e-6);
    let m4 = &out[16 + 3 * 4..16 + 4 * 4];
    assert_eq!(m4, &[n(1.0), 0.0, 0.0, 0.0], "a single point has no spread");
    // the tail: target, depth scan, velocity
    let k = 16 + 24 * 4;
    assert!((out[k] - 3.0 / 5.0).abs() < 1e-6 && out[k + 1].abs() < 1e-6, "goal 3 m straight ahead");
    assert!((out[k + 22] - 0.5).abs() < 1e-6 && (out[k + 23] + 0.5).abs() < 1e-6, "last command normalised");
}

#[test]
fn depth_scan_takes_block_minima_of_the_middle_band() {
    let mut enc = Encoder::new(ObservationSpec { depth_bins: 4, ..ObservationSpec::naive() }).unwrap();
    let (w, h) = (8usize, 8usize);
    let mut depth = vec![3.0f32; w * h];
    // rows 4 and 5 (of 0..8) form the band m/2 .. 3m/4
    depth[4 * w] = 1.0; // bin 0
    depth[5 * w + 3] = 0.0; // bin 1: invalid counts as max range, so the bin stays 3.0
    depth[5 * w + 2] = f32::NAN; // bin 1
    depth[2 * w + 5] = 0.5; // bin 2 but outside the band: ignored
    depth[4 * w + 7] = 2.0; // bin 3
    for v in depth[6 * w..].iter_mut() {
        *v = 0.2; // rows below the band: ignored
    }
    let mut out = vec![0.0; enc.dims()];
    let none: [Point3<f64>; 0] = [];
    enc.encode(
        EncoderInput {
            world_from_robot: Isometry3::identity(),
            goal: Point3::new(0.0, 2.0, 0.0),
            tracked: none.iter(),
            map: none.iter(),
            depth_m: &depth,
            depth_width: w,
            depth_height: h,
            last_command: (0.0, 0.0),
        },
        &mut out,
    )
    .unwrap();
    assert!((out[1] - 0.5).abs() < 1e-6, "goal to the left: θ = π/2");
    assert_eq!(&out[2..6], &[0.25, 0.75, 0.75, 0.5]);
    // all-invalid depth reads as max range everywhere
    let blank = vec![0.0f32; w * h];
    enc.encode(
        EncoderInput {
            world_from_robot: Isometry3::identity(),
            goal: Point3::new(1.0, 0.0, 0.0),
            tracked: none.iter(),
            map: none.iter(),
            depth_m: &blank,
            depth_width: w,
            depth_height: h,
            last_command: (0.0, 0.0),
        },
        &mut out,
    )
    .unwrap();
    assert_eq!(&out[2..6], &[1.0; 4]);
}

#[test]
fn bad_buffers_are_errors() {
    let mut enc = Encoder::new(ObservationSpec::paper(12)).unwrap();
    let none: [Point3<f64>; 0] = [];
    let depth = vec![1.0f32; 10];
    let input = |d: &'static [f32]| EncoderInput {
        world_from_robot: Isometry3::identity(),
        goal: Point3::origin(),
        tracked: none.iter(),
        map: none.iter(),
        depth_m: d,
        depth_width: 40,
        depth_height: 20,
        last_command: (0.0, 0.0),
    };
    let mut short = vec![0.0; 5];
    assert_eq!(
        enc.encode(input(Box::leak(depth.clone().into_boxed_slice())), &mut short),
        Err(EncodeError::Output { got: 5, need: 136 })
    );
    let mut out = vec![0.0; 136];
    let e = enc.encode(input(Box::leak(depth.into_boxed_slice())), &mut out).unwrap_err();
    assert!(e.to_string().contains("40x20"), "{e}");
    let e = Encoder::new(ObservationSpec { sectors: 2, ..ObservationSpec::paper(12) }).err().unwrap();
    assert!(e.to_string().contains("sectors"), "{e}");
    let e = Encoder::new(ObservationSpec { ring_radius_m: 9.0, ..ObservationSpec::paper(12) }).err().unwrap();
    assert!(e.to_string().contains("ring_radius_m"), "{e}");
}

/// FNV-1a of the canonical text of `ObservationSpec::paper(12)`.
const PINNED_OURS_24: &str = "9ed65327fb0a7717";

#[test]
fn spec_hash_is_stable_and_sensitive() {
    let a = ObservationSpec::paper(12);
    // Pinned: a change here means every shipped policy no longer matches its encoder.
    assert_eq!(format!("{:016x}", a.hash()), PINNED_OURS_24);
    let variants = [
        ObservationSpec::paper(8),
        ObservationSpec::paper(18),
        ObservationSpec::naive(),
        ObservationSpec { ring_radius_m: 1.6, ..a },
        ObservationSpec { depth_bins: 21, ..a },
        ObservationSpec { count_ref: 201.0, ..a },
        ObservationSpec { max_linear_mps: 0.26, ..a },
    ];
    for v in variants {
        assert_ne!(v.hash(), a.hash(), "{}", v.canonical());
    }
}

proptest! {
    /// η depends only on where points are relative to the robot: turning and moving the robot
    /// and the points together changes nothing.
    #[test]
    fn eta_is_invariant_to_a_common_rigid_motion(
        x in -5.0f64..5.0, y in -5.0f64..5.0, yaw in -3.1f64..3.1,
        pts in proptest::collection::vec((0.3f64..7.0, 0.5f64..359.5, -0.5f64..2.0), 1..60),
    ) {
        let spec = ObservationSpec::paper(12);
        // points in the robot frame, away from sector borders (0.5° margins)
        let local: Vec<Point3<f64>> = pts.iter().map(|&(r, a, z)| polar(r, (a / 30.0).floor() * 30.0 + 15.0 + (a % 30.0 - 15.0) * 0.9, z)).collect();
        let here = encode_points(spec, Isometry3::identity(), &local, &local);
        let pose = planar(x, y, yaw);
        let moved: Vec<Point3<f64>> = local.iter().map(|p| pose * p).collect();
        let mut there = encode_points(spec, pose, &moved, &moved);
        // the goal is fixed in the world, so only compare the point distribution
        let dis = ETA * (spec.t_regions().len() + spec.regions());
        there.truncate(dis);
        for (a, b) in here[..dis].iter().zip(&there) {
            prop_assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
    }
}

proptest! {
    /// The diamond-angle binning is atan2's, for every layout, away from rounding at a boundary.
    #[test]
    fn fast_binning_agrees_with_atan2(
        sectors in prop::sample::select(vec![8usize, 12, 18]),
        r in 0.01f64..9.0,
        deg in 0.0f64..360.0,
        z in -1.0f64..2.0,
    ) {
        let enc = Encoder::new(ObservationSpec::paper(sectors)).unwrap();
        let w = 360.0 / sectors as f64;
        let to_boundary = (deg / w - (deg / w).round()).abs() * w;
        prop_assume!(to_boundary > 1e-9 && (r - enc.spec().ring_radius_m).abs() > 1e-9);
        let p = polar(r, deg, z);
        prop_assert_eq!(enc.region_of(&p), enc.region_of_atan2(&p));
    }
}

#[test]
fn fast_binning_on_the_axes_and_boundaries() {
    let enc = Encoder::new(ObservationSpec::paper(12)).unwrap();
    for (x, y) in [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0), (1.0, 1.0), (-1.0, -1.0), (2.0, -1e-12)] {
        let p = Point3::new(x, y, 0.0);
        assert_eq!(enc.region_of(&p), enc.region_of_atan2(&p), "({x}, {y})");
    }
    assert_eq!(enc.region_of(&Point3::new(0.0, 0.0, 1.0)), None, "on the robot's axis");
}

/// The lookup table picks exactly the sector a binary search over the boundaries picks, for
/// every layout `validate` accepts, at every boundary and between them.
#[test]
fn sector_lookup_table_equals_binary_search() {
    for sectors in 4..=72 {
        let enc = Encoder::new(ObservationSpec::paper(sectors)).unwrap();
        let mut probes: Vec<f64> = (0..40_000).map(|i| i as f64 * DIAMOND_TURN / 40_000.0).collect();
        for &b in &enc.sector_bounds {
            probes.extend([b, b.next_down(), b.next_up()]);
        }
        for d in probes.into_iter().filter(|d| (0.0..DIAMOND_TURN).contains(d)) {
            assert_eq!(enc.sector_of(d), enc.sector_by_search(d), "{sectors} sectors, diamond angle {d}");
        }
    }
}

/// O_tgt is where `target_offset` says, and `target` writes exactly what the encoder wrote (the
/// contract hindsight relabelling relies on), in both variants.
#[test]
fn the_target_features_are_where_and_what_the_spec_says() {
    let pose = planar(0.4, -0.3, 0.7);
    let points = [polar(1.0, 10.0, 0.2), polar(2.0, 200.0, 0.5)];
    for spec in [ObservationSpec::paper(12), ObservationSpec::naive()] {
        let out = encode_points(spec, pose, &points, &points);
        let k = spec.target_offset();
        let expected = spec.target(&pose, &Point3::new(3.0, 0.0, 0.0));
        assert_eq!(out[k..k + TARGET_DIMS], expected, "{:?}", spec.variant);
        // 2.6 m ahead-right of a robot turned 0.7 rad left: a bearing to the right (negative).
        assert!(expected[1] < 0.0 && (expected[0] - 0.52).abs() < 0.05, "{expected:?}");
    }
}

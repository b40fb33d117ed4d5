//! The state encoder at the paper's layout (24 regions) with a robot-sized map: the full
//! encode (map points binned every period, T points, depth scan), and the per-point region
//! lookup against the textbook atan2 version, in the same run.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Point3, Vector3};
use slamnav_runtime::encode::{Encoder, EncoderInput, ObservationSpec};
use std::hint::black_box;

/// Map points of a long run at 640×480 (the map's default cap is 30 000).
const MAP_POINTS: usize = 20_000;
const TRACKED_POINTS: usize = 600;
const WIDTH: usize = 640;
const HEIGHT: usize = 480;

fn points(n: usize, seed: u64) -> Vec<Point3<f64>> {
    let mut s = seed;
    let mut next = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n).map(|_| Point3::new(next() * 16.0 - 8.0, next() * 12.0 - 6.0, next() * 2.5)).collect()
}

fn bench(c: &mut Criterion) {
    let spec = ObservationSpec::paper(12);
    let mut enc = Encoder::new(spec).unwrap();
    let map = points(MAP_POINTS, 1);
    let tracked = points(TRACKED_POINTS, 2);
    let depth = vec![2.5f32; WIDTH * HEIGHT];
    let pose = Isometry3::new(Vector3::new(1.0, -0.5, 0.0), Vector3::new(0.0, 0.0, 0.7));
    let mut out = vec![0.0f32; enc.dims()];
    // With the map, and without it: what the depth scan, the goal and T cost on their own.
    for (name, map_points) in [
        ("encode 24 regions, 20k map points, 640x480 depth", &map[..]),
        ("encode 24 regions, no map points, 640x480 depth", &[][..]),
    ] {
        c.bench_function(name, |b| {
            b.iter(|| {
                let input = EncoderInput {
                    world_from_robot: pose,
                    goal: Point3::new(3.0, 2.0, 0.0),
                    tracked: tracked.iter(),
                    map: map_points.iter(),
                    depth_m: &depth,
                    depth_width: WIDTH,
                    depth_height: HEIGHT,
                    last_command: (0.03, 0.05),
                };
                enc.encode(input, &mut out).unwrap();
                black_box(&out);
            })
        });
    }
    let robot_from_world = pose.inverse();
    let local: Vec<Point3<f64>> = map.iter().map(|p| robot_from_world * p).collect();
    let mut group = c.benchmark_group("region of 20k points");
    group.bench_function("diamond angle (runtime)", |b| {
        b.iter(|| local.iter().filter_map(|p| enc.region_of(black_box(p))).sum::<usize>())
    });
    group.bench_function("atan2 baseline", |b| {
        b.iter(|| local.iter().filter_map(|p| enc.region_of_atan2(black_box(p))).sum::<usize>())
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

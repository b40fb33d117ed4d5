//! Full RGB-D tracking per frame (extract, match, optimise, map) on a gallery tour:
//! `cargo bench -p slamnav-slam --bench tracking`. One thread. Frames are rendered before
//! timing starts; each iteration tracks the whole sequence from a fresh map (criterion's
//! throughput is frames per second; the time per frame is its inverse). Each size runs
//! twice in the same process: with the default settings, and as the baseline without local
//! mapping (no neighbour fusion, local bundle adjustment or keyframe culling), so that what the
//! local mapping adds to a frame, amortised over the keyframes, is measured in one run. The
//! refinement of a keyframe (fusion, local BA, culling) runs at the start of the next frame's
//! `track` here, as in training; the robot runs it between frames, at the same CPU cost.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{Isometry2, Isometry3, Vector2};
use slamnav_slam::image::GrayImage;
use slamnav_slam::{PinholeCamera, Tracker, TrackerConfig};
use slamnav_world::{CameraConfig, DiffDrive, Renderer, RobotConfig, load_world};
use std::hint::black_box;

const FRAMES: usize = 300;
const DT: f64 = 1.0 / 30.0;

struct Sequence {
    camera: PinholeCamera,
    frames: Vec<(GrayImage, Vec<f32>, Isometry3<f64>)>,
}

fn sequence(w: u32, h: u32) -> Sequence {
    let world = load_world("gallery").expect("shipped world");
    let cfg = CameraConfig::xtion(w, h);
    let camera = common::pinhole_of(&cfg);
    let mut r = Renderer::new(cfg);
    let mut img = r.new_image();
    let mut robot = DiffDrive::new(RobotConfig::default(), Isometry2::new(Vector2::new(1.2, 1.0), 0.0));
    let frames = (0..FRAMES)
        .map(|i| {
            if i > 0 {
                let w_turn = if i < 150 { 0.0 } else { 0.4 };
                robot.step(&world, if i < 150 { 0.3 } else { 0.2 }, w_turn, DT);
            }
            let pose = robot.world_from_camera(&world);
            r.render(&world, &pose, i as u64, &mut img);
            let depth = img.depth_mm.iter().map(|&d| d as f32 / 1000.0).collect();
            (GrayImage::from_vec(w as usize, h as usize, img.gray.clone()).expect("size"), depth, pose)
        })
        .collect();
    Sequence { camera, frames }
}

fn bench_tracking(c: &mut Criterion) {
    let mut group = c.benchmark_group("tracking");
    // One iteration is the whole tour from a fresh map, so every sample holds the same
    // keyframes and their local mapping: the time per frame is the tour's time over its frames
    // (criterion's throughput), amortised exactly rather than by where a sample happened to
    // fall in the sequence.
    group.sample_size(10);
    group.throughput(Throughput::Elements(FRAMES as u64));
    for (w, h) in [(640u32, 480u32), (320, 240)] {
        let seq = sequence(w, h);
        let without_local_mapping = TrackerConfig {
            fusion_neighbours: 0,
            fusion_second_neighbours: 0,
            local_ba_keyframes: 0,
            culling_redundancy: 0.0,
            ..TrackerConfig::for_image(w)
        };
        for (name, config) in [
            (format!("gallery/{w}x{h}"), TrackerConfig::for_image(w)),
            (format!("gallery/{w}x{h}/without local mapping"), without_local_mapping),
        ] {
            let mut tracker = Tracker::new(seq.camera, config);
            group.bench_function(name, |b| {
                b.iter(|| {
                    tracker.reset();
                    tracker.set_initial_pose(seq.frames[0].2);
                    let mut tracked = 0;
                    for (k, (gray, depth, _)) in seq.frames.iter().enumerate() {
                        tracked += tracker.track(gray, depth, k as f64 * DT).expect("valid frame").tracked;
                    }
                    // A keyframe's refinement is done at the start of the next frame's `track`;
                    // the tour's last one is done here, so that every keyframe's is timed.
                    tracker.refine_map();
                    black_box(tracked)
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_tracking);
criterion_main!(benches);

//! Renderer speed at the paper's camera (640×480) and the training camera (320×240).
//!
//! `cargo bench -p slamnav-world --bench render` — one thread, so "per core" by construction.
//! Poses are spread over each world so that near walls, far walls, furniture and floor all count.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry2, Vector2};
use slamnav_world::{CameraConfig, DiffDrive, Renderer, RobotConfig, load_world};
use std::hint::black_box;

fn bench_render(c: &mut Criterion) {
    let mut group = c.benchmark_group("render");
    for world_name in ["gallery", "env1"] {
        let Ok(world) = load_world(world_name) else { continue };
        let poses: Vec<_> = world
            .tour
            .as_ref()
            .map(|(pts, _)| pts.clone())
            .unwrap_or_else(|| vec![nalgebra::center(&world.spawn[0].min, &world.spawn[0].max)])
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let robot =
                    DiffDrive::new(RobotConfig::default(), Isometry2::new(Vector2::new(p.x, p.y), i as f64 * 1.3));
                robot.world_from_camera(&world)
            })
            .collect();
        for (w, h) in [(640u32, 480u32), (320, 240)] {
            let cfg = CameraConfig::xtion(w, h);
            let mut renderer = Renderer::new(cfg);
            let mut img = renderer.new_image();
            let mut k = 0usize;
            group.bench_function(format!("{world_name}/{w}x{h}"), |b| {
                b.iter(|| {
                    k = (k + 1) % poses.len();
                    renderer.render(&world, &poses[k], k as u64, &mut img);
                    black_box(img.depth_mm[0]);
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_render);
criterion_main!(benches);

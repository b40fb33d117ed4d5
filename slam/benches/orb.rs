//! ORB extraction on rendered camera frames: `cargo bench -p slamnav-slam --bench orb`.
//! One thread. Frames come from the gallery and env1 tours (textured and plain views).
//!
//! With `--features opencv` the same frames also go through OpenCV's `cv::ORB` (ids
//! `orb/opencv/…`, OpenCV pinned to one thread, time includes converting to our types), and
//! with `--features bench-kornia` through kornia-imgproc's `OrbDetector` (ids `orb/kornia/…`,
//! run inside a one-thread rayon pool), so that all contenders are measured in the same run.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry2, Vector2};
use slamnav_slam::image::GrayImage;
use slamnav_slam::orb::{OrbConfig, OrbExtractor};
use slamnav_world::{CameraConfig, DiffDrive, Renderer, RobotConfig, load_world};
use std::hint::black_box;

fn frames(world: &str, w: u32, h: u32) -> Vec<GrayImage> {
    let world = load_world(world).expect("shipped world");
    let mut r = Renderer::new(CameraConfig::xtion(w, h));
    let mut img = r.new_image();
    let pts = world.tour.as_ref().map(|t| t.0.clone()).unwrap_or_default();
    pts.iter()
        .enumerate()
        .map(|(i, p)| {
            let robot = DiffDrive::new(RobotConfig::default(), Isometry2::new(Vector2::new(p.x, p.y), i as f64 * 0.9));
            r.render(&world, &robot.world_from_camera(&world), i as u64, &mut img);
            GrayImage::from_vec(w as usize, h as usize, img.gray.clone()).expect("size matches")
        })
        .collect()
}

fn bench_orb(c: &mut Criterion) {
    #[cfg(feature = "opencv")]
    slamnav_slam::orb_opencv::set_single_threaded().expect("cv::setNumThreads(1)");
    #[cfg(feature = "bench-kornia")]
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("one-thread rayon pool");
    let mut group = c.benchmark_group("orb");
    for (w, h, n) in [(640u32, 480u32, 1000usize), (320, 240, 500)] {
        for world in ["gallery", "env1"] {
            let imgs = frames(world, w, h);
            let config = OrbConfig { features: n, ..Default::default() };
            let mut ex = OrbExtractor::new(config);
            let (mut kps, mut desc) = (Vec::new(), Vec::new());
            let mut k = 0;
            group.bench_function(format!("ours/{world}/{w}x{h}/{n}"), |b| {
                b.iter(|| {
                    k = (k + 1) % imgs.len();
                    ex.extract(&imgs[k], &mut kps, &mut desc);
                    black_box(kps.len())
                })
            });
            #[cfg(feature = "opencv")]
            {
                let mut cv = slamnav_slam::orb_opencv::OpenCvOrb::new(&config).expect("cv::ORB::create");
                group.bench_function(format!("opencv/{world}/{w}x{h}/{n}"), |b| {
                    b.iter(|| {
                        k = (k + 1) % imgs.len();
                        cv.extract(&imgs[k], &mut kps, &mut desc).expect("cv::ORB extraction");
                        black_box(kps.len())
                    })
                });
            }
            #[cfg(feature = "bench-kornia")]
            {
                use kornia_image::{Image, ImageSize};
                use kornia_imgproc::features::OrbDetector;
                let size = |g: &GrayImage| ImageSize { width: g.width, height: g.height };
                let kimgs: Vec<Image<u8, 1>> =
                    imgs.iter().map(|g| Image::new(size(g), g.data.clone()).expect("kornia image")).collect();
                let orb = OrbDetector { n_keypoints: n, ..Default::default() };
                group.bench_function(format!("kornia/{world}/{w}x{h}/{n}"), |b| {
                    pool.install(|| {
                        b.iter(|| {
                            k = (k + 1) % kimgs.len();
                            let f = orb.detect_and_extract_u8(&kimgs[k]).expect("kornia ORB");
                            black_box(f.len())
                        })
                    })
                });
            }
        }
    }
    group.finish();
}

criterion_group!(benches, bench_orb);
criterion_main!(benches);

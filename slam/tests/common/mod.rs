//! What the tests and benchmarks share: the simulated camera as SLAM sees it.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_slam::PinholeCamera;
use slamnav_world::CameraConfig;

/// The simulator's camera: its intrinsics, and the depth model's baseline as the virtual stereo
/// baseline (the runtime's `io::source::sim::pinhole_of`, restated here because this crate sits below
/// the runtime).
pub fn pinhole_of(camera: &CameraConfig) -> PinholeCamera {
    let k = camera.intrinsics;
    PinholeCamera::rgbd(k.width, k.height, [k.fx, k.fy, k.cx, k.cy], None, camera.depth.baseline_m)
}

//! What the tests and benchmarks share: the simulated camera as SLAM sees it.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_slam::PinholeCamera;
use slamnav_world::CameraConfig;

/// The simulator's camera: its intrinsics, and the depth model's baseline as the virtual stereo
/// baseline (the runtime's `io::sim::pinhole_of`, restated here because this crate sits below
/// the runtime).
pub fn pinhole_of(camera: &CameraConfig) -> PinholeCamera {
    let k = camera.intrinsics;
    PinholeCamera {
        width: k.width,
        height: k.height,
        fx: k.fx,
        fy: k.fy,
        cx: k.cx,
        cy: k.cy,
        distortion: [0.0; 5],
        bf: camera.depth.baseline_m * k.fx,
    }
}

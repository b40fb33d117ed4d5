//! The RGB-D camera: pinhole intrinsics and the structured-light depth model.

use serde::{Deserialize, Serialize};

/// Horizontal field of view of the ASUS Xtion PRO LIVE used in the paper, degrees.
pub const XTION_HFOV_DEG: f64 = 58.0;
/// The Xtion's native depth resolution, at which its disparity is measured.
pub const XTION_WIDTH: u32 = 640;
pub const XTION_HEIGHT: u32 = 480;
/// Training resolution (a quarter of the pixels; same field of view).
pub const TRAINING_WIDTH: u32 = 320;
pub const TRAINING_HEIGHT: u32 = 240;

/// Pinhole intrinsics in pixels; pixel (u, v) has its centre at (u, v), so the principal point
/// of a centred sensor is ((W−1)/2, (H−1)/2). No lens distortion is simulated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// Square pixels, centred principal point, given horizontal field of view.
    pub fn from_hfov(width: u32, height: u32, hfov_deg: f64) -> Self {
        let f = (width as f64 / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
        Self { width, height, fx: f, fy: f, cx: (width as f64 - 1.0) / 2.0, cy: (height as f64 - 1.0) / 2.0 }
    }

    /// The Xtion PRO LIVE at a given resolution (58° HFOV).
    pub fn xtion(width: u32, height: u32) -> Self {
        Self::from_hfov(width, height, XTION_HFOV_DEG)
    }

    pub fn hfov_rad(&self) -> f64 {
        2.0 * ((self.width as f64 / 2.0) / self.fx).atan()
    }

    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

impl Default for Intrinsics {
    fn default() -> Self {
        Self::xtion(XTION_WIDTH, XTION_HEIGHT)
    }
}

/// Structured-light depth (Kinect v1 / Xtion): depth comes from a disparity measured against a
/// projected pattern, so noise and quantisation live in disparity and grow with z² in depth.
/// σ_z(z) = z² σ_d / (b f): with σ_d = 0.083 px this follows Nguyen et al.'s (2012) fitted
/// axial model (≈2 mm at 1 m, ≈8 mm at 2 m, ≈3 cm at 4 m), and 1/8-pixel disparity steps give
/// the familiar depth terraces (≈3 mm at 1 m, ≈5 cm at 4 m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DepthModel {
    /// Closest valid depth, metres; nearer returns are reported as 0 (invalid).
    pub min_m: f64,
    /// Farthest valid depth, metres; farther returns are reported as 0 (invalid).
    pub max_m: f64,
    /// Projector–sensor baseline, metres.
    pub baseline_m: f64,
    /// Focal length of the sensor at which disparity is measured (native resolution), pixels.
    pub focal_px: f64,
    /// Disparity quantisation: steps per pixel (0 disables quantisation).
    pub subpixel: u32,
    /// Standard deviation of disparity noise, pixels (0 disables noise).
    pub disparity_sigma_px: f64,
}

impl Default for DepthModel {
    fn default() -> Self {
        Self {
            min_m: 0.5,
            max_m: 4.0,
            baseline_m: 0.075,
            focal_px: Intrinsics::xtion(XTION_WIDTH, XTION_HEIGHT).fx,
            subpixel: 8,
            disparity_sigma_px: 0.083,
        }
    }
}

impl DepthModel {
    /// A noise-free, unquantised model (millimetre rounding only), for analytic tests.
    pub fn ideal() -> Self {
        Self { subpixel: 0, disparity_sigma_px: 0.0, ..Self::default() }
    }

    /// Standard deviation of the depth noise at depth `z_m`, metres.
    pub fn sigma_m(&self, z_m: f64) -> f64 {
        z_m * z_m * self.disparity_sigma_px / (self.baseline_m * self.focal_px)
    }

    /// Depth step between adjacent quantised disparities at depth `z_m`, metres.
    pub fn quantum_m(&self, z_m: f64) -> f64 {
        if self.subpixel == 0 { 0.001 } else { z_m * z_m / (self.baseline_m * self.focal_px * self.subpixel as f64) }
    }
}

/// A camera: intrinsics, depth model and the seed of its per-frame noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    pub intrinsics: Intrinsics,
    #[serde(default)]
    pub depth: DepthModel,
    #[serde(default)]
    pub noise_seed: u64,
}

impl CameraConfig {
    /// A camera of the given horizontal field of view with the Xtion's depth model.
    pub fn from_hfov(width: u32, height: u32, hfov_deg: f64) -> Self {
        Self { intrinsics: Intrinsics::from_hfov(width, height, hfov_deg), depth: DepthModel::default(), noise_seed: 0 }
    }

    pub fn xtion(width: u32, height: u32) -> Self {
        Self::from_hfov(width, height, XTION_HFOV_DEG)
    }
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self::xtion(XTION_WIDTH, XTION_HEIGHT)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xtion_fov_round_trips() {
        for (w, h) in [(640, 480), (320, 240)] {
            let k = Intrinsics::xtion(w, h);
            assert!((k.hfov_rad().to_degrees() - 58.0).abs() < 1e-9);
            assert_eq!(k.cx, (w as f64 - 1.0) / 2.0);
        }
    }

    #[test]
    fn depth_noise_grows_quadratically() {
        let m = DepthModel::default();
        let r = m.sigma_m(4.0) / m.sigma_m(1.0);
        assert!((r - 16.0).abs() < 1e-9);
        assert!(m.sigma_m(1.0) > 0.001 && m.sigma_m(1.0) < 0.003);
    }
}

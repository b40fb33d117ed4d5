//! The pinhole RGB-D camera as SLAM sees it.

use nalgebra::{Point2, Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Intrinsics, optional radial-tangential distortion and the virtual stereo baseline.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PinholeCamera {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// OpenCV-order distortion [k1, k2, p1, p2, k3]; zeros for rectified images.
    #[serde(default)]
    pub distortion: [f64; 5],
    /// Baseline × fx of the virtual stereo pair, pixel·metres (ORB-SLAM2's `bf`): the virtual
    /// right coordinate of a point at depth z is u − bf/z.
    #[serde(default = "default_bf")]
    pub bf: f64,
}

/// The image sides intrinsics may give, pixels: above 4096 is no RGB-D camera of this robot's
/// class, and a size read from a message (a CameraInfo) is allocated from, so it is bounded
/// before anything is.
pub const IMAGE_SIDE_PX: std::ops::RangeInclusive<u32> = 1..=4096;

/// ORB-SLAM2's TUM RGB-D value of `bf` (baseline ≈ 7.7 cm at fx ≈ 520).
fn default_bf() -> f64 {
    40.0
}

impl PinholeCamera {
    /// What makes these intrinsics unusable for SLAM, as (field, reason): a side outside
    /// [`IMAGE_SIDE_PX`], a focal length that is not a positive number, a principal point outside the image or a distortion
    /// coefficient that is not finite. SLAM would "track" with such a camera (every residual
    /// scaled away) and report nonsense, so every reader of intrinsics refuses them.
    pub fn intrinsics_problem(&self) -> Option<(&'static str, String)> {
        for (field, v) in [("width", self.width), ("height", self.height)] {
            if !IMAGE_SIDE_PX.contains(&v) {
                return Some((
                    field,
                    format!("{v} px: each side must be {}–{} px", IMAGE_SIDE_PX.start(), IMAGE_SIDE_PX.end()),
                ));
            }
        }
        for (field, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Some((field, format!("must be a positive focal length in pixels, got {v}")));
            }
        }
        for (field, v, size) in [("cx", self.cx, self.width), ("cy", self.cy, self.height)] {
            if !(v.is_finite() && (0.0..=f64::from(size)).contains(&v)) {
                return Some((field, format!("must be a pixel coordinate inside the image (0–{size}), got {v}")));
            }
        }
        if self.distortion.iter().any(|c| !c.is_finite()) {
            return Some(("distortion", "coefficients must be finite numbers".into()));
        }
        None
    }

    /// An RGB-D camera from its calibration: `[fx, fy, cx, cy]` in pixels, OpenCV-order
    /// distortion (`None` for rectified images) and the depth sensor's projector–camera baseline
    /// in metres, which ORB-SLAM2's virtual stereo pair uses as its own (`bf = baseline × fx`).
    /// Every reader of a calibration (config, dataset, CameraInfo, the simulator) builds the
    /// camera here, so they agree on what the baseline means.
    pub fn rgbd(width: u32, height: u32, k: [f64; 4], distortion: Option<[f64; 5]>, baseline_m: f64) -> Self {
        let [fx, fy, cx, cy] = k;
        Self { width, height, fx, fy, cx, cy, distortion: distortion.unwrap_or([0.0; 5]), bf: baseline_m * fx }
    }

    /// Square pixels, centred principal point, given horizontal field of view (no distortion).
    pub fn from_hfov(width: u32, height: u32, hfov_deg: f64, baseline_m: f64) -> Self {
        let f = (width as f64 / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
        Self::rgbd(width, height, [f, f, (width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0], None, baseline_m)
    }

    #[inline]
    pub fn project(&self, p: &Point3<f64>) -> Point2<f64> {
        Point2::new(self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy)
    }

    /// Back-projects pixel (u, v) (undistorted) at depth z.
    #[inline]
    pub fn unproject(&self, u: f64, v: f64, z: f64) -> Point3<f64> {
        Point3::new((u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z)
    }

    pub fn is_distorted(&self) -> bool {
        self.distortion.iter().any(|&k| k != 0.0)
    }

    /// Removes lens distortion from a pixel by fixed-point iteration (as OpenCV's
    /// `undistortPoints`), which converges in a few steps for typical RGB-D lenses.
    pub fn undistort(&self, u: f64, v: f64) -> (f64, f64) {
        if !self.is_distorted() {
            return (u, v);
        }
        let [k1, k2, p1, p2, k3] = self.distortion;
        let (xd, yd) = ((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        let (mut x, mut y) = (xd, yd);
        for _ in 0..10 {
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
            let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
            let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
            x = (xd - dx) / radial;
            y = (yd - dy) / radial;
        }
        (x * self.fx + self.cx, y * self.fy + self.cy)
    }

    /// Applies lens distortion to an undistorted pixel (for tests and simulation).
    pub fn distort(&self, u: f64, v: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let (x, y) = ((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        (xd * self.fx + self.cx, yd * self.fy + self.cy)
    }

    #[inline]
    pub fn in_image(&self, u: f64, v: f64) -> bool {
        u >= 0.0 && v >= 0.0 && u <= self.width as f64 - 1.0 && v <= self.height as f64 - 1.0
    }

    /// Unit viewing ray of a camera-frame point.
    pub fn ray(p: &Point3<f64>) -> Vector3<f64> {
        p.coords.normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undistort_inverts_distort() {
        let mut cam = PinholeCamera::from_hfov(640, 480, 58.0, 0.075);
        cam.distortion = [0.18, -0.35, 0.001, -0.002, 0.1];
        for &(u, v) in &[(10.0, 15.0), (320.0, 240.0), (630.0, 470.0), (100.0, 400.0)] {
            let (du, dv) = cam.distort(u, v);
            let (uu, vv) = cam.undistort(du, dv);
            assert!((uu - u).abs() < 1e-3 && (vv - v).abs() < 1e-3, "({u},{v}) → ({uu},{vv})");
        }
    }

    #[test]
    fn project_unproject_round_trip() {
        let cam = PinholeCamera::from_hfov(320, 240, 58.0, 0.075);
        let p = cam.unproject(37.5, 201.25, 2.3);
        let q = cam.project(&p);
        assert!((q.x - 37.5).abs() < 1e-12 && (q.y - 201.25).abs() < 1e-12);
    }
}

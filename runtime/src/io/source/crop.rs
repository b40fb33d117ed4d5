//! A wider camera seen as the policy's: colour and depth cropped to the policy's horizontal field
//! of view about the optical axis and scaled to the image size it was trained on.
//!
//! The observation depends on the field of view twice (the T regions it selects, and the depth
//! pseudo-scan's bins across the image width), so a 69° or 87° camera would give a 58° policy
//! observations it never saw. Cropping about the principal point keeps the projection a pinhole
//! one with the policy's angles; scaling keeps the SLAM tracker on the image size it was tuned
//! and trained at. Distortion coefficients act on normalised coordinates, which neither changes,
//! so they carry over unchanged.

use super::{CameraSource, Frame, IoError, RejectCounts, StampClock};
use slamnav_slam::camera::PinholeCamera;
use slamnav_slam::image::GrayImage;

/// Cameras within this much of the policy's field of view are used as they are (a calibrated
/// camera is never exactly the training camera), degrees.
pub const FOV_MATCH_TOLERANCE_DEG: f64 = 1.0;

/// Fields of view a crop may be made to, degrees (a pinhole camera's horizontal view is below
/// 180°).
pub const CROP_HFOV_RANGE_DEG: std::ops::RangeInclusive<f64> = 1.0..=179.0;

/// How far, in input pixels, the crop may reach past the image's edge (rounding of a camera
/// whose field of view is barely wider than the policy's); samples there take the edge pixel.
const EDGE_SLACK_PX: f64 = 0.5;

/// Why a camera cannot be cropped to the policy's view.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CropError {
    #[error(
        "the camera's {side} edge is {have_deg:.1}° from its optical axis, the policy needs {need_deg:.1}° (principal point cx = {cx:.1} of {width} px)"
    )]
    NotCovered { side: &'static str, have_deg: f64, need_deg: f64, cx: f64, width: u32 },
    #[error("output size {width}×{height}: {reason}")]
    Size { width: u32, height: u32, reason: String },
    #[error(
        "field of view {hfov_deg}°: must be between {}° and {}°",
        CROP_HFOV_RANGE_DEG.start(),
        CROP_HFOV_RANGE_DEG.end()
    )]
    FieldOfView { hfov_deg: f64 },
}

/// Horizontal field of view of `camera` about its image centre, degrees.
pub fn hfov_deg(camera: &PinholeCamera) -> f64 {
    2.0 * ((f64::from(camera.width) / 2.0) / camera.fx).atan().to_degrees()
}

/// One source pixel coordinate as two taps: the lower index, the upper one's weight, and the
/// nearest index (depth is not interpolated: a mix of a wall and the room behind it is neither).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tap {
    lo: usize,
    hi: usize,
    w_hi: f32,
    nearest: usize,
}

impl Tap {
    fn at(coordinate: f64, len: usize) -> Self {
        let last = len.saturating_sub(1);
        let x = coordinate.clamp(0.0, last as f64);
        let lo = x.floor() as usize;
        let hi = (lo + 1).min(last);
        Self { lo, hi, w_hi: (x - lo as f64) as f32, nearest: (x.round() as usize).min(last) }
    }
}

/// The crop and scale from one camera to the policy's view: pure, built once, applied to every
/// frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FovCrop {
    input: PinholeCamera,
    output: PinholeCamera,
    cols: Vec<Tap>,
    rows: Vec<Tap>,
    /// The camera's vertical field of view is narrower than the policy image's: fewer rows.
    rows_short: bool,
}

impl FovCrop {
    /// The crop of `camera` to `hfov_deg` about its optical axis, scaled to `size` (width,
    /// height) when given, else keeping the camera's pixel density. Where the camera's vertical
    /// field of view is narrower than `size` asks, the output keeps every row the camera has
    /// about its axis (square pixels, fewer rows) and [`FovCrop::rows_short`] says so.
    pub fn new(camera: &PinholeCamera, hfov_deg: f64, size: Option<(u32, u32)>) -> Result<Self, CropError> {
        if !CROP_HFOV_RANGE_DEG.contains(&hfov_deg) {
            return Err(CropError::FieldOfView { hfov_deg });
        }
        let tan_half = (hfov_deg.to_radians() / 2.0).tan();
        // Input pixels from the principal point to the crop's edge.
        let half_w_in = camera.fx * tan_half;
        let (w_px, h_px) = (f64::from(camera.width), f64::from(camera.height));
        for (side, room) in [("left", camera.cx + 0.5), ("right", w_px - 0.5 - camera.cx)] {
            if half_w_in > room + EDGE_SLACK_PX {
                return Err(CropError::NotCovered {
                    side,
                    have_deg: (room / camera.fx).atan().to_degrees(),
                    need_deg: hfov_deg / 2.0,
                    cx: camera.cx,
                    width: camera.width,
                });
            }
        }
        let out_w = size.map_or_else(|| (2.0 * half_w_in).round() as u32, |(w, _)| w);
        // Output pixels per input pixel, the same across and down (the pixels' aspect is kept).
        let scale = f64::from(out_w) / (2.0 * half_w_in);
        let room_v = (camera.cy + 0.5).min(h_px - 0.5 - camera.cy);
        let rows_available = (2.0 * room_v * scale).floor().max(1.0) as u32;
        let wanted_h = size.map_or(rows_available, |(_, h)| h);
        let out_h = wanted_h.min(rows_available);
        let sides = slamnav_slam::camera::IMAGE_SIDE_PX;
        if !sides.contains(&out_w) || !sides.contains(&wanted_h) {
            return Err(CropError::Size {
                width: out_w,
                height: wanted_h,
                reason: format!("each side must be {}–{} px", sides.start(), sides.end()),
            });
        }
        let output = PinholeCamera {
            width: out_w,
            height: out_h,
            fx: camera.fx * scale,
            fy: camera.fy * scale,
            cx: (f64::from(out_w) - 1.0) / 2.0,
            cy: (f64::from(out_h) - 1.0) / 2.0,
            distortion: camera.distortion,
            bf: camera.bf * scale,
        };
        // Output pixel u sees the ray input pixel cx + (u − cx')/s sees.
        let cols = (0..out_w)
            .map(|u| Tap::at(camera.cx + (f64::from(u) - output.cx) / scale, camera.width as usize))
            .collect();
        let rows = (0..out_h)
            .map(|v| Tap::at(camera.cy + (f64::from(v) - output.cy) / scale, camera.height as usize))
            .collect();
        Ok(Self { input: *camera, output, cols, rows, rows_short: out_h < wanted_h })
    }

    /// The crop a camera needs to run `policy_hfov_deg`'s policy, trained on `policy_size`
    /// images where the file says so: `None` for a camera within [`FOV_MATCH_TOLERANCE_DEG`]
    /// of it, or narrower (which the observation encoder's own rule accepts or refuses).
    pub fn for_policy(
        camera: &PinholeCamera,
        policy_hfov_deg: f64,
        policy_size: Option<(u32, u32)>,
    ) -> Result<Option<Self>, CropError> {
        if hfov_deg(camera) <= policy_hfov_deg + FOV_MATCH_TOLERANCE_DEG {
            return Ok(None);
        }
        Self::new(camera, policy_hfov_deg, policy_size).map(Some)
    }

    /// The camera frames come from.
    pub fn input(&self) -> &PinholeCamera {
        &self.input
    }

    /// The camera SLAM and the encoder see: the crop's intrinsics.
    pub fn output(&self) -> &PinholeCamera {
        &self.output
    }

    /// Whether the camera had fewer rows about its axis than the policy's image size asks.
    pub fn rows_short(&self) -> bool {
        self.rows_short
    }

    /// `gray` and `depth_m` (the input camera's size) cropped and scaled into `gray_out` and
    /// `depth_out` (resized to the output's). Colour is interpolated bilinearly; depth takes
    /// the nearest pixel, so an invalid (0) or an edge depth is never blended into a new one.
    pub fn apply(&self, gray: &GrayImage, depth_m: &[f32], gray_out: &mut GrayImage, depth_out: &mut Vec<f32>) {
        let (w_in, w_out) = (gray.width, self.cols.len());
        gray_out.width = w_out;
        gray_out.height = self.rows.len();
        gray_out.data.resize(w_out * self.rows.len(), 0);
        depth_out.resize(w_out * self.rows.len(), 0.0);
        for (v, row) in self.rows.iter().enumerate() {
            let top = &gray.data[row.lo * w_in..(row.lo + 1) * w_in];
            let bottom = &gray.data[row.hi * w_in..(row.hi + 1) * w_in];
            let depth_row = &depth_m[row.nearest * w_in..(row.nearest + 1) * w_in];
            let out = &mut gray_out.data[v * w_out..(v + 1) * w_out];
            let out_depth = &mut depth_out[v * w_out..(v + 1) * w_out];
            for ((g, d), col) in out.iter_mut().zip(out_depth.iter_mut()).zip(&self.cols) {
                let mix = |line: &[u8]| f32::from(line[col.lo]) * (1.0 - col.w_hi) + f32::from(line[col.hi]) * col.w_hi;
                let value = mix(top) * (1.0 - row.w_hi) + mix(bottom) * row.w_hi;
                *g = value.round().clamp(0.0, f32::from(u8::MAX)) as u8;
                *d = depth_row[col.nearest];
            }
        }
    }

    /// The same for a whole frame (stamps carried over).
    pub fn apply_frame(&self, input: &Frame, output: &mut Frame) {
        output.timestamp_s = input.timestamp_s;
        output.stamp_ns = input.stamp_ns;
        self.apply(&input.gray, &input.depth_m, &mut output.gray, &mut output.depth_m);
    }

    /// Whether a frame has the input camera's size (a source may deliver another after a
    /// calibration change; such a frame is not cropped with this crop).
    fn fits(&self, frame: &Frame) -> bool {
        frame.width() == self.input.width as usize
            && frame.height() == self.input.height as usize
            && frame.depth_m.len() == frame.gray.data.len()
    }
}

/// A camera source whose frames are cropped to the policy's view before the loop sees them.
pub struct CroppedCamera<'a> {
    inner: &'a mut dyn CameraSource,
    crop: FovCrop,
    raw: Frame,
    /// Frames of another size than the crop's input, dropped.
    wrong_size: u64,
}

impl<'a> CroppedCamera<'a> {
    pub fn new(inner: &'a mut dyn CameraSource, crop: FovCrop) -> Self {
        let raw = Frame::new(crop.input.width as usize, crop.input.height as usize);
        Self { inner, crop, raw, wrong_size: 0 }
    }

    fn finish(&mut self, got: bool, frame: &mut Frame) -> bool {
        if !got {
            return false;
        }
        if !self.crop.fits(&self.raw) {
            self.wrong_size += 1;
            return false;
        }
        self.crop.apply_frame(&self.raw, frame);
        true
    }
}

impl CameraSource for CroppedCamera<'_> {
    fn next_frame(&mut self, frame: &mut Frame) -> Result<bool, IoError> {
        let got = self.inner.next_frame(&mut self.raw)?;
        Ok(self.finish(got, frame))
    }

    fn wait_frame(&mut self, frame: &mut Frame, timeout: std::time::Duration) -> Result<bool, IoError> {
        let got = self.inner.wait_frame(&mut self.raw, timeout)?;
        Ok(self.finish(got, frame))
    }

    fn waits_for_frames(&self) -> bool {
        self.inner.waits_for_frames()
    }

    fn dropped(&self) -> u64 {
        self.inner.dropped() + self.wrong_size
    }

    fn rejects(&self) -> RejectCounts {
        let mut r = self.inner.rejects();
        r.malformed += self.wrong_size;
        r
    }

    fn stamp_clock(&self) -> StampClock {
        self.inner.stamp_clock()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(width: u32, height: u32, hfov: f64) -> PinholeCamera {
        let f = (f64::from(width) / 2.0) / (hfov.to_radians() / 2.0).tan();
        PinholeCamera {
            width,
            height,
            fx: f,
            fy: f,
            cx: (f64::from(width) - 1.0) / 2.0,
            cy: (f64::from(height) - 1.0) / 2.0,
            distortion: [0.0; 5],
            bf: 40.0,
        }
    }

    #[test]
    fn a_69_degree_camera_is_cropped_to_the_policy_angles_and_size() {
        let wide = camera(640, 480, 69.0);
        let crop = FovCrop::for_policy(&wide, 58.0, Some((320, 240))).unwrap().unwrap();
        let out = crop.output();
        assert_eq!((out.width, out.height), (320, 240));
        assert!((hfov_deg(out) - 58.0).abs() < 1e-9, "{}", hfov_deg(out));
        let policy = camera(320, 240, 58.0);
        for (got, want) in [(out.fx, policy.fx), (out.fy, policy.fy), (out.cx, policy.cx), (out.cy, policy.cy)] {
            assert!((got - want).abs() < 1e-9, "{out:?} against {policy:?}");
        }
        // the virtual stereo pair's baseline is the camera's: bf scales with fx
        assert!((out.bf / out.fx - wide.bf / wide.fx).abs() < 1e-12);
        assert!(!crop.rows_short());
    }

    #[test]
    fn the_policy_camera_and_a_narrower_one_are_not_cropped() {
        assert!(FovCrop::for_policy(&camera(640, 480, 58.0), 58.0, Some((320, 240))).unwrap().is_none());
        assert!(FovCrop::for_policy(&camera(640, 480, 58.9), 58.0, Some((320, 240))).unwrap().is_none());
        assert!(FovCrop::for_policy(&camera(640, 480, 55.0), 58.0, Some((320, 240))).unwrap().is_none());
        assert!(FovCrop::for_policy(&camera(640, 480, 59.5), 58.0, Some((320, 240))).unwrap().is_some());
    }

    #[test]
    fn an_off_centre_principal_point_that_leaves_one_side_short_is_refused_naming_it() {
        let mut wide = camera(640, 480, 60.0);
        wide.cx = 400.0; // 240 px to the right edge: 23.4° at this focal length
        let e = FovCrop::new(&wide, 58.0, Some((320, 240))).unwrap_err();
        assert!(matches!(e, CropError::NotCovered { side: "right", .. }), "{e}");
        assert!(e.to_string().contains("right edge"), "{e}");
    }

    #[test]
    fn a_wide_short_camera_keeps_its_rows_and_says_so() {
        // 16:9 at 69° across is 42° down: fewer rows than a 4:3 58° image's 45°.
        let wide = camera(848, 480, 69.0);
        let crop = FovCrop::new(&wide, 58.0, Some((320, 240))).unwrap();
        assert!(crop.rows_short());
        let out = crop.output();
        assert_eq!(out.width, 320);
        assert!(out.height < 240 && out.height > 200, "{}", out.height);
        assert!((out.fx - out.fy).abs() < 1e-9);
    }

    #[test]
    fn pixels_land_where_their_rays_do() {
        // An image whose value is its column (and depth its row): after the crop, each output
        // pixel holds the input column its ray hits.
        let wide = camera(640, 480, 87.0);
        let crop = FovCrop::new(&wide, 58.0, Some((320, 240))).unwrap();
        let mut gray = GrayImage::new(640, 480);
        let mut depth = vec![0.0_f32; 640 * 480];
        for v in 0..480 {
            for u in 0..640 {
                gray.data[v * 640 + u] = (u / 4) as u8;
                depth[v * 640 + u] = v as f32;
            }
        }
        let (mut g, mut d) = (GrayImage::new(1, 1), Vec::new());
        crop.apply(&gray, &depth, &mut g, &mut d);
        assert_eq!((g.width, g.height, d.len()), (320, 240, 320 * 240));
        let out = crop.output();
        for &(u, v) in &[(0_usize, 0_usize), (160, 120), (319, 239), (40, 200)] {
            // the ray through output pixel (u, v) as a direction, then into the input image
            let x = (u as f64 - out.cx) / out.fx;
            let y = (v as f64 - out.cy) / out.fy;
            let (u_in, v_in) = (wide.cx + wide.fx * x, wide.cy + wide.fy * y);
            let expected_gray = u_in / 4.0;
            assert!((f64::from(g.data[v * 320 + u]) - expected_gray).abs() <= 1.0, "({u}, {v})");
            assert!((f64::from(d[v * 320 + u]) - v_in).abs() <= 0.5 + 1e-9, "({u}, {v}): {}", d[v * 320 + u]);
        }
    }

    #[test]
    fn invalid_depth_stays_invalid() {
        let wide = camera(64, 48, 87.0);
        let crop = FovCrop::new(&wide, 58.0, None).unwrap();
        let gray = GrayImage::new(64, 48);
        let depth: Vec<f32> = (0..64 * 48).map(|i| if i % 2 == 0 { 0.0 } else { 3.0 }).collect();
        let (mut g, mut d) = (GrayImage::new(1, 1), Vec::new());
        crop.apply(&gray, &depth, &mut g, &mut d);
        assert!(d.iter().all(|&z| z == 0.0 || z == 3.0));
    }

    #[test]
    fn bad_fields_of_view_and_sizes_are_refused() {
        let wide = camera(640, 480, 69.0);
        assert!(matches!(FovCrop::new(&wide, 0.0, None), Err(CropError::FieldOfView { .. })));
        assert!(matches!(FovCrop::new(&wide, f64::NAN, None), Err(CropError::FieldOfView { .. })));
        assert!(matches!(FovCrop::new(&wide, 58.0, Some((0, 240))), Err(CropError::Size { .. })));
        assert!(matches!(FovCrop::new(&wide, 58.0, Some((320, 0))), Err(CropError::Size { .. })));
    }
}

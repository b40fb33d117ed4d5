//! sensor_msgs/Image and CameraInfo: parsed in place (the pixels borrowed from the received
//! buffer), checked against the camera they must come from, converted to grey and metres.

use super::*;

/// Why an image was refused: each is counted separately, so that an operator can tell a
/// misconfigured driver (encoding, step, size) from a lossy link (malformed, unpaired, stale).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageReject {
    /// Not a CDR `sensor_msgs/Image` (truncated, bad lengths).
    Malformed,
    /// An encoding this role cannot use (colour: rgb8, bgr8, rgba8, bgra8, mono8; depth:
    /// 16UC1, mono16, 32FC1).
    Encoding,
    /// `step` smaller than a row, or the data not `step × height` bytes.
    Step,
    /// Not the calibrated camera's width × height.
    Size,
    /// `is_bigendian` set: multi-byte pixels in big-endian order.
    Endianness,
}

impl ImageReject {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Malformed => "malformed",
            Self::Encoding => "encoding",
            Self::Step => "step",
            Self::Size => "size",
            Self::Endianness => "endianness",
        }
    }
}

impl RejectCounts {
    pub fn add(&mut self, r: ImageReject) {
        match r {
            ImageReject::Malformed => self.malformed += 1,
            ImageReject::Encoding => self.encoding += 1,
            ImageReject::Step => self.step += 1,
            ImageReject::Size => self.size += 1,
            ImageReject::Endianness => self.endianness += 1,
        }
    }
}

/// A `sensor_msgs/Image` borrowing its pixels from the message buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageView<'a> {
    pub stamp: Time,
    pub height: u32,
    pub width: u32,
    pub encoding: &'a str,
    pub is_bigendian: bool,
    pub step: u32,
    pub data: &'a [u8],
}

impl ImageView<'_> {
    /// The header stamp, seconds.
    pub fn stamp_s(&self) -> f64 {
        stamp_s(self.stamp)
    }
}

/// Reads CDR in the byte order its encapsulation header names (alignment counted from the
/// body after the header) with a bounds check on every read.
pub(super) struct CdrReader<'a> {
    pub(super) body: &'a [u8],
    pub(super) at: usize,
    big_endian: bool,
}

impl<'a> CdrReader<'a> {
    fn new(bytes: &'a [u8]) -> Option<Self> {
        let big_endian = match bytes.get(..4)? {
            h if h == wire::CDR_LE_HEADER => false,
            h if h == wire::CDR_BE_HEADER => true,
            _ => return None,
        };
        Some(Self { body: &bytes[4..], at: 0, big_endian })
    }

    fn take(&mut self, n: usize, align: usize) -> Option<&'a [u8]> {
        let start = self.at.next_multiple_of(align);
        let end = start.checked_add(n)?;
        let s = self.body.get(start..end)?;
        self.at = end;
        Some(s)
    }

    fn u32(&mut self) -> Option<u32> {
        let big_endian = self.big_endian;
        self.take(4, 4).map(|b| {
            let b = [b[0], b[1], b[2], b[3]];
            if big_endian { u32::from_be_bytes(b) } else { u32::from_le_bytes(b) }
        })
    }

    fn i32(&mut self) -> Option<i32> {
        self.u32().map(|v| v as i32)
    }

    fn u8(&mut self) -> Option<u8> {
        self.take(1, 1).map(|b| b[0])
    }

    /// A CDR string: length including the closing NUL, the bytes, the NUL.
    fn string(&mut self) -> Option<&'a str> {
        let n = self.u32()? as usize;
        let b = self.take(n, 1)?;
        let (text, nul) = b.split_last().map(|(nul, t)| (t, *nul)).unwrap_or((&[], 0));
        if nul != 0 {
            return None;
        }
        std::str::from_utf8(text).ok()
    }

    fn bytes(&mut self) -> Option<&'a [u8]> {
        let n = self.u32()? as usize;
        self.take(n, 1)
    }
}

/// Writes CDR (little-endian, with the encapsulation header), aligning from the body's start.
pub(super) struct CdrWriter {
    pub(super) out: Vec<u8>,
}

impl CdrWriter {
    fn with_capacity(n: usize) -> Self {
        let mut out = Vec::with_capacity(4 + n);
        out.extend_from_slice(&wire::CDR_LE_HEADER);
        Self { out }
    }

    fn align(&mut self, to: usize) {
        let body = self.out.len() - 4;
        self.out.resize(4 + body.next_multiple_of(to), 0);
    }

    fn u32(&mut self, v: u32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }

    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.out.extend_from_slice(s.as_bytes());
        self.out.push(0);
    }

    fn bytes(&mut self, b: &[u8]) {
        self.u32(b.len() as u32);
        self.out.extend_from_slice(b);
    }
}

/// Encodes a `sensor_msgs/Image` (rows of `step` bytes, little-endian pixels), copying the
/// pixels once; the inverse of [`parse_image`].
pub fn encode_image(image: &ImageView) -> Vec<u8> {
    let mut w = CdrWriter::with_capacity(64 + image.encoding.len() + image.data.len());
    w.u32(image.stamp.sec as u32);
    w.u32(image.stamp.nanosec);
    w.string(IMAGE_FRAME_ID);
    w.u32(image.height);
    w.u32(image.width);
    w.string(image.encoding);
    w.out.push(u8::from(image.is_bigendian));
    w.u32(image.step);
    w.bytes(image.data);
    w.out
}

/// The optical frame images and their calibration are published in.
pub const IMAGE_FRAME_ID: &str = "camera_color_optical_frame";

/// CameraInfo for an undistorted pinhole camera of `width × height`.
pub fn camera_info_of(stamp: Time, camera: &slamnav_slam::PinholeCamera) -> CameraInfo {
    let (fx, fy, cx, cy) = (camera.fx, camera.fy, camera.cx, camera.cy);
    CameraInfo {
        header: Header { stamp, frame_id: IMAGE_FRAME_ID.into() },
        height: camera.height,
        width: camera.width,
        distortion_model: "plumb_bob".into(),
        d: camera.distortion.to_vec(),
        k: [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        ..CameraInfo::default()
    }
}

/// Parses a CDR `sensor_msgs/Image` without copying its pixels. Never panics on any input.
pub fn parse_image(bytes: &[u8]) -> Result<ImageView<'_>, ImageReject> {
    let parse = || {
        let mut r = CdrReader::new(bytes)?;
        let stamp = Time { sec: r.i32()?, nanosec: r.u32()? };
        r.string()?; // frame_id
        let height = r.u32()?;
        let width = r.u32()?;
        let encoding = r.string()?;
        let is_bigendian = r.u8()? != 0;
        let step = r.u32()?;
        let data = r.bytes()?;
        Some(ImageView { stamp, height, width, encoding, is_bigendian, step, data })
    };
    parse().ok_or(ImageReject::Malformed)
}

/// Pixel layouts the colour role reads: bytes per pixel and the (r, g, b) byte offsets.
pub(super) fn colour_layout(encoding: &str) -> Option<(usize, [usize; 3])> {
    match encoding {
        "rgb8" => Some((3, [0, 1, 2])),
        "bgr8" => Some((3, [2, 1, 0])),
        "rgba8" => Some((4, [0, 1, 2])),
        "bgra8" => Some((4, [2, 1, 0])),
        "mono8" | "8UC1" => Some((1, [0, 0, 0])),
        _ => None,
    }
}

/// Checks size, step and data length for `bpp` bytes per pixel; returns the row stride.
pub(super) fn check_layout(img: &ImageView, width: u32, height: u32, bpp: usize) -> Result<usize, ImageReject> {
    if img.width != width || img.height != height {
        return Err(ImageReject::Size);
    }
    let row = width as usize * bpp;
    let step = img.step as usize;
    if step < row || img.data.len() != step * height as usize {
        return Err(ImageReject::Step);
    }
    Ok(step)
}

/// Checks a colour image against the calibration (encoding, size, step) without converting it.
pub fn check_colour(img: &ImageView, width: u32, height: u32) -> Result<(), ImageReject> {
    let (bpp, _) = colour_layout(img.encoding).ok_or(ImageReject::Encoding)?;
    check_layout(img, width, height, bpp).map(|_| ())
}

/// Bytes per pixel of a depth image, or why it cannot be read.
pub(super) fn depth_bpp(img: &ImageView) -> Result<usize, ImageReject> {
    let bpp = match img.encoding {
        "16UC1" | "mono16" => 2,
        "32FC1" => 4,
        _ => return Err(ImageReject::Encoding),
    };
    if img.is_bigendian {
        return Err(ImageReject::Endianness);
    }
    Ok(bpp)
}

/// Checks a depth image against the calibration (encoding, byte order, size, step).
pub fn check_depth(img: &ImageView, width: u32, height: u32) -> Result<(), ImageReject> {
    check_layout(img, width, height, depth_bpp(img)?).map(|_| ())
}

/// Converts a colour image to the tracker's grey plane (BT.601 luma, the TUM reader's
/// formula), into `gray` (width × height).
pub fn colour_to_gray(img: &ImageView, width: u32, height: u32, gray: &mut [u8]) -> Result<(), ImageReject> {
    let (bpp, [r, g, b]) = colour_layout(img.encoding).ok_or(ImageReject::Encoding)?;
    let step = check_layout(img, width, height, bpp)?;
    let w = width as usize;
    if gray.len() != w * height as usize {
        return Err(ImageReject::Size);
    }
    for (out, row) in gray.chunks_exact_mut(w).zip(img.data.chunks_exact(step)) {
        if bpp == 1 {
            out.copy_from_slice(&row[..w]);
            continue;
        }
        for (o, px) in out.iter_mut().zip(row.chunks_exact(bpp)) {
            let (r, g, b) = (u32::from(px[r]), u32::from(px[g]), u32::from(px[b]));
            *o = ((77 * r + 150 * g + 29 * b + 128) >> 8) as u8;
        }
    }
    Ok(())
}

/// Millimetres per metre: REP 118's unit for 16-bit depth images.
pub(super) const MM_PER_M: f32 = 1000.0;

/// Converts a depth image registered to the colour camera to metres (0 where invalid), into
/// `depth_m`. 16UC1/mono16 are millimetres (REP 118), 32FC1 metres with NaN or ±∞ as invalid.
pub fn depth_to_metres(img: &ImageView, width: u32, height: u32, depth_m: &mut [f32]) -> Result<(), ImageReject> {
    let bpp = depth_bpp(img)?;
    let step = check_layout(img, width, height, bpp)?;
    let w = width as usize;
    if depth_m.len() != w * height as usize {
        return Err(ImageReject::Size);
    }
    for (out, row) in depth_m.chunks_exact_mut(w).zip(img.data.chunks_exact(step)) {
        if bpp == 2 {
            for (d, px) in out.iter_mut().zip(row.chunks_exact(2)) {
                *d = f32::from(u16::from_le_bytes([px[0], px[1]])) / MM_PER_M;
            }
        } else {
            for (d, px) in out.iter_mut().zip(row.chunks_exact(4)) {
                let v = f32::from_le_bytes([px[0], px[1], px[2], px[3]]);
                *d = if v.is_finite() && v > 0.0 { v } else { 0.0 };
            }
        }
    }
    Ok(())
}

/// sensor_msgs/RegionOfInterest.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RegionOfInterest {
    pub x_offset: u32,
    pub y_offset: u32,
    pub height: u32,
    pub width: u32,
    pub do_rectify: bool,
}

/// sensor_msgs/CameraInfo.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CameraInfo {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub distortion_model: String,
    pub d: Vec<f64>,
    pub k: [f64; 9],
    pub r: [f64; 9],
    pub p: [f64; 12],
    pub binning_x: u32,
    pub binning_y: u32,
    pub roi: RegionOfInterest,
}

impl CameraInfo {
    /// Whether two messages describe the same calibration (everything but the header, which
    /// changes with every message).
    pub fn same_calibration(&self, other: &CameraInfo) -> bool {
        (self.height, self.width, &self.distortion_model, &self.d, self.k, self.r, self.p)
            == (other.height, other.width, &other.distortion_model, &other.d, other.k, other.r, other.p)
            && (self.binning_x, self.binning_y, self.roi) == (other.binning_x, other.binning_y, other.roi)
    }

    /// The camera as SLAM uses it, or what in the message makes it unusable. `baseline_m` is
    /// the depth sensor's projector–camera baseline (CameraInfo has no field for it).
    pub fn pinhole(&self, baseline_m: f64) -> Result<slamnav_slam::PinholeCamera, String> {
        if self.binning_x > 1 || self.binning_y > 1 || self.roi.width != 0 || self.roi.height != 0 {
            return Err("binning or a region of interest is set: publish the full-resolution calibration".into());
        }
        let mut distortion = [0.0; 5];
        match self.distortion_model.as_str() {
            "plumb_bob" | "rational_polynomial" | "" => {
                for (d, v) in distortion.iter_mut().zip(&self.d) {
                    *d = *v;
                }
                if self.d.iter().skip(5).any(|v| *v != 0.0) {
                    return Err(format!(
                        "{} with {} non-zero coefficients beyond the fifth: publish rectified images",
                        self.distortion_model,
                        self.d.iter().skip(5).filter(|v| **v != 0.0).count()
                    ));
                }
            }
            other => return Err(format!("distortion model \"{other}\" is not supported (plumb_bob is)")),
        }
        let camera = slamnav_slam::PinholeCamera::rgbd(
            self.width,
            self.height,
            [self.k[0], self.k[4], self.k[2], self.k[5]],
            Some(distortion),
            baseline_m,
        );
        if let Some((field, reason)) = camera.intrinsics_problem() {
            return Err(format!("the calibration's {field}: {reason}"));
        }
        Ok(camera)
    }
}

//! ROS 2 messages the runtime exchanges with a robot's ROS graph, as pure encode/decode (no
//! transport): camera images and their calibration in, goals in, pose and status out.
//!
//! Images are parsed by hand, borrowing the pixel data from the received buffer, because a
//! 640×480 colour image is ~1 MB and arrives 10–30 times a second; the small messages go through
//! serde's CDR codec like `Twist` in [`super::wire`]. Type names and RIHS01 hashes are those
//! rmw_zenoh puts in its keys (the hashes are checked against rosbags' own by `scripts/ros2_camera_client.py`).

use super::RejectCounts;
use super::wire::{self, Header, Time, WireError};
use serde::{Deserialize, Serialize};

/// A message type as rmw_zenoh names it in keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RosType {
    /// `package::msg::dds_::Name_`.
    pub dds_name: &'static str,
    /// RIHS01 type hash (the same for every distribution since Iron).
    pub hash: &'static str,
}

pub const IMAGE: RosType = RosType {
    dds_name: "sensor_msgs::msg::dds_::Image_",
    hash: "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47",
};
pub const CAMERA_INFO: RosType = RosType {
    dds_name: "sensor_msgs::msg::dds_::CameraInfo_",
    hash: "RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275",
};
pub const POSE_STAMPED: RosType = RosType {
    dds_name: "geometry_msgs::msg::dds_::PoseStamped_",
    hash: "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
};
pub const ODOMETRY: RosType = RosType {
    dds_name: "nav_msgs::msg::dds_::Odometry_",
    hash: "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
};
pub const TF_MESSAGE: RosType = RosType {
    dds_name: "tf2_msgs::msg::dds_::TFMessage_",
    hash: "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
};
pub const STRING: RosType = RosType {
    dds_name: "std_msgs::msg::dds_::String_",
    hash: "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
};

/// How ROS 2 topics map to zenoh keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KeyStyle {
    /// zenoh-bridge-ros2dds: the key is the topic without its leading slash.
    #[default]
    Bridge,
    /// ROS 2 nodes on rmw_zenoh_cpp: `<domain>/<topic>/<type>/<hash>`, and every message
    /// carries rmw_zenoh's attachment.
    RmwZenoh,
}

/// The key a topic's messages are published on.
pub fn publish_key(style: KeyStyle, domain_id: u32, topic: &str, ty: RosType) -> String {
    let topic = topic.trim_matches('/');
    match style {
        KeyStyle::Bridge => topic.to_string(),
        KeyStyle::RmwZenoh => format!("{domain_id}/{topic}/{}/{}", ty.dds_name, ty.hash),
    }
}

/// The key expression a topic is subscribed on. With rmw_zenoh the hash chunk is a wildcard,
/// so that publishers of distributions that put another hash there (Humble's
/// `TypeHashNotSupported`) are heard too; the type name still has to match.
pub fn subscribe_key(style: KeyStyle, domain_id: u32, topic: &str, ty: RosType) -> String {
    let topic = topic.trim_matches('/');
    match style {
        KeyStyle::Bridge => topic.to_string(),
        KeyStyle::RmwZenoh => format!("{domain_id}/{topic}/{}/*", ty.dds_name),
    }
}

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

pub fn stamp_s(t: Time) -> f64 {
    f64::from(t.sec) + f64::from(t.nanosec) * 1e-9
}

pub fn time_of(seconds: f64) -> Time {
    let sec = seconds.floor();
    let nanosec = ((seconds - sec) * 1e9).round().min(999_999_999.0) as u32;
    Time { sec: sec as i32, nanosec }
}

/// Reads CDR (little-endian, alignment counted from the body after the encapsulation header)
/// with a bounds check on every read.
struct CdrReader<'a> {
    body: &'a [u8],
    at: usize,
}

impl<'a> CdrReader<'a> {
    fn new(bytes: &'a [u8]) -> Option<Self> {
        (bytes.len() >= 4 && bytes[..4] == wire::CDR_LE_HEADER).then(|| Self { body: &bytes[4..], at: 0 })
    }

    fn take(&mut self, n: usize, align: usize) -> Option<&'a [u8]> {
        let start = self.at.next_multiple_of(align);
        let end = start.checked_add(n)?;
        let s = self.body.get(start..end)?;
        self.at = end;
        Some(s)
    }

    fn u32(&mut self) -> Option<u32> {
        self.take(4, 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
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
struct CdrWriter {
    out: Vec<u8>,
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
pub fn camera_info_of(stamp: Time, camera: &crate::slam::PinholeCamera) -> CameraInfo {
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
fn colour_layout(encoding: &str) -> Option<(usize, [usize; 3])> {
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
fn check_layout(img: &ImageView, width: u32, height: u32, bpp: usize) -> Result<usize, ImageReject> {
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
fn depth_bpp(img: &ImageView) -> Result<usize, ImageReject> {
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
const MM_PER_M: f32 = 1000.0;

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
    /// The camera as SLAM uses it, or what in the message makes it unusable. `baseline_m` is
    /// the depth sensor's projector–camera baseline (CameraInfo has no field for it).
    pub fn pinhole(&self, baseline_m: f64) -> Result<crate::slam::PinholeCamera, String> {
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
        let camera = crate::slam::PinholeCamera {
            width: self.width,
            height: self.height,
            fx: self.k[0],
            fy: self.k[4],
            cx: self.k[2],
            cy: self.k[5],
            distortion,
            bf: baseline_m * self.k[0],
        };
        if let Some((field, reason)) = camera.intrinsics_problem() {
            return Err(format!("K gives {field}: {reason}"));
        }
        Ok(camera)
    }
}

/// geometry_msgs/Point.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// geometry_msgs/Quaternion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    pub fn from_yaw(yaw: f64) -> Self {
        Self { x: 0.0, y: 0.0, z: (yaw / 2.0).sin(), w: (yaw / 2.0).cos() }
    }
}

/// geometry_msgs/Pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// geometry_msgs/PoseStamped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

/// A 6×6 row-major covariance (`float64[36]` on the wire: rows of 6, because serde's arrays
/// stop at 32 elements and CDR lays a nested fixed array out the same as a flat one).
pub type Covariance = [[f64; 6]; 6];

/// geometry_msgs/PoseWithCovariance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: Covariance,
}

/// geometry_msgs/TwistWithCovariance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: wire::Twist,
    pub covariance: Covariance,
}

/// nav_msgs/Odometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}

/// geometry_msgs/Transform.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    pub translation: wire::Vector3,
    pub rotation: Quaternion,
}

/// geometry_msgs/TransformStamped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// tf2_msgs/TFMessage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}

/// std_msgs/String.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RosString {
    pub data: String,
}

/// A goal as the runtime takes it: a position in a named frame.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalMessage {
    pub frame_id: String,
    pub x_m: f64,
    pub y_m: f64,
}

/// Decodes rviz's "2D Goal Pose" (`geometry_msgs/PoseStamped`); the orientation is not used
/// (the paper's goal is a position).
pub fn parse_goal(bytes: &[u8]) -> Result<GoalMessage, WireError> {
    let m: PoseStamped = wire::from_cdr(bytes)?;
    let (x, y) = (m.pose.position.x, m.pose.position.y);
    if !(x.is_finite() && y.is_finite()) {
        return Err(WireError::Cdr(format!("goal position ({x}, {y}) is not finite")));
    }
    Ok(GoalMessage { frame_id: m.header.frame_id, x_m: x, y_m: y })
}

/// The frames the pose goes out in.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseFrames {
    /// SLAM's map frame (anchored at the start pose).
    pub map: String,
    /// The robot's frame.
    pub base: String,
}

fn pose_of(x: f64, y: f64, yaw: f64) -> Pose {
    Pose { position: Point { x, y, z: 0.0 }, orientation: Quaternion::from_yaw(yaw) }
}

/// `nav_msgs/Odometry` for SLAM's pose [x, y, yaw] at `stamp_s`, with the body-frame velocity
/// `twist` (forward m/s, turn rad/s). Covariances are all zero: unknown (SLAM gives none).
pub fn odometry(frames: &PoseFrames, stamp_s: f64, pose: [f64; 3], twist: (f64, f64)) -> Odometry {
    Odometry {
        header: Header { stamp: time_of(stamp_s), frame_id: frames.map.clone() },
        child_frame_id: frames.base.clone(),
        pose: PoseWithCovariance { pose: pose_of(pose[0], pose[1], pose[2]), covariance: [[0.0; 6]; 6] },
        twist: TwistWithCovariance { twist: wire::twist(twist.0, twist.1), covariance: [[0.0; 6]; 6] },
    }
}

pub fn pose_stamped(frames: &PoseFrames, stamp_s: f64, pose: [f64; 3]) -> PoseStamped {
    PoseStamped {
        header: Header { stamp: time_of(stamp_s), frame_id: frames.map.clone() },
        pose: pose_of(pose[0], pose[1], pose[2]),
    }
}

/// The `map → base` transform for tf.
pub fn transform(frames: &PoseFrames, stamp_s: f64, pose: [f64; 3]) -> TfMessage {
    TfMessage {
        transforms: vec![TransformStamped {
            header: Header { stamp: time_of(stamp_s), frame_id: frames.map.clone() },
            child_frame_id: frames.base.clone(),
            transform: Transform {
                translation: wire::Vector3 { x: pose[0], y: pose[1], z: 0.0 },
                rotation: Quaternion::from_yaw(pose[2]),
            },
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A CDR Image as a ROS 2 publisher writes it.
    pub(crate) fn image_cdr(stamp: Time, w: u32, h: u32, encoding: &str, step: u32, data: &[u8]) -> Vec<u8> {
        #[derive(Serialize)]
        struct Image<'a> {
            header: Header,
            height: u32,
            width: u32,
            encoding: String,
            is_bigendian: u8,
            step: u32,
            data: &'a [u8],
        }
        let m = Image {
            header: Header { stamp, frame_id: "camera_color_optical_frame".into() },
            height: h,
            width: w,
            encoding: encoding.into(),
            is_bigendian: 0,
            step,
            data,
        };
        wire::to_cdr(&m).unwrap()
    }

    #[test]
    fn keys_for_both_styles() {
        assert_eq!(publish_key(KeyStyle::Bridge, 0, "/slamnav/odom", ODOMETRY), "slamnav/odom");
        assert_eq!(
            publish_key(KeyStyle::RmwZenoh, 3, "/slamnav/odom", ODOMETRY),
            format!("3/slamnav/odom/nav_msgs::msg::dds_::Odometry_/{}", ODOMETRY.hash)
        );
        assert_eq!(
            subscribe_key(KeyStyle::RmwZenoh, 0, "camera/color/image_raw", IMAGE),
            "0/camera/color/image_raw/sensor_msgs::msg::dds_::Image_/*"
        );
    }

    #[test]
    fn colour_and_depth_images_convert_with_padding_and_every_layout_error_is_named() {
        let t = Time { sec: 5, nanosec: 250_000_000 };
        // 3×2 bgr8 with a 2-byte row padding.
        let mut data = Vec::new();
        for _ in 0..2 {
            data.extend_from_slice(&[0, 0, 255, 0, 255, 0, 255, 0, 0, 9, 9]);
        }
        let bytes = image_cdr(t, 3, 2, "bgr8", 11, &data);
        let img = parse_image(&bytes).unwrap();
        assert_eq!(encode_image(&img), bytes, "our encoder writes what serde's CDR writes");
        assert_eq!((img.width, img.height, img.encoding, img.stamp_s()), (3, 2, "bgr8", 5.25));
        let mut gray = vec![0u8; 6];
        colour_to_gray(&img, 3, 2, &mut gray).unwrap();
        // Red, green, blue at full scale by the BT.601 weights 77, 150, 29 (/256, rounded).
        assert_eq!(gray[..3], [77, 149, 29]);
        assert_eq!(gray[3..], gray[..3]);

        let depth: Vec<u8> = [1500u16, 0, 65535, 250].iter().flat_map(|v| v.to_le_bytes()).collect();
        let bytes = image_cdr(t, 2, 2, "16UC1", 4, &depth);
        let mut m = vec![0f32; 4];
        depth_to_metres(&parse_image(&bytes).unwrap(), 2, 2, &mut m).unwrap();
        assert_eq!(m, [1.5, 0.0, 65.535, 0.25]);
        let metres: Vec<u8> = [1.25f32, f32::NAN, -1.0, f32::INFINITY].iter().flat_map(|v| v.to_le_bytes()).collect();
        let bytes = image_cdr(t, 2, 2, "32FC1", 8, &metres);
        depth_to_metres(&parse_image(&bytes).unwrap(), 2, 2, &mut m).unwrap();
        assert_eq!(m, [1.25, 0.0, 0.0, 0.0]);

        let check = |bytes: Vec<u8>, want: ImageReject| {
            let r = parse_image(&bytes).and_then(|img| depth_to_metres(&img, 2, 2, &mut [0.0; 4]));
            assert_eq!(r, Err(want));
        };
        check(image_cdr(t, 2, 2, "yuv422", 4, &depth), ImageReject::Encoding);
        check(image_cdr(t, 2, 2, "16UC1", 4, &depth[..6]), ImageReject::Step);
        check(image_cdr(t, 2, 2, "16UC1", 3, &depth[..6]), ImageReject::Step);
        check(image_cdr(t, 4, 1, "16UC1", 8, &depth), ImageReject::Size);
        let mut be = image_cdr(t, 2, 2, "16UC1", 4, &depth);
        // is_bigendian sits right after the encoding string.
        let at = be.windows(6).position(|w| w == b"16UC1\0").unwrap() + 6;
        be[at] = 1;
        check(be, ImageReject::Endianness);
        let good = image_cdr(t, 2, 2, "16UC1", 4, &depth);
        for cut in [0, 3, 4, 10, good.len() - 1] {
            check(good[..cut].to_vec(), ImageReject::Malformed);
        }
    }

    #[test]
    fn camera_info_gives_the_pinhole_and_refuses_what_slam_cannot_use() {
        let mut info = CameraInfo {
            height: 480,
            width: 640,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [577.3, 0.0, 319.5, 0.0, 577.3, 239.5, 0.0, 0.0, 1.0],
            ..Default::default()
        };
        let round: CameraInfo = wire::from_cdr(&wire::to_cdr(&info).unwrap()).unwrap();
        assert_eq!(round, info);
        let cam = info.pinhole(0.075).unwrap();
        assert_eq!((cam.width, cam.fx, cam.cy), (640, 577.3, 239.5));
        assert!((cam.bf - 0.075 * 577.3).abs() < 1e-12);
        info.k[0] = 0.0;
        assert!(info.pinhole(0.075).unwrap_err().contains("fx"));
        info.k[0] = 577.3;
        info.distortion_model = "equidistant".into();
        assert!(info.pinhole(0.075).unwrap_err().contains("equidistant"));
    }

    #[test]
    fn goals_decode_and_poses_encode() {
        let frames = PoseFrames { map: "map".into(), base: "base_link".into() };
        let goal = pose_stamped(&frames, 12.5, [2.0, -1.0, 0.3]);
        let g = parse_goal(&wire::to_cdr(&goal).unwrap()).unwrap();
        assert_eq!(g, GoalMessage { frame_id: "map".into(), x_m: 2.0, y_m: -1.0 });
        let mut bad = goal.clone();
        bad.pose.position.x = f64::NAN;
        assert!(parse_goal(&wire::to_cdr(&bad).unwrap()).is_err());
        assert!(parse_goal(&[0, 1, 0, 0, 1]).is_err());
        let odom = odometry(&frames, 12.5, [2.0, -1.0, 0.3], (0.05, 0.1));
        let back: Odometry = wire::from_cdr(&wire::to_cdr(&odom).unwrap()).unwrap();
        assert_eq!(back, odom);
        assert!((back.pose.pose.orientation.z - 0.15f64.sin()).abs() < 1e-12);
        assert_eq!(time_of(12.5), Time { sec: 12, nanosec: 500_000_000 });
    }
}

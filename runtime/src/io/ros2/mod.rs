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

mod image;
mod messages;

pub use image::*;
pub use messages::*;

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

const NS_PER_S: i64 = 1_000_000_000;

/// A stamp as integer nanoseconds, exactly.
pub fn stamp_ns(t: Time) -> i64 {
    i64::from(t.sec) * NS_PER_S + i64::from(t.nanosec)
}

/// A stamp in seconds, computed from its nanoseconds as an `RgbdFrame`'s `timestamp_ns` is
/// (`ns × 1e-9`): the same capture time gives the same seconds, to the bit, over either camera
/// path, and SLAM's keyframe spacing (which compares stamps) sees the same frames.
pub fn stamp_s(t: Time) -> f64 {
    stamp_ns(t) as f64 * 1e-9
}

/// The stamp of a capture time in nanoseconds, exactly (times past 2038 saturate `sec`).
pub fn time_of_ns(ns: u64) -> Time {
    let per_s = NS_PER_S as u64;
    let sec = i32::try_from(ns / per_s).unwrap_or(i32::MAX);
    Time { sec, nanosec: (ns % per_s) as u32 }
}

pub fn time_of(seconds: f64) -> Time {
    let sec = seconds.floor();
    let nanosec = ((seconds - sec) * 1e9).round().min(999_999_999.0) as u32;
    Time { sec: sec as i32, nanosec }
}

/// A 6×6 row-major covariance (`float64[36]` on the wire: rows of 6, because serde's arrays
/// stop at 32 elements and CDR lays a nested fixed array out the same as a flat one).
pub type Covariance = [[f64; 6]; 6];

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
        // A calibration claiming 100000 × 100000 is refused before any frame is allocated from it.
        info.distortion_model = "plumb_bob".into();
        (info.width, info.height) = (100_000, 100_000);
        info.k[2] = 50_000.0;
        info.k[5] = 50_000.0;
        let e = info.pinhole(0.075).unwrap_err();
        assert!(e.contains("width") && e.contains("100000 px: each side must be 1–4096 px"), "{e}");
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
        // Nanoseconds travel exactly, and give the seconds an RgbdFrame's stamp gives.
        for ns in [0u64, 1, 300_000_000, 1_300_000_000, 10_300_000_001, 1_766_000_000_123_456_789] {
            let t = time_of_ns(ns);
            assert_eq!(stamp_ns(t), ns as i64, "{ns}");
            assert_eq!(stamp_s(t).to_bits(), (ns as f64 * 1e-9).to_bits(), "{ns}");
        }
    }
}

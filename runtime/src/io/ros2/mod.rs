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
pub mod tf;

pub use image::*;
pub use messages::*;

/// A message type as rmw_zenoh names it in keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RosType {
    /// `package::msg::dds_::Name_`.
    pub dds_name: &'static str,
    /// RIHS01 type hash (the same for every distribution since Iron; Humble keys carry
    /// [`HUMBLE_TYPE_HASH`] instead).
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

pub const TWIST: RosType = RosType {
    dds_name: "geometry_msgs::msg::dds_::Twist_",
    hash: "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
};
pub const TWIST_STAMPED: RosType = RosType {
    dds_name: "geometry_msgs::msg::dds_::TwistStamped_",
    hash: "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64",
};

/// What rmw_zenoh on Humble puts in a key's type-hash chunk: Humble has no type hashes.
pub const HUMBLE_TYPE_HASH: &str = "TypeHashNotSupported";

/// The ROS 2 distribution of the robot's graph, where it changes the keys: rmw_zenoh on Humble
/// keys every topic with [`HUMBLE_TYPE_HASH`], later distributions with the RIHS01 hash.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RosDistro {
    Humble,
    Iron,
    #[default]
    Jazzy,
    Kilted,
    Rolling,
}

impl RosDistro {
    /// The type-hash chunk of `ty`'s keys on this distribution.
    pub fn type_hash(self, ty: RosType) -> &'static str {
        match self {
            RosDistro::Humble => HUMBLE_TYPE_HASH,
            RosDistro::Iron | RosDistro::Jazzy | RosDistro::Kilted | RosDistro::Rolling => ty.hash,
        }
    }
}

/// Where the node's topics live: how they map to zenoh keys, the ROS domain, the distribution
/// and the namespace. One value, taken by every topic the runtime subscribes or publishes
/// (camera, goals, pose, status, tf, cmd_vel), so they cannot disagree.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Graph {
    pub style: KeyStyle,
    pub domain_id: u32,
    pub distro: RosDistro,
    /// Without slashes at either end; empty: the root namespace.
    pub namespace: String,
}

impl Graph {
    /// A topic's full name without the leading slash, as ROS resolves it: a relative name
    /// (`cmd_vel`) goes under the namespace (`robot1/cmd_vel`), an absolute one (`/cmd_vel`)
    /// does not.
    pub fn resolve(&self, topic: &str) -> String {
        match topic.strip_prefix('/') {
            Some(absolute) => absolute.trim_end_matches('/').to_string(),
            None if self.namespace.is_empty() => topic.trim_end_matches('/').to_string(),
            None => format!("{}/{}", self.namespace, topic.trim_end_matches('/')),
        }
    }

    /// The key a topic's messages are published on.
    pub fn publish_key(&self, topic: &str, ty: RosType) -> String {
        let topic = self.resolve(topic);
        match self.style {
            KeyStyle::Bridge => topic,
            KeyStyle::RmwZenoh => format!("{}/{topic}/{}/{}", self.domain_id, ty.dds_name, self.distro.type_hash(ty)),
        }
    }

    /// The key expression a topic is subscribed on. With rmw_zenoh the hash chunk is a
    /// wildcard, so that publishers of any distribution are heard (Humble's
    /// `TypeHashNotSupported` or a RIHS01 hash); the type name still has to match.
    pub fn subscribe_key(&self, topic: &str, ty: RosType) -> String {
        let topic = self.resolve(topic);
        match self.style {
            KeyStyle::Bridge => topic,
            KeyStyle::RmwZenoh => format!("{}/{topic}/{}/*", self.domain_id, ty.dds_name),
        }
    }
}

/// Checks a ROS namespace (`robot1`, `/fleet/tb4_2`): tokens of letters, digits and
/// underscores, none starting with a digit, separated by single slashes. Returns it without
/// its outer slashes.
pub fn check_namespace(namespace: &str) -> Result<String, String> {
    let inner = namespace.trim_matches('/');
    if inner.is_empty() {
        return Ok(String::new());
    }
    for token in inner.split('/') {
        let first = token.chars().next();
        if first.is_none() {
            return Err(format!("{namespace:?} has an empty token (\"//\")"));
        }
        if first.is_some_and(|c| c.is_ascii_digit()) {
            return Err(format!("{namespace:?}: token {token:?} starts with a digit"));
        }
        if let Some(c) = token.chars().find(|c| !(c.is_ascii_alphanumeric() || *c == '_')) {
            return Err(format!("{namespace:?}: {c:?} is not a letter, digit or underscore"));
        }
    }
    Ok(inner.to_string())
}

const NS_PER_S: i64 = 1_000_000_000;

/// A stamp as integer nanoseconds, exactly.
pub fn stamp_ns(t: Time) -> i64 {
    i64::from(t.sec) * NS_PER_S + i64::from(t.nanosec)
}

/// The same as the unsigned nanoseconds frames and outputs carry; 0 for a stamp before 1970.
pub fn stamp_ns_since_epoch(t: Time) -> u64 {
    u64::try_from(stamp_ns(t)).unwrap_or(0)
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

/// A 6×6 row-major covariance (`float64[36]` on the wire: rows of 6, because serde's arrays
/// stop at 32 elements and CDR lays a nested fixed array out the same as a flat one).
pub type Covariance = [[f64; 6]; 6];

/// A stamp this far behind the last one used is not a late image but a new timeline: the last
/// stamp was an outlier (one image stamped a day ahead) or the driver's clock restarted. Going
/// on from it keeps one bad stamp from making every later image stale; the image's age is
/// still judged by the loop from its own stamp.
const STAMP_JUMP_BACK_S: f64 = 1.0;

/// Whether `stamp_s` comes after `last_s` on the camera's timeline (see [`STAMP_JUMP_BACK_S`]).
pub fn after_last(last_s: Option<f64>, stamp_s: f64) -> bool {
    last_s.is_none_or(|t| stamp_s > t || t - stamp_s > STAMP_JUMP_BACK_S)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `sensor_msgs/Image` as serde writes it, for building test messages in either byte order.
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

    fn image<'a>(stamp: Time, w: u32, h: u32, encoding: &str, step: u32, data: &'a [u8]) -> Image<'a> {
        Image {
            header: Header { stamp, frame_id: "camera_color_optical_frame".into() },
            height: h,
            width: w,
            encoding: encoding.into(),
            is_bigendian: 0,
            step,
            data,
        }
    }

    /// A CDR Image as a ROS 2 publisher writes it.
    pub(crate) fn image_cdr(stamp: Time, w: u32, h: u32, encoding: &str, step: u32, data: &[u8]) -> Vec<u8> {
        wire::to_cdr(&image(stamp, w, h, encoding, step, data)).unwrap()
    }

    /// The same message with a big-endian body, as a big-endian machine's publisher writes it.
    fn big_endian<T: Serialize>(message: &T) -> Vec<u8> {
        let mut out = wire::CDR_BE_HEADER.to_vec();
        out.extend(cdr_encoding::to_vec::<T, byteorder::BigEndian>(message).unwrap());
        out
    }

    /// A valid big-endian message is read as the little-endian one, not refused as malformed:
    /// an image (hand-parsed) and a goal (serde).
    #[test]
    fn big_endian_cdr_decodes_as_little_endian_does() {
        let t = Time { sec: 1_766_000_000, nanosec: 123_456_789 };
        let data: Vec<u8> = (0..2 * 3 * 3).map(|i| i as u8).collect();
        let le = image_cdr(t, 3, 2, "rgb8", 9, &data);
        let be = big_endian(&image(t, 3, 2, "rgb8", 9, &data));
        assert_ne!(le, be);
        let (a, b) = (parse_image(&le).unwrap(), parse_image(&be).unwrap());
        assert_eq!(
            (a.stamp, a.width, a.height, a.encoding, a.step, a.data),
            (b.stamp, b.width, b.height, b.encoding, b.step, b.data)
        );
        let frames = PoseFrames { map: "map".into(), base: "base_link".into(), odom: "odom".into() };
        let goal = pose_stamped(&frames, t, [2.0, -1.0, 0.3]);
        assert_eq!(parse_goal(&big_endian(&goal)).unwrap(), parse_goal(&wire::to_cdr(&goal).unwrap()).unwrap());
        // Neither header: refused.
        let mut other = le.clone();
        other[1] = 0x02;
        assert_eq!(parse_image(&other).err(), Some(ImageReject::Malformed));
    }

    #[test]
    fn keys_for_both_styles() {
        let bridge = Graph::default();
        assert_eq!(bridge.publish_key("/slamnav/odom", ODOMETRY), "slamnav/odom");
        let rmw = Graph { style: KeyStyle::RmwZenoh, domain_id: 3, ..Graph::default() };
        assert_eq!(
            rmw.publish_key("/slamnav/odom", ODOMETRY),
            format!("3/slamnav/odom/nav_msgs::msg::dds_::Odometry_/{}", ODOMETRY.hash)
        );
        assert_eq!(
            Graph { domain_id: 0, ..rmw }.subscribe_key("camera/color/image_raw", IMAGE),
            "0/camera/color/image_raw/sensor_msgs::msg::dds_::Image_/*"
        );
    }

    /// Humble's rmw_zenoh keys carry no type hash; every later distribution's carry RIHS01.
    #[test]
    fn humble_and_jazzy_keys_differ_only_in_the_hash_chunk() {
        let graph = |distro| Graph { style: KeyStyle::RmwZenoh, domain_id: 0, distro, namespace: String::new() };
        assert_eq!(
            graph(RosDistro::Humble).publish_key("cmd_vel", TWIST),
            "0/cmd_vel/geometry_msgs::msg::dds_::Twist_/TypeHashNotSupported"
        );
        assert_eq!(
            graph(RosDistro::Jazzy).publish_key("cmd_vel", TWIST),
            "0/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
        );
        for distro in [RosDistro::Iron, RosDistro::Kilted, RosDistro::Rolling] {
            assert_eq!(
                graph(distro).publish_key("tf", TF_MESSAGE),
                graph(RosDistro::Jazzy).publish_key("tf", TF_MESSAGE)
            );
        }
        // One subscription hears both.
        assert_eq!(
            graph(RosDistro::Humble).subscribe_key("goal_pose", POSE_STAMPED),
            graph(RosDistro::Jazzy).subscribe_key("goal_pose", POSE_STAMPED)
        );
    }

    #[test]
    fn relative_topics_go_under_the_namespace_and_absolute_ones_do_not() {
        let g = Graph { style: KeyStyle::RmwZenoh, domain_id: 5, distro: RosDistro::Jazzy, namespace: "robot1".into() };
        assert_eq!(g.resolve("cmd_vel"), "robot1/cmd_vel");
        assert_eq!(g.resolve("camera/color/image_raw"), "robot1/camera/color/image_raw");
        assert_eq!(g.resolve("/tf"), "tf");
        assert!(g.publish_key("tf", TF_MESSAGE).starts_with("5/robot1/tf/tf2_msgs::msg::dds_::TFMessage_/RIHS01_"));
        assert_eq!(Graph { style: KeyStyle::Bridge, ..g }.subscribe_key("goal_pose", POSE_STAMPED), "robot1/goal_pose");
        assert_eq!(check_namespace("/fleet/tb4_2/"), Ok("fleet/tb4_2".into()));
        assert_eq!(check_namespace(""), Ok(String::new()));
        for bad in ["robot 1", "2robot", "a//b", "ros-1"] {
            assert!(check_namespace(bad).is_err(), "{bad}");
        }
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
        let frames = PoseFrames { map: "map".into(), base: "base_link".into(), odom: "odom".into() };
        let goal = pose_stamped(&frames, time_of_ns(12_500_000_000), [2.0, -1.0, 0.3]);
        let g = parse_goal(&wire::to_cdr(&goal).unwrap()).unwrap();
        assert_eq!(g, GoalMessage { frame_id: "map".into(), x_m: 2.0, y_m: -1.0 });
        let mut bad = goal.clone();
        bad.pose.position.x = f64::NAN;
        assert!(parse_goal(&wire::to_cdr(&bad).unwrap()).is_err());
        assert!(parse_goal(&[0, 1, 0, 0, 1]).is_err());
        let odom = odometry(&frames, time_of_ns(12_500_000_000), [2.0, -1.0, 0.3], (0.05, 0.1));
        let back: Odometry = wire::from_cdr(&wire::to_cdr(&odom).unwrap()).unwrap();
        assert_eq!(back, odom);
        assert!((back.pose.pose.orientation.z - 0.15f64.sin()).abs() < 1e-12);
        // Nanoseconds travel exactly, and give the seconds an RgbdFrame's stamp gives.
        for ns in [0u64, 1, 300_000_000, 1_300_000_000, 10_300_000_001, 1_766_000_000_123_456_789] {
            let t = time_of_ns(ns);
            assert_eq!(stamp_ns(t), ns as i64, "{ns}");
            assert_eq!(stamp_s(t).to_bits(), (ns as f64 * 1e-9).to_bits(), "{ns}");
        }
    }
}

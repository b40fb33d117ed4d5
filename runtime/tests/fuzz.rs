//! Property-based fuzzing of every decoder that reads outside input: the policy file, the
//! `RgbdFrame` and ROS 2 (CDR) messages, the status message, CAN frames, the config loader, TUM
//! dataset folders and PNG files. Inputs are random bytes and mutations of valid inputs (bytes
//! flipped, cut short, lengths rewritten); the property is that each decoder returns (Ok or a
//! clear Err) without panicking or aborting — an allocation sized by a hostile length field
//! aborts the process and fails the run. Case counts are bounded so that the suite runs in
//! seconds in CI (docs/runtime.md, "Reliability").

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use proptest::prelude::*;
use slamnav_runtime::config::{RuntimeConfig, parse_toml};
use slamnav_runtime::encode::ObservationSpec;
use slamnav_runtime::io::sink::can;
use slamnav_runtime::io::{Heartbeat, ros2, wire};
use slamnav_runtime::policy::{self, POLICY_FORMAT_VERSION, POLICY_MAGIC};
use std::path::PathBuf;

/// Cases per property for in-memory decoders, and for those that touch files.
const CASES: u32 = 2000;
const FILE_CASES: u32 = 200;

/// Applies `edits` (position, byte) to `bytes` and cuts it to `keep` of its length.
fn mutate(mut bytes: Vec<u8>, edits: &[(usize, u8)], keep: f64) -> Vec<u8> {
    if bytes.is_empty() {
        return bytes;
    }
    for &(at, b) in edits {
        let n = bytes.len();
        bytes[at % n] = b;
    }
    let len = ((bytes.len() as f64) * keep).round() as usize;
    bytes.truncate(len.min(bytes.len()));
    bytes
}

fn edits() -> impl Strategy<Value = Vec<(usize, u8)>> {
    proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8)
}

fn valid_policy_payload() -> Vec<u8> {
    let body = policy::synthetic_policy(ObservationSpec::paper(12), &[8, 8], 1);
    let file = policy::encode_policy(&body).unwrap();
    // magic 8, version 4, length 8, payload, crc 4
    file[20..file.len() - 4].to_vec()
}

/// A policy file around `payload` with a correct checksum, so that mutations reach the body
/// decoder instead of stopping at the checksum.
fn frame_policy(payload: &[u8]) -> Vec<u8> {
    let mut out = POLICY_MAGIC.to_vec();
    out.extend_from_slice(&POLICY_FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    out.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    out
}

fn valid_rgbd() -> Vec<u8> {
    let (w, h) = (8u32, 6u32);
    let gray: Vec<u8> = (0..w * h).map(|i| i as u8).collect();
    let depth: Vec<u16> = (0..w * h).map(|i| 500 + i as u16).collect();
    wire::encode_rgbd(&wire::rgbd_header(7, w, h, 0), &gray, &depth).unwrap()
}

fn valid_image(encoding: &str, bpp: u32) -> Vec<u8> {
    let (w, h) = (4u32, 3u32);
    let data: Vec<u8> = (0..w * h * bpp).map(|i| i as u8).collect();
    ros2::encode_image(&ros2::ImageView {
        stamp: wire::Time { sec: 3, nanosec: 4 },
        height: h,
        width: w,
        encoding,
        is_bigendian: false,
        step: w * bpp,
        data: &data,
    })
}

fn configs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs")
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(CASES))]

    #[test]
    fn policy_files_never_panic(raw in proptest::collection::vec(any::<u8>(), 0..512), e in edits(), keep in 0.0f64..1.0) {
        let _ = policy::decode_policy(&raw, "fuzz");
        // The body decoder behind a valid checksum.
        let body = mutate(valid_policy_payload(), &e, 1.0 - keep * 0.2);
        let _ = policy::decode_policy(&frame_policy(&body), "fuzz");
        // The framing itself.
        let file = policy::encode_policy(&policy::synthetic_policy(ObservationSpec::paper(12), &[8, 8], 1)).unwrap();
        let _ = policy::decode_policy(&mutate(file, &e, keep), "fuzz");
    }

    #[test]
    fn rgbd_frames_never_panic(raw in proptest::collection::vec(any::<u8>(), 0..512), e in edits(), keep in 0.0f64..1.0) {
        let (mut g, mut d) = (vec![0u8; 48], vec![0f32; 48]);
        let _ = wire::decode_rgbd(&raw, 8, 6, 1000.0, &mut g, &mut d);
        let _ = wire::decode_rgbd(&mutate(valid_rgbd(), &e, keep), 8, 6, 1000.0, &mut g, &mut d);
    }

    #[test]
    fn ros2_images_never_panic(raw in proptest::collection::vec(any::<u8>(), 0..256), e in edits(), keep in 0.0f64..1.0) {
        let (mut g, mut d) = (vec![0u8; 12], vec![0f32; 12]);
        for bytes in [raw.clone(), mutate(valid_image("rgb8", 3), &e, keep), mutate(valid_image("32FC1", 4), &e, keep)] {
            if let Ok(img) = ros2::parse_image(&bytes) {
                let _ = ros2::check_colour(&img, 4, 3);
                let _ = ros2::check_depth(&img, 4, 3);
                let _ = ros2::colour_to_gray(&img, 4, 3, &mut g);
                let _ = ros2::depth_to_metres(&img, 4, 3, &mut d);
            }
        }
    }

    #[test]
    fn small_ros2_messages_never_panic(raw in proptest::collection::vec(any::<u8>(), 0..256), e in edits(), keep in 0.0f64..1.0) {
        let camera = slamnav_slam::PinholeCamera {
            width: 640, height: 480, fx: 577.3, fy: 577.3, cx: 319.5, cy: 239.5, distortion: [0.0; 5], bf: 0.0,
        };
        let info = wire::to_cdr(&ros2::camera_info_of(wire::Time::default(), &camera)).unwrap();
        let frames = ros2::PoseFrames { map: "map".into(), base: "base_link".into(), odom: "odom".into() };
        let goal = wire::to_cdr(&ros2::pose_stamped(&frames, ros2::time_of_ns(1_000_000_000), [1.0, 2.0, 0.3])).unwrap();
        for bytes in [raw.clone(), mutate(info, &e, keep)] {
            if let Ok(i) = wire::from_cdr::<ros2::CameraInfo>(&bytes) {
                let _ = i.pinhole(0.075);
            }
        }
        for bytes in [raw.clone(), mutate(goal, &e, keep)] {
            let _ = ros2::parse_goal(&bytes);
        }
        let _ = wire::from_cdr::<wire::Twist>(&raw);
        let _ = wire::from_cdr::<wire::TwistStamped>(&raw);
    }

    #[test]
    fn status_and_can_frames_never_panic(raw in proptest::collection::vec(any::<u8>(), 0..256), frame in any::<[u8; 8]>()) {
        let _ = Heartbeat::from_json(&raw);
        let _ = can::decode_drive(&frame);
    }

    #[test]
    fn configs_never_panic(e in proptest::collection::vec((any::<usize>(), proptest::sample::select(
        vec![b'=', b'"', b'[', b']', b'\n', b'-', b'.', b'0', b'9', b'e', b'x', b'#', b' ', b',', 0xFF]
    )), 0..6), keep in 0.5f64..1.0) {
        for name in ["sim.toml", "turtlebot.toml", "turtlebot4.toml"] {
            let text = std::fs::read(configs().join(name)).unwrap();
            let text = String::from_utf8_lossy(&mutate(text, &e, keep)).into_owned();
            if let Ok(cfg) = parse_toml::<RuntimeConfig>(&text, name) {
                let _ = cfg.validate(name);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(FILE_CASES))]

    #[test]
    fn png_files_never_panic(raw in proptest::collection::vec(any::<u8>(), 0..256), e in edits(), keep in 0.0f64..1.0) {
        let dir = tempfile::tempdir().unwrap();
        let good = dir.path().join("good.png");
        slamnav_runtime::dataset::png_io::write_gray16(&good, 6, 4, &[1000u16; 24]).unwrap();
        let bad = dir.path().join("bad.png");
        std::fs::write(&bad, mutate(std::fs::read(&good).unwrap(), &e, keep)).unwrap();
        let _ = slamnav_runtime::dataset::png_io::read(&bad);
        let _ = slamnav_runtime::dataset::png_io::read_sized(&bad, 6, 4);
        std::fs::write(&bad, &raw).unwrap();
        let _ = slamnav_runtime::dataset::png_io::read(&bad);
    }

    #[test]
    fn tum_folders_never_panic(
        lists in proptest::collection::vec(proptest::sample::select(vec![
            "0.0 rgb/a.png", "0.033 rgb/b.png", "nan rgb/a.png", "1e308 x", "0.0", "# c", "0.0 ../../etc/passwd",
            "-1 rgb/a.png", "0.0 rgb/a.png extra", "", "\u{0}",
        ]), 0..6),
        camera in proptest::sample::select(vec![
            "[intrinsics]\nwidth = 6\nheight = 4\nfx = 5.0\nfy = 5.0\ncx = 2.5\ncy = 1.5\n",
            "[intrinsics]\nwidth = 6\nheight = 4\nfx = 0.0\nfy = 5.0\ncx = 2.5\ncy = 1.5\n",
            "[intrinsics]\nwidth = 100000\nheight = 100000\nfx = 5.0\nfy = 5.0\ncx = 2.5\ncy = 1.5\n",
            "depth_factor = -1\n",
            "not toml",
            "",
        ]),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path();
        std::fs::create_dir(p.join("rgb")).unwrap();
        std::fs::create_dir(p.join("depth")).unwrap();
        slamnav_runtime::dataset::png_io::write_rgb8(&p.join("rgb/a.png"), 6, 4, &[90u8; 72]).unwrap();
        slamnav_runtime::dataset::png_io::write_gray16(&p.join("depth/a.png"), 6, 4, &[5000u16; 24]).unwrap();
        let text = lists.join("\n");
        std::fs::write(p.join("rgb.txt"), &text).unwrap();
        std::fs::write(p.join("depth.txt"), text.replace("rgb/", "depth/")).unwrap();
        std::fs::write(p.join("camera.toml"), camera).unwrap();
        if let Ok(seq) = slamnav_runtime::dataset::tum::TumSequence::open(p, None) {
            for i in 0..seq.frames.len().min(3) {
                let _ = seq.load(i, 6, 4);
            }
        }
        let _ = slamnav_runtime::io::source::tum::TumSource::open(p);
    }
}

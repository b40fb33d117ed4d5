//! Message formats that cross the network, as pure encode/decode (no transport): the
//! `RgbdFrame` camera message and ROS 2 `geometry_msgs/Twist(Stamped)` in CDR.

use serde::{Deserialize, Serialize};

/// `RgbdFrame` wire version this build reads and writes.
pub const RGBD_FRAME_VERSION: u16 = 1;
const RGBD_MAGIC: [u8; 4] = *b"SNRF";

/// Header of an `RgbdFrame` message: postcard, followed by the raw planes (Gray8 then
/// depth as u16 little-endian, millimetres, 0 = invalid).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RgbdHeader {
    pub magic: [u8; 4],
    pub version: u16,
    pub timestamp_ns: u64,
    pub width: u32,
    pub height: u32,
    /// Which camera calibration the frame was taken with (configs name it).
    pub intrinsics_id: u32,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    #[error("RgbdFrame: {0}")]
    Frame(String),
    #[error("CDR: {0}")]
    Cdr(String),
}

/// Encodes a frame: header, gray plane, depth plane.
pub fn encode_rgbd(header: &RgbdHeader, gray: &[u8], depth_mm: &[u16]) -> Result<Vec<u8>, WireError> {
    let n = header.width as usize * header.height as usize;
    if gray.len() != n || depth_mm.len() != n {
        return Err(WireError::Frame(format!("planes of {} and {} values for {n} pixels", gray.len(), depth_mm.len())));
    }
    let mut out = postcard::to_stdvec(header).map_err(|e| WireError::Frame(e.to_string()))?;
    out.reserve(3 * n);
    out.extend_from_slice(gray);
    for d in depth_mm {
        out.extend_from_slice(&d.to_le_bytes());
    }
    Ok(out)
}

/// Checks a frame without copying it: magic, version, the expected size and the payload
/// length. Returns the header and the planes. Never panics on any input.
pub fn check_rgbd(bytes: &[u8], width: u32, height: u32) -> Result<(RgbdHeader, &[u8]), WireError> {
    let (header, rest): (RgbdHeader, &[u8]) =
        postcard::take_from_bytes(bytes).map_err(|e| WireError::Frame(format!("header: {e}")))?;
    if header.magic != RGBD_MAGIC {
        return Err(WireError::Frame("not an RgbdFrame (magic)".into()));
    }
    if header.version != RGBD_FRAME_VERSION {
        return Err(WireError::Frame(format!("version {}, this build reads {RGBD_FRAME_VERSION}", header.version)));
    }
    if header.width != width || header.height != height {
        return Err(WireError::Frame(format!(
            "{}×{} frame, the configured camera is {width}×{height}",
            header.width, header.height
        )));
    }
    let n = width as usize * height as usize;
    if rest.len() != 3 * n {
        return Err(WireError::Frame(format!("payload of {} bytes, expected {}", rest.len(), 3 * n)));
    }
    Ok((header, rest))
}

/// Decodes a frame into the caller's buffers (depth converted to metres) after
/// [`check_rgbd`]. Never panics on any input.
pub fn decode_rgbd(
    bytes: &[u8],
    width: u32,
    height: u32,
    depth_units_per_m: f64,
    gray: &mut [u8],
    depth_m: &mut [f32],
) -> Result<RgbdHeader, WireError> {
    let (header, rest) = check_rgbd(bytes, width, height)?;
    let n = width as usize * height as usize;
    if gray.len() != n || depth_m.len() != n {
        return Err(WireError::Frame(format!("buffers of {} and {} values for {n} pixels", gray.len(), depth_m.len())));
    }
    gray.copy_from_slice(&rest[..n]);
    let units = depth_units_per_m as f32;
    for (d, b) in depth_m.iter_mut().zip(rest[n..].chunks_exact(2)) {
        *d = f32::from(u16::from_le_bytes([b[0], b[1]])) / units;
    }
    Ok(header)
}

pub fn rgbd_header(timestamp_ns: u64, width: u32, height: u32, intrinsics_id: u32) -> RgbdHeader {
    RgbdHeader { magic: RGBD_MAGIC, version: RGBD_FRAME_VERSION, timestamp_ns, width, height, intrinsics_id }
}

/// geometry_msgs/Vector3.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// geometry_msgs/Twist.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// builtin_interfaces/Time.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

/// std_msgs/Header.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// geometry_msgs/TwistStamped.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistStamped {
    pub header: Header,
    pub twist: Twist,
}

/// CDR encapsulation header: CDR_LE, no options.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// The same for a big-endian body (what a big-endian machine's publisher writes).
pub const CDR_BE_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// A message as ROS 2 puts it on the wire: encapsulation header + CDR little-endian body.
pub fn to_cdr<T: Serialize>(message: &T) -> Result<Vec<u8>, WireError> {
    let body =
        cdr_encoding::to_vec::<T, byteorder::LittleEndian>(message).map_err(|e| WireError::Cdr(e.to_string()))?;
    let mut out = Vec::with_capacity(4 + body.len());
    out.extend_from_slice(&CDR_LE_HEADER);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Decodes a message in either byte order its encapsulation header names: ROS 2 publishers
/// write their machine's order, little-endian on every common robot computer, big-endian on
/// a few (a PowerPC or SPARC board), and DDS readers accept both.
pub fn from_cdr<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, WireError> {
    let decoded = match bytes.get(..4) {
        Some(h) if h == CDR_LE_HEADER => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(&bytes[4..]),
        Some(h) if h == CDR_BE_HEADER => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(&bytes[4..]),
        _ => return Err(WireError::Cdr("no CDR encapsulation header (CDR_LE or CDR_BE)".into())),
    };
    decoded.map(|(v, _)| v).map_err(|e| WireError::Cdr(e.to_string()))
}

pub fn twist(linear_mps: f64, angular_radps: f64) -> Twist {
    Twist {
        linear: Vector3 { x: linear_mps, ..Default::default() },
        angular: Vector3 { z: angular_radps, ..Default::default() },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rmw_zenoh_keys_carry_domain_topic_type_and_hash() {
        use crate::io::ros2::{Graph, KeyStyle, TWIST, TWIST_STAMPED};
        let at = |domain_id| Graph { style: KeyStyle::RmwZenoh, domain_id, ..Graph::default() };
        assert_eq!(
            at(0).publish_key("/cmd_vel", TWIST),
            "0/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
        );
        assert_eq!(
            at(30).publish_key("tb3_1/cmd_vel", TWIST_STAMPED),
            "30/tb3_1/cmd_vel/geometry_msgs::msg::dds_::TwistStamped_/RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64"
        );
    }

    #[test]
    fn twist_is_52_bytes_of_cdr() {
        let bytes = to_cdr(&twist(0.05, -0.1)).unwrap();
        assert_eq!(bytes.len(), 52);
        assert_eq!(bytes[..4], CDR_LE_HEADER);
        assert_eq!(bytes[4..12], 0.05f64.to_le_bytes());
        assert_eq!(bytes[12..28], [0u8; 16]);
        assert_eq!(bytes[44..52], (-0.1f64).to_le_bytes());
        assert_eq!(from_cdr::<Twist>(&bytes).unwrap(), twist(0.05, -0.1));
    }

    #[test]
    fn twist_stamped_has_header_and_aligned_twist() {
        let m = TwistStamped {
            header: Header { stamp: Time { sec: 12, nanosec: 34 }, frame_id: "base_link".into() },
            twist: twist(0.02, 0.03),
        };
        let bytes = to_cdr(&m).unwrap();
        // Alignment counts from the body (after the 4-byte encapsulation): stamp 8 + string
        // length 4 + "base_link\0" 10 = 22, padded to 24 for the f64s, + 48 = 72; + 4 = 76.
        assert_eq!(bytes.len(), 76);
        assert_eq!(from_cdr::<TwistStamped>(&bytes).unwrap(), m);
    }

    #[test]
    fn frames_round_trip_and_bad_ones_are_refused() {
        let (w, h) = (4u32, 2u32);
        let gray: Vec<u8> = (0..8).collect();
        let depth: Vec<u16> = (0..8).map(|i| i * 500).collect();
        let bytes = encode_rgbd(&rgbd_header(7, w, h, 1), &gray, &depth).unwrap();
        let (mut g, mut d) = (vec![0u8; 8], vec![0f32; 8]);
        let hd = decode_rgbd(&bytes, w, h, 1000.0, &mut g, &mut d).unwrap();
        assert_eq!(hd.timestamp_ns, 7);
        assert_eq!(g, gray);
        assert_eq!(d[3], 1.5);
        for bad in [&bytes[..bytes.len() - 1], &bytes[..3], &[0xFFu8; 40][..], &[][..]] {
            assert!(decode_rgbd(bad, w, h, 1000.0, &mut g, &mut d).is_err());
        }
        assert!(decode_rgbd(&bytes, 8, 1, 1000.0, &mut g, &mut d).is_err(), "wrong size");
        let mut v2 = rgbd_header(7, w, h, 1);
        v2.version = 2;
        let newer = encode_rgbd(&v2, &gray, &depth).unwrap();
        assert!(decode_rgbd(&newer, w, h, 1000.0, &mut g, &mut d).unwrap_err().to_string().contains("version 2"));
    }
}

//! The runtime's edges: where frames come from and where drive commands go, each behind one
//! trait so that the control loop is the same on the robot, in the embedded simulator and in
//! hardware-in-the-loop tests.

pub mod can;
pub mod log;
#[cfg(feature = "sim")]
pub mod sim;
pub mod tum;
pub mod wire;
#[cfg(feature = "zenoh")]
pub mod zenoh;

use crate::control::governor::{DriveCommand, StopReason};
use crate::slam::image::GrayImage;
use nalgebra::Isometry2;

#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("{what}: {reason}")]
    Unavailable { what: String, reason: String },
    #[error("{what}: the source has ended")]
    Ended { what: String },
}

/// One RGB-D frame in the form the pipeline takes (reused between periods).
#[derive(Debug, Clone)]
pub struct Frame {
    /// Capture time, seconds (the source's clock).
    pub timestamp_s: f64,
    pub gray: GrayImage,
    /// Depth in metres, 0 where invalid.
    pub depth_m: Vec<f32>,
}

impl Frame {
    pub fn new(width: usize, height: usize) -> Self {
        Self { timestamp_s: 0.0, gray: GrayImage::new(width, height), depth_m: vec![0.0; width * height] }
    }

    pub fn width(&self) -> usize {
        self.gray.width
    }

    pub fn height(&self) -> usize {
        self.gray.height
    }
}

/// A camera: hands over the newest frame, if one arrived since the last call.
pub trait CameraSource {
    /// Writes the newest frame into `frame` and returns true, or returns false when no new
    /// frame arrived. Malformed input is counted and dropped by the source, never returned.
    fn next_frame(&mut self, frame: &mut Frame) -> Result<bool, IoError>;
    /// Like `next_frame`, but waits up to `timeout` for a frame to arrive (lock-step with a
    /// camera across a network). Sources that always have a frame ready return at once.
    fn wait_frame(&mut self, frame: &mut Frame, _timeout: std::time::Duration) -> Result<bool, IoError> {
        self.next_frame(frame)
    }
    /// Messages dropped as malformed (wrong size, version, …) so far.
    fn dropped(&self) -> u64 {
        0
    }
}

/// Where commands go. Called every period, zero commands included (motor-side watchdogs stop
/// the wheels when commands stop).
pub trait DriveSink {
    fn send(&mut self, command: DriveCommand, stop: Option<StopReason>) -> Result<(), IoError>;
    /// Called after `send` every period with the runtime's state (sinks with a heartbeat
    /// message send it here).
    fn heartbeat(&mut self, _beat: &Heartbeat) -> Result<(), IoError> {
        Ok(())
    }
}

/// The runtime's state every period: what heartbeat sinks send, and as JSON the status message
/// published on zenoh (documented in docs/runtime.md). One type for the writer and every reader
/// (`slamnav-sim serve`), so the contract cannot drift between them; every field is always
/// present (`null` where unknown).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Heartbeat {
    /// Periods since the start, this one included.
    pub period: u64,
    /// On the wire: `not-initialised`, `ok` or `lost`.
    #[serde(serialize_with = "tracking_to_wire", deserialize_with = "tracking_from_wire")]
    pub tracking: crate::slam::TrackingState,
    pub tracked_points: usize,
    /// SLAM's robot pose in the map (start-pose) frame [x m, y m, yaw rad], when known.
    pub pose: Option<[f64; 3]>,
    /// Capture time of the newest frame used, seconds (the camera's clock).
    pub frame_timestamp_s: Option<f64>,
    pub command: DriveCommand,
    pub stop: Option<StopReason>,
    pub deadline_misses: u64,
    /// This period's SLAM time and its work outside SLAM (encode + actor + governor + send), ms.
    pub slam_ms: f64,
    pub overhead_ms: f64,
}

impl Heartbeat {
    /// The status message's JSON text.
    pub fn to_json(&self) -> String {
        // A struct of numbers, strings and options always serialises.
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Parses a status message; `None` for anything that is not exactly this message.
    pub fn from_json(bytes: &[u8]) -> Option<Self> {
        serde_json::from_slice(bytes).ok()
    }
}

/// SLAM's state as the status message spells it.
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
enum TrackingWire {
    NotInitialised,
    Ok,
    Lost,
}

fn tracking_to_wire<S: serde::Serializer>(state: &crate::slam::TrackingState, s: S) -> Result<S::Ok, S::Error> {
    use crate::slam::TrackingState;
    let wire = match state {
        TrackingState::NotInitialised => TrackingWire::NotInitialised,
        TrackingState::Ok => TrackingWire::Ok,
        TrackingState::Lost => TrackingWire::Lost,
    };
    serde::Serialize::serialize(&wire, s)
}

fn tracking_from_wire<'de, D: serde::Deserializer<'de>>(d: D) -> Result<crate::slam::TrackingState, D::Error> {
    use crate::slam::TrackingState;
    Ok(match <TrackingWire as serde::Deserialize>::deserialize(d)? {
        TrackingWire::NotInitialised => TrackingState::NotInitialised,
        TrackingWire::Ok => TrackingState::Ok,
        TrackingWire::Lost => TrackingState::Lost,
    })
}

/// The true robot pose, where it is known (the simulator), for the run summary.
pub trait GroundTruth {
    /// `start_from_robot`: the true pose in the start-pose frame (the SLAM map's frame).
    fn pose(&self) -> Isometry2<f64>;
    fn collided(&self) -> bool;
}

#[cfg(test)]
mod status_tests {
    use super::*;

    /// The status message's layout is its documented contract: these keys, these spellings.
    #[test]
    fn the_status_message_has_the_documented_layout_and_round_trips() {
        let beat = Heartbeat {
            period: 3,
            tracking: crate::slam::TrackingState::NotInitialised,
            tracked_points: 0,
            pose: None,
            frame_timestamp_s: Some(0.2),
            command: DriveCommand { linear_mps: 0.05, angular_radps: -0.1 },
            stop: Some(StopReason::NotInitialised),
            deadline_misses: 1,
            slam_ms: 2.5,
            overhead_ms: 0.04,
        };
        let json: serde_json::Value = serde_json::from_str(&beat.to_json()).unwrap();
        let expected = serde_json::json!({
            "period": 3, "tracking": "not-initialised", "tracked_points": 0, "pose": null,
            "frame_timestamp_s": 0.2, "command": { "linear_mps": 0.05, "angular_radps": -0.1 },
            "stop": "not-initialised", "deadline_misses": 1, "slam_ms": 2.5, "overhead_ms": 0.04,
        });
        assert_eq!(json, expected);
        assert_eq!(Heartbeat::from_json(beat.to_json().as_bytes()), Some(beat));
        assert_eq!(Heartbeat::from_json(br#"{"period": 3}"#), None, "every field is required");
    }
}

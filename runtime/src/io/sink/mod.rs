//! Drive sinks: where commands go (the embedded simulator, zenoh, CAN, a log), called every
//! period with the command or a zero and its reason, and the heartbeat that telemetry sinks
//! publish.

pub mod can;
pub mod log;
#[cfg(feature = "zenoh")]
pub mod zenoh;

use super::{IoError, RejectCounts};
use crate::control::governor::StopReason;
use serde::{Deserialize, Serialize};

/// A drive command: forward speed (m/s) and turn rate (rad/s, counter-clockwise positive).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DriveCommand {
    pub linear_mps: f64,
    pub angular_radps: f64,
}

impl DriveCommand {
    pub const ZERO: Self = Self { linear_mps: 0.0, angular_radps: 0.0 };
}

/// Sends each period's heartbeat to a second sink as well (telemetry beside the drive).
pub struct Tee<'a> {
    pub drive: &'a mut dyn DriveSink,
    pub telemetry: &'a mut dyn DriveSink,
}

impl DriveSink for Tee<'_> {
    fn send(&mut self, command: DriveCommand, stop: Option<StopReason>) -> Result<(), IoError> {
        self.drive.send(command, stop)
    }

    fn heartbeat(&mut self, beat: &Heartbeat) -> Result<(), IoError> {
        self.drive.heartbeat(beat)?;
        self.telemetry.heartbeat(beat)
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
    pub tracking: slamnav_slam::TrackingState,
    pub tracked_points: usize,
    /// SLAM's robot pose in the map (start-pose) frame [x m, y m, yaw rad], when known.
    pub pose: Option<[f64; 3]>,
    /// Capture time of the newest frame used, seconds (the camera's clock).
    pub frame_timestamp_s: Option<f64>,
    /// The goal being driven to, map frame [x m, y m]; null while waiting for one.
    pub goal: Option<[f64; 2]>,
    /// Camera messages refused so far, by reason.
    pub frames_rejected: RejectCounts,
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

/// SLAM's state on the wire: its one spelling, `TrackingState::name`.
fn tracking_to_wire<S: serde::Serializer>(state: &slamnav_slam::TrackingState, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(state.name())
}

fn tracking_from_wire<'de, D: serde::Deserializer<'de>>(d: D) -> Result<slamnav_slam::TrackingState, D::Error> {
    use slamnav_slam::TrackingState;
    let text = <String as serde::Deserialize>::deserialize(d)?;
    [TrackingState::NotInitialised, TrackingState::Ok, TrackingState::Lost]
        .into_iter()
        .find(|t| t.name() == text)
        .ok_or_else(|| serde::de::Error::custom(format!("unknown tracking state `{text}`")))
}

#[cfg(test)]
mod status_tests {
    use super::*;

    /// The status message's layout is its documented contract: these keys, these spellings.
    #[test]
    fn the_status_message_has_the_documented_layout_and_round_trips() {
        let beat = Heartbeat {
            period: 3,
            tracking: slamnav_slam::TrackingState::NotInitialised,
            tracked_points: 0,
            pose: None,
            frame_timestamp_s: Some(0.2),
            goal: Some([3.0, -1.0]),
            frames_rejected: RejectCounts { encoding: 2, ..RejectCounts::default() },
            command: DriveCommand { linear_mps: 0.05, angular_radps: -0.1 },
            stop: Some(StopReason::NotInitialised),
            deadline_misses: 1,
            slam_ms: 2.5,
            overhead_ms: 0.04,
        };
        let json: serde_json::Value = serde_json::from_str(&beat.to_json()).unwrap();
        let expected = serde_json::json!({
            "period": 3, "tracking": "not-initialised", "tracked_points": 0, "pose": null,
            "frame_timestamp_s": 0.2, "goal": [3.0, -1.0],
            "frames_rejected": { "malformed": 0, "encoding": 2, "step": 0, "size": 0, "endianness": 0,
                                 "unpaired": 0, "stale": 0 },
            "command": { "linear_mps": 0.05, "angular_radps": -0.1 },
            "stop": "not-initialised", "deadline_misses": 1, "slam_ms": 2.5, "overhead_ms": 0.04,
        });
        assert_eq!(json, expected);
        assert_eq!(Heartbeat::from_json(beat.to_json().as_bytes()), Some(beat));
        assert_eq!(Heartbeat::from_json(br#"{"period": 3}"#), None, "every field is required");
    }
}

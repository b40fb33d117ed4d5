//! The runtime's edges: where frames come from and where drive commands go, each behind one
//! trait so that the control loop is the same on the robot, in the embedded simulator and in
//! hardware-in-the-loop tests.

pub mod can;
pub mod log;
pub mod ros2;
#[cfg(feature = "sim")]
pub mod sim;
pub mod tum;
pub mod wire;
#[cfg(feature = "zenoh")]
pub mod zenoh;
#[cfg(feature = "zenoh")]
pub mod zenoh_ros2;

pub use crate::config::StampClock;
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

/// Counts of refused camera messages by reason (the run summary and the status carry it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RejectCounts {
    pub malformed: u64,
    pub encoding: u64,
    pub step: u64,
    pub size: u64,
    pub endianness: u64,
    /// Images with no partner (colour without depth, or depth without colour) within the
    /// pairing tolerance, dropped when newer ones replaced them.
    pub unpaired: u64,
    /// Images stamped no later than the frame already used (out of order or repeated).
    pub stale: u64,
}

impl RejectCounts {
    pub fn total(&self) -> u64 {
        self.malformed + self.encoding + self.step + self.size + self.endianness + self.unpaired + self.stale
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
    /// The same by reason (sources that tell reasons apart override this).
    fn rejects(&self) -> RejectCounts {
        RejectCounts { malformed: self.dropped(), ..RejectCounts::default() }
    }
    /// What the frame timestamps are measured on. With capture times on the system clock (Unix
    /// time, as ROS 2 drivers stamp images on a robot whose clocks are synchronised) or on a
    /// clock whose offset can be estimated, the loop ages a frame from its capture, so that
    /// frames that arrive regularly but late still stop the robot. Sources with a clock of their
    /// own (a dataset's, the simulator's) are aged from arrival.
    fn stamp_clock(&self) -> StampClock {
        StampClock::Unsynchronised
    }
}

/// Goals that arrive while the robot runs (a ROS 2 `goal_pose` topic).
pub trait GoalInbox {
    /// The newest goal received since the last call, if any.
    fn take(&mut self) -> Option<ros2::GoalMessage>;
}

/// Seconds since the Unix epoch on the system clock.
pub fn unix_now_s() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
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
    pub tracking: crate::slam::TrackingState,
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

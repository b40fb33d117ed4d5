//! The types every edge of the runtime shares: the drive command and its limits, why the robot
//! is stopped, the heartbeat (the status message), counts of refused camera messages and what
//! frame stamps are measured on.
//!
//! The bottom layer of the crate: it imports nothing from the modules above it (`io`,
//! `control`, `config`, …), so that a camera source, a drive sink and the control loop can all
//! speak these types without importing each other. Pure data and pure functions.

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

/// Speed and acceleration bounds on the command the robot receives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpeedLimits {
    pub max_linear_mps: f64,
    /// Reversing is refused unless this is below zero.
    pub min_linear_mps: f64,
    pub max_angular_radps: f64,
    /// Largest change of the command per second (`f64::INFINITY`: no ramp).
    pub max_linear_accel_mps2: f64,
    pub max_angular_accel_radps2: f64,
}

impl SpeedLimits {
    /// The limits both `self` and `other` allow (the stricter of each bound).
    pub fn stricter(&self, other: &Self) -> Self {
        Self {
            max_linear_mps: self.max_linear_mps.min(other.max_linear_mps),
            min_linear_mps: self.min_linear_mps.max(other.min_linear_mps),
            max_angular_radps: self.max_angular_radps.min(other.max_angular_radps),
            max_linear_accel_mps2: self.max_linear_accel_mps2.min(other.max_linear_accel_mps2),
            max_angular_accel_radps2: self.max_angular_accel_radps2.min(other.max_angular_accel_radps2),
        }
    }

    /// `want` clamped to the speed bounds and moved from `from` by at most one period's
    /// acceleration.
    pub fn limit(&self, from: DriveCommand, want: DriveCommand, dt_s: f64) -> DriveCommand {
        let v = want.linear_mps.clamp(self.min_linear_mps, self.max_linear_mps);
        let w = want.angular_radps.clamp(-self.max_angular_radps, self.max_angular_radps);
        let dt = if dt_s.is_finite() && dt_s > 0.0 { dt_s } else { 0.0 };
        let ramp = |from: f64, to: f64, rate: f64| {
            let step = rate * dt;
            // An unbounded rate (or a zero period) with an infinite step: go straight there.
            if step.is_finite() { from + (to - from).clamp(-step, step) } else { to }
        };
        DriveCommand {
            linear_mps: ramp(from.linear_mps, v, self.max_linear_accel_mps2),
            angular_radps: ramp(from.angular_radps, w, self.max_angular_accel_radps2),
        }
    }
}

/// Why the robot is being held at zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// SLAM has not initialised yet.
    NotInitialised,
    /// SLAM lost tracking (no trusted pose).
    TrackingLost,
    /// No camera frame within the frame timeout, or the newest was captured longer ago than that.
    FrameTimeout,
    /// Frames keep arriving but their content has not changed for longer than the frame
    /// timeout: one image re-sent under new stamps (a live depth sensor's noise changes every
    /// frame), which would let the robot drive on a view it no longer has.
    CameraFrozen,
    /// No goal to drive to (a mission waiting for its next goal).
    NoGoal,
    /// The last control period overran its budget.
    Overrun,
    /// The policy produced no usable command (refused or non-finite observation/output).
    InvalidCommand,
    /// The goal is reached.
    GoalReached,
    /// SIGINT/SIGTERM or the end of the run.
    Shutdown,
    /// SLAM's motion over the last seconds disagrees with the commands the robot received
    /// (standing still or jumping in place while driven, or moving farther than commanded): a
    /// camera repeating itself or a confidently wrong pose (`control::motion`). Held until a new
    /// goal is given.
    MotionMismatch,
}

impl StopReason {
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::NotInitialised => "not-initialised",
            Self::TrackingLost => "tracking-lost",
            Self::FrameTimeout => "frame-timeout",
            Self::CameraFrozen => "camera-frozen",
            Self::NoGoal => "no-goal",
            Self::Overrun => "overrun",
            Self::InvalidCommand => "invalid-command",
            Self::GoalReached => "goal-reached",
            Self::Shutdown => "shutdown",
            Self::MotionMismatch => "motion-mismatch",
        }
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
    /// CameraInfo messages whose calibration differs from the one SLAM runs on: ignored (the
    /// first calibration is kept; a map built on one cannot take another), logged once.
    pub calibration_changed: u64,
}

impl RejectCounts {
    pub fn total(&self) -> u64 {
        self.malformed
            + self.encoding
            + self.step
            + self.size
            + self.endianness
            + self.unpaired
            + self.stale
            + self.calibration_changed
    }
}

/// Goals refused so far, by reason: the status shows why a goal someone sent did not change
/// what the robot drives to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalRefusals {
    /// Not a `geometry_msgs/PoseStamped` (truncated, wrong type on the topic).
    pub malformed: u64,
    /// A position that is NaN or infinite.
    pub not_finite: u64,
    /// In another frame than SLAM's map (no transforms here).
    pub frame: u64,
    /// Farther than `max_goal_distance_m` from the robot (beyond what the policy was trained on).
    pub distance: u64,
}

impl GoalRefusals {
    pub fn total(&self) -> u64 {
        self.malformed + self.not_finite + self.frame + self.distance
    }

    /// Both counts together (the goal topic's and the mission's).
    pub fn plus(self, other: GoalRefusals) -> GoalRefusals {
        GoalRefusals {
            malformed: self.malformed + other.malformed,
            not_finite: self.not_finite + other.not_finite,
            frame: self.frame + other.frame,
            distance: self.distance + other.distance,
        }
    }
}

/// What a camera's frame stamps are measured on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StampClock {
    /// Capture times on a system clock synchronised with this computer's (one machine, or
    /// chrony/NTP between camera host and runtime host): a frame is as old as its capture.
    #[default]
    System,
    /// The camera's clock is not synchronised with ours, and its offset is estimated from the
    /// frames within ±0.5 s (`control::frame_age`): a delay up to that present from the start
    /// passes for offset, one that appears later stops the robot for a while, a larger one for
    /// good. For network cameras whose clocks cannot be synchronised.
    Estimated,
    /// Stamps are not used: frames are aged from their arrival only, and a camera link that
    /// delays every frame goes unnoticed. Use only where neither of the above can work.
    Unsynchronised,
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
    /// The same capture time in integer nanoseconds, exactly as the camera stamped it (the
    /// stamp the ROS 2 pose messages carry).
    pub frame_stamp_ns: Option<u64>,
    /// The goal being driven to, map frame [x m, y m]; null while waiting for one.
    pub goal: Option<[f64; 2]>,
    /// Goals refused so far, whatever the reason (frame, distance, not a goal message).
    pub goals_refused: u64,
    /// The same by reason.
    pub goals_refused_by: GoalRefusals,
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
            frame_stamp_ns: Some(200_000_001),
            goal: Some([3.0, -1.0]),
            goals_refused: 2,
            goals_refused_by: GoalRefusals { malformed: 1, distance: 1, ..GoalRefusals::default() },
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
            "frame_timestamp_s": 0.2, "frame_stamp_ns": 200_000_001u64, "goal": [3.0, -1.0], "goals_refused": 2,
            "goals_refused_by": { "malformed": 1, "not_finite": 0, "frame": 0, "distance": 1 },
            "frames_rejected": { "malformed": 0, "encoding": 2, "step": 0, "size": 0, "endianness": 0,
                                 "unpaired": 0, "stale": 0, "calibration_changed": 0 },
            "command": { "linear_mps": 0.05, "angular_radps": -0.1 },
            "stop": "not-initialised", "deadline_misses": 1, "slam_ms": 2.5, "overhead_ms": 0.04,
        });
        assert_eq!(json, expected);
        assert_eq!(Heartbeat::from_json(beat.to_json().as_bytes()), Some(beat));
        assert_eq!(Heartbeat::from_json(br#"{"period": 3}"#), None, "every field is required");
    }
}

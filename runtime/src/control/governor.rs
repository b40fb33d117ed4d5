//! The safety governor: whether the robot may move this period, and if not, why.
//!
//! Pure and deterministic: it sees what happened this period (a policy command or none, the
//! tracking state, how old the newest frame is, how long the period took, whether the goal is
//! reached, whether shutdown was asked for) and returns the reason to stop, if any. A stop is
//! an exact zero at once, never a ramp: decelerating gently on a fault would keep driving
//! blind. Commands that may go out are clamped and ramped by `control::decision`, the one
//! place that defines what the robot receives (in training too).

pub use crate::messages::StopReason;
use crate::messages::{DriveCommand, SpeedLimits};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GovernorConfig {
    pub max_linear_mps: f64,
    /// Reversing is refused unless this is below zero.
    pub min_linear_mps: f64,
    pub max_angular_radps: f64,
    pub max_linear_accel_mps2: f64,
    pub max_angular_accel_radps2: f64,
    /// Stop when the newest frame is older than this, seconds.
    pub frame_timeout_s: f64,
    /// Stop when a period's processing took longer than this, seconds.
    pub overrun_budget_s: f64,
    /// Stop when SLAM's motion disagrees with the commands (`control::motion`, with its bounds).
    /// On by default; off only to diagnose a base whose motion the check misjudges.
    #[serde(default = "motion_check_on")]
    pub motion_check: bool,
}

fn motion_check_on() -> bool {
    true
}

impl GovernorConfig {
    /// The speed and acceleration bounds of these limits.
    pub fn speed_limits(&self) -> SpeedLimits {
        SpeedLimits {
            max_linear_mps: self.max_linear_mps,
            min_linear_mps: self.min_linear_mps,
            max_angular_radps: self.max_angular_radps,
            max_linear_accel_mps2: self.max_linear_accel_mps2,
            max_angular_accel_radps2: self.max_angular_accel_radps2,
        }
    }
}

impl Default for GovernorConfig {
    fn default() -> Self {
        Self {
            max_linear_mps: 0.06,
            min_linear_mps: 0.0,
            max_angular_radps: 0.1,
            max_linear_accel_mps2: 0.5,
            max_angular_accel_radps2: 1.0,
            frame_timeout_s: 0.5,
            overrun_budget_s: 0.2,
            motion_check: true,
        }
    }
}

/// What the governor is told each period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GovernorInput {
    /// The policy's command (None when there was none to give).
    pub command: Option<DriveCommand>,
    pub tracking_ok: bool,
    pub initialised: bool,
    /// Age of the newest frame, seconds (None: no frame yet).
    pub frame_age_s: Option<f64>,
    /// The frames' content has not changed for longer than the frame timeout.
    pub camera_frozen: bool,
    /// SLAM's motion disagrees with the commands (`control::motion`), or did and no new goal
    /// has come since.
    pub motion_mismatch: bool,
    /// How long this period's processing took, seconds.
    pub processing_s: f64,
    pub goal_reached: bool,
    /// There is no goal (a mission between goals): hold still.
    pub no_goal: bool,
    pub shutdown: bool,
}

#[derive(Debug, Clone)]
pub struct Governor {
    config: GovernorConfig,
}

impl Governor {
    pub fn new(config: GovernorConfig) -> Self {
        Self { config }
    }

    pub fn config(&self) -> &GovernorConfig {
        &self.config
    }

    /// Why the robot must stop this period, most severe first (None: it may move).
    pub fn check(&self, input: &GovernorInput) -> Option<StopReason> {
        let c = &self.config;
        if input.shutdown {
            Some(StopReason::Shutdown)
        } else if !input.frame_age_s.is_some_and(|a| a <= c.frame_timeout_s) {
            // (NaN ages fail the comparison and stop too.)
            Some(StopReason::FrameTimeout)
        } else if input.camera_frozen {
            Some(StopReason::CameraFrozen)
        } else if input.motion_mismatch && c.motion_check {
            Some(StopReason::MotionMismatch)
        } else if input.processing_s.is_nan() || input.processing_s > c.overrun_budget_s {
            Some(StopReason::Overrun)
        } else if !input.initialised {
            Some(StopReason::NotInitialised)
        } else if !input.tracking_ok {
            Some(StopReason::TrackingLost)
        } else if input.goal_reached {
            Some(StopReason::GoalReached)
        } else if input.no_goal {
            Some(StopReason::NoGoal)
        } else {
            match input.command {
                Some(cmd) if cmd.linear_mps.is_finite() && cmd.angular_radps.is_finite() => None,
                _ => Some(StopReason::InvalidCommand),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok(cmd: DriveCommand) -> GovernorInput {
        GovernorInput {
            command: Some(cmd),
            tracking_ok: true,
            initialised: true,
            frame_age_s: Some(0.01),
            camera_frozen: false,
            motion_mismatch: false,
            processing_s: 0.01,
            goal_reached: false,
            no_goal: false,
            shutdown: false,
        }
    }

    const FAST: DriveCommand = DriveCommand { linear_mps: 1.0, angular_radps: -5.0 };

    #[test]
    fn every_fault_stops_at_once_with_its_reason() {
        type Fault = fn(&mut GovernorInput);
        let cases: [(&str, Fault, StopReason); 12] = [
            ("shutdown", |i| i.shutdown = true, StopReason::Shutdown),
            ("no frame yet", |i| i.frame_age_s = None, StopReason::FrameTimeout),
            ("stale frame", |i| i.frame_age_s = Some(0.51), StopReason::FrameTimeout),
            ("NaN frame age", |i| i.frame_age_s = Some(f64::NAN), StopReason::FrameTimeout),
            ("frozen camera", |i| i.camera_frozen = true, StopReason::CameraFrozen),
            ("motion mismatch", |i| i.motion_mismatch = true, StopReason::MotionMismatch),
            ("overrun", |i| i.processing_s = 0.25, StopReason::Overrun),
            ("not initialised", |i| i.initialised = false, StopReason::NotInitialised),
            ("lost", |i| i.tracking_ok = false, StopReason::TrackingLost),
            ("goal", |i| i.goal_reached = true, StopReason::GoalReached),
            ("no goal", |i| i.no_goal = true, StopReason::NoGoal),
            ("no command", |i| i.command = None, StopReason::InvalidCommand),
        ];
        let g = Governor::new(GovernorConfig::default());
        assert_eq!(g.check(&ok(FAST)), None, "a healthy period moves");
        for (name, fault, reason) in cases {
            let mut input = ok(FAST);
            fault(&mut input);
            assert_eq!(g.check(&input), Some(reason), "{name}");
        }
        let nan = ok(DriveCommand { linear_mps: f64::NAN, angular_radps: 0.0 });
        assert_eq!(g.check(&nan), Some(StopReason::InvalidCommand));
    }

    #[test]
    fn the_motion_check_can_be_switched_off() {
        let g = Governor::new(GovernorConfig { motion_check: false, ..GovernorConfig::default() });
        assert_eq!(g.check(&GovernorInput { motion_mismatch: true, ..ok(FAST) }), None);
    }

    #[test]
    fn shutdown_wins_over_everything() {
        let g = Governor::new(GovernorConfig::default());
        let input = GovernorInput { shutdown: true, tracking_ok: false, frame_age_s: None, ..ok(FAST) };
        assert_eq!(g.check(&input), Some(StopReason::Shutdown));
    }
}

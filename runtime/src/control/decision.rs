//! One decision step: how a policy's action becomes the command the robot receives, period by
//! period, in training and on the robot alike.
//!
//! The policy decides every `action_repeat` control periods; in between its decision stands.
//! Each period the standing decision's command is clamped to the speed limits and ramped from
//! the command the robot received last period by the acceleration limits, and that — not the
//! policy's raw action — is what the robot receives and what the next observation's
//! last-command input reports. A stop (any of the governor's reasons) is an exact zero at once
//! and releases the decision: the next period with a frame decides afresh, from a standstill.
//!
//! The hold counts control periods, not frames: a period without a new frame still spends a
//! period of the decision (the robot keeps moving on its set-point), and a decision that falls
//! due in such a period waits for the next frame. `NavEnv` (training and evaluation) and the
//! runtime's `Runner` both drive the robot through this type, so a policy meets on the robot
//! the dynamics it was trained with.

use crate::messages::DriveCommand;
pub use crate::messages::SpeedLimits;
use crate::policy::ActionSpec;

/// The decision hold, the action mapping and the speed limits of one robot.
#[derive(Debug, Clone)]
pub struct DecisionStep {
    action: ActionSpec,
    limits: SpeedLimits,
    /// The standing decision's command (the action mapped to speeds, before the limits).
    target: Option<DriveCommand>,
    /// Control periods the standing decision still covers, this one included.
    left: u32,
    /// What the robot received last period.
    sent: DriveCommand,
}

impl DecisionStep {
    /// `limits` are applied on top of the action's own mapping (which never exceeds the
    /// action specification's speeds).
    pub fn new(action: ActionSpec, limits: SpeedLimits) -> Self {
        Self { action, limits, target: None, left: 0, sent: DriveCommand::ZERO }
    }

    /// The step a robot with `robot` limits runs a policy of `action` with: the stricter of the
    /// robot's bounds and those the policy was trained within (so that a policy trained with a
    /// ramp is ramped as it was, and a robot's own limits always hold).
    pub fn on_robot(action: ActionSpec, robot: &SpeedLimits) -> Self {
        Self::new(action, robot.stricter(&action.speed_limits()))
    }

    pub fn action(&self) -> &ActionSpec {
        &self.action
    }

    pub fn limits(&self) -> &SpeedLimits {
        &self.limits
    }

    /// Whether the policy must decide before this period's command (no decision stands).
    pub fn due(&self) -> bool {
        self.left == 0 || self.target.is_none()
    }

    /// A new decision: `action` ∈ [−1, 1]² (None: the policy gave no usable action) stands
    /// for the next `action_repeat` periods.
    pub fn decide(&mut self, action: Option<[f32; 2]>) {
        self.target = action.map(|a| {
            let (v, w) = self.action.command(a);
            DriveCommand { linear_mps: v, angular_radps: w }
        });
        self.left = self.action.action_repeat.max(1);
    }

    /// The standing decision's command before the limits (None: no usable decision).
    pub fn target(&self) -> Option<DriveCommand> {
        self.target
    }

    /// This period's command to the robot: the standing decision's, limited, and counted
    /// against its hold. Call once per control period; with no standing decision the robot
    /// is held at zero.
    pub fn drive(&mut self) -> DriveCommand {
        let want = self.target.unwrap_or(DriveCommand::ZERO);
        self.sent = self.limits.limit(self.sent, want, self.action.control_period_s);
        self.left = self.left.saturating_sub(1);
        self.sent
    }

    /// The robot is stopped this period (a governor stop): it receives an exact zero, and the
    /// next period with a frame decides afresh.
    pub fn stop(&mut self) -> DriveCommand {
        self.sent = DriveCommand::ZERO;
        self.release();
        self.sent
    }

    /// The next period decides afresh (a new goal, or tracking lost), keeping the command the
    /// robot is on as the ramp's start.
    pub fn release(&mut self) {
        self.left = 0;
    }

    /// What the robot received last period: the observation's last-command input.
    pub fn last_sent(&self) -> DriveCommand {
        self.sent
    }

    /// [`Self::last_sent`] as the encoder takes it, (v m/s, ω rad/s).
    pub fn last_command(&self) -> (f64, f64) {
        (self.sent.linear_mps, self.sent.angular_radps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHIPPED: SpeedLimits = SpeedLimits {
        max_linear_mps: 0.06,
        min_linear_mps: 0.0,
        max_angular_radps: 0.1,
        max_linear_accel_mps2: 0.5,
        max_angular_accel_radps2: 1.0,
    };

    fn action(repeat: u32) -> ActionSpec {
        ActionSpec {
            max_linear_mps: 0.06,
            max_angular_radps: 0.1,
            control_period_s: 0.1,
            action_repeat: repeat,
            max_linear_accel_mps2: 0.5,
            max_angular_accel_radps2: 1.0,
        }
    }

    fn close(a: DriveCommand, v: f64, w: f64) -> bool {
        (a.linear_mps - v).abs() < 1e-12 && (a.angular_radps - w).abs() < 1e-12
    }

    #[test]
    fn clamps_and_ramps_from_what_the_robot_received() {
        let limits = SpeedLimits { max_linear_mps: 0.05, ..SHIPPED };
        // 0.5 m/s² × 0.1 s = 0.05 m/s per period; ω by 0.1 rad/s per period.
        let c = limits.limit(DriveCommand::ZERO, DriveCommand { linear_mps: 1.0, angular_radps: -5.0 }, 0.1);
        assert!(close(c, 0.05, -0.1), "{c:?}");
        let back = limits.limit(c, DriveCommand { linear_mps: -1.0, angular_radps: 0.1 }, 0.1);
        assert!(close(back, 0.0, 0.0), "no reversing; ω ramps through zero: {back:?}");
        let unbounded =
            SpeedLimits { max_linear_accel_mps2: f64::INFINITY, max_angular_accel_radps2: f64::INFINITY, ..SHIPPED };
        let c = unbounded.limit(DriveCommand::ZERO, DriveCommand { linear_mps: 0.06, angular_radps: -0.1 }, 0.1);
        assert!(close(c, 0.06, -0.1), "no ramp: {c:?}");
    }

    #[test]
    fn reversing_the_turn_takes_two_periods_at_the_shipped_limits() {
        let mut step = DecisionStep::new(action(1), SHIPPED);
        step.decide(Some([1.0, 1.0]));
        assert!(close(step.drive(), 0.05, 0.1));
        step.decide(Some([1.0, -1.0]));
        assert!(close(step.drive(), 0.06, 0.0));
        assert_eq!(step.last_command(), (0.06, 0.0), "the observation sees the ramped command");
        step.decide(Some([1.0, -1.0]));
        assert!(close(step.drive(), 0.06, -0.1));
    }

    #[test]
    fn a_decision_stands_for_its_periods_and_a_stop_releases_it() {
        let mut step = DecisionStep::new(action(3), SHIPPED);
        assert!(step.due(), "nothing decided yet");
        step.decide(Some([1.0, 0.0]));
        for k in 0..3 {
            assert!(k == 0 || !step.due(), "period {k} of the decision");
            step.drive();
        }
        assert!(step.due(), "three periods: the decision's own and two held");
        step.decide(Some([1.0, 0.0]));
        step.drive();
        assert!(!step.due());
        assert_eq!(step.stop(), DriveCommand::ZERO);
        assert!(step.due(), "a stop releases the decision");
        assert_eq!(step.last_command(), (0.0, 0.0), "and the robot received zero");
        step.decide(Some([1.0, 0.0]));
        assert!(close(step.drive(), 0.05, 0.0), "recovery ramps from zero");
        // A decision without a usable action holds the robot at zero and is due again.
        step.decide(None);
        assert!(step.due());
        assert!(close(step.drive(), 0.0, 0.0));
    }

    #[test]
    fn release_keeps_the_ramp_start() {
        let mut step = DecisionStep::new(action(5), SHIPPED);
        step.decide(Some([1.0, 1.0]));
        step.drive();
        step.drive();
        step.release();
        assert!(step.due());
        step.decide(Some([1.0, -1.0]));
        assert!(close(step.drive(), 0.06, 0.0), "ω ramps down from where it was");
    }
}

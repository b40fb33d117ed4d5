//! Motion consistency: does SLAM's motion agree with what the robot was commanded?
//!
//! A camera can lie in ways no image check sees: re-sending two or three fixed images in turn,
//! or one image with one pixel changing, passes the frozen-content check, and SLAM then tracks
//! "Ok" while the robot drives blind. A confidently wrong pose does the same. What every one of
//! them breaks is the agreement between the commands the robot received and the motion SLAM
//! reports: standing still (or jumping back and forth) while driven, or moving farther than the
//! robot could. Over a window of [`WINDOW_S`] this compares SLAM's net motion of the robot
//! (the mount is already applied: poses are the robot's) with the integral of the commands
//! actually sent, and stops with [`StopReason::MotionMismatch`] when they disagree beyond the
//! bounds below. The stop holds (a lying camera does not stop lying) until a new goal is given,
//! an operator's decision.
//!
//! Pure and deterministic: the runner feeds it each tracked pose and each command sent.
//!
//! [`StopReason::MotionMismatch`]: crate::messages::StopReason::MotionMismatch

use crate::messages::DriveCommand;
use std::collections::VecDeque;

/// The window over which SLAM's motion and the commands are compared, seconds: long enough that
/// the base's response lag (a period or two) and SLAM's jitter (millimetres) are small against
/// the motion commanded at the policy's speeds, short enough to stop within a few decimetres.
pub const WINDOW_S: f64 = 2.0;
/// Translation commanded over the window before standing still counts as a mismatch, metres
/// (a second at the shipped 0.06 m/s).
pub const MIN_COMMANDED_TRANSLATION_M: f64 = 0.06;
/// Turn commanded over the window before not turning counts as a mismatch, radians (a second
/// at the shipped 0.1 rad/s).
pub const MIN_COMMANDED_TURN_RAD: f64 = 0.1;
/// SLAM must show at least this share of the commanded translation or turn (the rest is lag,
/// wheel slip and the ramp).
pub const MIN_SEEN_FRACTION: f64 = 0.25;
/// SLAM may show at most this multiple of the commanded motion, plus the slack below.
pub const MAX_SEEN_FACTOR: f64 = 2.0;
/// Motion SLAM may show beyond the commanded at any speed, metres and radians (jitter, a
/// robot nudged).
pub const TRANSLATION_SLACK_M: f64 = 0.05;
pub const TURN_SLACK_RAD: f64 = 0.1;

/// How SLAM's motion disagreed with the commands over the window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mismatch {
    /// Commanded `commanded_m` forward, SLAM's net displacement was `seen_m`.
    StandingStill { commanded_m: f64, seen_m: f64 },
    /// Commanded a turn of `commanded_rad`, SLAM turned `seen_rad`.
    NotTurning { commanded_rad: f64, seen_rad: f64 },
    /// SLAM moved `seen_m`, far beyond the `commanded_m` commanded.
    MovedTooFar { commanded_m: f64, seen_m: f64 },
    /// SLAM turned `seen_rad`, far beyond the `commanded_rad` commanded.
    TurnedTooFar { commanded_rad: f64, seen_rad: f64 },
}

impl std::fmt::Display for Mismatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Self::StandingStill { commanded_m, seen_m } => write!(
                f,
                "commanded {commanded_m:.3} m in {WINDOW_S} s, SLAM moved {seen_m:.3} m (a camera repeating itself?)"
            ),
            Self::NotTurning { commanded_rad, seen_rad } => {
                write!(f, "commanded a {commanded_rad:.3} rad turn in {WINDOW_S} s, SLAM turned {seen_rad:.3} rad")
            }
            Self::MovedTooFar { commanded_m, seen_m } => {
                write!(f, "SLAM moved {seen_m:.3} m in {WINDOW_S} s, {commanded_m:.3} m commanded (a wrong pose?)")
            }
            Self::TurnedTooFar { commanded_rad, seen_rad } => {
                write!(f, "SLAM turned {seen_rad:.3} rad in {WINDOW_S} s, {commanded_rad:.3} rad commanded")
            }
        }
    }
}

/// A tracked pose and the commands integrated up to it.
#[derive(Debug, Clone, Copy)]
struct Sample {
    t_s: f64,
    /// [x m, y m, yaw rad] in the map frame.
    pose: [f64; 3],
    /// ∫|v| dt of the commands sent so far, metres.
    travel_m: f64,
    /// ∫ω dt, radians.
    turn_rad: f64,
}

#[derive(Debug, Clone, Default)]
pub struct MotionCheck {
    samples: VecDeque<Sample>,
    /// The command sent last, and when: it acts until the next one.
    command: DriveCommand,
    command_since_s: Option<f64>,
    travel_m: f64,
    turn_rad: f64,
    latched: Option<Mismatch>,
}

impl MotionCheck {
    pub fn new() -> Self {
        Self::default()
    }

    fn integrate_to(&mut self, t_s: f64) {
        if let Some(since) = self.command_since_s {
            let dt = (t_s - since).max(0.0);
            self.travel_m += self.command.linear_mps.abs() * dt;
            self.turn_rad += self.command.angular_radps * dt;
        }
        self.command_since_s = Some(t_s);
    }

    /// The command sent at `t_s` (what the robot received; zero on a stop).
    pub fn commanded(&mut self, t_s: f64, command: DriveCommand) {
        self.integrate_to(t_s);
        // A non-finite command never goes out (the governor stops it): count it as none.
        self.command = if command.linear_mps.is_finite() && command.angular_radps.is_finite() {
            command
        } else {
            DriveCommand::ZERO
        };
    }

    /// SLAM's pose of the frame captured at `t_s` ([x, y, yaw], map frame), or `None` when it
    /// gave none (lost: the window starts again at the next pose, since a relocalisation is a
    /// jump of its own). Returns the standing mismatch, if any.
    pub fn observe(&mut self, t_s: f64, pose: Option<[f64; 3]>) -> Option<Mismatch> {
        self.integrate_to(t_s);
        match pose {
            Some(pose) if pose.iter().all(|v| v.is_finite()) => {
                self.samples.push_back(Sample { t_s, pose, travel_m: self.travel_m, turn_rad: self.turn_rad });
            }
            _ => self.samples.clear(),
        }
        // Keep the newest sample at least a window old as the front.
        while self.samples.len() > 2 && t_s - self.samples[1].t_s >= WINDOW_S {
            self.samples.pop_front();
        }
        if self.latched.is_none() {
            self.latched = self.compare(t_s);
        }
        self.latched
    }

    /// The mismatch that stopped the robot, held until [`MotionCheck::release`].
    pub fn latched(&self) -> Option<Mismatch> {
        self.latched
    }

    /// Forgets the window and the latched stop (a new goal: an operator's decision to move).
    pub fn release(&mut self) {
        self.samples.clear();
        self.latched = None;
    }

    fn compare(&self, now_s: f64) -> Option<Mismatch> {
        let (first, last) = (self.samples.front()?, self.samples.back()?);
        if now_s - first.t_s < WINDOW_S {
            return None;
        }
        let commanded_m = last.travel_m - first.travel_m;
        let seen_m = (last.pose[0] - first.pose[0]).hypot(last.pose[1] - first.pose[1]);
        let commanded_rad = last.turn_rad - first.turn_rad;
        let seen_rad = wrap(last.pose[2] - first.pose[2]);
        if commanded_m >= MIN_COMMANDED_TRANSLATION_M && seen_m < MIN_SEEN_FRACTION * commanded_m {
            return Some(Mismatch::StandingStill { commanded_m, seen_m });
        }
        if commanded_rad.abs() >= MIN_COMMANDED_TURN_RAD
            && seen_rad * commanded_rad.signum() < MIN_SEEN_FRACTION * commanded_rad.abs()
        {
            return Some(Mismatch::NotTurning { commanded_rad, seen_rad });
        }
        if seen_m > MAX_SEEN_FACTOR * commanded_m + TRANSLATION_SLACK_M {
            return Some(Mismatch::MovedTooFar { commanded_m, seen_m });
        }
        if seen_rad.abs() > MAX_SEEN_FACTOR * commanded_rad.abs() + TURN_SLACK_RAD {
            return Some(Mismatch::TurnedTooFar { commanded_rad, seen_rad });
        }
        None
    }
}

/// An angle in (−π, π].
fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI { w - std::f64::consts::TAU } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PERIOD_S: f64 = 0.1;

    fn cmd(v: f64, w: f64) -> DriveCommand {
        DriveCommand { linear_mps: v, angular_radps: w }
    }

    /// Drives `periods` periods of `command`, with SLAM reporting `pose_at(k)`; returns the
    /// first period at which a mismatch stood, and which.
    fn drive(
        periods: usize,
        command: DriveCommand,
        pose_at: impl Fn(usize) -> Option<[f64; 3]>,
    ) -> Option<(usize, Mismatch)> {
        let mut m = MotionCheck::new();
        for k in 0..periods {
            let t = k as f64 * PERIOD_S;
            if let Some(found) = m.observe(t, pose_at(k)) {
                return Some((k, found));
            }
            m.commanded(t, command);
        }
        None
    }

    /// The pose of a robot that moved as commanded (`v`, `w` from the origin), with SLAM's
    /// few-millimetre jitter.
    fn truthful(v: f64, w: f64) -> impl Fn(usize) -> Option<[f64; 3]> {
        move |k| {
            let t = k as f64 * PERIOD_S;
            let jitter = 0.003 * ((k * 7919) % 11) as f64 / 10.0 - 0.0015;
            let yaw = w * t;
            let (x, y) = if w.abs() < 1e-9 { (v * t, 0.0) } else { (v / w * yaw.sin(), v / w * (1.0 - yaw.cos())) };
            Some([x + jitter, y - jitter, yaw + jitter])
        }
    }

    #[test]
    fn a_robot_that_moves_as_commanded_is_never_stopped() {
        for (v, w) in [(0.06, 0.0), (0.06, 0.1), (0.06, -0.1), (0.0, 0.1), (0.0, 0.0), (0.03, 0.05)] {
            assert_eq!(drive(600, cmd(v, w), truthful(v, w)), None, "v {v}, ω {w}");
        }
    }

    #[test]
    fn a_base_that_lags_two_periods_and_reaches_80_percent_is_not_stopped() {
        let pose = |k: usize| {
            let t = (k.saturating_sub(2)) as f64 * PERIOD_S;
            Some([0.8 * 0.06 * t, 0.0, 0.8 * 0.1 * t])
        };
        assert_eq!(drive(600, cmd(0.06, 0.1), pose), None);
    }

    #[test]
    fn a_frozen_view_while_driven_stops_within_the_window_and_names_it() {
        // One image with one pixel changing: SLAM tracks the same pose every frame.
        let (k, m) = drive(100, cmd(0.06, 0.0), |_| Some([1.0, 2.0, 0.3])).unwrap();
        assert!(matches!(m, Mismatch::StandingStill { .. }), "{m}");
        // First full window after two seconds: 20 periods at 0.1 s.
        assert_eq!(k, 20, "stopped at period {k}");
        assert!(m.to_string().contains("SLAM moved 0.000 m"), "{m}");
    }

    #[test]
    fn a_camera_cycling_two_images_stops_although_slam_jumps_every_frame() {
        // Two images taken 2 cm apart, sent in turn: the path is long, the net motion nil.
        let pose = |k: usize| Some(if k.is_multiple_of(2) { [0.0, 0.0, 0.0] } else { [0.02, 0.0, 0.01] });
        let (k, m) = drive(100, cmd(0.06, 0.1), pose).unwrap();
        assert!(matches!(m, Mismatch::StandingStill { .. }), "{m}");
        assert!(k <= 21, "stopped at period {k}");
        // Three images in turn, too.
        let three = |k: usize| Some([0.02 * (k % 3) as f64, 0.0, 0.0]);
        assert!(drive(100, cmd(0.06, 0.0), three).is_some());
    }

    #[test]
    fn turning_in_place_without_slam_turning_stops() {
        let (_, m) = drive(100, cmd(0.0, 0.1), |_| Some([0.0, 0.0, 0.0])).unwrap();
        assert!(matches!(m, Mismatch::NotTurning { .. }), "{m}");
        // Turning the wrong way is no turn.
        let (_, m) = drive(100, cmd(0.0, 0.1), |k| Some([0.0, 0.0, -0.1 * k as f64 * PERIOD_S])).unwrap();
        assert!(matches!(m, Mismatch::NotTurning { .. }), "{m}");
    }

    #[test]
    fn a_pose_running_away_from_a_slow_robot_stops() {
        // SLAM drifts at 0.2 m/s while 0.03 m/s is commanded: 0.4 m against 0.06 m in 2 s.
        let (_, m) = drive(100, cmd(0.03, 0.0), |k| Some([0.2 * k as f64 * PERIOD_S, 0.0, 0.0])).unwrap();
        assert!(matches!(m, Mismatch::MovedTooFar { .. }), "{m}");
        // Standing, a pose spinning at 0.2 rad/s.
        let (_, m) = drive(100, cmd(0.0, 0.0), |k| Some([0.0, 0.0, 0.2 * k as f64 * PERIOD_S])).unwrap();
        assert!(matches!(m, Mismatch::TurnedTooFar { .. }), "{m}");
    }

    #[test]
    fn a_lost_frame_restarts_the_window_and_a_relocalisation_jump_is_not_a_mismatch() {
        // Lost for a period at 1.5 s, then relocalised 0.5 m away and truthful from there.
        let pose = |k: usize| match k {
            15 => None,
            k if k > 15 => truthful(0.06, 0.0)(k).map(|p| [p[0] + 0.5, p[1], p[2]]),
            k => truthful(0.06, 0.0)(k),
        };
        assert_eq!(drive(200, cmd(0.06, 0.0), pose), None);
    }

    #[test]
    fn the_stop_holds_until_released_and_a_standing_robot_is_fine() {
        let mut m = MotionCheck::new();
        for k in 0..25 {
            let t = k as f64 * PERIOD_S;
            m.observe(t, Some([0.0, 0.0, 0.0]));
            m.commanded(t, cmd(0.06, 0.0));
        }
        assert!(m.latched().is_some());
        // Standing now (zero commands) and SLAM agreeing: still stopped.
        for k in 25..80 {
            let t = k as f64 * PERIOD_S;
            assert!(m.observe(t, Some([0.0, 0.0, 0.0])).is_some());
            m.commanded(t, DriveCommand::ZERO);
        }
        m.release();
        assert_eq!(m.observe(8.0, Some([0.0, 0.0, 0.0])), None);
        assert_eq!(wrap(3.5), 3.5 - std::f64::consts::TAU);
    }

    #[test]
    fn non_finite_inputs_are_no_motion_and_no_pose() {
        let mut m = MotionCheck::new();
        for k in 0..40 {
            let t = k as f64 * PERIOD_S;
            assert_eq!(m.observe(t, Some([f64::NAN, 0.0, 0.0])), None);
            m.commanded(t, cmd(f64::NAN, f64::INFINITY));
        }
        assert_eq!(m.latched(), None);
    }
}

//! The control loop on the embedded simulator: every exit ends with a zero command, a camera
//! that stops delivering frames stops the robot within the frame timeout and it drives again
//! when frames return, a frozen camera or frames captured long ago stop it too, a mission waits
//! for its goal, and lock-step runs reproduce exactly.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails
#![cfg(feature = "sim")]

use nalgebra::{Isometry3, Point2, Point3};
use slamnav_runtime::control::decision::DecisionStep;
use slamnav_runtime::control::governor::{Governor, GovernorConfig, StopReason};
use slamnav_runtime::control::mission::{Mission, MissionRules};
use slamnav_runtime::control::runner::{RunOptions, RunOutcome, RunSummary, Runner};
use slamnav_runtime::encode::ObservationSpec;
use slamnav_runtime::io::DriveCommand;
use slamnav_runtime::io::ros2::GoalMessage;
use slamnav_runtime::io::sink::log::Recording;
use slamnav_runtime::io::source::sim::{SimCamera, SimPlatform};
use slamnav_runtime::io::{CameraSource, Frame, GoalInbox, IoError, StampClock};
use slamnav_runtime::pipeline::Pipeline;
use slamnav_runtime::policy::{FrozenActor, synthetic_policy};
use std::sync::atomic::{AtomicBool, Ordering};

/// Records every command on its way to the simulated robot.
/// What a test camera does to the simulator's frames, from period `from` to period `to`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    None,
    /// Delivers no frames.
    Stall,
    /// Re-sends the frame of period `from` with new timestamps (a frozen driver).
    Freeze,
    /// Stamps every frame as captured this long ago on the system clock.
    CapturedAgo(f64),
    /// Stamps on a camera clock this far behind ours (estimated clock, every frame on time).
    ClockBehind(f64),
    /// Panics in period `from` (a bug in a source).
    Panic,
    /// Stamps in nanoseconds that seconds as f64 cannot hold (a ROS 2 camera on Unix time).
    NanoStamps,
}

/// A capture time in 2025 with an odd nanosecond: `NANO_BASE × 1e-9` is not exact.
const NANO_BASE: u64 = 1_766_000_000_123_456_789;
const NANO_PERIOD: u64 = 100_000_000;

struct Faulty {
    inner: SimCamera,
    period: u64,
    from: u64,
    to: u64,
    fault: Fault,
    frozen: Option<Frame>,
}

impl CameraSource for Faulty {
    fn next_frame(&mut self, frame: &mut Frame) -> Result<bool, IoError> {
        let p = self.period;
        self.period += 1;
        let active = (self.from..self.to).contains(&p);
        match self.fault {
            Fault::Stall if active => Ok(false),
            Fault::Panic if active => panic!("a camera source bug"),
            Fault::NanoStamps => {
                let got = self.inner.next_frame(frame)?;
                frame.set_stamp_ns(NANO_BASE + p * NANO_PERIOD);
                Ok(got)
            }
            Fault::Freeze if active => {
                let got = self.inner.next_frame(frame)?;
                let stamp = frame.timestamp_s;
                let frozen = self.frozen.get_or_insert_with(|| frame.clone());
                frame.clone_from(frozen);
                frame.timestamp_s = stamp;
                Ok(got)
            }
            Fault::CapturedAgo(age_s) | Fault::ClockBehind(age_s) => {
                let got = self.inner.next_frame(frame)?;
                frame.timestamp_s = slamnav_runtime::io::unix_now_s() - age_s;
                Ok(got)
            }
            _ => self.inner.next_frame(frame),
        }
    }

    fn stamp_clock(&self) -> StampClock {
        match self.fault {
            Fault::CapturedAgo(_) => StampClock::System,
            Fault::ClockBehind(_) => StampClock::Estimated,
            _ => StampClock::Unsynchronised,
        }
    }
}

/// Hands over one goal at a given period.
struct GoalAt {
    period: u64,
    calls: u64,
    goal: GoalMessage,
}

impl GoalInbox for GoalAt {
    fn take(&mut self) -> Option<GoalMessage> {
        self.calls += 1;
        (self.calls == self.period + 1).then(|| self.goal.clone())
    }
}

const PERIOD_S: f64 = 0.1;

fn opts(max_duration_s: f64) -> RunOptions {
    RunOptions {
        period_s: PERIOD_S,
        realtime: false,
        max_duration_s,
        lost_timeout_s: 5.0,
        goal_tolerance_m: 0.5,
        status_every_s: PERIOD_S,
        end_on_collision: true,
        frame_wait_s: 1.0,
        exit_without_frames_s: None,
    }
}

type Sent = Vec<(DriveCommand, Option<StopReason>)>;

fn run(stall: Option<(u64, u64)>, stop_at_period: Option<u64>, max_duration_s: f64) -> (RunOutcome, Sent) {
    run_with(stall, stop_at_period, max_duration_s, 1, GovernorConfig::default())
}

fn run_with(
    stall: Option<(u64, u64)>,
    stop_at_period: Option<u64>,
    max_duration_s: f64,
    action_repeat: u32,
    governor: GovernorConfig,
) -> (RunOutcome, Sent) {
    let (from, to) = stall.unwrap_or((u64::MAX, u64::MAX));
    let setup = Setup { fault: Fault::Stall, from, to, action_repeat, governor, ..Setup::default() };
    let (summary, sent) = run_setup(setup, stop_at_period, &opts(max_duration_s));
    (summary.outcome, sent)
}

struct Setup {
    fault: Fault,
    from: u64,
    to: u64,
    action_repeat: u32,
    governor: GovernorConfig,
    /// None: the far goal straight ahead.
    mission: Option<Mission>,
    goal_at: Option<GoalAt>,
}

impl Default for Setup {
    fn default() -> Self {
        Self {
            fault: Fault::None,
            from: 0,
            to: u64::MAX,
            action_repeat: 1,
            governor: GovernorConfig::default(),
            mission: None,
            goal_at: None,
        }
    }
}

fn rules() -> MissionRules {
    MissionRules { map_frame: "map".into(), max_goal_distance_m: 50.0 }
}

fn run_setup(setup: Setup, stop_at_period: Option<u64>, opts: &RunOptions) -> (RunSummary, Sent) {
    let (summary, sent, _) = run_setup_beats(setup, stop_at_period, opts);
    (summary, sent)
}

/// `run_setup`, keeping every period's heartbeat too.
fn run_setup_beats(
    setup: Setup,
    stop_at_period: Option<u64>,
    opts: &RunOptions,
) -> (RunSummary, Sent, Vec<slamnav_runtime::io::Heartbeat>) {
    let world = slamnav_world::load_world("gallery").unwrap();
    let (camera, drive, truth, pinhole, robot_from_camera) =
        SimPlatform::new(world, slamnav_world::CameraConfig::xtion(320, 240), [1.2, 2.0, 0.0], PERIOD_S, 0);
    let mut body = synthetic_policy(ObservationSpec::paper(12), &[64, 64], 5);
    body.action.action_repeat = setup.action_repeat;
    let mut actor = FrozenActor::new(&body, "synthetic").unwrap();
    let mut pipeline = Pipeline::new(pinhole, body.observation, robot_from_camera).unwrap();
    pipeline.reset(Isometry3::identity(), Point3::new(30.0, 0.0, 0.0));
    let mut camera =
        Faulty { inner: camera, period: 0, from: setup.from, to: setup.to, fault: setup.fault, frozen: None };
    let mut mission = setup.mission.unwrap_or_else(|| Mission::new(vec![Point2::new(30.0, 0.0)], false, rules()));
    let mut goal_at = setup.goal_at;
    let mut drive = Recording::new(drive);
    let shutdown = AtomicBool::new(false);
    let mut beats = Vec::new();
    let summary = {
        let mut runner = Runner {
            pipeline: &mut pipeline,
            actor: &mut actor,
            decision: DecisionStep::on_robot(body.action, &setup.governor.speed_limits()),
            governor: Governor::new(setup.governor),
            camera: &mut camera,
            drive: &mut drive,
            truth: Some(&truth),
            mission: &mut mission,
            goals: goal_at.as_mut().map(|g| g as &mut dyn GoalInbox),
            on_decision: None,
        };
        runner
            .run(opts, &shutdown, |s| {
                beats.push(s.beat);
                if Some(s.beat.period) == stop_at_period {
                    shutdown.store(true, Ordering::SeqCst);
                }
            })
            .unwrap()
    };
    (summary, drive.sent, beats)
}

/// The status carries the frame's stamp to the nanosecond (what the ROS 2 odometry, pose and tf
/// echo), and SLAM's seconds are computed from it as on every camera path.
#[test]
fn every_status_carries_its_frames_stamp_to_the_nanosecond() {
    let setup = Setup { fault: Fault::NanoStamps, ..Setup::default() };
    let (_, _, beats) = run_setup_beats(setup, None, &opts(3.0));
    let stamped: Vec<_> = beats.iter().filter_map(|b| Some((b.frame_stamp_ns?, b.frame_timestamp_s?))).collect();
    assert!(stamped.len() >= 25, "{} of {} statuses name a frame", stamped.len(), beats.len());
    for (ns, s) in stamped {
        assert_eq!((ns - NANO_BASE) % NANO_PERIOD, 0, "{ns} is not a stamp the camera gave");
        assert_eq!(s.to_bits(), (ns as f64 * 1e-9).to_bits(), "seconds of {ns}");
    }
}

#[test]
fn shutdown_ends_with_zero() {
    let (outcome, sent) = run(None, Some(30), 60.0);
    assert_eq!(outcome, RunOutcome::Interrupted);
    let moving = sent.iter().filter(|(c, _)| c.linear_mps > 0.0).count();
    assert!(moving > 5, "the synthetic policy drives before the signal ({moving} moving commands)");
    let (last, reason) = sent.last().unwrap();
    assert_eq!(*last, DriveCommand::ZERO);
    assert_eq!(*reason, Some(StopReason::Shutdown));
    assert_eq!(sent.len(), 32, "one command per period (31) and the final zero");
}

#[test]
fn a_camera_stall_stops_the_robot_and_it_resumes() {
    let (stall_from, stall_to) = (20, 50);
    let (outcome, sent) = run(Some((stall_from, stall_to)), None, 8.0);
    assert_eq!(outcome, RunOutcome::Timeout);
    // Frame timeout 0.5 s: the 6th period without a frame is stopped.
    let first_stop = sent.iter().skip(stall_from as usize).position(|(_, r)| *r == Some(StopReason::FrameTimeout));
    assert!(first_stop.is_some_and(|k| k <= 6), "stopped {first_stop:?} periods into the stall");
    // Until then the last command is held (a dropped frame is not a fault).
    let before = sent[stall_from as usize - 1];
    assert_eq!(sent[stall_from as usize], (before.0, None), "the first period without a frame holds the command");
    for (c, r) in &sent[stall_from as usize + 6..stall_to as usize] {
        assert_eq!((*c, *r), (DriveCommand::ZERO, Some(StopReason::FrameTimeout)));
    }
    let after = &sent[stall_to as usize + 1..];
    assert!(after.iter().any(|(c, r)| r.is_none() && c.linear_mps > 0.0), "drives again when frames return");
    assert_eq!(sent.last().unwrap().0, DriveCommand::ZERO);
}

#[test]
fn lockstep_runs_reproduce() {
    let (_, a) = run(None, None, 4.0);
    let (_, b) = run(None, None, 4.0);
    assert_eq!(a, b);
}

#[test]
fn a_policy_trained_with_held_actions_decides_every_k_periods() {
    // No acceleration limit, so what is sent is the policy's command.
    let free =
        GovernorConfig { max_linear_accel_mps2: 1e6, max_angular_accel_radps2: 1e6, ..GovernorConfig::default() };
    let commands = |repeat| {
        let (_, sent) = run_with(None, None, 4.0, repeat, free);
        sent.iter().filter(|(_, r)| r.is_none()).map(|(c, _)| *c).collect::<Vec<_>>()
    };
    let changes = |cs: &[DriveCommand]| cs.windows(2).filter(|w| w[0] != w[1]).count();
    let (every, held) = (commands(1), commands(4));
    assert!(held.len() >= 30, "the robot drives most of the 40 periods ({})", held.len());
    // Changes only at decisions: at most one per four periods (the first may fall anywhere).
    assert!(changes(&held) <= held.len() / 4 + 1, "{} changes in {} periods", changes(&held), held.len());
    assert!(changes(&every) > changes(&held), "deciding every period changes the command more often");
}

#[test]
fn a_frozen_camera_stops_the_robot_although_frames_keep_coming() {
    let (from, to) = (20, 60);
    let setup = Setup { fault: Fault::Freeze, from, to, ..Setup::default() };
    let (_, sent) = run_setup(setup, None, &opts(8.0));
    assert!(sent[..from as usize].iter().any(|(c, r)| r.is_none() && c.linear_mps > 0.0), "drives before");
    // Frame timeout 0.5 s: unchanged content for more than 5 periods stops.
    let first = sent.iter().skip(from as usize).position(|(_, r)| *r == Some(StopReason::CameraFrozen));
    assert!(first.is_some_and(|k| k <= 6), "stopped {first:?} periods into the freeze");
    for (c, r) in &sent[from as usize + 7..to as usize] {
        assert_eq!((*c, *r), (DriveCommand::ZERO, Some(StopReason::CameraFrozen)));
    }
    assert!(sent[to as usize + 1..].iter().any(|(c, r)| r.is_none() && c.linear_mps > 0.0), "drives again");
}

#[test]
fn frames_captured_long_ago_stop_the_robot_in_real_time() {
    let mut o = opts(1.5);
    o.realtime = true;
    let late = Setup { fault: Fault::CapturedAgo(1.0), ..Setup::default() };
    let (_, sent) = run_setup(late, None, &o);
    assert!(sent.len() >= 10);
    assert!(
        sent.iter().all(
            |(c, r)| *c == DriveCommand::ZERO && matches!(r, Some(StopReason::FrameTimeout | StopReason::Shutdown))
        ),
        "every period stopped for stale frames: {:?}",
        sent.iter().map(|(_, r)| *r).collect::<Vec<_>>()
    );
    // The same camera with fresh stamps is not stopped for its frames' age.
    let fresh = Setup { fault: Fault::CapturedAgo(0.0), ..Setup::default() };
    let (_, sent) = run_setup(fresh, None, &o);
    assert!(!sent.iter().any(|(_, r)| *r == Some(StopReason::FrameTimeout)), "{sent:?}");
}

#[test]
fn an_estimated_camera_clock_absorbs_a_small_offset_and_not_a_large_one() {
    let mut o = opts(1.5);
    o.realtime = true;
    // 0.3 s behind, within the estimate's bound: the frames are on time and the robot drives.
    let (_, sent) = run_setup(Setup { fault: Fault::ClockBehind(0.3), ..Setup::default() }, None, &o);
    assert!(!sent.iter().any(|(_, r)| *r == Some(StopReason::FrameTimeout)), "{sent:?}");
    assert!(sent.iter().any(|(c, _)| c.linear_mps > 0.0), "drives");
    // 3 s behind: beyond the bound, so every frame counts as 2.5 s old.
    let (_, sent) = run_setup(Setup { fault: Fault::ClockBehind(3.0), ..Setup::default() }, None, &o);
    assert!(
        sent.iter().all(
            |(c, r)| *c == DriveCommand::ZERO && matches!(r, Some(StopReason::FrameTimeout | StopReason::Shutdown))
        ),
        "{:?}",
        sent.iter().map(|(_, r)| *r).collect::<Vec<_>>()
    );
}

#[test]
fn a_mission_without_a_goal_holds_still_until_one_arrives() {
    let goal = GoalMessage { frame_id: "map".into(), x_m: 30.0, y_m: 0.0 };
    let setup = Setup {
        mission: Some(Mission::new(vec![], true, rules())),
        goal_at: Some(GoalAt { period: 20, calls: 0, goal }),
        ..Setup::default()
    };
    let (summary, sent) = run_setup(setup, None, &opts(6.0));
    assert_eq!(summary.outcome, RunOutcome::Timeout);
    // After SLAM initialises and before the goal: stopped for want of a goal.
    assert!(
        sent[5..20].iter().all(|(c, r)| *c == DriveCommand::ZERO && *r == Some(StopReason::NoGoal)),
        "{:?}",
        &sent[..20]
    );
    assert!(sent[20..].iter().any(|(c, r)| r.is_none() && c.linear_mps > 0.0), "drives once the goal arrives");
    assert_eq!(summary.goals_refused, 0);
}

#[test]
fn a_list_of_goals_is_driven_one_after_the_other() {
    // Goals within the arrival tolerance of the start are reached in turn, one per period.
    let goals = vec![Point2::new(0.1, 0.0), Point2::new(0.0, 0.2), Point2::new(0.2, 0.1)];
    let setup = Setup { mission: Some(Mission::new(goals, false, rules())), ..Setup::default() };
    let (summary, sent) = run_setup(setup, None, &opts(6.0));
    assert_eq!(summary.outcome, RunOutcome::GoalReached);
    assert_eq!(summary.goals_reached, 3);
    let reached = sent.iter().filter(|(_, r)| *r == Some(StopReason::GoalReached)).count();
    assert_eq!(reached, 3, "one goal-reached stop per goal");
}

#[test]
fn a_panic_in_the_loop_still_ends_with_a_zero_command() {
    let world = slamnav_world::load_world("gallery").unwrap();
    let (camera, drive, _truth, pinhole, robot_from_camera) =
        SimPlatform::new(world, slamnav_world::CameraConfig::xtion(320, 240), [1.2, 2.0, 0.0], PERIOD_S, 0);
    let body = synthetic_policy(ObservationSpec::paper(12), &[64, 64], 5);
    let mut actor = FrozenActor::new(&body, "synthetic").unwrap();
    let mut pipeline = Pipeline::new(pinhole, body.observation, robot_from_camera).unwrap();
    pipeline.reset(Isometry3::identity(), Point3::new(30.0, 0.0, 0.0));
    let mut camera = Faulty { inner: camera, period: 0, from: 30, to: 31, fault: Fault::Panic, frozen: None };
    let mut drive = Recording::new(drive);
    let mut mission = Mission::new(vec![Point2::new(30.0, 0.0)], false, rules());
    let shutdown = AtomicBool::new(false);
    let panicked = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut runner = Runner {
            pipeline: &mut pipeline,
            actor: &mut actor,
            decision: DecisionStep::on_robot(body.action, &GovernorConfig::default().speed_limits()),
            governor: Governor::new(GovernorConfig::default()),
            camera: &mut camera,
            drive: &mut drive,
            truth: None,
            mission: &mut mission,
            goals: None,
            on_decision: None,
        };
        runner.run(&opts(10.0), &shutdown, |_| {})
    }));
    assert!(panicked.is_err(), "the panic goes on after the zero");
    assert!(drive.sent.iter().any(|(c, _)| c.linear_mps > 0.0), "it was driving");
    assert_eq!(drive.sent.last(), Some(&(DriveCommand::ZERO, Some(StopReason::Shutdown))));
}

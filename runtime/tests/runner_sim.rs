//! The control loop on the embedded simulator: every exit ends with a zero command, a camera
//! that stops delivering frames stops the robot within the frame timeout and it drives again
//! when frames return, and lock-step runs reproduce exactly.
#![cfg(feature = "sim")]

use nalgebra::{Isometry3, Point3};
use slamnav_runtime::control::governor::{DriveCommand, Governor, GovernorConfig, StopReason};
use slamnav_runtime::control::runner::{RunOptions, RunOutcome, Runner};
use slamnav_runtime::encode::ObservationSpec;
use slamnav_runtime::io::sim::{SimCamera, SimPlatform};
use slamnav_runtime::io::{CameraSource, DriveSink, Frame, IoError};
use slamnav_runtime::pipeline::Pipeline;
use slamnav_runtime::policy::{FrozenActor, synthetic_policy};
use std::sync::atomic::{AtomicBool, Ordering};

/// Records every command on its way to the simulated robot.
struct Recording<D: DriveSink> {
    inner: D,
    sent: Vec<(DriveCommand, Option<StopReason>)>,
}

impl<D: DriveSink> DriveSink for Recording<D> {
    fn send(&mut self, c: DriveCommand, stop: Option<StopReason>) -> Result<(), IoError> {
        self.sent.push((c, stop));
        self.inner.send(c, stop)
    }
}

/// Delivers no frames during periods [from, to).
struct Stalling {
    inner: SimCamera,
    period: u64,
    from: u64,
    to: u64,
}

impl CameraSource for Stalling {
    fn next_frame(&mut self, frame: &mut Frame) -> Result<bool, IoError> {
        let p = self.period;
        self.period += 1;
        if (self.from..self.to).contains(&p) { Ok(false) } else { self.inner.next_frame(frame) }
    }
}

const PERIOD_S: f64 = 0.1;

fn opts(max_duration_s: f64) -> RunOptions {
    RunOptions {
        period_s: PERIOD_S,
        realtime: false,
        max_duration_s,
        lost_timeout_s: 5.0,
        goal: Point3::new(30.0, 0.0, 0.0),
        goal_tolerance_m: 0.5,
        status_every_s: PERIOD_S,
        end_on_collision: true,
        frame_wait_s: 1.0,
        exit_without_frames_s: None,
    }
}

fn run(
    stall: Option<(u64, u64)>,
    stop_at_period: Option<u64>,
    max_duration_s: f64,
) -> (RunOutcome, Vec<(DriveCommand, Option<StopReason>)>) {
    run_with(stall, stop_at_period, max_duration_s, 1, GovernorConfig::default())
}

fn run_with(
    stall: Option<(u64, u64)>,
    stop_at_period: Option<u64>,
    max_duration_s: f64,
    action_repeat: u32,
    governor: GovernorConfig,
) -> (RunOutcome, Vec<(DriveCommand, Option<StopReason>)>) {
    let world = slamnav_world::load_world("gallery").unwrap();
    let (camera, drive, truth, pinhole, robot_from_camera) =
        SimPlatform::new(world, 320, 240, [1.2, 2.0, 0.0], PERIOD_S, 0);
    let mut body = synthetic_policy(ObservationSpec::paper(12), &[64, 64], 5);
    body.action.action_repeat = action_repeat;
    let mut actor = FrozenActor::new(&body, "synthetic").unwrap();
    let mut pipeline = Pipeline::new(pinhole, body.observation, robot_from_camera).unwrap();
    pipeline.reset(Isometry3::identity(), Point3::new(30.0, 0.0, 0.0));
    let (from, to) = stall.unwrap_or((u64::MAX, u64::MAX));
    let mut camera = Stalling { inner: camera, period: 0, from, to };
    let mut drive = Recording { inner: drive, sent: Vec::new() };
    let shutdown = AtomicBool::new(false);
    let outcome = {
        let mut runner = Runner {
            pipeline: &mut pipeline,
            actor: &mut actor,
            action: body.action,
            governor: Governor::new(governor),
            camera: &mut camera,
            drive: &mut drive,
            truth: Some(&truth),
        };
        runner
            .run(&opts(max_duration_s), &shutdown, |s| {
                if Some(s.period) == stop_at_period {
                    shutdown.store(true, Ordering::SeqCst);
                }
            })
            .unwrap()
            .outcome
    };
    (outcome, drive.sent)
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

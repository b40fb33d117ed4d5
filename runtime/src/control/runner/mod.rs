//! The fixed-rate control loop: per period, newest frame → SLAM → encode → actor → governor →
//! drive, with per-stage timing, deadline accounting and a run summary.
//!
//! The drive command is sent every period, zero included. Any fault ends in a zero command:
//! the governor's stops, and on the way out of the loop (goal, timeout, shutdown, a source
//! error) a final zero with its reason.

use crate::control::decision::DecisionStep;
use crate::control::frame_age::{ClockWarning, FrameAge, MAX_CLOCK_OFFSET_S};
use crate::control::governor::{Governor, GovernorInput, StopReason};
use crate::control::mission::Mission;
use crate::control::motion::MotionCheck;
use crate::io::{CameraSource, DriveSink, Frame, GoalInbox, GroundTruth, Heartbeat, IoError};
use crate::messages::DriveCommand;
use crate::messages::StampClock;
use crate::pipeline::Pipeline;
use crate::policy::FrozenActor;
use nalgebra::{Isometry3, Point2, Point3};
use serde::Serialize;
use slamnav_slam::TrackingState;
use slamnav_slam::smoothing::PathLength;
use std::collections::BTreeMap;
use summary::max_opt;
pub use summary::{Percentiles, RunOutcome, RunSummary, percentiles, rss_mb};
use timing::{LoopClock, PeriodTimings};

mod summary;
mod timing;

/// Lock-step waits for its frame in slices this long, so that a signal ends the wait within one
/// slice whatever `loop.frame_wait_s` is.
const SIGNAL_POLL: Duration = Duration::from_millis(100);

/// Lock-step: the first frame is waited for at least this long, wall seconds. Before it there
/// is nothing to decide on, and a command sent without it would move a simulated camera's robot
/// a period before the runtime has seen it, so the episode would start a period late: a network
/// camera's first frames are lost while the runtime's subscription is still on its way to it
/// (seconds over TLS on a loaded machine), however often the camera offers them again.
const FIRST_FRAME_WAIT_S: f64 = 10.0;

/// How long a lock-step period waits for its frame: `loop.frame_wait_s`, and for the first frame
/// [`FIRST_FRAME_WAIT_S`] at least, within `loop.exit_without_frames_s` where that is set.
fn lockstep_wait_s(opts: &RunOptions, seen_a_frame: bool) -> f64 {
    if seen_a_frame {
        return opts.frame_wait_s;
    }
    let first = opts.frame_wait_s.max(FIRST_FRAME_WAIT_S);
    opts.exit_without_frames_s.map_or(first, |limit| first.min(limit.max(opts.frame_wait_s)))
}

/// A lock-step wait for the period's frame that a signal cuts short (it then reports no frame;
/// the loop sees the signal and stops the robot). Sources that answer at once are asked once.
fn wait_interruptibly(
    camera: &mut dyn CameraSource,
    frame: &mut Frame,
    wait: Duration,
    shutdown: &AtomicBool,
) -> Result<bool, IoError> {
    if !camera.waits_for_frames() {
        return camera.wait_frame(frame, wait);
    }
    let deadline = Instant::now() + wait;
    loop {
        let slice = deadline.saturating_duration_since(Instant::now()).min(SIGNAL_POLL);
        if camera.wait_frame(frame, slice)? {
            return Ok(true);
        }
        if shutdown.load(Ordering::SeqCst) || Instant::now() >= deadline {
            return Ok(false);
        }
    }
}
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOptions {
    pub period_s: f64,
    /// Sleep to keep wall-clock periods (false: lock-step, as fast as possible).
    pub realtime: bool,
    pub max_duration_s: f64,
    pub lost_timeout_s: f64,
    pub goal_tolerance_m: f64,
    pub status_every_s: f64,
    /// End the run when the simulator reports a collision (false for soak runs).
    pub end_on_collision: bool,
    /// Lock-step only: how long a period waits for its frame (wall time).
    pub frame_wait_s: f64,
    /// End the run as `SourceEnded` after this long without a frame (wall time); None: wait.
    pub exit_without_frames_s: Option<f64>,
}

fn yaw(p: &Isometry3<f64>) -> f64 {
    let r = p.rotation * nalgebra::Vector3::x();
    r.y.atan2(r.x)
}

/// What one period did, for the console's status lines: the period's heartbeat, and the
/// figures only a person reading along needs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Status {
    pub beat: Heartbeat,
    pub time_s: f64,
    pub goal_distance_m: Option<f64>,
    pub period_ms: f64,
}

/// Sees every decision the policy makes: the observation and the action (None: refused).
pub type DecisionObserver<'a> = &'a mut dyn FnMut(&[f32], Option<[f32; 2]>);

pub struct Runner<'a> {
    pub pipeline: &'a mut Pipeline,
    pub actor: &'a mut FrozenActor,
    /// The policy's action mapping and decision period, and the robot's speed limits: what the
    /// robot receives each period (the same type training steps through).
    pub decision: DecisionStep,
    pub governor: Governor,
    pub camera: &'a mut dyn CameraSource,
    pub drive: &'a mut dyn DriveSink,
    pub truth: Option<&'a dyn GroundTruth>,
    /// The goals: the current one, those queued, and whether more may arrive.
    pub mission: &'a mut Mission,
    /// Goals that arrive while running (a ROS 2 goal topic).
    pub goals: Option<&'a mut dyn GoalInbox>,
    /// Called at each decision (tests and decision logs).
    pub on_decision: Option<DecisionObserver<'a>>,
}

/// A digest of a frame's pixels, to tell a frozen camera (one image re-sent under new stamps)
/// from a live one, whose depth noise changes every frame.
fn content_digest(frame: &Frame) -> u64 {
    const FNV_PRIME: u64 = 0x0000_0100_0000_01B3;
    let mut h = u64::from(crc32fast::hash(&frame.gray.data));
    for chunk in frame.depth_m.chunks(4) {
        let mut word = 0u64;
        for d in chunk {
            word = word.rotate_left(16) ^ u64::from(d.to_bits());
        }
        h = (h ^ word).wrapping_mul(FNV_PRIME);
    }
    h
}

/// Says once, as it happens, that the camera's clock and this one disagree.
fn warn_about_clock(warning: Option<ClockWarning>) {
    match warning {
        Some(ClockWarning::Ahead(s)) => tracing::warn!(
            ahead_s = s,
            "camera stamps are ahead of this clock: synchronise the clocks (chrony), or set camera.clock = \"estimated\""
        ),
        Some(ClockWarning::OffsetBeyondBound(s)) => tracing::warn!(
            lag_s = s,
            bound_s = MAX_CLOCK_OFFSET_S,
            "camera clock offset (or link delay) beyond what the estimate absorbs: frames count as stale; synchronise the clocks"
        ),
        None => {}
    }
}

impl Runner<'_> {
    /// Goals refused so far, whatever the reason: by the mission's rules, or before they were
    /// goals (not a goal message, non-finite).
    fn goals_refused(&self) -> crate::messages::GoalRefusals {
        self.mission.refused.plus(self.goals.as_ref().map(|g| g.refused()).unwrap_or_default())
    }

    /// A goal from outside, checked against the mission's rules where the robot is now; true
    /// when it was accepted (and the pipeline now drives to it).
    fn take_new_goal(&mut self, periods: u64, last_pose: Option<Isometry3<f64>>) -> bool {
        let Some(msg) = self.goals.as_mut().and_then(|g| g.take()) else { return false };
        let here = last_pose.map_or(Point2::origin(), |p| Point2::new(p.translation.x, p.translation.y));
        match self.mission.offer(&msg.frame_id, Point2::new(msg.x_m, msg.y_m), here) {
            Ok(()) => {
                tracing::info!(period = periods, x_m = msg.x_m, y_m = msg.y_m, "new goal");
                self.pipeline.set_goal(Point3::new(msg.x_m, msg.y_m, 0.0));
                true
            }
            Err(reason) => {
                // Counted always, logged at the 1st, 2nd, 4th, … refusal.
                let refused = self.mission.refused.total();
                if refused.is_power_of_two() {
                    tracing::warn!(period = periods, %reason, refused, "goal refused");
                }
                false
            }
        }
    }

    /// Runs until the goal, a timeout, loss, a source error or `shutdown`. Every exit sends a
    /// zero command: the loop's own ends send it last, and here, for every way out of the loop
    /// the loop cannot finish itself — an error (a source, drive or status failure) and a panic
    /// (the zero, then the panic goes on). `on_status` sees every period.
    pub fn run(
        &mut self,
        opts: &RunOptions,
        shutdown: &AtomicBool,
        on_status: impl FnMut(&Status),
    ) -> Result<RunSummary, IoError> {
        let outcome =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.run_loop(opts, shutdown, on_status)));
        match outcome {
            Ok(Ok(summary)) => Ok(summary),
            Ok(Err(e)) => {
                let _ = self.drive.send(DriveCommand::ZERO, Some(StopReason::Shutdown));
                Err(e)
            }
            Err(panic) => {
                let _ = self.drive.send(DriveCommand::ZERO, Some(StopReason::Shutdown));
                std::panic::resume_unwind(panic)
            }
        }
    }

    fn run_loop(
        &mut self,
        opts: &RunOptions,
        shutdown: &AtomicBool,
        mut on_status: impl FnMut(&Status),
    ) -> Result<RunSummary, IoError> {
        let period = Duration::from_secs_f64(opts.period_s);
        let (w, h) = (self.pipeline.camera().width as usize, self.pipeline.camera().height as usize);
        let mut frame = Frame::new(w, h);
        let clock = LoopClock { realtime: opts.realtime, start: Instant::now(), period_s: opts.period_s };
        // Frames are aged from their capture stamps in real time; in lock-step the sim's clock
        // is not ours.
        let stamps = if opts.realtime { self.camera.stamp_clock() } else { StampClock::Unsynchronised };
        let mut state = LoopState::new(stamps);
        if let Some(g) = self.mission.current() {
            self.pipeline.set_goal(Point3::new(g.x, g.y, 0.0));
        }
        let outcome = loop {
            let t0 = Instant::now();
            let time_s = state.periods as f64 * opts.period_s;
            let interrupted = shutdown.load(Ordering::SeqCst);
            let fetched = if opts.realtime {
                self.camera.next_frame(&mut frame)
            } else {
                let wait_s = lockstep_wait_s(opts, state.last_frame_at.is_some());
                wait_interruptibly(&mut *self.camera, &mut frame, Duration::from_secs_f64(wait_s), shutdown)
            };
            let got = match fetched {
                Ok(g) => g,
                Err(IoError::Ended { .. }) => break RunOutcome::SourceEnded,
                Err(e) => return Err(e),
            };
            let t_frame = Instant::now();
            // The period's own work: in lock-step the wait for a frame is the sim's time, not ours.
            let work_start = if opts.realtime { t0 } else { t_frame };
            if self.take_new_goal(state.periods, state.last_pose) {
                // The new goal is decided on at once, not after the held action; a motion
                // mismatch's stop ends with it (an operator's decision to move).
                self.decision.release();
                state.motion.release();
            }
            let goal = self.mission.current();
            let sensed = if got { self.sense_and_decide(&frame, goal, &clock, &mut state) } else { Sensed::default() };
            let tracking = self.pipeline.tracker().state();
            let goal_distance = state.last_pose.zip(goal).map(|(p, g)| (g.coords - p.translation.vector.xy()).norm());
            let goal_reached = sensed.pose.is_some() && goal_distance.is_some_and(|d| d < opts.goal_tolerance_m);
            // A period without a new frame keeps the standing decision until the frame timeout
            // stops it, as a base holds its set-point: a lone dropped frame is no fault.
            // (Lost or without a goal, the governor stops the robot before it reads the command.)
            let command = self.decision.target();
            let timeout = self.governor.config().frame_timeout_s;
            // With capture stamps a frame is as old as its capture, not its arrival: a camera
            // whose frames come regularly but late is stale. A stamp from the future by more
            // than the timeout means the clocks disagree, and stops too.
            let capture_age = state.ages.age_s(crate::io::unix_now_s(), frame.timestamp_s);
            let now_s = clock.at(state.periods);
            let mismatch = if got {
                let seen = state.motion.latched();
                let m = state.motion.observe(now_s, sensed.pose.map(|p| [p.translation.x, p.translation.y, yaw(&p)]));
                if let (None, Some(m)) = (seen, m) {
                    tracing::warn!(period = state.periods, time_s, "SLAM's motion disagrees with the commands: {m}");
                }
                m
            } else {
                state.motion.latched()
            };
            let input = GovernorInput {
                command,
                tracking_ok: sensed.pose.is_some() || (!got && tracking == TrackingState::Ok),
                initialised: tracking != TrackingState::NotInitialised,
                frame_age_s: state.last_frame_at.map(|t| {
                    let arrival = clock.at(state.periods) - t;
                    capture_age.map_or(arrival, |c| arrival.max(c))
                }),
                camera_frozen: state.content.is_some_and(|(_, since)| clock.at(state.periods) - since > timeout),
                motion_mismatch: mismatch.is_some(),
                processing_s: work_start.elapsed().as_secs_f64(),
                goal_reached,
                no_goal: goal.is_none(),
                shutdown: interrupted,
            };
            let stop = self.governor.check(&input);
            let out = if stop.is_some() { self.decision.stop() } else { self.decision.drive() };
            self.drive.send(out, stop)?;
            state.motion.commanded(now_s, out);
            let t_sent = Instant::now();
            state.max_map_points = state.max_map_points.max(self.pipeline.tracker().map().points().len());
            let goals_refused = self.goals_refused();
            let beat = Heartbeat {
                period: state.periods + 1,
                tracking,
                tracked_points: self.pipeline.tracker().tracked_points().count(),
                pose: state.last_pose.map(|p| [p.translation.x, p.translation.y, yaw(&p)]),
                frame_timestamp_s: state.last_frame_at.map(|_| frame.timestamp_s),
                frame_stamp_ns: state.last_frame_at.map(|_| frame.stamp_ns),
                goal: goal.map(|g| [g.x, g.y]),
                goals_refused: goals_refused.total(),
                goals_refused_by: goals_refused,
                frames_rejected: self.camera.rejects(),
                command: out,
                stop,
                deadline_misses: state.deadline_misses,
                slam_ms: sensed.slam_s * 1e3,
                overhead_ms: if got { ((t_sent - t_frame).as_secs_f64() - sensed.slam_s) * 1e3 } else { 0.0 },
            };
            // A status that cannot go out is a fault like any other (`run` sends the zero).
            self.drive.heartbeat(&beat)?;
            // A new keyframe's map refinement (fusion, local BA, culling), off the command's
            // path: the command is out, and the next frame would wait for it anyway. It is
            // the period's work all the same (deadline accounting below counts it).
            let t_refine = Instant::now();
            if self.pipeline.refine_map() {
                state.timings.refinement(t_refine.elapsed().as_secs_f64());
            }
            state.count_stop(stop, time_s);
            if got {
                state.timings.period(state.periods, (t_sent - t_frame).as_secs_f64(), sensed.slam_s, sensed.decided);
                state.last_frame_wall = Instant::now();
            }
            state.periods += 1;
            let elapsed = work_start.elapsed();
            if elapsed > period {
                state.deadline_misses += 1;
            }
            if opts.status_every_s > 0.0 && time_s >= state.next_status {
                state.next_status += opts.status_every_s;
                state.sample_memory();
                on_status(&Status {
                    beat,
                    time_s,
                    goal_distance_m: goal_distance,
                    period_ms: elapsed.as_secs_f64() * 1e3,
                });
            }
            // End conditions (the zero was already sent this period for goal and shutdown).
            if interrupted {
                break RunOutcome::Interrupted;
            }
            if goal_reached && let Some(end) = self.next_goal(&mut state) {
                break end;
            }
            if let Some(end) = self.end_condition(opts, &mut state, tracking, time_s) {
                break end;
            }
            if opts.realtime && elapsed < period {
                std::thread::sleep(period - elapsed);
            }
        };
        // Whatever ended the run, the last command is zero.
        self.drive.send(DriveCommand::ZERO, Some(StopReason::Shutdown))?;
        tracing::info!(?outcome, periods = state.periods, "run ended; zero command sent");
        Ok(self.summary(outcome, opts, &clock, state))
    }

    /// A period with a new frame: SLAM, and where it tracks and a goal is set, the policy's
    /// command (decided afresh, or the last decision's while it stands).
    fn sense_and_decide(
        &mut self,
        frame: &Frame,
        goal: Option<Point2<f64>>,
        clock: &LoopClock,
        state: &mut LoopState,
    ) -> Sensed {
        let t_frame = Instant::now();
        let now = clock.at(state.periods);
        state.last_frame_at = Some(now);
        warn_about_clock(state.ages.observe(
            crate::io::unix_now_s(),
            frame.timestamp_s,
            self.governor.config().frame_timeout_s,
        ));
        let digest = content_digest(frame);
        if state.content.is_none_or(|(d, _)| d != digest) {
            state.content = Some((digest, now));
        }
        let pose = self.pipeline.sense(&frame.gray, &frame.depth_m, frame.timestamp_s);
        let mut sensed = Sensed { pose, slam_s: t_frame.elapsed().as_secs_f64(), ..Sensed::default() };
        let Some(p) = pose else {
            // Lost: the governor stops the robot, and the next tracked frame decides afresh.
            return sensed;
        };
        state.path.push([p.translation.x, p.translation.y]);
        state.last_pose = Some(p);
        if goal.is_none() {
            // Waiting for a goal: nothing to decide.
            return sensed;
        }
        if self.decision.due() {
            // Otherwise the last decision stands for the rest of its period, as in training.
            let (w, h) = (frame.width(), frame.height());
            let t_encode = Instant::now();
            let last_command = self.decision.last_command();
            let observation = self.pipeline.encode(p, &frame.depth_m, w, h, last_command).ok();
            let t_actor = Instant::now();
            let action = observation.and_then(|obs| self.actor.act(obs));
            state.timings.decision(state.periods, (t_actor - t_encode).as_secs_f64(), t_actor.elapsed().as_secs_f64());
            self.decision.decide(action);
            if let (Some(observe), Some(obs)) = (self.on_decision.as_mut(), observation) {
                observe(obs, action);
            }
            sensed.decided = true;
        }
        sensed
    }

    /// The goal was reached: on to the mission's next goal, or the end of the run.
    fn next_goal(&mut self, state: &mut LoopState) -> Option<RunOutcome> {
        match self.mission.goal_reached() {
            Some(next) => {
                tracing::info!(period = state.periods, x_m = next.x, y_m = next.y, "next goal");
                self.pipeline.set_goal(Point3::new(next.x, next.y, 0.0));
                self.decision.release();
                None
            }
            None if self.mission.finished() => Some(RunOutcome::GoalReached),
            None => {
                tracing::info!(period = state.periods, "waiting for the next goal");
                None
            }
        }
    }

    /// The ends that are not the goal's or an interrupt's: a collision, tracking lost too long,
    /// a camera gone, the time limit.
    fn end_condition(
        &self,
        opts: &RunOptions,
        state: &mut LoopState,
        tracking: TrackingState,
        time_s: f64,
    ) -> Option<RunOutcome> {
        if opts.end_on_collision && self.truth.is_some_and(|t| t.collided()) {
            return Some(RunOutcome::Collision);
        }
        // Never initialised counts as lost: a robot facing a blank wall waits, stopped, as
        // long as it would wait for relocalisation.
        state.lost_since = match (tracking, state.lost_since) {
            (TrackingState::Ok, _) => None,
            (_, None) => Some(time_s),
            (_, s) => s,
        };
        if state.lost_since.is_some_and(|s| time_s - s >= opts.lost_timeout_s) {
            return Some(RunOutcome::Lost);
        }
        // Wall time: in lock-step with a sim that has gone, robot time crawls one period per
        // frame wait.
        let since_frame = state.last_frame_wall.elapsed().as_secs_f64();
        if opts.exit_without_frames_s.is_some_and(|limit| since_frame >= limit) {
            return Some(RunOutcome::SourceEnded);
        }
        if time_s + opts.period_s >= opts.max_duration_s {
            return Some(RunOutcome::Timeout);
        }
        None
    }

    fn summary(&self, outcome: RunOutcome, opts: &RunOptions, clock: &LoopClock, state: LoopState) -> RunSummary {
        // The goal last driven to (the mission's current one, or the one just reached).
        let last_goal = self.pipeline.goal().coords.xy();
        let last_pose = state.last_pose;
        let final_goal_distance_m = last_pose.map(|p| (last_goal - p.translation.vector.xy()).norm());
        let (true_distance, loc_error, collided) = match self.truth {
            Some(t) => {
                let truth = t.pose();
                let err = last_pose.map(|p| (p.translation.vector.xy() - truth.translation.vector).norm());
                (Some((last_goal - truth.translation.vector).norm()), err, Some(t.collided()))
            }
            None => (None, None, None),
        };
        let rejected = self.camera.rejects();
        let goals_refused = self.goals_refused();
        let timing = state.timings.summary();
        RunSummary {
            outcome,
            periods: state.periods,
            duration_s: state.periods as f64 * opts.period_s,
            wall_s: clock.start.elapsed().as_secs_f64(),
            path_length_m: state.path.metres(),
            deadline_misses: state.deadline_misses,
            stops: state.stops,
            frames_dropped: rejected.total(),
            frames_rejected: rejected,
            goals_reached: self.mission.reached,
            goals_refused: goals_refused.total(),
            goals_refused_by: goals_refused,
            final_goal_distance_m,
            final_goal_distance_true_m: true_distance,
            final_loc_error_m: loc_error,
            collided,
            frame_to_command: timing.frame_to_command,
            slam: timing.slam,
            map_refinement: timing.map_refinement,
            loop_overhead: timing.loop_overhead,
            decision_overhead: timing.decision_overhead,
            encode: timing.encode,
            actor: timing.actor,
            first_rss_mb: state.first_rss,
            max_rss_mb: max_opt(state.max_rss, rss_mb()),
            max_map_points: state.max_map_points,
        }
    }
}

/// What a period with a new frame produced.
#[derive(Default)]
struct Sensed {
    /// SLAM's pose, when it tracked.
    pose: Option<Isometry3<f64>>,
    slam_s: f64,
    /// Whether the policy decided this period (rather than holding its last decision).
    decided: bool,
}

/// What the loop carries from one period to the next.
struct LoopState {
    periods: u64,
    /// When the last frame arrived (loop clock), and on the wall clock.
    last_frame_at: Option<f64>,
    last_frame_wall: Instant,
    /// When the frames' content last changed (loop clock), and its digest.
    content: Option<(u64, f64)>,
    ages: FrameAge,
    /// SLAM's motion against the commands sent.
    motion: MotionCheck,
    last_pose: Option<Isometry3<f64>>,
    last_stop: Option<StopReason>,
    lost_since: Option<f64>,
    // For the summary.
    /// The path driven, from SLAM's poses without their jitter.
    path: PathLength,
    stops: BTreeMap<String, u64>,
    deadline_misses: u64,
    timings: PeriodTimings,
    first_rss: Option<f64>,
    max_rss: Option<f64>,
    max_map_points: usize,
    next_status: f64,
}

impl LoopState {
    fn new(stamps: StampClock) -> Self {
        Self {
            periods: 0,
            last_frame_at: None,
            last_frame_wall: Instant::now(),
            content: None,
            ages: FrameAge::new(stamps),
            motion: MotionCheck::new(),
            last_pose: None,
            last_stop: None,
            lost_since: None,
            path: PathLength::new(),
            stops: BTreeMap::new(),
            deadline_misses: 0,
            timings: PeriodTimings::new(),
            first_rss: None,
            max_rss: rss_mb(),
            max_map_points: 0,
            next_status: 0.0,
        }
    }

    /// Counts a stopped period by reason, and logs each change between driving and stopped.
    fn count_stop(&mut self, stop: Option<StopReason>, time_s: f64) {
        if let Some(r) = stop {
            *self.stops.entry(r.as_str().to_string()).or_default() += 1;
        }
        if stop != self.last_stop {
            match stop {
                Some(StopReason::GoalReached) => tracing::info!(period = self.periods, time_s, "goal reached"),
                Some(r) => tracing::warn!(period = self.periods, time_s, reason = r.as_str(), "robot stopped"),
                None => tracing::info!(period = self.periods, time_s, "driving"),
            }
            self.last_stop = stop;
        }
    }

    /// Resident memory at a status line: the first after SLAM's first frames, and the largest.
    fn sample_memory(&mut self) {
        let rss = rss_mb();
        self.max_rss = max_opt(self.max_rss, rss);
        if self.periods > 1 && self.first_rss.is_none() {
            self.first_rss = rss;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{FIRST_FRAME_WAIT_S, RunOptions, RunOutcome, lockstep_wait_s};

    #[test]
    fn lock_step_waits_longer_for_its_first_frame_within_the_no_frames_limit() {
        let opts = RunOptions {
            period_s: 0.1,
            realtime: false,
            max_duration_s: 60.0,
            lost_timeout_s: 5.0,
            goal_tolerance_m: 0.5,
            status_every_s: 0.0,
            end_on_collision: true,
            frame_wait_s: 2.0,
            exit_without_frames_s: None,
        };
        assert_eq!(lockstep_wait_s(&opts, true), 2.0, "after the first frame: loop.frame_wait_s");
        assert_eq!(lockstep_wait_s(&opts, false), FIRST_FRAME_WAIT_S, "the first frame: longer");
        let quick = RunOptions { exit_without_frames_s: Some(3.0), ..opts };
        assert_eq!(lockstep_wait_s(&quick, false), 3.0, "never past the no-frames limit");
        let slow = RunOptions { frame_wait_s: 12.0, ..opts };
        assert_eq!(lockstep_wait_s(&slow, false), 12.0, "never shorter than loop.frame_wait_s");
    }

    #[test]
    fn console_and_json_spell_outcomes_alike() {
        for o in [
            RunOutcome::GoalReached,
            RunOutcome::Lost,
            RunOutcome::Timeout,
            RunOutcome::Interrupted,
            RunOutcome::Collision,
            RunOutcome::SourceEnded,
        ] {
            assert_eq!(serde_json::to_value(o).unwrap(), serde_json::Value::String(o.name().into()));
        }
    }
}

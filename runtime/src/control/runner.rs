//! The fixed-rate control loop: per period, newest frame → SLAM → encode → actor → governor →
//! drive, with per-stage timing, deadline accounting and a run summary.
//!
//! The drive command is sent every period, zero included. Any fault ends in a zero command:
//! the governor's stops, and on the way out of the loop (goal, timeout, shutdown, a source
//! error) a final zero with its reason.

use crate::config::StampClock;
use crate::control::frame_age::{ClockWarning, FrameAge, MAX_CLOCK_OFFSET_S};
use crate::control::governor::{Governor, GovernorInput, StopReason};
use crate::control::mission::Mission;
use crate::io::DriveCommand;
use crate::io::{CameraSource, DriveSink, Frame, GoalInbox, GroundTruth, Heartbeat, IoError, RejectCounts};
use crate::pipeline::Pipeline;
use crate::policy::{ActionSpec, FrozenActor};
use crate::slam::TrackingState;
use nalgebra::{Isometry3, Point2, Point3};
use serde::Serialize;
use std::collections::BTreeMap;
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

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunOutcome {
    /// The goal, or the mission's last goal, is reached.
    GoalReached,
    /// Tracking stayed lost (or never initialised) for `lost_timeout_s`.
    Lost,
    Timeout,
    Interrupted,
    /// The simulator reports a collision (ground truth only).
    Collision,
    /// The camera source ended or failed.
    SourceEnded,
}

impl RunOutcome {
    /// The name the summary JSON uses, for the console too (one spelling everywhere).
    pub fn name(self) -> &'static str {
        match self {
            Self::GoalReached => "goal-reached",
            Self::Lost => "lost",
            Self::Timeout => "timeout",
            Self::Interrupted => "interrupted",
            Self::Collision => "collision",
            Self::SourceEnded => "source-ended",
        }
    }
}

/// Median and 99th percentile, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Percentiles {
    pub median_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

/// Median, 99th percentile and maximum of `v` (sorted in place); zeros when empty.
pub fn percentiles(v: &mut [f64]) -> Percentiles {
    v.sort_by(f64::total_cmp);
    let q = |q: f64| slamnav_util::stats::quantile_of_sorted(v, q);
    Percentiles { median_ms: q(0.5), p99_ms: q(0.99), max_ms: q(1.0) }
}

#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    pub outcome: RunOutcome,
    pub periods: u64,
    /// Robot time (periods × period), seconds.
    pub duration_s: f64,
    pub wall_s: f64,
    /// SLAM's path length, metres.
    pub path_length_m: f64,
    pub deadline_misses: u64,
    /// Periods spent stopped, by reason.
    pub stops: BTreeMap<String, u64>,
    pub frames_dropped: u64,
    /// The same by reason.
    pub frames_rejected: RejectCounts,
    pub goals_reached: u64,
    /// Goals refused (wrong frame, too far for the policy).
    pub goals_refused: u64,
    /// Distance to the last goal by SLAM's pose at the end, metres.
    pub final_goal_distance_m: Option<f64>,
    /// Ground truth, where known.
    pub final_goal_distance_true_m: Option<f64>,
    pub final_loc_error_m: Option<f64>,
    pub collided: Option<bool>,
    /// Frame in → command out (SLAM + encode + actor + governor + send).
    pub frame_to_command: Percentiles,
    pub slam: Percentiles,
    /// The loop's own work outside SLAM: encode + actor + governor + send, every period with
    /// a frame.
    pub loop_overhead: Percentiles,
    /// The same over the periods in which the policy decided: with `action_repeat` > 1 most
    /// periods only hold the last command, and this is the figure that includes the actor.
    pub decision_overhead: Percentiles,
    pub encode: Percentiles,
    pub actor: Percentiles,
    /// RSS at the second status line (after SLAM's first frames) and the largest seen, MB.
    pub first_rss_mb: Option<f64>,
    pub max_rss_mb: Option<f64>,
    /// The most points SLAM's map held at once (what the encoder bins every period).
    pub max_map_points: usize,
}

/// What one period did, for status lines and zenoh status messages.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Status {
    pub period: u64,
    pub time_s: f64,
    pub tracking: &'static str,
    pub tracked_points: usize,
    /// SLAM pose in the map frame [x, y, yaw].
    pub pose: Option<[f64; 3]>,
    pub goal_distance_m: Option<f64>,
    pub command: DriveCommand,
    pub stop: Option<StopReason>,
    pub slam_ms: f64,
    pub period_ms: f64,
}

/// Resident set size of this process, MB (Linux; None elsewhere).
pub fn rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Timing samples kept for the summary (the most recent ones), so that memory stays flat on a
/// robot that runs for hours.
const MAX_SAMPLES: usize = 100_000;

fn record(samples: &mut Vec<f64>, index: u64, value: f64) {
    if samples.len() < MAX_SAMPLES {
        samples.push(value);
    } else {
        samples[(index % MAX_SAMPLES as u64) as usize] = value;
    }
}

fn max_opt(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(x), Some(y)) => Some(x.max(y)),
        (x, None) => x,
        (None, y) => y,
    }
}

fn yaw(p: &Isometry3<f64>) -> f64 {
    let r = p.rotation * nalgebra::Vector3::x();
    r.y.atan2(r.x)
}

pub struct Runner<'a> {
    pub pipeline: &'a mut Pipeline,
    pub actor: &'a mut FrozenActor,
    pub action: ActionSpec,
    pub governor: Governor,
    pub camera: &'a mut dyn CameraSource,
    pub drive: &'a mut dyn DriveSink,
    pub truth: Option<&'a dyn GroundTruth>,
    /// The goals: the current one, those queued, and whether more may arrive.
    pub mission: &'a mut Mission,
    /// Goals that arrive while running (a ROS 2 goal topic).
    pub goals: Option<&'a mut dyn GoalInbox>,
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

impl Runner<'_> {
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
        let start = Instant::now();
        let period = Duration::from_secs_f64(opts.period_s);
        let (w, h) = (self.pipeline.camera().width as usize, self.pipeline.camera().height as usize);
        let mut frame = Frame::new(w, h);
        // Loop clock: wall time in real time, robot time (periods × period) in lock-step, so
        // that frame ages and timeouts mean the same in both and lock-step runs reproduce.
        let clock =
            |periods: u64| if opts.realtime { start.elapsed().as_secs_f64() } else { periods as f64 * opts.period_s };
        let mut last_frame_at: Option<f64> = None;
        let mut last_frame_wall = Instant::now();
        let mut last_stop: Option<StopReason> = None;
        let mut last_command = (0.0, 0.0);
        let mut last_pose: Option<Isometry3<f64>> = None;
        let mut path = 0.0;
        let mut lost_since: Option<f64> = None;
        let mut stops: BTreeMap<String, u64> = BTreeMap::new();
        let mut deadline_misses = 0;
        let (mut encode_ms, mut actor_ms) = (Vec::with_capacity(1024), Vec::with_capacity(1024));
        let mut first_rss: Option<f64> = None;
        let (mut f2c, mut slam_ms, mut overhead, mut decision_overhead) =
            (Vec::with_capacity(1024), Vec::with_capacity(1024), Vec::with_capacity(1024), Vec::with_capacity(1024));
        let mut decisions = 0u64;
        let mut max_rss = rss_mb();
        let mut max_map_points = 0;
        let mut next_status = 0.0;
        let mut periods = 0u64;
        // The policy decides every `action_repeat` tracked periods and its command is held in
        // between (the governor still runs every period).
        let mut held: Option<DriveCommand> = None;
        let mut hold_left = 0u32;
        // When the frames' content last changed (loop clock), and its digest.
        let mut content: Option<(u64, f64)> = None;
        // Frames are aged from their capture stamps in real time; in lock-step the sim's clock
        // is not ours.
        let mut ages =
            FrameAge::new(if opts.realtime { self.camera.stamp_clock() } else { StampClock::Unsynchronised });
        if let Some(g) = self.mission.current() {
            self.pipeline.set_goal(Point3::new(g.x, g.y, 0.0));
        }
        let outcome = loop {
            let t0 = Instant::now();
            let time_s = periods as f64 * opts.period_s;
            let interrupted = shutdown.load(Ordering::SeqCst);
            let fetched = if opts.realtime {
                self.camera.next_frame(&mut frame)
            } else {
                self.camera.wait_frame(&mut frame, Duration::from_secs_f64(opts.frame_wait_s))
            };
            let got = match fetched {
                Ok(g) => g,
                Err(IoError::Ended { .. }) => break RunOutcome::SourceEnded,
                Err(e) => return Err(e),
            };
            let t_frame = Instant::now();
            // The period's own work: in lock-step the wait for a frame is the sim's time, not ours.
            let work_start = if opts.realtime { t0 } else { t_frame };
            let mut pose = None;
            let mut command = None;
            let mut slam_time = 0.0;
            let mut decided = false;
            // Goals from outside, checked against the mission's rules where the robot is now.
            if let Some(msg) = self.goals.as_mut().and_then(|g| g.take()) {
                let here = last_pose.map_or(Point2::origin(), |p| Point2::new(p.translation.x, p.translation.y));
                match self.mission.offer(&msg.frame_id, Point2::new(msg.x_m, msg.y_m), here) {
                    Ok(()) => {
                        tracing::info!(period = periods, x_m = msg.x_m, y_m = msg.y_m, "new goal");
                        self.pipeline.set_goal(Point3::new(msg.x_m, msg.y_m, 0.0));
                        // The new goal is decided on at once, not after the held action.
                        hold_left = 0;
                    }
                    Err(reason) => tracing::warn!(period = periods, %reason, "goal refused"),
                }
            }
            let goal = self.mission.current();
            if got {
                let now = clock(periods);
                last_frame_at = Some(now);
                match ages.observe(crate::io::unix_now_s(), frame.timestamp_s, self.governor.config().frame_timeout_s) {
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
                let digest = content_digest(&frame);
                if content.is_none_or(|(d, _)| d != digest) {
                    content = Some((digest, now));
                }
                pose = self.pipeline.sense(&frame.gray, &frame.depth_m, frame.timestamp_s);
                slam_time = t_frame.elapsed().as_secs_f64();
                if let Some(p) = pose {
                    if let Some(q) = last_pose {
                        path += (p.translation.vector - q.translation.vector).xy().norm();
                    }
                    last_pose = Some(p);
                    if goal.is_none() {
                        // Waiting for a goal: nothing to decide.
                        command = None;
                    } else if hold_left > 0 && held.is_some() {
                        // Between decisions the policy's last command stands, as in training.
                        hold_left -= 1;
                        command = held;
                    } else {
                        let t_encode = Instant::now();
                        let observation = self.pipeline.encode(p, &frame.depth_m, w, h, last_command).ok();
                        let t_actor = Instant::now();
                        command = observation.and_then(|obs| self.actor.act(obs)).map(|a| {
                            let (v, om) = self.action.command(a);
                            DriveCommand { linear_mps: v, angular_radps: om }
                        });
                        record(&mut encode_ms, periods, (t_actor - t_encode).as_secs_f64() * 1e3);
                        record(&mut actor_ms, periods, t_actor.elapsed().as_secs_f64() * 1e3);
                        held = command;
                        hold_left = self.action.action_repeat.saturating_sub(1);
                        decided = true;
                    }
                } else {
                    // Lost: the next tracked frame decides afresh.
                    hold_left = 0;
                }
            }
            let tracking = self.pipeline.tracker().state();
            let goal_distance = last_pose.zip(goal).map(|(p, g)| (g.coords - p.translation.vector.xy()).norm());
            let goal_reached = pose.is_some() && goal_distance.is_some_and(|d| d < opts.goal_tolerance_m);
            // A period without a new frame holds the last command until the frame timeout
            // stops it, as a base holds its last velocity: a lone dropped frame is no fault.
            let command = if got { command } else { Some(self.governor.last()) };
            let timeout = self.governor.config().frame_timeout_s;
            // With capture stamps a frame is as old as its capture, not its arrival: a camera
            // whose frames come regularly but late is stale. A stamp from the future by more
            // than the timeout means the clocks disagree, and stops too.
            let capture_age = ages.age_s(crate::io::unix_now_s(), frame.timestamp_s);
            let input = GovernorInput {
                command,
                tracking_ok: pose.is_some() || (!got && tracking == TrackingState::Ok),
                initialised: tracking != TrackingState::NotInitialised,
                frame_age_s: last_frame_at.map(|t| {
                    let arrival = clock(periods) - t;
                    capture_age.map_or(arrival, |c| arrival.max(c))
                }),
                camera_frozen: content.is_some_and(|(_, since)| clock(periods) - since > timeout),
                processing_s: work_start.elapsed().as_secs_f64(),
                goal_reached,
                no_goal: goal.is_none(),
                shutdown: interrupted,
            };
            let (out, stop) = self.governor.step(&input, opts.period_s);
            self.drive.send(out, stop)?;
            let t_sent = Instant::now();
            let tracked_points = self.pipeline.tracker().tracked_points().count();
            max_map_points = max_map_points.max(self.pipeline.tracker().map().points().len());
            let pose_xy_yaw = last_pose.map(|p| [p.translation.x, p.translation.y, yaw(&p)]);
            let beat = Heartbeat {
                period: periods + 1,
                tracking,
                tracked_points,
                pose: pose_xy_yaw,
                frame_timestamp_s: last_frame_at.map(|_| frame.timestamp_s),
                goal: goal.map(|g| [g.x, g.y]),
                frames_rejected: self.camera.rejects(),
                command: out,
                stop,
                deadline_misses,
                slam_ms: slam_time * 1e3,
                overhead_ms: if got { ((t_sent - t_frame).as_secs_f64() - slam_time) * 1e3 } else { 0.0 },
            };
            // A status that cannot go out is a fault like any other (`run` sends the zero).
            self.drive.heartbeat(&beat)?;
            last_command = (out.linear_mps, out.angular_radps);
            if let Some(r) = stop {
                *stops.entry(r.as_str().to_string()).or_default() += 1;
            }
            if stop != last_stop {
                match stop {
                    Some(StopReason::GoalReached) => tracing::info!(period = periods, time_s, "goal reached"),
                    Some(r) => tracing::warn!(period = periods, time_s, reason = r.as_str(), "robot stopped"),
                    None => tracing::info!(period = periods, time_s, "driving"),
                }
                last_stop = stop;
            }
            if got {
                record(&mut f2c, periods, (t_sent - t_frame).as_secs_f64() * 1e3);
                record(&mut slam_ms, periods, slam_time * 1e3);
                let own = ((t_sent - t_frame).as_secs_f64() - slam_time) * 1e3;
                record(&mut overhead, periods, own);
                if decided {
                    record(&mut decision_overhead, decisions, own);
                    decisions += 1;
                }
            }
            periods += 1;
            let elapsed = work_start.elapsed();
            if elapsed > period {
                deadline_misses += 1;
            }
            if opts.status_every_s > 0.0 && time_s >= next_status {
                next_status += opts.status_every_s;
                let rss = rss_mb();
                max_rss = max_opt(max_rss, rss);
                if periods > 1 && first_rss.is_none() {
                    first_rss = rss;
                }
                on_status(&Status {
                    period: periods,
                    time_s,
                    tracking: match tracking {
                        TrackingState::NotInitialised => "not-initialised",
                        TrackingState::Ok => "ok",
                        TrackingState::Lost => "lost",
                    },
                    tracked_points,
                    pose: pose_xy_yaw,
                    goal_distance_m: goal_distance,
                    command: out,
                    stop,
                    slam_ms: slam_time * 1e3,
                    period_ms: elapsed.as_secs_f64() * 1e3,
                });
            }
            // End conditions (the zero was already sent this period for goal and shutdown).
            if interrupted {
                break RunOutcome::Interrupted;
            }
            if goal_reached {
                match self.mission.goal_reached() {
                    Some(next) => {
                        tracing::info!(period = periods, x_m = next.x, y_m = next.y, "next goal");
                        self.pipeline.set_goal(Point3::new(next.x, next.y, 0.0));
                        hold_left = 0;
                    }
                    None if self.mission.finished() => break RunOutcome::GoalReached,
                    None => tracing::info!(period = periods, "waiting for the next goal"),
                }
            }
            if opts.end_on_collision && self.truth.is_some_and(|t| t.collided()) {
                break RunOutcome::Collision;
            }
            // Never initialised counts as lost: a robot facing a blank wall waits, stopped, as
            // long as it would wait for relocalisation.
            lost_since = match (tracking, lost_since) {
                (TrackingState::Ok, _) => None,
                (_, None) => Some(time_s),
                (_, s) => s,
            };
            if lost_since.is_some_and(|s| time_s - s >= opts.lost_timeout_s) {
                break RunOutcome::Lost;
            }
            // Wall time: in lock-step with a sim that has gone, robot time crawls one period per
            // frame wait.
            if got {
                last_frame_wall = Instant::now();
            }
            let since_frame = last_frame_wall.elapsed().as_secs_f64();
            if opts.exit_without_frames_s.is_some_and(|limit| since_frame >= limit) {
                break RunOutcome::SourceEnded;
            }
            if time_s + opts.period_s >= opts.max_duration_s {
                break RunOutcome::Timeout;
            }
            if opts.realtime && elapsed < period {
                std::thread::sleep(period - elapsed);
            }
        };
        // Whatever ended the run, the last command is zero.
        self.drive.send(DriveCommand::ZERO, Some(StopReason::Shutdown))?;
        tracing::info!(?outcome, periods, "run ended; zero command sent");
        // The goal last driven to (the mission's current one, or the one just reached).
        let last_goal = self.pipeline.goal().coords.xy();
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
        Ok(RunSummary {
            outcome,
            periods,
            duration_s: periods as f64 * opts.period_s,
            wall_s: start.elapsed().as_secs_f64(),
            path_length_m: path,
            deadline_misses,
            stops,
            frames_dropped: rejected.total(),
            frames_rejected: rejected,
            goals_reached: self.mission.reached,
            goals_refused: self.mission.refused,
            final_goal_distance_m,
            final_goal_distance_true_m: true_distance,
            final_loc_error_m: loc_error,
            collided,
            frame_to_command: percentiles(&mut f2c),
            slam: percentiles(&mut slam_ms),
            loop_overhead: percentiles(&mut overhead),
            decision_overhead: percentiles(&mut decision_overhead),
            encode: percentiles(&mut encode_ms),
            actor: percentiles(&mut actor_ms),
            first_rss_mb: first_rss,
            max_rss_mb: max_opt(max_rss, rss_mb()),
            max_map_points,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::RunOutcome;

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

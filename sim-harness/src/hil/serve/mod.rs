//! `slamnav-sim serve`: the simulator as a robot on the network. It publishes `RgbdFrame`s
//! on zenoh, takes the ROS 2 `Twist` the runtime sends (as a TurtleBot's bridge would),
//! integrates the robot, and judges the episode from ground truth and the runtime's status.
//!
//! Lock-step pacing advances one period per command, so a run reproduces bit for bit; real-time
//! pacing publishes on the wall clock and the robot keeps moving on its last command, stopping
//! by itself when commands stop arriving (as real bases do).

use super::faults::{FaultConfig, FaultPlan, FrameFate, FreezeKind, malformed_message};
use crate::SimError;
use crate::episodes;
use nalgebra::{Isometry2, Point2, Vector2};
use serde::{Deserialize, Serialize};
use slamnav_runtime::config::ZenohConfig;
use slamnav_runtime::control::governor::StopReason;
use slamnav_runtime::io::Heartbeat;
use slamnav_runtime::io::ros2::{self, KeyStyle};
use slamnav_runtime::io::wire::{self, Twist, TwistStamped};
use slamnav_world::{CameraConfig, RobotConfig, SimRobot, World};
use std::collections::VecDeque;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::{Duration, Instant};
use zenoh::Wait;

mod config;
mod link;
mod report;

pub use config::{Keys, RobotSide, Ros2Camera, ServeConfig, ServePacing, episode_of, runtime_camera_toml};
use link::*;
pub use report::{CommandRecord, FaultResponse, Latency, ServeOutcome, ServeReport};
use report::{command_digest, fault_responses, latency};

/// The simulated robot, its camera and the bookkeeping of one episode.
struct Robot {
    /// The world, the camera and the base, as training simulates them.
    sim: SimRobot,
    goal_world: Point2<f64>,
    /// Ground truth in the start frame by frame timestamp (ns), the most recent frames.
    truth: VecDeque<(u64, Isometry2<f64>)>,
    path_m: f64,
    /// The last images taken, newest last, for a frozen camera that cycles them.
    recent: VecDeque<slamnav_world::RgbdImage>,
    /// How many of them to keep: [`CYCLED_IMAGES`] with a cycling freeze configured, else none
    /// (no copy of every frame for a fault that never comes).
    recent_kept: usize,
    /// Frames sent while frozen (which image a cycling camera sends, which value the changing
    /// pixel takes).
    frozen_frames: u64,
}

/// Images a cycling frozen camera sends in turn.
const CYCLED_IMAGES: usize = 3;

/// One frame's messages, each with the camera channel it goes out on.
type Outgoing = Vec<(usize, Vec<u8>)>;
/// The RgbdFrame, or the colour image: where malformed messages are injected too.
const CHANNEL_FRAME: usize = 0;
const CHANNEL_DEPTH: usize = 1;
const CHANNEL_INFO: usize = 2;

/// Frames whose ground truth is kept for matching against the runtime's status.
const TRUTH_HISTORY: usize = 512;

impl Robot {
    fn true_in_start(&self) -> Isometry2<f64> {
        self.sim.start_from_robot()
    }

    /// Renders the current pose and encodes it with `timestamp_ns`: one `RgbdFrame`, or (with
    /// `ros2`, the camera's calibration) CameraInfo, colour and depth images.
    fn frame(
        &mut self,
        timestamp_ns: u64,
        width: u32,
        height: u32,
        ros2: Option<&slamnav_slam::PinholeCamera>,
        frozen: Option<FreezeKind>,
    ) -> Result<Outgoing, SimError> {
        // A frozen camera sends what it last took (its noise included) again, in the manner of
        // its kind; before its first frame there is nothing to repeat.
        let frozen = frozen.filter(|_| self.sim.frames_taken() > 0);
        let mut altered;
        let image = match frozen {
            None => {
                let image = self.sim.render();
                if self.recent_kept > 0 {
                    if self.recent.len() == self.recent_kept {
                        self.recent.pop_front();
                    }
                    self.recent.push_back(image.clone());
                }
                self.sim.image()
            }
            Some(kind) => {
                self.frozen_frames += 1;
                match kind {
                    FreezeKind::Repeat => self.sim.image(),
                    FreezeKind::Cycle => {
                        let k = self.frozen_frames as usize % self.recent.len().max(1);
                        self.recent.get(k).unwrap_or(self.sim.image())
                    }
                    FreezeKind::OnePixel => {
                        altered = self.sim.image().clone();
                        if let Some(p) = altered.gray.first_mut() {
                            *p = (self.frozen_frames % 256) as u8;
                        }
                        &altered
                    }
                }
            }
        };
        let pose = self.true_in_start();
        self.truth.push_back((timestamp_ns, pose));
        if self.truth.len() > TRUTH_HISTORY {
            self.truth.pop_front();
        }
        let Some(camera) = ros2 else {
            let frame =
                wire::encode_rgbd(&wire::rgbd_header(timestamp_ns, width, height, 0), &image.gray, &image.depth_mm)
                    .map_err(|e| SimError::Invalid(e.to_string()))?;
            return Ok(vec![(CHANNEL_FRAME, frame)]);
        };
        let stamp = ros2::time_of_ns(timestamp_ns);
        let depth: Vec<u8> = image.depth_mm.iter().flat_map(|d| d.to_le_bytes()).collect();
        let message = |encoding, bpp: u32, data| {
            ros2::encode_image(&ros2::ImageView {
                stamp,
                height,
                width,
                encoding,
                is_bigendian: false,
                step: width * bpp,
                data,
            })
        };
        let info = wire::to_cdr(&ros2::camera_info_of(stamp, camera)).map_err(|e| SimError::Invalid(e.to_string()))?;
        Ok(vec![
            (CHANNEL_INFO, info),
            (CHANNEL_FRAME, message("mono8", 1, &image.gray)),
            (CHANNEL_DEPTH, message("16UC1", 2, &depth)),
        ])
    }

    /// Moves one period; true on collision.
    fn step(&mut self, v: f64, w: f64, dt: f64) -> bool {
        let before = self.sim.world_from_robot().translation.vector;
        let out = self.sim.step(v, w, dt);
        self.path_m += (self.sim.world_from_robot().translation.vector - before).norm();
        out.collided
    }

    fn goal_distance(&self) -> f64 {
        (self.goal_world.coords - self.sim.world_from_robot().translation.vector).norm()
    }

    fn loc_error(&self, s: &Heartbeat) -> Option<f64> {
        let (pose, t) = (s.pose?, s.frame_timestamp_s?);
        let ns = (t * 1e9).round() as u64;
        let (_, truth) = self.truth.iter().find(|(k, _)| k.abs_diff(ns) < 1000)?;
        Some((Vector2::new(pose[0], pose[1]) - truth.translation.vector).norm())
    }
}

struct Tally {
    commands: Vec<CommandRecord>,
    malformed_commands: u64,
    latencies: Vec<f64>,
    loc_errors: Vec<f64>,
    last_loc_error: Option<f64>,
    runtime_stop: Option<String>,
    status_messages: u64,
}

impl Tally {
    fn command(&mut self, t_s: f64, tw: &Twist) -> CommandRecord {
        let r = CommandRecord { t_s, linear_mps: tw.linear.x, angular_radps: tw.angular.z };
        self.commands.push(r);
        r
    }
}

/// Runs one episode. `shutdown` ends it as `Interrupted`. Status lines go to stderr.
pub fn serve(cfg: &ServeConfig, shutdown: &AtomicBool) -> Result<ServeReport, SimError> {
    let world = slamnav_world::load_world(&cfg.world)?;
    let (start, goal) = episode_of(&world, cfg.set.as_deref(), cfg.episode)?;
    let world_from_start = Isometry2::new(Vector2::new(start[0], start[1]), start[2]);
    let goal_world = world_from_start * Point2::new(goal[0], goal[1]);
    eprintln!(
        "serve: '{}' episode {}: start ({:.3}, {:.3}, {:.3}), goal in the start frame ({:.3}, {:.3}); {:?}, {} s periods",
        world.name, cfg.episode, start[0], start[1], start[2], goal[0], goal[1], cfg.pacing, cfg.period_s
    );
    eprintln!("serve: the runtime's camera for this sim:\n{}", runtime_camera_toml(cfg, &world));
    // The noise seed picks the noise stream, as an episode's seed does in training.
    let camera = CameraConfig::xtion(cfg.width, cfg.height);
    let mut robot = Robot {
        sim: SimRobot::new(world, camera, RobotConfig::default(), world_from_start, cfg.noise_seed),
        goal_world,
        truth: VecDeque::new(),
        path_m: 0.0,
        recent: VecDeque::new(),
        recent_kept: if cfg.faults.freeze_kind == FreezeKind::Cycle { CYCLED_IMAGES } else { 0 },
        frozen_frames: 0,
    };
    let (tx, commands) = channel();
    let (stx, statuses) = channel();
    let mut link = Link::open(cfg, tx, stx)?;
    let mut tally = Tally {
        commands: Vec::new(),
        malformed_commands: 0,
        latencies: Vec::new(),
        loc_errors: Vec::new(),
        last_loc_error: None,
        runtime_stop: None,
        status_messages: 0,
    };
    let mut plan = FaultPlan::new(cfg.faults.clone(), cfg.period_s);
    let ros2_camera = cfg.ros2.as_ref().map(|_| slamnav_runtime::io::source::sim::pinhole_of(robot.sim.camera()));
    let run = Episode { cfg, shutdown, commands: &commands, statuses: &statuses, started: Instant::now(), ros2_camera };
    let mut counts = Counts::default();
    let outcome = match cfg.pacing {
        ServePacing::Lockstep => run.lockstep(&mut robot, &mut link, &mut plan, &mut tally, &mut counts)?,
        ServePacing::Realtime => run.realtime(&mut robot, &mut link, &mut plan, &mut tally, &mut counts)?,
    };
    let sim_time_s = counts.periods as f64 * cfg.period_s;
    let faults = fault_responses(cfg, &tally.commands);
    let mean_loc =
        (!tally.loc_errors.is_empty()).then(|| tally.loc_errors.iter().sum::<f64>() / tally.loc_errors.len() as f64);
    Ok(ServeReport {
        outcome,
        world: robot.sim.world().name.clone(),
        episode: cfg.episode,
        pacing: cfg.pacing,
        periods: counts.periods,
        sim_time_s,
        wall_s: run.started.elapsed().as_secs_f64(),
        frames_published: counts.published,
        frames_dropped: counts.dropped,
        frames_stalled: counts.stalled,
        malformed_sent: counts.malformed,
        publisher_restarts: counts.restarts,
        commands_received: tally.commands.len() as u64,
        malformed_commands: tally.malformed_commands,
        drive_timeout_periods: counts.drive_timeouts,
        last_command: tally.commands.last().copied(),
        path_length_m: robot.path_m,
        final_goal_distance_true_m: robot.goal_distance(),
        final_loc_error_m: tally.last_loc_error,
        mean_loc_error_m: mean_loc,
        runtime_stop: tally.runtime_stop.clone(),
        status_messages: tally.status_messages,
        frame_to_command: latency(std::mem::take(&mut tally.latencies)),
        faults,
        command_digest: format!("{:016x}", command_digest(&tally.commands)),
    })
}

#[derive(Default)]
struct Counts {
    periods: u64,
    published: u64,
    dropped: u64,
    stalled: u64,
    malformed: u64,
    restarts: u64,
    drive_timeouts: u64,
}

struct Episode<'a> {
    cfg: &'a ServeConfig,
    shutdown: &'a AtomicBool,
    commands: &'a Receiver<Inbound>,
    statuses: &'a Receiver<Heartbeat>,
    started: Instant,
    /// The camera's calibration, when it goes out as ROS 2 messages.
    ros2_camera: Option<slamnav_slam::PinholeCamera>,
}

/// Where the loop's checks end the episode.
enum Verdict {
    Continue,
    End(ServeOutcome),
}

impl Episode<'_> {
    /// Reads the runtime's status messages; a goal-reached stop ends the episode.
    fn statuses(&self, robot: &Robot, tally: &mut Tally) -> Verdict {
        let mut verdict = Verdict::Continue;
        while let Ok(s) = self.statuses.try_recv() {
            tally.status_messages += 1;
            if let Some(e) = robot.loc_error(&s) {
                tally.loc_errors.push(e);
                tally.last_loc_error = Some(e);
            }
            if s.stop == Some(StopReason::GoalReached) {
                let arrived = robot.goal_distance() < self.cfg.robot.arrive_true_m;
                verdict = Verdict::End(if arrived { ServeOutcome::Success } else { ServeOutcome::FalseArrival });
            }
            tally.runtime_stop = s.stop.map(|r| r.as_str().to_string());
        }
        verdict
    }

    /// Publishes this period's frame (or what the faults put in its place). Returns whether
    /// the frame itself went out.
    fn publish(
        &self,
        link: &mut Link,
        plan: &mut FaultPlan,
        counts: &mut Counts,
        frame: Outgoing,
        time_s: f64,
        pending: &mut VecDeque<(Instant, Outgoing)>,
    ) -> Result<bool, SimError> {
        let fate = plan.fate(counts.periods, time_s);
        if fate == FrameFate::Down {
            if link.camera.is_some() {
                link.down()?;
                counts.restarts += 1;
                eprintln!("serve: t={time_s:.1}s camera publisher down (fault)");
            }
            return Ok(false);
        }
        if link.camera.is_none() {
            link.up()?;
            eprintln!("serve: t={time_s:.1}s camera publisher back");
        }
        match fate {
            FrameFate::Publish { delay_s } if delay_s > 0.0 => {
                pending.push_back((Instant::now() + Duration::from_secs_f64(delay_s), frame));
                counts.published += 1;
                Ok(true)
            }
            FrameFate::Publish { .. } => {
                link.put(frame)?;
                counts.published += 1;
                Ok(true)
            }
            FrameFate::Dropped => {
                counts.dropped += 1;
                Ok(false)
            }
            FrameFate::Stalled | FrameFate::Down => {
                counts.stalled += 1;
                Ok(false)
            }
            FrameFate::Malformed(n) => {
                let c = plan.config();
                let image = frame.iter().find(|(ch, _)| *ch == CHANNEL_FRAME).map_or(&[][..], |(_, b)| b);
                for i in 0..n {
                    let m = malformed_message(c.malformed_kind, counts.malformed as u32 + i, image, c.seed);
                    link.put_on(CHANNEL_FRAME, m)?;
                }
                counts.malformed += u64::from(n);
                Ok(false)
            }
        }
    }

    fn lockstep(
        &self,
        robot: &mut Robot,
        link: &mut Link,
        plan: &mut FaultPlan,
        tally: &mut Tally,
        counts: &mut Counts,
    ) -> Result<ServeOutcome, SimError> {
        let period = self.cfg.period_s;
        let mut unused = VecDeque::new();
        loop {
            let time_s = counts.periods as f64 * period;
            if time_s >= self.cfg.max_duration_s {
                return Ok(ServeOutcome::Timeout);
            }
            let timestamp_ns = counts.periods * (period * 1e9).round() as u64;
            let frozen = plan.config().frozen(time_s).then_some(plan.config().freeze_kind);
            // The base's odometry of this instant goes out before the camera's frame, as a
            // base publishing faster than the camera would have it there first.
            link.put_odom(timestamp_ns, robot)?;
            let frame =
                robot.frame(timestamp_ns, self.cfg.width, self.cfg.height, self.ros2_camera.as_ref(), frozen)?;
            link.put_truth(timestamp_ns as f64 * 1e-9, robot)?;
            // Lock-step frames go out at once; a delay would only slow the run down.
            let first = tally.commands.is_empty();
            // Kept only until the runtime answers, to offer the first frame again.
            let resend = first.then(|| frame.clone());
            let published = self.publish(link, plan, counts, frame, time_s, &mut unused)?;
            let mut sent_at = Instant::now();
            // Wait for this period's command, reading status messages meanwhile.
            let waited = Instant::now();
            let command = loop {
                if self.shutdown.load(Ordering::SeqCst) {
                    return Ok(ServeOutcome::Interrupted);
                }
                if let Verdict::End(o) = self.statuses(robot, tally) {
                    return Ok(o);
                }
                match self.commands.recv_timeout(POLL) {
                    Ok(Inbound::Command(at, tw)) => break (at, tw),
                    Ok(Inbound::Malformed) => tally.malformed_commands += 1,
                    Err(RecvTimeoutError::Disconnected) => return Ok(ServeOutcome::RuntimeGone),
                    Err(RecvTimeoutError::Timeout) => {}
                }
                let waiting = waited.elapsed().as_secs_f64();
                if first {
                    // Until the runtime is there, offer the first frame again now and then
                    // (it skips a frame it has already seen).
                    if waiting > self.cfg.robot.connect_timeout_s {
                        return Err(SimError::Invalid(format!(
                            "no command on '{}' within {} s: is the runtime running and connected?",
                            self.cfg.keys.cmd_vel, self.cfg.robot.connect_timeout_s
                        )));
                    }
                    if let Some(f) = resend.as_ref().filter(|_| published && sent_at.elapsed() > RESEND_FIRST_FRAME) {
                        link.put(f.clone())?;
                        sent_at = Instant::now();
                    }
                } else if waiting > self.cfg.robot.runtime_gone_s {
                    return Ok(ServeOutcome::RuntimeGone);
                }
            };
            let (at, tw) = command;
            if published {
                tally.latencies.push(at.saturating_duration_since(sent_at).as_secs_f64() * 1e3);
            }
            let rec = tally.command(time_s + period, &tw);
            counts.periods += 1;
            if robot.step(rec.linear_mps, rec.angular_radps, period) {
                return Ok(ServeOutcome::Collision);
            }
            if counts.periods.is_multiple_of(STATUS_EVERY_PERIODS) {
                self.print_status(robot, counts, tally);
            }
        }
    }

    fn realtime(
        &self,
        robot: &mut Robot,
        link: &mut Link,
        plan: &mut FaultPlan,
        tally: &mut Tally,
        counts: &mut Counts,
    ) -> Result<ServeOutcome, SimError> {
        let period = Duration::from_secs_f64(self.cfg.period_s);
        let mut pending: VecDeque<(Instant, Outgoing)> = VecDeque::new();
        let mut current = (0.0, 0.0);
        let mut last_command_at: Option<Instant> = None;
        let mut next_tick = Instant::now();
        let connect_deadline = Instant::now() + Duration::from_secs_f64(self.cfg.robot.connect_timeout_s);
        loop {
            // One period: the camera takes a frame of the current pose.
            let time_s = counts.periods as f64 * self.cfg.period_s;
            if time_s >= self.cfg.max_duration_s {
                return Ok(ServeOutcome::Timeout);
            }
            // Stamped at capture on the system clock, as a camera driver stamps its images: the
            // runtime ages frames from this, so a delayed link stops the robot.
            let timestamp_ns = unix_now_ns();
            let frozen = plan.config().frozen(time_s).then_some(plan.config().freeze_kind);
            // The base's odometry of this instant goes out before the camera's frame, as a
            // base publishing faster than the camera would have it there first.
            link.put_odom(timestamp_ns, robot)?;
            let frame =
                robot.frame(timestamp_ns, self.cfg.width, self.cfg.height, self.ros2_camera.as_ref(), frozen)?;
            link.put_truth(timestamp_ns as f64 * 1e-9, robot)?;
            self.publish(link, plan, counts, frame, time_s, &mut pending)?;
            next_tick += period;
            // Until the next tick: publish delayed frames when due, take commands and status.
            loop {
                if self.shutdown.load(Ordering::SeqCst) {
                    return Ok(ServeOutcome::Interrupted);
                }
                while pending.front().is_some_and(|(due, _)| *due <= Instant::now()) {
                    if let Some((_, f)) = pending.pop_front() {
                        link.put(f)?;
                    }
                }
                loop {
                    match self.commands.try_recv() {
                        Ok(Inbound::Command(at, tw)) => {
                            let t = at.saturating_duration_since(self.started).as_secs_f64();
                            let rec = tally.command(t, &tw);
                            current = (rec.linear_mps, rec.angular_radps);
                            last_command_at = Some(at);
                        }
                        Ok(Inbound::Malformed) => tally.malformed_commands += 1,
                        Err(_) => break,
                    }
                }
                if let Verdict::End(o) = self.statuses(robot, tally) {
                    return Ok(o);
                }
                let now = Instant::now();
                if now >= next_tick {
                    break;
                }
                std::thread::sleep((next_tick - now).min(POLL));
            }
            match last_command_at {
                None if Instant::now() > connect_deadline => {
                    return Err(SimError::Invalid(format!(
                        "no command on '{}' within {} s: is the runtime running and connected?",
                        self.cfg.keys.cmd_vel, self.cfg.robot.connect_timeout_s
                    )));
                }
                Some(at) if at.elapsed().as_secs_f64() > self.cfg.robot.runtime_gone_s => {
                    return Ok(ServeOutcome::RuntimeGone);
                }
                _ => {}
            }
            // The base's own watchdog.
            let stale = last_command_at.is_none_or(|at| at.elapsed().as_secs_f64() > self.cfg.robot.drive_timeout_s);
            let (v, w) = if stale {
                counts.drive_timeouts += 1;
                (0.0, 0.0)
            } else {
                current
            };
            counts.periods += 1;
            if robot.step(v, w, self.cfg.period_s) {
                return Ok(ServeOutcome::Collision);
            }
            if counts.periods.is_multiple_of(STATUS_EVERY_PERIODS) {
                self.print_status(robot, counts, tally);
            }
        }
    }

    fn print_status(&self, robot: &Robot, counts: &Counts, tally: &Tally) {
        let p = robot.true_in_start();
        eprintln!(
            "serve: t={:6.1}s true pose ({:.2}, {:.2}) goal {:.2} m, {} commands, loc error {}, runtime stop {}",
            counts.periods as f64 * self.cfg.period_s,
            p.translation.x,
            p.translation.y,
            robot.goal_distance(),
            tally.commands.len(),
            tally.last_loc_error.map_or("-".into(), |e| format!("{e:.3} m")),
            tally.runtime_stop.as_deref().unwrap_or("-"),
        );
    }
}

/// How often the loops look at their channels.
const POLL: Duration = Duration::from_millis(2);
/// Lock-step: how often the first frame is offered again until the runtime answers.
const RESEND_FIRST_FRAME: Duration = Duration::from_millis(500);
/// Periods between `serve`'s status lines (10 s at 0.1 s periods).
const STATUS_EVERY_PERIODS: u64 = 100;

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(t_s: f64, v: f64) -> CommandRecord {
        CommandRecord { t_s, linear_mps: v, angular_radps: 0.0 }
    }

    #[test]
    fn fault_response_reads_the_command_timeline() {
        let cfg: ServeConfig = toml::from_str(
            r#"
            world = "env2"
            width = 320
            height = 240
            period_s = 0.1
            pacing = "realtime"
            max_duration_s = 10.0
            [zenoh]
            mode = "peer"
            [faults]
            stall_at_s = 1.0
            stall_s = 1.0
            "#,
        )
        .unwrap();
        cfg.validate("t").unwrap();
        let cmds: Vec<_> =
            (0..30).map(|k| rec(k as f64 * 0.1, if (12..21).contains(&k) { 0.0 } else { 0.05 })).collect();
        let r = fault_responses(&cfg, &cmds);
        assert_eq!(r.len(), 1);
        assert!((r[0].first_zero_after_s.unwrap() - 0.2).abs() < 1e-9);
        assert_eq!(r[0].moving_commands_after_stop, 0);
        assert!(r[0].moving_again_after_s.unwrap().abs() < 1e-9 + 0.1);
    }

    #[test]
    fn twists_and_stamped_twists_decode_garbage_does_not() {
        let t = wire::twist(0.05, -0.02);
        assert_eq!(decode_twist(&wire::to_cdr(&t).unwrap()), Some(t));
        let s = TwistStamped { twist: t, ..Default::default() };
        assert_eq!(decode_twist(&wire::to_cdr(&s).unwrap()), Some(t));
        assert_eq!(decode_twist(&[0u8; 7]), None);
        assert_eq!(decode_twist(&wire::to_cdr(&wire::twist(f64::NAN, 0.0)).unwrap()), None);
    }

    /// The digest covers the commands that move the robot: closing zeros do not change it, a
    /// different command does.
    #[test]
    fn the_command_digest_ignores_the_closing_zeros_only() {
        let log = [rec(0.1, 0.05), rec(0.2, 0.0), rec(0.3, 0.04)];
        let closed = [log[0], log[1], log[2], rec(0.4, 0.0), rec(0.5, 0.0)];
        assert_eq!(command_digest(&log), command_digest(&closed));
        let other = [log[0], log[1], rec(0.3, 0.03)];
        assert_ne!(command_digest(&log), command_digest(&other));
        let without_the_inner_zero = [log[0], log[2]];
        assert_ne!(command_digest(&log), command_digest(&without_the_inner_zero), "only trailing zeros are left out");
    }
}

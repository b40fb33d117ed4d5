//! `slamnav-runtime --config FILE`: builds camera, drive, pipeline, actor and governor from
//! the config and runs the control loop until the goal, a fault, a timeout or a signal.

use anyhow::{Context, Result};
use nalgebra::Isometry3;
use slamnav_runtime::config::{Pacing, RuntimeConfig};
use slamnav_runtime::control::decision::DecisionStep;
use slamnav_runtime::control::governor::{Governor, StopReason};
use slamnav_runtime::control::mission::{Mission, MissionRules};
use slamnav_runtime::control::runner::{RunOptions, RunSummary, Runner, Status};
use slamnav_runtime::encode::ObservationSpec;
use slamnav_runtime::io::DriveCommand;
use slamnav_runtime::io::source::crop::{CroppedCamera, FovCrop, hfov_deg};
use slamnav_runtime::io::{CameraSource, DriveSink, Edges, GoalInbox, GroundTruth, Net, Tee};
use slamnav_runtime::pipeline::Pipeline;
use slamnav_runtime::policy::{self, FrozenActor, PolicyBody};
use slamnav_slam::PinholeCamera;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// One line on stderr for the operator. A closed stderr (the terminal or the log reader gone)
/// loses the line and nothing else: `eprintln!` would panic mid-run, before the final zero.
fn note(line: std::fmt::Arguments) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
}

fn print_status(s: &Status) {
    let b = &s.beat;
    let pose = b.pose.map_or("-".into(), |p| format!("({:.2}, {:.2}, {:.0}°)", p[0], p[1], p[2].to_degrees()));
    let goal = s.goal_distance_m.map_or("-".into(), |d| format!("{d:.2} m"));
    note(format_args!(
        "t={:6.1}s slam={:<15} pts={:4} pose={pose} goal={goal} cmd=({:.3} m/s, {:+.3} rad/s){} slam {:.1} ms",
        s.time_s,
        b.tracking.name(),
        b.tracked_points,
        b.command.linear_mps,
        b.command.angular_radps,
        b.stop.map_or(String::new(), |r| format!(" STOP {}", r.as_str())),
        b.slam_ms
    ));
}

/// Loop and policy periods that differ by less than this are the same period (config rounding).
const PERIOD_TOLERANCE_S: f64 = 1e-9;

fn load_policy(cfg: &RuntimeConfig, path: &Path) -> Result<(PolicyBody, FrozenActor)> {
    let body = policy::read_policy(&cfg.policy.file).with_context(|| format!("policy.file in {}", path.display()))?;
    let name = cfg.policy.file.display().to_string();
    let actor = FrozenActor::new(&body, &name)?;
    // The policy's actions are speeds held for its decision period (`action_repeat` control
    // periods, counted by the runner): a loop at another period would hold each action for
    // another time, and the same action would move the robot another distance.
    let a = &body.action;
    if (a.control_period_s - cfg.control.period_s).abs() > PERIOD_TOLERANCE_S {
        anyhow::bail!(
            "{name} decides every {:.3} s ({} control period(s) of {} s), but loop.period_s in {} is {} s: \
             this loop would hold each action for {:.3} s; run the loop at the policy's period",
            a.decision_period_s(),
            a.action_repeat,
            a.control_period_s,
            path.display(),
            cfg.control.period_s,
            cfg.control.period_s * f64::from(a.action_repeat)
        );
    }
    // The robot's own ramp may be gentler than the one the policy was trained with: it then
    // answers the policy's turns later than training taught it to expect. Allowed (the limits
    // are the robot's to set), said once.
    let l = &cfg.limits;
    for (what, robot, trained) in [
        ("max_linear_accel_mps2", l.max_linear_accel_mps2, a.max_linear_accel_mps2),
        ("max_angular_accel_radps2", l.max_angular_accel_radps2, a.max_angular_accel_radps2),
    ] {
        if robot < trained && trained.is_finite() {
            tracing::warn!(
                key = %format!("limits.{what}"),
                robot,
                trained,
                "the robot ramps more gently than the policy was trained to expect"
            );
        }
    }
    Ok((body, actor))
}

/// What `--state-file` holds: whether a run is under way, so that a restart can tell it follows
/// one that did not end cleanly.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct RunState {
    running: bool,
    pid: u32,
    started_unix_s: f64,
    #[serde(default)]
    outcome: Option<String>,
    /// The configured goals stay undriven: a run followed one that did not end cleanly and no
    /// goal has come from the topic since. Kept over clean ends until a goal arrives or the
    /// operator removes the file, however many starts that takes.
    #[serde(default)]
    waiting_for_topic_goal: bool,
}

fn write_state(path: &Path, state: &RunState) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, serde_json::to_string_pretty(state)?).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}

/// Why the configured goals must not be driven, if they must not: the run before this one did
/// not end cleanly (its state still says running, or the file cannot be read: then the safe
/// answer is that it did not), or it was itself such a restart and no goal came from the topic.
fn configured_goals_blocked(path: &Path) -> Option<String> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return None,
        Err(e) => return Some(format!("{} cannot be read ({e})", path.display())),
    };
    match serde_json::from_str::<RunState>(&text) {
        Ok(s) if s.running => {
            Some(format!("the run of pid {} started at Unix time {:.0} did not end cleanly", s.pid, s.started_unix_s))
        }
        Ok(s) if s.waiting_for_topic_goal => Some(format!(
            "the run of pid {} was a restart after an unclean exit and no goal came from the topic",
            s.pid
        )),
        Ok(_) => None,
        Err(e) => Some(format!("{} is not a run state ({e})", path.display())),
    }
}

/// Every signal that ends the run ends it the same way, through the loop's final zero: an SSH
/// session closing (SIGHUP) or a Ctrl-\\ (SIGQUIT) stops the robot as SIGINT and SIGTERM do.
const STOP_SIGNALS: [i32; 4] = [
    signal_hook::consts::SIGINT,
    signal_hook::consts::SIGTERM,
    signal_hook::consts::SIGHUP,
    signal_hook::consts::SIGQUIT,
];

pub fn run(path: &Path, check_only: bool, summary_json: Option<&Path>, state_file: Option<&Path>) -> Result<()> {
    let cfg = RuntimeConfig::load(path)?;
    let (body, mut actor) = load_policy(&cfg, path)?;
    tracing::info!(
        config = %path.display(),
        policy = %cfg.policy.file.display(),
        method = %body.provenance.method,
        steps = body.provenance.training_steps,
        "config and policy loaded"
    );
    if check_only {
        preflight(&cfg, &body)?;
        println!("{}", toml::to_string_pretty(&cfg)?);
        println!(
            "# policy: {} ({} steps), observation spec {:016x}, {} layers",
            body.provenance.method,
            body.provenance.training_steps,
            body.observation_hash,
            body.layers.len()
        );
        return Ok(());
    }
    let shutdown = Arc::new(AtomicBool::new(false));
    for signal in STOP_SIGNALS {
        signal_hook::flag::register(signal, Arc::clone(&shutdown)).context("installing the signal handler")?;
    }
    let (mut goals, goal_tolerance_m, max_goal_distance_m) = cfg.goals();
    let mut restarted = false;
    let started_unix_s = slamnav_runtime::io::unix_now_s();
    if let Some(state) = state_file {
        if let Some(why) = configured_goals_blocked(state) {
            // The config's goals are in the start-pose frame of the run that began them: from
            // wherever the robot stands now they would be other places.
            tracing::warn!(
                %why,
                goals = goals.len(),
                "restarted: the configured goals are not driven (anchored at the earlier run's start); \
                 waiting for a goal on ros2.goal_topic (remove the state file to drive them again)"
            );
            goals.clear();
            restarted = true;
        }
        write_state(
            state,
            &RunState {
                running: true,
                pid: std::process::id(),
                started_unix_s,
                outcome: None,
                waiting_for_topic_goal: restarted,
            },
        )?;
    }
    let ros2 = cfg.ros2.as_ref();
    let rules = MissionRules {
        map_frame: ros2.map_or_else(|| "map".to_string(), |r| r.map_frame.clone()),
        max_goal_distance_m,
    };
    // After a restart the mission waits even without a goal topic: holding still, commanding
    // zero, until the run's time is up or it is stopped.
    let listening = ros2.is_some_and(|r| r.goal_topic.is_some()) || restarted;
    let opts = RunOptions {
        period_s: cfg.control.period_s,
        realtime: cfg.control.pacing == Pacing::Realtime,
        max_duration_s: cfg.control.max_duration_s,
        lost_timeout_s: cfg.control.lost_timeout_s,
        goal_tolerance_m,
        status_every_s: cfg.telemetry.status_every_s,
        end_on_collision: cfg.control.end_on_collision,
        frame_wait_s: cfg.control.frame_wait_s,
        exit_without_frames_s: cfg.control.exit_without_frames_s,
    };
    let mut net = Net::new(cfg.zenoh.clone());
    let (goal_inbox, telemetry) = ros2_node(&mut net, &cfg)?;
    let mut run = Run {
        body: &body,
        actor: &mut actor,
        governor: Governor::new(cfg.limits),
        opts,
        shutdown: &shutdown,
        mission: Mission::new(goals, listening, rules),
        goals: goal_inbox,
        telemetry,
    };
    let mut edges = Edges {
        net: &mut net,
        graph: cfg.ros2.as_ref().map(|r| r.graph()),
        drive_graph: cfg.drive_graph(),
        status_key: cfg.telemetry.status_key.clone(),
        period_s: cfg.control.period_s,
        realtime: cfg.control.pacing == Pacing::Realtime,
        shutdown: &shutdown,
    };
    // The drive first, so that a camera that waits before the run (for its calibration)
    // commands zero on it meanwhile; a camera that is a whole robot brings its own.
    let (camera_kind, drive_kind) = (cfg.camera.kind(), cfg.drive.kind());
    let mut sink = if drive_kind.comes_with_the_camera() { None } else { Some(drive_kind.open(&mut edges)?) };
    let opened = match camera_kind.open(&mut edges, sink.as_mut().map(|d| d.as_mut() as &mut dyn DriveSink)) {
        Ok(opened) => opened,
        Err(e) => {
            // The drive is open and the run will not start: it is told to stop before the error.
            if let Some(d) = sink.as_mut()
                && let Err(zero) = d.send(DriveCommand::ZERO, Some(StopReason::Shutdown))
            {
                note(format_args!("the zero command after the camera failed to open was not sent: {zero}"));
            }
            return Err(e.into());
        }
    };
    let goal = match (&opened.truth, run.mission.current()) {
        (Some(truth), Some(g)) => {
            let g = truth.world_from_start() * g;
            format!(", goal ({:.2}, {:.2}) in the world", g.x, g.y)
        }
        (Some(_), None) => ", goal none yet".to_string(),
        (None, _) => String::new(),
    };
    note(format_args!("{}{goal}", opened.description));
    let mut camera = opened.source;
    // Validation pairs them: a drive from the camera exactly when the camera is a robot.
    let mut drive = opened.drive.or(sink).context("drive.sink: nothing to drive")?;
    let summary =
        run.drive(opened.model, opened.robot_from_camera, camera.as_mut(), drive.as_mut(), opened.truth.as_deref())?;
    // Clean only once every output is written: a failed report leaves the state unclean, so a
    // restart does not drive the configured goals on the strength of it.
    report(&summary, summary_json)?;
    if let Some(state) = state_file {
        let ended = RunState {
            running: false,
            pid: std::process::id(),
            started_unix_s,
            outcome: Some(summary.outcome.name().to_string()),
            waiting_for_topic_goal: restarted && run.mission.accepted == 0,
        };
        write_state(state, &ended)?;
    }
    Ok(())
}

/// What `[ros2]` adds besides the camera: the goal topic, and the pose and status publishers.
type Ros2Node = (Option<Box<dyn GoalInbox>>, Option<Box<dyn DriveSink>>);

#[cfg(feature = "zenoh")]
fn ros2_node(net: &mut Net, cfg: &RuntimeConfig) -> Result<Ros2Node> {
    use slamnav_runtime::io::ros2::PoseFrames;
    use slamnav_runtime::io::zenoh_ros2::{Ros2Goals, Ros2Outputs, Ros2Telemetry};
    let Some(r) = &cfg.ros2 else { return Ok((None, None)) };
    let graph = r.graph();
    let session = net.session()?;
    let goals = match &r.goal_topic {
        Some(t) => Some(Box::new(Ros2Goals::new(session, &graph, t)?) as Box<dyn GoalInbox>),
        None => None,
    };
    let outputs = Ros2Outputs {
        odom: r.odom_topic.clone(),
        pose: r.pose_topic.clone(),
        status: r.status_topic.clone(),
        tf: r.tf,
        base_odom: r.base_odom_topic.clone(),
    };
    let frames = PoseFrames { map: r.map_frame.clone(), base: r.base_frame.clone(), odom: r.odom_frame.clone() };
    let telemetry = Box::new(Ros2Telemetry::new(session, &graph, frames, &outputs)?) as Box<dyn DriveSink>;
    Ok((goals, Some(telemetry)))
}

#[cfg(not(feature = "zenoh"))]
fn ros2_node(_: &mut Net, cfg: &RuntimeConfig) -> Result<Ros2Node> {
    match cfg.ros2 {
        Some(_) => Err(not_built("[ros2]", "zenoh")),
        None => Ok((None, None)),
    }
}

/// The error for a config that needs a crate feature this binary was built without: the edges'
/// own `IoError::NotBuilt`, so the run and `--check-config` word it alike.
fn not_built(what: &str, feature: &'static str) -> anyhow::Error {
    slamnav_runtime::io::IoError::NotBuilt { what: what.into(), feature }.into()
}

/// The crop a camera wider than the policy's field of view needs (None for one that is not),
/// or why it cannot be cropped.
fn camera_crop(body: &PolicyBody, camera_model: &PinholeCamera) -> Result<Option<FovCrop>> {
    let policy_hfov = body.observation.camera_hfov_deg;
    let size = body.training_image.map(|s| (s.width, s.height));
    FovCrop::for_policy(camera_model, policy_hfov, size).with_context(|| {
        format!(
            "the camera ({:.1}° across, {}×{}) is wider than the policy's {policy_hfov:.1}° but cannot be cropped to it",
            hfov_deg(camera_model),
            camera_model.width,
            camera_model.height
        )
    })
}

/// The camera SLAM and the encoder see (a wider camera's crop) and its encoder layout.
fn fitted_spec(body: &PolicyBody, camera_model: &PinholeCamera) -> Result<(Option<FovCrop>, ObservationSpec)> {
    let crop = camera_crop(body, camera_model)?;
    let seen = crop.as_ref().map_or(*camera_model, |c| *c.output());
    Ok((crop, runtime_spec(body, &seen)?))
}

/// The encoder layout this runtime uses for `body` on `camera_model`, or the reason the policy
/// cannot run on this camera.
fn runtime_spec(body: &PolicyBody, camera_model: &PinholeCamera) -> Result<ObservationSpec> {
    let this_camera = ObservationSpec { camera_hfov_deg: hfov_deg(camera_model), ..body.observation };
    let spec = if this_camera.t_sectors() == body.observation.t_sectors() { body.observation } else { this_camera };
    policy::check_spec(body, &spec, "policy.file")?;
    Ok(spec)
}

/// The checks the run makes before it can move the robot, without opening a camera, a socket or
/// a CAN interface: what `--check-config` runs, so that a config it passes is not refused by the
/// run for a reason it could have known (a world that does not load, a TUM folder that does not
/// open, a sink whose crate feature is not built, a policy trained for another field of view).
fn preflight(cfg: &RuntimeConfig, body: &PolicyBody) -> Result<()> {
    if let Some(e) = cfg.drive.kind().not_built() {
        return Err(e.into());
    }
    if cfg.ros2.is_some() && !cfg!(feature = "zenoh") {
        return Err(not_built("[ros2]", "zenoh"));
    }
    let camera_model = cfg.camera.kind().model_before_opening()?;
    check_zenoh(cfg)?;
    // A camera whose intrinsics arrive with its data (a ROS 2 CameraInfo) has its field of view
    // checked against the policy then, before the robot may move.
    if let Some(model) = camera_model {
        fitted_spec(body, &model)?;
    }
    Ok(())
}

/// The zenoh session as the run builds it (the config file parsed, every endpoint read, the
/// access-control rules built), without opening a socket.
#[cfg(feature = "zenoh")]
fn check_zenoh(cfg: &RuntimeConfig) -> Result<()> {
    if let Some(z) = &cfg.zenoh {
        slamnav_runtime::io::zenoh::check_session(z)?;
    }
    Ok(())
}

#[cfg(not(feature = "zenoh"))]
fn check_zenoh(_cfg: &RuntimeConfig) -> Result<()> {
    Ok(())
}

/// One run: the policy, the governor, the goals and the telemetry, on whichever camera and drive
/// the config names.
struct Run<'a> {
    body: &'a PolicyBody,
    actor: &'a mut FrozenActor,
    governor: Governor,
    opts: RunOptions,
    shutdown: &'a AtomicBool,
    mission: Mission,
    goals: Option<Box<dyn GoalInbox>>,
    /// Pose and status publishers beside the drive (`[ros2]`).
    telemetry: Option<Box<dyn DriveSink>>,
}

impl Run<'_> {
    fn drive(
        &mut self,
        camera_model: PinholeCamera,
        robot_from_camera: Isometry3<f64>,
        camera: &mut dyn CameraSource,
        drive: &mut dyn DriveSink,
        truth: Option<&dyn GroundTruth>,
    ) -> Result<RunSummary> {
        // This runtime's encoder: the policy's layout on this camera. A wider camera is cropped
        // to the policy's field of view (and scaled to its training image size); a narrower one
        // selects other T regions, so such a policy is refused, naming camera_hfov_deg. The
        // field of view only matters through the T regions it selects, so a calibrated camera
        // slightly narrower than the training camera is accepted when it selects the same.
        let (crop, runtime_spec) = match fitted_spec(self.body, &camera_model) {
            Ok(fitted) => fitted,
            Err(e) => {
                let _ = drive.send(DriveCommand::ZERO, Some(StopReason::Shutdown));
                return Err(e);
            }
        };
        let mut cropped;
        let (camera_model, camera): (PinholeCamera, &mut dyn CameraSource) = match crop {
            Some(crop) => {
                let seen = *crop.output();
                note(format_args!(
                    "camera cropped to the policy's view: {:.1}° {}×{} → {:.1}° {}×{}{}",
                    hfov_deg(&camera_model),
                    camera_model.width,
                    camera_model.height,
                    hfov_deg(&seen),
                    seen.width,
                    seen.height,
                    if crop.rows_short() {
                        " (the camera's vertical field of view is narrower than the policy image's: fewer rows)"
                    } else {
                        ""
                    }
                ));
                cropped = CroppedCamera::new(camera, crop);
                (seen, &mut cropped)
            }
            None => (camera_model, camera),
        };
        let mut pipeline = Pipeline::new(camera_model, runtime_spec, robot_from_camera)?;
        let first = self.mission.current().unwrap_or_default();
        pipeline.reset(Isometry3::identity(), nalgebra::Point3::new(first.x, first.y, 0.0));
        let mut tee;
        let drive: &mut dyn DriveSink = match self.telemetry.as_mut() {
            Some(telemetry) => {
                tee = Tee { drive, telemetry: telemetry.as_mut() };
                &mut tee
            }
            None => drive,
        };
        let mut runner = Runner {
            pipeline: &mut pipeline,
            actor: self.actor,
            decision: DecisionStep::on_robot(self.body.action, &self.governor.config().speed_limits()),
            governor: self.governor.clone(),
            camera,
            drive,
            truth,
            mission: &mut self.mission,
            goals: self.goals.as_mut().map(|g| g.as_mut() as &mut dyn GoalInbox),
            on_decision: None,
        };
        Ok(runner.run(&self.opts, self.shutdown, print_status)?)
    }
}

fn report(s: &RunSummary, summary_json: Option<&Path>) -> Result<()> {
    use std::io::Write;
    // The summary file first: a closed stdout is an error to report, not a reason to lose it.
    if let Some(p) = summary_json {
        std::fs::write(p, serde_json::to_string_pretty(s)?).with_context(|| format!("writing {}", p.display()))?;
    }
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "{} after {:.1} s ({} periods, {:.1} s wall): path {:.2} m, {} deadline misses, goal distance {} (SLAM){}",
        s.outcome.name(),
        s.duration_s,
        s.periods,
        s.wall_s,
        s.path_length_m,
        s.deadline_misses,
        s.final_goal_distance_m.map_or("-".into(), |d| format!("{d:.2} m")),
        match (s.final_goal_distance_true_m, s.final_loc_error_m) {
            (Some(t), Some(e)) => format!(", {t:.2} m (true), localisation error {e:.3} m"),
            (Some(t), None) => format!(", {t:.2} m (true)"),
            _ => String::new(),
        }
    )
    .context("writing the run's summary to stdout")?;
    writeln!(
        out,
        "frame→command {:.2} ms median, {:.2} ms p99; SLAM {:.2} ms median; map refinement after the command {:.2} ms median, {:.2} ms p99 per keyframe; loop overhead {:.0} µs median, {:.0} µs in decision periods (encode {:.0} µs, actor {:.0} µs); RSS {} → {} MB; map ≤ {} points",
        s.frame_to_command.median_ms,
        s.frame_to_command.p99_ms,
        s.slam.median_ms,
        s.map_refinement.median_ms,
        s.map_refinement.p99_ms,
        s.loop_overhead.median_ms * 1e3,
        s.decision_overhead.median_ms * 1e3,
        s.encode.median_ms * 1e3,
        s.actor.median_ms * 1e3,
        s.first_rss_mb.map_or("-".into(), |m| format!("{m:.0}")),
        s.max_rss_mb.map_or("-".into(), |m| format!("{m:.0}")),
        s.max_map_points
    )
    .context("writing the run's summary to stdout")?;
    Ok(())
}

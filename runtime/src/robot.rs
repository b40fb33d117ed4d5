//! `slamnav-runtime --config FILE`: builds camera, drive, pipeline, actor and governor from
//! the config and runs the control loop until the goal, a fault, a timeout or a signal.

use anyhow::{Context, Result, bail};
use nalgebra::Isometry3;
use slamnav_runtime::config::{CameraSourceConfig, DriveSinkConfig, Pacing, RuntimeConfig, StampClock};
use slamnav_runtime::control::decision::DecisionStep;
use slamnav_runtime::control::governor::{Governor, StopReason};
use slamnav_runtime::control::mission::{Mission, MissionRules};
use slamnav_runtime::control::runner::{RunOptions, RunSummary, Runner, Status};
use slamnav_runtime::encode::ObservationSpec;
use slamnav_runtime::io::DriveCommand;
use slamnav_runtime::io::source::crop::{CroppedCamera, FovCrop, hfov_deg};
use slamnav_runtime::io::{CameraSource, DriveSink, GoalInbox, GroundTruth, Tee};
use slamnav_runtime::pipeline::Pipeline;
use slamnav_runtime::policy::{self, FrozenActor, PolicyBody};
use slamnav_slam::PinholeCamera;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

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
    let mut net = Net::default();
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
    let summary = match &cfg.camera {
        CameraSourceConfig::Sim { world, start, width, height, hfov_deg, noise_seed } => {
            run_sim(&mut run, world, *start, (*width, *height, *hfov_deg), *noise_seed)?
        }
        CameraSourceConfig::Tum { dataset, mount } => {
            let mut camera = slamnav_runtime::io::source::tum::TumSource::open(dataset)?;
            let pinhole = camera.camera();
            let mut drive = make_drive(&mut net, &cfg)?;
            run.drive(pinhole, mount.robot_from_camera(), &mut camera, drive.as_mut(), None)?
        }
        CameraSourceConfig::Zenoh { key, intrinsics, mount, clock } => {
            let k = intrinsics;
            let pinhole = k.pinhole();
            let mut camera = zenoh_camera(&mut net, &cfg, key, k, *clock)?;
            let mut drive = make_drive(&mut net, &cfg)?;
            run.drive(pinhole, mount.robot_from_camera(), camera.as_mut(), drive.as_mut(), None)?
        }
        CameraSourceConfig::Ros2 { mount, info_timeout_s, .. } => {
            let mut drive = make_drive(&mut net, &cfg)?;
            let (mut camera, pinhole) = ros2_camera(&mut net, &cfg, *info_timeout_s, drive.as_mut(), &shutdown)?;
            tracing::info!(
                width = pinhole.width,
                height = pinhole.height,
                fx = pinhole.fx,
                hfov_deg = hfov_deg(&pinhole),
                "camera calibration received"
            );
            run.drive(pinhole, mount.robot_from_camera(), camera.as_mut(), drive.as_mut(), None)?
        }
    };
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

/// The one zenoh session of the process, opened on first use and shared by camera, drive and
/// status (a session dropped early would take its subscribers with it).
#[derive(Default)]
struct Net {
    #[cfg(feature = "zenoh")]
    session: Option<zenoh::Session>,
}

#[cfg(feature = "zenoh")]
impl Net {
    fn session(&mut self, cfg: &RuntimeConfig) -> Result<&zenoh::Session> {
        if self.session.is_none() {
            let z = cfg.zenoh.as_ref().context("a zenoh camera or drive needs a [zenoh] section")?;
            self.session = Some(slamnav_runtime::io::zenoh::open_session(z)?);
        }
        self.session.as_ref().context("zenoh session")
    }
}

#[cfg(feature = "zenoh")]
fn zenoh_camera(
    net: &mut Net,
    cfg: &RuntimeConfig,
    key: &str,
    k: &slamnav_runtime::config::Intrinsics,
    clock: StampClock,
) -> Result<Box<dyn CameraSource>> {
    let session = net.session(cfg)?;
    let mut camera =
        slamnav_runtime::io::source::zenoh::ZenohCamera::new(session, key, k.width, k.height, k.depth_units_per_m)?;
    camera.set_stamp_clock(clock);
    Ok(Box::new(camera))
}

#[cfg(not(feature = "zenoh"))]
fn zenoh_camera(
    _: &mut Net,
    _: &RuntimeConfig,
    _: &str,
    _: &slamnav_runtime::config::Intrinsics,
    _: StampClock,
) -> Result<Box<dyn CameraSource>> {
    Err(not_built("camera.source = \"zenoh\"", "zenoh"))
}

/// The ROS 2 camera, once its calibration has arrived (commanding zero while it waits).
#[cfg(feature = "zenoh")]
fn ros2_camera(
    net: &mut Net,
    cfg: &RuntimeConfig,
    info_timeout_s: f64,
    drive: &mut dyn DriveSink,
    shutdown: &AtomicBool,
) -> Result<(Box<dyn CameraSource>, PinholeCamera)> {
    use slamnav_runtime::io::zenoh_ros2::{Ros2Camera, Ros2CameraTopics};
    let CameraSourceConfig::Ros2 { color_topic, depth_topic, info_topic, pair_tolerance_s, baseline_m, clock, .. } =
        &cfg.camera
    else {
        bail!("camera.source is not \"ros2\"")
    };
    let topics = Ros2CameraTopics {
        colour: color_topic.clone(),
        depth: depth_topic.clone(),
        info: info_topic.clone(),
        pair_tolerance_s: *pair_tolerance_s,
        baseline_m: *baseline_m,
        clock: *clock,
    };
    let graph = graph_of(cfg)?;
    let mut camera = Ros2Camera::new(net.session(cfg)?, &graph, topics)?;
    let tick = std::time::Duration::from_secs_f64(cfg.control.period_s);
    // In real time a zero goes out every period while waiting. In lock-step a command advances
    // the simulated robot by a period, so none is sent before the loop starts: the robot does
    // not move without one, and the run stays the same as with any other camera source.
    let realtime = cfg.control.pacing == Pacing::Realtime;
    let pinhole = camera
        .wait_calibration(std::time::Duration::from_secs_f64(info_timeout_s), tick, || {
            // A signal ends the wait at once, with a zero, in either pacing.
            if shutdown.load(Ordering::SeqCst) {
                drive.send(DriveCommand::ZERO, Some(StopReason::Shutdown))?;
                return Err(slamnav_runtime::io::IoError::Unavailable {
                    what: "camera info".into(),
                    reason: "stopped by a signal while waiting for it".into(),
                });
            }
            if realtime { drive.send(DriveCommand::ZERO, Some(StopReason::NotInitialised)) } else { Ok(()) }
        })
        .with_context(|| format!("camera.info_topic = \"{info_topic}\""))?;
    Ok((Box::new(camera), pinhole))
}

#[cfg(not(feature = "zenoh"))]
fn ros2_camera(
    _: &mut Net,
    _: &RuntimeConfig,
    _: f64,
    _: &mut dyn DriveSink,
    _: &AtomicBool,
) -> Result<(Box<dyn CameraSource>, PinholeCamera)> {
    Err(not_built("camera.source = \"ros2\"", "zenoh"))
}

#[cfg(feature = "zenoh")]
fn graph_of(cfg: &RuntimeConfig) -> Result<slamnav_runtime::io::zenoh_ros2::Graph> {
    let r = cfg.ros2.as_ref().context("camera.source = \"ros2\" needs a [ros2] section")?;
    Ok(r.graph())
}

/// What `[ros2]` adds besides the camera: the goal topic, and the pose and status publishers.
type Ros2Node = (Option<Box<dyn GoalInbox>>, Option<Box<dyn DriveSink>>);

#[cfg(feature = "zenoh")]
fn ros2_node(net: &mut Net, cfg: &RuntimeConfig) -> Result<Ros2Node> {
    use slamnav_runtime::io::ros2::PoseFrames;
    use slamnav_runtime::io::zenoh_ros2::{Ros2Goals, Ros2Outputs, Ros2Telemetry};
    let Some(r) = &cfg.ros2 else { return Ok((None, None)) };
    let graph = graph_of(cfg)?;
    let session = net.session(cfg)?;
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

fn make_drive(#[allow(unused_variables)] net: &mut Net, cfg: &RuntimeConfig) -> Result<Box<dyn DriveSink>> {
    match &cfg.drive {
        DriveSinkConfig::Log => Ok(Box::new(slamnav_runtime::io::sink::log::LogSink::new(std::io::stdout()))),
        DriveSinkConfig::Sim => bail!("drive.sink = \"sim\" needs camera.source = \"sim\""),
        #[cfg(feature = "zenoh")]
        DriveSinkConfig::Zenoh { key, stamped, .. } => {
            use slamnav_runtime::io::sink::zenoh::ZenohDrive;
            let status_key = cfg.telemetry.status_key.as_deref();
            let graph = cfg.drive_graph().unwrap_or_default();
            Ok(Box::new(ZenohDrive::new(net.session(cfg)?, &graph, key, *stamped, status_key)?))
        }
        #[cfg(not(feature = "zenoh"))]
        DriveSinkConfig::Zenoh { .. } => Err(not_built("drive.sink = \"zenoh\"", "zenoh")),
        #[cfg(feature = "can")]
        DriveSinkConfig::Can { interface } => Ok(Box::new(slamnav_runtime::io::sink::can::CanSink::open(interface)?)),
        #[cfg(not(feature = "can"))]
        DriveSinkConfig::Can { interface } => {
            Err(not_built(&format!("drive.sink = \"can\" (interface {interface})"), "can"))
        }
    }
}

/// What a runtime without the embedded simulator says of a config that needs it.
#[cfg(not(feature = "sim"))]
const SIM_NOT_BUILT: &str = "camera.source = \"sim\" needs a runtime built with the `sim` feature (on by default)";

/// The error for a config that needs a crate feature this binary was built without (one
/// wording for the run and for `--check-config`).
fn not_built(what: &str, feature: &str) -> anyhow::Error {
    anyhow::anyhow!("{what} needs a runtime built with the `{feature}` feature")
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
    match &cfg.drive {
        DriveSinkConfig::Zenoh { .. } if !cfg!(feature = "zenoh") => {
            return Err(not_built("drive.sink = \"zenoh\"", "zenoh"));
        }
        DriveSinkConfig::Can { interface } if !cfg!(feature = "can") => {
            return Err(not_built(&format!("drive.sink = \"can\" (interface {interface})"), "can"));
        }
        _ => {}
    }
    let camera_model = match &cfg.camera {
        CameraSourceConfig::Sim { world, width, height, hfov_deg, .. } => {
            sim_camera_model(world, *width, *height, *hfov_deg)?
        }
        CameraSourceConfig::Tum { dataset, .. } => slamnav_runtime::io::source::tum::TumSource::open(dataset)?.camera(),
        CameraSourceConfig::Zenoh { intrinsics, .. } => {
            if !cfg!(feature = "zenoh") {
                return Err(not_built("camera.source = \"zenoh\"", "zenoh"));
            }
            intrinsics.pinhole()
        }
        CameraSourceConfig::Ros2 { .. } => {
            if !cfg!(feature = "zenoh") {
                return Err(not_built("camera.source = \"ros2\"", "zenoh"));
            }
            // The intrinsics arrive with the first CameraInfo: the field of view is checked
            // against the policy then, before the robot may move.
            return check_zenoh(cfg);
        }
    };
    if cfg.ros2.is_some() && !cfg!(feature = "zenoh") {
        return Err(not_built("[ros2]", "zenoh"));
    }
    check_zenoh(cfg)?;
    fitted_spec(body, &camera_model)?;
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

#[cfg(feature = "sim")]
fn sim_camera_model(world: &str, width: u32, height: u32, hfov_deg: f64) -> Result<PinholeCamera> {
    slamnav_world::load_world(world).with_context(|| format!("camera.world = \"{world}\""))?;
    Ok(slamnav_runtime::io::sim::pinhole_of(&slamnav_world::CameraConfig::from_hfov(width, height, hfov_deg)))
}

#[cfg(not(feature = "sim"))]
fn sim_camera_model(_world: &str, _width: u32, _height: u32, _hfov_deg: f64) -> Result<PinholeCamera> {
    bail!(SIM_NOT_BUILT)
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

#[cfg(feature = "sim")]
fn run_sim(
    run: &mut Run,
    world: &str,
    start: [f64; 3],
    (width, height, hfov_deg): (u32, u32, f64),
    noise_seed: u64,
) -> Result<RunSummary> {
    let w = slamnav_world::load_world(world)?;
    let world_from_start = nalgebra::Isometry2::new(nalgebra::Vector2::new(start[0], start[1]), start[2]);
    let goal = run.mission.current().map_or("none yet".to_string(), |g| {
        let g = world_from_start * g;
        format!("({:.2}, {:.2})", g.x, g.y)
    });
    note(format_args!(
        "embedded simulator: '{}', start ({:.2}, {:.2}, {:.2}), goal {goal} in the world, {width}×{height} at {hfov_deg:.0}°",
        w.name, start[0], start[1], start[2]
    ));
    let (mut camera, mut drive, truth, pinhole, robot_from_camera) = slamnav_runtime::io::sim::SimPlatform::new(
        w,
        slamnav_world::CameraConfig::from_hfov(width, height, hfov_deg),
        start,
        run.opts.period_s,
        noise_seed,
    );
    run.drive(pinhole, robot_from_camera, &mut camera, &mut drive, Some(&truth))
}

#[cfg(not(feature = "sim"))]
fn run_sim(_: &mut Run, _: &str, _: [f64; 3], _: (u32, u32, f64), _: u64) -> Result<RunSummary> {
    bail!(SIM_NOT_BUILT)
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
        "frame→command {:.2} ms median, {:.2} ms p99; SLAM {:.2} ms median; loop overhead {:.0} µs median, {:.0} µs in decision periods (encode {:.0} µs, actor {:.0} µs); RSS {} → {} MB; map ≤ {} points",
        s.frame_to_command.median_ms,
        s.frame_to_command.p99_ms,
        s.slam.median_ms,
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

//! `slamnav-runtime`: the on-robot navigation runtime, and its offline tools.

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};
use nalgebra::Isometry3;
use serde::Serialize;
use slamnav_runtime::dataset::tum::{DatasetCamera, TumSequence, write_trajectory};
use slamnav_slam::metrics::{AccuracyCheck, AccuracyReport, FrameVerdict, ate_rmse, ate_rmse_aligned, rpe_trans_rmse};
use slamnav_slam::timing::{SequenceTimer, SequenceTimes};
use slamnav_slam::{PinholeCamera, Tracker, TrackerConfig, TrackingState};
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "slamnav-runtime", version, about = "slamnav robot runtime and SLAM tools")]
struct Cli {
    /// Run the robot loop with this config (configs/sim.toml: the embedded simulator).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Validate the config, print it resolved, and exit.
    #[arg(long, requires = "config")]
    check_config: bool,
    /// Write the run summary (outcome, time, path, deadline misses, timings) as JSON.
    #[arg(long, requires = "config")]
    summary_json: Option<PathBuf>,
    /// Record here whether a run is under way; a run that finds the last one did not end
    /// cleanly (a crash, a kill, a fault exit, then a restart) does not drive the config's goals,
    /// which were anchored at that run's start pose, and waits for a goal on `goal_pose`.
    #[arg(long, requires = "config")]
    state_file: Option<PathBuf>,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Print sample CAN frames of deploy/can/slamnav_drive.dbc as JSON (for checking the DBC
    /// with other tools, e.g. scripts/check_can.py), or as a candump log for `canplayer`.
    CanFrames {
        /// One candump log line per frame (`(0.000000) can0 101#...`), for `canplayer -I`.
        #[arg(long)]
        candump: bool,
        /// Interface name in the candump lines.
        #[arg(long, default_value = "can0")]
        interface: String,
    },
    /// Print sample ROS 2 messages as the zenoh drive sends them (CDR) as JSON (for checking
    /// against a ROS 2 CDR implementation, e.g. scripts/check_cdr.py).
    CdrSamples,
    /// Run RGB-D ORB-SLAM tracking over a TUM RGB-D sequence folder.
    Slam {
        /// Sequence folder (rgb.txt, depth.txt, optional groundtruth.txt and camera.toml).
        #[arg(long)]
        dataset: PathBuf,
        /// Write the estimated camera trajectory in TUM format.
        #[arg(long)]
        trajectory_out: Option<PathBuf>,
        /// Depth PNG scale (value per metre); default from camera.toml, else 5000.
        #[arg(long)]
        depth_factor: Option<f64>,
        /// Camera intrinsics file when the folder has no camera.toml.
        #[arg(long)]
        camera: Option<PathBuf>,
        /// Stop after this many frames.
        #[arg(long)]
        max_frames: Option<usize>,
        /// Print one line per frame on stderr: state, inliers, keypoints, position error.
        #[arg(long)]
        verbose: bool,
        #[arg(long)]
        json: bool,
    },
}

#[derive(Serialize)]
struct SlamReport {
    frames: usize,
    /// Colour frames skipped for want of a depth image within the association tolerance.
    unpaired_frames: usize,
    tracked_frames: usize,
    lost_frames: usize,
    relocalisations: usize,
    keyframes: usize,
    map_points: usize,
    /// ATE RMSE with the map anchored at the first tracked frame's true pose (no fitting).
    ate_rmse_m: Option<f64>,
    /// ATE RMSE after a rigid Horn alignment of the whole trajectory.
    ate_rmse_aligned_m: Option<f64>,
    rpe_trans_rmse_m: Option<f64>,
    alignment: &'static str,
    /// Every Ok pose against the ground truth (None without one): worst error while Ok, the
    /// share of Ok frames more than 10 / 15 cm off, wrong relocalisations.
    accuracy: Option<AccuracyReport>,
    /// Tracking and map refinement times, each refinement run after its frame's pose is out
    /// as the robot's loop runs it.
    #[serde(flatten)]
    times: SequenceTimes,
    stage_median_ms: StageMedians,
}

#[derive(Serialize)]
struct StageMedians {
    extract: f64,
    matching: f64,
    optimise: f64,
    mapping: f64,
}

fn percentile(xs: &[f64], q: f64) -> f64 {
    slamnav_util::stats::quantile(&mut xs.to_vec(), q)
}

fn camera_for(seq: &TumSequence, camera: Option<PathBuf>) -> Result<PinholeCamera> {
    match (&seq.camera, camera) {
        (_, Some(path)) => Ok(DatasetCamera::load(&path)?.pinhole()),
        (Some(c), None) => Ok(c.pinhole()),
        (None, None) => bail!("{}: no camera.toml; pass --camera FILE with [intrinsics]", seq.dir.display()),
    }
}

fn run_slam(
    dataset: PathBuf,
    trajectory_out: Option<PathBuf>,
    depth_factor: Option<f64>,
    camera: Option<PathBuf>,
    max_frames: Option<usize>,
    verbose: bool,
) -> Result<SlamReport> {
    let seq = TumSequence::open(&dataset, depth_factor)?;
    let camera = camera_for(&seq, camera)?;
    let mut tracker = Tracker::new(camera, TrackerConfig::for_image(camera.width));
    let n = max_frames.unwrap_or(usize::MAX).min(seq.frames.len());
    let (mut tracked, mut lost, mut relocs) = (0, 0, 0);
    let mut timer = SequenceTimer::with_capacity(n);
    let mut stages: [Vec<f64>; 4] = Default::default();
    let mut trajectory: Vec<(f64, Isometry3<f64>)> = Vec::new();
    let mut pairs = Vec::new();
    let mut check = AccuracyCheck::new();
    for i in 0..n {
        let (gray, depth) = seq.load(i, camera.width, camera.height)?;
        let t_frame = seq.frames[i].timestamp;
        if tracker.state() == TrackingState::NotInitialised
            && let Some(gt) = seq.groundtruth_at(t_frame)
        {
            tracker.set_initial_pose(gt);
        }
        let r = timer.track(&mut tracker, &gray, &depth, t_frame)?;
        for (v, x) in stages.iter_mut().zip([r.times.extract_ms, r.times.match_ms, r.times.optimise_ms, r.times.map_ms])
        {
            v.push(x);
        }
        relocs += r.relocalised as usize;
        check.push(&FrameVerdict {
            estimate: r.world_from_camera.filter(|_| r.state == TrackingState::Ok),
            truth: seq.groundtruth_at(t_frame),
            lost: r.state == TrackingState::Lost,
            relocalised: r.relocalised,
        });
        if verbose {
            let err = match (r.world_from_camera, seq.groundtruth_at(t_frame)) {
                (Some(p), Some(g)) => (p.translation.vector - g.translation.vector).norm(),
                _ => f64::NAN,
            };
            eprintln!(
                "frame {i}: {:?} tracked {} keypoints {} relocalised {} keyframe {} error {err:.4} m",
                r.state, r.tracked, r.keypoints, r.relocalised, r.keyframe_inserted
            );
        }
        match (r.state, r.world_from_camera) {
            (TrackingState::Ok, Some(pose)) => {
                tracked += 1;
                trajectory.push((t_frame, pose));
                if let Some(gt) = seq.groundtruth_at(t_frame) {
                    pairs.push((pose, gt));
                }
            }
            (TrackingState::Lost, _) => lost += 1,
            _ => {}
        }
    }
    if let Some(path) = &trajectory_out {
        write_trajectory(path, &trajectory)?;
    }
    let has_gt = !pairs.is_empty();
    Ok(SlamReport {
        frames: n,
        unpaired_frames: seq.unpaired,
        tracked_frames: tracked,
        lost_frames: lost,
        relocalisations: relocs,
        keyframes: tracker.map().keyframes.len(),
        map_points: tracker.map().points().len(),
        ate_rmse_m: has_gt.then(|| ate_rmse(&pairs)),
        ate_rmse_aligned_m: if has_gt { ate_rmse_aligned(&pairs) } else { None },
        rpe_trans_rmse_m: has_gt.then(|| rpe_trans_rmse(&pairs)),
        accuracy: has_gt.then(|| check.report()),
        alignment: if has_gt {
            "map anchored at the first tracked frame's ground-truth pose"
        } else {
            "none (no ground truth)"
        },
        times: timer.summary(),
        stage_median_ms: StageMedians {
            extract: percentile(&stages[0], 0.5),
            matching: percentile(&stages[1], 0.5),
            optimise: percentile(&stages[2], 0.5),
            mapping: percentile(&stages[3], 0.5),
        },
    })
}

mod robot;

/// Logs to stderr; `SLAMNAV_LOG` takes a tracing filter (default: this runtime at info,
/// libraries at warn), e.g. `SLAMNAV_LOG=debug` or `SLAMNAV_LOG=warn,zenoh=info`. A failed write
/// (stderr's reader gone) drops the line: tracing's own report of it goes through `eprintln!`,
/// which would panic mid-run, before the final zero.
fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_env("SLAMNAV_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn,slamnav_runtime=info"));
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(filter)
        .with_target(false)
        .log_internal_errors(false)
        .try_init();
}

fn main() -> Result<()> {
    init_logging();
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Slam { dataset, trajectory_out, depth_factor, camera, max_frames, verbose, json }) => {
            let r = run_slam(dataset, trajectory_out, depth_factor, camera, max_frames, verbose)?;
            if json {
                println!("{}", serde_json::to_string(&r)?);
            } else {
                println!(
                    "{} frames: {} tracked, {} lost, {} relocalisations; {} keyframes, {} points",
                    r.frames, r.tracked_frames, r.lost_frames, r.relocalisations, r.keyframes, r.map_points
                );
                if let (Some(a), Some(p)) = (r.ate_rmse_m, r.rpe_trans_rmse_m) {
                    println!(
                        "ATE RMSE {:.4} m ({}), aligned {:.4} m, RPE {:.4} m/frame",
                        a,
                        r.alignment,
                        r.ate_rmse_aligned_m.unwrap_or(f64::NAN),
                        p
                    );
                }
                if let Some(a) = &r.accuracy {
                    println!(
                        "while Ok: median error {:.3} m, worst {:.3} m; {:.1} % of Ok frames > 10 cm off, {:.1} % > 15 cm; \
                         {} of {} relocalisations wrong (> 15 cm)",
                        a.median_ok_error_m.unwrap_or(f64::NAN),
                        a.worst_ok_error_m.unwrap_or(f64::NAN),
                        100.0 * a.ok_over_10cm,
                        100.0 * a.ok_over_15cm,
                        a.wrong_relocalisations,
                        a.relocalisations
                    );
                }
                println!(
                    "tracking {:.2} ms median, {:.2} ms p99; refinement {:.2} ms per keyframe (median), \
                     {:.2} ms p99; all work {:.2} ms a frame (mean), {:.2} ms p99",
                    r.times.median_ms,
                    r.times.p99_ms,
                    r.times.refine_median_ms,
                    r.times.refine_p99_ms,
                    r.times.work_mean_ms,
                    r.times.work_p99_ms
                );
            }
        }
        Some(Command::CdrSamples) => {
            use slamnav_runtime::io::wire::{Header, Time, TwistStamped, to_cdr, twist};
            let t = twist(0.05, -0.1);
            let stamped = TwistStamped {
                header: Header { stamp: Time { sec: 12, nanosec: 345 }, frame_id: "base_link".into() },
                twist: t,
            };
            use slamnav_runtime::io::ros2;
            let frames = ros2::PoseFrames { map: "map".into(), base: "base_link".into(), odom: "odom".into() };
            let pose = [1.5, -0.25, 0.5];
            let pixels: Vec<u8> = (0..24u8).collect();
            let image = ros2::ImageView {
                stamp: Time { sec: 12, nanosec: 345 },
                height: 2,
                width: 3,
                encoding: "16UC1",
                is_bigendian: false,
                step: 8,
                data: &pixels[..16],
            };
            let camera = slamnav_slam::PinholeCamera {
                width: 640,
                height: 480,
                fx: 577.3,
                fy: 577.3,
                cx: 319.5,
                cy: 239.5,
                distortion: [0.0; 5],
                bf: 0.0,
            };
            let info = ros2::camera_info_of(Time { sec: 12, nanosec: 345 }, &camera);
            // A stamp that seconds as f64 would not carry exactly.
            let stamp = ros2::time_of_ns(12_500_000_001);
            // Each sample: the message's type, its bytes, and fields (dotted paths) with the
            // values meant, for an independent decoder to compare.
            let samples = serde_json::json!([
                { "type": "geometry_msgs/msg/Twist", "data": to_cdr(&t)?,
                  "fields": { "linear.x": 0.05, "angular.z": -0.1 } },
                { "type": "geometry_msgs/msg/TwistStamped", "data": to_cdr(&stamped)?,
                  "fields": { "twist.linear.x": 0.05, "twist.angular.z": -0.1, "header.stamp.sec": 12,
                              "header.stamp.nanosec": 345, "header.frame_id": "base_link" } },
                { "type": "nav_msgs/msg/Odometry", "data": to_cdr(&ros2::odometry(&frames, stamp, pose, (0.05, 0.1)))?,
                  "fields": { "header.frame_id": "map", "child_frame_id": "base_link", "header.stamp.sec": 12,
                              "header.stamp.nanosec": 500_000_001, "pose.pose.position.x": 1.5,
                              "pose.pose.position.y": -0.25, "pose.pose.orientation.z": (0.25f64).sin(),
                              "twist.twist.linear.x": 0.05, "twist.twist.angular.z": 0.1 } },
                { "type": "geometry_msgs/msg/PoseStamped", "data": to_cdr(&ros2::pose_stamped(&frames, stamp, pose))?,
                  "fields": { "header.frame_id": "map", "pose.position.x": 1.5, "pose.orientation.w": (0.25f64).cos() } },
                { "type": "tf2_msgs/msg/TFMessage", "data": to_cdr(&ros2::transform(&frames.map, &frames.base, stamp, pose))?,
                  "fields": { "transforms.0.header.stamp.nanosec": 500_000_001, "transforms.0.child_frame_id": "base_link", "transforms.0.transform.translation.y": -0.25 } },
                { "type": "std_msgs/msg/String", "data": to_cdr(&ros2::RosString { data: "{\"period\": 1}".into() })?,
                  "fields": { "data": "{\"period\": 1}" } },
                { "type": "sensor_msgs/msg/Image", "data": ros2::encode_image(&image),
                  "fields": { "height": 2, "width": 3, "encoding": "16UC1", "step": 8, "header.stamp.nanosec": 345,
                              "header.frame_id": ros2::IMAGE_FRAME_ID } },
                { "type": "sensor_msgs/msg/CameraInfo", "data": to_cdr(&info)?,
                  "fields": { "width": 640, "k.0": 577.3, "k.2": 319.5, "k.5": 239.5, "distortion_model": "plumb_bob",
                              "p.10": 1.0 } },
            ]);
            println!("{samples}");
        }
        Some(Command::CanFrames { candump, interface }) => {
            use slamnav_runtime::control::governor::StopReason;
            use slamnav_runtime::io::DriveCommand;
            use slamnav_runtime::io::sink::can;
            let cases = [
                (DriveCommand { linear_mps: 0.06, angular_radps: -0.1 }, None, 0u8),
                (DriveCommand { linear_mps: 0.0123, angular_radps: 0.0456 }, None, 15),
                (DriveCommand { linear_mps: 0.2, angular_radps: 1.5 }, Some(StopReason::TrackingLost), 7),
                (DriveCommand::ZERO, Some(StopReason::Shutdown), 3),
            ];
            let mut frames: Vec<serde_json::Value> = cases
                .iter()
                .map(|(c, stop, counter)| {
                    let data = can::encode_drive(*c, *stop, *counter);
                    serde_json::json!({
                        "id": can::DRIVE_COMMAND_ID, "data": data,
                        "expect": { "LinearVelocity": if stop.is_some() { 0.0 } else { c.linear_mps },
                                    "AngularVelocity": if stop.is_some() { 0.0 } else { c.angular_radps },
                                    "Enable": u8::from(stop.is_none()), "StopReason": can::reason_code(*stop),
                                    "Counter": counter, "Checksum": data[7] }
                    })
                })
                .collect();
            let status = can::encode_status(1, 321, Some(StopReason::Overrun), 12, 9);
            frames.push(serde_json::json!({
                "id": can::STATUS_ID, "data": status,
                "expect": { "TrackingState": 1, "TrackedPoints": 321, "StopReason": 4, "DeadlineMisses": 12,
                            "Counter": 9, "Checksum": status[7] }
            }));
            if candump {
                // candump -L format: (seconds) interface ID#DATA, one frame per control period.
                const LOG_PERIOD_S: f64 = 0.1;
                for (k, f) in frames.iter().enumerate() {
                    let id = f["id"].as_u64().unwrap_or_default();
                    let data: String = f["data"]
                        .as_array()
                        .map(|b| b.iter().map(|v| format!("{:02X}", v.as_u64().unwrap_or_default())).collect())
                        .unwrap_or_default();
                    println!("({:.6}) {interface} {id:03X}#{data}", k as f64 * LOG_PERIOD_S);
                }
            } else {
                println!("{}", serde_json::to_string(&frames)?);
            }
        }
        None => match cli.config {
            Some(path) => robot::run(&path, cli.check_config, cli.summary_json.as_deref(), cli.state_file.as_deref())?,
            None => bail!("nothing to do: give --config FILE (e.g. configs/sim.toml) or a subcommand (see --help)"),
        },
    }
    Ok(())
}

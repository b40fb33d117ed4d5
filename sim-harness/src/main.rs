//! `slamnav-sim`: worlds, camera, recording — the simulation harness's command line.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use serde::Serialize;
use slamnav_sim::commands::{self, record, render, worlds};
use slamnav_sim::mdp::env::PoseSource;
use slamnav_world::{CameraConfig, RobotConfig, load_world};
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "slamnav-sim", version, about = "slamnav simulation harness: worlds, RGB-D camera, datasets")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Clone, Copy)]
struct CameraArgs {
    /// Image width in pixels (58° horizontal field of view at any size).
    #[arg(long, default_value_t = 640)]
    width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 480)]
    height: u32,
}

impl CameraArgs {
    fn camera(&self) -> Result<CameraConfig> {
        anyhow::ensure!(self.width >= 16 && self.height >= 16, "--width/--height must be at least 16 pixels");
        anyhow::ensure!(self.width <= 4096 && self.height <= 4096, "--width/--height must be at most 4096 pixels");
        Ok(CameraConfig::xtion(self.width, self.height))
    }
}

/// What `baseline` and `eval` share: which episodes of which world, at which camera size, on
/// how many threads, and where the pictures go.
#[derive(clap::Args)]
struct EvalSetArgs {
    #[arg(long)]
    world: String,
    /// Episodes from the start of the set (at most its length).
    #[arg(long, default_value_t = 100)]
    episodes: usize,
    /// Evaluation set file (default: the world's committed set of --split).
    #[arg(long)]
    set: Option<PathBuf>,
    /// Which of the world's sets: evaluation (every reported figure) or validation (for
    /// choosing snapshots and settings).
    #[arg(long, value_enum, default_value = "evaluation")]
    split: commands::episodes::Split,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    #[arg(long, default_value_t = 320)]
    width: u32,
    #[arg(long, default_value_t = 240)]
    height: u32,
    /// Draw every unsuccessful episode's trajectories into this folder (PNG).
    #[arg(long)]
    plots: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

/// [`EvalSetArgs`] checked and loaded.
struct EvalSet {
    world: slamnav_world::World,
    camera: CameraConfig,
    set: commands::episodes::EvaluationSet,
    /// How many of the set's episodes to run.
    count: usize,
    threads: usize,
}

impl EvalSetArgs {
    fn load(&self) -> Result<EvalSet> {
        anyhow::ensure!(self.episodes > 0, "--episodes must be at least 1");
        let camera = CameraArgs { width: self.width, height: self.height }.camera()?;
        let world = load_world(&self.world)?;
        let set = commands::episodes::resolve(&world, self.set.as_deref(), self.split)?;
        let count = self.episodes.min(set.episodes.len());
        let threads = self.threads.unwrap_or_else(default_threads).max(1);
        Ok(EvalSet { world, camera, set, count, threads })
    }
}

#[derive(Subcommand)]
enum Command {
    /// Render one RGB-D frame: rgb.png, depth.png (16-bit mm) and map.png.
    Render {
        /// A shipped world name (see `worlds`) or a world file.
        #[arg(long)]
        world: String,
        /// Robot pose X,Y,YAW (metres, metres, radians).
        #[arg(long, allow_hyphen_values = true)]
        pose: String,
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        camera: CameraArgs,
        /// Print one JSON object as the last line.
        #[arg(long)]
        json: bool,
    },
    /// Drive a scripted path and write a TUM RGB-D dataset folder.
    Record {
        #[arg(long)]
        world: String,
        #[arg(long)]
        out: PathBuf,
        /// Number of frames at 30 Hz.
        #[arg(long, default_value_t = 600)]
        frames: usize,
        /// `loop` (the world's tour) or a waypoint file ("x y" per line).
        #[arg(long, default_value = "loop")]
        path: String,
        /// Seed of the depth noise.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Forward speed, m/s.
        #[arg(long, default_value_t = 0.3)]
        speed: f64,
        #[command(flatten)]
        camera: CameraArgs,
        #[arg(long)]
        json: bool,
    },
    /// The paper's pre-set RPE threshold: the 90th percentile of RPEs under random actions.
    CalibrateThreshold {
        #[arg(long)]
        world: String,
        #[arg(long, default_value_t = 10_000)]
        steps: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 320)]
        width: u32,
        #[arg(long, default_value_t = 240)]
        height: u32,
        #[arg(long)]
        json: bool,
    },
    /// Write a fixed evaluation set: N (start, goal) pairs from the seeded sampler (JSON).
    Episodes {
        #[arg(long)]
        world: String,
        #[arg(long, default_value_t = 100)]
        count: usize,
        /// Which set: evaluation (seeds from 1 000 000) or validation (from 2 000 000).
        #[arg(long, value_enum, default_value = "evaluation")]
        split: commands::episodes::Split,
        /// First sampler seed (default: the split's).
        #[arg(long)]
        seed_base: Option<u64>,
        #[arg(long)]
        out: PathBuf,
    },
    /// Environment steps per second on one thread (render + SLAM + encode + reward).
    BenchEnv {
        #[arg(long, default_value = "env1")]
        world: String,
        /// Environments stepped in parallel (one thread each); 1 steps on this thread.
        #[arg(long, default_value_t = 1)]
        envs: usize,
        #[arg(long, default_value_t = 1000)]
        steps: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 320)]
        width: u32,
        #[arg(long, default_value_t = 240)]
        height: u32,
        #[arg(long)]
        json: bool,
    },
    /// A hand-written controller on a world's fixed evaluation set: greedy go-to-goal on the true
    /// or the SLAM pose, or the SLAM-aware controller (greedy steered by the map-point state).
    Baseline {
        #[arg(long, value_enum)]
        controller: BaselineController,
        #[command(flatten)]
        run: EvalSetArgs,
        /// Also write every episode's record to this JSON file.
        #[arg(long)]
        detail_out: Option<PathBuf>,
    },
    /// The world calibration protocol (docs/worlds.md): greedy-gt, greedy-slam and aware on the
    /// world's evaluation set, the four figures and whether each holds.
    Calibrate {
        #[command(flatten)]
        run: EvalSetArgs,
        /// The paper's NP-SLAM / NP-GT success ratio to hold the world to (default: the paper's
        /// figure for the scene a shipped world stands in for).
        #[arg(long)]
        paper_ratio: Option<f64>,
        /// Also write the table as Markdown to this file.
        #[arg(long)]
        markdown_out: Option<PathBuf>,
    },
    /// Evaluate a .policy on a world's fixed evaluation set (success, collision, lost, diverged, timeout, eq. 10).
    Eval {
        #[arg(long)]
        policy: PathBuf,
        /// The pose the policy sees: slam (the method, NP-SLAM) or ground-truth (NP-GT).
        #[arg(long, value_enum, default_value = "slam")]
        pose_source: PoseArg,
        #[command(flatten)]
        run: EvalSetArgs,
    },
    /// Train a method preset with TD3 into a run folder (resumable).
    Train {
        /// Method preset (configs/train/*.toml); not needed with --resume.
        #[arg(long, required_unless_present = "resume")]
        config: Option<PathBuf>,
        /// Run folder to create (default: runs/<method>).
        #[arg(long, conflicts_with = "resume")]
        out: Option<PathBuf>,
        /// Continue the run in this folder from its last checkpoint.
        #[arg(long)]
        resume: Option<PathBuf>,
        /// Stop this session after this many more environment steps (the run stays resumable).
        #[arg(long)]
        session_steps: Option<u64>,
        /// Override training.total_steps (recorded in the run's config.toml, so a later --resume keeps it).
        #[arg(long)]
        total_steps: Option<u64>,
        /// Override training.seed of a new run (recorded in its config.toml; seeds of one preset
        /// are averaged, with their spread, by `report`).
        #[arg(long, conflicts_with = "resume")]
        seed: Option<u64>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        #[arg(long)]
        json: bool,
    },
    /// The learner on Gymnasium's Pendulum-v1 (rl-zoo TD3: −151.9 ± 90.2 after 20k steps).
    LearnerCheck {
        #[arg(long, default_value_t = 20_000)]
        steps: u64,
        #[arg(long, default_value_t = 10_000)]
        warmup: u64,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 10)]
        eval_episodes: usize,
        #[arg(long)]
        json: bool,
    },
    /// Median time of one TD3 update at the paper's network sizes.
    BenchTd3 {
        #[arg(long, default_value_t = 256)]
        batch: usize,
        #[arg(long, default_value_t = 40)]
        updates: usize,
        /// Observation size (136 = ours-24).
        #[arg(long, default_value_t = 136)]
        obs_dims: usize,
        #[arg(long)]
        json: bool,
    },
    /// Draw the success rate of several runs on one plot.
    Curves {
        #[arg(long, num_args = 1.., required = true)]
        runs: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "success rate during training")]
        title: String,
    },
    /// Which reward case (eq. 7) pays each decision, for a controller in a method's
    /// environment: how often the RPE penalty fires standing still, driving greedily, or for a policy.
    RewardAudit {
        /// Method preset whose environment and reward are audited.
        #[arg(long, default_value = "configs/train/ours-24.toml")]
        config: PathBuf,
        /// `still`, `greedy`, or a .policy file.
        #[arg(long, default_value = "greedy")]
        controller: String,
        /// Episodes from the start of the preset world's evaluation set.
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        #[arg(long)]
        json: bool,
    },
    /// Regenerate the results page from run folders: the paper's Tables 1–4, localisation
    /// errors, training curves (Figure 5) and trajectories (Figure 6), measured afresh.
    Report {
        /// Run folders (several runs of one method are averaged, with their spread).
        #[arg(long, num_args = 1.., required = true)]
        runs: Vec<PathBuf>,
        #[arg(long, default_value = "docs/results.md")]
        out: PathBuf,
        /// Folder for the PNGs (default: images/ beside --out).
        #[arg(long)]
        images: Option<PathBuf>,
        /// Worlds to evaluate on; the first is the training world of Tables 1, 2 and 4.
        #[arg(long, value_delimiter = ',', default_value = "env1,env2,env3")]
        worlds: Vec<String>,
        /// Episodes from the start of each world's evaluation set (the paper: 100).
        #[arg(long, default_value_t = 100)]
        episodes: usize,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Markdown with the interpretation, included under "Reading".
        #[arg(long)]
        notes: Option<PathBuf>,
        /// Compare every run at one budget: its first snapshot at or after this many steps.
        #[arg(long)]
        at_steps: Option<u64>,
    },
    /// Be the robot for a runtime across zenoh (hardware-in-the-loop): publish RgbdFrames, take
    /// the ROS 2 Twist on cmd_vel, integrate, judge the episode, optionally inject faults.
    Serve(ServeArgs),
    /// List the shipped worlds with size, free area and plain-surface share (or describe the
    /// worlds named with --world: shipped names or world files).
    Worlds {
        /// Describe these worlds instead (a shipped name or a world file's path; repeatable).
        #[arg(long)]
        world: Vec<String>,
        #[arg(long)]
        json: bool,
    },
}

/// `serve`: the config file, and flags that override it (faults included).
#[derive(clap::Args)]
struct ServeArgs {
    /// Serve config (configs/hil-sim.toml).
    #[arg(long)]
    config: PathBuf,
    /// A shipped world name or a world file (overrides `world`).
    #[arg(long)]
    world: Option<String>,
    /// Episode of the world's committed evaluation set.
    #[arg(long)]
    episode: Option<usize>,
    #[arg(long, value_enum)]
    pacing: Option<slamnav_sim::hil::serve::ServePacing>,
    /// zenoh endpoints to listen on (replace the config's), e.g. tcp/127.0.0.1:7448.
    #[arg(long, num_args = 1..)]
    listen: Option<Vec<String>>,
    #[arg(long)]
    max_duration: Option<f64>,
    #[arg(long)]
    drop_rate: Option<f64>,
    #[arg(long)]
    delay: Option<f64>,
    #[arg(long)]
    jitter: Option<f64>,
    /// Camera stall: start (sim seconds) and length with --stall-for.
    #[arg(long)]
    stall_at: Option<f64>,
    #[arg(long)]
    stall_for: Option<f64>,
    /// Frozen camera: from this time (sim seconds) for --freeze-for seconds the camera re-sends
    /// its last image under new stamps, as a driver stuck on one frame.
    #[arg(long)]
    freeze_at: Option<f64>,
    #[arg(long)]
    freeze_for: Option<f64>,
    /// Send this many malformed messages in place of frames, from --malformed-at.
    #[arg(long)]
    malformed: Option<u32>,
    #[arg(long)]
    malformed_at: Option<f64>,
    #[arg(long, value_enum)]
    malformed_kind: Option<slamnav_sim::hil::faults::MalformedKind>,
    /// Take the camera publisher down at this time for --restart-down seconds.
    #[arg(long)]
    restart_at: Option<f64>,
    #[arg(long)]
    restart_down: Option<f64>,
    /// The base stops itself after this long without a command, seconds.
    #[arg(long)]
    drive_timeout: Option<f64>,
    /// Write the episode report as JSON.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Print the report as one JSON line on stdout.
    #[arg(long)]
    json: bool,
    /// Print the episode's start (world) and goal (start frame, for the runtime's [goal]) as
    /// JSON and exit.
    #[arg(long)]
    print_goal: bool,
}

impl ServeArgs {
    fn resolve(&self) -> Result<slamnav_sim::hil::serve::ServeConfig> {
        let mut c = slamnav_sim::hil::serve::ServeConfig::load(&self.config)?;
        let f = &mut c.faults;
        macro_rules! set {
            ($dst:expr, $src:expr) => {
                if let Some(v) = $src.clone() {
                    $dst = v;
                }
            };
        }
        set!(f.drop_rate, self.drop_rate);
        set!(f.delay_s, self.delay);
        set!(f.jitter_s, self.jitter);
        set!(f.stall_s, self.stall_for);
        set!(f.freeze_s, self.freeze_for);
        set!(f.malformed_count, self.malformed);
        set!(f.malformed_kind, self.malformed_kind);
        set!(f.restart_down_s, self.restart_down);
        if self.stall_at.is_some() {
            f.stall_at_s = self.stall_at;
        }
        if self.freeze_at.is_some() {
            f.freeze_at_s = self.freeze_at;
        }
        if self.malformed_at.is_some() {
            f.malformed_at_s = self.malformed_at;
        }
        if self.restart_at.is_some() {
            f.restart_at_s = self.restart_at;
        }
        set!(c.world, self.world);
        set!(c.episode, self.episode);
        set!(c.pacing, self.pacing);
        set!(c.zenoh.listen, self.listen);
        set!(c.max_duration_s, self.max_duration);
        set!(c.robot.drive_timeout_s, self.drive_timeout);
        c.validate(&format!("{} (with flags)", self.config.display()))?;
        Ok(c)
    }
}

#[derive(clap::ValueEnum, Clone, Copy)]
enum PoseArg {
    Slam,
    GroundTruth,
}

#[derive(clap::ValueEnum, Clone, Copy)]
enum BaselineController {
    GreedyGt,
    GreedySlam,
    Aware,
}

impl BaselineController {
    fn kind(self) -> commands::baseline::BaselineKind {
        use commands::baseline::BaselineKind;
        match self {
            Self::GreedyGt => BaselineKind::GreedyGt,
            Self::GreedySlam => BaselineKind::GreedySlam,
            Self::Aware => BaselineKind::Aware,
        }
    }
}

fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

mod progress;

fn print_json<T: Serialize>(value: &T) -> Result<()> {
    println!("{}", serde_json::to_string(value)?);
    Ok(())
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let robot = RobotConfig::default();
    match cli.command {
        Command::Render { world, pose, out, camera, json } => {
            let w = load_world(&world)?;
            let pose = commands::parse_pose(&pose)?;
            let report = render::run(&w, pose, camera.camera()?, robot, &out)?;
            if json {
                print_json(&report)?;
            } else {
                println!(
                    "rendered {}x{} in {:.2} ms (median), {:.1}% valid depth{} -> {}",
                    report.width,
                    report.height,
                    report.render_ms,
                    100.0 * report.valid_depth_fraction,
                    if report.in_collision { ", WARNING: robot pose is in collision" } else { "" },
                    out.display()
                );
            }
        }
        Command::Record { world, out, frames, path, seed, speed, camera, json } => {
            anyhow::ensure!(frames > 0, "--frames must be at least 1");
            anyhow::ensure!(
                speed > 0.0 && speed <= robot.max_linear_mps,
                "--speed must be in (0, {}] m/s",
                robot.max_linear_mps
            );
            let w = load_world(&world)?;
            let path = if path == "loop" { record::PathSource::Loop } else { record::PathSource::File(path.into()) };
            let drive = slamnav_sim::tour::TourDrive { linear_mps: speed, ..Default::default() };
            let opts = record::RecordOptions { frames, path, seed, camera: camera.camera()?, robot, drive };
            let report = record::run(&w, &opts, &out).with_context(|| format!("recording into {}", out.display()))?;
            if json {
                print_json(&report)?;
            } else {
                println!(
                    "recorded {} frames ({:.1} s, {:.2} m) of '{}' -> {}",
                    report.frames, report.duration_s, report.path_length_m, report.world, report.out
                );
            }
        }
        Command::Episodes { world, count, split, seed_base, out } => {
            anyhow::ensure!(count > 0, "--count must be at least 1");
            let base = seed_base.unwrap_or_else(|| split.seed_base());
            let set = commands::episodes::generate(&load_world(&world)?, count, split, base)?;
            commands::episodes::save(&set, &out)?;
            println!("{} episodes of '{}' -> {}", set.episodes.len(), set.world, out.display());
        }
        Command::CalibrateThreshold { world, steps, seed, width, height, json } => {
            anyhow::ensure!(steps > 0, "--steps must be at least 1");
            let camera = CameraArgs { width, height }.camera()?;
            let r = commands::calibrate_threshold::run(load_world(&world)?, camera, steps, seed)?;
            if json {
                print_json(&r)?;
            } else {
                println!(
                    "'{}': {} RPE samples over {} steps ({} episodes): threshold (90th percentile) {:.5} m; mean {:.5}, median {:.5}, p99 {:.5} m",
                    r.world, r.samples, r.steps, r.episodes, r.threshold_m, r.mean_m, r.median_m, r.p99_m
                );
            }
        }
        Command::Baseline { controller, run, detail_out } => {
            let EvalSet { world: w, camera, set, count: n, threads } = run.load()?;
            let (plots, json) = (run.plots, run.json);
            let r = commands::baseline::run(
                w.clone(),
                camera,
                controller.kind(),
                &set.episodes[..n],
                threads,
                plots.is_some(),
            )?;
            if let Some(dir) = &plots {
                slamnav_sim::eval::plot_failures(dir, &w, &set.episodes, &r.episodes_detail)?;
            }
            if let Some(path) = detail_out {
                std::fs::write(&path, serde_json::to_string_pretty(&r.episodes_detail)?)
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            let s = &r.summary;
            if json {
                print_json(&serde_json::json!({
                    "world": r.world, "world_version": w.version, "split": set.split, "controller": r.controller,
                    "episodes": s.episodes, "success_rate": s.success_rate, "success_ci95": s.success_ci95,
                    "slam_lost_rate": s.slam_lost_rate,
                    "collision_rate": s.collision_rate, "timeout_rate": s.timeout_rate,
                    "pose_diverged_rate": s.pose_diverged_rate,
                    "mean_final_loc_error_m": s.mean_final_loc_error_m,
                    "mean_path_length_m": s.mean_path_length_m, "mean_time_s": s.mean_time_s, "wall_s": r.wall_s,
                }))?;
            } else {
                println!(
                    "{} on '{}' (version {}, {} set), {} episodes: success {:.0}% ({:.0}–{:.0}), SLAM lost {:.0}%, collision {:.0}%, pose diverged {:.0}%, timeout {:.0}%; final localisation error {}; {:.0} s",
                    r.controller,
                    r.world,
                    w.version,
                    set.split.name(),
                    s.episodes,
                    100.0 * s.success_rate,
                    100.0 * s.success_ci95.0,
                    100.0 * s.success_ci95.1,
                    100.0 * s.slam_lost_rate,
                    100.0 * s.collision_rate,
                    100.0 * s.pose_diverged_rate,
                    100.0 * s.timeout_rate,
                    s.mean_final_loc_error_m.map_or("n/a".into(), |e| format!("{:.3} m", e)),
                    r.wall_s
                );
            }
        }
        Command::Calibrate { run, paper_ratio, markdown_out } => {
            let EvalSet { world: w, camera, set, count: n, threads } = run.load()?;
            if let Some(r) = paper_ratio {
                anyhow::ensure!(r.is_finite() && r > 0.0, "--paper-ratio must be a positive number, got {r}");
            }
            let r = commands::calibrate::run(
                w.clone(),
                camera,
                &set.episodes[..n],
                threads,
                paper_ratio,
                run.plots.is_some(),
            )?;
            if let Some(dir) = &run.plots {
                let drawn = commands::calibrate::plot_rescued(dir, &w, &set.episodes, &r)?;
                eprintln!("{drawn} episodes where greedy-slam loses tracking and aware arrives -> {}", dir.display());
            }
            let md = commands::calibrate::markdown(&r);
            if let Some(path) = &markdown_out {
                std::fs::write(path, &md).with_context(|| format!("writing {}", path.display()))?;
            }
            if run.json {
                print_json(&r)?;
            } else {
                print!("{md}");
            }
        }
        Command::Eval { policy, pose_source, run } => {
            let EvalSet { world: w, camera, set, count: n, threads } = run.load()?;
            let (plots, json) = (run.plots, run.json);
            let body = slamnav_runtime::policy::read_policy(&policy)?;
            let source = match pose_source {
                PoseArg::Slam => PoseSource::Slam,
                PoseArg::GroundTruth => PoseSource::GroundTruth,
            };
            let name = policy.display().to_string();
            let mut r = commands::evaluate::run(
                &body,
                &name,
                w.clone(),
                camera,
                source,
                &set.episodes[..n],
                threads,
                plots.is_some(),
            )?;
            r.split = set.split;
            if let Some(dir) = &plots {
                slamnav_sim::eval::plot_failures(dir, &w, &set.episodes, &r.records)?;
            }
            let s = &r.summary;
            if json {
                print_json(&r)?;
            } else {
                println!(
                    "{} ({} steps) on '{}' (version {}, {} set), {} episodes: success {:.0}% ({:.0}–{:.0}), collision {:.0}%, SLAM lost {:.0}%, pose diverged {:.0}%, timeout {:.0}%; loc. error {} (end), {} (success); path {:.2} m, {:.0} s",
                    r.method,
                    r.training_steps,
                    r.world,
                    w.version,
                    set.split.name(),
                    s.episodes,
                    100.0 * s.success_rate,
                    100.0 * s.success_ci95.0,
                    100.0 * s.success_ci95.1,
                    100.0 * s.collision_rate,
                    100.0 * s.slam_lost_rate,
                    100.0 * s.pose_diverged_rate,
                    100.0 * s.timeout_rate,
                    s.mean_final_loc_error_m.map_or("n/a".into(), |e| format!("{e:.3} m")),
                    s.mean_success_loc_error_m.map_or("n/a".into(), |e| format!("{e:.3} m")),
                    s.mean_path_length_m,
                    r.wall_s
                );
            }
        }
        Command::Train { config, out, resume, session_steps, total_steps, seed, quiet, json } => {
            use slamnav_sim::learn::train::{Run, train_locked};
            let run = match (&resume, &config) {
                (Some(dir), _) => Run::open(dir)?,
                (None, Some(cfg)) => {
                    let mut method = slamnav_sim::mdp::method::MethodConfig::load(cfg)?;
                    if let Some(s) = seed {
                        method.training.seed = s;
                    }
                    let dir = out.unwrap_or_else(|| PathBuf::from("runs").join(&method.method));
                    Run::create(&dir, method)?
                }
                (None, None) => anyhow::bail!("give --config FILE or --resume DIR"),
            };
            let mut run = run;
            let lock = run.lock()?;
            if let Some(t) = total_steps {
                run.set_total_steps(t, &lock)?;
            }
            let interrupt = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
            for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
                signal_hook::flag::register(signal, std::sync::Arc::clone(&interrupt))
                    .context("installing the signal handler")?;
            }
            let mut reporter = progress::Bar::new(run.method.training.total_steps, quiet || json).stop_on(interrupt);
            let p = train_locked(&run, &lock, session_steps, &mut reporter)?;
            reporter.finish();
            if json {
                print_json(&p)?;
            } else {
                println!(
                    "{}: {} steps, {} episodes, {} updates, {:.0} s over {} session(s){} -> {}",
                    p.method,
                    p.steps,
                    p.episodes,
                    p.updates,
                    p.wall_s,
                    p.sessions,
                    if p.finished { ", finished" } else { ", resumable" },
                    run.dir.display()
                );
            }
        }
        Command::LearnerCheck { steps, warmup, seed, eval_episodes, json } => {
            let bar = progress::plain_bar(steps, json);
            let r =
                slamnav_sim::learn::check::pendulum(steps, warmup, seed, eval_episodes.max(1), |s| bar.set_position(s));
            bar.finish_and_clear();
            if json {
                print_json(&r)?;
            } else {
                println!(
                    "Pendulum-v1, TD3, {} steps ({} warm-up), seed {}: mean return {:.1} ± {:.1} over {} episodes; {:.0} s, update {:.1} ms (median)",
                    r.steps,
                    r.warmup_steps,
                    r.seed,
                    r.eval_mean_return,
                    r.eval_std_return,
                    r.eval_returns.len(),
                    r.wall_s,
                    r.median_update_ms
                );
            }
        }
        Command::BenchTd3 { batch, updates, obs_dims, json } => {
            anyhow::ensure!(batch > 0 && updates > 0 && obs_dims > 0, "--batch, --updates and --obs-dims must be ≥ 1");
            let config = slamnav_sim::learn::td3::Td3Config { batch_size: batch, ..Default::default() };
            let r = slamnav_sim::learn::check::bench_update(config, obs_dims, updates);
            if json {
                print_json(&r)?;
            } else {
                println!(
                    "TD3 update, batch {}, obs {}, actor {:?}, critic {:?}: median {:.2} ms, p90 {:.2} ms over {} updates",
                    r.batch_size, r.observation_dims, r.actor_hidden, r.critic_hidden, r.median_ms, r.p90_ms, r.updates
                );
            }
        }
        Command::Serve(args) => {
            let cfg = args.resolve()?;
            if args.print_goal {
                let world = load_world(&cfg.world)?;
                let (start, goal) = slamnav_sim::hil::serve::episode_of(&world, cfg.episode)?;
                print_json(&serde_json::json!({ "start": start, "goal_x_m": goal[0], "goal_y_m": goal[1] }))?;
                return Ok(());
            }
            let shutdown = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
            for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
                signal_hook::flag::register(signal, std::sync::Arc::clone(&shutdown))
                    .context("installing the signal handler")?;
            }
            let report = slamnav_sim::hil::serve::serve(&cfg, &shutdown)?;
            eprintln!(
                "serve: {:?} after {:.1} s sim ({:.1} s wall): {} frames out, {} commands in, true goal distance {:.2} m, loc error {}, frame→command {}",
                report.outcome,
                report.sim_time_s,
                report.wall_s,
                report.frames_published,
                report.commands_received,
                report.final_goal_distance_true_m,
                report.final_loc_error_m.map_or("-".into(), |e| format!("{e:.3} m")),
                report
                    .frame_to_command
                    .map_or("-".into(), |l| format!("{:.2} ms median, {:.2} ms p99", l.median_ms, l.p99_ms)),
            );
            if let Some(path) = &args.report {
                std::fs::write(path, serde_json::to_string_pretty(&report)? + "\n")
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            if args.json {
                print_json(&report)?;
            }
        }
        Command::RewardAudit { config, controller, episodes, json } => {
            anyhow::ensure!(episodes > 0, "--episodes must be at least 1");
            let method = slamnav_sim::mdp::method::MethodConfig::load(&config)?;
            let who = match controller.as_str() {
                "still" => commands::reward_audit::AuditController::Still,
                "greedy" => commands::reward_audit::AuditController::Greedy,
                file => {
                    let (_, actor) =
                        slamnav_runtime::policy::load_actor(std::path::Path::new(file), &method.observation_spec())?;
                    commands::reward_audit::AuditController::Policy(Box::new(actor))
                }
            };
            let w = load_world(&method.world)?;
            let set = commands::episodes::resolve(&w, None, commands::episodes::Split::Evaluation)?;
            let n = episodes.min(set.episodes.len());
            let r = commands::reward_audit::run(&method, who, &set.episodes[..n])?;
            if json {
                print_json(&r)?;
            } else {
                println!(
                    "{} ({}) on '{}', {} episodes, {} decisions of {} control periods each ({} periods):",
                    controller,
                    method.method,
                    r.world,
                    r.episodes,
                    r.decisions,
                    method.episode.action_repeat,
                    r.periods
                );
                for (name, t) in [
                    ("arrive", r.arrive),
                    ("collision", r.collision),
                    ("pose", r.pose),
                    ("lost", r.lost),
                    ("approach", r.approach),
                ] {
                    println!(
                        "  {name:<10} {:>7} decisions ({:>5.2} %), reward {:>9.1}",
                        t.decisions,
                        100.0 * t.share,
                        t.reward
                    );
                }
                println!(
                    "  mean return {:.1}; per-period RPE p50 {:.2} mm, p90 {:.2} mm, p99 {:.2} mm, max {:.2} mm",
                    r.mean_return,
                    1e3 * r.rpe_m[0],
                    1e3 * r.rpe_m[1],
                    1e3 * r.rpe_m[2],
                    1e3 * r.rpe_m[3]
                );
            }
        }
        Command::Report { runs, out, images, worlds, episodes, threads, notes, at_steps } => {
            anyhow::ensure!(episodes > 0, "--episodes must be at least 1");
            anyhow::ensure!(!worlds.is_empty(), "--worlds: give at least one world");
            let command = std::iter::once("slamnav-sim".to_string())
                .chain(std::env::args().skip(1))
                .collect::<Vec<_>>()
                .join(" ");
            let opts = commands::report::ReportOptions {
                runs,
                out: out.clone(),
                images,
                worlds,
                episodes,
                threads: threads.unwrap_or_else(default_threads).max(1),
                notes,
                command,
                at_steps,
            };
            commands::report::run(&opts)?;
            println!("results -> {}", out.display());
        }
        Command::Curves { runs, out, title } => {
            let dirs: Vec<&std::path::Path> = runs.iter().map(|p| p.as_path()).collect();
            slamnav_sim::learn::curves::draw_runs(&dirs, &out, &title)?;
            println!("{} runs -> {}", runs.len(), out.display());
        }
        Command::BenchEnv { world, envs, steps, seed, width, height, json } => {
            anyhow::ensure!(steps > 0 && envs > 0, "--steps and --envs must be at least 1");
            let camera = CameraArgs { width, height }.camera()?;
            let w = load_world(&world)?;
            let r = if envs == 1 {
                commands::bench_env::run(w, camera, steps, seed)?
            } else {
                commands::bench_env::run_parallel(w, camera, steps, seed, envs)?
            };
            if json {
                print_json(&r)?;
            } else {
                println!(
                    "{} steps ({} episodes, {} env(s)) in '{}' at {}x{}: {:.0} steps/s, {:.2} ms median per step",
                    r.steps, r.episodes, r.envs, r.world, r.width, r.height, r.steps_per_s, r.median_step_ms
                );
            }
        }
        Command::Worlds { world, json } => {
            let list = if world.is_empty() { worlds::run(&robot)? } else { worlds::describe(&world, &robot)? };
            if json {
                print_json(&serde_json::json!({ "worlds": list }))?;
            } else {
                println!(
                    "{:<10} {:>12} {:>10} {:>7} {:>6} {:>6}  description",
                    "name", "size (m)", "free (m²)", "plain", "walls", "boxes"
                );
                for s in &list {
                    println!(
                        "{:<10} {:>5.1} x {:<4.1} {:>10.1} {:>6.0}% {:>6} {:>6}  {}",
                        s.name,
                        s.size_m[0],
                        s.size_m[1],
                        s.free_area_m2,
                        100.0 * s.plain_fraction,
                        s.walls,
                        s.boxes,
                        s.description
                    );
                }
            }
        }
    }
    Ok(())
}

//! The command line, one module per command: its arguments and what it prints. The work
//! itself is library code (`slamnav_sim::commands`, `eval`, `learn`, `hil`).

use anyhow::{Context, Result};

use serde::Serialize;
use slamnav_runtime::io::source::CAMERA_SIDES_PX;
use slamnav_sim::commands;
use slamnav_sim::mdp::env::PoseSource;
use slamnav_world::{CameraConfig, RobotConfig, load_world};
use std::path::PathBuf;

#[derive(clap::Args, Clone, Copy)]
pub struct CameraArgs {
    /// Image width in pixels (58° horizontal field of view at any size).
    #[arg(long, default_value_t = 640)]
    width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 480)]
    height: u32,
}

impl CameraArgs {
    fn camera(&self) -> Result<CameraConfig> {
        check_camera_size("--width/--height", self.width, self.height)?;
        Ok(CameraConfig::xtion(self.width, self.height))
    }
}

/// Refuses an image size outside the runtime config's [`CAMERA_SIDES_PX`], naming the flag.
fn check_camera_size(flag: &str, width: u32, height: u32) -> Result<()> {
    anyhow::ensure!(
        CAMERA_SIDES_PX.contains(&width) && CAMERA_SIDES_PX.contains(&height),
        "{flag} {width} {height}: each side must be {}–{} pixels",
        CAMERA_SIDES_PX.start(),
        CAMERA_SIDES_PX.end()
    );
    Ok(())
}

/// What `baseline` and `eval` share: which episodes of which world, at which camera size, on
/// how many threads, and where the pictures go.
#[derive(clap::Args)]
pub struct EvalSetArgs {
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
    split: slamnav_sim::episodes::Split,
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
pub struct EvalSet {
    world: slamnav_world::World,
    camera: CameraConfig,
    set: slamnav_sim::episodes::EvaluationSet,
    /// How many of the set's episodes to run.
    count: usize,
    threads: usize,
}

impl EvalSetArgs {
    fn load(&self) -> Result<EvalSet> {
        anyhow::ensure!(self.episodes > 0, "--episodes must be at least 1");
        let camera = CameraArgs { width: self.width, height: self.height }.camera()?;
        let world = load_world(&self.world)?;
        let set = slamnav_sim::episodes::resolve(&world, self.set.as_deref(), self.split)?;
        let count = self.episodes.min(set.episodes.len());
        let threads = self.threads.unwrap_or_else(default_threads).max(1);
        Ok(EvalSet { world, camera, set, count, threads })
    }
}

/// The pose a policy's method trained on (the shipped preset named in the policy file), else
/// SLAM's: what `eval` and `hazards` run a policy on unless told otherwise.
fn method_pose_source(body: &slamnav_runtime::policy::PolicyBody) -> slamnav_sim::mdp::env::PoseSource {
    slamnav_sim::method::MethodConfig::shipped(&body.provenance.method)
        .map_or(slamnav_sim::mdp::env::PoseSource::Slam, |m| m.pose_source)
}

/// The pose a policy sees in `eval`.
#[derive(clap::ValueEnum, Clone, Copy)]
pub enum PoseArg {
    Slam,
    GroundTruth,
}

/// The hand-written controllers of `baseline` and `reward-audit`.
#[derive(clap::ValueEnum, Clone, Copy)]
pub enum BaselineController {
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

fn print_json<T: Serialize>(value: &T) -> Result<()> {
    println!("{}", serde_json::to_string(value)?);
    Ok(())
}

pub mod baseline;
pub mod bench_env;
pub mod bench_td3;
pub mod calibrate;
pub mod calibrate_threshold;
pub mod curves;
pub mod episodes;
pub mod eval;
pub mod hazards;
pub mod learner_check;
pub mod record;
pub mod render;
pub mod report;
pub mod reward_audit;
pub mod serve;
pub mod slam_check;
pub mod train;
pub mod worlds;

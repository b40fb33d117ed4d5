//! `slamnav-sim`: worlds, camera, recording — the simulation harness's command line.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use serde::Serialize;
use slamnav_sim::commands::{self, record, render, worlds};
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
        #[arg(long, default_value_t = 1_000_000)]
        seed_base: u64,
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
    /// List the shipped worlds with size, free area and plain-surface share.
    Worlds {
        #[arg(long)]
        json: bool,
    },
}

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
        Command::Episodes { world, count, seed_base, out } => {
            anyhow::ensure!(count > 0, "--count must be at least 1");
            let set = commands::episodes::generate(&load_world(&world)?, count, seed_base)?;
            commands::episodes::save(&set, &out)?;
            println!("{} episodes of '{}' -> {}", set.episodes.len(), set.world, out.display());
        }
        Command::CalibrateThreshold { world, steps, seed, width, height, json } => {
            anyhow::ensure!(steps > 0, "--steps must be at least 1");
            let camera = CameraArgs { width, height }.camera()?;
            let r = commands::calibrate::run(load_world(&world)?, camera, steps, seed)?;
            if json {
                print_json(&r)?;
            } else {
                println!(
                    "'{}': {} RPE samples over {} steps ({} episodes): threshold (90th percentile) {:.5} m; mean {:.5}, median {:.5}, p99 {:.5} m",
                    r.world, r.samples, r.steps, r.episodes, r.threshold_m, r.mean_m, r.median_m, r.p99_m
                );
            }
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
        Command::Worlds { json } => {
            let list = worlds::run(&robot)?;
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

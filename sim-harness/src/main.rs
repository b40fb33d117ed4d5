//! `slamnav-sim`: worlds, camera, recording — the simulation harness's command line.

use anyhow::Result;
use clap::{Parser, Subcommand};

mod cli;
mod progress;

#[derive(Parser)]
#[command(name = "slamnav-sim", version, about = "slamnav simulation harness: worlds, RGB-D camera, datasets")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render one RGB-D frame: rgb.png, depth.png (16-bit mm) and map.png.
    Render(cli::render::Args),
    /// Drive a scripted path and write a TUM RGB-D dataset folder.
    Record(cli::record::Args),
    /// The paper's pre-set RPE threshold: the 90th percentile of RPEs under random actions.
    CalibrateThreshold(cli::calibrate_threshold::Args),
    /// Write a fixed evaluation set: N (start, goal) pairs from the seeded sampler (JSON).
    Episodes(cli::episodes::Args),
    /// Environment steps per second on one thread (render + SLAM + encode + reward).
    BenchEnv(cli::bench_env::Args),
    /// A hand-written controller on a world's fixed evaluation set: greedy go-to-goal on the true
    /// or the SLAM pose, or the SLAM-aware controller (greedy steered by the map-point state).
    Baseline(cli::baseline::Args),
    /// The world calibration protocol (docs/worlds.md): greedy-gt, greedy-slam and aware on the
    /// world's evaluation set, the four figures and whether each holds.
    Calibrate(cli::calibrate::Args),
    /// The SLAM-hazard map of a world: per floor cell and heading, whether the view holds
    /// enough keypoints with depth to track; and the share of greedy-slam's losses a heading
    /// towards the goal would have avoided.
    Hazards(cli::hazards::Args),
    /// Evaluate a .policy on a world's fixed evaluation set (success, collision, lost, diverged, timeout, eq. 10).
    Eval(cli::eval::Args),
    /// Train a method preset with TD3 into a run folder (resumable).
    Train(cli::train::Args),
    /// The learner on Gymnasium's Pendulum-v1 (rl-zoo TD3: −151.9 ± 90.2 after 20k steps).
    LearnerCheck(cli::learner_check::Args),
    /// Median time of one TD3 update at the paper's network sizes.
    BenchTd3(cli::bench_td3::Args),
    /// SLAM on a world's tour (in memory, several noise seeds): every Ok pose against the truth
    /// — worst error while Ok, share of Ok frames over 10 / 15 cm, wrong relocalisations.
    SlamCheck(cli::slam_check::Args),
    /// Draw the success rate of several runs on one plot.
    Curves(cli::curves::Args),
    /// Which reward case (eq. 7) pays each decision, for a controller in a method's
    /// environment: how often the RPE penalty fires standing still, driving greedily, or for a policy.
    RewardAudit(cli::reward_audit::Args),
    /// Regenerate the results page from run folders: the paper's Tables 1–4, localisation
    /// errors, training curves (Figure 5) and trajectories (Figure 6), measured afresh.
    Report(cli::report::Args),
    /// Be the robot for a runtime across zenoh (hardware-in-the-loop): publish RgbdFrames, take
    /// the ROS 2 Twist on cmd_vel, integrate, judge the episode, optionally inject faults.
    Serve(cli::serve::Args),
    /// List the shipped worlds with size, free area and plain-surface share (or describe the
    /// worlds named with --world: shipped names or world files).
    Worlds(cli::worlds::Args),
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::Render(args) => cli::render::run(args),
        Command::Record(args) => cli::record::run(args),
        Command::CalibrateThreshold(args) => cli::calibrate_threshold::run(args),
        Command::Episodes(args) => cli::episodes::run(args),
        Command::BenchEnv(args) => cli::bench_env::run(args),
        Command::Baseline(args) => cli::baseline::run(args),
        Command::Calibrate(args) => cli::calibrate::run(args),
        Command::Hazards(args) => cli::hazards::run(args),
        Command::Eval(args) => cli::eval::run(args),
        Command::Train(args) => cli::train::run(args),
        Command::LearnerCheck(args) => cli::learner_check::run(args),
        Command::BenchTd3(args) => cli::bench_td3::run(args),
        Command::SlamCheck(args) => cli::slam_check::run(args),
        Command::Curves(args) => cli::curves::run(args),
        Command::RewardAudit(args) => cli::reward_audit::run(args),
        Command::Report(args) => cli::report::run(args),
        Command::Serve(args) => cli::serve::run(args),
        Command::Worlds(args) => cli::worlds::run(args),
    }
}

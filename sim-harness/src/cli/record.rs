//! `slamnav-sim record`: Drive a scripted path and write a TUM RGB-D dataset folder.

use super::*;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    pub world: String,
    #[arg(long)]
    pub out: PathBuf,
    /// Number of frames at 30 Hz.
    #[arg(long, default_value_t = 600)]
    pub frames: usize,
    /// `loop` (the world's tour) or a waypoint file ("x y" per line).
    #[arg(long, default_value = "loop")]
    pub path: String,
    /// Seed of the depth noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Forward speed, m/s.
    #[arg(long, default_value_t = 0.3)]
    pub speed: f64,
    #[command(flatten)]
    pub camera: CameraArgs,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { world, out, frames, path, seed, speed, camera, json } = args;
    let robot = RobotConfig::default();
    anyhow::ensure!(frames > 0, "--frames must be at least 1");
    anyhow::ensure!(
        speed > 0.0 && speed <= robot.max_linear_mps,
        "--speed must be in (0, {}] m/s",
        robot.max_linear_mps
    );
    let w = load_world(&world)?;
    let path = if path == "loop" {
        commands::record::PathSource::Loop
    } else {
        commands::record::PathSource::File(path.into())
    };
    let drive = slamnav_sim::tour::TourDrive { linear_mps: speed, ..Default::default() };
    let opts = commands::record::RecordOptions { frames, path, seed, camera: camera.camera()?, robot, drive };
    let report = commands::record::run(&w, &opts, &out).with_context(|| format!("recording into {}", out.display()))?;
    if json {
        print_json(&report)?;
    } else {
        println!(
            "recorded {} frames ({:.1} s, {:.2} m) of '{}' -> {}",
            report.frames, report.duration_s, report.path_length_m, report.world, report.out
        );
    }
    Ok(())
}

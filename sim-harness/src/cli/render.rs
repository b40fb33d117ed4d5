//! `slamnav-sim render`: Render one RGB-D frame: rgb.png, depth.png (16-bit mm) and map.png.

use super::*;

#[derive(clap::Args)]
pub struct Args {
    /// A shipped world name (see `worlds`) or a world file.
    #[arg(long)]
    pub world: String,
    /// Robot pose X,Y,YAW (metres, metres, radians).
    #[arg(long, allow_hyphen_values = true)]
    pub pose: String,
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub camera: CameraArgs,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { world, pose, out, camera, json } = args;
    let robot = RobotConfig::default();
    let w = load_world(&world)?;
    let pose = commands::parse_pose(&pose)?;
    let report = commands::render::run(&w, pose, camera.camera()?, robot, &out)?;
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
    Ok(())
}

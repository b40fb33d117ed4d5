//! `slamnav-sim slam-check`: SLAM on a world's tour, every Ok pose against the truth, for
//! several noise seeds; one row per seed and their worst case.

use super::*;

#[derive(clap::Args)]
pub struct Args {
    /// Shipped world names or world files, comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub world: Vec<String>,
    /// Number of frames at 30 Hz (fewer when a tour that does not loop ends first).
    #[arg(long, default_value_t = 1500)]
    pub frames: usize,
    /// `loop` (the world's tour) or a waypoint file ("x y" per line).
    #[arg(long, default_value = "loop")]
    pub path: String,
    /// Depth-noise seeds, comma-separated: one tour each.
    #[arg(long, value_delimiter = ',', default_value = "1")]
    pub seeds: Vec<u64>,
    /// Forward speed, m/s.
    #[arg(long, default_value_t = 0.3)]
    pub speed: f64,
    /// Tracker settings over the image size's defaults: a TOML file (any subset of the
    /// tracker's keys, e.g. `min_tracked_inliers = 30` or `[orb] features = 1000`).
    #[arg(long)]
    pub tracker: Option<PathBuf>,
    /// Write each tour's frames as CSV into this folder (`<world>-<width>-<seed>.csv`).
    #[arg(long)]
    pub frames_out: Option<PathBuf>,
    #[command(flatten)]
    pub camera: CameraArgs,
    #[arg(long)]
    pub json: bool,
}

/// Every tour's report, and the figures that must hold on all of them.
#[derive(Serialize)]
struct Output {
    tours: Vec<commands::slam_check::SlamCheckReport>,
    /// The worst Ok error over every tour, metres.
    worst_ok_error_m: Option<f64>,
    wrong_relocalisations: usize,
}

pub fn run(args: Args) -> Result<()> {
    let Args { world, frames, path, seeds, speed, tracker, frames_out, camera, json } = args;
    if let Some(dir) = &frames_out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let robot = RobotConfig::default();
    anyhow::ensure!(frames > 0, "--frames must be at least 1");
    anyhow::ensure!(!world.is_empty(), "--world: name at least one world");
    anyhow::ensure!(!seeds.is_empty(), "--seeds: give at least one seed");
    anyhow::ensure!(
        speed > 0.0 && speed <= robot.max_linear_mps,
        "--speed must be in (0, {}] m/s",
        robot.max_linear_mps
    );
    let camera = camera.camera()?;
    let tracker = match &tracker {
        Some(file) => {
            let text = std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
            let mut config =
                commands::slam_check::tracker_config(camera.intrinsics.width, &text, &file.display().to_string())?;
            if !text.contains("max_speed_mps") {
                config.max_speed_mps = speed;
            }
            Some(config)
        }
        None => None,
    };
    let drive = slamnav_sim::tour::TourDrive { linear_mps: speed, ..Default::default() };
    let mut tours = Vec::new();
    for name in &world {
        let w = load_world(name)?;
        for &seed in &seeds {
            let path = if path == "loop" {
                commands::record::PathSource::Loop
            } else {
                commands::record::PathSource::File(path.clone().into())
            };
            let frames_out =
                frames_out.as_ref().map(|d| d.join(format!("{}-{}-{seed}.csv", w.name, camera.intrinsics.width)));
            let opts = commands::slam_check::SlamCheckOptions {
                frames,
                path,
                seed,
                camera,
                robot,
                drive,
                tracker,
                frames_out,
            };
            let r = commands::slam_check::run(&w, &opts).with_context(|| format!("slam-check on {name}"))?;
            if !json {
                let a = &r.accuracy;
                let cm = |m: Option<f64>| m.map_or("–".to_string(), |m| format!("{:.1}", 100.0 * m));
                println!(
                    "{} {}x{} seed {}: {} frames, {} Ok, {} lost, {} relocalisations ({} wrong); ATE {} cm, \
                     median {} cm, worst {} cm while Ok; {:.1} % of Ok > 10 cm, {:.1} % > 15 cm; {} keyframes, \
                     {} points; tracking {:.2} ms median, {:.2} ms p99; refinement {:.2} ms per keyframe \
                     (median), all work {:.2} ms a frame (mean), {:.2} ms p99",
                    r.world,
                    r.width,
                    r.height,
                    r.seed,
                    a.frames,
                    a.ok_frames,
                    a.lost_frames,
                    a.relocalisations,
                    a.wrong_relocalisations,
                    cm(a.ate_aligned_m),
                    cm(a.median_ok_error_m),
                    cm(a.worst_ok_error_m),
                    100.0 * a.ok_over_10cm,
                    100.0 * a.ok_over_15cm,
                    r.keyframes,
                    r.map_points,
                    r.times.median_ms,
                    r.times.p99_ms,
                    r.times.refine_median_ms,
                    r.times.work_mean_ms,
                    r.times.work_p99_ms
                );
            }
            tours.push(r);
        }
    }
    let worst_ok_error_m = tours.iter().filter_map(|t| t.accuracy.worst_ok_error_m).reduce(f64::max);
    let wrong_relocalisations = tours.iter().map(|t| t.accuracy.wrong_relocalisations).sum();
    if json {
        print_json(&Output { tours, worst_ok_error_m, wrong_relocalisations })?;
    }
    Ok(())
}

//! `slamnav-sim eval`: Evaluate a .policy on a world's fixed evaluation set (success, collision,
//! lost, diverged, timeout, eq. 10).

use super::*;
use slamnav_sim::commands::evaluate::EvalCamera;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    pub policy: PathBuf,
    /// The pose the policy sees: slam (the method, NP-SLAM) or ground-truth (NP-GT). Default:
    /// the one its method trained on (the shipped preset named in the policy file), else slam.
    #[arg(long, value_enum)]
    pub pose_source: Option<PoseArg>,
    /// Render through a camera this wide (horizontal field of view, degrees) and crop each frame
    /// to the policy's view and --width × --height, as the runtime does with a wider camera.
    #[arg(long)]
    pub wider_camera_hfov: Option<f64>,
    /// The wider camera's image size, pixels.
    #[arg(long, num_args = 2, value_names = ["WIDTH", "HEIGHT"], default_values_t = [640, 480])]
    pub wider_camera_size: Vec<u32>,
    #[command(flatten)]
    pub run: EvalSetArgs,
}

pub fn run(args: Args) -> Result<()> {
    let Args { policy, pose_source, wider_camera_hfov, wider_camera_size, run } = args;
    let EvalSet { world: w, camera, set, count: n, threads } = run.load()?;
    let wider = match (wider_camera_hfov, wider_camera_size.as_slice()) {
        (None, _) => None,
        (Some(hfov), &[width, height]) => {
            let range = slamnav_runtime::io::source::crop::CROP_HFOV_RANGE_DEG;
            anyhow::ensure!(
                range.contains(&hfov),
                "--wider-camera-hfov {hfov}: must be a field of view in degrees ({}–{})",
                range.start(),
                range.end()
            );
            check_camera_size("--wider-camera-size", width, height)?;
            Some(CameraConfig::from_hfov(width, height, hfov))
        }
        (Some(_), other) => anyhow::bail!("--wider-camera-size takes WIDTH HEIGHT, got {other:?}"),
    };
    let (plots, json) = (run.plots, run.json);
    let body = slamnav_runtime::policy::read_policy(&policy)?;
    let source = match pose_source {
        Some(PoseArg::Slam) => PoseSource::Slam,
        Some(PoseArg::GroundTruth) => PoseSource::GroundTruth,
        None => method_pose_source(&body),
    };
    let name = policy.display().to_string();
    let mut r = commands::evaluate::run(
        &body,
        &name,
        w.clone(),
        EvalCamera { policy: camera, wider },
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
            "{} ({} steps, {} pose) on '{}' (version {}, {} set), {} episodes: success {:.0}% ({:.0}–{:.0}), collision {:.0}%, SLAM lost {:.0}%, pose diverged {:.0}%, timeout {:.0}%; loc. error {} (end), {} (success); path {:.2} m, {:.0} s",
            r.method,
            r.training_steps,
            match source {
                PoseSource::Slam => "SLAM",
                PoseSource::GroundTruth => "true",
            },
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
    Ok(())
}

//! `slamnav-sim baseline`: A hand-written controller on a world's fixed evaluation set: greedy
//! go-to-goal on the true or the SLAM pose, or the SLAM-aware controller (greedy steered by the
//! map-point state).

use super::*;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, value_enum)]
    pub controller: BaselineController,
    #[command(flatten)]
    pub run: EvalSetArgs,
    /// Also write every episode's record to this JSON file.
    #[arg(long)]
    pub detail_out: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    let Args { controller, run, detail_out } = args;
    let EvalSet { world: w, camera, set, count: n, threads } = run.load()?;
    let (plots, json) = (run.plots, run.json);
    let r =
        commands::baseline::run(w.clone(), camera, controller.kind(), &set.episodes[..n], threads, plots.is_some())?;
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
    Ok(())
}

//! `slamnav-sim eval`: Evaluate a .policy on a world's fixed evaluation set (success, collision,
//! lost, diverged, timeout, eq. 10).

use super::*;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    pub policy: PathBuf,
    /// The pose the policy sees: slam (the method, NP-SLAM) or ground-truth (NP-GT).
    #[arg(long, value_enum, default_value = "slam")]
    pub pose_source: PoseArg,
    #[command(flatten)]
    pub run: EvalSetArgs,
}

pub fn run(args: Args) -> Result<()> {
    let Args { policy, pose_source, run } = args;
    let EvalSet { world: w, camera, set, count: n, threads } = run.load()?;
    let (plots, json) = (run.plots, run.json);
    let body = slamnav_runtime::policy::read_policy(&policy)?;
    let source = match pose_source {
        PoseArg::Slam => PoseSource::Slam,
        PoseArg::GroundTruth => PoseSource::GroundTruth,
    };
    let name = policy.display().to_string();
    let mut r =
        commands::evaluate::run(&body, &name, w.clone(), camera, source, &set.episodes[..n], threads, plots.is_some())?;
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
    Ok(())
}

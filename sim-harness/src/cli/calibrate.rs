//! `slamnav-sim calibrate`: The world calibration protocol (docs/worlds.md): greedy-gt, greedy-slam
//! and aware on the world's evaluation set, the four figures and whether each holds.

use super::*;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: EvalSetArgs,
    /// The paper's NP-SLAM / NP-GT success ratio to hold the world to (default: the paper's
    /// figure for the scene a shipped world stands in for).
    #[arg(long)]
    pub paper_ratio: Option<f64>,
    /// Also write the table as Markdown to this file.
    #[arg(long)]
    pub markdown_out: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    let Args { run, paper_ratio, markdown_out } = args;
    let EvalSet { world: w, camera, set, count: n, threads } = run.load()?;
    if let Some(r) = paper_ratio {
        anyhow::ensure!(r.is_finite() && r > 0.0, "--paper-ratio must be a positive number, got {r}");
    }
    let r = commands::calibrate::run(w.clone(), camera, &set.episodes[..n], threads, paper_ratio, run.plots.is_some())?;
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
    Ok(())
}

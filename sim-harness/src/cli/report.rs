//! `slamnav-sim report`: Regenerate the results page from run folders: the paper's Tables 1–4,
//! localisation errors, training curves (Figure 5) and trajectories (Figure 6), measured afresh.

use super::*;

#[derive(clap::Args)]
pub struct Args {
    /// Run folders (several runs of one method are averaged, with their spread).
    #[arg(long, num_args = 1.., required = true)]
    pub runs: Vec<PathBuf>,
    #[arg(long, default_value = "docs/results.md")]
    pub out: PathBuf,
    /// Folder for the PNGs (default: images/ beside --out).
    #[arg(long)]
    pub images: Option<PathBuf>,
    /// Worlds to evaluate on; the first is the training world of Tables 1, 2 and 4.
    #[arg(long, value_delimiter = ',', default_value = "env1,env2,env3")]
    pub worlds: Vec<String>,
    /// Episodes from the start of each world's evaluation set (the paper: 100).
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Markdown with the interpretation, included under "Reading".
    #[arg(long)]
    pub notes: Option<PathBuf>,
    /// Compare every run at one budget: its first snapshot at or after this many steps.
    #[arg(long, conflicts_with = "chosen")]
    pub at_steps: Option<u64>,
    /// Evaluate every run at the snapshot its chosen-step.txt names (chosen on the validation
    /// set by scripts/final_runs.sh); the run's own eval records of it are used as they are.
    #[arg(long)]
    pub chosen: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { runs, out, images, worlds, episodes, threads, notes, at_steps, chosen } = args;
    anyhow::ensure!(episodes > 0, "--episodes must be at least 1");
    anyhow::ensure!(!worlds.is_empty(), "--worlds: give at least one world");
    let command =
        std::iter::once("slamnav-sim".to_string()).chain(std::env::args().skip(1)).collect::<Vec<_>>().join(" ");
    let opts = commands::report::ReportOptions {
        runs,
        out: out.clone(),
        images,
        worlds,
        episodes,
        threads: threads.unwrap_or_else(default_threads).max(1),
        notes,
        command,
        at_steps,
        chosen,
    };
    commands::report::run(&opts)?;
    println!("results -> {}", out.display());
    Ok(())
}

//! `slamnav-sim curves`: Draw the success rate of several runs on one plot, or with `--bands`
//! each setting's seeds as a mean with their range shaded, against steps and against hours.

use super::*;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, num_args = 1.., required = true)]
    pub runs: Vec<PathBuf>,
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value = "success rate during training")]
    pub title: String,
    /// Group runs whose folders differ only in a `-s<seed>` suffix: each group's mean success
    /// with the range of its seeds shaded, against environment steps and, below, wall-clock hours.
    #[arg(long)]
    pub bands: bool,
    /// Cut every curve at this many environment steps (compare runs at one budget).
    #[arg(long)]
    pub until: Option<u64>,
}

pub fn run(args: Args) -> Result<()> {
    let Args { runs, out, title, bands, until } = args;
    let dirs: Vec<&std::path::Path> = runs.iter().map(|p| p.as_path()).collect();
    if bands {
        slamnav_sim::experiment::curves::draw_seed_bands(&dirs, until, &out, &title)?;
    } else {
        slamnav_sim::experiment::curves::draw_runs_until(&dirs, until, &out, &title)?;
    }
    println!("{} runs -> {}", runs.len(), out.display());
    Ok(())
}

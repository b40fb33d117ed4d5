//! `slamnav-sim curves`: Draw the success rate of several runs on one plot.

use super::*;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, num_args = 1.., required = true)]
    pub runs: Vec<PathBuf>,
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value = "success rate during training")]
    pub title: String,
}

pub fn run(args: Args) -> Result<()> {
    let Args { runs, out, title } = args;
    let dirs: Vec<&std::path::Path> = runs.iter().map(|p| p.as_path()).collect();
    slamnav_sim::learn::curves::draw_runs(&dirs, &out, &title)?;
    println!("{} runs -> {}", runs.len(), out.display());
    Ok(())
}

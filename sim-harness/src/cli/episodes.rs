//! `slamnav-sim episodes`: Write a fixed evaluation set: N (start, goal) pairs from the seeded
//! sampler (JSON).

use super::*;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    pub world: String,
    #[arg(long, default_value_t = 100)]
    pub count: usize,
    /// Which set: evaluation (seeds from 1 000 000) or validation (from 2 000 000).
    #[arg(long, value_enum, default_value = "evaluation")]
    pub split: slamnav_sim::episodes::Split,
    /// First sampler seed (default: the split's).
    #[arg(long)]
    pub seed_base: Option<u64>,
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let Args { world, count, split, seed_base, out } = args;
    anyhow::ensure!(count > 0, "--count must be at least 1");
    let base = seed_base.unwrap_or_else(|| split.seed_base());
    let set = slamnav_sim::episodes::generate(&load_world(&world)?, count, split, base)?;
    slamnav_sim::episodes::save(&set, &out)?;
    println!("{} episodes of '{}' -> {}", set.episodes.len(), set.world, out.display());
    Ok(())
}

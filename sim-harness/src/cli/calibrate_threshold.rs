//! `slamnav-sim calibrate-threshold`: The paper's pre-set RPE threshold: the 90th percentile of
//! RPEs under random actions.

use super::*;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    pub world: String,
    #[arg(long, default_value_t = 10_000)]
    pub steps: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value_t = 320)]
    pub width: u32,
    #[arg(long, default_value_t = 240)]
    pub height: u32,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { world, steps, seed, width, height, json } = args;
    anyhow::ensure!(steps > 0, "--steps must be at least 1");
    let camera = CameraArgs { width, height }.camera()?;
    let r = commands::calibrate_threshold::run(load_world(&world)?, camera, steps, seed)?;
    if json {
        print_json(&r)?;
    } else {
        println!(
            "'{}': {} RPE samples over {} steps ({} episodes): threshold (90th percentile) {:.5} m; mean {:.5}, median {:.5}, p99 {:.5} m",
            r.world, r.samples, r.steps, r.episodes, r.threshold_m, r.mean_m, r.median_m, r.p99_m
        );
    }
    Ok(())
}

//! `slamnav-sim bench-td3`: Median time of one TD3 update at the paper's network sizes.

use super::*;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, default_value_t = 256)]
    pub batch: usize,
    #[arg(long, default_value_t = 40)]
    pub updates: usize,
    /// Observation size (136 = ours-24).
    #[arg(long, default_value_t = 136)]
    pub obs_dims: usize,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { batch, updates, obs_dims, json } = args;
    anyhow::ensure!(batch > 0 && updates > 0 && obs_dims > 0, "--batch, --updates and --obs-dims must be ≥ 1");
    let config = slamnav_sim::learn::td3::Td3Config { batch_size: batch, ..Default::default() };
    let r = slamnav_sim::learn::check::bench_update(config, obs_dims, updates);
    if json {
        print_json(&r)?;
    } else {
        println!(
            "TD3 update, batch {}, obs {}, actor {:?}, critic {:?}: median {:.2} ms, p90 {:.2} ms over {} updates",
            r.batch_size, r.observation_dims, r.actor_hidden, r.critic_hidden, r.median_ms, r.p90_ms, r.updates
        );
    }
    Ok(())
}

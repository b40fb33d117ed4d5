//! `slamnav-sim bench-td3`: median time of one TD3 update, at the paper's network sizes by
//! default or at any other.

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
    /// Hidden widths of the actor, comma-separated (the paper: 512,512,512).
    #[arg(long, value_delimiter = ',', default_value = "512,512,512")]
    pub actor_hidden: Vec<usize>,
    /// Hidden widths of the critics, comma-separated (the paper: 512,512).
    #[arg(long, value_delimiter = ',', default_value = "512,512")]
    pub critic_hidden: Vec<usize>,
    /// LayerNorm on the critics' hidden layers (`learner.critic_layer_norm`).
    #[arg(long)]
    pub layer_norm: bool,
    /// Threads of the matrix products (`learner.threads`).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { batch, updates, obs_dims, actor_hidden, critic_hidden, layer_norm, threads, json } = args;
    anyhow::ensure!(batch > 0 && updates > 0 && obs_dims > 0, "--batch, --updates and --obs-dims must be ≥ 1");
    let config = slamnav_sim::learn::td3::Td3Config {
        batch_size: batch,
        actor_hidden,
        critic_hidden,
        critic_layer_norm: layer_norm,
        threads,
        ..Default::default()
    };
    config.validate("bench-td3")?;
    let r = slamnav_sim::learn::check::bench_update(config, obs_dims, updates);
    if json {
        print_json(&r)?;
    } else {
        println!(
            "TD3 update, batch {}, obs {}, actor {:?}, critic {:?}, layer norm {}, {} thread(s): mean {:.2} ms, median {:.2} ms, p90 {:.2} ms over {} updates",
            r.batch_size,
            r.observation_dims,
            r.actor_hidden,
            r.critic_hidden,
            r.layer_norm,
            r.threads,
            r.mean_ms,
            r.median_ms,
            r.p90_ms,
            r.updates
        );
    }
    Ok(())
}

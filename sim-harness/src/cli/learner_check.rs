//! `slamnav-sim learner-check`: The learner on Gymnasium's Pendulum-v1 (rl-zoo TD3: −151.9 ± 90.2
//! after 20k steps).

use super::*;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, default_value_t = 20_000)]
    pub steps: u64,
    #[arg(long, default_value_t = 10_000)]
    pub warmup: u64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value_t = 10)]
    pub eval_episodes: usize,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { steps, warmup, seed, eval_episodes, json } = args;
    let bar = crate::progress::plain_bar(steps, json);
    let r = slamnav_sim::learn::check::pendulum(steps, warmup, seed, eval_episodes.max(1), |s| bar.set_position(s));
    bar.finish_and_clear();
    if json {
        print_json(&r)?;
    } else {
        println!(
            "Pendulum-v1, TD3, {} steps ({} warm-up), seed {}: mean return {:.1} ± {:.1} over {} episodes; {:.0} s, update {:.1} ms (median)",
            r.steps,
            r.warmup_steps,
            r.seed,
            r.eval_mean_return,
            r.eval_std_return,
            r.eval_returns.len(),
            r.wall_s,
            r.median_update_ms
        );
    }
    Ok(())
}

//! `slamnav-sim bench-env`: Environment steps per second on one thread (render + SLAM + encode +
//! reward).

use super::*;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long, default_value = "env1")]
    pub world: String,
    /// Environments stepped in parallel (one thread each); 1 steps on this thread.
    #[arg(long, default_value_t = 1)]
    pub envs: usize,
    #[arg(long, default_value_t = 1000)]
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
    let Args { world, envs, steps, seed, width, height, json } = args;
    anyhow::ensure!(steps > 0 && envs > 0, "--steps and --envs must be at least 1");
    let camera = CameraArgs { width, height }.camera()?;
    let w = load_world(&world)?;
    let r = if envs == 1 {
        commands::bench_env::run(w, camera, steps, seed)?
    } else {
        commands::bench_env::run_parallel(w, camera, steps, seed, envs)?
    };
    if json {
        print_json(&r)?;
    } else {
        println!(
            "{} steps ({} episodes, {} env(s)) in '{}' at {}x{}: {:.0} steps/s, {:.2} ms median per step",
            r.steps, r.episodes, r.envs, r.world, r.width, r.height, r.steps_per_s, r.median_step_ms
        );
    }
    Ok(())
}

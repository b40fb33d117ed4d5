//! `slamnav-sim train`: Train a method preset with TD3 into a run folder (resumable).

use super::*;

#[derive(clap::Args)]
pub struct Args {
    /// Method preset (configs/train/*.toml); not needed with --resume.
    #[arg(long, required_unless_present = "resume")]
    pub config: Option<PathBuf>,
    /// Run folder to create (default: runs/<method>).
    #[arg(long, conflicts_with = "resume")]
    pub out: Option<PathBuf>,
    /// Continue the run in this folder from its last checkpoint.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Stop this session after this many more environment steps (the run stays resumable).
    #[arg(long)]
    pub session_steps: Option<u64>,
    /// Override training.total_steps (recorded in the run's config.toml, so a later --resume keeps it).
    #[arg(long)]
    pub total_steps: Option<u64>,
    /// Override training.seed of a new run (recorded in its config.toml; seeds of one preset
    /// are averaged, with their spread, by `report`).
    #[arg(long, conflicts_with = "resume")]
    pub seed: Option<u64>,
    /// Validation set file for training's evaluations (overrides training.validation_set of a
    /// new run; recorded in its config.toml). Needed for a world without a committed set.
    #[arg(long, conflicts_with = "resume")]
    pub set: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { config, out, resume, session_steps, total_steps, seed, set, quiet, json } = args;
    use slamnav_sim::experiment::{run::Run, train::train_locked};
    let run = match (&resume, &config) {
        (Some(dir), _) => Run::open(dir)?,
        (None, Some(cfg)) => {
            let mut method = slamnav_sim::method::MethodConfig::load(cfg)?;
            if let Some(s) = seed {
                method.training.seed = s;
            }
            if let Some(file) = set {
                method.training.validation_set = Some(file);
            }
            // The validation set must load for this world before any training is spent on it.
            let world = slamnav_world::load_world(&method.world)?;
            slamnav_sim::episodes::resolve(
                &world,
                method.training.validation_set.as_deref(),
                slamnav_sim::episodes::Split::Validation,
            )?;
            let dir = out.unwrap_or_else(|| PathBuf::from("runs").join(&method.method));
            Run::create(&dir, method)?
        }
        (None, None) => anyhow::bail!("give --config FILE or --resume DIR"),
    };
    let mut run = run;
    let lock = run.lock()?;
    if let Some(t) = total_steps {
        run.set_total_steps(t, &lock)?;
    }
    let interrupt = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, std::sync::Arc::clone(&interrupt))
            .context("installing the signal handler")?;
    }
    let mut reporter = crate::progress::Bar::new(run.method.training.total_steps, quiet || json).stop_on(interrupt);
    let p = train_locked(&run, &lock, session_steps, &mut reporter)?;
    reporter.finish();
    if json {
        print_json(&p)?;
    } else {
        println!(
            "{}: {} steps, {} episodes, {} updates, {:.0} s over {} session(s){} -> {}",
            p.method,
            p.steps,
            p.episodes,
            p.updates,
            p.wall_s,
            p.sessions,
            if p.finished { ", finished" } else { ", resumable" },
            run.dir.display()
        );
    }
    Ok(())
}

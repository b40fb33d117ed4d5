//! `slamnav-sim reward-audit`: Which reward case (eq. 7) pays each decision, for a controller in a
//! method's environment: how often the RPE penalty fires standing still, driving greedily, or for a
//! policy.

use super::*;

#[derive(clap::Args)]
pub struct Args {
    /// Method preset whose environment and reward are audited.
    #[arg(long, default_value = "configs/train/ours-24.toml")]
    pub config: PathBuf,
    /// `still`, `greedy`, or a .policy file.
    #[arg(long, default_value = "greedy")]
    pub controller: String,
    /// Episodes from the start of the preset world's evaluation set.
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { config, controller, episodes, json } = args;
    anyhow::ensure!(episodes > 0, "--episodes must be at least 1");
    let method = slamnav_sim::method::MethodConfig::load(&config)?;
    let who = match controller.as_str() {
        "still" => commands::reward_audit::AuditController::Still,
        "greedy" => commands::reward_audit::AuditController::Greedy,
        file => {
            let (_, actor) =
                slamnav_runtime::policy::load_actor(std::path::Path::new(file), &method.observation_spec())?;
            commands::reward_audit::AuditController::Policy(Box::new(actor))
        }
    };
    let w = load_world(&method.world)?;
    let set = slamnav_sim::episodes::resolve(&w, None, slamnav_sim::episodes::Split::Evaluation)?;
    let n = episodes.min(set.episodes.len());
    let r = commands::reward_audit::run(&method, who, &set.episodes[..n])?;
    if json {
        print_json(&r)?;
    } else {
        println!(
            "{} ({}) on '{}', {} episodes, {} decisions of {} control periods each ({} periods):",
            controller, method.method, r.world, r.episodes, r.decisions, method.episode.action_repeat, r.periods
        );
        for (name, t) in [
            ("arrive", r.arrive),
            ("collision", r.collision),
            ("pose", r.pose),
            ("lost", r.lost),
            ("approach", r.approach),
        ] {
            println!(
                "  {name:<10} {:>7} decisions ({:>5.2} %), reward {:>9.1}",
                t.decisions,
                100.0 * t.share,
                t.reward
            );
        }
        println!(
            "  mean return {:.1}; per-period RPE p50 {:.2} mm, p90 {:.2} mm, p99 {:.2} mm, max {:.2} mm",
            r.mean_return,
            1e3 * r.rpe_m[0],
            1e3 * r.rpe_m[1],
            1e3 * r.rpe_m[2],
            1e3 * r.rpe_m[3]
        );
    }
    Ok(())
}

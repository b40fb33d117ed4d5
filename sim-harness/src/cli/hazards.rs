//! `slamnav-sim hazards`: the SLAM-hazard map of a world (which headings on which floor cells
//! leave the camera too few keypoints with depth to track), and how many of greedy-slam's (or a
//! policy's) losses on the evaluation set a heading towards the goal would have avoided.

use super::*;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: EvalSetArgs,
    /// The map alone: do not run greedy-slam for avoidability.
    #[arg(long, conflicts_with = "policy")]
    pub map_only: bool,
    /// Judge this policy's losses instead of greedy-slam's (on the pose its method sees).
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Write hazards.png (the map over the floor plan), hazards.json (every cell's counts) and
    /// hazards.md into this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    let Args { run, map_only, policy, out } = args;
    let (w, camera, set, threads) = if map_only {
        // The map needs no episodes: a world without an evaluation set yet can be mapped.
        let camera = CameraArgs { width: run.width, height: run.height }.camera()?;
        (load_world(&run.world)?, camera, Vec::new(), run.threads.unwrap_or_else(default_threads).max(1))
    } else {
        let EvalSet { world, camera, set, count, threads } = run.load()?;
        (world, camera, set.episodes[..count].to_vec(), threads)
    };
    let episodes = set.as_slice();
    let body = policy.as_deref().map(slamnav_runtime::policy::read_policy).transpose()?;
    let name = policy.as_ref().map(|p| p.display().to_string()).unwrap_or_default();
    let driver = match &body {
        None => commands::hazards::Driver::GreedySlam,
        Some(body) => commands::hazards::Driver::Policy { body, name: &name, pose_source: method_pose_source(body) },
    };
    let r = commands::hazards::run(&w, camera, episodes, threads, &driver)?;
    let md = commands::hazards::markdown(&r.figures);
    if let Some(dir) = &out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        commands::hazards::draw(&w, &r.map)?.save(&dir.join("hazards.png"))?;
        let json = serde_json::to_string(&r.map).context("encoding the hazard map")?;
        std::fs::write(dir.join("hazards.json"), json).with_context(|| format!("writing {}", dir.display()))?;
        std::fs::write(dir.join("hazards.md"), &md).with_context(|| format!("writing {}", dir.display()))?;
    }
    if let Some(dir) = &run.plots {
        let drawn = commands::hazards::draw_losses(dir, &w, &r, episodes)?;
        eprintln!("{drawn} avoidable losses drawn -> {}", dir.display());
    }
    if run.json {
        print_json(&r.figures)?;
    } else {
        print!("{md}");
    }
    Ok(())
}

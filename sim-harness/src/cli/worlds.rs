//! `slamnav-sim worlds`: List the shipped worlds with size, free area and plain-surface share (or
//! describe the worlds named with --world: shipped names or world files).

use super::*;

#[derive(clap::Args)]
pub struct Args {
    /// Describe these worlds instead (a shipped name or a world file's path; repeatable).
    #[arg(long)]
    pub world: Vec<String>,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let Args { world, json } = args;
    let robot = RobotConfig::default();
    let list =
        if world.is_empty() { commands::worlds::run(&robot)? } else { commands::worlds::describe(&world, &robot)? };
    if json {
        print_json(&serde_json::json!({ "worlds": list }))?;
    } else {
        println!(
            "{:<10} {:>12} {:>10} {:>7} {:>6} {:>6}  description",
            "name", "size (m)", "free (m²)", "plain", "walls", "boxes"
        );
        for s in &list {
            println!(
                "{:<10} {:>5.1} x {:<4.1} {:>10.1} {:>6.0}% {:>6} {:>6}  {}",
                s.name,
                s.size_m[0],
                s.size_m[1],
                s.free_area_m2,
                100.0 * s.plain_fraction,
                s.walls,
                s.boxes,
                s.description
            );
        }
    }
    Ok(())
}

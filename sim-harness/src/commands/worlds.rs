//! `slamnav-sim worlds`: what ships, how big it is and how much of it is textureless.

use crate::SimError;
use serde::Serialize;
use slamnav_world::{OccupancyGrid, RobotConfig, SHIPPED_WORLDS, World};

#[derive(Debug, Clone, Serialize)]
pub struct WorldSummary {
    pub name: String,
    pub description: String,
    pub size_m: [f64; 2],
    /// Floor area a TurtleBot can reach from the spawn regions, m².
    pub free_area_m2: f64,
    /// Share of vertical surface area that is plain (textureless).
    pub plain_fraction: f64,
    pub walls: usize,
    pub boxes: usize,
}

/// Occupancy-grid cell size for the free-area figure, metres.
const AREA_RESOLUTION_M: f64 = 0.05;

pub fn summarise(world: &World, robot: &RobotConfig) -> WorldSummary {
    let (lo, hi) = world.bounds();
    let grid = OccupancyGrid::new(world, robot.radius_m, AREA_RESOLUTION_M);
    WorldSummary {
        name: world.name.clone(),
        description: world.description.clone(),
        size_m: [hi.x - lo.x, hi.y - lo.y],
        free_area_m2: grid.reachable_area_m2(&world.spawn),
        plain_fraction: world.plain_fraction(),
        walls: world.walls.len(),
        boxes: world.furniture.len(),
    }
}

pub fn run(robot: &RobotConfig) -> Result<Vec<WorldSummary>, SimError> {
    SHIPPED_WORLDS
        .iter()
        .map(|(name, text)| {
            let w = World::from_toml(text, &format!("configs/worlds/{name}.toml (built in)"))?;
            Ok(summarise(&w, robot))
        })
        .collect()
}

/// The same summary for the named worlds: shipped names or world files.
pub fn describe(names_or_paths: &[String], robot: &RobotConfig) -> Result<Vec<WorldSummary>, SimError> {
    names_or_paths.iter().map(|w| Ok(summarise(&slamnav_world::load_world(w)?, robot))).collect()
}

//! Simulated indoor worlds for slamnav: floor plans, procedural textures, an RGB-D camera
//! renderer with a structured-light depth model, and a differential-drive robot with collisions.
//!
//! Worlds are "2.5-D": vertical walls and furniture boxes standing on a flat floor under a flat
//! ceiling, seen by a level camera. That matches a TurtleBot's view and lets the renderer cast
//! one 2-D ray per image column, which is what makes 640×480 RGB-D frames cost milliseconds.
//!
//! Frames: the world frame has x east, y north, z up. Robot poses are `world_from_robot` in
//! SE(2); the camera's optical frame (x right, y down, z forward) is `world_from_camera` in SE(3).

pub mod camera;
pub mod config;
pub mod render;
pub mod robot;
pub mod sampler;
pub mod shipped;
pub mod sim_robot;
pub mod texture;
pub mod world;

pub use camera::{CameraConfig, DepthModel, Intrinsics};
pub use render::{Renderer, RgbdImage};
pub use robot::{DiffDrive, RobotConfig, StepOutcome};
pub use sampler::{EpisodeSampler, EpisodeSpec, OccupancyGrid, SamplerConfig};
pub use shipped::{SHIPPED_WORLDS, load_world};
pub use sim_robot::SimRobot;
pub use texture::{Texture, TextureKind, TextureParams};
pub use world::World;

/// Errors of the world crate: loading and validating world and robot files.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}:{line}:{column}: {path}: {message}")]
    Parse { file: String, line: usize, column: usize, path: String, message: String },
    #[error("{file}: {item}: {field}: {reason}")]
    Invalid { file: String, item: String, field: String, reason: String },
    #[error("episode sampling failed in world '{world}': {reason}")]
    Sampling { world: String, reason: String },
    #[error("'{name}' is neither a shipped world ({shipped}) nor a world file: {source}")]
    Unknown {
        name: String,
        shipped: String,
        #[source]
        source: std::io::Error,
    },
}

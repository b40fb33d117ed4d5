//! The `slamnav-sim` subcommands, as library functions so that tests can run them in-process.

pub mod baseline;
pub mod bench_env;
pub mod calibrate;
pub mod calibrate_threshold;
pub mod evaluate;
pub mod hazards;
pub mod record;
pub mod render;
pub mod report;
pub mod reward_audit;
pub mod rollout;
pub mod slam_check;
pub mod worlds;

use crate::SimError;
use nalgebra::Isometry2;

/// Parses `X,Y,YAW` (metres, metres, radians).
pub fn parse_pose(s: &str) -> Result<Isometry2<f64>, SimError> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let nums: Option<Vec<f64>> = parts.iter().map(|p| p.parse::<f64>().ok().filter(|v| v.is_finite())).collect();
    match nums {
        Some(v) if v.len() == 3 => Ok(Isometry2::new(nalgebra::Vector2::new(v[0], v[1]), v[2])),
        _ => Err(SimError::Invalid(format!("--pose '{s}': expected X,Y,YAW (metres, metres, radians)"))),
    }
}

/// Median of a sample (sorts in place); 0 for an empty slice. The runtime's, so that every
/// report's median is the same statistic.
pub use slamnav_util::stats::median;

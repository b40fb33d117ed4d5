//! Scripted, collision-checked drives through a world (for recording datasets).

use crate::SimError;
use nalgebra::{Isometry2, Point2, Vector2};
use slamnav_world::{DiffDrive, RobotConfig, World};
use std::path::Path;

/// How the recording robot drives: gentle enough for any visual odometry.
#[derive(Debug, Clone, Copy)]
pub struct TourDrive {
    pub linear_mps: f64,
    pub angular_radps: f64,
    /// Gain from heading error to angular rate, 1/s.
    pub heading_gain: f64,
    /// A waypoint counts as reached within this distance, metres.
    pub reach_m: f64,
}

impl Default for TourDrive {
    fn default() -> Self {
        Self { linear_mps: 0.3, angular_radps: 0.5, heading_gain: 1.5, reach_m: 0.25 }
    }
}

/// Waypoints from a text file: one `x y` or `x,y` per line, `#` starts a comment.
pub fn read_waypoints(path: &Path) -> Result<Vec<Point2<f64>>, SimError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.display().to_string(), source })?;
    let mut pts = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let nums: Vec<&str> = line.split(|c: char| c == ',' || c.is_whitespace()).filter(|s| !s.is_empty()).collect();
        let parse = |s: &str| {
            s.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| {
                SimError::Invalid(format!("{}:{}: '{s}' is not a number (expected 'x y')", path.display(), n + 1))
            })
        };
        if nums.len() != 2 {
            return Err(SimError::Invalid(format!(
                "{}:{}: expected two numbers 'x y', got '{line}'",
                path.display(),
                n + 1
            )));
        }
        pts.push(Point2::new(parse(nums[0])?, parse(nums[1])?));
    }
    if pts.len() < 2 {
        return Err(SimError::Invalid(format!("{}: needs at least two waypoints", path.display())));
    }
    Ok(pts)
}

/// Drives a robot through waypoints with a proportional heading controller.
pub struct TourFollower {
    points: Vec<Point2<f64>>,
    closed: bool,
    next: usize,
    drive: TourDrive,
    pub robot: DiffDrive,
}

impl TourFollower {
    /// Starts at the first waypoint, facing the second.
    pub fn new(points: Vec<Point2<f64>>, closed: bool, robot: RobotConfig, drive: TourDrive) -> Self {
        let d: Vector2<f64> = points[1] - points[0];
        let start = Isometry2::new(points[0].coords, d.y.atan2(d.x));
        Self { points, closed, next: 1, drive, robot: DiffDrive::new(robot, start) }
    }

    /// True once an open tour has reached its last waypoint.
    pub fn finished(&self) -> bool {
        !self.closed && self.next >= self.points.len()
    }

    /// Advances one period; errors if the scripted path hits something.
    pub fn step(&mut self, world: &World, dt: f64) -> Result<(), SimError> {
        if self.finished() {
            return Ok(());
        }
        let p = self.robot.position();
        let mut target = self.points[self.next % self.points.len()];
        if (target - p).norm() < self.drive.reach_m {
            self.next += 1;
            if self.finished() {
                return Ok(());
            }
            target = self.points[self.next % self.points.len()];
        }
        let d = target - p;
        let err = wrap_angle(d.y.atan2(d.x) - self.robot.yaw());
        let w = (self.drive.heading_gain * err).clamp(-self.drive.angular_radps, self.drive.angular_radps);
        // Slow down while the heading is far off so that corners become smooth arcs.
        let v = self.drive.linear_mps * err.cos().max(0.0).powi(4);
        let out = self.robot.step(world, v, w, dt);
        if out.collided {
            let q = self.robot.position();
            return Err(SimError::Invalid(format!(
                "the scripted path collides in world '{}' near ({:.2}, {:.2}); move its waypoints away from obstacles",
                world.name, q.x, q.y
            )));
        }
        Ok(())
    }
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let mut a = a % std::f64::consts::TAU;
    if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    } else if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    }
    a
}

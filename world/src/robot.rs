//! A TurtleBot-class differential-drive robot: exact unicycle motion, disk collisions.

use crate::WorldError;
use crate::world::World;
use nalgebra::{Isometry2, Isometry3, Point2, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Clearance at which the robot counts as touching an obstacle, metres ("contact = collision").
pub const CONTACT_EPS_M: f64 = 1e-6;
/// Cap on conservative-advancement iterations per step (reached only when grazing a wall).
const MAX_ADVANCE_ITERS: usize = 200;

/// Robot geometry and limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Radius of the robot's footprint disk, metres (Kobuki base: 0.177 m).
    pub radius_m: f64,
    /// Forward linear speed limit, m/s.
    pub max_linear_mps: f64,
    /// Angular speed limit, rad/s.
    pub max_angular_radps: f64,
    /// Camera position ahead of the base centre, metres (its height comes from the world).
    pub camera_forward_m: f64,
}

impl Default for RobotConfig {
    /// TurtleBot 2 (Kobuki base): 0.177 m radius, 0.7 m/s and π rad/s hardware limits.
    fn default() -> Self {
        Self { radius_m: 0.177, max_linear_mps: 0.7, max_angular_radps: std::f64::consts::PI, camera_forward_m: 0.0 }
    }
}

impl RobotConfig {
    pub fn validate(&self, file: &str) -> Result<(), WorldError> {
        let bad = |field: &str, reason: String| WorldError::Invalid {
            file: file.to_string(),
            item: "robot".into(),
            field: field.into(),
            reason,
        };
        for (field, v) in [
            ("radius_m", self.radius_m),
            ("max_linear_mps", self.max_linear_mps),
            ("max_angular_radps", self.max_angular_radps),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(field, format!("must be > 0, got {v}")));
            }
        }
        if !self.camera_forward_m.is_finite() || self.camera_forward_m.abs() > self.radius_m {
            return Err(bad("camera_forward_m", format!("must lie within the footprint (|x| ≤ {} m)", self.radius_m)));
        }
        Ok(())
    }

    /// `robot_from_camera`: the optical frame (x right, y down, z forward) at the mount point.
    pub fn robot_from_camera(&self, camera_height_m: f64) -> Isometry3<f64> {
        // Columns: optical x = −robot y, optical y = −robot z, optical z = robot x.
        let r = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0));
        Isometry3::from_parts(
            Translation3::new(self.camera_forward_m, 0.0, camera_height_m),
            UnitQuaternion::from_rotation_matrix(&r),
        )
    }
}

/// What happened during one control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// The robot touched an obstacle; it stopped at the contact pose.
    pub collided: bool,
    /// Distance travelled, metres.
    pub distance_m: f64,
}

/// The robot's true state in a world.
#[derive(Debug, Clone)]
pub struct DiffDrive {
    pub config: RobotConfig,
    /// Ground truth, SE(2).
    pub world_from_robot: Isometry2<f64>,
}

impl DiffDrive {
    pub fn new(config: RobotConfig, world_from_robot: Isometry2<f64>) -> Self {
        Self { config, world_from_robot }
    }

    pub fn position(&self) -> Point2<f64> {
        Point2::from(self.world_from_robot.translation.vector)
    }

    pub fn yaw(&self) -> f64 {
        self.world_from_robot.rotation.angle()
    }

    /// True if the footprint disk touches or overlaps an obstacle at `pose`.
    pub fn in_collision(&self, world: &World, pose: &Isometry2<f64>) -> bool {
        world.clearance(&Point2::from(pose.translation.vector)) <= self.config.radius_m + CONTACT_EPS_M
    }

    /// Ground-truth camera pose `world_from_camera` in SE(3).
    pub fn world_from_camera(&self, world: &World) -> Isometry3<f64> {
        se2_to_se3(&self.world_from_robot) * self.config.robot_from_camera(world.camera_height_m)
    }

    /// Applies (v, ω), clamped to the limits (v ≥ 0), for `dt` seconds along the exact
    /// unicycle arc. On contact the robot stops at the first contact pose. A command or period
    /// that is not a finite number moves nothing (`clamp` would pass a NaN through to the pose):
    /// like a motor controller refusing a corrupt frame, the robot stays where it is.
    pub fn step(&mut self, world: &World, linear_mps: f64, angular_radps: f64, dt: f64) -> StepOutcome {
        if !(linear_mps.is_finite() && angular_radps.is_finite() && dt.is_finite() && dt >= 0.0) {
            let collided = self.in_collision(world, &self.world_from_robot);
            return StepOutcome { collided, distance_m: 0.0 };
        }
        let v = linear_mps.clamp(0.0, self.config.max_linear_mps);
        let w = angular_radps.clamp(-self.config.max_angular_radps, self.config.max_angular_radps);
        let start = self.world_from_robot;
        let r = self.config.radius_m;
        if self.in_collision(world, &start) {
            return StepOutcome { collided: true, distance_m: 0.0 };
        }
        let path = v * dt;
        // Conservative advancement along the arc: the disk centre moves at most arc length s,
        // so advancing by the current clearance can never pass through an obstacle.
        let mut s = 0.0;
        let mut collided = false;
        let mut finished = false;
        for _ in 0..MAX_ADVANCE_ITERS {
            let pose = unicycle(&start, v, w, if v > 0.0 { s / v } else { dt });
            let clearance = world.clearance(&Point2::from(pose.translation.vector)) - r;
            if clearance <= CONTACT_EPS_M {
                collided = true;
                break;
            }
            if s >= path {
                finished = true;
                break;
            }
            s = (s + clearance).min(path);
        }
        if v == 0.0 {
            self.world_from_robot = unicycle(&start, 0.0, w, dt);
            return StepOutcome { collided: false, distance_m: 0.0 };
        }
        // Running out of iterations means the clearance kept shrinking towards zero: contact.
        let collided = collided || !finished;
        let t = if collided { s / v } else { dt };
        self.world_from_robot = unicycle(&start, v, w, t);
        StepOutcome { collided, distance_m: s.min(path) }
    }
}

/// Exact unicycle integration: constant (v, ω) for `t` seconds from `start`.
pub fn unicycle(start: &Isometry2<f64>, v: f64, w: f64, t: f64) -> Isometry2<f64> {
    let th = w * t;
    // Displacement in the start frame; the series form avoids 0/0 for tiny ω.
    let (dx, dy) = if th.abs() < 1e-9 {
        (v * t * (1.0 - th * th / 6.0), v * t * th / 2.0)
    } else {
        (v / w * th.sin(), v / w * (1.0 - th.cos()))
    };
    start * Isometry2::new(Vector2::new(dx, dy), th)
}

/// Lifts a planar pose to SE(3) (z = 0, rotation about z).
pub fn se2_to_se3(p: &Isometry2<f64>) -> Isometry3<f64> {
    let t = p.translation.vector;
    Isometry3::from_parts(
        Translation3::new(t.x, t.y, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), p.rotation.angle()),
    )
}

/// Projects an SE(3) pose to the plane (x, y, yaw about z).
pub fn se3_to_se2(p: &Isometry3<f64>) -> Isometry2<f64> {
    let t = p.translation.vector;
    let (_, _, yaw) = p.rotation.euler_angles();
    Isometry2::new(Vector2::new(t.x, t.y), yaw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unicycle_arc_is_exact() {
        let start = Isometry2::new(Vector2::new(1.0, 2.0), 0.3);
        let (v, w, t) = (0.5, 0.8, 2.0);
        let end = unicycle(&start, v, w, t);
        // Circle of radius v/ω about the centre to the robot's left.
        let rad = v / w;
        let centre = start * Point2::new(0.0, rad);
        let p = Point2::from(end.translation.vector);
        assert!(((p - centre).norm() - rad).abs() < 1e-12);
        assert!((end.rotation.angle() - (0.3 + w * t)).abs() < 1e-12);
        // Many small steps compose to the same arc.
        let mut q = start;
        for _ in 0..1000 {
            q = unicycle(&q, v, w, t / 1000.0);
        }
        assert!((q.translation.vector - end.translation.vector).norm() < 1e-9);
    }

    #[test]
    fn straight_line_limit() {
        let start = Isometry2::identity();
        let p = unicycle(&start, 1.0, 1e-12, 2.0);
        assert!((p.translation.vector - Vector2::new(2.0, 0.0)).norm() < 1e-9);
    }

    #[test]
    fn camera_looks_along_robot_x() {
        let cfg = RobotConfig::default();
        let c = cfg.robot_from_camera(0.5);
        let z = c.rotation * Vector3::z();
        let x = c.rotation * Vector3::x();
        let y = c.rotation * Vector3::y();
        assert!((z - Vector3::x()).norm() < 1e-12);
        assert!((x + Vector3::y()).norm() < 1e-12);
        assert!((y + Vector3::z()).norm() < 1e-12);
        assert!((c.translation.vector.z - 0.5).abs() < 1e-12);
    }

    #[test]
    fn se2_se3_round_trip() {
        let p = Isometry2::new(Vector2::new(0.4, -1.2), 2.9);
        let q = se3_to_se2(&se2_to_se3(&p));
        assert!((p.translation.vector - q.translation.vector).norm() < 1e-12);
        assert!((p.rotation.angle() - q.rotation.angle()).abs() < 1e-12);
    }
}

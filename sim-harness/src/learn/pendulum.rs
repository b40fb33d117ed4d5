//! Gymnasium's Pendulum-v1, ported exactly (dynamics, reward, limits, 200-step time limit), as
//! a known task on which the learner must reach published returns before we trust it on SLAM.

use slamnav_util::rng::SplitMix64;
use std::f64::consts::PI;

const MAX_SPEED_RADPS: f64 = 8.0;
const MAX_TORQUE_NM: f64 = 2.0;
const DT_S: f64 = 0.05;
const GRAVITY_MPS2: f64 = 10.0;
const MASS_KG: f64 = 1.0;
const LENGTH_M: f64 = 1.0;
/// Gymnasium's TimeLimit for Pendulum-v1.
pub const EPISODE_STEPS: u32 = 200;
pub const OBSERVATION_DIMS: usize = 3;

fn angle_normalize(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

#[derive(Debug, Clone)]
pub struct Pendulum {
    theta: f64,
    theta_dot: f64,
    steps: u32,
    rng: SplitMix64,
}

impl Pendulum {
    pub fn new(seed: u64) -> Self {
        let mut p = Self { theta: 0.0, theta_dot: 0.0, steps: 0, rng: SplitMix64::derive(seed, 0x9E4D) };
        p.reset();
        p
    }

    /// θ ~ U(−π, π), θ̇ ~ U(−1, 1), as Gymnasium's reset.
    pub fn reset(&mut self) -> [f32; OBSERVATION_DIMS] {
        self.theta = self.rng.uniform(-PI, PI);
        self.theta_dot = self.rng.uniform(-1.0, 1.0);
        self.steps = 0;
        self.observation()
    }

    pub fn observation(&self) -> [f32; OBSERVATION_DIMS] {
        [self.theta.cos() as f32, self.theta.sin() as f32, self.theta_dot as f32]
    }

    /// Applies a torque given as an action in [−1, 1] (scaled to ±2 N·m). Returns
    /// (observation, reward, truncated); Pendulum never terminates.
    pub fn step(&mut self, action: f32) -> ([f32; OBSERVATION_DIMS], f64, bool) {
        let u = (f64::from(action) * MAX_TORQUE_NM).clamp(-MAX_TORQUE_NM, MAX_TORQUE_NM);
        let (th, thdot) = (self.theta, self.theta_dot);
        let cost = angle_normalize(th).powi(2) + 0.1 * thdot.powi(2) + 0.001 * u.powi(2);
        let new_thdot = (thdot
            + (3.0 * GRAVITY_MPS2 / (2.0 * LENGTH_M) * th.sin() + 3.0 / (MASS_KG * LENGTH_M * LENGTH_M) * u) * DT_S)
            .clamp(-MAX_SPEED_RADPS, MAX_SPEED_RADPS);
        self.theta = th + new_thdot * DT_S;
        self.theta_dot = new_thdot;
        self.steps += 1;
        (self.observation(), -cost, self.steps >= EPISODE_STEPS)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_gymnasium_dynamics() {
        // Hanging straight down at rest, no torque: stays (sin π ≈ 0), cost π².
        let mut p = Pendulum::new(0);
        p.theta = PI;
        p.theta_dot = 0.0;
        let (_, r, _) = p.step(0.0);
        assert!((r + PI * PI).abs() < 1e-9);
        // Upright with full torque: θ̇ = 3/(m l²)·2·dt = 0.3, θ = 0.015.
        p.theta = 0.0;
        p.theta_dot = 0.0;
        let (obs, r, _) = p.step(1.0);
        assert!((p.theta_dot - 0.3).abs() < 1e-12 && (p.theta - 0.015).abs() < 1e-12);
        assert!((r + 0.004).abs() < 1e-12, "cost 0.001·u² = 0.004");
        assert!((obs[1] - 0.015f64.sin() as f32).abs() < 1e-7);
        // Speed clip and the 200-step limit.
        p.theta_dot = 7.9;
        p.step(1.0);
        assert_eq!(p.theta_dot, MAX_SPEED_RADPS);
        let mut q = Pendulum::new(1);
        let truncated = (0..EPISODE_STEPS).map(|_| q.step(0.0).2).collect::<Vec<_>>();
        assert!(truncated[..EPISODE_STEPS as usize - 1].iter().all(|t| !t) && truncated[EPISODE_STEPS as usize - 1]);
    }
}

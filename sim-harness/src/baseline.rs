//! A non-learned controller: head for the goal, turn away from near depth returns.
//!
//! It reads exactly what a policy reads — the target [d, θ] and the depth pseudo-scan of the
//! observation — so that, driven by the ground-truth or the SLAM pose, it measures how hard a
//! world is to *localise* in, independently of learning.

use crate::eval::Controller;
use slamnav_runtime::encode::ObservationSpec;
use std::f64::consts::PI;

mod aware;
pub use aware::{AwareConfig, AwareController};

/// Tuning of the greedy controller (distances in metres, angles in radians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GreedyConfig {
    /// An obstacle nearer than this ahead starts an avoidance turn.
    pub avoid_distance_m: f64,
    /// Nearer than this ahead, turn in place.
    pub stop_distance_m: f64,
    /// Half-width of the "ahead" cone, radians.
    pub ahead_half_angle_rad: f64,
    /// Heading error that saturates the turn command.
    pub heading_gain_rad: f64,
    /// Heading errors above this turn in place before driving.
    pub turn_in_place_rad: f64,
    /// Steps driven straight after an avoidance turn before heading for the goal again (so the
    /// robot clears the obstacle instead of turning straight back into it).
    pub commit_steps: u32,
}

impl Default for GreedyConfig {
    fn default() -> Self {
        Self {
            avoid_distance_m: 0.8,
            stop_distance_m: 0.6,
            ahead_half_angle_rad: 0.26,
            heading_gain_rad: 0.35,
            turn_in_place_rad: 0.6,
            commit_steps: 100,
        }
    }
}

#[derive(Clone)]
pub struct GreedyController {
    config: GreedyConfig,
    /// Index of the target's first value in the observation.
    target_at: usize,
    bins: usize,
    depth_max_m: f64,
    goal_range_ref_m: f64,
    /// Bins whose centre lies inside the "ahead" cone.
    ahead: std::ops::Range<usize>,
    /// +1 (left) or −1 (right) while an avoidance turn runs.
    turning: Option<f64>,
    commit_left: u32,
}

impl GreedyController {
    pub fn new(spec: &ObservationSpec, config: GreedyConfig) -> Self {
        let bins = spec.depth_bins;
        let hfov = spec.camera_hfov_deg.to_radians();
        // Bin b's centre is at bearing hfov·(0.5 − (b + 0.5)/bins) (bin 0 is the image's left edge).
        let in_cone = |b: usize| (hfov * (0.5 - (b as f64 + 0.5) / bins as f64)).abs() <= config.ahead_half_angle_rad;
        let first = (0..bins).find(|&b| in_cone(b)).unwrap_or(bins / 2);
        let last = (0..bins).rev().find(|&b| in_cone(b)).unwrap_or(bins / 2);
        Self {
            config,
            target_at: spec.dims() - (2 + bins + 2),
            bins,
            depth_max_m: spec.depth_max_m,
            goal_range_ref_m: spec.goal_range_ref_m,
            ahead: first..last + 1,
            turning: None,
            commit_left: 0,
        }
    }
}

impl GreedyController {
    /// Whether an avoidance turn, or the straight drive that follows it, is running.
    pub fn avoiding(&self) -> bool {
        self.turning.is_some()
    }
}

impl Controller for GreedyController {
    fn reset(&mut self) {
        self.turning = None;
        self.commit_left = 0;
    }

    fn act(&mut self, obs: &[f32]) -> [f32; 2] {
        let c = self.config;
        let t = self.target_at;
        let bearing = obs[t + 1] as f64 * PI;
        let goal_m = obs[t] as f64 * self.goal_range_ref_m;
        let scan = &obs[t + 2..t + 2 + self.bins];
        let depth = |b: usize| scan[b] as f64 * self.depth_max_m;
        let ahead_m = self.ahead.clone().map(depth).fold(f64::INFINITY, f64::min);
        // (forward speed in [0, 1] of v_max, turn rate in [−1, 1] of ω_max)
        let (v, w) = if ahead_m < c.avoid_distance_m && ahead_m < goal_m {
            let dir = *self.turning.get_or_insert_with(|| {
                let half = self.bins / 2;
                let left: f64 = (0..half).map(depth).sum();
                let right: f64 = (half..self.bins).map(depth).sum();
                if left >= right { 1.0 } else { -1.0 }
            });
            self.commit_left = c.commit_steps;
            let v = if ahead_m < c.stop_distance_m { 0.0 } else { 0.3 };
            (v, dir)
        } else if self.turning.is_some() && self.commit_left > 0 {
            self.commit_left -= 1;
            if self.commit_left == 0 {
                self.turning = None;
            }
            (1.0, 0.0)
        } else {
            self.turning = None;
            let w = (bearing / c.heading_gain_rad).clamp(-1.0, 1.0);
            let v = if bearing.abs() > c.turn_in_place_rad { 0.0 } else { bearing.cos().max(0.0) };
            (v, w)
        };
        [(2.0 * v - 1.0) as f32, w as f32]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(spec: &ObservationSpec, goal_m: f64, bearing_rad: f64, scan_m: &[f64]) -> Vec<f32> {
        let mut o = vec![0.0f32; spec.dims()];
        let t = spec.dims() - (2 + spec.depth_bins + 2);
        o[t] = (goal_m / spec.goal_range_ref_m) as f32;
        o[t + 1] = (bearing_rad / PI) as f32;
        for (b, d) in scan_m.iter().enumerate() {
            o[t + 2 + b] = (d / spec.depth_max_m) as f32;
        }
        o
    }

    #[test]
    fn heads_for_the_goal_when_the_way_is_clear() {
        let spec = ObservationSpec::naive();
        let mut c = GreedyController::new(&spec, GreedyConfig::default());
        let a = c.act(&obs(&spec, 3.0, 0.0, &[4.0; 20]));
        assert_eq!(a, [1.0, 0.0], "full speed straight ahead");
        let a = c.act(&obs(&spec, 3.0, 1.5, &[4.0; 20]));
        assert_eq!(a, [-1.0, 1.0], "goal far to the left: turn left in place");
        let a = c.act(&obs(&spec, 3.0, -0.1, &[4.0; 20]));
        assert!(a[0] > 0.9 && a[1] < 0.0 && a[1] > -0.5, "{a:?}");
    }

    #[test]
    fn turns_away_from_the_more_blocked_side_and_commits() {
        let spec = ObservationSpec::paper(12);
        let mut c = GreedyController::new(&spec, GreedyConfig::default());
        // Wall ahead, open on the right (bins 10..20 are the image's right half).
        let mut scan = [0.7; 20];
        scan[15..].iter_mut().for_each(|d| *d = 4.0);
        let a = c.act(&obs(&spec, 3.0, 0.0, &scan));
        assert_eq!(a[1], -1.0, "turns right, towards the open side");
        // Keeps the same direction while avoiding, even if the sides change.
        let a = c.act(&obs(&spec, 3.0, 0.0, &[0.5; 20]));
        assert_eq!(a, [-1.0, -1.0], "too near: turns in place, same direction");
        // Clear: drives straight for the commit steps although the goal is to the left.
        for _ in 0..GreedyConfig::default().commit_steps {
            assert_eq!(c.act(&obs(&spec, 3.0, 1.0, &[4.0; 20])), [1.0, 0.0]);
        }
        assert_eq!(c.act(&obs(&spec, 3.0, 1.0, &[4.0; 20]))[1], 1.0, "back to the goal");
    }

    #[test]
    fn an_obstacle_beyond_the_goal_is_not_avoided() {
        let spec = ObservationSpec::naive();
        let mut c = GreedyController::new(&spec, GreedyConfig::default());
        assert_eq!(c.act(&obs(&spec, 0.4, 0.0, &[0.7; 20])), [1.0, 0.0]);
    }
}

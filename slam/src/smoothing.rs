//! Path length and velocity from SLAM poses that jitter: what a run summary and an odometry
//! report, without summing the tracker's millimetre noise.
//!
//! A robot standing still gets poses a few millimetres apart every frame; summing their
//! distances reported a 0.9 m path for a robot that moved 1 cm, and dividing one frame's
//! difference by a tenth of a second reports centimetres per second of motion that is not
//! there. The path is measured in steps of at least [`PATH_STEP_M`] (jitter below it never
//! accumulates), and velocity is the least-squares slope over a window of poses.

use std::collections::VecDeque;

/// The path grows only by displacements of at least this much from the last counted point,
/// metres: above the tracker's jitter at a standstill (a few millimetres), small beside a
/// control period's travel at any useful speed.
pub const PATH_STEP_M: f64 = 0.02;
/// Poses a velocity is fitted over, seconds.
pub const VELOCITY_WINDOW_S: f64 = 0.5;

/// A path measured from noisy positions.
#[derive(Debug, Clone, Default)]
pub struct PathLength {
    anchor: Option<[f64; 2]>,
    last: Option<[f64; 2]>,
    counted_m: f64,
}

impl PathLength {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn push(&mut self, xy: [f64; 2]) {
        self.last = Some(xy);
        match self.anchor {
            None => self.anchor = Some(xy),
            Some(a) => {
                let d = distance(a, xy);
                if d >= PATH_STEP_M {
                    self.counted_m += d;
                    self.anchor = Some(xy);
                }
            }
        }
    }

    /// The path so far: the counted steps and the way from the last counted point to the
    /// latest position.
    pub fn metres(&self) -> f64 {
        let rest = match (self.anchor, self.last) {
            (Some(a), Some(l)) => distance(a, l),
            _ => 0.0,
        };
        self.counted_m + rest
    }
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Body-frame velocity (forward m/s, turn rad/s) from the poses [x, y, yaw] of the last
/// [`VELOCITY_WINDOW_S`].
#[derive(Debug, Clone, Default)]
pub struct VelocityEstimate {
    /// (time s, x, y, unwrapped yaw).
    poses: VecDeque<(f64, f64, f64, f64)>,
}

impl VelocityEstimate {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a pose at `time_s` (later than the last; an older or equal stamp is ignored).
    pub fn push(&mut self, time_s: f64, pose: [f64; 3]) {
        if self.poses.back().is_some_and(|p| time_s <= p.0) {
            return;
        }
        // Yaw unwrapped against the last one, so that a turn through ±π is continuous.
        let yaw = match self.poses.back() {
            Some(p) => p.3 + wrap(pose[2] - p.3),
            None => pose[2],
        };
        self.poses.push_back((time_s, pose[0], pose[1], yaw));
        while self.poses.front().is_some_and(|p| time_s - p.0 > VELOCITY_WINDOW_S) {
            self.poses.pop_front();
        }
    }

    /// Forgets the poses (tracking lost: the next ones may be far from these).
    pub fn clear(&mut self) {
        self.poses.clear();
    }

    /// (forward m/s, turn rad/s) in the latest pose's frame; zero with fewer than two poses.
    pub fn velocity(&self) -> (f64, f64) {
        let n = self.poses.len();
        if n < 2 {
            return (0.0, 0.0);
        }
        let t_mean = self.poses.iter().map(|p| p.0).sum::<f64>() / n as f64;
        let var_t: f64 = self.poses.iter().map(|p| (p.0 - t_mean).powi(2)).sum();
        if var_t <= 0.0 {
            return (0.0, 0.0);
        }
        let slope = |f: fn(&(f64, f64, f64, f64)) -> f64| {
            let mean = self.poses.iter().map(f).sum::<f64>() / n as f64;
            self.poses.iter().map(|p| (p.0 - t_mean) * (f(p) - mean)).sum::<f64>() / var_t
        };
        let (vx, vy, w) = (slope(|p| p.1), slope(|p| p.2), slope(|p| p.3));
        let yaw = self.poses.back().map_or(0.0, |p| p.3);
        (vx * yaw.cos() + vy * yaw.sin(), w)
    }
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;
    use slamnav_util::rng::SplitMix64;

    #[test]
    fn jitter_at_a_standstill_adds_no_path() {
        let mut rng = SplitMix64::new(3);
        let mut path = PathLength::new();
        // 3000 frames 3 mm apart at random around a point 1 cm from the start.
        path.push([0.0, 0.0]);
        for _ in 0..3000 {
            path.push([0.01 + 0.003 * rng.normal(), 0.003 * rng.normal()]);
        }
        assert!(path.metres() < 0.03, "{} m for a robot that moved 1 cm", path.metres());
    }

    #[test]
    fn a_straight_drive_measures_its_length() {
        let mut rng = SplitMix64::new(4);
        let mut path = PathLength::new();
        // 2 m at 6 mm a frame, 2 mm of jitter.
        for k in 0..=333 {
            path.push([0.006 * f64::from(k) + 0.002 * rng.normal(), 0.002 * rng.normal()]);
        }
        assert!((path.metres() - 2.0).abs() < 0.05, "{} m", path.metres());
    }

    #[test]
    fn velocity_is_the_slope_of_the_window() {
        let mut rng = SplitMix64::new(5);
        let mut v = VelocityEstimate::new();
        // 0.06 m/s forward along yaw 3.1 rad (across the ±π seam), turning at 0.05 rad/s, 10 Hz,
        // 3 mm and 2 mrad of jitter.
        for k in 0..50 {
            let t = 0.1 * f64::from(k);
            let yaw = 3.1 + 0.05 * t;
            let (x, y) = (0.06 * t * 3.1f64.cos(), 0.06 * t * 3.1f64.sin());
            v.push(t, [x + 0.003 * rng.normal(), y + 0.003 * rng.normal(), wrap(yaw + 0.002 * rng.normal())]);
        }
        let (forward, turn) = v.velocity();
        assert!((forward - 0.06).abs() < 0.02, "forward {forward}");
        assert!((turn - 0.05).abs() < 0.02, "turn {turn}");
        v.clear();
        assert_eq!(v.velocity(), (0.0, 0.0));
    }
}

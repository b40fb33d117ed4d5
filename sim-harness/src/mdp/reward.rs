//! Rewards (paper eq. 7–9) and the baselines' rewards, as pure functions of one step's facts.
//!
//! Eq. 7, first matching case wins:
//! 1. r_arrive    if d_slam < δ_s and d_gt < δ_t
//! 2. r_collision on collision
//! 3. r_pose      if the step's RPE e_t exceeds the threshold δ_p
//! 4. r_lost      if SLAM failed
//! 5. r_approach = c_r (d_{t−1} − d_t) otherwise (distances from the SLAM pose)
//!
//! δ_p is dynamic (eq. 9): μ(E) + α σ(E) over the previous τ RPEs (the current one excluded).
//! Until `warmup` RPEs have been seen in the episode there is no threshold and no pose
//! penalty — μ and σ of two or three samples would penalise almost anything.

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Reward constants; defaults are the paper's (docs/mdp.md names the illegible ones).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    pub arrive: f64,
    /// The paper's text reads "−9" (OCR); kept as read.
    pub collision: f64,
    /// Not legible in the paper; −5 is this project's reading (docs/mdp.md).
    pub pose: f64,
    pub lost: f64,
    /// c_r of r_approach.
    pub approach_scale: f64,
    /// δ_s (SLAM distance) and δ_t (ground-truth distance) of the arrival test, metres.
    pub arrive_slam_m: f64,
    pub arrive_gt_m: f64,
    /// Dynamic threshold: window τ, multiplier α, and samples needed before it applies.
    pub window: usize,
    pub alpha: f64,
    pub warmup: usize,
    /// Lower bound on the dynamic threshold, metres per decision (0: eq. 9 as printed).
    /// μ + ασ of a well-tracking robot's RPEs is its SLAM jitter, which the penalty then hits
    /// at a steady rate whatever the robot does — at 0.1 s periods on env1 about 1 % of the
    /// periods of a robot standing still (per-period RPE p50 1.3 mm, p99 10.5 mm) and 3 % of a
    /// greedy drive (`slamnav-sim reward-audit`). A floor above the jitter keeps the penalty for
    /// steps where tracking really degrades (docs/training.md, "Pose penalty").
    pub pose_floor_m: f64,
    /// P-ATE: scale of the ATE difference and the fixed ATE limit, metres.
    pub ate_scale: f64,
    pub ate_limit_m: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            arrive: 20.0,
            collision: -9.0,
            pose: -5.0,
            lost: -5.0,
            approach_scale: 100.0,
            arrive_slam_m: 0.5,
            arrive_gt_m: 0.7,
            window: 50,
            alpha: 3.0,
            warmup: 10,
            pose_floor_m: 0.0,
            ate_scale: 100.0,
            ate_limit_m: 0.15,
        }
    }
}

impl RewardConfig {
    /// The arrival rule (eq. 7's first case, and the episode's success): within δ_s of the
    /// goal by SLAM's pose and within δ_t by the truth. The one definition the environment,
    /// the reward and hindsight relabelling read.
    pub fn arrived(&self, d_slam_m: f64, d_gt_m: f64) -> bool {
        d_slam_m < self.arrive_slam_m && d_gt_m < self.arrive_gt_m
    }
}

/// Which reward a method trains with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum RewardKind {
    /// Eq. 7 with the dynamic RPE threshold of eq. 9 (the method).
    DynamicRpe,
    /// Eq. 7 with a pre-set RPE threshold, metres (the ablation; see `calibrate-threshold`).
    FixedRpe { threshold_m: f64 },
    /// P-ATE: ATE difference between steps plus a penalty above a fixed ATE.
    Ate,
    /// Tai et al.'s naive reward: arrive / collision / approach.
    Naive,
}

/// What happened in one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepFacts {
    /// Goal distance from the SLAM pose before and after the step, metres.
    pub d_slam_prev: f64,
    pub d_slam: f64,
    /// Goal distance from the true pose after the step, metres.
    pub d_gt: f64,
    pub collision: bool,
    pub slam_lost: bool,
    /// RPE of this step (eq. 8), None when SLAM gave no pose.
    pub rpe_m: Option<f64>,
    /// Absolute position error before and after the step, metres (P-ATE).
    pub ate_prev_m: f64,
    pub ate_m: f64,
}

/// Which case of the reward fired (for logs and tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum RewardCase {
    Arrive,
    Collision,
    Pose,
    Lost,
    Approach,
}

/// Eq. 8 with Δt = 1: ‖trans((Q_{t−1}⁻¹ Q_t)⁻¹ (P_{t−1}⁻¹ P_t))‖ for true poses Q and estimated P.
pub fn rpe(q_prev: &Isometry3<f64>, q: &Isometry3<f64>, p_prev: &Isometry3<f64>, p: &Isometry3<f64>) -> f64 {
    let e = (q_prev.inverse() * q).inverse() * (p_prev.inverse() * p);
    e.translation.vector.norm()
}

/// Eq. 9's running threshold over the previous τ RPEs.
#[derive(Debug, Clone)]
pub struct DynamicThreshold {
    window: usize,
    alpha: f64,
    warmup: usize,
    samples: VecDeque<f64>,
}

impl DynamicThreshold {
    pub fn new(window: usize, alpha: f64, warmup: usize) -> Self {
        let window = window.max(1);
        Self { window, alpha, warmup: warmup.clamp(1, window), samples: VecDeque::with_capacity(window) }
    }

    /// δ_p from the samples so far (None during warm-up).
    pub fn threshold(&self) -> Option<f64> {
        let n = self.samples.len();
        if n < self.warmup {
            return None;
        }
        let mean = self.samples.iter().sum::<f64>() / n as f64;
        let var = self.samples.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n as f64;
        Some(mean + self.alpha * var.sqrt())
    }

    /// Adds this step's RPE (after it has been judged against the previous ones).
    pub fn push(&mut self, e: f64) {
        if self.samples.len() == self.window {
            self.samples.pop_front();
        }
        self.samples.push_back(e);
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }
}

/// One episode's reward state.
#[derive(Debug, Clone)]
pub struct Reward {
    pub config: RewardConfig,
    pub kind: RewardKind,
    threshold: DynamicThreshold,
}

impl Reward {
    pub fn new(kind: RewardKind, config: RewardConfig) -> Self {
        Self { config, kind, threshold: DynamicThreshold::new(config.window, config.alpha, config.warmup) }
    }

    /// The reward of one step and the case that produced it; updates the RPE window.
    pub fn step(&mut self, f: &StepFacts) -> (f64, RewardCase) {
        let pose_bad = self.judge_pose(f);
        pay(self.kind, &self.config, f, pose_bad)
    }

    /// Whether this step's pose is bad (its RPE above the threshold, or the ATE above its limit
    /// for P-ATE), judged against the steps before it; then adds its RPE to the window. The
    /// only part of the reward with state, and it does not depend on the goal.
    pub fn judge_pose(&mut self, f: &StepFacts) -> bool {
        let pose_bad = match (self.kind, f.rpe_m) {
            (RewardKind::DynamicRpe | RewardKind::FixedRpe { .. }, Some(e)) => self.threshold().is_some_and(|t| e > t),
            (RewardKind::Ate, _) => f.ate_m > self.config.ate_limit_m,
            _ => false,
        };
        if let Some(e) = f.rpe_m {
            self.threshold.push(e);
        }
        pose_bad
    }

    /// The current dynamic threshold (None during warm-up or for other kinds).
    pub fn threshold(&self) -> Option<f64> {
        match self.kind {
            RewardKind::DynamicRpe => self.threshold.threshold().map(|t| t.max(self.config.pose_floor_m)),
            RewardKind::FixedRpe { threshold_m } => Some(threshold_m),
            _ => None,
        }
    }
}

/// Eq. 7's cases in order, for a step whose pose has been judged (`Reward::judge_pose`): pure,
/// so that a goal relabelled in hindsight is paid exactly as the environment would have paid it.
pub fn pay(kind: RewardKind, c: &RewardConfig, f: &StepFacts, pose_bad: bool) -> (f64, RewardCase) {
    let arrived = c.arrived(f.d_slam, f.d_gt);
    let approach = c.approach_scale * (f.d_slam_prev - f.d_slam);
    if arrived {
        (c.arrive, RewardCase::Arrive)
    } else if f.collision {
        (c.collision, RewardCase::Collision)
    } else if kind == RewardKind::Naive {
        (approach, RewardCase::Approach)
    } else if pose_bad {
        (c.pose, RewardCase::Pose)
    } else if f.slam_lost {
        (c.lost, RewardCase::Lost)
    } else if kind == RewardKind::Ate {
        (approach + c.ate_scale * (f.ate_prev_m - f.ate_m), RewardCase::Approach)
    } else {
        (approach, RewardCase::Approach)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn facts() -> StepFacts {
        StepFacts {
            d_slam_prev: 2.0,
            d_slam: 1.99,
            d_gt: 2.0,
            collision: false,
            slam_lost: false,
            rpe_m: Some(0.001),
            ate_prev_m: 0.01,
            ate_m: 0.01,
        }
    }

    /// Fills the window with RPEs alternating 1 and 3 mm: μ = 2 mm, σ = 1 mm, δ_p = 5 mm.
    fn warmed(kind: RewardKind) -> Reward {
        let mut r = Reward::new(kind, RewardConfig::default());
        for i in 0..50 {
            r.step(&StepFacts { rpe_m: Some(if i % 2 == 0 { 0.001 } else { 0.003 }), ..facts() });
        }
        r
    }

    #[test]
    fn each_case_fires_exactly_when_it_should() {
        let mut r = warmed(RewardKind::DynamicRpe);
        assert!((r.threshold().unwrap() - 0.005).abs() < 1e-12);
        let approach = r.step(&facts());
        assert_eq!(approach.1, RewardCase::Approach);
        assert!((approach.0 - 1.0).abs() < 1e-9, "c_r · 1 cm = 1");
        // arrival needs both distances
        assert_eq!(r.step(&StepFacts { d_slam: 0.49, d_gt: 0.69, ..facts() }), (20.0, RewardCase::Arrive));
        assert_eq!(r.step(&StepFacts { d_slam: 0.49, d_gt: 0.71, ..facts() }).1, RewardCase::Approach);
        assert_eq!(r.step(&StepFacts { d_slam: 0.51, d_gt: 0.2, ..facts() }).1, RewardCase::Approach);
        // arrival beats collision, collision beats pose and lost
        assert_eq!(r.step(&StepFacts { d_slam: 0.1, d_gt: 0.1, collision: true, ..facts() }).1, RewardCase::Arrive);
        assert_eq!(
            r.step(&StepFacts { collision: true, slam_lost: true, rpe_m: Some(1.0), ..facts() }),
            (-9.0, RewardCase::Collision)
        );
        // pose penalty just above δ_p, not at it; pose beats lost
        let mut r = warmed(RewardKind::DynamicRpe);
        assert_eq!(r.step(&StepFacts { rpe_m: Some(0.0051), ..facts() }), (-5.0, RewardCase::Pose));
        let mut r = warmed(RewardKind::DynamicRpe);
        assert_eq!(r.step(&StepFacts { rpe_m: Some(0.0049), ..facts() }).1, RewardCase::Approach);
        let mut r = warmed(RewardKind::DynamicRpe);
        assert_eq!(r.step(&StepFacts { rpe_m: Some(0.5), slam_lost: true, ..facts() }).1, RewardCase::Pose);
        // lost without an RPE
        assert_eq!(r.step(&StepFacts { rpe_m: None, slam_lost: true, ..facts() }), (-5.0, RewardCase::Lost));
    }

    #[test]
    fn a_floor_keeps_the_penalty_off_jitter() {
        // δ_p = 5 mm from the window; a 1 cm floor lifts it, a 1 mm floor does not.
        let floored = |floor: f64| {
            let mut r =
                Reward::new(RewardKind::DynamicRpe, RewardConfig { pose_floor_m: floor, ..RewardConfig::default() });
            for i in 0..50 {
                r.step(&StepFacts { rpe_m: Some(if i % 2 == 0 { 0.001 } else { 0.003 }), ..facts() });
            }
            r
        };
        let mut r = floored(0.01);
        assert_eq!(r.threshold(), Some(0.01));
        assert_eq!(
            r.step(&StepFacts { rpe_m: Some(0.008), ..facts() }).1,
            RewardCase::Approach,
            "above μ+3σ, below the floor"
        );
        assert_eq!(r.step(&StepFacts { rpe_m: Some(0.011), ..facts() }).1, RewardCase::Pose);
        let mut r = floored(0.001);
        assert!((r.threshold().unwrap() - 0.005).abs() < 1e-12, "a floor below μ+3σ changes nothing");
        assert_eq!(r.step(&StepFacts { rpe_m: Some(0.0051), ..facts() }).1, RewardCase::Pose);
    }

    #[test]
    fn dynamic_threshold_window_and_warmup() {
        let mut t = DynamicThreshold::new(50, 3.0, 10);
        for _ in 0..9 {
            t.push(0.002);
        }
        assert_eq!(t.threshold(), None, "no threshold before 10 samples");
        t.push(0.002);
        assert!((t.threshold().unwrap() - 0.002).abs() < 1e-15, "constant RPEs: σ = 0");
        // the window keeps only the last 50: 50 large values push the small ones out
        for _ in 0..50 {
            t.push(0.010);
        }
        assert_eq!(t.len(), 50);
        assert!((t.threshold().unwrap() - 0.010).abs() < 1e-15);
        // the current RPE is judged against the previous ones only (eq. 9b)
        let mut r = Reward::new(RewardKind::DynamicRpe, RewardConfig::default());
        for _ in 0..10 {
            r.step(&StepFacts { rpe_m: Some(0.001), ..facts() });
        }
        assert_eq!(r.step(&StepFacts { rpe_m: Some(0.0011), ..facts() }).1, RewardCase::Pose);
        // no pose penalty at all during warm-up, however large the RPE
        let mut r = Reward::new(RewardKind::DynamicRpe, RewardConfig::default());
        assert_eq!(r.step(&StepFacts { rpe_m: Some(1.0), ..facts() }).1, RewardCase::Approach);
    }

    #[test]
    fn baselines() {
        let mut fixed = Reward::new(RewardKind::FixedRpe { threshold_m: 0.0026 }, RewardConfig::default());
        assert_eq!(fixed.step(&StepFacts { rpe_m: Some(0.0027), ..facts() }).1, RewardCase::Pose);
        assert_eq!(fixed.step(&StepFacts { rpe_m: Some(0.0025), ..facts() }).1, RewardCase::Approach);
        let mut ate = Reward::new(RewardKind::Ate, RewardConfig::default());
        let (v, case) = ate.step(&StepFacts { ate_prev_m: 0.05, ate_m: 0.04, ..facts() });
        assert_eq!(case, RewardCase::Approach);
        assert!((v - (1.0 + 1.0)).abs() < 1e-9, "approach + c·(ATE drop of 1 cm)");
        assert_eq!(ate.step(&StepFacts { ate_m: 0.2, ..facts() }), (-5.0, RewardCase::Pose));
        let mut naive = Reward::new(RewardKind::Naive, RewardConfig::default());
        assert_eq!(naive.step(&StepFacts { rpe_m: Some(1.0), slam_lost: true, ..facts() }).1, RewardCase::Approach);
        assert_eq!(naive.step(&StepFacts { collision: true, ..facts() }).1, RewardCase::Collision);
    }

    #[test]
    fn rpe_measures_relative_motion_error_only() {
        let q0 = Isometry3::new(Vector3::new(1.0, 2.0, 0.0), Vector3::new(0.0, 0.0, 0.5));
        let step = Isometry3::new(Vector3::new(0.01, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.01));
        let q1 = q0 * step;
        // an estimate offset by a constant transform has zero RPE
        let offset = Isometry3::new(Vector3::new(0.3, -0.2, 0.0), Vector3::new(0.0, 0.0, 0.2));
        assert!(rpe(&q0, &q1, &(offset * q0), &(offset * q1)) < 1e-12);
        // an estimate that moved 2 mm too far has RPE 2 mm
        let p1 = q0 * Isometry3::new(Vector3::new(0.012, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.01));
        assert!((rpe(&q0, &q1, &q0, &p1) - 0.002).abs() < 1e-9);
    }
}

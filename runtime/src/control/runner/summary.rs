//! What a run reports when it ends: how it ended, what it did, and its timing and memory.

use crate::messages::RejectCounts;
use serde::Serialize;
use std::collections::BTreeMap;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunOutcome {
    /// The goal, or the mission's last goal, is reached.
    GoalReached,
    /// Tracking stayed lost (or never initialised) for `lost_timeout_s`.
    Lost,
    Timeout,
    Interrupted,
    /// The simulator reports a collision (ground truth only).
    Collision,
    /// The camera source ended or failed.
    SourceEnded,
}

impl RunOutcome {
    /// The name the summary JSON uses, for the console too (one spelling everywhere).
    pub fn name(self) -> &'static str {
        match self {
            Self::GoalReached => "goal-reached",
            Self::Lost => "lost",
            Self::Timeout => "timeout",
            Self::Interrupted => "interrupted",
            Self::Collision => "collision",
            Self::SourceEnded => "source-ended",
        }
    }
}

/// Median and 99th percentile, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Percentiles {
    pub median_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

/// Median, 99th percentile and maximum of `v` (sorted in place); zeros when empty.
pub fn percentiles(v: &mut [f64]) -> Percentiles {
    v.sort_by(f64::total_cmp);
    let q = |q: f64| slamnav_util::stats::quantile_of_sorted(v, q);
    Percentiles { median_ms: q(0.5), p99_ms: q(0.99), max_ms: q(1.0) }
}

#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    pub outcome: RunOutcome,
    pub periods: u64,
    /// Robot time (periods × period), seconds.
    pub duration_s: f64,
    pub wall_s: f64,
    /// SLAM's path length, metres.
    pub path_length_m: f64,
    pub deadline_misses: u64,
    /// Periods spent stopped, by reason.
    pub stops: BTreeMap<String, u64>,
    pub frames_dropped: u64,
    /// The same by reason.
    pub frames_rejected: RejectCounts,
    pub goals_reached: u64,
    /// Goals refused (wrong frame, too far for the policy, not a goal message).
    pub goals_refused: u64,
    /// The same by reason.
    pub goals_refused_by: crate::messages::GoalRefusals,
    /// Distance to the last goal by SLAM's pose at the end, metres.
    pub final_goal_distance_m: Option<f64>,
    /// Ground truth, where known.
    pub final_goal_distance_true_m: Option<f64>,
    pub final_loc_error_m: Option<f64>,
    pub collided: Option<bool>,
    /// Frame in → command out (SLAM + encode + actor + governor + send).
    pub frame_to_command: Percentiles,
    pub slam: Percentiles,
    /// Map refinement after a new keyframe (fusion, local BA, culling), done once the
    /// period's command is sent: per keyframe, not per period, and not in `frame_to_command`.
    pub map_refinement: Percentiles,
    /// The loop's own work outside SLAM: encode + actor + governor + send, every period with
    /// a frame.
    pub loop_overhead: Percentiles,
    /// The same over the periods in which the policy decided: with `action_repeat` > 1 most
    /// periods only hold the last command, and this is the figure that includes the actor.
    pub decision_overhead: Percentiles,
    pub encode: Percentiles,
    pub actor: Percentiles,
    /// RSS at the second status line (after SLAM's first frames) and the largest seen, MB.
    pub first_rss_mb: Option<f64>,
    pub max_rss_mb: Option<f64>,
    /// The most points SLAM's map held at once (what the encoder bins every period).
    pub max_map_points: usize,
}

/// Resident set size of this process, MB (Linux; None elsewhere).
pub fn rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Timing samples kept for the summary (the most recent ones), so that memory stays flat on a
/// robot that runs for hours.
const MAX_SAMPLES: usize = 100_000;

pub(super) fn record(samples: &mut Vec<f64>, index: u64, value: f64) {
    if samples.len() < MAX_SAMPLES {
        samples.push(value);
    } else {
        samples[(index % MAX_SAMPLES as u64) as usize] = value;
    }
}

pub(super) fn max_opt(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(x), Some(y)) => Some(x.max(y)),
        (x, None) => x,
        (None, y) => y,
    }
}

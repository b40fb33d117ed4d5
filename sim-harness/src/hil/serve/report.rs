//! What `serve` reports at the end of an episode: the outcome as ground truth judges it, the
//! commands received (and their digest), latencies, and the runtime's answer to each fault.

use super::*;

/// How the episode ended, as the sim judges it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ServeOutcome {
    /// The runtime stopped at its goal and ground truth is within `arrive_true_m`.
    Success,
    /// The runtime stopped for its goal, but ground truth is not there (SLAM drifted).
    FalseArrival,
    Collision,
    Timeout,
    /// Commands stopped arriving (the runtime exited or died).
    RuntimeGone,
    /// SIGINT/SIGTERM to `serve`.
    Interrupted,
}

/// Median and 99th percentile, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Latency {
    pub samples: usize,
    pub median_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

pub(super) fn latency(mut v: Vec<f64>) -> Option<Latency> {
    if v.is_empty() {
        return None;
    }
    let p = slamnav_runtime::control::runner::percentiles(&mut v);
    Some(Latency { samples: v.len(), median_ms: p.median_ms, p99_ms: p.p99_ms, max_ms: p.max_ms })
}

/// How the runtime answered a fault window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultResponse {
    pub fault: String,
    pub start_s: f64,
    pub end_s: f64,
    /// From the window's start to the first zero command, seconds (None: no zero came).
    pub first_zero_after_s: Option<f64>,
    /// Non-zero commands received inside the window after that first zero.
    pub moving_commands_after_stop: u64,
    /// From the window's end to the first non-zero command, seconds.
    pub moving_again_after_s: Option<f64>,
}

/// A received command: sim time at receipt and the velocities.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CommandRecord {
    pub t_s: f64,
    pub linear_mps: f64,
    pub angular_radps: f64,
}

impl CommandRecord {
    pub(super) fn moving(&self) -> bool {
        self.linear_mps.abs() > MOVING_EPS || self.angular_radps.abs() > MOVING_EPS
    }
}

/// A command below this in both components is a stop (the governor's stops are exact zeros).
pub(super) const MOVING_EPS: f64 = 1e-9;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServeReport {
    pub outcome: ServeOutcome,
    pub world: String,
    pub episode: usize,
    pub pacing: ServePacing,
    pub periods: u64,
    pub sim_time_s: f64,
    pub wall_s: f64,
    pub frames_published: u64,
    pub frames_dropped: u64,
    pub frames_stalled: u64,
    pub malformed_sent: u64,
    pub publisher_restarts: u64,
    pub commands_received: u64,
    pub malformed_commands: u64,
    /// Periods the base stopped itself for want of commands.
    pub drive_timeout_periods: u64,
    pub last_command: Option<CommandRecord>,
    pub path_length_m: f64,
    pub final_goal_distance_true_m: f64,
    /// SLAM's pose (runtime status) against ground truth at the same frame, at the end, metres.
    pub final_loc_error_m: Option<f64>,
    pub mean_loc_error_m: Option<f64>,
    /// The runtime's last reported stop reason.
    pub runtime_stop: Option<String>,
    pub status_messages: u64,
    /// Frame published → its command received (lock-step, where the pairing is exact).
    pub frame_to_command: Option<Latency>,
    pub faults: Vec<FaultResponse>,
    /// FNV-1a of the received commands' bytes in order, up to the last one that moves the robot:
    /// equal digests, equal runs. The zeros that close a run are left out because their number
    /// depends on timing: the runtime's last command and its goal-reached status travel on two
    /// keys, and the episode ends on whichever the sim reads first.
    pub command_digest: String,
}

/// See [`ServeReport::command_digest`].
pub(super) fn command_digest(commands: &[CommandRecord]) -> u64 {
    const OFFSET_BASIS: u64 = 0xCBF2_9CE4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01B3;
    let moving = commands.iter().rposition(|c| c.linear_mps != 0.0 || c.angular_radps != 0.0).map_or(0, |i| i + 1);
    commands[..moving]
        .iter()
        .flat_map(|c| c.linear_mps.to_le_bytes().into_iter().chain(c.angular_radps.to_le_bytes()))
        .fold(OFFSET_BASIS, |h, b| (h ^ u64::from(b)).wrapping_mul(PRIME))
}

/// The runtime's reaction to each fault window, from the commands received.
pub(super) fn fault_responses(cfg: &ServeConfig, commands: &[CommandRecord]) -> Vec<FaultResponse> {
    let f = &cfg.faults;
    let windows = [
        ("stall", f.stall_window()),
        ("freeze", f.freeze_window()),
        ("malformed", f.malformed_window(cfg.period_s)),
        ("publisher-restart", f.restart_window()),
    ];
    windows
        .into_iter()
        .filter_map(|(name, w)| w.map(|(a, b)| (name, a, b)))
        .map(|(name, start_s, end_s)| {
            let first_zero = commands.iter().find(|c| c.t_s >= start_s && c.t_s < end_s && !c.moving());
            let moving_after = first_zero
                .map_or(0, |z| commands.iter().filter(|c| c.t_s > z.t_s && c.t_s < end_s && c.moving()).count() as u64);
            FaultResponse {
                fault: name.into(),
                start_s,
                end_s,
                first_zero_after_s: first_zero.map(|z| z.t_s - start_s),
                moving_commands_after_stop: moving_after,
                moving_again_after_s: commands.iter().find(|c| c.t_s >= end_s && c.moving()).map(|c| c.t_s - end_s),
            }
        })
        .collect()
}

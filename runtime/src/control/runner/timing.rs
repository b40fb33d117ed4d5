//! The loop's named pieces of state: its clock and the per-period timings the summary reports
//! (the decision hold is `control::decision`, shared with training).

use super::summary::{Percentiles, percentiles, record};
use std::time::Instant;

/// Sample buffers start this large (they grow to `summary::MAX_SAMPLES` and then wrap).
const INITIAL_SAMPLES: usize = 1024;

/// The loop's clock: wall time in real time, robot time (periods × period) in lock-step, so
/// that frame ages and timeouts mean the same in both and lock-step runs reproduce.
pub(super) struct LoopClock {
    pub(super) realtime: bool,
    pub(super) start: Instant,
    pub(super) period_s: f64,
}

impl LoopClock {
    /// The time after `periods` periods, seconds since the start.
    pub(super) fn at(&self, periods: u64) -> f64 {
        if self.realtime { self.start.elapsed().as_secs_f64() } else { periods as f64 * self.period_s }
    }
}

/// Per-period timing samples, milliseconds (the most recent ones; see `summary::record`).
pub(super) struct PeriodTimings {
    frame_to_command: Vec<f64>,
    slam: Vec<f64>,
    refinement: Vec<f64>,
    refinements: u64,
    overhead: Vec<f64>,
    decision_overhead: Vec<f64>,
    encode: Vec<f64>,
    actor: Vec<f64>,
    decisions: u64,
}

/// The summary's timing figures.
pub(super) struct TimingSummary {
    pub(super) frame_to_command: Percentiles,
    pub(super) slam: Percentiles,
    pub(super) map_refinement: Percentiles,
    pub(super) loop_overhead: Percentiles,
    pub(super) decision_overhead: Percentiles,
    pub(super) encode: Percentiles,
    pub(super) actor: Percentiles,
}

impl PeriodTimings {
    pub(super) fn new() -> Self {
        let buffer = || Vec::with_capacity(INITIAL_SAMPLES);
        Self {
            frame_to_command: buffer(),
            slam: buffer(),
            refinement: buffer(),
            refinements: 0,
            overhead: buffer(),
            decision_overhead: buffer(),
            encode: buffer(),
            actor: buffer(),
            decisions: 0,
        }
    }

    /// A decision's encoder and actor times, seconds.
    pub(super) fn decision(&mut self, period: u64, encode_s: f64, actor_s: f64) {
        record(&mut self.encode, period, encode_s * 1e3);
        record(&mut self.actor, period, actor_s * 1e3);
    }

    /// A keyframe's map refinement, seconds (after the command; see `Pipeline::refine_map`).
    pub(super) fn refinement(&mut self, refine_s: f64) {
        record(&mut self.refinement, self.refinements, refine_s * 1e3);
        self.refinements += 1;
    }

    /// A period with a frame: frame in → command out, and SLAM's share of it, seconds. The
    /// rest is the loop's own work; in decision periods it is also kept apart.
    pub(super) fn period(&mut self, period: u64, frame_to_command_s: f64, slam_s: f64, decided: bool) {
        record(&mut self.frame_to_command, period, frame_to_command_s * 1e3);
        record(&mut self.slam, period, slam_s * 1e3);
        let own_ms = (frame_to_command_s - slam_s) * 1e3;
        record(&mut self.overhead, period, own_ms);
        if decided {
            record(&mut self.decision_overhead, self.decisions, own_ms);
            self.decisions += 1;
        }
    }

    pub(super) fn summary(mut self) -> TimingSummary {
        TimingSummary {
            frame_to_command: percentiles(&mut self.frame_to_command),
            slam: percentiles(&mut self.slam),
            map_refinement: percentiles(&mut self.refinement),
            loop_overhead: percentiles(&mut self.overhead),
            decision_overhead: percentiles(&mut self.decision_overhead),
            encode: percentiles(&mut self.encode),
            actor: percentiles(&mut self.actor),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lockstep_clock_counts_periods() {
        let clock = LoopClock { realtime: false, start: Instant::now(), period_s: 0.1 };
        assert!((clock.at(25) - 2.5).abs() < 1e-12);
    }

    #[test]
    fn decision_overhead_counts_only_decision_periods() {
        let mut t = PeriodTimings::new();
        t.period(0, 0.010, 0.008, true);
        t.period(1, 0.009, 0.008, false);
        t.period(2, 0.011, 0.008, false);
        let s = t.summary();
        assert!((s.decision_overhead.max_ms - 2.0).abs() < 1e-9);
        assert!((s.loop_overhead.max_ms - 3.0).abs() < 1e-9);
        assert!((s.slam.median_ms - 8.0).abs() < 1e-9);
    }
}

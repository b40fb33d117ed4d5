//! Per-frame times of a sequence tracked as the robot's loop tracks it: the pose first, then,
//! when the frame made a keyframe, that keyframe's map refinement (`Tracker::refine_map`).
//! What `slamnav-runtime slam` and `slamnav-sim slam-check` report, timed one way for both.

use crate::SlamError;
use crate::image::GrayImage;
use crate::tracker::{Tracker, TrackingResult};
use serde::Serialize;
use slamnav_util::stats::{mean, quantile};
use std::time::Instant;

/// Collects the times of every frame tracked through it.
#[derive(Debug, Default)]
pub struct SequenceTimer {
    tracking_ms: Vec<f64>,
    refinement_ms: Vec<f64>,
    work_ms: Vec<f64>,
}

/// A sequence's times, milliseconds (this machine, one thread).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SequenceTimes {
    /// Tracking per frame, frame in → pose out.
    pub median_ms: f64,
    pub mean_ms: f64,
    pub p99_ms: f64,
    /// Map refinement (fusion, local BA, culling) per keyframe, run after the frame's pose is
    /// out as the robot's loop runs it.
    pub refine_median_ms: f64,
    pub refine_p99_ms: f64,
    /// Tracking and refinement together over the frames: the CPU a frame costs, local mapping
    /// amortised.
    pub work_mean_ms: f64,
    /// The same per frame (tracking, plus a keyframe's refinement): what must fit in a period.
    pub work_p99_ms: f64,
}

impl SequenceTimer {
    pub fn with_capacity(frames: usize) -> Self {
        Self { tracking_ms: Vec::with_capacity(frames), refinement_ms: Vec::new(), work_ms: Vec::with_capacity(frames) }
    }

    /// Tracks one frame, then refines the map if it made a keyframe, timing each.
    pub fn track(
        &mut self,
        tracker: &mut Tracker,
        gray: &GrayImage,
        depth_m: &[f32],
        timestamp: f64,
    ) -> Result<TrackingResult, SlamError> {
        let t = Instant::now();
        let r = tracker.track(gray, depth_m, timestamp)?;
        let tracked_ms = elapsed_ms(t);
        self.tracking_ms.push(tracked_ms);
        let t = Instant::now();
        let refined_ms = if tracker.refine_map() {
            let refine_ms = elapsed_ms(t);
            self.refinement_ms.push(refine_ms);
            refine_ms
        } else {
            0.0
        };
        self.work_ms.push(tracked_ms + refined_ms);
        Ok(r)
    }

    /// Medians, means and p99s of what was tracked (0 where nothing was: a sequence without a
    /// keyframe after the first has no refinement time).
    pub fn summary(&self) -> SequenceTimes {
        let q = |xs: &[f64], p: f64| quantile(&mut xs.to_vec(), p);
        SequenceTimes {
            median_ms: q(&self.tracking_ms, 0.5),
            mean_ms: mean(&self.tracking_ms),
            p99_ms: q(&self.tracking_ms, 0.99),
            refine_median_ms: q(&self.refinement_ms, 0.5),
            refine_p99_ms: q(&self.refinement_ms, 0.99),
            work_mean_ms: mean(&self.work_ms),
            work_p99_ms: q(&self.work_ms, 0.99),
        }
    }
}

fn elapsed_ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

//! How old a camera frame is, from its capture stamp: on a clock synchronised with ours the age
//! is plain arithmetic; on a clock that is not, the offset between the two clocks is estimated,
//! within a bound, from the frames themselves.
//!
//! The estimate is the smallest `arrival − stamp` of the last [`OFFSET_WINDOW_S`]: that is the
//! clock offset plus the link's smallest latency, and what a frame lags beyond it is taken as
//! its age. Two limits follow, and both are why the estimate is bounded by
//! [`MAX_CLOCK_OFFSET_S`]:
//! - a delay present from the first frame is indistinguishable from an offset: up to the bound
//!   it is absorbed; past it, every frame is too old and the robot stays stopped;
//! - a delay that appears later is seen as age (and stops the robot) until it has been the
//!   smallest lag for a whole window; then, if under the bound, it is absorbed too.
//!
//! Synchronising the clocks (chrony) and `camera.clock = "system"` has neither limit.

use crate::messages::StampClock;
use std::collections::VecDeque;

/// The largest clock offset the estimate may absorb, seconds. Larger offsets are not taken
/// for offsets: the frames count as that much older, so that a badly delayed link still stops
/// the robot.
pub const MAX_CLOCK_OFFSET_S: f64 = 0.5;
/// How far back the smallest lag is looked for, seconds of arrivals.
pub const OFFSET_WINDOW_S: f64 = 30.0;

/// Ages frames on one camera's clock.
#[derive(Debug, Clone)]
pub struct FrameAge {
    clock: StampClock,
    /// (arrival, lag) of recent frames, lags increasing from the front: the front is the
    /// window's smallest lag (a monotone queue, so each frame costs O(1) amortised).
    lags: VecDeque<(f64, f64)>,
    warned: bool,
}

/// What [`FrameAge::observe`] noticed about the clocks, for a single warning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClockWarning {
    /// Stamps ahead of our clock (system clock) by this much, seconds.
    Ahead(f64),
    /// The smallest lag lies beyond the estimate's bound (estimated clock), seconds.
    OffsetBeyondBound(f64),
}

impl FrameAge {
    pub fn new(clock: StampClock) -> Self {
        Self { clock, lags: VecDeque::new(), warned: false }
    }

    /// Takes a new frame that arrived at `arrival_s` stamped `stamp_s` (both seconds, ours and
    /// the camera's clock). Returns a warning the first time the clocks look wrong.
    pub fn observe(&mut self, arrival_s: f64, stamp_s: f64, timeout_s: f64) -> Option<ClockWarning> {
        let lag = arrival_s - stamp_s;
        let warning = match self.clock {
            StampClock::Unsynchronised => None,
            StampClock::System => (-lag > timeout_s).then_some(ClockWarning::Ahead(-lag)),
            StampClock::Estimated => {
                while self.lags.back().is_some_and(|&(_, l)| l >= lag) {
                    self.lags.pop_back();
                }
                self.lags.push_back((arrival_s, lag));
                while self.lags.front().is_some_and(|&(t, _)| arrival_s - t > OFFSET_WINDOW_S) {
                    self.lags.pop_front();
                }
                let smallest = self.lags.front().map_or(0.0, |&(_, l)| l);
                (smallest.abs() > MAX_CLOCK_OFFSET_S).then_some(ClockWarning::OffsetBeyondBound(smallest))
            }
        };
        match warning {
            Some(w) if !self.warned => {
                self.warned = true;
                Some(w)
            }
            _ => None,
        }
    }

    /// The clock offset taken off every lag, seconds (estimated clocks only).
    pub fn offset_s(&self) -> Option<f64> {
        match self.clock {
            StampClock::Estimated => self.lags.front().map(|&(_, l)| l.clamp(-MAX_CLOCK_OFFSET_S, MAX_CLOCK_OFFSET_S)),
            _ => None,
        }
    }

    /// The age at `now_s` of the frame stamped `stamp_s`, or None where stamps cannot age a
    /// frame (an unsynchronised clock: frames are then aged from their arrival alone). A stamp
    /// from the future counts as that old: the clocks disagree and the frame cannot be trusted.
    pub fn age_s(&self, now_s: f64, stamp_s: f64) -> Option<f64> {
        let lag = now_s - stamp_s;
        match self.clock {
            StampClock::Unsynchronised => None,
            StampClock::System => Some(lag.abs()),
            StampClock::Estimated => Some((lag - self.offset_s().unwrap_or(0.0)).abs()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PERIOD_S: f64 = 0.1;
    const TIMEOUT_S: f64 = 0.15;

    /// Frames every period from t = 0, stamped `offset(t)` behind our clock, each aged when it
    /// arrives: returns the ages.
    fn ages(clock: StampClock, seconds: f64, lag: impl Fn(f64) -> f64) -> Vec<f64> {
        let mut a = FrameAge::new(clock);
        (0..(seconds / PERIOD_S) as usize)
            .map(|k| {
                let t = k as f64 * PERIOD_S;
                let stamp = t - lag(t);
                a.observe(t, stamp, TIMEOUT_S);
                a.age_s(t, stamp).unwrap()
            })
            .collect()
    }

    #[test]
    fn a_camera_clock_off_by_less_than_the_bound_is_learnt() {
        // 0.4 s behind, 20–40 ms of latency: ages are the latency's variation only.
        let jitter = |t: f64| 0.4 + 0.02 + 0.02 * (t * 7.0).sin().abs();
        let a = ages(StampClock::Estimated, 10.0, jitter);
        assert!(a.iter().all(|&x| x < TIMEOUT_S), "{a:?}");
        // Ahead of us by as much: the same.
        let a = ages(StampClock::Estimated, 10.0, |t| -0.4 + 0.02 * (t * 7.0).sin().abs());
        assert!(a.iter().all(|&x| x < TIMEOUT_S), "{a:?}");
        // On the system clock the same camera would look 0.4 s stale.
        let a = ages(StampClock::System, 10.0, jitter);
        assert!(a.iter().all(|&x| x > 0.4), "{a:?}");
    }

    #[test]
    fn an_offset_beyond_the_bound_leaves_every_frame_too_old() {
        let a = ages(StampClock::Estimated, 5.0, |_| 3.0);
        assert!(a.iter().all(|&x| (x - (3.0 - MAX_CLOCK_OFFSET_S)).abs() < 1e-9), "{a:?}");
        let mut f = FrameAge::new(StampClock::Estimated);
        assert!(matches!(f.observe(0.0, -3.0, TIMEOUT_S), Some(ClockWarning::OffsetBeyondBound(_))));
        assert_eq!(f.observe(0.1, -2.9, TIMEOUT_S), None, "one warning");
    }

    #[test]
    fn a_delay_that_appears_is_age_for_a_whole_window_then_absorbed() {
        // 0.2 s offset; from t = 10 s every frame is 1 s late (under the bound it is not:
        // 1.2 s lag > 0.5 s, so past the window the excess stays).
        let lag = |t: f64| if t < 10.0 { 0.2 } else { 1.2 };
        let a = ages(StampClock::Estimated, 60.0, lag);
        let at = |t: f64| a[(t / PERIOD_S).round() as usize];
        assert!(at(5.0) < 1e-9);
        assert!((at(12.0) - 1.0).abs() < 1e-9, "seen as 1 s old: {}", at(12.0));
        assert!((at(39.0) - 1.0).abs() < 1e-9, "still, within the window: {}", at(39.0));
        assert!((at(45.0) - 0.7).abs() < 1e-9, "past it, all but the bound: {}", at(45.0));
        // A small delay that appears (0.2 → 0.35 s) is age until the window forgets the 0.2.
        let a = ages(StampClock::Estimated, 60.0, |t| if t < 10.0 { 0.2 } else { 0.35 });
        let at = |t: f64| a[(t / PERIOD_S).round() as usize];
        assert!((at(20.0) - 0.15).abs() < 1e-9 && at(45.0) < 1e-9, "{} {}", at(20.0), at(45.0));
    }

    #[test]
    fn unsynchronised_stamps_age_nothing_and_system_stamps_from_the_future_are_old() {
        let f = FrameAge::new(StampClock::Unsynchronised);
        assert_eq!(f.age_s(10.0, 3.0), None);
        let mut f = FrameAge::new(StampClock::System);
        assert_eq!(f.observe(10.0, 11.0, TIMEOUT_S), Some(ClockWarning::Ahead(1.0)));
        assert_eq!(f.age_s(10.0, 11.0), Some(1.0));
        assert!((f.age_s(10.0, 9.95).unwrap() - 0.05).abs() < 1e-9);
    }
}

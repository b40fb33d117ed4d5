//! Fault injection for hardware-in-the-loop runs: what happens to each camera frame, as a pure
//! function of the frame's index and time, so that a faulted lock-step run reproduces.

use serde::{Deserialize, Serialize};
use slamnav_util::rng::SplitMix64;

/// How malformed messages are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum MalformedKind {
    /// Random bytes over the header (magic, version, sizes).
    Corrupt,
    /// A real frame cut short.
    Truncated,
    /// A real frame with more bytes after it than its header announces.
    Oversized,
    /// The three in turn.
    Mixed,
}

/// What a frozen camera sends while frozen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum FreezeKind {
    /// The last image before the window, again and again (content unchanged).
    #[default]
    Repeat,
    /// The last three images before the window in turn: the content changes every frame.
    Cycle,
    /// The last image with one pixel changing every frame.
    OnePixel,
}

/// Faults of one run (all off by default). Times are sim seconds from the first frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FaultConfig {
    /// Fraction of frames never published, drawn independently per frame.
    pub drop_rate: f64,
    /// Fixed delay before a frame is published, seconds (real-time pacing).
    pub delay_s: f64,
    /// Uniform ± jitter on top of the delay, seconds (real-time pacing).
    pub jitter_s: f64,
    /// A camera stall: no frames from `stall_at_s` for `stall_s`.
    pub stall_at_s: Option<f64>,
    pub stall_s: f64,
    /// A frozen camera: from `freeze_at_s` for `freeze_s` every frame carries the image of the
    /// last one before it, under a new stamp (a driver stuck on one frame).
    pub freeze_at_s: Option<f64>,
    pub freeze_s: f64,
    /// What the frozen camera sends: content checks see through `repeat` only.
    pub freeze_kind: FreezeKind,
    /// A burst of malformed messages in place of frames from `malformed_at_s`.
    pub malformed_at_s: Option<f64>,
    pub malformed_count: u32,
    /// Malformed messages sent per camera period while the burst lasts.
    pub malformed_per_period: u32,
    pub malformed_kind: MalformedKind,
    /// The publisher goes away (its zenoh session closes) at `restart_at_s` and comes back
    /// `restart_down_s` later, as a camera node that crashes and is restarted.
    pub restart_at_s: Option<f64>,
    pub restart_down_s: f64,
    /// Seed of the drop and jitter draws.
    pub seed: u64,
}

impl Default for FaultConfig {
    fn default() -> Self {
        Self {
            drop_rate: 0.0,
            delay_s: 0.0,
            jitter_s: 0.0,
            stall_at_s: None,
            stall_s: 0.0,
            freeze_at_s: None,
            freeze_s: 0.0,
            freeze_kind: FreezeKind::Repeat,
            malformed_at_s: None,
            malformed_count: 0,
            malformed_per_period: 50,
            malformed_kind: MalformedKind::Mixed,
            restart_at_s: None,
            restart_down_s: 1.0,
            seed: 0,
        }
    }
}

impl FaultConfig {
    pub fn validate(&self, file: &str) -> Result<(), String> {
        let bad = |k: &str, r: String| Err(format!("{file}: faults.{k}: {r}"));
        if !(0.0..=1.0).contains(&self.drop_rate) {
            return bad("drop_rate", format!("must be in [0, 1], got {}", self.drop_rate));
        }
        for (k, v) in [
            ("delay_s", self.delay_s),
            ("jitter_s", self.jitter_s),
            ("stall_s", self.stall_s),
            ("freeze_s", self.freeze_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(k, format!("must be ≥ 0 seconds, got {v}"));
            }
        }
        if self.jitter_s > self.delay_s {
            return bad(
                "jitter_s",
                format!("{} s exceeds delay_s ({} s): frames cannot arrive early", self.jitter_s, self.delay_s),
            );
        }
        if self.malformed_at_s.is_some() && self.malformed_per_period == 0 {
            return bad("malformed_per_period", "must be ≥ 1 with malformed_at_s".into());
        }
        if !(self.restart_down_s.is_finite() && self.restart_down_s >= 0.0) {
            return bad("restart_down_s", format!("must be ≥ 0 seconds, got {}", self.restart_down_s));
        }
        Ok(())
    }

    /// The window of a fault kind, [start, end) in sim seconds.
    fn window(at: Option<f64>, length_s: f64) -> Option<(f64, f64)> {
        at.map(|a| (a, a + length_s))
    }

    pub fn stall_window(&self) -> Option<(f64, f64)> {
        Self::window(self.stall_at_s, self.stall_s)
    }

    pub fn freeze_window(&self) -> Option<(f64, f64)> {
        Self::window(self.freeze_at_s, self.freeze_s)
    }

    /// Whether the frame taken at `time_s` repeats the last image (a frozen camera).
    pub fn frozen(&self, time_s: f64) -> bool {
        inside(self.freeze_window(), time_s)
    }

    pub fn restart_window(&self) -> Option<(f64, f64)> {
        Self::window(self.restart_at_s, self.restart_down_s)
    }

    /// The malformed burst's window, given the camera period.
    pub fn malformed_window(&self, period_s: f64) -> Option<(f64, f64)> {
        let periods = self.malformed_count.div_ceil(self.malformed_per_period.max(1));
        Self::window(self.malformed_at_s, f64::from(periods) * period_s)
    }
}

/// What happens to one camera period's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrameFate {
    /// Published after this many seconds (0 in lock-step).
    Publish {
        delay_s: f64,
    },
    Dropped,
    Stalled,
    /// The publisher is down.
    Down,
    /// This many malformed messages go out instead of the frame.
    Malformed(u32),
}

/// Draws each period's fate; deterministic for a config and a frame index.
pub struct FaultPlan {
    config: FaultConfig,
    period_s: f64,
    malformed_left: u32,
}

fn inside(w: Option<(f64, f64)>, t: f64) -> bool {
    w.is_some_and(|(a, b)| t >= a && t < b)
}

impl FaultPlan {
    pub fn new(config: FaultConfig, period_s: f64) -> Self {
        let malformed_left = config.malformed_count;
        Self { config, period_s, malformed_left }
    }

    pub fn config(&self) -> &FaultConfig {
        &self.config
    }

    /// The fate of frame `index`, taken at `time_s`. Call once per frame, in order.
    pub fn fate(&mut self, index: u64, time_s: f64) -> FrameFate {
        let c = &self.config;
        if inside(c.restart_window(), time_s) {
            return FrameFate::Down;
        }
        if inside(c.stall_window(), time_s) {
            return FrameFate::Stalled;
        }
        if c.malformed_at_s.is_some_and(|a| time_s >= a) && self.malformed_left > 0 {
            let n = self.malformed_left.min(c.malformed_per_period);
            self.malformed_left -= n;
            return FrameFate::Malformed(n);
        }
        let mut rng = SplitMix64::derive(c.seed, index);
        if c.drop_rate > 0.0 && rng.uniform(0.0, 1.0) < c.drop_rate {
            return FrameFate::Dropped;
        }
        let jitter = if c.jitter_s > 0.0 { rng.uniform(-c.jitter_s, c.jitter_s) } else { 0.0 };
        FrameFate::Publish { delay_s: (c.delay_s + jitter).max(0.0) }
    }

    pub fn period_s(&self) -> f64 {
        self.period_s
    }
}

/// The `i`-th malformed message of a burst, made from a real encoded frame.
pub fn malformed_message(kind: MalformedKind, i: u32, frame: &[u8], seed: u64) -> Vec<u8> {
    let kind = match kind {
        MalformedKind::Mixed => {
            [MalformedKind::Corrupt, MalformedKind::Truncated, MalformedKind::Oversized][i as usize % 3]
        }
        k => k,
    };
    let mut rng = SplitMix64::derive(seed, 0xBAD0_0000 + u64::from(i));
    match kind {
        MalformedKind::Corrupt => {
            let mut m = frame.to_vec();
            // The magic is the first four bytes: overwrite them, and then some header bytes.
            for b in m.iter_mut().take(4) {
                *b ^= 0xA5;
            }
            for b in m.iter_mut().skip(4).take(12) {
                *b = (rng.next_u64() & 0xFF) as u8;
            }
            m
        }
        MalformedKind::Truncated => {
            let keep = (rng.uniform(0.0, 1.0) * frame.len() as f64) as usize;
            frame[..keep.min(frame.len().saturating_sub(1))].to_vec()
        }
        MalformedKind::Oversized | MalformedKind::Mixed => {
            // A well-formed header with more payload than the size it announces.
            let mut m = frame.to_vec();
            m.extend(std::iter::repeat_n(0u8, OVERSIZE_EXTRA_BYTES));
            m
        }
    }
}

/// Bytes beyond the announced payload in an oversized message.
const OVERSIZE_EXTRA_BYTES: usize = 4096;

#[cfg(test)]
mod tests {
    use super::*;
    use slamnav_runtime::io::wire;

    #[test]
    fn drops_are_seeded_and_near_the_rate() {
        let c = FaultConfig { drop_rate: 0.2, seed: 7, ..Default::default() };
        let fates = |c: &FaultConfig| {
            let mut p = FaultPlan::new(c.clone(), 0.1);
            (0..5000).map(|k| p.fate(k, k as f64 * 0.1)).collect::<Vec<_>>()
        };
        let a = fates(&c);
        assert_eq!(a, fates(&c));
        let dropped = a.iter().filter(|f| **f == FrameFate::Dropped).count() as f64 / 5000.0;
        assert!((dropped - 0.2).abs() < 0.02, "{dropped}");
    }

    #[test]
    fn windows_and_bursts() {
        let c = FaultConfig {
            stall_at_s: Some(1.0),
            stall_s: 0.5,
            malformed_at_s: Some(2.0),
            malformed_count: 120,
            malformed_per_period: 50,
            ..Default::default()
        };
        let mut p = FaultPlan::new(c.clone(), 0.1);
        let fates: Vec<_> = (0..40).map(|k| p.fate(k, k as f64 * 0.1)).collect();
        assert_eq!(fates[9], FrameFate::Publish { delay_s: 0.0 });
        assert!(fates[10..15].iter().all(|f| *f == FrameFate::Stalled));
        assert_eq!(fates[15], FrameFate::Publish { delay_s: 0.0 });
        assert_eq!(&fates[20..23], &[FrameFate::Malformed(50), FrameFate::Malformed(50), FrameFate::Malformed(20)]);
        assert_eq!(fates[23], FrameFate::Publish { delay_s: 0.0 });
        let (a, b) = c.malformed_window(0.1).unwrap();
        assert!((a - 2.0).abs() < 1e-12 && (b - 2.3).abs() < 1e-9);
    }

    #[test]
    fn a_freeze_covers_its_window_and_does_not_withhold_frames() {
        let c = FaultConfig { freeze_at_s: Some(1.0), freeze_s: 0.5, ..Default::default() };
        let frozen: Vec<bool> = (0..20).map(|k| c.frozen(k as f64 * 0.1)).collect();
        assert!(!frozen[9] && frozen[10..15].iter().all(|f| *f) && !frozen[15], "{frozen:?}");
        // A frozen frame still goes out.
        let mut p = FaultPlan::new(c, 0.1);
        assert!((0..20).all(|k| p.fate(k, k as f64 * 0.1) == FrameFate::Publish { delay_s: 0.0 }));
    }

    #[test]
    fn every_malformed_kind_is_refused_by_the_runtime_decoder() {
        let (w, h) = (8u32, 4u32);
        let n = (w * h) as usize;
        let frame = wire::encode_rgbd(&wire::rgbd_header(5, w, h, 0), &vec![9; n], &vec![1000; n]).unwrap();
        assert!(wire::check_rgbd(&frame, w, h).is_ok());
        for i in 0..300 {
            let m = malformed_message(MalformedKind::Mixed, i, &frame, 3);
            assert!(wire::check_rgbd(&m, w, h).is_err(), "message {i} passed");
        }
    }

    #[test]
    fn bad_configs_name_the_field() {
        let e = FaultConfig { drop_rate: 1.5, ..Default::default() }.validate("f.toml").unwrap_err();
        assert!(e.contains("faults.drop_rate"), "{e}");
        let e = FaultConfig { delay_s: 0.01, jitter_s: 0.02, ..Default::default() }.validate("f.toml").unwrap_err();
        assert!(e.contains("faults.jitter_s"), "{e}");
    }
}

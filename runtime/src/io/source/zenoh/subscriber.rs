//! `RgbdFrame`s over zenoh: the newest well-formed frame, malformed ones counted.

use crate::io::IoError;
use crate::io::wire;
use crate::io::zenoh::unavailable;
use crate::io::{CameraSource, Frame, StampClock};
use std::borrow::Cow;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// What the subscriber callback hands to the loop: the newest well-formed frame.
#[derive(Default)]
struct Inbox {
    latest: Option<zenoh::bytes::ZBytes>,
}

struct Shared {
    inbox: Mutex<Inbox>,
    arrived: Condvar,
    /// Every malformed message, counted as it arrives (a ring buffer would overwrite some
    /// unseen, and the count is what tells an operator that a camera node is misbehaving).
    malformed: AtomicU64,
}

/// Subscribes to `RgbdFrame`s, keeps only the newest well-formed one, and counts malformed
/// ones. A frame whose timestamp equals the last one used (a re-sent frame) is skipped.
pub struct ZenohCamera {
    _subscriber: zenoh::pubsub::Subscriber<()>,
    shared: Arc<Shared>,
    width: u32,
    height: u32,
    depth_units_per_m: f64,
    last_timestamp_ns: Option<u64>,
    gray: Vec<u8>,
    clock: StampClock,
}

impl ZenohCamera {
    pub fn new(
        session: &zenoh::Session,
        key: &str,
        width: u32,
        height: u32,
        depth_units_per_m: f64,
    ) -> Result<Self, IoError> {
        let shared = Arc::new(Shared {
            inbox: Mutex::new(Inbox::default()),
            arrived: Condvar::new(),
            malformed: AtomicU64::new(0),
        });
        let cb = Arc::clone(&shared);
        let subscriber = session
            .declare_subscriber(key.to_string())
            .callback(move |sample| {
                let payload = sample.payload();
                let bytes = payload.to_bytes();
                if wire::check_rgbd(&bytes, width, height).is_err() {
                    cb.malformed.fetch_add(1, Ordering::Relaxed);
                    return;
                }
                // A payload that arrived in fragments was just joined into one buffer: keep that
                // buffer, so that decoding borrows it instead of joining the fragments again.
                let latest = match bytes {
                    Cow::Borrowed(_) => payload.clone(),
                    Cow::Owned(joined) => zenoh::bytes::ZBytes::from(joined),
                };
                if let Ok(mut inbox) = cb.inbox.lock() {
                    inbox.latest = Some(latest);
                    cb.arrived.notify_all();
                }
            })
            .wait()
            .map_err(|e| unavailable(&format!("zenoh key {key}"), e))?;
        Ok(Self {
            _subscriber: subscriber,
            shared,
            width,
            height,
            depth_units_per_m,
            last_timestamp_ns: None,
            gray: vec![0; (width * height) as usize],
            clock: StampClock::System,
        })
    }

    /// What the frames' `timestamp_ns` are measured on: capture times on a clock synchronised
    /// with ours (Unix time; the default), or on a clock of their own.
    pub fn set_stamp_clock(&mut self, clock: StampClock) {
        self.clock = clock;
    }

    fn take(&mut self, bytes: Option<zenoh::bytes::ZBytes>, frame: &mut Frame) -> bool {
        let Some(bytes) = bytes else { return false };
        let decoded = wire::decode_rgbd(
            &bytes.to_bytes(),
            self.width,
            self.height,
            self.depth_units_per_m,
            &mut self.gray,
            &mut frame.depth_m,
        );
        match decoded {
            Ok(h) if Some(h.timestamp_ns) != self.last_timestamp_ns => {
                self.last_timestamp_ns = Some(h.timestamp_ns);
                frame.gray.data.copy_from_slice(&self.gray);
                frame.set_stamp_ns(h.timestamp_ns);
                true
            }
            Ok(_) => false,
            Err(_) => {
                self.shared.malformed.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    fn poisoned() -> IoError {
        IoError::Unavailable { what: "zenoh camera".into(), reason: "subscriber state poisoned".into() }
    }
}

impl CameraSource for ZenohCamera {
    fn next_frame(&mut self, frame: &mut Frame) -> Result<bool, IoError> {
        let bytes = self.shared.inbox.lock().map_err(|_| Self::poisoned())?.latest.take();
        Ok(self.take(bytes, frame))
    }

    fn waits_for_frames(&self) -> bool {
        true
    }

    fn wait_frame(&mut self, frame: &mut Frame, timeout: Duration) -> Result<bool, IoError> {
        let deadline = Instant::now() + timeout;
        loop {
            let bytes = {
                let mut inbox = self.shared.inbox.lock().map_err(|_| Self::poisoned())?;
                while inbox.latest.is_none() {
                    let left = deadline.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        return Ok(false);
                    }
                    inbox = self.shared.arrived.wait_timeout(inbox, left).map_err(|_| Self::poisoned())?.0;
                }
                inbox.latest.take()
            };
            if self.take(bytes, frame) {
                return Ok(true);
            }
        }
    }

    fn dropped(&self) -> u64 {
        self.shared.malformed.load(Ordering::Relaxed)
    }

    fn stamp_clock(&self) -> StampClock {
        self.clock
    }
}

//! The ROS 2 camera's subscribers (crate feature `zenoh`): colour and depth `sensor_msgs/Image`
//! paired by stamp and the colour camera's `sensor_msgs/CameraInfo`, every refused message
//! counted by reason.

use crate::io::ros2::{self, Graph, after_last};
use crate::io::wire;
use crate::io::{CameraSource, Frame, IoError, RejectCounts, StampClock};
use std::borrow::Cow;
use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

fn unavailable(what: &str, e: impl std::fmt::Display) -> IoError {
    IoError::Unavailable { what: what.into(), reason: e.to_string() }
}

fn poisoned(what: &str) -> IoError {
    IoError::Unavailable { what: what.into(), reason: "subscriber state poisoned".into() }
}

/// Images kept per role while waiting for a partner (a camera at 30 Hz, a loop at 10 Hz).
const PAIR_QUEUE: usize = 6;

/// A received image, checked against the calibration, waiting to be paired.
struct Pending {
    stamp_s: f64,
    /// The header stamp exactly (0 for a stamp before 1970), echoed on the outputs.
    stamp_ns: u64,
    bytes: zenoh::bytes::ZBytes,
    /// An image of the other role within the tolerance has been seen (the pair may be
    /// superseded, but neither image is unpaired).
    partnered: bool,
}

#[derive(Default)]
struct Inbox {
    colour: VecDeque<Pending>,
    depth: VecDeque<Pending>,
    info: Option<ros2::CameraInfo>,
    /// Stamp of the last frame handed to the loop.
    last_used_s: Option<f64>,
    counts: RejectCounts,
}

impl Inbox {
    fn queue(&mut self, in_depth: bool) -> &mut VecDeque<Pending> {
        if in_depth { &mut self.depth } else { &mut self.colour }
    }

    /// Removes the oldest image of a role, counting it when it never had a partner.
    fn evict_front(&mut self, in_depth: bool) {
        if let Some(p) = self.queue(in_depth).pop_front()
            && !p.partnered
        {
            self.counts.unpaired += 1;
        }
    }

    /// Drops images older than `before_s` (superseded by a newer pair).
    fn drop_older(&mut self, before_s: f64) {
        for in_depth in [false, true] {
            while self.queue(in_depth).front().is_some_and(|p| p.stamp_s < before_s) {
                self.evict_front(in_depth);
            }
        }
    }

    /// Queues a checked image in stamp order, marking partners in the other role, and evicts
    /// the oldest when full.
    fn push(&mut self, in_depth: bool, mut image: Pending, tolerance_s: f64) {
        if !after_last(self.last_used_s, image.stamp_s) {
            self.counts.stale += 1;
            return;
        }
        for other in self.queue(!in_depth).iter_mut() {
            if (other.stamp_s - image.stamp_s).abs() <= tolerance_s {
                other.partnered = true;
                image.partnered = true;
            }
        }
        let q = self.queue(in_depth);
        let at = q.iter().position(|p| p.stamp_s > image.stamp_s).unwrap_or(q.len());
        q.insert(at, image);
        if self.queue(in_depth).len() > PAIR_QUEUE {
            self.evict_front(in_depth);
        }
    }

    /// The newest colour/depth pair within the tolerance, taken out of the queues with
    /// everything older.
    fn take_pair(&mut self, tolerance_s: f64) -> Option<(Pending, Pending)> {
        let (ci, di) = self.colour.iter().enumerate().rev().find_map(|(ci, c)| {
            let di = self.depth.iter().enumerate().rev().find(|(_, d)| (d.stamp_s - c.stamp_s).abs() <= tolerance_s)?.0;
            Some((ci, di))
        })?;
        let colour = self.colour.remove(ci)?;
        let depth = self.depth.remove(di)?;
        self.last_used_s = Some(colour.stamp_s);
        self.drop_older(colour.stamp_s.max(depth.stamp_s));
        Some((colour, depth))
    }
}

struct Shared {
    inbox: Mutex<Inbox>,
    arrived: Condvar,
}

/// Keeps a payload that arrived in fragments joined, so that decoding borrows it.
fn contiguous(payload: &zenoh::bytes::ZBytes) -> zenoh::bytes::ZBytes {
    match payload.to_bytes() {
        Cow::Borrowed(_) => payload.clone(),
        Cow::Owned(joined) => zenoh::bytes::ZBytes::from(joined),
    }
}

/// What a ROS 2 camera source needs to know.
#[derive(Debug, Clone, PartialEq)]
pub struct Ros2CameraTopics {
    pub colour: String,
    pub depth: String,
    pub info: String,
    pub pair_tolerance_s: f64,
    pub baseline_m: f64,
    /// What the image stamps are measured on.
    pub clock: StampClock,
}

/// A ROS 2 RGB-D camera: colour and depth `sensor_msgs/Image` paired by stamp (approximate
/// time, as `message_filters` pairs them) and the colour camera's `sensor_msgs/CameraInfo`.
/// Every refused message is counted by reason; none reaches the tracker.
pub struct Ros2Camera {
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    shared: Arc<Shared>,
    topics: Ros2CameraTopics,
    camera: Option<slamnav_slam::PinholeCamera>,
}

impl Ros2Camera {
    pub fn new(session: &zenoh::Session, graph: &Graph, topics: Ros2CameraTopics) -> Result<Self, IoError> {
        let shared = Arc::new(Shared { inbox: Mutex::new(Inbox::default()), arrived: Condvar::new() });
        let key = |topic: &str, ty| graph.subscribe_key(topic, ty);
        let declare = |key: String, f: Box<dyn Fn(zenoh::sample::Sample) + Send + Sync>| {
            session
                .declare_subscriber(key.clone())
                .callback(f)
                .wait()
                .map_err(|e| unavailable(&format!("zenoh key {key}"), e))
        };
        let tolerance = topics.pair_tolerance_s;
        let mut subscribers = Vec::new();
        for in_depth in [false, true] {
            let cb = Arc::clone(&shared);
            let topic = if in_depth { &topics.depth } else { &topics.colour };
            subscribers.push(declare(
                key(topic, ros2::IMAGE),
                Box::new(move |sample| {
                    let bytes = contiguous(sample.payload());
                    let Ok(mut inbox) = cb.inbox.lock() else { return };
                    let Some((w, h)) = inbox.info.as_ref().map(|i| (i.width, i.height)) else {
                        // Until the calibration arrives, images cannot be checked or used.
                        return;
                    };
                    let checked = {
                        let raw = bytes.to_bytes();
                        ros2::parse_image(&raw).and_then(|img| {
                            if in_depth {
                                ros2::check_depth(&img, w, h)?;
                            } else {
                                ros2::check_colour(&img, w, h)?;
                            }
                            Ok((img.stamp_s(), ros2::stamp_ns_since_epoch(img.stamp)))
                        })
                    };
                    match checked {
                        Ok((stamp_s, stamp_ns)) => {
                            inbox.push(in_depth, Pending { stamp_s, stamp_ns, bytes, partnered: false }, tolerance);
                            cb.arrived.notify_all();
                        }
                        Err(r) => inbox.counts.add(r),
                    }
                }),
            )?);
        }
        let cb = Arc::clone(&shared);
        let info_topic = topics.info.clone();
        subscribers.push(declare(
            key(&topics.info, ros2::CAMERA_INFO),
            Box::new(move |sample| {
                let Ok(mut inbox) = cb.inbox.lock() else { return };
                match wire::from_cdr::<ros2::CameraInfo>(&sample.payload().to_bytes()) {
                    // The first calibration is kept: a camera whose calibration changes while
                    // SLAM runs on it would silently corrupt the map.
                    Ok(info) => match &inbox.info {
                        None => {
                            inbox.info = Some(info);
                            cb.arrived.notify_all();
                        }
                        Some(kept) if kept.same_calibration(&info) => {}
                        Some(kept) => {
                            if inbox.counts.calibration_changed == 0 {
                                tracing::warn!(
                                    topic = %info_topic,
                                    kept = ?(kept.width, kept.height, kept.k),
                                    received = ?(info.width, info.height, info.k),
                                    "camera calibration changed while running: ignored, SLAM keeps the first (restart to use the new one)"
                                );
                            }
                            inbox.counts.calibration_changed += 1;
                        }
                    },
                    Err(_) => inbox.counts.malformed += 1,
                }
            }),
        )?);
        Ok(Self { _subscribers: subscribers, shared, topics, camera: None })
    }

    /// Waits for the camera's calibration and returns it as SLAM's camera, or why it cannot be
    /// used. `keep_safe` runs every `tick` while waiting (the caller commands zero).
    pub fn wait_calibration(
        &mut self,
        timeout: Duration,
        tick: Duration,
        mut keep_safe: impl FnMut() -> Result<(), IoError>,
    ) -> Result<slamnav_slam::PinholeCamera, IoError> {
        let what = format!("camera info on '{}'", self.topics.info);
        let deadline = Instant::now() + timeout;
        loop {
            let info = {
                let inbox = self.shared.inbox.lock().map_err(|_| poisoned(&what))?;
                let left = deadline.saturating_duration_since(Instant::now());
                if inbox.info.is_none() && !left.is_zero() {
                    let (inbox, _) =
                        self.shared.arrived.wait_timeout(inbox, tick.min(left)).map_err(|_| poisoned(&what))?;
                    inbox.info.clone()
                } else {
                    inbox.info.clone()
                }
            };
            if let Some(info) = info {
                let camera = info
                    .pinhole(self.topics.baseline_m)
                    .map_err(|reason| IoError::Unavailable { what: what.clone(), reason })?;
                self.camera = Some(camera);
                return Ok(camera);
            }
            if Instant::now() >= deadline {
                return Err(IoError::Unavailable {
                    what,
                    reason: format!("none within {} s: is the camera driver running?", timeout.as_secs_f64()),
                });
            }
            keep_safe()?;
        }
    }

    fn take(&mut self, frame: &mut Frame) -> Result<bool, IoError> {
        let pair =
            self.shared.inbox.lock().map_err(|_| poisoned("ros2 camera"))?.take_pair(self.topics.pair_tolerance_s);
        let Some((colour, depth)) = pair else { return Ok(false) };
        let (w, h) = (frame.width() as u32, frame.height() as u32);
        // Both were checked on arrival against the calibration, so conversion cannot fail on
        // layout; a failure here means the frame is not this calibration's size.
        let (colour_raw, depth_raw) = (colour.bytes.to_bytes(), depth.bytes.to_bytes());
        let converted = ros2::parse_image(&colour_raw)
            .and_then(|img| ros2::colour_to_gray(&img, w, h, &mut frame.gray.data))
            .and_then(|()| ros2::parse_image(&depth_raw))
            .and_then(|img| ros2::depth_to_metres(&img, w, h, &mut frame.depth_m));
        match converted {
            Ok(()) => {
                frame.timestamp_s = colour.stamp_s;
                frame.stamp_ns = colour.stamp_ns;
                Ok(true)
            }
            Err(r) => {
                self.shared.inbox.lock().map_err(|_| poisoned("ros2 camera"))?.counts.add(r);
                Ok(false)
            }
        }
    }
}

impl CameraSource for Ros2Camera {
    fn next_frame(&mut self, frame: &mut Frame) -> Result<bool, IoError> {
        self.take(frame)
    }

    fn waits_for_frames(&self) -> bool {
        true
    }

    fn wait_frame(&mut self, frame: &mut Frame, timeout: Duration) -> Result<bool, IoError> {
        let deadline = Instant::now() + timeout;
        loop {
            if self.take(frame)? {
                return Ok(true);
            }
            let inbox = self.shared.inbox.lock().map_err(|_| poisoned("ros2 camera"))?;
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(false);
            }
            drop(self.shared.arrived.wait_timeout(inbox, left).map_err(|_| poisoned("ros2 camera"))?);
        }
    }

    fn dropped(&self) -> u64 {
        self.rejects().total()
    }

    fn rejects(&self) -> RejectCounts {
        self.shared.inbox.lock().map(|i| i.counts).unwrap_or_default()
    }

    fn stamp_clock(&self) -> StampClock {
        self.topics.clock
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pending(stamp_s: f64) -> Pending {
        Pending { stamp_s, stamp_ns: 0, bytes: zenoh::bytes::ZBytes::from(vec![0u8]), partnered: false }
    }

    /// One pair stamped a day ahead, then normal pairs: the outlier is used once (the loop
    /// finds it stale by its age) and the normal pairs after it are used, not counted stale.
    #[test]
    fn one_image_stamped_far_ahead_does_not_make_the_later_ones_stale() {
        let tol = 0.02;
        let mut inbox = Inbox::default();
        let day = 86_400.0;
        for t in [10.0, 10.0 + day, 10.1, 10.2] {
            inbox.push(false, pending(t), tol);
            inbox.push(true, pending(t + 0.001), tol);
            assert_eq!(inbox.take_pair(tol).map(|(c, _)| c.stamp_s), Some(t), "the pair at {t}");
        }
        assert_eq!(inbox.counts.stale, 0);
        // A late image within the second is still stale.
        inbox.push(false, pending(10.15), tol);
        assert_eq!(inbox.counts.stale, 1);
        assert!(after_last(None, 0.0) && after_last(Some(1.0), 1.5) && !after_last(Some(1.0), 0.5));
    }

    #[test]
    fn images_pair_by_stamp_and_the_unpaired_and_stale_are_counted() {
        let tol = 0.02;
        let mut inbox = Inbox::default();
        inbox.push(false, pending(1.00), tol);
        assert!(inbox.take_pair(tol).is_none(), "no depth yet");
        inbox.push(true, pending(1.005), tol);
        inbox.push(false, pending(1.10), tol);
        inbox.push(true, pending(1.20), tol);
        let (c, d) = inbox.take_pair(tol).unwrap();
        assert_eq!((c.stamp_s, d.stamp_s), (1.00, 1.005), "the only pair within 20 ms");
        // Colour 1.10 and depth 1.20 have no partner; a pair at 1.30 supersedes them.
        inbox.push(false, pending(1.30), tol);
        inbox.push(true, pending(1.31), tol);
        let (c, _) = inbox.take_pair(tol).unwrap();
        assert_eq!(c.stamp_s, 1.30);
        assert_eq!(inbox.counts.unpaired, 2);
        inbox.push(false, pending(1.25), tol);
        assert_eq!(inbox.counts.stale, 1, "older than the frame already used");
        assert!(inbox.colour.is_empty() && inbox.depth.is_empty());
        // Pairs superseded by a newer pair are not unpaired.
        for t in [2.0, 2.1, 2.2] {
            inbox.push(false, pending(t), tol);
            inbox.push(true, pending(t + 0.001), tol);
        }
        assert_eq!(inbox.take_pair(tol).unwrap().0.stamp_s, 2.2);
        assert_eq!(inbox.counts.unpaired, 2, "two superseded pairs dropped, none counted");
    }

    #[test]
    fn a_full_queue_evicts_its_oldest() {
        let tol = 0.02;
        let mut inbox = Inbox::default();
        for i in 0..PAIR_QUEUE + 2 {
            inbox.push(false, pending(i as f64), tol);
        }
        assert_eq!(inbox.colour.len(), PAIR_QUEUE);
        assert_eq!(inbox.counts.unpaired, 2);
    }
}

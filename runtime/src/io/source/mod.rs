//! Camera sources: where frames come from (the embedded simulator, zenoh, ROS 2, a TUM folder).
//! Each hands the loop the newest well-formed frame and counts what it refused.

pub mod crop;
pub mod tum;
#[cfg(feature = "zenoh")]
pub mod zenoh;

use super::IoError;
pub use crate::messages::{RejectCounts, StampClock};
use slamnav_slam::image::GrayImage;

/// One RGB-D frame in the form the pipeline takes (reused between periods).
#[derive(Debug, Clone)]
pub struct Frame {
    /// Capture time, seconds (the source's clock): what SLAM and the frame-age checks use.
    pub timestamp_s: f64,
    /// The same capture time in integer nanoseconds, exactly as the source stamped it: what
    /// outgoing messages echo, because ROS 2 tools match stamps for equality (an ExactTime
    /// synchroniser, a tf lookup at an image's stamp) and seconds as f64 do not round-trip.
    pub stamp_ns: u64,
    pub gray: GrayImage,
    /// Depth in metres, 0 where invalid.
    pub depth_m: Vec<f32>,
}

impl Frame {
    pub fn new(width: usize, height: usize) -> Self {
        Self { timestamp_s: 0.0, stamp_ns: 0, gray: GrayImage::new(width, height), depth_m: vec![0.0; width * height] }
    }

    /// Stamps the frame from a source that stamps in nanoseconds (zenoh RgbdFrames, ROS 2
    /// headers): the seconds are computed from them (`ns × 1e-9`), so both camera paths give
    /// SLAM the same seconds for the same capture time.
    pub fn set_stamp_ns(&mut self, stamp_ns: u64) {
        self.stamp_ns = stamp_ns;
        self.timestamp_s = stamp_ns as f64 * 1e-9;
    }

    /// Stamps the frame from a source that stamps in seconds (a TUM list, the simulator's
    /// clock): the nanoseconds are the nearest to them (0 for a negative time).
    pub fn set_stamp_s(&mut self, timestamp_s: f64) {
        self.timestamp_s = timestamp_s;
        self.stamp_ns = seconds_to_ns(timestamp_s);
    }

    pub fn width(&self) -> usize {
        self.gray.width
    }

    pub fn height(&self) -> usize {
        self.gray.height
    }
}

/// The nearest whole nanosecond to a time in seconds; 0 for negative or non-finite times (the
/// sources' clocks start at 0), saturating past the year 2554.
pub fn seconds_to_ns(seconds: f64) -> u64 {
    const NS_PER_S: f64 = 1e9;
    if seconds.is_finite() && seconds > 0.0 { (seconds * NS_PER_S).round() as u64 } else { 0 }
}

/// A camera: hands over the newest frame, if one arrived since the last call.
pub trait CameraSource {
    /// Writes the newest frame into `frame` and returns true, or returns false when no new
    /// frame arrived. Malformed input is counted and dropped by the source, never returned.
    fn next_frame(&mut self, frame: &mut Frame) -> Result<bool, IoError>;
    /// Like `next_frame`, but waits up to `timeout` for a frame to arrive (lock-step with a
    /// camera across a network). Sources that always have a frame ready return at once.
    fn wait_frame(&mut self, frame: &mut Frame, _timeout: std::time::Duration) -> Result<bool, IoError> {
        self.next_frame(frame)
    }
    /// Whether `wait_frame` blocks until a frame or the timeout (network sources), rather than
    /// answering at once: only such a wait is cut into slices that a signal can end.
    fn waits_for_frames(&self) -> bool {
        false
    }
    /// Messages dropped as malformed (wrong size, version, …) so far.
    fn dropped(&self) -> u64 {
        0
    }
    /// The same by reason (sources that tell reasons apart override this).
    fn rejects(&self) -> RejectCounts {
        RejectCounts { malformed: self.dropped(), ..RejectCounts::default() }
    }
    /// What the frame timestamps are measured on. With capture times on the system clock (Unix
    /// time, as ROS 2 drivers stamp images on a robot whose clocks are synchronised) or on a
    /// clock whose offset can be estimated, the loop ages a frame from its capture, so that
    /// frames that arrive regularly but late still stop the robot. Sources with a clock of their
    /// own (a dataset's, the simulator's) are aged from arrival.
    fn stamp_clock(&self) -> StampClock {
        StampClock::Unsynchronised
    }
}

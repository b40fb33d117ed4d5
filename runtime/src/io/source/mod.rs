//! Camera sources: where frames come from (the embedded simulator, zenoh, ROS 2, a TUM folder).
//! Each hands the loop the newest well-formed frame and counts what it refused.
//!
//! Each kind is one module owning its `[camera]` section (a `…CameraConfig` read by
//! `config::CameraSourceConfig`, where the kinds are listed), its checks, what
//! `--check-config` can know without opening it, and its opening: [`SourceKind`].

pub mod crop;
pub mod ros2;
pub mod sim;
pub mod tum;
pub mod zenoh;

use super::{DriveSink, Edges, GroundTruth, Invalid, IoError};
pub use crate::messages::{RejectCounts, StampClock};
use nalgebra::Isometry3;
use slamnav_slam::PinholeCamera;
use slamnav_slam::image::GrayImage;

/// What the rest of the config says that a camera section's checks may depend on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionContext {
    /// `loop.period_s`.
    pub period_s: f64,
}

/// A kind of camera source, as its config section describes it.
pub trait SourceKind {
    /// The section's own checks; keys relative to `[camera]`.
    fn validate(&self, ctx: &SectionContext) -> Result<(), Invalid>;
    /// Resolves relative paths in the section against the config file's folder.
    fn resolve_paths(&mut self, _base: &std::path::Path) {}
    /// A simulated camera (the embedded simulator, a dataset): it waits for the loop, so
    /// lock-step pacing may wait on it.
    fn simulated(&self) -> bool {
        false
    }
    /// It subscribes over zenoh (the config needs a `[zenoh]` section).
    fn uses_zenoh(&self) -> bool {
        false
    }
    /// It is a whole robot and drives its own (the embedded simulator: `drive.sink = "sim"`).
    fn brings_its_drive(&self) -> bool {
        false
    }
    /// The camera model, as far as it is known without opening the camera (what
    /// `--check-config` checks the policy against): `None` when it arrives with the data (a
    /// ROS 2 CameraInfo). An error for a source this binary cannot open (a crate feature not
    /// built), a world that does not load, a dataset that does not open.
    fn model_before_opening(&self) -> Result<Option<PinholeCamera>, IoError>;
    /// Opens the source. `drive` is the sink the run will command: a source that waits before
    /// the run (for a calibration) commands zero on it meanwhile.
    fn open(&self, edges: &mut Edges, drive: Option<&mut dyn DriveSink>) -> Result<OpenedCamera, IoError>;
}

/// An opened camera source and what the run needs of it.
pub struct OpenedCamera {
    pub source: Box<dyn CameraSource>,
    /// The camera as SLAM uses it.
    pub model: PinholeCamera,
    pub robot_from_camera: Isometry3<f64>,
    /// The robot's own drive, for a source that is a whole robot (the embedded simulator).
    pub drive: Option<Box<dyn DriveSink>>,
    /// The true pose, where it is known (the simulator).
    pub truth: Option<Box<dyn GroundTruth>>,
    /// One line for the operator on what was opened.
    pub description: String,
}

/// The image sides a configured camera may have, pixels: from the smallest on which a keypoint
/// fits the extractor's border to the largest SLAM accepts.
pub const CAMERA_SIDES_PX: std::ops::RangeInclusive<u32> =
    MIN_CAMERA_SIDE_PX..=*slamnav_slam::camera::IMAGE_SIDE_PX.end();

/// The smallest camera side a config may give, pixels: below it no keypoint fits the
/// extractor's border.
pub const MIN_CAMERA_SIDE_PX: u32 = 16;

/// Checks the camera's mount keys.
pub(crate) fn check_mount(mount: &Mount) -> Result<(), Invalid> {
    super::positive("mount.height_m", mount.height_m)?;
    if !mount.forward_m.is_finite() {
        return Err(Invalid::new("mount.forward_m", format!("must be a finite number, got {}", mount.forward_m)));
    }
    Ok(())
}

/// Where the camera sits on the robot (level, looking forward).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mount {
    pub height_m: f64,
    #[serde(default)]
    pub forward_m: f64,
}

impl Mount {
    /// `robot_from_camera` for an optical frame (x right, y down, z forward).
    pub fn robot_from_camera(&self) -> Isometry3<f64> {
        let r = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
            0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
        ));
        Isometry3::from_parts(
            nalgebra::Translation3::new(self.forward_m, 0.0, self.height_m),
            nalgebra::UnitQuaternion::from_rotation_matrix(&r),
        )
    }
}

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

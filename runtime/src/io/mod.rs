//! The runtime's edges: where frames come from and where drive commands go, each behind one
//! trait so that the control loop is the same on the robot, in the embedded simulator and in
//! hardware-in-the-loop tests.

pub mod can;
pub mod log;
#[cfg(feature = "sim")]
pub mod sim;
pub mod tum;
pub mod wire;
#[cfg(feature = "zenoh")]
pub mod zenoh;

use crate::control::governor::{DriveCommand, StopReason};
use crate::slam::image::GrayImage;
use nalgebra::Isometry2;

#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("{what}: {reason}")]
    Unavailable { what: String, reason: String },
    #[error("{what}: the source has ended")]
    Ended { what: String },
}

/// One RGB-D frame in the form the pipeline takes (reused between periods).
#[derive(Debug, Clone)]
pub struct Frame {
    /// Capture time, seconds (the source's clock).
    pub timestamp_s: f64,
    pub gray: GrayImage,
    /// Depth in metres, 0 where invalid.
    pub depth_m: Vec<f32>,
}

impl Frame {
    pub fn new(width: usize, height: usize) -> Self {
        Self { timestamp_s: 0.0, gray: GrayImage::new(width, height), depth_m: vec![0.0; width * height] }
    }

    pub fn width(&self) -> usize {
        self.gray.width
    }

    pub fn height(&self) -> usize {
        self.gray.height
    }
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
    /// Messages dropped as malformed (wrong size, version, …) so far.
    fn dropped(&self) -> u64 {
        0
    }
}

/// Where commands go. Called every period, zero commands included (motor-side watchdogs stop
/// the wheels when commands stop).
pub trait DriveSink {
    fn send(&mut self, command: DriveCommand, stop: Option<StopReason>) -> Result<(), IoError>;
    /// Called after `send` every period with the runtime's state (sinks with a heartbeat
    /// message send it here).
    fn heartbeat(&mut self, _beat: &Heartbeat) -> Result<(), IoError> {
        Ok(())
    }
}

/// The runtime's state for heartbeat messages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Heartbeat {
    /// Periods since the start, this one included.
    pub period: u64,
    pub tracking: crate::slam::TrackingState,
    pub tracked_points: usize,
    /// SLAM's robot pose in the map (start-pose) frame [x m, y m, yaw rad], when known.
    pub pose: Option<[f64; 3]>,
    /// Capture time of the newest frame used, seconds (the camera's clock).
    pub frame_timestamp_s: Option<f64>,
    pub command: DriveCommand,
    pub stop: Option<StopReason>,
    pub deadline_misses: u64,
    /// This period's SLAM time and its work outside SLAM (encode + actor + governor + send), ms.
    pub slam_ms: f64,
    pub overhead_ms: f64,
}

/// The true robot pose, where it is known (the simulator), for the run summary.
pub trait GroundTruth {
    /// `start_from_robot`: the true pose in the start-pose frame (the SLAM map's frame).
    fn pose(&self) -> Isometry2<f64>;
    fn collided(&self) -> bool;
}

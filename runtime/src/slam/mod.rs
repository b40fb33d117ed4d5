//! RGB-D ORB-SLAM tracking: the localisation the whole method rests on, shared by the robot
//! runtime and the training harness.

pub mod align;
pub mod camera;
pub mod fast;
pub mod frame;
pub mod image;
pub mod map;
pub mod matcher;
pub mod optimizer;
pub mod orb;
/// OpenCV's `cv::ORB` as an alternative extractor backend and a cross-check.
#[cfg(feature = "opencv")]
pub mod orb_opencv;
pub mod pnp;
pub mod tracker;

pub use camera::PinholeCamera;
pub use tracker::{RelocSolver, StageTimes, Tracker, TrackerConfig, TrackingResult, TrackingState};

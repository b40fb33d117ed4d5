//! RGB-D ORB-SLAM2 tracking in Rust: the localisation the slamnav navigation method rests on,
//! shared by the robot runtime and the training harness — and usable alone.
//!
//! Pure and deterministic: frames in (a grey image and a depth image in metres), poses and a map
//! out; no files, sockets, clocks or threads (timings are measured, never acted on). The same
//! frames give the same map and the same poses, bit for bit, on every run.
//!
//! - [`tracker`]: ORB-SLAM2's tracking (motion model, reference keyframe, local map), local
//!   mapping (keyframes, points from depth and triangulation, culling) and relocalisation.
//! - [`orb`], [`fast`]: the extractor (ORB-SLAM2's pyramid, FAST cells and quadtree spread);
//!   `orb_opencv` (feature `opencv`) runs OpenCV's `cv::ORB` instead, as a cross-check.
//! - [`optimizer`] (motion-only bundle adjustment), [`local_ba`] (local bundle adjustment),
//!   [`pnp`] (PnP RANSAC), [`align`] (rigid alignment), [`map`], [`frame`], [`matcher`].
//! - [`metrics`]: trajectory errors and the check of every Ok pose against a ground truth.
//!
//! ```no_run
//! use slamnav_slam::{PinholeCamera, Tracker, TrackerConfig, TrackingState};
//! use slamnav_slam::image::GrayImage;
//! let camera = PinholeCamera::from_hfov(640, 480, 58.0, 0.075);
//! let mut tracker = Tracker::new(camera, TrackerConfig::for_image(camera.width));
//! let (gray, depth_m) = (GrayImage::new(640, 480), vec![0.0f32; 640 * 480]);
//! let r = tracker.track(&gray, &depth_m, 0.0)?;
//! if r.state == TrackingState::Ok {
//!     println!("{:?}", r.world_from_camera);
//! }
//! # Ok::<(), slamnav_slam::SlamError>(())
//! ```

pub mod align;
pub mod camera;
pub mod fast;
pub mod frame;
pub mod image;
pub mod local_ba;
pub mod map;
pub mod matcher;
pub mod metrics;
pub mod optimizer;
pub mod orb;
/// OpenCV's `cv::ORB` as an alternative extractor backend and a cross-check.
#[cfg(feature = "opencv")]
pub mod orb_opencv;
pub mod pnp;
pub mod smoothing;
pub mod timing;
pub mod tracker;

pub use camera::PinholeCamera;
pub use tracker::{RelocSolver, StageTimes, Tracker, TrackerConfig, TrackingResult, TrackingState};

/// Errors of the SLAM library: input that does not fit the camera, and OpenCV's failures (the
/// optional `opencv` extractor backend).
#[derive(Debug, thiserror::Error)]
pub enum SlamError {
    #[error("image is {got_width}x{got_height}, the camera is {width}x{height}")]
    ImageSize { got_width: usize, got_height: usize, width: usize, height: usize },
    #[error("depth has {got} values, the camera needs {need}")]
    DepthSize { got: usize, need: usize },
    /// A call into OpenCV failed. The operation is the OpenCV call we made; the message is
    /// OpenCV's. Plain strings rather than `opencv::Error`, so that this enum is the same with
    /// and without the `opencv` feature.
    #[error("OpenCV {operation}: {message}")]
    OpenCv { operation: &'static str, message: String },
}

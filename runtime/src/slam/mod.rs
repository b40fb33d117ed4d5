//! RGB-D ORB-SLAM tracking: the localisation the whole method rests on, shared by the robot
//! runtime and the training harness.

pub mod fast;
pub mod image;
pub mod orb;
/// OpenCV's `cv::ORB` as an alternative extractor backend and a cross-check.
#[cfg(feature = "opencv")]
pub mod orb_opencv;
pub(crate) mod rng;

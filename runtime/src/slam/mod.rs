//! RGB-D ORB-SLAM tracking: the localisation the whole method rests on, shared by the robot
//! runtime and the training harness.

pub mod fast;
pub mod image;
pub mod orb;
pub(crate) mod rng;

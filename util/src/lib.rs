//! The few numeric helpers every slamnav crate needs, in one place so that a stream, a hash or a
//! "median" means the same in the SLAM core, the worlds, training and every report.
//!
//! No dependencies: the robot build links it as well as the simulator.

pub mod hash;
pub mod rng;
pub mod stats;

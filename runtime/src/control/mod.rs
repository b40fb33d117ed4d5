//! Control: the safety governor (pure) and the fixed-rate loop that ties camera, SLAM,
//! encoder, actor, governor and drive together.

pub mod frame_age;
pub mod governor;
pub mod mission;
pub mod runner;

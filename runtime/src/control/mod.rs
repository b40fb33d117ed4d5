//! Control: the decision step (pure: the hold, the action mapping and the speed limits,
//! shared with training), the safety governor (pure: when to stop and why), and the fixed-rate
//! loop that ties camera, SLAM, encoder, actor, governor and drive together.

pub mod decision;
pub mod frame_age;
pub mod governor;
pub mod mission;
pub mod motion;
pub mod runner;

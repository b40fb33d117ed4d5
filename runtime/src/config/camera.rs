//! `[camera]`: where frames come from. Each kind of source owns its section, its checks and its
//! opening (`io::source::<kind>`); this is where the kinds are listed.

use super::*;
use crate::io::source;

edge_kinds! {
    /// `[camera]`, by `source`.
    CameraSourceConfig, tag = "source", trait = crate::io::SourceKind;
    /// The embedded simulator (crate feature `sim`).
    Sim(source::sim::SimCameraConfig),
    /// RgbdFrame messages on a zenoh key (crate feature `zenoh`).
    Zenoh(source::zenoh::ZenohCameraConfig),
    /// A ROS 2 camera driver's `sensor_msgs/Image` (colour and depth registered to it) and
    /// `sensor_msgs/CameraInfo`, over zenoh with the keys of `[ros2]` (crate feature `zenoh`).
    Ros2(source::ros2::Ros2CameraConfig),
    /// A TUM RGB-D dataset folder replayed at its timestamps (bench and debugging).
    Tum(source::tum::TumCameraConfig),
}

pub use crate::messages::StampClock;
pub use source::Mount;
pub use source::ros2::MAX_INFO_WAIT_S;
pub use source::sim::{SIM_DEFAULT_HFOV_DEG, SIM_HFOV_RANGE_DEG};
pub use source::zenoh::{Intrinsics, MIN_DEPTH_REACH_M, MIN_DEPTH_UNITS_PER_M};
pub use source::{CAMERA_SIDES_PX, MIN_CAMERA_SIDE_PX};

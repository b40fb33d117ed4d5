//! The small messages: a goal in (geometry_msgs/PoseStamped), and the pose out as Odometry,
//! PoseStamped and a TF transform.

use super::*;

/// geometry_msgs/Point.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// geometry_msgs/Quaternion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    pub fn from_yaw(yaw: f64) -> Self {
        Self { x: 0.0, y: 0.0, z: (yaw / 2.0).sin(), w: (yaw / 2.0).cos() }
    }

    /// The rotation about z (yaw of a Z-Y-X decomposition): a planar base's heading.
    pub fn yaw(&self) -> f64 {
        let Self { x, y, z, w } = *self;
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
    }
}

/// geometry_msgs/Pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// geometry_msgs/PoseStamped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

/// geometry_msgs/PoseWithCovariance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: Covariance,
}

/// geometry_msgs/TwistWithCovariance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: wire::Twist,
    pub covariance: Covariance,
}

/// nav_msgs/Odometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}

/// geometry_msgs/Transform.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    pub translation: wire::Vector3,
    pub rotation: Quaternion,
}

/// geometry_msgs/TransformStamped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// tf2_msgs/TFMessage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}

/// std_msgs/String.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RosString {
    pub data: String,
}

/// A goal as the runtime takes it: a position in a named frame.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalMessage {
    pub frame_id: String,
    pub x_m: f64,
    pub y_m: f64,
}

/// Decodes rviz's "2D Goal Pose" (`geometry_msgs/PoseStamped`); the orientation is not used
/// (the paper's goal is a position).
pub fn parse_goal(bytes: &[u8]) -> Result<GoalMessage, GoalReject> {
    let m: PoseStamped = wire::from_cdr(bytes).map_err(GoalReject::Malformed)?;
    let (x, y) = (m.pose.position.x, m.pose.position.y);
    if !(x.is_finite() && y.is_finite()) {
        return Err(GoalReject::NotFinite { x, y });
    }
    Ok(GoalMessage { frame_id: m.header.frame_id, x_m: x, y_m: y })
}

/// Why a goal message was refused before it became a goal.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GoalReject {
    #[error("not a PoseStamped: {0}")]
    Malformed(WireError),
    #[error("goal position ({x}, {y}) is not finite")]
    NotFinite { x: f64, y: f64 },
}

/// The frames the pose goes out in.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseFrames {
    /// SLAM's map frame (anchored at the start pose).
    pub map: String,
    /// The robot's frame.
    pub base: String,
    /// The base's odometry frame (REP 105's `odom`), parent of `base` in the base's own tf.
    pub odom: String,
}

pub(super) fn pose_of(x: f64, y: f64, yaw: f64) -> Pose {
    Pose { position: Point { x, y, z: 0.0 }, orientation: Quaternion::from_yaw(yaw) }
}

/// `nav_msgs/Odometry` for SLAM's pose [x, y, yaw] at `stamp`, with the body-frame velocity
/// `twist` (forward m/s, turn rad/s). Covariances are all zero: unknown (SLAM gives none).
pub fn odometry(frames: &PoseFrames, stamp: Time, pose: [f64; 3], twist: (f64, f64)) -> Odometry {
    Odometry {
        header: Header { stamp, frame_id: frames.map.clone() },
        child_frame_id: frames.base.clone(),
        pose: PoseWithCovariance { pose: pose_of(pose[0], pose[1], pose[2]), covariance: [[0.0; 6]; 6] },
        twist: TwistWithCovariance { twist: wire::twist(twist.0, twist.1), covariance: [[0.0; 6]; 6] },
    }
}

pub fn pose_stamped(frames: &PoseFrames, stamp: Time, pose: [f64; 3]) -> PoseStamped {
    PoseStamped { header: Header { stamp, frame_id: frames.map.clone() }, pose: pose_of(pose[0], pose[1], pose[2]) }
}

/// A planar `parent → child` transform for tf (`pose` is `parent_from_child` [x, y, yaw]).
pub fn transform(parent: &str, child: &str, stamp: Time, pose: [f64; 3]) -> TfMessage {
    TfMessage {
        transforms: vec![TransformStamped {
            header: Header { stamp, frame_id: parent.to_string() },
            child_frame_id: child.to_string(),
            transform: Transform {
                translation: wire::Vector3 { x: pose[0], y: pose[1], z: 0.0 },
                rotation: Quaternion::from_yaw(pose[2]),
            },
        }],
    }
}

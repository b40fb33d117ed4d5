//! `camera.source = "ros2"`: a ROS 2 camera driver's `sensor_msgs/Image` (colour, and depth
//! registered to it) and `sensor_msgs/CameraInfo`, over zenoh with the keys of `[ros2]` (crate
//! feature `zenoh`). The intrinsics arrive with the first CameraInfo: opening waits for it,
//! commanding zero.

#[cfg(feature = "zenoh")]
mod camera;
#[cfg(feature = "zenoh")]
pub use camera::{Ros2Camera, Ros2CameraTopics};

use super::{Mount, OpenedCamera, SectionContext, SourceKind, check_mount};
use crate::io::{DriveSink, Edges, Invalid, IoError, StampClock, check_topic, positive};
use serde::{Deserialize, Serialize};
use slamnav_slam::PinholeCamera;

/// The longest wait for the camera's first CameraInfo, seconds: a driver that has not
/// published one in five minutes is not starting.
pub const MAX_INFO_WAIT_S: f64 = 300.0;

/// `[camera]` with `source = "ros2"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ros2CameraConfig {
    pub color_topic: String,
    pub depth_topic: String,
    /// The colour camera's calibration: the intrinsics SLAM uses.
    pub info_topic: String,
    /// Colour and depth images pair when their stamps differ by at most this, seconds.
    #[serde(default = "default_pair_tolerance")]
    pub pair_tolerance_s: f64,
    /// How long to wait for the first CameraInfo before giving up, seconds.
    #[serde(default = "default_info_timeout")]
    pub info_timeout_s: f64,
    /// Projector–camera baseline of the depth sensor, metres (CameraInfo has no field for it).
    #[serde(default = "super::zenoh::default_baseline")]
    pub baseline_m: f64,
    pub mount: Mount,
    #[serde(default)]
    pub clock: StampClock,
}

fn default_pair_tolerance() -> f64 {
    0.02
}

fn default_info_timeout() -> f64 {
    30.0
}

impl SourceKind for Ros2CameraConfig {
    fn validate(&self, ctx: &SectionContext) -> Result<(), Invalid> {
        for (key, topic) in
            [("color_topic", &self.color_topic), ("depth_topic", &self.depth_topic), ("info_topic", &self.info_topic)]
        {
            check_topic(topic).map_err(|r| Invalid::new(key, r))?;
        }
        positive("pair_tolerance_s", self.pair_tolerance_s)?;
        if self.pair_tolerance_s > ctx.period_s {
            return Err(Invalid::new(
                "pair_tolerance_s",
                format!(
                    "{} s pairs images more than a control period ({} s) apart",
                    self.pair_tolerance_s, ctx.period_s
                ),
            ));
        }
        positive("info_timeout_s", self.info_timeout_s)?;
        if self.info_timeout_s > MAX_INFO_WAIT_S {
            return Err(Invalid::new(
                "info_timeout_s",
                format!(
                    "{} s: at most {MAX_INFO_WAIT_S} s (a camera driver that has published no CameraInfo by then is not starting)",
                    self.info_timeout_s
                ),
            ));
        }
        positive("baseline_m", self.baseline_m)?;
        check_mount(&self.mount)
    }

    fn uses_zenoh(&self) -> bool {
        true
    }

    fn model_before_opening(&self) -> Result<Option<PinholeCamera>, IoError> {
        if !cfg!(feature = "zenoh") {
            return Err(not_built());
        }
        // The intrinsics arrive with the first CameraInfo: the field of view is checked against
        // the policy then, before the robot may move.
        Ok(None)
    }

    #[cfg(feature = "zenoh")]
    fn open(&self, edges: &mut Edges, mut drive: Option<&mut dyn DriveSink>) -> Result<OpenedCamera, IoError> {
        use crate::messages::{DriveCommand, StopReason};
        use std::sync::atomic::Ordering;
        use std::time::Duration;
        let topics = Ros2CameraTopics {
            colour: self.color_topic.clone(),
            depth: self.depth_topic.clone(),
            info: self.info_topic.clone(),
            pair_tolerance_s: self.pair_tolerance_s,
            baseline_m: self.baseline_m,
            clock: self.clock,
        };
        let graph = edges.graph.clone().ok_or_else(|| IoError::Unavailable {
            what: "camera.source = \"ros2\"".into(),
            reason: "needs a [ros2] section".into(),
        })?;
        let mut camera = Ros2Camera::new(edges.net.session()?, &graph, topics)?;
        let tick = Duration::from_secs_f64(edges.period_s);
        // In real time a zero goes out every period while waiting. In lock-step a command
        // advances the simulated robot by a period, so none is sent before the loop starts: the
        // robot does not move without one, and the run stays the same as with any other source.
        let (realtime, shutdown) = (edges.realtime, edges.shutdown);
        let mut zero = |reason| drive.as_deref_mut().map_or(Ok(()), |d| d.send(DriveCommand::ZERO, Some(reason)));
        let model = camera
            .wait_calibration(Duration::from_secs_f64(self.info_timeout_s), tick, || {
                // A signal ends the wait at once, with a zero, in either pacing.
                if shutdown.load(Ordering::SeqCst) {
                    zero(StopReason::Shutdown)?;
                    return Err(IoError::Unavailable {
                        what: "camera info".into(),
                        reason: "stopped by a signal while waiting for it".into(),
                    });
                }
                if realtime { zero(StopReason::NotInitialised) } else { Ok(()) }
            })
            .map_err(|e| IoError::Unavailable {
                what: format!("camera.info_topic = \"{}\"", self.info_topic),
                reason: e.to_string(),
            })?;
        tracing::info!(
            width = model.width,
            height = model.height,
            fx = model.fx,
            hfov_deg = super::crop::hfov_deg(&model),
            "camera calibration received"
        );
        Ok(OpenedCamera {
            source: Box::new(camera),
            model,
            robot_from_camera: self.mount.robot_from_camera(),
            drive: None,
            truth: None,
            description: format!("ROS 2 camera on '{}' and '{}'", self.color_topic, self.depth_topic),
        })
    }

    #[cfg(not(feature = "zenoh"))]
    fn open(&self, _edges: &mut Edges, _drive: Option<&mut dyn DriveSink>) -> Result<OpenedCamera, IoError> {
        Err(not_built())
    }
}

fn not_built() -> IoError {
    IoError::NotBuilt { what: "camera.source = \"ros2\"".into(), feature: "zenoh" }
}

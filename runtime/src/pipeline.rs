//! Camera frame → SLAM pose → observation: the one perception pipeline that both the training
//! environments and the robot runtime run, so that a policy sees on the robot exactly what it
//! was trained on.

use crate::encode::{EncodeError, Encoder, EncoderInput, ObservationSpec};
use nalgebra::{Isometry3, Point3};
use slamnav_slam::image::GrayImage;
use slamnav_slam::{PinholeCamera, Tracker, TrackerConfig, TrackingState};

pub struct Pipeline {
    camera: PinholeCamera,
    tracker_config: TrackerConfig,
    tracker: Tracker,
    encoder: Encoder,
    robot_from_camera: Isometry3<f64>,
    camera_from_robot: Isometry3<f64>,
    goal: Point3<f64>,
    observation: Vec<f32>,
}

impl Pipeline {
    /// `robot_from_camera` is the camera's mounting on the robot (optical frame: z forward).
    pub fn new(
        camera: PinholeCamera,
        spec: ObservationSpec,
        robot_from_camera: Isometry3<f64>,
    ) -> Result<Self, EncodeError> {
        // A relocalisation farther than the robot can have driven since tracking was lost is an
        // alias: the robot's top speed is the one its policy commands at most.
        let tracker_config =
            TrackerConfig { max_speed_mps: spec.max_linear_mps, ..TrackerConfig::for_image(camera.width) };
        let encoder = Encoder::new(spec)?;
        let dims = encoder.dims();
        Ok(Self {
            camera,
            tracker: Tracker::new(camera, tracker_config),
            tracker_config,
            encoder,
            robot_from_camera,
            camera_from_robot: robot_from_camera.inverse(),
            goal: Point3::origin(),
            observation: vec![0.0; dims],
        })
    }

    /// Starts over with an empty map anchored so that the robot is at `map_from_robot`, heading
    /// for `goal` (map frame).
    pub fn reset(&mut self, map_from_robot: Isometry3<f64>, goal: Point3<f64>) {
        self.tracker = Tracker::new(self.camera, self.tracker_config);
        self.tracker.set_initial_pose(map_from_robot * self.robot_from_camera);
        self.goal = goal;
    }

    pub fn set_goal(&mut self, goal: Point3<f64>) {
        self.goal = goal;
    }

    pub fn goal(&self) -> Point3<f64> {
        self.goal
    }

    /// Tracks one frame; returns SLAM's `map_from_robot` when tracking is Ok.
    pub fn sense(&mut self, gray: &GrayImage, depth_m: &[f32], timestamp_s: f64) -> Option<Isometry3<f64>> {
        let r = self.tracker.track(gray, depth_m, timestamp_s).ok()?;
        r.world_from_camera.filter(|_| r.state == TrackingState::Ok).map(|w| w * self.camera_from_robot)
    }

    /// Refines the map around a new keyframe (fusion, local BA, culling) if one is pending;
    /// returns whether it did. For the time after the command is sent: the next `sense` does
    /// it first otherwise, with the same result (training leaves it to that).
    pub fn refine_map(&mut self) -> bool {
        self.tracker.refine_map()
    }

    /// Encodes the observation for a robot at `map_from_robot` (SLAM's pose, or the truth for
    /// the ground-truth baselines) with the frame's depth image and the last command.
    pub fn encode(
        &mut self,
        map_from_robot: Isometry3<f64>,
        depth_m: &[f32],
        depth_width: usize,
        depth_height: usize,
        last_command: (f64, f64),
    ) -> Result<&[f32], EncodeError> {
        let input = EncoderInput {
            world_from_robot: map_from_robot,
            goal: self.goal,
            tracked: self.tracker.tracked_points(),
            map: self.tracker.map_points(),
            depth_m,
            depth_width,
            depth_height,
            last_command,
        };
        self.encoder.encode(input, &mut self.observation)?;
        Ok(&self.observation)
    }

    pub fn observation(&self) -> &[f32] {
        &self.observation
    }

    pub fn dims(&self) -> usize {
        self.observation.len()
    }

    pub fn spec(&self) -> &ObservationSpec {
        self.encoder.spec()
    }

    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    pub fn camera(&self) -> &PinholeCamera {
        &self.camera
    }
}

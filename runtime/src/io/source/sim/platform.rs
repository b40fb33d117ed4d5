//! The embedded simulator as camera, robot and ground truth (crate feature `sim`).
//!
//! The drive latches each command; the camera first moves the robot through the control period
//! the last command covered, then renders the pose it reached. Both share one state, so a
//! period is: frame → command → motion, as on a robot whose camera and base run at the control
//! rate. The motion is integrated on the camera's side because that is where a real robot's
//! time passes: on the robot a `send` is a message, and the simulator's physics (a collision
//! query against the world per step) must not count as the loop's own work.

use crate::io::{CameraSource, DriveSink, Frame, GroundTruth, IoError};
use crate::messages::DriveCommand;
use crate::messages::StopReason;
use nalgebra::{Isometry2, Isometry3, Vector2};
use slamnav_slam::PinholeCamera;
use slamnav_world::{CameraConfig, RobotConfig, SimRobot, World};
use std::cell::RefCell;
use std::rc::Rc;

/// The simulator's camera as SLAM sees it: the same intrinsics, and the depth model's baseline
/// as the virtual stereo baseline. Here, at the simulator's edge, so that SLAM's core knows
/// nothing of the simulator.
pub fn pinhole_of(camera: &CameraConfig) -> PinholeCamera {
    let k = camera.intrinsics;
    PinholeCamera::rgbd(k.width, k.height, [k.fx, k.fy, k.cx, k.cy], None, camera.depth.baseline_m)
}

struct State {
    robot: SimRobot,
    period_s: f64,
    /// Control periods executed: the clock is `periods × period_s`, as training's is (steps ×
    /// period), not a running sum, so that both hand SLAM the same timestamps to the last bit
    /// (the keyframe spacing compares them against whole numbers of periods).
    periods: u64,
    collided: bool,
    /// The command sent in the last period, not yet executed.
    pending: Option<DriveCommand>,
    /// Frames handed out so far (delivered or dropped), and those to drop.
    frames: u64,
    dropped: std::collections::BTreeSet<u64>,
}

impl State {
    /// Executes the pending command over one control period.
    fn advance(&mut self) {
        if let Some(c) = self.pending.take() {
            let moved = self.robot.step(c.linear_mps, c.angular_radps, self.period_s);
            self.collided |= moved.collided;
            self.periods += 1;
        }
    }
}

/// Builds the three handles onto one simulated robot.
pub struct SimPlatform;

impl SimPlatform {
    /// `start` is the robot's world pose [x, y, yaw]; the SLAM map frame is this start pose.
    #[allow(clippy::new_ret_no_self)]
    pub fn new(
        world: World,
        camera: CameraConfig,
        start: [f64; 3],
        period_s: f64,
        noise_seed: u64,
    ) -> (SimCamera, SimDrive, SimTruth, PinholeCamera, Isometry3<f64>) {
        // The noise seed picks the camera's noise stream as an episode's seed does in training
        // (`SimRobot`), so a run with an evaluation episode's seed sees that episode's frames.
        let robot_config = RobotConfig::default();
        let world_from_start = Isometry2::new(Vector2::new(start[0], start[1]), start[2]);
        let robot_from_camera = robot_config.robot_from_camera(world.camera_height_m);
        let state = Rc::new(RefCell::new(State {
            robot: SimRobot::new(world, camera, robot_config, world_from_start, noise_seed),
            period_s,
            periods: 0,
            collided: false,
            pending: None,
            frames: 0,
            dropped: std::collections::BTreeSet::new(),
        }));
        (SimCamera(state.clone()), SimDrive(state.clone()), SimTruth(state), pinhole_of(&camera), robot_from_camera)
    }
}

pub struct SimCamera(Rc<RefCell<State>>);
pub struct SimDrive(Rc<RefCell<State>>);
pub struct SimTruth(Rc<RefCell<State>>);

impl SimCamera {
    /// Frames not to deliver (fault injection: the robot moves on, SLAM misses them): counted
    /// from 0, the start pose's frame; frame k is the view after k control periods.
    pub fn drop_frames(&mut self, frames: impl IntoIterator<Item = u64>) {
        self.0.borrow_mut().dropped = frames.into_iter().collect();
    }
}

impl CameraSource for SimCamera {
    fn next_frame(&mut self, frame: &mut Frame) -> Result<bool, IoError> {
        let mut s = self.0.borrow_mut();
        let st = &mut *s;
        st.advance();
        let k = st.frames;
        st.frames += 1;
        if st.dropped.contains(&k) {
            return Ok(false);
        }
        let image = st.robot.render();
        if frame.width() != image.width as usize || frame.height() != image.height as usize {
            *frame = Frame::new(image.width as usize, image.height as usize);
        }
        frame.gray.data.copy_from_slice(&image.gray);
        st.robot.depth_m(&mut frame.depth_m);
        frame.set_stamp_s(st.periods as f64 * st.period_s);
        Ok(true)
    }
}

impl DriveSink for SimDrive {
    fn send(&mut self, c: DriveCommand, _stop: Option<StopReason>) -> Result<(), IoError> {
        let mut s = self.0.borrow_mut();
        // A command not yet executed is replaced, as a base replaces its set-point.
        s.pending = Some(c);
        Ok(())
    }
}

impl GroundTruth for SimTruth {
    fn pose(&self) -> Isometry2<f64> {
        self.0.borrow().robot.start_from_robot()
    }

    fn collided(&self) -> bool {
        self.0.borrow().collided
    }

    fn world_from_start(&self) -> Isometry2<f64> {
        self.0.borrow().robot.world_from_start()
    }
}

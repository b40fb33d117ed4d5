//! One simulated robot: a world, the RGB-D camera on a differential-drive base, and its noise
//! stream. The training environment, the runtime's embedded simulator and `slamnav-sim serve`
//! all drive this one type, so that a policy sees the same pixels for the same poses and seeds
//! wherever it runs.

use crate::{CameraConfig, DiffDrive, Renderer, RgbdImage, RobotConfig, StepOutcome, World};
use nalgebra::Isometry2;

/// Frame indices of different noise seeds start this far apart, so that two seeds' sensor noise
/// never repeats within any run's length (a million frames is 28 hours at 10 Hz).
pub const NOISE_FRAMES_PER_SEED: u64 = 1_000_003;

pub struct SimRobot {
    world: World,
    renderer: Renderer,
    image: RgbdImage,
    base: DiffDrive,
    world_from_start: Isometry2<f64>,
    /// The noise stream's position: the next frame's index.
    frame_index: u64,
    /// Frames taken since the robot was placed.
    frames_taken: u64,
}

impl SimRobot {
    /// The robot at `world_from_start`, its camera's noise stream at the start of `noise_seed`'s
    /// (an episode's seed in training and evaluation; the `noise_seed` of the runtime's and
    /// `serve`'s configs).
    pub fn new(
        world: World,
        camera: CameraConfig,
        robot: RobotConfig,
        world_from_start: Isometry2<f64>,
        noise_seed: u64,
    ) -> Self {
        let renderer = Renderer::new(camera);
        let image = renderer.new_image();
        Self {
            base: DiffDrive::new(robot, world_from_start),
            world,
            renderer,
            image,
            world_from_start,
            frame_index: noise_seed.wrapping_mul(NOISE_FRAMES_PER_SEED),
            frames_taken: 0,
        }
    }

    /// Puts the robot at `world_from_start` for a new episode, with `noise_seed`'s noise.
    pub fn place(&mut self, world_from_start: Isometry2<f64>, noise_seed: u64) {
        self.base = DiffDrive::new(self.base.config, world_from_start);
        self.world_from_start = world_from_start;
        self.frame_index = noise_seed.wrapping_mul(NOISE_FRAMES_PER_SEED);
        self.frames_taken = 0;
    }

    /// Takes a frame at the current pose (the next in the noise stream).
    pub fn render(&mut self) -> &RgbdImage {
        let world_from_camera = self.base.world_from_camera(&self.world);
        self.renderer.render(&self.world, &world_from_camera, self.frame_index, &mut self.image);
        self.frame_index += 1;
        self.frames_taken += 1;
        &self.image
    }

    /// The last frame taken (what a camera stuck on one frame sends again).
    pub fn image(&self) -> &RgbdImage {
        &self.image
    }

    /// Frames taken since the robot was placed.
    pub fn frames_taken(&self) -> u64 {
        self.frames_taken
    }

    /// The last frame's depth in metres (0 where the sensor has none), into `out`.
    pub fn depth_m(&self, out: &mut [f32]) {
        self.image.depth_m(out);
    }

    /// Drives `linear_mps`, `angular_radps` for `dt_s` seconds, stopping at obstacles.
    pub fn step(&mut self, linear_mps: f64, angular_radps: f64, dt_s: f64) -> StepOutcome {
        self.base.step(&self.world, linear_mps, angular_radps, dt_s)
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn base(&self) -> &DiffDrive {
        &self.base
    }

    pub fn world_from_robot(&self) -> Isometry2<f64> {
        self.base.world_from_robot
    }

    /// The true pose in the start-pose frame (the frame SLAM's map is anchored in).
    pub fn start_from_robot(&self) -> Isometry2<f64> {
        self.world_from_start.inverse() * self.base.world_from_robot
    }

    pub fn camera(&self) -> &CameraConfig {
        self.renderer.camera()
    }

    /// Where this episode started, in the world.
    pub fn world_from_start(&self) -> Isometry2<f64> {
        self.world_from_start
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    fn robot(seed: u64) -> SimRobot {
        let world = crate::load_world("gallery").unwrap();
        let start = Isometry2::new(Vector2::new(1.0, 1.0), 0.3);
        SimRobot::new(world, CameraConfig::xtion(64, 48), RobotConfig::default(), start, seed)
    }

    #[test]
    fn frames_follow_the_seed_and_the_pose() {
        let (mut a, mut b, mut c) = (robot(3), robot(3), robot(4));
        let (fa, fb, fc) = (a.render().clone(), b.render().clone(), c.render().clone());
        // The sensor noise is on depth (the structured-light model); grey is noise-free.
        assert!(fa.depth_mm == fb.depth_mm && fa.gray == fb.gray, "same seed, same pose: same frame");
        assert!(fa.depth_mm != fc.depth_mm, "another seed: other noise");
        // The next frame of the same stream has other noise, and stepping moves the camera.
        assert!(a.render().depth_mm != fa.depth_mm, "the stream moves on");
        assert!(!a.step(0.2, 0.0, 1.0).collided);
        assert!((a.start_from_robot().translation.x - 0.2).abs() < 1e-9);
        assert_eq!(a.frames_taken(), 2);
        // A new episode restarts the stream.
        a.place(Isometry2::new(Vector2::new(1.0, 1.0), 0.3), 3);
        assert!(a.render().depth_mm == fa.depth_mm, "placed again: the first frame again");
        let mut depth = vec![0.0; 64 * 48];
        a.depth_m(&mut depth);
        assert!(depth.iter().zip(&a.image().depth_mm).all(|(m, &mm)| (m * 1000.0 - f32::from(mm)).abs() < 1e-3));
    }
}

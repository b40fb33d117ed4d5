//! The navigation episode as a Gymnasium-style environment (paper §4.1): `reset` places the
//! robot and goal, `step` applies an action for one decision (through the runtime's own
//! `DecisionStep`: its hold, mapping and speed limits), renders the camera each control period,
//! runs the runtime's SLAM tracker and encoder, and applies the paper's termination rules.

use crate::mdp::reward::{Reward, RewardCase, RewardConfig, RewardKind, StepFacts, pay, rpe};
use nalgebra::{Isometry2, Isometry3, Point3, Vector2};
use serde::{Deserialize, Serialize};
use slamnav_runtime::control::decision::{DecisionStep, SpeedLimits};
use slamnav_runtime::encode::ObservationSpec;
use slamnav_runtime::io::DriveCommand;
use slamnav_runtime::io::source::crop::{FovCrop, hfov_deg};
use slamnav_runtime::pipeline::Pipeline;
use slamnav_runtime::policy::ActionSpec;
use slamnav_slam::image::GrayImage;
use slamnav_world::robot::{se2_to_se3, se3_to_se2};
use slamnav_world::{CameraConfig, DiffDrive, EpisodeSpec, RobotConfig, SimRobot, World};

/// Draws before [`NavEnv::start_episode`] gives up on a world.
const MAX_START_DRAWS: u32 = 1000;

/// Where the policy's pose (target and point frame) comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PoseSource {
    Slam,
    GroundTruth,
}

/// Episode rules; defaults are the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeConfig {
    /// Control period, seconds (the paper does not state it; 0.1 s is this project's choice,
    /// docs/mdp.md).
    pub control_period_s: f64,
    pub max_steps: u32,
    /// Action scaling: a ∈ [−1, 1]² → v ∈ [0, v_max], ω ∈ [−ω_max, ω_max].
    pub max_linear_mps: f64,
    pub max_angular_radps: f64,
    /// Termination when the SLAM pose diverges from the truth (either axis / heading).
    pub max_position_error_m: f64,
    pub max_heading_error_rad: f64,
    /// Control periods one action is held for (the agent's decision period is this many control
    /// periods). SLAM and the termination rules run every period; the reward is the decision's
    /// (one step of eq. 7, see [`NavEnv::step`]). 1 is one decision per period.
    pub action_repeat: u32,
    /// The robot's ramp, m/s² and rad/s²: the command the robot receives moves toward the
    /// policy's by at most this per second, in training as on the robot (the shipped runtime
    /// configs' `[limits]`).
    pub max_linear_accel_mps2: f64,
    pub max_angular_accel_radps2: f64,
}

/// Largest accepted [`EpisodeConfig::action_repeat`]: what a policy file may carry.
pub use slamnav_runtime::policy::MAX_ACTION_REPEAT;

impl EpisodeConfig {
    /// The action's meaning (speed limits, decision period) as the policy file carries it and
    /// the runtime reads it: one definition, so that an action means the same speeds in
    /// training and on the robot.
    pub fn action_spec(&self) -> ActionSpec {
        ActionSpec {
            max_linear_mps: self.max_linear_mps,
            max_angular_radps: self.max_angular_radps,
            control_period_s: self.control_period_s,
            action_repeat: self.action_repeat,
            max_linear_accel_mps2: self.max_linear_accel_mps2,
            max_angular_accel_radps2: self.max_angular_accel_radps2,
        }
    }

    /// The limits on what the simulated robot receives.
    pub fn speed_limits(&self) -> SpeedLimits {
        self.action_spec().speed_limits()
    }

    /// These rules with a policy's action specification (to evaluate it as it was trained),
    /// on a robot with these rules' ramp: the stricter of the two, as the runtime ramps it
    /// (`DecisionStep::on_robot`).
    pub fn with_action(self, action: &ActionSpec) -> Self {
        Self {
            control_period_s: action.control_period_s,
            max_linear_mps: action.max_linear_mps,
            max_angular_radps: action.max_angular_radps,
            action_repeat: action.action_repeat,
            max_linear_accel_mps2: self.max_linear_accel_mps2.min(action.max_linear_accel_mps2),
            max_angular_accel_radps2: self.max_angular_accel_radps2.min(action.max_angular_accel_radps2),
            ..self
        }
    }
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            control_period_s: 0.1,
            max_steps: 3000,
            max_linear_mps: 0.06,
            max_angular_radps: 0.1,
            max_position_error_m: 0.15,
            max_heading_error_rad: 0.5,
            action_repeat: 1,
            max_linear_accel_mps2: 0.5,
            max_angular_accel_radps2: 1.0,
        }
    }
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    Success,
    Collision,
    SlamLost,
    PoseDiverged,
    Timeout,
}

/// The termination rules of one control period for `goal`, in their order of precedence:
/// arrival, then a collision, then (under the SLAM rules) a lost or diverged pose, then the
/// time limit. A period without a frame cannot arrive (the robot cannot tell it is there).
pub fn period_outcome(p: &PeriodTrace, goal: [f64; 2], config: &RewardConfig, slam_rules: bool) -> Option<Outcome> {
    let success = p.sensed && config.arrived(goal_distance(goal, p.slam_xy), goal_distance(goal, p.true_xy));
    if success {
        Some(Outcome::Success)
    } else if p.collided {
        Some(Outcome::Collision)
    } else if slam_rules && p.lost {
        Some(Outcome::SlamLost)
    } else if slam_rules && p.diverged {
        Some(Outcome::PoseDiverged)
    } else if p.timeout {
        Some(Outcome::Timeout)
    } else {
        None
    }
}

/// Planar distance from `p` to the goal, metres (the one the rewards and the rules read).
pub fn goal_distance(goal: [f64; 2], p: [f64; 2]) -> f64 {
    ((goal[0] - p[0]).powi(2) + (goal[1] - p[1]).powi(2)).sqrt()
}

/// One control period of a decision as hindsight relabelling needs it: the poses behind its
/// goal-dependent values and its goal-independent termination facts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodTrace {
    /// The pose O_tgt was computed from after the period (SLAM's, or the truth where the
    /// policy sees the truth or SLAM has no pose), world frame.
    pub policy_pose: Isometry3<f64>,
    /// The position the SLAM goal distance is measured from (the truth while SLAM is lost).
    pub slam_xy: [f64; 2],
    pub true_xy: [f64; 2],
    pub collided: bool,
    pub lost: bool,
    pub diverged: bool,
    pub timeout: bool,
    /// The camera delivered a frame this period (false: a dropped frame; SLAM's pose is the
    /// last period's).
    pub sensed: bool,
    /// What the robot received this period (after the decision step's limits).
    pub command: DriveCommand,
}

/// One decision as hindsight relabelling needs it (see `mdp::hindsight`).
#[derive(Debug, Clone, PartialEq)]
pub struct DecisionTrace {
    /// The pose O_tgt of the decision's observation was computed from, world frame.
    pub start_policy_pose: Isometry3<f64>,
    /// The position the decision's approach is measured from.
    pub start_slam_xy: [f64; 2],
    /// The control periods the decision ran (fewer than `repeat` when the episode ended, more
    /// when it fell due in a period without a frame and stood until the next one).
    pub periods: Vec<PeriodTrace>,
    /// The decision period it was held for, control periods.
    pub repeat: u32,
    /// Whether the episode's termination rules were SLAM's (the policy sees SLAM's pose).
    pub slam_rules: bool,
    /// The reward's goal-independent facts: its pose judgement and the RPE and ATE it saw.
    pub pose_bad: bool,
    pub rpe_m: Option<f64>,
    pub ate_prev_m: f64,
    pub ate_m: f64,
}

impl DecisionTrace {
    /// What the decision did, for `goal`, up to and including period `end` (where it ended):
    /// the facts eq. 7 pays. The environment's own reward and hindsight relabelling both read
    /// them here.
    pub fn facts(&self, goal: [f64; 2], end: usize, outcome: Option<Outcome>) -> StepFacts {
        let at = self.periods.get(end).copied();
        let (slam_xy, true_xy) = at.map_or((self.start_slam_xy, self.start_slam_xy), |p| (p.slam_xy, p.true_xy));
        StepFacts {
            d_slam_prev: goal_distance(goal, self.start_slam_xy),
            d_slam: goal_distance(goal, slam_xy),
            d_gt: goal_distance(goal, true_xy),
            collision: self.periods.iter().take(end + 1).any(|p| p.collided),
            // A pose that diverged from the truth is a SLAM failure (the paper's "SLAM fails"):
            // it pays r_lost, so ending an episode by divergence never scores above staying.
            slam_lost: matches!(outcome, Some(Outcome::SlamLost | Outcome::PoseDiverged)),
            rpe_m: self.rpe_m,
            ate_prev_m: self.ate_prev_m,
            ate_m: self.ate_m,
        }
    }
}

impl Default for DecisionTrace {
    fn default() -> Self {
        Self {
            start_policy_pose: Isometry3::identity(),
            start_slam_xy: [0.0; 2],
            periods: Vec::new(),
            repeat: 1,
            slam_rules: true,
            pose_bad: false,
            rpe_m: None,
            ate_prev_m: 0.0,
            ate_m: 0.0,
        }
    }
}

/// Per-step diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepInfo {
    pub outcome: Option<Outcome>,
    pub reward_case: RewardCase,
    pub rpe_m: Option<f64>,
    /// Position error of the SLAM pose, metres (None when lost).
    pub ate_m: Option<f64>,
    pub tracked_points: usize,
    pub map_points: usize,
    pub step: u32,
}

/// What `step` returns (Gymnasium's (obs, reward, terminated, truncated, info); the
/// observation is read with [`NavEnv::observation`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepResult {
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub info: StepInfo,
}

/// One navigation environment.
pub struct NavEnv {
    /// The world, the camera and the base: the simulated robot the runtime's embedded
    /// simulator and `serve` drive too.
    sim: SimRobot,
    episode: EpisodeConfig,
    pose_source: PoseSource,
    depth_m: Vec<f32>,
    gray: GrayImage,
    /// SLAM and the encoder: the runtime's own pipeline.
    pipeline: Pipeline,
    reward_kind: RewardKind,
    reward_config: RewardConfig,
    reward: Reward,
    goal: Point3<f64>,
    steps: u32,
    /// The hold, the action mapping and the ramp: the runtime's own decision step.
    decision: DecisionStep,
    /// Control periods (counted from 1, as `steps`) whose frame the camera drops.
    dropped_frames: std::collections::BTreeSet<u32>,
    /// Last true and estimated robot poses (RPE) and ATE.
    prev_truth: Isometry3<f64>,
    prev_est: Option<Isometry3<f64>>,
    /// The episode's start pose: the SLAM map frame.
    world_from_start: Isometry3<f64>,
    /// SLAM's last pose as it gave it, in the map frame (`prev_est` is it in the world frame).
    pipeline_pose: Option<Isometry3<f64>>,
    prev_ate: f64,
    /// Where the last SLAM goal distance was measured from, and the pose O_tgt last used.
    prev_slam_xy: [f64; 2],
    prev_policy_pose: Isometry3<f64>,
    /// The last decision, for hindsight relabelling.
    trace: DecisionTrace,
    /// A camera wider than the policy's, cropped to its view each frame (`through_wider_camera`).
    wider: Option<WiderCamera>,
}

/// The rendering camera's frame before the runtime's crop turns it into the policy's view.
struct WiderCamera {
    crop: FovCrop,
    gray: GrayImage,
    depth_m: Vec<f32>,
}

impl NavEnv {
    /// The method's environment (24 regions, SLAM pose, dynamic RPE reward, the paper's
    /// episodes): what the measuring tools and the episode sets' reachability check step.
    pub fn method_default(world: World, camera: CameraConfig) -> Result<Self, crate::SimError> {
        Self::new(
            world,
            camera,
            RobotConfig::default(),
            EpisodeConfig::default(),
            ObservationSpec::paper(12),
            PoseSource::Slam,
            RewardKind::DynamicRpe,
            RewardConfig::default(),
        )
    }

    #[allow(clippy::too_many_arguments)]
    pub fn new(
        world: World,
        camera: CameraConfig,
        robot: RobotConfig,
        episode: EpisodeConfig,
        spec: ObservationSpec,
        pose_source: PoseSource,
        reward_kind: RewardKind,
        reward_config: RewardConfig,
    ) -> Result<Self, crate::SimError> {
        let k = camera.intrinsics;
        let robot_from_camera = robot.robot_from_camera(world.camera_height_m);
        let pipeline = Pipeline::new(slamnav_runtime::io::source::sim::pinhole_of(&camera), spec, robot_from_camera)
            .map_err(|e| crate::SimError::Invalid(e.to_string()))?;
        Ok(Self {
            sim: SimRobot::new(world, camera, robot, Isometry2::identity(), 0),
            episode,
            pose_source,
            depth_m: vec![0.0; k.pixel_count()],
            gray: GrayImage::new(k.width as usize, k.height as usize),
            pipeline,
            reward_kind,
            reward_config,
            reward: Reward::new(reward_kind, reward_config),
            goal: Point3::origin(),
            steps: 0,
            decision: DecisionStep::new(episode.action_spec(), episode.speed_limits()),
            dropped_frames: std::collections::BTreeSet::new(),
            prev_truth: Isometry3::identity(),
            prev_est: None,
            world_from_start: Isometry3::identity(),
            pipeline_pose: None,
            prev_ate: 0.0,
            prev_slam_xy: [0.0; 2],
            prev_policy_pose: Isometry3::identity(),
            trace: DecisionTrace::default(),
            wider: None,
        })
    }

    /// The same environment seen through `camera`, wider than the policy's: each frame is
    /// cropped to the policy's field of view and scaled to this environment's image size by the
    /// runtime's own crop (`io::source::crop`), as on a robot with that camera. SLAM and the
    /// encoder run on the crop's intrinsics.
    pub fn through_wider_camera(mut self, camera: CameraConfig) -> Result<Self, crate::SimError> {
        let policy = *self.pipeline.camera();
        let spec = *self.pipeline.spec();
        let wide = slamnav_runtime::io::source::sim::pinhole_of(&camera);
        let crop = FovCrop::new(&wide, spec.camera_hfov_deg, Some((policy.width, policy.height))).map_err(|e| {
            crate::SimError::Invalid(format!(
                "a {:.1}° camera for a {:.1}° policy: {e}",
                hfov_deg(&wide),
                spec.camera_hfov_deg
            ))
        })?;
        let robot = self.sim.base().config;
        let robot_from_camera = robot.robot_from_camera(self.sim.world().camera_height_m);
        self.pipeline = Pipeline::new(*crop.output(), spec, robot_from_camera)
            .map_err(|e| crate::SimError::Invalid(e.to_string()))?;
        self.sim = SimRobot::new(self.sim.world().clone(), camera, robot, Isometry2::identity(), 0);
        let k = camera.intrinsics;
        self.wider = Some(WiderCamera {
            crop,
            gray: GrayImage::new(k.width as usize, k.height as usize),
            depth_m: vec![0.0; k.pixel_count()],
        });
        Ok(self)
    }

    pub fn observation(&self) -> &[f32] {
        self.pipeline.observation()
    }

    pub fn dims(&self) -> usize {
        self.pipeline.dims()
    }

    pub fn world(&self) -> &World {
        self.sim.world()
    }

    pub fn robot(&self) -> &DiffDrive {
        self.sim.base()
    }

    /// The goal of the running episode (world frame).
    pub fn goal(&self) -> Point3<f64> {
        self.goal
    }

    /// SLAM's estimate of `world_from_robot` after the last step (None while it has none).
    pub fn estimated_pose(&self) -> Option<Isometry2<f64>> {
        self.prev_est.as_ref().map(se3_to_se2)
    }

    /// Whether SLAM initialised on the episode's first frame.
    pub fn slam_initialised(&self) -> bool {
        self.pipeline.tracker().state() == slamnav_slam::TrackingState::Ok
    }

    /// Starts the next episode whose first frame initialises SLAM: draws `seed_of(k)` for
    /// k = *next, *next + 1, … and skips starts where the camera sees too little texture to
    /// build a map (a real robot would not be sent off blind either). Advances `*next` past
    /// the seeds used.
    pub fn start_episode(
        &mut self,
        sampler: &slamnav_world::EpisodeSampler,
        seed_of: impl Fn(u64) -> u64,
        next: &mut u64,
    ) -> Result<EpisodeSpec, crate::SimError> {
        for _ in 0..MAX_START_DRAWS {
            let spec = sampler.sample(seed_of(*next))?;
            *next += 1;
            self.reset(&spec);
            if self.slam_initialised() {
                return Ok(spec);
            }
        }
        Err(crate::SimError::Invalid(format!(
            "'{}': no start in {MAX_START_DRAWS} draws where SLAM initialises",
            self.sim.world().name
        )))
    }

    /// Starts an episode. SLAM's map frame is the start pose, as on the robot (the map starts
    /// at identity and the goal is given in that frame), so that SLAM and the encoder compute
    /// with the same numbers in training and on the robot to the last bit; the environment
    /// moves SLAM's poses into the world frame only to judge them against the truth.
    pub fn reset(&mut self, episode: &EpisodeSpec) -> &[f32] {
        let [x, y, yaw] = episode.start;
        self.sim.place(Isometry2::new(Vector2::new(x, y), yaw), episode.seed);
        self.goal = Point3::new(episode.goal[0], episode.goal[1], 0.0);
        self.world_from_start = se2_to_se3(&self.sim.world_from_robot());
        self.steps = 0;
        self.decision = DecisionStep::new(self.episode.action_spec(), self.episode.speed_limits());
        self.reward = Reward::new(self.reward_kind, self.reward_config);
        let truth = se2_to_se3(&self.sim.world_from_robot());
        let [gx, gy] = episode.goal_in_start_frame();
        self.pipeline.reset(Isometry3::identity(), Point3::new(gx, gy, 0.0));
        let est = self.sense();
        self.prev_truth = truth;
        self.prev_est = est;
        self.prev_slam_xy = xy(&est.unwrap_or(truth));
        self.prev_ate = 0.0;
        self.trace = DecisionTrace::default();
        self.encode(est, truth);
        self.pipeline.observation()
    }

    /// The last decision's trace (what `step` returned last), for hindsight relabelling.
    pub fn last_decision(&self) -> &DecisionTrace {
        &self.trace
    }

    /// Renders, tracks, and returns the estimated robot pose in the world frame (None when
    /// SLAM has none).
    fn sense(&mut self) -> Option<Isometry3<f64>> {
        match &mut self.wider {
            Some(w) => {
                w.gray.data.copy_from_slice(&self.sim.render().gray);
                self.sim.depth_m(&mut w.depth_m);
                w.crop.apply(&w.gray, &w.depth_m, &mut self.gray, &mut self.depth_m);
            }
            None => {
                self.gray.data.copy_from_slice(&self.sim.render().gray);
                self.sim.depth_m(&mut self.depth_m);
            }
        }
        let t = self.steps as f64 * self.episode.control_period_s;
        self.pipeline_pose = self.pipeline.sense(&self.gray, &self.depth_m, t);
        self.pipeline_pose.map(|start_from_robot| self.world_from_start * start_from_robot)
    }

    fn encode(&mut self, est: Option<Isometry3<f64>>, truth: Isometry3<f64>) {
        let pose = match (self.pose_source, est) {
            (PoseSource::Slam, Some(p)) => p,
            _ => truth,
        };
        self.prev_policy_pose = pose;
        let (w, h) = (self.gray.width, self.gray.height);
        // The encoder works in the map frame (the start pose), where the map points are. SLAM's
        // own pose goes in as SLAM gave it; the truth is moved into that frame.
        let start_from_robot = match (self.pose_source, self.pipeline_pose) {
            (PoseSource::Slam, Some(p)) if est.is_some() => p,
            _ => self.world_from_start.inverse() * pose,
        };
        // Sizes are fixed at construction, so encoding cannot fail here.
        let _ = self.pipeline.encode(start_from_robot, &self.depth_m, w, h, self.decision.last_command());
    }

    /// Frames the camera will not deliver in the coming episodes: control periods counted from
    /// 1 within each episode (fault injection, as the runtime's loop meets a dropped frame).
    pub fn set_dropped_frames(&mut self, periods: impl IntoIterator<Item = u32>) {
        self.dropped_frames = periods.into_iter().collect();
    }

    /// Applies `action` ∈ [−1, 1]² for one decision — `action_repeat` control periods (fewer
    /// when the episode ends first; more when the decision falls due in a period without a
    /// frame, as on the robot, where the next frame decides) — and rewards the decision once,
    /// as the paper rewards its timestep.
    ///
    /// Termination is checked every control period (a collision or a loss ends the episode
    /// where it happens), but the reward reads the decision as one step of eq. 7: the approach
    /// is the goal distance gained from the decision's start to its end, the RPE is measured
    /// from the decision's start pose to its end pose (Δt = 1 decision) and judged once against
    /// a window of the last decisions' RPEs. Checking every period and summing would charge the
    /// pose penalty up to `action_repeat` times per decision while the approach reward, which
    /// telescopes, stays the same.
    pub fn step(&mut self, action: [f32; 2]) -> StepResult {
        let start = (self.prev_truth, self.prev_est, self.prev_ate);
        self.trace.start_policy_pose = self.prev_policy_pose;
        self.trace.start_slam_xy = self.prev_slam_xy;
        self.trace.periods.clear();
        self.trace.repeat = self.episode.action_repeat.max(1);
        self.trace.slam_rules = self.pose_source == PoseSource::Slam;
        self.decision.decide(Some(action));
        let goal = [self.goal.x, self.goal.y];
        let (outcome, ate_m) = loop {
            let period = self.step_period();
            let outcome = period_outcome(&period.trace, goal, &self.reward_config, self.trace.slam_rules);
            if outcome.is_some() || (self.decision.due() && period.trace.sensed) {
                break (outcome, period.ate_m);
            }
        };
        let (truth0, est0, ate0) = start;
        let decision_rpe = match (est0, self.prev_est) {
            (Some(p0), Some(p1)) => Some(rpe(&truth0, &self.prev_truth, &p0, &p1)),
            _ => None,
        };
        self.trace.rpe_m = decision_rpe;
        self.trace.ate_prev_m = ate0;
        self.trace.ate_m = self.prev_ate;
        let facts = self.trace.facts(goal, self.trace.periods.len() - 1, outcome);
        let pose_bad = self.reward.judge_pose(&facts);
        let (reward, case) = pay(self.reward_kind, &self.reward_config, &facts, pose_bad);
        self.trace.pose_bad = pose_bad;
        let truncated = outcome == Some(Outcome::Timeout);
        StepResult {
            reward,
            terminated: outcome.is_some() && !truncated,
            truncated,
            info: StepInfo {
                outcome,
                reward_case: case,
                rpe_m: decision_rpe,
                ate_m,
                tracked_points: self.pipeline.tracker().tracked_points().count(),
                map_points: self.pipeline.tracker().map().points().len(),
                step: self.steps,
            },
        }
    }

    /// One control period: the decision step's command, physics, camera, SLAM and encoder;
    /// its trace is pushed onto the decision's.
    fn step_period(&mut self) -> Period {
        let e = self.episode;
        let command = self.decision.drive();
        let moved = self.sim.step(command.linear_mps, command.angular_radps, e.control_period_s);
        self.steps += 1;
        let truth = se2_to_se3(&self.sim.world_from_robot());
        let sensed = !self.dropped_frames.contains(&self.steps);
        // Without a frame SLAM's pose is the one it last gave.
        let est = if sensed { self.sense() } else { self.prev_est };
        let lost = est.is_none() && self.pose_source == PoseSource::Slam;
        let slam_pose = est.unwrap_or(truth);
        let (ate, diverged) = match est.filter(|_| sensed) {
            Some(p) => {
                let (pe, pt) = (se3_to_se2(&p), se3_to_se2(&truth));
                let dx = (pe.translation.x - pt.translation.x).abs();
                let dy = (pe.translation.y - pt.translation.y).abs();
                let dpsi = (pe.rotation.angle() - pt.rotation.angle())
                    .sin()
                    .atan2((pe.rotation.angle() - pt.rotation.angle()).cos())
                    .abs();
                let ate = (dx * dx + dy * dy).sqrt();
                (
                    Some(ate),
                    dx > e.max_position_error_m || dy > e.max_position_error_m || dpsi > e.max_heading_error_rad,
                )
            }
            None => (None, false),
        };
        self.prev_truth = truth;
        self.prev_est = est;
        self.prev_slam_xy = xy(&slam_pose);
        self.prev_ate = ate.unwrap_or(self.prev_ate);
        if sensed {
            self.encode(est, truth);
        }
        let trace = PeriodTrace {
            policy_pose: self.prev_policy_pose,
            slam_xy: self.prev_slam_xy,
            true_xy: xy(&truth),
            collided: moved.collided,
            lost: lost && sensed,
            diverged,
            timeout: self.steps >= e.max_steps,
            sensed,
            command,
        };
        self.trace.periods.push(trace);
        Period { trace, ate_m: ate }
    }
}

/// One control period of a decision: its trace, and the SLAM pose's error when a frame came.
struct Period {
    trace: PeriodTrace,
    ate_m: Option<f64>,
}

fn xy(p: &Isometry3<f64>) -> [f64; 2] {
    [p.translation.vector.x, p.translation.vector.y]
}

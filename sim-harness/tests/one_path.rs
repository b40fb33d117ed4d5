//! The one-path promise: the training environment (as evaluation runs it) and the runtime's
//! control loop on its embedded simulator, given the same policy, world, start, goal and noise
//! seed, decide on the same observations and send the same commands. Both stand on the same
//! simulated robot (`SimRobot`), SLAM and encoder (`Pipeline`), actor (`FrozenActor`) and
//! decision step (`DecisionStep`: hold, action mapping, speed limits and ramp); what differs is
//! the loop around them — the environment's episode against the runner's fixed-rate loop, the
//! SLAM map anchored at the true start pose in the world frame against the start-pose frame —
//! and this test is what keeps those two loops the same, with the shipped speed and
//! acceleration limits and a frame the camera drops.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use nalgebra::{Isometry3, Point2, Point3};
use slamnav_runtime::control::decision::DecisionStep;
use slamnav_runtime::control::governor::{Governor, GovernorConfig};
use slamnav_runtime::control::mission::{Mission, MissionRules};
use slamnav_runtime::control::runner::{RunOptions, Runner};
use slamnav_runtime::io::DriveCommand;
use slamnav_runtime::io::sink::log::Recording;
use slamnav_runtime::io::source::sim::SimPlatform;
use slamnav_runtime::pipeline::Pipeline;
use slamnav_runtime::policy::{FrozenActor, read_policy};
use slamnav_sim::episodes::{self, Split};
use slamnav_sim::eval::evaluation_env;
use slamnav_sim::mdp::env::{EpisodeConfig, PoseSource};
use slamnav_world::CameraConfig;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// Periods compared: 20 s of driving, 40 decisions of the shipped policy.
const PERIODS: usize = 200;
/// The shipped policy's camera.
const WIDTH: u32 = 320;
const HEIGHT: u32 = 240;
/// The camera drops the frame after this many control periods: one that falls on a decision
/// of the shipped policy (5 periods per decision), so that the decision waits for the next.
const DROPPED_FRAME: u32 = 15;
/// Commands and observations are compared for equality, to the last bit: both loops run SLAM
/// and the encoder in the same map frame (the start pose) on the same timestamps, so any
/// difference is a difference in what they compute. (When training's map was anchored in the
/// world frame, rounding made them drift apart: 3e-6 rad/s by period 198 on one episode, a
/// different observation after 96 periods on another.)
const TOLERANCE: f64 = 0.0;
const OBSERVATION_TOLERANCE: f32 = 0.0;

#[test]
fn training_and_the_runtime_decide_alike_and_send_the_same_commands() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let body = read_policy(&root.join("configs/policies/ours-24.policy")).unwrap();
    let world = slamnav_world::load_world("env1").unwrap();
    // env1's second evaluation episode (seed 1000009), with its own noise seed: the shipped
    // policy drives it for the 200 periods compared with tracking held (on the first, the
    // embedded default's, tracking is lost within seconds and the episode ends).
    let spec = episodes::resolve(&world, None, Split::Evaluation).unwrap().episodes[1];
    // The shipped runtime limits (configs/*.toml [limits]) are the governor's defaults.
    let limits = GovernorConfig::default();

    // Training's side: the environment evaluation steps, each decision held for its periods,
    // ramped by the robot's limits.
    let episode = EpisodeConfig {
        max_linear_accel_mps2: limits.max_linear_accel_mps2,
        max_angular_accel_radps2: limits.max_angular_accel_radps2,
        ..EpisodeConfig::default()
    }
    .with_action(&body.action);
    let mut env =
        evaluation_env(&world, CameraConfig::xtion(WIDTH, HEIGHT), episode, body.observation, PoseSource::Slam)
            .unwrap();
    env.set_dropped_frames([DROPPED_FRAME]);
    let mut actor = FrozenActor::new(&body, "ours-24").unwrap();
    let mut trained: Vec<DriveCommand> = Vec::new();
    let mut trained_decisions: Vec<Vec<f32>> = Vec::new();
    let mut observation = env.reset(&spec).to_vec();
    let mut long_decisions = 0;
    while trained.len() < PERIODS {
        let action = actor.act(&observation).expect("a well-formed observation");
        trained_decisions.push(observation.clone());
        let step = env.step(action);
        let periods = &env.last_decision().periods;
        long_decisions += usize::from(periods.len() > body.action.action_repeat as usize);
        trained.extend(periods.iter().map(|p| p.command));
        if step.terminated || step.truncated {
            break;
        }
        observation = env.observation().to_vec();
    }
    assert_eq!(long_decisions, 1, "the dropped frame made one decision wait for the next frame");

    // The runtime's side: the control loop on the embedded simulator, lock-step, with the
    // shipped limits and the same frame dropped.
    let (mut camera, drive, truth, pinhole, robot_from_camera) = SimPlatform::new(
        world.clone(),
        CameraConfig::xtion(WIDTH, HEIGHT),
        spec.start,
        body.action.control_period_s,
        spec.seed,
    );
    camera.drop_frames([u64::from(DROPPED_FRAME)]);
    let [gx, gy] = spec.goal_in_start_frame();
    let goal = Point2::new(gx, gy);
    let mut pipeline = Pipeline::new(pinhole, body.observation, robot_from_camera).unwrap();
    pipeline.reset(Isometry3::identity(), Point3::new(goal.x, goal.y, 0.0));
    let rules = MissionRules { map_frame: "map".into(), max_goal_distance_m: 50.0 };
    let mut mission = Mission::new(vec![goal], false, rules);
    let mut actor = FrozenActor::new(&body, "ours-24").unwrap();
    let mut drive = Recording::new(drive);
    let opts = RunOptions {
        period_s: body.action.control_period_s,
        realtime: false,
        max_duration_s: PERIODS as f64 * body.action.control_period_s,
        lost_timeout_s: 5.0,
        goal_tolerance_m: 0.5,
        status_every_s: 1e9,
        end_on_collision: true,
        frame_wait_s: 1.0,
        exit_without_frames_s: None,
    };
    let shutdown = AtomicBool::new(false);
    let mut runtime_decisions: Vec<Vec<f32>> = Vec::new();
    let mut record = |obs: &[f32], _: Option<[f32; 2]>| runtime_decisions.push(obs.to_vec());
    Runner {
        pipeline: &mut pipeline,
        actor: &mut actor,
        decision: DecisionStep::on_robot(body.action, &limits.speed_limits()),
        governor: Governor::new(limits),
        camera: &mut camera,
        drive: &mut drive,
        truth: Some(&truth),
        mission: &mut mission,
        goals: None,
        on_decision: Some(&mut record),
    }
    .run(&opts, &shutdown, |_| {})
    .unwrap();

    let n = trained.len().min(drive.sent.len());
    assert!(n >= 100, "both drove: training {} periods, runtime {}", trained.len(), drive.sent.len());
    assert!(trained[..n].iter().any(|c| c.linear_mps > 0.0), "the policy moves the robot");
    let ramped = trained[..n].windows(2).filter(|w| (w[1].angular_radps - w[0].angular_radps).abs() > 0.1 + 1e-9);
    assert_eq!(ramped.count(), 0, "ω never changes by more than the ramp allows (1 rad/s² × 0.1 s)");
    let decisions = trained_decisions.len().min(runtime_decisions.len());
    assert!(decisions >= 20, "{decisions} decisions compared");
    for (k, (t, r)) in trained_decisions.iter().zip(&runtime_decisions).take(decisions).enumerate() {
        // The observations first: a command that differs follows from an observation that did.
        let (at, worst) = t
            .iter()
            .zip(r)
            .map(|(a, b)| (a - b).abs())
            .enumerate()
            .fold((0, 0.0f32), |m, (i, d)| if d > m.1 { (i, d) } else { m });
        assert!(
            worst <= OBSERVATION_TOLERANCE,
            "decision {k}: observations differ by {worst} at input {at}: {} against {}",
            t[at],
            r[at]
        );
    }
    for (k, (t, (c, stop))) in trained.iter().zip(&drive.sent).take(n).enumerate() {
        assert!(stop.is_none(), "period {k}: the runtime stopped ({stop:?})");
        assert!(
            (c.linear_mps - t.linear_mps).abs() <= TOLERANCE && (c.angular_radps - t.angular_radps).abs() <= TOLERANCE,
            "period {k}: training commands {t:?}, the runtime {c:?}",
        );
    }
}

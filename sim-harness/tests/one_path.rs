//! The one-path promise: the training environment (as evaluation runs it) and the runtime's
//! control loop on its embedded simulator, given the same policy, world, start, goal and noise
//! seed, send the same commands. Both stand on the same simulated robot (`SimRobot`), SLAM and
//! encoder (`Pipeline`), actor (`FrozenActor`) and action mapping (`ActionSpec::command`); what
//! differs is the loop around them — the environment's decision hold against the runner's, the
//! SLAM map anchored at the true start pose in the world frame against the start-pose frame —
//! and this test is what keeps those two loops the same.

use nalgebra::{Isometry3, Point2, Point3};
use slamnav_runtime::control::governor::{Governor, GovernorConfig};
use slamnav_runtime::control::mission::{Mission, MissionRules};
use slamnav_runtime::control::runner::{RunOptions, Runner};
use slamnav_runtime::io::sim::SimPlatform;
use slamnav_runtime::io::sink::log::Recording;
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
/// Commands may differ by rounding only: the two loops express the same poses in two frames
/// (the world and the start pose), so the last bits differ and the difference grows slowly —
/// 2e-9 rad/s after 196 periods. A micrometre per second, far below anything a base executes.
const TOLERANCE: f64 = 1e-6;

#[test]
fn training_and_the_runtime_send_the_same_commands() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let body = read_policy(&root.join("configs/policies/ours-24.policy")).unwrap();
    let world = slamnav_world::load_world("env1").unwrap();
    // env1's first evaluation episode, as configs/sim.toml drives it, with its own noise seed.
    let spec = episodes::resolve(&world, None, Split::Evaluation).unwrap().episodes[0];

    // Training's side: the environment evaluation steps, each decision held for its periods.
    let episode = EpisodeConfig::default().with_action(&body.action);
    let mut env =
        evaluation_env(&world, CameraConfig::xtion(WIDTH, HEIGHT), episode, body.observation, PoseSource::Slam)
            .unwrap();
    let mut actor = FrozenActor::new(&body, "ours-24").unwrap();
    let mut trained = Vec::new();
    let mut observation = env.reset(&spec).to_vec();
    let mut periods = 0;
    while trained.len() < PERIODS {
        let action = actor.act(&observation).expect("a well-formed observation");
        let (v, w) = episode.action_spec().command(action);
        let step = env.step(action);
        // The periods this decision was held for (fewer where the episode ended).
        trained.extend(std::iter::repeat_n((v, w), (step.info.step - periods) as usize));
        periods = step.info.step;
        if step.terminated || step.truncated {
            break;
        }
        observation = env.observation().to_vec();
    }

    // The runtime's side: the control loop on the embedded simulator, lock-step, with a
    // governor that passes the policy's commands (acceleration limits out of the way).
    let (mut camera, drive, truth, pinhole, robot_from_camera) =
        SimPlatform::new(world.clone(), WIDTH, HEIGHT, spec.start, body.action.control_period_s, spec.seed);
    let (dx, dy) = (spec.goal[0] - spec.start[0], spec.goal[1] - spec.start[1]);
    let (cos, sin) = (spec.start[2].cos(), spec.start[2].sin());
    let goal = Point2::new(cos * dx + sin * dy, -sin * dx + cos * dy);
    let mut pipeline = Pipeline::new(pinhole, body.observation, robot_from_camera).unwrap();
    pipeline.reset(Isometry3::identity(), Point3::new(goal.x, goal.y, 0.0));
    let rules = MissionRules { map_frame: "map".into(), max_goal_distance_m: 50.0 };
    let mut mission = Mission::new(vec![goal], false, rules);
    let governor = GovernorConfig {
        max_linear_mps: body.action.max_linear_mps,
        max_angular_radps: body.action.max_angular_radps,
        max_linear_accel_mps2: 1e6,
        max_angular_accel_radps2: 1e6,
        ..GovernorConfig::default()
    };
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
    Runner {
        pipeline: &mut pipeline,
        actor: &mut actor,
        action: body.action,
        governor: Governor::new(governor),
        camera: &mut camera,
        drive: &mut drive,
        truth: Some(&truth),
        mission: &mut mission,
        goals: None,
    }
    .run(&opts, &shutdown, |_| {})
    .unwrap();

    let n = trained.len().min(drive.sent.len());
    assert!(n >= 100, "both drove: training {} periods, runtime {}", trained.len(), drive.sent.len());
    assert!(trained[..n].iter().any(|(v, _)| *v > 0.0), "the policy moves the robot");
    for (k, ((v, w), (c, stop))) in trained.iter().zip(&drive.sent).take(n).enumerate() {
        assert!(stop.is_none(), "period {k}: the runtime stopped ({stop:?})");
        assert!(
            (c.linear_mps - v).abs() < TOLERANCE && (c.angular_radps - w).abs() < TOLERANCE,
            "period {k}: training commands ({v}, {w}), the runtime ({}, {})",
            c.linear_mps,
            c.angular_radps
        );
    }
}

//! The runtime's motion-consistency check (`control::motion`) raises no false stop where the
//! shipped policy drives: on every shipped world's first evaluation episodes, each mismatch it
//! reports is checked against the simulator's truth, and a stop counts as false when the true
//! motion agreed with SLAM's (the robot did move as SLAM says, so SLAM was not fooled).

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use nalgebra::Isometry2;
use slamnav_runtime::control::motion::{MotionCheck, WINDOW_S};
use slamnav_runtime::io::DriveCommand;
use slamnav_runtime::policy::{FrozenActor, read_policy};
use slamnav_sim::episodes::{self, Split};
use slamnav_sim::eval::evaluation_env;
use slamnav_sim::mdp::env::{EpisodeConfig, PoseSource};
use slamnav_world::{CameraConfig, SHIPPED_WORLDS, load_world};
use std::collections::VecDeque;
use std::path::Path;

const EPISODES_PER_WORLD: usize = 3;
/// Decisions per episode at most (0.5 s each: 100 s).
const DECISIONS: usize = 200;
/// SLAM's and the true motion over the window agree within this (a fooled SLAM disagrees by
/// more), metres and radians.
const AGREE_M: f64 = 0.03;
const AGREE_RAD: f64 = 0.05;

fn xy_yaw(p: &Isometry2<f64>) -> [f64; 3] {
    [p.translation.x, p.translation.y, p.rotation.angle()]
}

#[test]
fn the_motion_check_raises_no_false_stop_on_the_shipped_worlds() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let body = read_policy(&root.join("configs/policies/ours-24.policy")).unwrap();
    let episode = EpisodeConfig::default().with_action(&body.action);
    let decision_s = body.action.decision_period_s();
    let (mut false_stops, mut justified, mut windows, mut travelled_m) = (0, 0, 0_usize, 0.0);
    for (name, _) in SHIPPED_WORLDS {
        let world = load_world(name).unwrap();
        let Ok(set) = episodes::resolve(&world, None, Split::Evaluation) else { continue };
        let mut env =
            evaluation_env(&world, CameraConfig::xtion(320, 240), episode, body.observation, PoseSource::Slam).unwrap();
        let mut actor = FrozenActor::new(&body, "ours-24").unwrap();
        for spec in set.episodes.iter().take(EPISODES_PER_WORLD) {
            let mut observation = env.reset(spec).to_vec();
            let mut check = MotionCheck::new();
            // (time, SLAM pose, true pose) of each decision's end, the last window's worth.
            let mut history: VecDeque<(f64, Option<[f64; 3]>, [f64; 3])> = VecDeque::new();
            for k in 0..DECISIONS {
                let t = k as f64 * decision_s;
                let action = actor.act(&observation).unwrap();
                let (v, w) = body.action.command(action);
                check.commanded(t, DriveCommand { linear_mps: v, angular_radps: w });
                let before = env.robot().world_from_robot;
                let step = env.step(action);
                travelled_m += (env.robot().world_from_robot.translation.vector - before.translation.vector).norm();
                observation = env.observation().to_vec();
                let t_end = t + decision_s;
                let slam = env.estimated_pose().map(|p| xy_yaw(&p));
                let truth = xy_yaw(&env.robot().world_from_robot);
                history.push_back((t_end, slam, truth));
                while history.front().is_some_and(|(t0, _, _)| t_end - t0 > WINDOW_S + 1e-9) {
                    history.pop_front();
                }
                if let Some(m) = check.observe(t_end, slam) {
                    // Did the truth move as SLAM says over the window?
                    let first = history.front().unwrap();
                    let agrees = match (first.1, slam) {
                        (Some(s0), Some(s1)) => {
                            let d_slam = [s1[0] - s0[0], s1[1] - s0[1], s1[2] - s0[2]];
                            let (t0, t1) = (first.2, truth);
                            let d_true = [t1[0] - t0[0], t1[1] - t0[1], t1[2] - t0[2]];
                            (d_slam[0] - d_true[0]).hypot(d_slam[1] - d_true[1]) < AGREE_M
                                && (d_slam[2] - d_true[2]).sin().abs() < AGREE_RAD
                        }
                        _ => false,
                    };
                    if agrees && step.info.outcome.is_none() {
                        false_stops += 1;
                        println!("{name} seed {}: false stop at {t_end:.1} s: {m}", spec.seed);
                    } else {
                        justified += 1;
                        println!(
                            "{name} seed {}: stop at {t_end:.1} s, SLAM fooled or the robot stuck: {m}",
                            spec.seed
                        );
                    }
                    break;
                }
                if history.len() > 1 && history.iter().all(|h| h.1.is_some()) {
                    windows += 1;
                }
                if step.terminated || step.truncated {
                    break;
                }
            }
        }
    }
    println!("{windows} tracked windows, {travelled_m:.1} m driven, {justified} justified stops, {false_stops} false");
    assert!(windows > 100 && travelled_m > 5.0, "too little driving to judge: {windows} windows, {travelled_m} m");
    assert_eq!(false_stops, 0);
}

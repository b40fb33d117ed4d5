//! Robot motion, collisions and episode sampling.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

mod common;

use nalgebra::{Isometry2, Point2, Vector2};
use slamnav_world::{DiffDrive, EpisodeSampler, RobotConfig, SamplerConfig, World, load_world};

#[test]
fn collision_exactly_at_contact() {
    let world = common::hall(
        r#"
[[walls]]
start = [2.0, -3.0]
end = [2.0, 3.0]
surface = "wall"
"#,
    );
    let cfg = RobotConfig::default();
    let r = cfg.radius_m;
    // Ends 1 mm short of contact: no collision, full distance.
    let mut robot = DiffDrive::new(cfg, Isometry2::new(Vector2::new(2.0 - r - 0.501, 0.0), 0.0));
    let out = robot.step(&world, 0.5, 0.0, 1.0);
    assert!(!out.collided);
    assert!((robot.position().x - (2.0 - r - 0.001)).abs() < 1e-9);
    // The next step touches the wall: stops at contact.
    let out = robot.step(&world, 0.5, 0.0, 1.0);
    assert!(out.collided);
    assert!((robot.position().x - (2.0 - r)).abs() < 1e-5, "stopped at {}", robot.position().x);
    assert!(robot.in_collision(&world, &robot.world_from_robot));
    // Turning in place at contact is still contact.
    assert!(robot.step(&world, 0.0, 0.5, 0.1).collided);
}

#[test]
fn collision_with_furniture_on_an_arc() {
    let world = common::hall(
        r#"
[surfaces.crate]
kind = "abstract"
[[boxes]]
rect = { centre = [1.0, 1.0], size = [0.4, 0.4] }
height_m = 0.5
surface = "crate"
"#,
    );
    let mut robot = DiffDrive::new(RobotConfig::default(), Isometry2::new(Vector2::new(0.0, 0.0), 0.0));
    // A left arc of radius 1 m around (0, 1) passes through the box at (1, 1).
    let mut hit = false;
    for _ in 0..100 {
        if robot.step(&world, 0.2, 0.2, 0.1).collided {
            hit = true;
            break;
        }
    }
    assert!(hit);
    let c = world.clearance(&robot.position());
    assert!((c - robot.config.radius_m).abs() < 1e-5, "stopped with clearance {c}");
}

#[test]
fn sampled_episodes_respect_distance_clearance_and_reachability() {
    let world = load_world("gallery").expect("gallery ships");
    let cfg = SamplerConfig::default();
    let robot = RobotConfig::default();
    let sampler = EpisodeSampler::new(&world, robot.radius_m, cfg);
    for seed in 0..200 {
        let e = sampler.sample(seed).expect("gallery has room for episodes");
        let d = e.distance_m();
        assert!((cfg.min_goal_m..=cfg.max_goal_m).contains(&d), "seed {seed}: distance {d}");
        let (s, g) = (Point2::new(e.start[0], e.start[1]), Point2::new(e.goal[0], e.goal[1]));
        assert!(world.clearance(&s) > robot.radius_m + cfg.margin_m);
        assert!(world.clearance(&g) > robot.radius_m + cfg.margin_m);
        assert!(sampler.grid().connected(&s, &g));
        assert!(world.spawn.iter().any(|r| r.contains(&s)) && world.spawn.iter().any(|r| r.contains(&g)));
    }
    assert_eq!(sampler.sample(17).unwrap(), sampler.sample(17).unwrap(), "deterministic by seed");
    assert_ne!(sampler.sample(17).unwrap(), sampler.sample(18).unwrap());
}

/// Two rooms with no door: goals are never drawn in the room the start cannot reach.
#[test]
fn goals_are_reachable_not_just_near() {
    let world = common::hall(
        r#"
[[walls]]
start = [0.0, -10.0]
end = [0.0, 10.0]
surface = "wall"
"#,
    );
    let robot = RobotConfig::default();
    let sampler = EpisodeSampler::new(&world, robot.radius_m, SamplerConfig::default());
    let mut crossings_available = 0;
    for seed in 0..300 {
        let e = sampler.sample(seed).unwrap();
        assert_eq!(e.start[0] > 0.0, e.goal[0] > 0.0, "seed {seed}: start and goal on opposite sides of a closed wall");
        if e.start[0].abs() < 2.0 {
            crossings_available += 1;
        }
    }
    // Starts near the dividing wall exist, so a distance-only sampler would have crossed it.
    assert!(crossings_available > 10);
    // With a door, the two halves connect.
    let door = common::hall(
        r#"
[[walls]]
start = [0.0, -10.0]
end = [0.0, -0.5]
surface = "wall"
[[walls]]
start = [0.0, 0.5]
end = [0.0, 10.0]
surface = "wall"
"#,
    );
    let s2 = EpisodeSampler::new(&door, robot.radius_m, SamplerConfig::default());
    assert!(s2.grid().connected(&Point2::new(-2.0, 0.0), &Point2::new(2.0, 0.0)));
    assert!(sampler.grid().connected(&Point2::new(-2.0, 0.0), &Point2::new(-2.0, 5.0)));
    assert!(!sampler.grid().connected(&Point2::new(-2.0, 0.0), &Point2::new(2.0, 0.0)));
}

#[test]
fn shipped_worlds_load_and_have_tours_inside_free_space() {
    for (name, _) in slamnav_world::SHIPPED_WORLDS {
        let world: World = load_world(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(!world.spawn.is_empty());
        if let Some((pts, _)) = &world.tour {
            for p in pts {
                assert!(
                    world.clearance(p) > RobotConfig::default().radius_m,
                    "{name}: tour waypoint {p} is in collision"
                );
            }
        }
    }
}

/// A command or period that is not a finite number leaves the robot where it is, with a finite
/// pose (`clamp` alone would carry a NaN into the pose, and from there into the renderer).
#[test]
fn a_non_finite_command_moves_nothing() {
    let world = common::hall("");
    let start = Isometry2::new(Vector2::new(0.5, -0.25), 0.4);
    let mut robot = DiffDrive::new(RobotConfig::default(), start);
    for (v, w, dt) in [
        (f64::NAN, 0.0, 0.1),
        (0.2, f64::NAN, 0.1),
        (f64::INFINITY, 0.1, 0.1),
        (0.2, f64::NEG_INFINITY, 0.1),
        (0.2, 0.1, f64::NAN),
        (0.2, 0.1, -0.1),
    ] {
        let out = robot.step(&world, v, w, dt);
        assert!(!out.collided && out.distance_m == 0.0, "({v}, {w}, {dt}): {out:?}");
        assert_eq!(robot.world_from_robot, start, "({v}, {w}, {dt}) moved the robot");
    }
    // A finite command still moves it.
    assert!(robot.step(&world, 0.2, 0.1, 0.1).distance_m > 0.0);
}

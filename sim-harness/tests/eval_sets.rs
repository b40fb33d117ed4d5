//! The committed evaluation sets are what the seeded sampler produces, and every episode in
//! them is valid. If the sampler changes on purpose, regenerate them with
//! `slamnav-sim episodes --world W --out configs/eval/W.json` — results are only comparable
//! on identical sets.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use nalgebra::Point2;
use slamnav_sim::episodes::{self, Split};
use slamnav_world::{EpisodeSampler, RobotConfig, SamplerConfig, load_world};
use std::path::PathBuf;

#[test]
fn committed_sets_match_the_sampler_and_are_valid() {
    let shipped: Vec<&str> = slamnav_world::SHIPPED_WORLDS.iter().map(|(n, _)| *n).collect();
    for (world, _, _) in episodes::SHIPPED_EVAL_SETS {
        assert!(shipped.contains(world), "configs/eval holds a set of '{world}', which is no shipped world");
    }
    for (name, split) in shipped.into_iter().flat_map(|n| [(n, Split::Evaluation), (n, Split::Validation)]) {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join(episodes::shipped_set_path(name, split));
        let set = episodes::load(&path).unwrap();
        assert_eq!((set.world.as_str(), set.split), (name, split));
        assert_eq!(set.episodes.len(), 100, "{name}");
        let world = load_world(name).unwrap();
        assert_eq!(set.world_version, world.version, "{name}: drawn in another version of the world");
        assert_eq!(episodes::resolve(&world, None, split).unwrap(), set, "{name}: the embedded set is the file");
        let again = episodes::generate(&world, 100, split, split.seed_base()).unwrap();
        assert_eq!(again, set, "{name}: the committed set no longer matches the sampler");
        let robot = RobotConfig::default();
        let cfg = SamplerConfig::default();
        let sampler = EpisodeSampler::new(&world, robot.radius_m, cfg);
        for e in &set.episodes {
            let d = e.distance_m();
            assert!((cfg.min_goal_m..=cfg.max_goal_m).contains(&d), "{name} seed {}: {d} m", e.seed);
            let (s, g) = (Point2::new(e.start[0], e.start[1]), Point2::new(e.goal[0], e.goal[1]));
            assert!(world.clearance(&s) > robot.radius_m && world.clearance(&g) > robot.radius_m);
            assert!(sampler.grid().connected(&s, &g));
        }
    }
}

#[test]
fn validation_and_evaluation_sets_never_overlap() {
    for (name, _) in slamnav_world::SHIPPED_WORLDS {
        let name = *name;
        let world = load_world(name).unwrap();
        let eval = episodes::resolve(&world, None, Split::Evaluation).unwrap();
        let val = episodes::resolve(&world, None, Split::Validation).unwrap();
        for v in &val.episodes {
            for e in &eval.episodes {
                assert_ne!(v.seed, e.seed, "{name}: seed {} in both sets", v.seed);
                assert!(v.start != e.start || v.goal != e.goal, "{name}: the same episode in both sets");
            }
        }
        // Asking for one split never gives the other.
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join(episodes::shipped_set_path(name, Split::Validation));
        let e = episodes::resolve(&world, Some(&path), Split::Evaluation).unwrap_err().to_string();
        assert!(e.contains("validation set"), "{e}");
    }
}

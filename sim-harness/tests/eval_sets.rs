//! The committed evaluation sets are what the seeded sampler produces, and every episode in
//! them is valid. If the sampler changes on purpose, regenerate them with
//! `slamnav-sim episodes --world W --out configs/eval/W.json` — results are only comparable
//! on identical sets.

use nalgebra::Point2;
use slamnav_sim::commands::episodes;
use slamnav_world::{EpisodeSampler, RobotConfig, SamplerConfig, load_world};
use std::path::PathBuf;

#[test]
fn committed_sets_match_the_sampler_and_are_valid() {
    for name in ["gallery", "env1", "env2", "env3"] {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs/eval").join(format!("{name}.json"));
        let set = episodes::load(&path).unwrap();
        assert_eq!(set.world, name);
        assert_eq!(set.episodes.len(), 100, "{name}");
        let world = load_world(name).unwrap();
        let again = episodes::generate(&world, 100, set.seed_base).unwrap();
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

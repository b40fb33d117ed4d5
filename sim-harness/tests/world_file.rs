//! A world is data: a world file that is not shipped, with episode sets made for it, goes
//! through every command that takes a world — `episodes`, `hazards`, `baseline`, `calibrate`,
//! `eval` and `train` — through the binary, without a line of code naming it.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use std::path::Path;
use std::process::{Command, Output};

/// A 4.5 × 3.5 m room, books on two walls, posters on one, plain paint on the fourth.
const ROOM: &str = r#"
name = "test-room"
version = 3
ceiling_height_m = 2.5
camera_height_m = 0.45
floor = "carpet"
ceiling = "plain"
[surfaces.plain]
kind = "plain"
[surfaces.carpet]
kind = "carpet"
seed = 5
[surfaces.books]
kind = "books"
seed = 6
[surfaces.posters]
kind = "posters"
seed = 7
[[walls]]
start = [0.0, 0.0]
end = [4.5, 0.0]
surface = "books"
[[walls]]
start = [4.5, 0.0]
end = [4.5, 3.5]
surface = "posters"
[[walls]]
start = [4.5, 3.5]
end = [0.0, 3.5]
surface = "books"
[[walls]]
start = [0.0, 3.5]
end = [0.0, 0.0]
surface = "plain"
[[spawn]]
name = "room"
min = [0.4, 0.4]
max = [4.1, 3.1]
"#;

const PRESET: &str = r#"
method = "ours-24"
world = "WORLD"
pose_source = "slam"
[observation]
variant = "full"
regions = 24
[reward]
kind = "dynamic-rpe"
[episode]
max_steps = 40
[training]
total_steps = 120
envs = 1
warmup_steps = 40
buffer_capacity = 500
updates_per_step = 0.5
checkpoint_every_steps = 60
eval_every_steps = 60
eval_episodes = 2
[training.learner]
actor_hidden = [16, 16]
critic_hidden = [16, 16]
batch_size = 8
"#;

fn sim(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_slamnav-sim")).args(args).output().expect("slamnav-sim runs");
    assert!(out.status.success(), "slamnav-sim {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn last_json(out: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.lines().last().expect("output")).expect("JSON")
}

fn path(p: &Path) -> &str {
    p.to_str().expect("UTF-8 temp path")
}

#[test]
fn a_world_file_trains_evaluates_calibrates_and_maps() {
    let dir = tempfile::tempdir().unwrap();
    let world = dir.path().join("room.toml");
    std::fs::write(&world, ROOM).unwrap();
    let (eval, val) = (dir.path().join("room.json"), dir.path().join("room.validation.json"));
    sim(&["episodes", "--world", path(&world), "--count", "3", "--out", path(&eval)]);
    sim(&["episodes", "--world", path(&world), "--split", "validation", "--count", "3", "--out", path(&val)]);
    let set: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&val).unwrap()).unwrap();
    assert_eq!((set["world"].as_str(), set["world_version"].as_u64()), (Some("test-room"), Some(3)));

    // The hazard map: every heading sees texture within range except towards the plain wall.
    // (160 × 120 keeps the test quick; the figures' meaning is the same at any size.)
    let small = ["--width", "160", "--height", "120"];
    let h = last_json(&sim(&[
        &["hazards", "--world", path(&world), "--set", path(&eval), "--episodes", "2", "--json"][..],
        &small,
    ]
    .concat()));
    assert_eq!(h["world"], "test-room");
    assert!(h["reachable_cells"].as_u64().unwrap() > 50, "{h}");
    let hazardous = h["hazardous_heading_share"].as_f64().unwrap();
    assert!(hazardous > 0.0 && hazardous < 0.6, "one plain wall of four: {hazardous}");
    assert_eq!(h["episodes"], 2);
    assert_eq!(h["controller"], "greedy-slam");
    // A policy's losses are judged the same way, on the pose its method sees.
    let policy = format!("{}/../configs/policies/np-gt.policy", env!("CARGO_MANIFEST_DIR"));
    let hp =
        last_json(&sim(&[
            &[
                "hazards",
                "--world",
                path(&world),
                "--set",
                path(&eval),
                "--episodes",
                "1",
                "--json",
                "--policy",
                &policy,
            ][..],
            &small,
        ]
        .concat()));
    assert_eq!((hp["controller"].as_str(), hp["episodes"].as_u64()), (Some(policy.as_str()), Some(1)), "{hp}");
    assert!(hp["controller_success"].as_f64().is_some_and(|s| (0.0..=1.0).contains(&s)), "{hp}");
    assert_eq!(hp["hazardous_heading_share"], h["hazardous_heading_share"], "the same map");

    // Calibration needs the paper's ratio for a world that stands in for none of its scenes.
    let c = last_json(&sim(&[
        "calibrate",
        "--world",
        path(&world),
        "--set",
        path(&eval),
        "--episodes",
        "2",
        "--paper-ratio",
        "0.54",
        "--json",
        "--width",
        "160",
        "--height",
        "120",
    ]));
    assert_eq!(c["figures"]["episodes"], 2);
    assert_eq!(c["hazards"]["world"], "test-room");

    let policy = format!("{}/../configs/policies/np-gt.policy", env!("CARGO_MANIFEST_DIR"));
    let e = last_json(&sim(&[
        "eval",
        "--policy",
        &policy,
        "--world",
        path(&world),
        "--set",
        path(&eval),
        "--episodes",
        "2",
        "--json",
    ]));
    assert_eq!(e["episodes"], 2, "{e}");

    // Training on the file with its own validation set, recorded in the run.
    let preset = dir.path().join("preset.toml");
    std::fs::write(&preset, PRESET.replace("WORLD", path(&world))).unwrap();
    let run = dir.path().join("run");
    let t = last_json(&sim(&[
        "train",
        "--config",
        path(&preset),
        "--set",
        path(&val),
        "--out",
        path(&run),
        "--quiet",
        "--json",
    ]));
    assert_eq!(t["steps"], 120, "{t}");
    let recorded = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(recorded.contains("validation_set") && recorded.contains("room.validation.json"), "{recorded}");

    // Without a set, a world file has no validation set to train against: refused up front.
    let out = Command::new(env!("CARGO_BIN_EXE_slamnav-sim"))
        .args(["train", "--config", path(&preset), "--out", path(&dir.path().join("run2")), "--quiet"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no committed validation set") && err.contains("--set"), "{err}");
}

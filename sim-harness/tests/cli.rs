//! The `slamnav-sim` binary as a user runs it.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_runtime::dataset::png_io;
use std::path::Path;
use std::process::Command;

fn sim(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_slamnav-sim")).args(args).output().expect("slamnav-sim runs")
}

/// The last stdout line, parsed as the one JSON object `--json` promises.
fn last_json(out: &std::process::Output) -> serde_json::Value {
    assert!(out.status.success(), "failed: {}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().last().expect("some output");
    serde_json::from_str(line).unwrap_or_else(|e| panic!("last line is not JSON ({e}): {line}"))
}

#[test]
fn render_writes_images_and_reports_json() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let report = last_json(&sim(&[
        "render",
        "--world",
        "gallery",
        "--pose",
        "1.5,1.3,0.3",
        "--out",
        out,
        "--width",
        "320",
        "--height",
        "240",
        "--json",
    ]));
    assert!(report["render_ms"].as_f64().unwrap() > 0.0);
    let valid = report["valid_depth_fraction"].as_f64().unwrap();
    assert!(valid > 0.3 && valid <= 1.0, "{valid}");
    let rgb = png_io::read(&dir.path().join("rgb.png")).unwrap();
    assert_eq!((rgb.width, rgb.height, rgb.channels, rgb.bit_depth), (320, 240, 3, 8));
    let depth = png_io::read(&dir.path().join("depth.png")).unwrap();
    assert_eq!((depth.width, depth.height, depth.channels, depth.bit_depth), (320, 240, 1, 16));
    let valid_px = depth.samples.iter().filter(|&&d| d > 0).count() as f64 / depth.samples.len() as f64;
    assert!((valid_px - valid).abs() < 1e-9, "depth.png agrees with the reported valid fraction");
    assert!(depth.samples.iter().all(|&d| d == 0 || (500..=4000).contains(&d)), "millimetres in range");
    assert!(dir.path().join("map.png").exists());
}

#[test]
fn record_writes_a_tum_folder() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let report = last_json(&sim(&[
        "record",
        "--world",
        "gallery",
        "--frames",
        "40",
        "--out",
        seq.to_str().unwrap(),
        "--width",
        "160",
        "--height",
        "120",
        "--json",
    ]));
    assert_eq!(report["frames"].as_u64(), Some(40));
    let lines = |name: &str| -> Vec<String> {
        std::fs::read_to_string(seq.join(name))
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(String::from)
            .collect()
    };
    let (rgb, depth, gt) = (lines("rgb.txt"), lines("depth.txt"), lines("groundtruth.txt"));
    assert_eq!((rgb.len(), depth.len(), gt.len()), (40, 40, 40));
    let mut last_t = -1.0;
    for (r, g) in rgb.iter().zip(&gt) {
        let (t, file) = r.split_once(' ').unwrap();
        let t: f64 = t.parse().unwrap();
        assert!(t > last_t, "timestamps increase");
        last_t = t;
        assert!(Path::new(&seq.join(file)).exists(), "{file}");
        let f: Vec<f64> = g.split_whitespace().map(|x| x.parse().unwrap()).collect();
        assert_eq!(f.len(), 8, "timestamp tx ty tz qx qy qz qw");
        assert_eq!(f[0], t);
        let qn = (f[4] * f[4] + f[5] * f[5] + f[6] * f[6] + f[7] * f[7]).sqrt();
        assert!((qn - 1.0).abs() < 1e-5);
        assert!((f[3] - 0.45).abs() < 1e-6, "camera height of the gallery");
    }
    // Depth PNGs use TUM's factor: 5000 per metre.
    let (_, first_depth) = depth[0].split_once(' ').unwrap();
    let d = png_io::read(&seq.join(first_depth)).unwrap();
    assert!(d.samples.iter().all(|&v| v == 0 || (2500..=20000).contains(&v)), "0.5–4 m × 5000");
    let cam = std::fs::read_to_string(seq.join("camera.toml")).unwrap();
    assert!(cam.contains("width = 160") && cam.contains("depth_factor = 5000"));
}

#[test]
fn bad_input_fails_with_a_clear_message() {
    let out = sim(&["render", "--world", "no_such_world.toml", "--pose", "0,0,0", "--out", "/tmp/never"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no_such_world.toml") && err.contains("cannot read"), "{err}");
    let out = sim(&["render", "--world", "gallery", "--pose", "1,2", "--out", "/tmp/never"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected X,Y,YAW"));
}

#[test]
fn worlds_lists_every_shipped_world() {
    let report = last_json(&sim(&["worlds", "--json"]));
    let worlds = report["worlds"].as_array().unwrap();
    assert_eq!(worlds.len(), slamnav_world::SHIPPED_WORLDS.len());
    for w in worlds {
        assert!(w["free_area_m2"].as_f64().unwrap() > 5.0, "{w}");
        let p = w["plain_fraction"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&p));
    }
    let gallery = worlds.iter().find(|w| w["name"] == "gallery").unwrap();
    assert_eq!(gallery["plain_fraction"].as_f64(), Some(0.0), "the gallery is textured everywhere");
}

/// `worlds --world` describes a world file as it does a shipped world.
#[test]
fn worlds_describes_a_world_file() {
    let file = format!("{}/../docs/runs/calibration/candidates/env1-v2a.toml", env!("CARGO_MANIFEST_DIR"));
    let report = last_json(&sim(&["worlds", "--json", "--world", &file, "--world", "env1-harsh"]));
    let worlds = report["worlds"].as_array().unwrap();
    assert_eq!(worlds.len(), 2);
    let (candidate, shipped) = (&worlds[0], &worlds[1]);
    assert_eq!((candidate["name"].as_str(), shipped["name"].as_str()), (Some("env1"), Some("env1-harsh")));
    assert!(
        candidate["plain_fraction"].as_f64().unwrap() < shipped["plain_fraction"].as_f64().unwrap(),
        "the candidate has texture on more walls: {candidate} vs {shipped}"
    );
}

#[test]
fn calibrate_threshold_reports_the_90th_percentile() {
    let r = last_json(&sim(&[
        "calibrate-threshold",
        "--world",
        "gallery",
        "--steps",
        "150",
        "--width",
        "160",
        "--height",
        "120",
        "--json",
    ]));
    let (t, med, p99) =
        (r["threshold_m"].as_f64().unwrap(), r["median_m"].as_f64().unwrap(), r["p99_m"].as_f64().unwrap());
    assert!(r["samples"].as_u64().unwrap() > 50, "{r}");
    assert!(med <= t && t <= p99, "median {med} ≤ threshold {t} ≤ p99 {p99}");
    assert!(t > 0.0 && t < 0.1);
}

#[test]
fn baseline_reports_rates_that_add_up() {
    let out = sim(&["baseline", "--world", "gallery", "--controller", "greedy-gt", "--episodes", "3", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v = last_json(&out);
    let rate = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k} missing in {v}"));
    let sum: f64 = ["success_rate", "slam_lost_rate", "collision_rate", "timeout_rate", "pose_diverged_rate"]
        .iter()
        .map(|k| rate(k))
        .sum();
    assert!((sum - 1.0).abs() < 1e-9, "outcome rates sum to {sum}");
    assert_eq!(rate("slam_lost_rate"), 0.0, "the ground-truth controller never ends on SLAM loss");
    assert!(v["mean_final_loc_error_m"].is_number() || v["mean_final_loc_error_m"].is_null());
    assert_eq!(v["episodes"], 3);

    let bad = sim(&["baseline", "--world", "gallery", "--controller", "greedy-gt", "--set", "/nonexistent/set.json"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("/nonexistent/set.json"));
}

#[test]
fn learner_commands_run() {
    let out = sim(&["bench-td3", "--batch", "8", "--updates", "3", "--obs-dims", "10", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(last_json(&out)["median_ms"].as_f64().unwrap() > 0.0);
    // A short Pendulum run: the command works end to end (the 20k-step result is a benchmark).
    let out = sim(&["learner-check", "--steps", "600", "--warmup", "300", "--eval-episodes", "1", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v = last_json(&out);
    let ret = v["eval_mean_return"].as_f64().unwrap();
    assert!(ret <= 0.0 && ret > -3300.0, "Pendulum returns lie in [−16.3·200, 0]: {ret}");
}

/// `eval` runs a policy on the pose its method trained on unless told otherwise: NP-GT on the
/// true pose, so that its figure is NP-GT's and not NP-GT's policy lost on SLAM.
#[test]
fn eval_takes_the_pose_source_from_the_policy_s_method() {
    let policies = format!("{}/../configs/policies", env!("CARGO_MANIFEST_DIR"));
    let run = |policy: &str, extra: &[&str]| {
        let file = format!("{policies}/{policy}");
        let mut args = vec!["eval", "--policy", &file, "--world", "gallery", "--episodes", "1", "--json"];
        args.extend_from_slice(extra);
        last_json(&sim(&args))["pose_source"].clone()
    };
    assert_eq!(run("np-gt.policy", &[]), "ground-truth");
    assert_eq!(run("np-slam.policy", &[]), "slam");
    assert_eq!(run("np-gt.policy", &["--pose-source", "slam"]), "slam", "an explicit choice wins");
}

/// The report lists every episode's outcome in the set's order, and the rates are theirs.
#[test]
fn eval_reports_each_episodes_outcome() {
    let file = format!("{}/../configs/policies/np-gt.policy", env!("CARGO_MANIFEST_DIR"));
    let v = last_json(&sim(&["eval", "--policy", &file, "--world", "gallery", "--episodes", "2", "--json"]));
    let per = v["per_episode"].as_array().unwrap();
    assert_eq!(per.iter().map(|e| e["index"].as_u64().unwrap()).collect::<Vec<_>>(), [0, 1]);
    let successes = per.iter().filter(|e| e["outcome"] == "success").count() as f64;
    assert_eq!(successes / 2.0, v["success_rate"].as_f64().unwrap());
    assert!(per.iter().all(|e| e["steps"].as_u64().unwrap() > 0 && e["path_length_m"].as_f64().unwrap() >= 0.0));
}

#[test]
fn slam_check_writes_one_named_column_per_field_and_agrees_with_its_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let report = last_json(&sim(&[
        "slam-check",
        "--world",
        "gallery",
        "--frames",
        "60",
        "--width",
        "320",
        "--height",
        "240",
        "--frames-out",
        out,
        "--json",
    ]));
    let text = std::fs::read_to_string(dir.path().join("gallery-320-1.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 60);
    assert!(rows.iter().all(|r| r.len() == header.len()), "every row has a value per column: {header:?}");
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    let (state, keypoints, with_depth, error) =
        (col("state"), col("keypoints"), col("keypoints_with_depth"), col("error_m"));
    let ok_rows: Vec<&Vec<&str>> = rows.iter().filter(|r| r[state] == "ok").collect();
    let tour = &report["tours"][0];
    assert_eq!(ok_rows.len() as u64, tour["ok_frames"].as_u64().unwrap());
    for r in &rows {
        assert!(r[with_depth].parse::<usize>().unwrap() <= r[keypoints].parse::<usize>().unwrap());
    }
    // The error column is the one the report's worst Ok error is taken from.
    let worst = ok_rows.iter().map(|r| r[error].parse::<f64>().unwrap()).fold(0.0, f64::max);
    assert!((worst - tour["worst_ok_error_m"].as_f64().unwrap()).abs() < 1e-4, "{worst} against {tour}");
}

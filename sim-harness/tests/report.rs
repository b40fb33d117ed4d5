//! `report` end to end on two tiny runs: the page has every table with measured cells, the
//! PNGs exist, evaluations are cached by checkpoint step, and a held action (action_repeat)
//! trains with budgets in control periods.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_sim::commands::report::{ReportOptions, run};
use slamnav_sim::experiment::run::Run;
use slamnav_sim::experiment::train::{Quiet, train};
use slamnav_sim::method::MethodConfig;
use std::path::Path;

fn tiny(method: &str, variant: &str, reward: &str, action_repeat: u32) -> String {
    format!(
        r#"
method = "{method}"
world = "gallery"
pose_source = "slam"
[observation]
variant = "{variant}"
regions = 24
[reward]
kind = "{reward}"
[episode]
max_steps = 30
action_repeat = {action_repeat}
[training]
total_steps = 60
envs = 2
warmup_steps = 20
buffer_capacity = 500
updates_per_step = 0.5
checkpoint_every_steps = 60
eval_every_steps = 60
eval_episodes = 1
[training.learner]
actor_hidden = [16, 16]
critic_hidden = [16, 16]
batch_size = 8
"#
    )
}

/// Options for a report on the gallery world; each test overrides what it checks.
fn options(runs: Vec<std::path::PathBuf>, out: std::path::PathBuf, episodes: usize) -> ReportOptions {
    ReportOptions {
        runs,
        out,
        images: None,
        worlds: vec!["gallery".into()],
        episodes,
        threads: 1,
        notes: None,
        command: "slamnav-sim report …".into(),
        at_steps: None,
        chosen: false,
    }
}

fn train_tiny(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(&cfg, text).unwrap();
    let run_dir = dir.join(name);
    let run = Run::create(&run_dir, MethodConfig::load(&cfg).unwrap()).unwrap();
    train(&run, None, &mut Quiet).unwrap();
    run_dir
}

#[test]
fn report_measures_every_table_and_caches_by_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let ours = train_tiny(dir.path(), "ours", &tiny("ours-24", "full", "dynamic-rpe", 1));
    let np = train_tiny(dir.path(), "np", &tiny("np-slam", "no-point-distribution", "naive", 1));
    let notes = dir.path().join("notes.md");
    std::fs::write(&notes, "A human reading.\n").unwrap();
    let out = dir.path().join("docs/results.md");
    std::fs::create_dir_all(out.parent().unwrap()).unwrap();
    let opts =
        ReportOptions { threads: 2, notes: Some(notes), ..options(vec![ours.clone(), np.clone()], out.clone(), 2) };
    let page = run(&opts).unwrap();
    assert_eq!(std::fs::read_to_string(&out).unwrap(), page);
    for heading in
        ["## Budget", "## Table 1", "## Table 2", "## Table 4", "## Localisation error", "## Figure 5", "## Figure 6"]
    {
        assert!(page.contains(heading), "missing {heading}");
    }
    assert!(page.contains("| `ours` | ours-24 | gallery | 0 | 60 |"), "budget row of the ours run:\n{page}");
    assert!(page.contains("| NP-SLAM | 1 |") && page.contains("| Ours (24 regions) | 1 |"));
    assert!(page.contains("Ours − NP-SLAM success | gallery"), "the margins are checked");
    assert!(page.contains("A human reading."));
    assert!(dir.path().join("docs/images/results-training-success.png").exists());
    let cached = ours.join("report-eval/gallery-2-step60.json");
    assert!(cached.exists(), "evaluation cached by world, episodes and step");
    assert_eq!(run(&opts).unwrap(), page, "the same page again");
    // The page is built from the cache: a doctored cached success rate shows up in the table.
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&cached).unwrap()).unwrap();
    v["summary"]["success_rate"] = serde_json::json!(0.5);
    std::fs::write(&cached, v.to_string()).unwrap();
    assert!(run(&opts).unwrap().contains("| Ours (24 regions) | 1 | 50 % |"), "the cached evaluation is used");
}

#[test]
fn runs_of_one_method_with_other_settings_are_not_averaged() {
    let dir = tempfile::tempdir().unwrap();
    let a = train_tiny(dir.path(), "ours-a", &tiny("ours-24", "full", "dynamic-rpe", 1));
    let b = train_tiny(dir.path(), "ours-b", &tiny("ours-24", "full", "dynamic-rpe", 2));
    let opts = options(vec![a, b], dir.path().join("results.md"), 1);
    let page = run(&opts).unwrap();
    assert!(page.contains("| Ours (24 regions) `ours-a` | 1 |"), "{page}");
    assert!(page.contains("| Ours (24 regions) `ours-b` | 1 |"), "{page}");
}

#[test]
fn a_run_with_a_held_action_counts_control_periods() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = train_tiny(dir.path(), "held", &tiny("ours-24", "full", "dynamic-rpe", 3));
    let p = Run::open(&run_dir).unwrap().progress().unwrap().unwrap();
    // Two environments, ≤ 3 periods per decision: the budget stops within one decision of 60.
    assert!(p.steps >= 60 && p.steps < 60 + 2 * 3, "steps {}", p.steps);
    // 30-period episodes of 3-period decisions: at least one episode per environment ended.
    assert!(p.episodes >= 2, "episodes {}", p.episodes);
    // Updates count decisions: 0.5 per decision after the 20-period warm-up.
    assert!(p.updates > 0 && p.updates <= 60 / 3, "updates {}", p.updates);
}

#[test]
fn at_steps_compares_runs_at_one_snapshot() {
    let dir = tempfile::tempdir().unwrap();
    let text =
        tiny("ours-24", "full", "dynamic-rpe", 1).replace("checkpoint_every_steps = 60", "checkpoint_every_steps = 30");
    let ours = train_tiny(dir.path(), "ours", &text);
    let mut opts =
        ReportOptions { at_steps: Some(25), ..options(vec![ours.clone()], dir.path().join("results.md"), 1) };
    let page = run(&opts).unwrap();
    // The first snapshot at or after 25 steps is the 30-step one, not the 60-step end.
    let snapshot = Run::open(&ours).unwrap().snapshots().unwrap().into_iter().find(|&s| s >= 25).unwrap();
    assert!(snapshot < 60, "a mid-run snapshot exists: {snapshot}");
    assert!(page.contains(&format!("| `ours` | ours-24 | gallery | 0 | {snapshot} |")), "{page}");
    assert!(page.contains("at or after 25 environment steps"), "the page says which budget");
    assert!(ours.join(format!("report-eval/gallery-1-step{snapshot}.json")).exists());
    opts.at_steps = Some(1000);
    let err = run(&opts).unwrap_err().to_string();
    assert!(err.contains("no snapshot at or after 1000 steps"), "{err}");
}

#[test]
fn chosen_reports_the_validation_choice_and_reads_its_eval_records() {
    let dir = tempfile::tempdir().unwrap();
    let text =
        tiny("ours-24", "full", "dynamic-rpe", 1).replace("checkpoint_every_steps = 60", "checkpoint_every_steps = 30");
    let ours = train_tiny(dir.path(), "ours-s0", &text);
    let snapshot = Run::open(&ours).unwrap().snapshots().unwrap().into_iter().find(|&s| s < 60).unwrap();
    let opts = ReportOptions { chosen: true, ..options(vec![ours.clone()], dir.path().join("results.md"), 1) };
    let err = run(&opts).unwrap_err().to_string();
    assert!(err.contains("chosen-step.txt"), "without a choice the page says so: {err}");
    std::fs::write(ours.join("chosen-step.txt"), format!("{snapshot}\n")).unwrap();
    // An eval record of this snapshot (as `eval --json` writes it) is read, not re-measured: its
    // doctored rate shows on the page and nothing is cached.
    let record = |steps: u64, success: f64| {
        serde_json::json!({
            "world": "gallery", "world_version": 1, "split": "evaluation", "method": "ours-24",
            "training_steps": steps, "pose_source": "slam", "episodes": 1, "success_rate": success,
            "success_ci95": [0.2, 1.0], "collision_rate": 0.0, "slam_lost_rate": 1.0 - success,
            "pose_diverged_rate": 0.0, "timeout_rate": 0.0, "mean_final_loc_error_m": 0.01,
            "mean_success_loc_error_m": null, "mean_path_length_m": 1.0, "mean_time_s": 3.0, "wall_s": 1.0,
            "per_episode": [{"index": 0, "outcome": "slam-lost", "steps": 30, "path_length_m": 1.0,
                             "final_loc_error_m": 0.01}]
        })
        .to_string()
    };
    std::fs::write(ours.join("eval.json"), record(snapshot, 1.0)).unwrap();
    let page = run(&opts).unwrap();
    assert!(page.contains(&format!("| `ours-s0` | ours-24 | gallery | 0 | {snapshot} |")), "{page}");
    assert!(page.contains("chosen on the validation set"), "the page says which snapshot");
    assert!(page.contains("| Ours (24 regions) | 1 | 100 % |"), "the record is used:\n{page}");
    assert!(!ours.join(format!("report-eval/gallery-1-step{snapshot}.json")).exists(), "nothing re-measured");
    // A record of another snapshot is not this one's: the page measures afresh.
    std::fs::write(ours.join("eval.json"), record(snapshot + 1, 1.0)).unwrap();
    run(&opts).unwrap();
    assert!(ours.join(format!("report-eval/gallery-1-step{snapshot}.json")).exists(), "measured and cached");
}

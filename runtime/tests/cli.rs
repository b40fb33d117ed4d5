//! The runtime binary's checks before it drives: what `--check-config` refuses.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use std::path::PathBuf;
use std::process::Command;

fn configs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs")
}

/// configs/sim.toml with its policy path made absolute, so that an edited copy can live
/// elsewhere.
fn sim_config_text() -> String {
    let policy = configs().join("policies/ours-24.policy");
    std::fs::read_to_string(configs().join("sim.toml"))
        .unwrap()
        .replace("file = \"policies/ours-24.policy\"", &format!("file = \"{}\"", policy.display()))
}

/// `slamnav-runtime --check-config` on a config with this text: whether it passed, and stderr.
fn check_config(text: &str) -> (bool, String) {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("edited.toml");
    std::fs::write(&config, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_slamnav-runtime"))
        .args(["--config", config.to_str().unwrap(), "--check-config"])
        .output()
        .unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// A policy runs at the control and decision periods it was trained at: a config with another
/// loop period is refused before the robot moves, naming the policy's decision period, its
/// control period and the loop's.
#[test]
fn a_policy_trained_at_another_period_is_refused() {
    let (ok, err) = check_config(&sim_config_text().replace("period_s = 0.1 ", "period_s = 0.2 "));
    assert!(!ok, "accepted: {err}");
    // The shipped ours-24 decides every 5 control periods (docs/training.md, "Decision period").
    assert!(err.contains("decides every 0.500 s (5 control period(s) of 0.1 s)"), "{err}");
    assert!(err.contains("loop.period_s") && err.contains("is 0.2 s") && err.contains("for 1.000 s"), "{err}");
    // The shipped config passes the same check.
    let (ok, err) = check_config(&sim_config_text());
    assert!(ok, "{err}");
}

/// A camera wider than the policy's field of view drives through the crop to the policy's view
/// and training image size.
#[test]
fn a_wider_camera_is_cropped_to_the_policy_view_and_a_narrower_one_refused() {
    let camera = |hfov: f64| {
        sim_config_text()
            .replace("width = 320\nheight = 240\n", &format!("width = 640\nheight = 480\nhfov_deg = {hfov}\n"))
            .replace("max_duration_s = 300.0", "max_duration_s = 2.0")
    };
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("wide.toml");
    let summary = dir.path().join("summary.json");
    std::fs::write(&config, camera(69.0)).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_slamnav-runtime"))
        .args(["--config", config.to_str().unwrap(), "--summary-json", summary.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    // The shipped policy records its 320 × 240 training images.
    assert!(err.contains("camera cropped to the policy's view: 69.0° 640×480 → 58.0° 320×240"), "{err}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(s["periods"], 20, "{s}");
    assert!(s["path_length_m"].as_f64().unwrap() > 0.01, "the robot drove: {s}");
    let (ok, err) = check_config(&camera(87.0));
    assert!(ok, "an 87° camera is cropped: {err}");
    // A narrower camera selects the same T regions of ours-24's 30° sectors, so it runs as it
    // is; the simulated camera's own range is checked.
    let (ok, err) = check_config(&camera(50.0));
    assert!(ok, "a 50° camera: {err}");
    let (ok, err) = check_config(&camera(20.0));
    assert!(!ok && err.contains("camera.hfov_deg"), "a 20° simulated camera: {err}");
}

/// `can-frames --candump` prints the same frames as its JSON, as candump log lines
/// (`(seconds) interface ID#DATA`) that `canplayer -I` replays.
#[test]
fn can_frames_print_as_a_candump_log() {
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_slamnav-runtime")).args(args).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).unwrap()
    };
    let frames: serde_json::Value = serde_json::from_str(&run(&["can-frames"])).unwrap();
    let log = run(&["can-frames", "--candump", "--interface", "vcan0"]);
    let lines: Vec<&str> = log.lines().collect();
    let frames = frames.as_array().unwrap();
    assert_eq!(lines.len(), frames.len());
    for (line, frame) in lines.iter().zip(frames) {
        let data: String =
            frame["data"].as_array().unwrap().iter().map(|b| format!("{:02X}", b.as_u64().unwrap())).collect();
        let id = frame["id"].as_u64().unwrap();
        assert!(line.ends_with(&format!(" vcan0 {id:03X}#{data}")), "{line} vs {frame}");
        assert!(line.starts_with('(') && line.contains(") "), "{line}");
    }
}

/// `--check-config` runs the checks the run would make before moving: a world that does not
/// load and a TUM folder that does not open are refused, naming them.
#[test]
fn check_config_refuses_what_the_run_would_refuse() {
    let text = sim_config_text();
    let (ok, err) = check_config(&text.replace("world = \"env1\"", "world = \"env9\""));
    assert!(!ok && err.contains("env9"), "an unknown world: {err}");
    // The [camera] table replaced by a TUM camera, and a sink that goes with it.
    let (before, rest) = text.split_once("[camera]").unwrap();
    let (_, after) = rest.split_once("[drive]").unwrap();
    let tum = format!(
        "{before}[camera]\nsource = \"tum\"\ndataset = \"/no/such/dataset\"\n[camera.mount]\nheight_m = 0.45\n\n[drive]{after}"
    )
    .replace("sink = \"sim\"", "sink = \"log\"");
    let (ok, err) = check_config(&tum);
    assert!(!ok && err.contains("/no/such/dataset"), "a TUM folder that does not open: {err}");
}

/// With `--state-file`, a runtime restarted after a run that did not end cleanly does not drive
/// the config's goal (anchored at the earlier run's start pose): it holds still with `no-goal`,
/// and so does every later start until a goal comes from the topic or the operator removes the
/// state file.
#[test]
fn a_restart_after_an_unclean_exit_waits_instead_of_driving_the_old_goal() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("short.toml");
    std::fs::write(&config, sim_config_text().replace("max_duration_s = 300.0", "max_duration_s = 3.0")).unwrap();
    let state = dir.path().join("state.json");
    let run = |summary: &str| {
        let summary = dir.path().join(summary);
        let out = Command::new(env!("CARGO_BIN_EXE_slamnav-runtime"))
            .args(["--config", config.to_str().unwrap(), "--state-file", state.to_str().unwrap()])
            .args(["--summary-json", summary.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(summary).unwrap()).unwrap();
        let st: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&state).unwrap()).unwrap();
        assert_eq!(st["running"], false, "a clean end is recorded: {st}");
        (s, String::from_utf8_lossy(&out.stderr).into_owned())
    };
    // Driving the goal: the policy commands some periods and none waits for a goal. (Not the
    // path length: it grows in 2 cm steps, without the tracker's jitter, which a policy that
    // turns first, or SLAM that loses tracking, does not reach in 3 s.)
    let drives = |s: &serde_json::Value| {
        let stops = s["stops"].as_object().cloned().unwrap_or_default();
        let stopped: u64 = stops.values().filter_map(|v| v.as_u64()).sum();
        s["periods"].as_u64().is_some_and(|p| p > stopped) && !stops.contains_key("no-goal")
    };
    let (first, _) = run("first.json");
    assert!(drives(&first), "the first run drives: {first}");
    // As a crash or a kill leaves it.
    std::fs::write(&state, r#"{"running": true, "pid": 4242, "started_unix_s": 1.0}"#).unwrap();
    let (second, log) = run("second.json");
    assert!(log.contains("restarted") && log.contains("4242"), "says why it waits: {log}");
    // Every period commanded zero for want of a goal (SLAM's path length is its jitter only).
    assert_eq!(second["stops"]["no-goal"], second["periods"], "holds still: {second}");
    assert_eq!(second["goals_reached"], 0);
    // It ended cleanly, but no goal came from the topic: the next start still waits.
    let st: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&state).unwrap()).unwrap();
    assert_eq!(st["waiting_for_topic_goal"], true, "{st}");
    let (third, log) = run("third.json");
    assert!(log.contains("restarted") && log.contains("no goal came from the topic"), "{log}");
    assert_eq!(third["stops"]["no-goal"], third["periods"], "still holds still: {third}");
    // The operator clears it: the configured goal is driven again.
    std::fs::remove_file(&state).unwrap();
    let (fourth, _) = run("fourth.json");
    assert!(drives(&fourth), "{fourth}");
}

/// Every signal that ends a run — SIGINT, SIGTERM, an SSH session closing (SIGHUP), SIGQUIT —
/// ends it through the loop: the final zero goes out (`shutdown` in the stops) and the summary
/// is written. Without a handler SIGHUP and SIGQUIT kill the process with the last command
/// standing.
#[test]
fn every_stop_signal_ends_the_run_with_a_zero() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("realtime.toml");
    std::fs::write(&config, sim_config_text().replace("pacing = \"lockstep\"", "pacing = \"realtime\"")).unwrap();
    for signal in ["INT", "TERM", "HUP", "QUIT"] {
        let summary = dir.path().join(format!("{signal}.json"));
        let mut child = Command::new(env!("CARGO_BIN_EXE_slamnav-runtime"))
            .args(["--config", config.to_str().unwrap(), "--summary-json", summary.to_str().unwrap()])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // Well into the loop (the policy loads and SLAM initialises within a second).
        std::thread::sleep(std::time::Duration::from_secs(3));
        let sent = Command::new("kill").args([&format!("-{signal}"), &child.id().to_string()]).status().unwrap();
        assert!(sent.success(), "kill -{signal}");
        let status = child.wait().unwrap();
        assert!(status.success(), "SIG{signal}: {status}");
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
        assert_eq!(s["outcome"], "interrupted", "SIG{signal}: {s}");
        assert!(s["stops"]["shutdown"].as_u64().is_some_and(|n| n >= 1), "SIG{signal}: the final zero: {s}");
    }
}

/// A closed stderr (the terminal or the log reader gone) loses the status lines and nothing
/// else: the run goes to its end and writes its summary (`eprintln!` would panic mid-run).
#[test]
fn a_closed_stderr_does_not_end_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("chatty.toml");
    let text = sim_config_text()
        .replace("max_duration_s = 300.0", "max_duration_s = 3.0")
        .replace("status_every_s = 5.0", "status_every_s = 0.1");
    std::fs::write(&config, text).unwrap();
    let summary = dir.path().join("summary.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_slamnav-runtime"))
        .args(["--config", config.to_str().unwrap(), "--summary-json", summary.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stderr.take());
    let status = child.wait().unwrap();
    assert!(status.success(), "{status}");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert!(s["periods"].as_u64().is_some_and(|p| p >= 30), "ran to its end: {s}");
}

/// A FIFO in a TUM folder (where a frame's image should be) ends `slam --dataset` with an error
/// naming it, instead of a read that waits forever for a writer. The runtime's TUM camera reads
/// frames with the same loader.
#[test]
fn a_fifo_in_a_dataset_ends_the_run_instead_of_hanging() {
    use slamnav_runtime::dataset::tum::{TumSequence, TumWriter};
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (64u32, 48u32);
    let mut writer = TumWriter::create(dir.path(), "fifo test").unwrap();
    let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i * 37 % 251) as u8).collect();
    let depth = vec![1500u16; (w * h) as usize];
    for i in 0..4 {
        let pose = nalgebra::Isometry3::translation(0.01 * i as f64, 0.0, 0.45);
        writer.push(i as f64 / 10.0, w, h, &rgb, &depth, &pose).unwrap();
    }
    writer.finish().unwrap();
    std::fs::write(
        dir.path().join("camera.toml"),
        format!("[intrinsics]\nwidth = {w}\nheight = {h}\nfx = 55.0\nfy = 55.0\ncx = 31.5\ncy = 23.5\n"),
    )
    .unwrap();
    let image = TumSequence::open(dir.path(), None).unwrap().frames[2].rgb.clone();
    std::fs::remove_file(&image).unwrap();
    assert!(Command::new("mkfifo").arg(&image).status().unwrap().success(), "mkfifo");

    let mut child = Command::new(env!("CARGO_BIN_EXE_slamnav-runtime"))
        .args(["slam", "--dataset", dir.path().to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if std::time::Instant::now() > deadline {
            child.kill().unwrap();
            panic!("slam --dataset still reading the FIFO after 60 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert!(!status.success(), "a frame that cannot be read is an error: {err}");
    assert!(err.contains("not a regular file") && err.contains(&image.display().to_string()), "{err}");
}

/// `--check-config` builds the zenoh session's access control as the run does: a config file
/// whose ACL names a subject it never defines parses as JSON5 but is refused when a session is
/// built, so `--check-config` refuses it too, naming the file; the same rules with the subject
/// defined pass.
#[test]
fn check_config_refuses_an_acl_the_run_would_refuse() {
    let policy = configs().join("policies/ours-24.policy");
    let robot = std::fs::read_to_string(configs().join("turtlebot.toml"))
        .unwrap()
        .replace("file = \"policies/ours-24.policy\"", &format!("file = \"{}\"", policy.display()));
    let dir = tempfile::tempdir().unwrap();
    let acl = |subject: &str| {
        format!(
            r#"{{ access_control: {{ enabled: true, default_permission: "deny",
                 rules: [{{ id: "drive", messages: ["put"], flows: ["egress"], permission: "allow", key_exprs: ["cmd_vel"] }}],
                 subjects: [{{ id: "runtime", interfaces: ["lo"] }}],
                 policies: [{{ rules: ["drive"], subjects: ["{subject}"] }}] }} }}"#
        )
    };
    for (subject, should_pass) in [("nobody", false), ("runtime", true)] {
        let file = dir.path().join(format!("acl-{subject}.json5"));
        std::fs::write(&file, acl(subject)).unwrap();
        let text = robot.replace(
            "multicast_scouting = false",
            &format!("multicast_scouting = false\nconfig_file = \"{}\"", file.display()),
        );
        let (ok, err) = check_config(&text);
        assert_eq!(ok, should_pass, "subject {subject}: {err}");
        if !should_pass {
            assert!(err.contains(&file.display().to_string()), "names the file: {err}");
            assert!(err.to_lowercase().contains("nobody"), "the refusal is the ACL's: {err}");
        }
    }
}

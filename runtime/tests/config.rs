//! Runtime configs: the shipped ones load; bad ones fail with the file, the key and the reason.

use slamnav_runtime::config::{ConfigError, RuntimeConfig};
use std::path::{Path, PathBuf};

fn configs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs")
}

#[test]
fn shipped_configs_load() {
    for name in ["sim.toml", "turtlebot.toml"] {
        let cfg = RuntimeConfig::load(&configs().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(cfg.policy.file.ends_with("policies/ours-24.policy"), "{name}: resolved beside the config");
        assert!(cfg.policy.file.starts_with(configs()), "{name}: {}", cfg.policy.file.display());
    }
}

fn error_for(edit: impl Fn(String) -> String) -> String {
    error_in("sim.toml", edit)
}

fn error_in(config: &str, edit: impl Fn(String) -> String) -> String {
    let text = edit(std::fs::read_to_string(configs().join(config)).unwrap());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, text).unwrap();
    let e = RuntimeConfig::load(&path).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("bad.toml"), "names the file: {msg}");
    msg
}

#[test]
fn bad_configs_name_the_key_and_reason() {
    let m = error_for(|t| t.replace("period_s = 0.1", "period_s = 0.1\nperiod = 3"));
    assert!(m.contains("unknown field `period`"), "{m}");
    let m = error_for(|t| t.replace("period_s = 0.1", "period_s = \"fast\""));
    assert!(m.contains("loop.period_s") && m.contains("invalid type"), "{m}");
    let m = error_for(|t| t.replace("period_s = 0.1", "period_s = -1.0"));
    assert!(m.contains("loop.period_s: must be a positive number, got -1"), "{m}");
    let m = error_for(|t| t.replace("max_linear_mps = 0.06", "max_linear_mps = 2.0"));
    assert!(m.contains("limits: above a TurtleBot3's own limits"), "{m}");
    let m = error_for(|t| t.replace("sink = \"sim\"", "sink = \"log\""));
    assert!(m.contains("drive.sink") && m.contains("the embedded simulator drives its own robot"), "{m}");
    let m = error_for(|t| t.replace("source = \"sim\"", "source = \"webcam\""));
    assert!(m.contains("camera") && m.contains("webcam"), "{m}");
    let m = error_for(|t| t.replace("tolerance_m = 0.5\n", ""));
    assert!(m.contains("goal") && m.contains("tolerance_m"), "{m}");
    let m = error_in("turtlebot.toml", |t| {
        t.replace("key_style = \"bridge\"", "key_style = \"rmw-zenoh\"\ndomain_id = 300")
    });
    assert!(m.contains("drive.domain_id: must be 0–232, got 300"), "{m}");
    let m = error_in("turtlebot.toml", |t| t.replace("key = \"cmd_vel\"", "key = \"cmd_*\""));
    assert!(m.contains("drive.key") && m.contains("not a topic name"), "{m}");
    let m = error_in("turtlebot.toml", |t| t.replace("key_style = \"bridge\"", "key_style = \"dds\""));
    assert!(m.contains("drive") && m.contains("dds"), "{m}");
    let m = error_for(|t| t.replace("[loop]", "[loop\n"));
    let line =
        std::fs::read_to_string(configs().join("sim.toml")).unwrap().lines().position(|l| l == "[loop]").unwrap() + 1;
    assert!(m.contains(&format!("bad.toml:{line}:")) && m.contains("unclosed table"), "line of a syntax error: {m}");
}

#[test]
fn a_missing_file_is_an_io_error_naming_it() {
    let e = RuntimeConfig::load(Path::new("/nonexistent/robot.toml")).unwrap_err();
    assert!(matches!(e, ConfigError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/robot.toml"));
}

//! Runtime configs: the shipped ones load; bad ones fail with the file, the key and the reason.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_runtime::config::{ConfigError, RuntimeConfig};
use std::path::{Path, PathBuf};

fn configs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../configs")
}

#[test]
fn shipped_configs_load() {
    for name in ["sim.toml", "turtlebot.toml", "turtlebot4.toml", "hil.toml"] {
        let cfg = RuntimeConfig::load(&configs().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(cfg.policy.file.ends_with("policies/ours-24.policy"), "{name}: resolved beside the config");
        assert!(cfg.policy.file.starts_with(configs()), "{name}: {}", cfg.policy.file.display());
    }
}

fn error_for(edit: impl Fn(String) -> String) -> String {
    error_in("sim.toml", edit)
}

/// A shipped config with `edit` applied, loaded from a temporary `bad.toml` (the name an error must show).
fn load_edited(config: &str, edit: impl Fn(String) -> String) -> Result<RuntimeConfig, ConfigError> {
    let text = edit(std::fs::read_to_string(configs().join(config)).unwrap());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, text).unwrap();
    RuntimeConfig::load(&path)
}

fn error_in(config: &str, edit: impl Fn(String) -> String) -> String {
    let msg = load_edited(config, edit).unwrap_err().to_string();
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
    let m = error_in("turtlebot4.toml", |t| t.replace("sink = \"zenoh\"\n", "sink = \"zenoh\"\ndomain_id = 5\n"));
    assert!(m.contains("drive.domain_id: is 5 but ros2.domain_id is 0"), "{m}");
    let m = error_in("turtlebot4.toml", |t| t.replace("namespace = \"\"", "namespace = \"robot 1\""));
    assert!(m.contains("ros2.namespace") && m.contains("not a letter, digit or underscore"), "{m}");
    let m = error_in("turtlebot4.toml", |t| t.replace("base_odom_topic = \"odom\"", ""));
    assert!(m.contains("ros2.base_odom_topic") && m.contains("map-to-odom"), "{m}");
    let m = error_in("turtlebot4.toml", |t| t.replace("tf = \"map-to-odom\"", "tf = true"));
    assert!(m.contains("ros2.tf") && m.contains("map-to-odom"), "{m}");
    let m = error_in("turtlebot4.toml", |t| t.replace("distro = \"jazzy\"", "distro = \"foxy\""));
    assert!(m.contains("distro") && m.contains("foxy"), "{m}");
    let m = error_in("turtlebot.toml", |t| t.replace("key = \"cmd_vel\"", "key = \"cmd_*\""));
    assert!(m.contains("drive.key") && m.contains("not a ROS 2 topic name"), "{m}");
    // Goals: one of [goal] and [mission], and a mission needs goals or a topic to get them from.
    // Lock-step only with a simulated camera; a bounded lock-step wait.
    let m = error_in("turtlebot.toml", |t| t.replace("pacing = \"realtime\"", "pacing = \"lockstep\""));
    assert!(m.contains("loop.pacing") && m.contains("a real camera needs \"realtime\""), "{m}");
    let m = error_in("hil.toml", |t| t.replace("frame_wait_s = 2.0", "frame_wait_s = 1e9"));
    assert!(m.contains("loop.frame_wait_s") && m.contains("at most 10 s"), "{m}");
    let m = error_in("hil.toml", |t| t.replace("simulated_camera = true", "simulated_camera = false"));
    assert!(m.contains("loop.pacing"), "{m}");
    // One goal-distance bound for configured, mission and topic goals.
    let m = error_for(|t| t.replace("x_m = 3.9227157035724103", "x_m = 1000.0"));
    assert!(m.contains("goal: (1000, -1.67") && m.contains("m from the start, beyond 7.5 m"), "{m}");
    fn mission(goals: &'static str) -> impl Fn(String) -> String {
        move |t: String| {
            let start = t.find("[goal]").unwrap();
            let end = start + t[start..].find("\n\n").unwrap();
            format!("{}[mission]\ntolerance_m = 0.5\n{goals}{}", &t[..start], &t[end..])
        }
    }
    let m = error_for(mission("goals = [{ x_m = 3.0, y_m = 0.0 }, { x_m = 3.0, y_m = 9.0 }]\n"));
    assert!(m.contains("mission.goals[1]") && m.contains("9.00 m from mission.goals[0]"), "{m}");
    let m = error_for(mission("max_goal_distance_m = 2.0\ngoals = [{ x_m = 3.0, y_m = 0.0 }]\n"));
    assert!(
        m.contains("mission.goals[0]") && m.contains("from the start, beyond mission.max_goal_distance_m = 2"),
        "{m}"
    );
    let m = error_for(|t| t.replace("[goal]", "[mission]\ntolerance_m = 0.5\n[goal]"));
    assert!(m.contains("goal: give either [goal] or [mission]"), "{m}");
    let m = error_for(|t| {
        let start = t.find("[goal]").unwrap();
        let end = start + t[start..].find("\n\n").unwrap();
        format!("{}[mission]\ntolerance_m = 0.5\n{}", &t[..start], &t[end..])
    });
    assert!(m.contains("mission.goals: no goals, and no ros2.goal_topic"), "{m}");
    let m = error_in("turtlebot.toml", |t| t.replace("key = \"slamnav/camera/rgbd\"", "key = \"slamnav/**\""));
    assert!(m.contains("camera.key") && m.contains("not a zenoh key"), "{m}");
    let m = error_in("turtlebot.toml", |t| {
        t.replace("status_key = \"slamnav/status\"", "status_key = \"slamnav//status\"")
    });
    assert!(m.contains("telemetry.status_key"), "{m}");
    let m = error_in("turtlebot.toml", |t| {
        t.replace("multicast_scouting = false", "multicast_scouting = false\nmax_message_bytes = 1000")
    });
    assert!(m.contains("zenoh.max_message_bytes") && m.contains("too small"), "{m}");
    let m = error_in("turtlebot.toml", |t| t.replace("tcp/127.0.0.1:7447", "tls/robot.local:7447"));
    assert!(m.contains("zenoh.tls") && m.contains("certificates"), "{m}");
    // TLS to the robot and an open plain port beside it: a way around the certificates.
    let with_tls = |listen: &str| {
        let listen = format!("multicast_scouting = false\nlisten = [\"{listen}\"]");
        move |t: String| {
            t.replace("tcp/127.0.0.1:7447", "tls/robot.local:7447").replace("multicast_scouting = false", &listen)
                + "\n[zenoh.tls]\nroot_ca_certificate = \"ca.pem\"\ncertificate = \"c.pem\"\nprivate_key = \"c.key\"\n"
        }
    };
    // With TLS the runtime listens on nothing: a loopback port or an operator's certificate on a
    // tls/ one would publish through its session under its certificate.
    for listen in ["tcp/0.0.0.0:7450", "tcp/127.0.0.1:7450", "tls/0.0.0.0:7450"] {
        let m = error_in("turtlebot.toml", with_tls(listen));
        assert!(m.contains("zenoh.listen") && m.contains(listen) && m.contains("connects out only"), "{listen}: {m}");
    }
    // Without TLS, a plain port open to the network only when asked for.
    let open = |extra: &'static str| {
        move |t: String| {
            t.replace(
                "multicast_scouting = false",
                &format!("multicast_scouting = false\nlisten = [\"tcp/0.0.0.0:7450\"]{extra}"),
            )
        }
    };
    let m = error_in("turtlebot.toml", open(""));
    assert!(m.contains("zenoh.listen") && m.contains("allow_insecure_listen"), "{m}");
    load_edited("turtlebot.toml", open("\nallow_insecure_listen = true")).expect("asked for");
    load_edited("turtlebot.toml", |t| {
        t.replace("multicast_scouting = false", "multicast_scouting = false\nlisten = [\"tcp/127.0.0.1:7450\"]")
    })
    .expect("loopback without TLS is fine");
    // The ROS 2 robot's config: topics must be topic names, the camera needs [ros2].
    let m = error_in("turtlebot4.toml", |t| t.replace("camera/color/camera_info", "camera/color/camera info"));
    assert!(m.contains("camera.info_topic") && m.contains("not a ROS 2 topic name"), "{m}");
    let m = error_in("turtlebot4.toml", |t| t.replace("pair_tolerance_s = 0.02", "pair_tolerance_s = 0.5"));
    assert!(m.contains("camera.pair_tolerance_s") && m.contains("more than a control period"), "{m}");
    let m = error_in("turtlebot4.toml", |t| t.replace("[ros2]", "[ros2_unused]"));
    assert!(m.contains("ros2_unused"), "{m}");
    let m = error_in("turtlebot4.toml", |t| t.replacen("domain_id = 0 ", "domain_id = 233 ", 1));
    assert!(m.contains("ros2.domain_id: must be 0–232, got 233"), "{m}");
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

/// The embedded default drives the first episode of env1's evaluation set, chosen by that rule:
/// its start pose is the set's, and its goal is the set's goal in the start-pose frame.
#[test]
fn the_embedded_default_is_env1_s_first_evaluation_episode() {
    use slamnav_runtime::config::CameraSourceConfig;
    let cfg = RuntimeConfig::load(&configs().join("sim.toml")).unwrap();
    let set: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(configs().join("eval/env1.json")).unwrap()).unwrap();
    assert_eq!(set["world"], "env1");
    let first = &set["episodes"][0];
    let number = |v: &serde_json::Value| v.as_f64().unwrap();
    let set_start: Vec<f64> = first["start"].as_array().unwrap().iter().map(number).collect();
    let (goal_x, goal_y) = (number(&first["goal"][0]), number(&first["goal"][1]));
    let CameraSourceConfig::Sim(sim) = &cfg.camera else { panic!("sim.toml's camera is not the simulator") };
    let (world, start, noise_seed) = (&sim.world, &sim.start, &sim.noise_seed);
    assert_eq!(world, "env1");
    assert_eq!(*noise_seed, first["seed"].as_u64().unwrap(), "the episode's noise seed");
    assert_eq!(start.as_slice(), set_start.as_slice(), "start pose");
    let (dx, dy) = (goal_x - start[0], goal_y - start[1]);
    let (cos, sin) = (start[2].cos(), start[2].sin());
    let (forward, left) = (cos * dx + sin * dy, -sin * dx + cos * dy);
    let goal = cfg.goal.expect("sim.toml has one [goal]");
    assert!((goal.x_m - forward).abs() < 1e-9 && (goal.y_m - left).abs() < 1e-9, "goal {goal:?}");
}

/// Values no TurtleBot-class robot or camera has: refused naming the key, while the nearby
/// plausible values load.
#[test]
fn implausible_ranges_are_refused() {
    let loads = |config: &str, edit: &dyn Fn(String) -> String| {
        load_edited(config, edit).map(|_| ()).map_err(|e| e.to_string())
    };
    let m = error_for(|t| t.replace("max_linear_accel_mps2 = 0.5", "max_linear_accel_mps2 = 1e9"));
    assert!(m.contains("limits.max_linear_accel_mps2") && m.contains("no ramp"), "{m}");
    let m = error_for(|t| t.replace("max_angular_accel_radps2 = 1.0", "max_angular_accel_radps2 = 1e9"));
    assert!(m.contains("limits.max_angular_accel_radps2"), "{m}");
    loads("sim.toml", &|t| t.replace("max_linear_accel_mps2 = 0.5", "max_linear_accel_mps2 = 2.5")).unwrap();
    loads("sim.toml", &|t| t.replace("max_angular_accel_radps2 = 1.0", "max_angular_accel_radps2 = 18.0")).unwrap();

    let m = error_in("turtlebot.toml", |t| {
        t.replace("multicast_scouting = false", "multicast_scouting = false\nmax_message_bytes = 1000000000000")
    });
    assert!(m.contains("zenoh.max_message_bytes") && m.contains("above"), "{m}");

    let m = error_in("turtlebot4.toml", |t| t.replace("info_timeout_s = 30.0", "info_timeout_s = 1e9"));
    assert!(m.contains("camera.info_timeout_s"), "{m}");

    for units in ["1e6", "10.0"] {
        let m = error_in("turtlebot.toml", |t| {
            t.replace("depth_units_per_m = 1000.0", &format!("depth_units_per_m = {units}"))
        });
        assert!(m.contains("camera.intrinsics.depth_units_per_m"), "{units}: {m}");
    }
    loads("turtlebot.toml", &|t| t.replace("depth_units_per_m = 1000.0", "depth_units_per_m = 5000.0")).unwrap();
}

/// Values that would silently disable a safety stop, or that are not numbers at all, are refused
/// naming the key.
#[test]
fn values_that_disable_safety_are_refused() {
    let m = error_for(|t| t.replace("frame_timeout_s = 0.5", "frame_timeout_s = 1e9"));
    assert!(m.contains("limits.frame_timeout_s") && m.contains("between one and 10 control periods"), "{m}");
    let m = error_for(|t| t.replace("overrun_budget_s = 0.2", "overrun_budget_s = 1e9"));
    assert!(m.contains("limits.overrun_budget_s"), "{m}");
    let m = error_for(|t| t.replace("frame_timeout_s = 0.5", "frame_timeout_s = 0.05"));
    assert!(m.contains("limits.frame_timeout_s"), "shorter than a period: {m}");
    let m = error_for(|t| t.replace("period_s = 0.1", "period_s = 1e-9"));
    assert!(m.contains("loop.period_s") && m.contains("faster than the loop"), "{m}");
    let m = error_in("turtlebot.toml", |t| t.replace("cx = 159.5", "cx = nan"));
    assert!(m.contains("camera.intrinsics.cx"), "{m}");
    let m = error_in("turtlebot.toml", |t| t.replace("baseline_m = 0.075", "baseline_m = nan"));
    assert!(m.contains("camera.intrinsics.baseline_m"), "{m}");
    let m = error_in("turtlebot.toml", |t| t.replace("forward_m = 0.0", "forward_m = nan"));
    assert!(m.contains("camera.mount.forward_m"), "{m}");
}

/// One domain, distribution and namespace for every key: cmd_vel takes `[ros2]`'s unless the
/// drive names its own domain (which must then agree).
#[test]
fn the_drive_takes_the_nodes_domain_distro_and_namespace() {
    use slamnav_runtime::io::ros2::TWIST;
    let cfg = load_edited("turtlebot4.toml", |t| {
        t.replace("domain_id = 0 ", "domain_id = 5 ")
            .replace("distro = \"jazzy\"", "distro = \"humble\"")
            .replace("namespace = \"\"", "namespace = \"/robot1\"")
    })
    .unwrap();
    let drive = cfg.drive_graph().unwrap();
    assert_eq!(drive, cfg.ros2.as_ref().unwrap().graph());
    assert_eq!(
        drive.publish_key("cmd_vel", TWIST),
        "5/robot1/cmd_vel/geometry_msgs::msg::dds_::Twist_/TypeHashNotSupported"
    );
}

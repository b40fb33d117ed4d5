//! Hardware-in-the-loop: `slamnav-sim serve` and `slamnav-runtime` as separate processes on
//! loopback zenoh, exactly as the runtime runs on the robot. Every wait is bounded and every
//! process is killed when its test ends.
//!
//! `Hil::solved` serves an env2 episode the shipped ours-24 policy solves (a 1.07 m goal, from
//! tests/fixtures/env2-solved.json); episode 0 of env2's committed set is a long one, used
//! where only the fault handling matters.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_tests::{Hil, Pacing};
use std::time::{Duration, Instant};
use zenoh::Wait;

const LONG_EPISODE: u64 = 0;
/// Control period of configs/hil.toml, seconds.
const PERIOD_S: f64 = 0.1;
/// Slack for scheduling and the zenoh round trip on a loaded 2-core machine, seconds.
const SLACK_S: f64 = 0.05;

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} in {v}"))
}

#[test]
fn lockstep_episode_reaches_the_goal_and_reproduces_bit_for_bit() {
    let _one_at_a_time = slamnav_tests::exclusive();
    let digests: Vec<String> = (0..2)
        .map(|_| {
            let hil = Hil::solved(Pacing::Lockstep);
            let (sim, rt) = hil.run_to_end(Duration::from_secs(120));
            assert_eq!(sim["outcome"], "success", "sim report: {sim}");
            assert_eq!(rt["outcome"], "goal-reached", "runtime summary: {rt}");
            assert!(f(&sim, "final_goal_distance_true_m") < 0.7);
            assert!(f(&sim, "final_loc_error_m") < 0.05, "{sim}");
            // One command per period; the last frame was still awaiting its command at the end.
            assert_eq!(sim["commands_received"], sim["periods"], "{sim}");
            assert_eq!(f(&sim, "frames_published"), f(&sim, "periods") + 1.0, "{sim}");
            assert!(sim["frame_to_command"]["samples"].as_u64().unwrap_or(0) > 50);
            sim["command_digest"].as_str().unwrap_or_default().to_string()
        })
        .collect();
    assert_eq!(digests[0], digests[1], "two lock-step runs sent different commands");
}

/// The simulator as a ROS 2 robot: its camera as `sensor_msgs/Image` + `CameraInfo`, the
/// runtime on its ROS 2 camera, `cmd_vel` on rmw_zenoh keys. The same pixels and calibration
/// travel another way, so the commands must be those of the `RgbdFrame` path bit for bit.
#[test]
fn as_a_ros2_robot_the_sim_gives_the_same_episode_as_over_rgbd_frames() {
    let _one_at_a_time = slamnav_tests::exclusive();
    let mut digests = Vec::new();
    for ros in [false, true] {
        let mut hil = Hil::solved(Pacing::Lockstep);
        if ros {
            hil.speak_ros2("rmw-zenoh");
        }
        let (sim, rt) = hil.run_to_end(Duration::from_secs(120));
        assert_eq!(sim["outcome"], "success", "ros2 {ros}: {sim}");
        assert_eq!(rt["frames_dropped"], 0, "ros2 {ros}: {rt}");
        digests.push(sim["command_digest"].as_str().unwrap_or_default().to_string());
    }
    assert_eq!(digests[0], digests[1], "the ROS 2 camera path sent other commands");
}

/// REP 105 with the simulator as the base: `serve` publishes the base's wheel odometry
/// (`odom → base_link`) from an odometry frame 1.2 m and 0.5 rad away from the episode's start,
/// as a base that booted elsewhere; the runtime (`tf = "map-to-odom"`) publishes the `map → odom`
/// that puts the base where SLAM sees it, which is that transform within SLAM's error, and never
/// a second parent of `base_link`.
#[test]
fn as_the_base_the_sim_gets_the_map_to_odom_transform_of_its_odometry() {
    use slamnav_runtime::io::ros2::TfMessage;
    const START_FROM_ODOM: [f64; 3] = [1.2, -0.4, 0.5];
    let _one_at_a_time = slamnav_tests::exclusive();
    let mut hil = Hil::solved(Pacing::Lockstep);
    hil.speak_ros2("rmw-zenoh");
    let offset = toml::Value::Array(START_FROM_ODOM.iter().map(|&v| toml::Value::Float(v)).collect());
    slamnav_tests::set(&mut hil.sim_config, "ros2.odom_topic", "odom".into());
    slamnav_tests::set(&mut hil.sim_config, "ros2.start_from_odom", offset);
    slamnav_tests::set(&mut hil.runtime_config, "ros2.tf", "map-to-odom".into());
    slamnav_tests::set(&mut hil.runtime_config, "ros2.base_odom_topic", "odom".into());
    let mut sim = hil.start_sim();
    let mut rt = hil.start_runtime();
    let listener = slamnav_tests::session_to(hil.runtime_port);
    let tf = listener.declare_subscriber("0/tf/**").wait().expect("subscriber");
    let mut transforms = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(120);
    let status = loop {
        while let Ok(Some(sample)) = tf.try_recv() {
            let m: TfMessage = slamnav_runtime::io::wire::from_cdr(&sample.payload().to_bytes()).expect("a TFMessage");
            transforms.extend(m.transforms);
        }
        if let Some(s) = sim.wait(Duration::from_millis(20)) {
            break s;
        }
        assert!(Instant::now() < deadline, "serve did not finish: {}", slamnav_tests::tail(&sim.log_text()));
    };
    assert!(status.success(), "{}", slamnav_tests::tail(&sim.log_text()));
    assert!(rt.expect_exit(Duration::from_secs(20)).success(), "{}", rt.log_text());
    let report = hil.sim_report();
    assert_eq!(report["outcome"], "success", "{report}");
    assert!(transforms.len() > 20, "{} transforms heard", transforms.len());
    let mut errors: Vec<f64> = transforms
        .iter()
        .map(|t| {
            assert_eq!((t.header.frame_id.as_str(), t.child_frame_id.as_str()), ("map", "odom"), "{t:?}");
            let (p, yaw) = (t.transform.translation, t.transform.rotation.yaw());
            let yaw_error = (yaw - START_FROM_ODOM[2]).sin().abs();
            assert!(yaw_error < 0.05, "map → odom yaw {yaw}, expected {}", START_FROM_ODOM[2]);
            (p.x - START_FROM_ODOM[0]).hypot(p.y - START_FROM_ODOM[1])
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    let (median, worst) = (errors[errors.len() / 2], errors[errors.len() - 1]);
    println!("{} map → odom transforms: offset error median {median:.4} m, worst {worst:.4} m", errors.len());
    assert!(
        median < 0.03 && worst < 0.1,
        "map → odom is off the base's odometry frame: median {median} m, worst {worst} m"
    );
}

#[test]
fn with_a_fifth_of_the_frames_dropped_it_still_reaches_the_goal() {
    let _one_at_a_time = slamnav_tests::exclusive();
    let mut hil = Hil::solved(Pacing::Lockstep);
    // A dropped frame costs the runtime one wait: keep it short.
    slamnav_tests::set(&mut hil.runtime_config, "loop.frame_wait_s", toml::Value::Float(0.3));
    hil.sim_flag("--drop-rate", 0.2);
    let (sim, rt) = hil.run_to_end(Duration::from_secs(180));
    assert_eq!(sim["outcome"], "success", "sim report: {sim}");
    assert_eq!(rt["outcome"], "goal-reached");
    let (dropped, published) = (f(&sim, "frames_dropped"), f(&sim, "frames_published"));
    let rate = dropped / (dropped + published);
    assert!((0.1..0.3).contains(&rate), "dropped {dropped} of {} frames", dropped + published);
}

/// A real-time run with one fault window: both started, the sim awaited, the runtime then
/// interrupted. Checks what every window must show — the first zero within `first_zero_s` of
/// its start, no motion after it until the window ends, moving again within a second after —
/// and returns (sim report, runtime summary).
fn fault_window(hil: &Hil, fault: &str, first_zero_s: f64) -> (serde_json::Value, serde_json::Value) {
    let (report, summary) = run_then_interrupt(hil);
    let window = &report["faults"][0];
    assert_eq!(window["fault"], fault);
    let first_zero = f(window, "first_zero_after_s");
    assert!(first_zero <= first_zero_s, "first zero {first_zero} s into the {fault}: {report}");
    assert_eq!(window["moving_commands_after_stop"], 0, "moved during the {fault}: {report}");
    let again = f(window, "moving_again_after_s");
    assert!(again <= 1.0, "moving again {again} s after the {fault}: {report}");
    (report, summary)
}

/// A real-time run to the sim's end: both started, the sim awaited, the runtime (still running)
/// then interrupted. Returns (sim report, runtime summary).
fn run_then_interrupt(hil: &Hil) -> (serde_json::Value, serde_json::Value) {
    let mut sim = hil.start_sim();
    let mut rt = hil.start_runtime();
    assert!(sim.expect_exit(Duration::from_secs(60)).success(), "{}", sim.log_text());
    assert!(rt.wait(Duration::from_millis(10)).is_none(), "the runtime outlives the sim's run");
    rt.signal("INT");
    assert!(rt.expect_exit(Duration::from_secs(10)).success(), "{}", rt.log_text());
    (hil.sim_report(), hil.runtime_summary())
}

#[test]
fn a_camera_stall_stops_the_robot_within_two_periods_and_it_resumes() {
    let _one_at_a_time = slamnav_tests::exclusive();
    let mut hil = Hil::new(LONG_EPISODE, Pacing::Realtime);
    hil.sim_flag("--max-duration", 9.0).sim_flag("--stall-at", 4.0).sim_flag("--stall-for", 2.0);
    let (_, summary) = fault_window(&hil, "stall", 2.0 * PERIOD_S + SLACK_S);
    assert!(summary["stops"]["frame-timeout"].as_u64().unwrap_or(0) >= 15, "stop reason: {summary}");
}

#[test]
fn frames_a_second_late_stop_the_robot_although_one_arrives_every_period() {
    let _one_at_a_time = slamnav_tests::exclusive();
    let mut hil = Hil::new(LONG_EPISODE, Pacing::Realtime);
    hil.sim_flag("--max-duration", 6.0).sim_flag("--delay", 1.0);
    let (_, summary) = run_then_interrupt(&hil);
    let periods = summary["periods"].as_u64().unwrap();
    let stopped: u64 = summary["stops"].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum();
    let stale = summary["stops"]["frame-timeout"].as_u64().unwrap_or(0);
    // Frames are stamped at capture and reach the runtime a second later (frame timeout 0.15 s):
    // no period may drive on them.
    assert_eq!(stopped, periods, "every period stopped: {summary}");
    assert!(stale + 2 >= periods, "stopped for stale frames: {summary}");
}

/// A camera driver stuck on one image, re-sending it under new stamps: the content check stops
/// the robot once the image has not changed for `frame_timeout_s` (0.15 s), so the first zero
/// comes within three periods of the freeze, and it drives again after.
#[test]
fn a_frozen_camera_stops_the_robot_within_three_periods_and_it_resumes() {
    let _one_at_a_time = slamnav_tests::exclusive();
    let mut hil = Hil::new(LONG_EPISODE, Pacing::Realtime);
    hil.sim_flag("--max-duration", 9.0).sim_flag("--freeze-at", 4.0).sim_flag("--freeze-for", 2.0);
    let (report, summary) = fault_window(&hil, "freeze", 3.0 * PERIOD_S + SLACK_S);
    // Frames kept coming: this is not a stall.
    assert_eq!(report["frames_stalled"], 0, "{report}");
    assert!(summary["stops"]["camera-frozen"].as_u64().unwrap_or(0) >= 15, "stop reason: {summary}");
}

/// A camera that sends its last three images in turn, or its last with one pixel changing, is
/// never `camera-frozen` (the content changes every frame), and SLAM tracks "Ok" on it while the
/// robot would drive blind. The motion check stops it: SLAM's pose stands still (or jumps in
/// place) while the robot is commanded to move. The first zero comes within the check's 2 s
/// window of the freeze, and the stop holds for the rest of the run (no new goal came).
#[test]
fn a_camera_cycling_its_images_or_changing_one_pixel_is_stopped_by_the_motion_check() {
    let _one_at_a_time = slamnav_tests::exclusive();
    let window_s = slamnav_runtime::control::motion::WINDOW_S;
    for kind in ["cycle", "one-pixel"] {
        let mut hil = Hil::new(LONG_EPISODE, Pacing::Realtime);
        hil.sim_flag("--max-duration", 9.0).sim_flag("--freeze-at", 4.0).sim_flag("--freeze-for", 4.0);
        hil.sim_flag("--freeze-kind", kind);
        let (report, summary) = run_then_interrupt(&hil);
        let window = &report["faults"][0];
        assert_eq!(window["fault"], "freeze", "{report}");
        let first_zero = f(window, "first_zero_after_s");
        println!("{kind}: first zero {first_zero:.2} s into the freeze; stops {}", summary["stops"]);
        assert!(first_zero <= window_s + SLACK_S, "{kind}: first zero {first_zero} s into the freeze: {report}");
        assert_eq!(window["moving_commands_after_stop"], 0, "{kind}: moved after the stop: {report}");
        assert!(summary["stops"]["motion-mismatch"].as_u64().unwrap_or(0) >= 10, "{kind}: {summary}");
        assert!(summary["stops"].get("camera-frozen").is_none(), "{kind}: the content check fired: {summary}");
    }
}

/// Who may drive: the robot's side runs the deploy recipe (mutual TLS and zenoh access control,
/// `deploy/zenoh/zenoh-bridge-ros2dds-tls.json5`). A second client holding a certificate of the
/// robot's own CA, so connected and able to read, publishes `cmd_vel` at 0.26 m/s all episode
/// long (every 20 ms), and so does a local process without a certificate on the runtime's own
/// port (where, with TLS, the runtime listens on nothing): none of it reaches the robot, whose
/// lock-step episode is bit for bit the one without them.
#[test]
fn an_unauthorised_publisher_cannot_move_the_robot() {
    let _one_at_a_time = slamnav_tests::exclusive();
    let (reference, _) = Hil::solved(Pacing::Lockstep).run_to_end(Duration::from_secs(120));
    let mut hil = Hil::solved(Pacing::Lockstep);
    let certs = hil.path("tls");
    slamnav_tests::make_certs(&certs, &["slamnav-runtime", "operator"]);
    hil.secure(&certs);
    let mut sim = hil.start_sim();
    let rogue = slamnav_tests::tls_session_to(hil.sim_port, &certs, "operator", Duration::from_secs(30))
        .unwrap_or_else(|e| panic!("{e}: {}", slamnav_tests::tail(&sim.log_text())));
    let truth = rogue.declare_subscriber("slamnav/sim/truth").wait().expect("subscriber");
    let cmd_vel = rogue.declare_publisher("cmd_vel").wait().expect("publisher");
    let twist = slamnav_runtime::io::wire::to_cdr(&slamnav_runtime::io::wire::twist(0.26, 0.0)).expect("cdr");
    let mut rt = hil.start_runtime();
    // A local process without a certificate tries the runtime's own port: with TLS the runtime
    // listens on nothing (the config refuses it), so there is nothing there to route through.
    let local = slamnav_tests::session_to(hil.runtime_port);
    let local_cmd_vel = local.declare_publisher("cmd_vel").wait().expect("publisher");
    let (mut sent, mut seen) = (0u64, 0u64);
    let deadline = Instant::now() + Duration::from_secs(120);
    let status = loop {
        if let Some(s) = sim.wait(Duration::from_millis(20)) {
            break s;
        }
        assert!(Instant::now() < deadline, "serve did not finish: {}", slamnav_tests::tail(&sim.log_text()));
        cmd_vel.put(twist.clone()).wait().expect("put");
        local_cmd_vel.put(twist.clone()).wait().expect("put");
        sent += 1;
        while let Ok(Some(_)) = truth.try_recv() {
            seen += 1;
        }
    };
    // The status names a signal where serve was killed without a word in its log.
    assert!(
        status.success(),
        "serve: {status}\n{}\nruntime:\n{}",
        slamnav_tests::tail(&sim.log_text()),
        slamnav_tests::tail(&rt.log_text())
    );
    assert!(rt.expect_exit(Duration::from_secs(20)).success(), "{}", rt.log_text());
    let report = hil.sim_report();
    assert_eq!(report["outcome"], "success", "{report}");
    assert_eq!(report["commands_received"], report["periods"], "one command per period, the runtime's: {report}");
    assert_eq!(report["command_digest"], reference["command_digest"], "the episode changed: {report}");
    assert!(sent > 20 && seen > 10, "the rogue was connected: {sent} commands sent, {seen} truth messages read");
}

#[test]
fn a_thousand_malformed_messages_are_counted_and_the_robot_stays_stopped() {
    let _one_at_a_time = slamnav_tests::exclusive();
    let mut hil = Hil::new(LONG_EPISODE, Pacing::Realtime);
    hil.sim_flag("--max-duration", 10.0).sim_flag("--malformed", 1000).sim_flag("--malformed-at", 3.0);
    let (report, summary) = fault_window(&hil, "malformed", 2.0 * PERIOD_S + SLACK_S);
    assert_eq!(report["malformed_sent"], 1000);
    assert_eq!(summary["frames_dropped"], 1000, "every malformed message counted: {summary}");
}

#[test]
fn when_the_sim_dies_the_runtime_commands_zero_and_exits() {
    let _one_at_a_time = slamnav_tests::exclusive();
    use zenoh::Wait;
    let mut hil = Hil::new(LONG_EPISODE, Pacing::Realtime);
    slamnav_tests::set(&mut hil.runtime_config, "loop.exit_without_frames_s", toml::Value::Float(2.0));
    let sim = hil.start_sim();
    let mut rt = hil.start_runtime();
    // A subscriber of our own, on the runtime's side of the link.
    let session = slamnav_tests::session_to(hil.runtime_port);
    let (tx, rx) = std::sync::mpsc::channel();
    let _sub = session
        .declare_subscriber("cmd_vel")
        .callback(move |s| {
            let t: Result<slamnav_runtime::io::wire::Twist, _> =
                slamnav_runtime::io::wire::from_cdr(&s.payload().to_bytes());
            let _ = tx.send((Instant::now(), t.ok()));
        })
        .wait()
        .expect("subscribing to cmd_vel");
    // Wait until commands flow, then kill the sim outright.
    let first = rx.recv_timeout(Duration::from_secs(30)).expect("commands from the runtime");
    assert!(first.1.is_some(), "a Twist");
    std::thread::sleep(Duration::from_secs(2));
    sim.signal("KILL");
    let killed = Instant::now();
    let status = rt.expect_exit(Duration::from_secs(15));
    assert!(status.success(), "{}", rt.log_text());
    let after: Vec<_> = rx.try_iter().filter(|(at, _)| *at > killed + Duration::from_millis(300)).collect();
    assert!(after.len() >= 10, "kept commanding for 2 s at 10 Hz, got {} commands", after.len());
    for (_, t) in &after {
        let t = t.expect("a Twist");
        assert_eq!((t.linear.x, t.angular.z), (0.0, 0.0), "a non-zero command with the sim gone");
    }
    assert_eq!(hil.runtime_summary()["outcome"], "source-ended");
}

#[test]
fn sigint_to_the_runtime_leaves_a_zero_as_the_last_command() {
    use zenoh::Wait;
    let _one_at_a_time = slamnav_tests::exclusive();
    let mut hil = Hil::new(LONG_EPISODE, Pacing::Realtime);
    hil.sim_flag("--max-duration", 60.0);
    let mut sim = hil.start_sim();
    // Ground truth, straight from the sim.
    let session = slamnav_tests::session_to(hil.sim_port);
    let (tx, truth) = std::sync::mpsc::channel();
    let _sub = session
        .declare_subscriber("slamnav/sim/truth")
        .callback(move |s| {
            let _ = tx.send(serde_json::from_slice::<serde_json::Value>(&s.payload().to_bytes()).ok());
        })
        .wait()
        .expect("subscribing to the ground truth");
    let mut rt = hil.start_runtime();
    std::thread::sleep(Duration::from_secs(5));
    let truth: Vec<_> = truth.try_iter().collect();
    assert!(truth.len() >= 20, "{} ground-truth messages in 5 s at 10 Hz", truth.len());
    let first = truth[0].as_ref().expect("ground truth is JSON");
    assert!(f(first, "goal_distance_m") > 0.0 && first["pose"].as_array().is_some_and(|p| p.len() == 3), "{first}");
    rt.signal("INT");
    assert!(rt.expect_exit(Duration::from_secs(10)).success(), "{}", rt.log_text());
    assert!(sim.expect_exit(Duration::from_secs(20)).success(), "{}", sim.log_text());
    let report = hil.sim_report();
    assert_eq!(report["outcome"], "runtime-gone", "{report}");
    assert!(f(&report, "commands_received") > 20.0, "{report}");
    let last = &report["last_command"];
    assert_eq!((f(last, "linear_mps"), f(last, "angular_radps")), (0.0, 0.0), "{report}");
    assert_eq!(hil.runtime_summary()["outcome"], "interrupted");
}

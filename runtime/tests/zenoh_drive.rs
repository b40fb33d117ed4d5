//! The zenoh drive on loopback: a real zenoh subscriber (another session, as a ROS 2 bridge
//! would be) receives the exact CDR bytes of the Twist the runtime meant.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails
#![cfg(feature = "zenoh")]

use slamnav_runtime::config::ZenohConfig;
use slamnav_runtime::control::governor::StopReason;
use slamnav_runtime::io::DriveCommand;
use slamnav_runtime::io::DriveSink;
use slamnav_runtime::io::ros2::{Graph, KeyStyle, TWIST};
use slamnav_runtime::io::sink::zenoh::ZenohDrive;
use slamnav_runtime::io::wire::{Twist, from_cdr, to_cdr, twist};
use slamnav_runtime::io::zenoh::open_session;
use std::time::{Duration, Instant};
use zenoh::Wait;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A listening session and a client session connected to it on loopback.
fn pair() -> (zenoh::Session, zenoh::Session) {
    pair_capped(16 * 1024 * 1024)
}

/// The same, the listener reassembling messages of at most `max_message_bytes`.
fn pair_capped(max_message_bytes: u64) -> (zenoh::Session, zenoh::Session) {
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let listener = open_session(&ZenohConfig {
        mode: "peer".into(),
        connect: vec![],
        listen: vec![endpoint.clone()],
        multicast_scouting: false,
        max_message_bytes,
        tls: None,
        config_file: None,
        allow_insecure_listen: false,
    })
    .unwrap();
    let robot = open_session(&ZenohConfig {
        mode: "client".into(),
        connect: vec![endpoint],
        listen: vec![],
        multicast_scouting: false,
        max_message_bytes: 16 * 1024 * 1024,
        tls: None,
        config_file: None,
        allow_insecure_listen: false,
    })
    .unwrap();
    (listener, robot)
}

/// A status of a tracked frame stamped `ns` with SLAM's pose `pose`.
fn tracked_beat(period: u64, ns: u64, pose: [f64; 3]) -> slamnav_runtime::io::Heartbeat {
    slamnav_runtime::io::Heartbeat {
        period,
        tracking: slamnav_slam::TrackingState::Ok,
        tracked_points: 300,
        pose: Some(pose),
        frame_timestamp_s: Some(ns as f64 * 1e-9),
        frame_stamp_ns: Some(ns),
        goal: None,
        goals_refused: 0,
        goals_refused_by: Default::default(),
        frames_rejected: Default::default(),
        command: DriveCommand::default(),
        stop: None,
        deadline_misses: 0,
        slam_ms: 0.0,
        overhead_ms: 0.0,
    }
}

/// A payload beyond `zenoh.max_message_bytes` is dropped by the transport, not buffered: the
/// subscriber sees the small messages around it and never the big one.
#[test]
fn messages_beyond_the_size_cap_never_reach_the_subscriber() {
    const CAP: u64 = 1024 * 1024;
    let (listener, robot) = pair_capped(CAP);
    let subscriber = listener.declare_subscriber("slamnav/test/big").wait().unwrap();
    let publisher = robot.declare_publisher("slamnav/test/big").wait().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    for size in [1000usize, 4 * CAP as usize, 2000] {
        publisher.put(vec![7u8; size]).wait().unwrap();
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut sizes = Vec::new();
    while sizes.len() < 2 && Instant::now() < deadline {
        if let Ok(Some(s)) = subscriber.recv_timeout(Duration::from_millis(100)) {
            sizes.push(s.payload().len());
        }
    }
    std::thread::sleep(Duration::from_millis(300));
    while let Ok(Some(s)) = subscriber.try_recv() {
        sizes.push(s.payload().len());
    }
    assert_eq!(sizes, [1000, 2000], "the 4 MB message is dropped");
}

#[test]
fn rmw_zenoh_style_uses_the_typed_key_and_the_attachment() {
    let (listener, robot) = pair();
    let rmw7 = Graph { style: KeyStyle::RmwZenoh, domain_id: 7, ..Graph::default() };
    let key = rmw7.publish_key("tb3/cmd_vel", TWIST);
    assert!(key.starts_with("7/tb3/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_"));
    let subscriber = listener.declare_subscriber(key.as_str()).wait().unwrap();
    let mut drive = ZenohDrive::new(&robot, &rmw7, "/tb3/cmd_vel", false, None, false).unwrap();
    let cmd = DriveCommand { linear_mps: 0.04, angular_radps: 0.02 };
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut seen = Vec::new();
    while seen.len() < 2 {
        drive.send(cmd, None).unwrap();
        if let Ok(Some(sample)) = subscriber.recv_timeout(Duration::from_millis(100)) {
            assert_eq!(sample.key_expr().as_str(), key);
            assert_eq!(sample.payload().to_bytes().to_vec(), to_cdr(&twist(0.04, 0.02)).unwrap());
            let att = sample.attachment().expect("rmw_zenoh reads an attachment").to_bytes().to_vec();
            let att = zenoh::bytes::ZBytes::from(att);
            let mut d = zenoh_ext::ZDeserializer::new(&att);
            assert_eq!(d.deserialize::<String>().unwrap(), "sequence_number");
            let seq: i64 = d.deserialize().unwrap();
            assert_eq!(d.deserialize::<String>().unwrap(), "source_timestamp");
            let ts: i64 = d.deserialize().unwrap();
            assert_eq!(d.deserialize::<String>().unwrap(), "source_gid");
            let gid: Vec<u8> = d.deserialize().unwrap();
            assert!(d.done(), "nothing after the gid");
            assert_eq!(gid, robot.zid().to_le_bytes().to_vec(), "the GID is the publisher's session id");
            let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as i64;
            assert!((now - ts).abs() < 5_000_000_000, "source timestamp is wall-clock ns");
            seen.push(seq);
        }
        assert!(Instant::now() < deadline, "no sample within 10 s");
    }
    assert!(seen[0] >= 1 && seen[1] > seen[0], "sequence numbers count up: {seen:?}");
}

#[test]
fn twist_arrives_byte_exact() {
    let (listener, robot) = pair();
    let subscriber = listener.declare_subscriber("cmd_vel").wait().unwrap();
    let mut drive = ZenohDrive::new(&robot, &Graph::default(), "cmd_vel", false, None, false).unwrap();

    let cmd = DriveCommand { linear_mps: 0.05, angular_radps: -0.08 };
    let want = to_cdr(&twist(0.05, -0.08)).unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    let got = loop {
        // Publish until the subscription has propagated and a sample arrives.
        drive.send(cmd, None).unwrap();
        if let Ok(Some(sample)) = subscriber.recv_timeout(Duration::from_millis(100)) {
            break sample.payload().to_bytes().to_vec();
        }
        assert!(Instant::now() < deadline, "no sample within 10 s");
    };
    assert_eq!(got.len(), 52, "a CDR Twist is 52 bytes");
    assert_eq!(got, want);
    assert_eq!(from_cdr::<Twist>(&got).unwrap(), twist(0.05, -0.08));

    // A stop is a zero Twist.
    drive.send(DriveCommand::ZERO, Some(StopReason::Shutdown)).unwrap();
    let zero = loop {
        let s = subscriber.recv_timeout(Duration::from_secs(5)).unwrap().expect("sample");
        let b = s.payload().to_bytes().to_vec();
        if b != want {
            break b;
        }
    };
    assert_eq!(from_cdr::<Twist>(&zero).unwrap(), Twist::default());
}

/// Odometry, pose and tf leave stamped with the frame's capture time to the nanosecond, over a
/// real zenoh link: a tf lookup or an ExactTime synchroniser at an image's stamp finds them.
/// The stamps are ones that seconds as f64 would round (about 240 ns apart near 1.7e9 s).
#[test]
fn odometry_pose_and_tf_carry_the_frames_stamp_to_the_nanosecond() {
    use slamnav_runtime::io::ros2::{self, Odometry, PoseFrames, PoseStamped, TfMessage};
    use slamnav_runtime::io::zenoh_ros2::{Ros2Outputs, Ros2Telemetry};
    let (listener, robot) = pair();
    let graph = Graph { style: KeyStyle::RmwZenoh, ..Graph::default() };
    let out = Ros2Outputs {
        odom: Some("slamnav/odom".into()),
        pose: Some("slamnav/pose".into()),
        status: None,
        tf: ros2::tf::TfMode::MapToBase,
        base_odom: None,
    };
    let frames = PoseFrames { map: "map".into(), base: "base_link".into(), odom: "odom".into() };
    let sub = |topic: &str, ty| listener.declare_subscriber(graph.subscribe_key(topic, ty)).wait().unwrap();
    let (odom, pose, tf) =
        (sub("slamnav/odom", ros2::ODOMETRY), sub("slamnav/pose", ros2::POSE_STAMPED), sub("tf", ros2::TF_MESSAGE));
    let mut telemetry = Ros2Telemetry::new(&robot, &graph, frames, &out).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let stamps: Vec<u64> = (0..5).map(|i| 1_766_000_000_123_456_789 + i * 33_333_337).collect();
    for (i, &ns) in stamps.iter().enumerate() {
        let beat = tracked_beat(i as u64 + 1, ns, [0.01 * i as f64, 0.0, 0.0]);
        telemetry.heartbeat(&beat).unwrap();
    }
    let next = |s: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>| {
        s.recv_timeout(Duration::from_secs(5)).unwrap().expect("a message").payload().to_bytes().into_owned()
    };
    for &ns in &stamps {
        let o: Odometry = from_cdr(&next(&odom)).unwrap();
        let p: PoseStamped = from_cdr(&next(&pose)).unwrap();
        let t: TfMessage = from_cdr(&next(&tf)).unwrap();
        assert_eq!(ros2::stamp_ns(o.header.stamp), ns as i64, "odometry");
        assert_eq!(ros2::stamp_ns(p.header.stamp), ns as i64, "pose");
        assert_eq!(ros2::stamp_ns(t.transforms[0].header.stamp), ns as i64, "tf");
    }
}

/// `ros2.distro = "humble"`: cmd_vel goes out on the key rmw_zenoh on Humble subscribes to
/// (`TypeHashNotSupported` in the hash chunk, under the namespace), a Jazzy subscriber hears
/// nothing, and a goal a Humble node publishes (rviz on Humble) is heard.
#[test]
fn on_humble_keys_carry_no_type_hash_and_goals_from_humble_are_heard() {
    use slamnav_runtime::io::GoalInbox;
    use slamnav_runtime::io::ros2::{self, POSE_STAMPED, RosDistro};
    use slamnav_runtime::io::zenoh_ros2::Ros2Goals;
    let (listener, robot) = pair();
    let humble =
        Graph { style: KeyStyle::RmwZenoh, domain_id: 0, distro: RosDistro::Humble, namespace: "robot1".into() };
    let jazzy = Graph { distro: RosDistro::Jazzy, ..humble.clone() };
    let humble_key = "0/robot1/cmd_vel/geometry_msgs::msg::dds_::Twist_/TypeHashNotSupported";
    assert_eq!(humble.publish_key("cmd_vel", TWIST), humble_key);
    let on_humble = listener.declare_subscriber(humble_key).wait().unwrap();
    let on_jazzy = listener.declare_subscriber(jazzy.publish_key("cmd_vel", TWIST)).wait().unwrap();
    let mut drive = ZenohDrive::new(&robot, &humble, "cmd_vel", false, None, false).unwrap();
    let mut goals = Ros2Goals::new(&robot, &humble, "goal_pose").unwrap();
    let rviz = listener.declare_publisher(humble.publish_key("goal_pose", POSE_STAMPED)).wait().unwrap();
    assert!(rviz.key_expr().as_str().ends_with("/TypeHashNotSupported"));
    let frames = ros2::PoseFrames { map: "map".into(), base: "base_link".into(), odom: "odom".into() };
    let goal = to_cdr(&ros2::pose_stamped(&frames, ros2::time_of_ns(1), [1.5, -0.5, 0.0])).unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    let (mut commands, mut heard) = (0, None);
    while (commands < 2 || heard.is_none()) && Instant::now() < deadline {
        drive.send(DriveCommand { linear_mps: 0.03, angular_radps: 0.0 }, None).unwrap();
        rviz.put(goal.clone()).wait().unwrap();
        if let Ok(Some(s)) = on_humble.recv_timeout(Duration::from_millis(100)) {
            assert_eq!(s.payload().to_bytes().to_vec(), to_cdr(&twist(0.03, 0.0)).unwrap());
            commands += 1;
        }
        heard = heard.or_else(|| goals.take());
    }
    assert!(commands >= 2, "{commands} commands on the Humble key");
    let heard = heard.expect("the Humble goal was heard");
    assert_eq!((heard.x_m, heard.y_m, heard.frame_id.as_str()), (1.5, -0.5, "map"));
    assert!(on_jazzy.try_recv().unwrap().is_none(), "nothing on the Jazzy key");
}

/// A CameraInfo that changes mid-run (a driver restarted at another resolution) is ignored,
/// SLAM keeps the first calibration, and the change is counted; the same calibration re-sent
/// (every driver publishes it with each image) is not.
#[test]
fn a_changed_camera_info_is_counted_and_the_first_calibration_kept() {
    use slamnav_runtime::io::CameraSource;
    use slamnav_runtime::io::ros2::{self, CAMERA_INFO};
    use slamnav_runtime::io::source::ros2::{Ros2Camera, Ros2CameraTopics};
    let (listener, robot) = pair();
    let graph = Graph { style: KeyStyle::RmwZenoh, ..Graph::default() };
    let topics = Ros2CameraTopics {
        colour: "camera/color/image_raw".into(),
        depth: "camera/depth/image_raw".into(),
        info: "camera/color/camera_info".into(),
        pair_tolerance_s: 0.02,
        baseline_m: 0.075,
        clock: slamnav_runtime::io::StampClock::Unsynchronised,
    };
    let mut camera = Ros2Camera::new(&robot, &graph, topics).unwrap();
    let driver = listener.declare_publisher(graph.publish_key("camera/color/camera_info", CAMERA_INFO)).wait().unwrap();
    let camera_at = |width, height| slamnav_slam::PinholeCamera::from_hfov(width, height, 58.0, 0.075);
    let (vga, qvga) = (camera_at(640, 480), camera_at(320, 240));
    let info = |ns, c: &slamnav_slam::PinholeCamera| to_cdr(&ros2::camera_info_of(ros2::time_of_ns(ns), c)).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    driver.put(info(1, &vga)).wait().unwrap();
    let first = camera.wait_calibration(Duration::from_secs(5), Duration::from_millis(50), || Ok(())).unwrap();
    assert_eq!((first.width, first.height), (640, 480));
    for ns in 2..5 {
        driver.put(info(ns, &vga)).wait().unwrap();
    }
    driver.put(info(5, &qvga)).wait().unwrap();
    driver.put(info(6, &qvga)).wait().unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    while camera.rejects().calibration_changed < 2 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let rejects = camera.rejects();
    assert_eq!(rejects.calibration_changed, 2, "{rejects:?}");
    assert_eq!(rejects.total(), 2, "re-sent calibrations are not refusals: {rejects:?}");
    let again = camera.wait_calibration(Duration::from_secs(1), Duration::from_millis(50), || Ok(())).unwrap();
    assert_eq!((again.width, again.height), (640, 480), "the first calibration is kept");
}

/// REP 105: with the base publishing `odom → base_link` (its odometry, offset and drifting from
/// SLAM's map), the runtime publishes `map → odom` such that tf's chain `map → odom →
/// base_link` is SLAM's pose at the image's stamp, also for stamps between odometry samples.
#[test]
fn map_to_odom_chains_with_the_bases_odometry_to_slams_pose() {
    use slamnav_runtime::io::ros2::tf::{TfMode, compose, inverse};
    use slamnav_runtime::io::ros2::{self, ODOMETRY, PoseFrames, TfMessage};
    use slamnav_runtime::io::zenoh_ros2::{Ros2Outputs, Ros2Telemetry};
    let (listener, robot) = pair();
    let graph = Graph { style: KeyStyle::RmwZenoh, ..Graph::default() };
    let out = Ros2Outputs { tf: TfMode::MapToOdom, base_odom: Some("odom".into()), ..Ros2Outputs::default() };
    let frames = PoseFrames { map: "map".into(), base: "base_link".into(), odom: "odom".into() };
    // The base's odometry message: odom -> base_link.
    let base_frames = PoseFrames { map: "odom".into(), ..frames.clone() };
    let tf = listener.declare_subscriber(graph.subscribe_key("tf", ros2::TF_MESSAGE)).wait().unwrap();
    let base = listener.declare_publisher(graph.publish_key("odom", ODOMETRY)).wait().unwrap();
    let mut telemetry = Ros2Telemetry::new(&robot, &graph, frames.clone(), &out).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    // The robot drives an arc; SLAM sees it from the start pose, the base's odometry from a
    // frame 0.5 m and 0.3 rad away, drifting 0.01 rad per sample.
    const T0: u64 = 1_766_000_000_000_000_000;
    const ODOM_PERIOD: u64 = 20_000_000;
    let truth = |t: f64| [0.2 * t.sin() * 2.0, 0.4 * (1.0 - t.cos()), 0.2 * t];
    let odom_frame = |k: u64| [0.5, -0.2, 0.3 + 0.01 * k as f64];
    let base_odom = |k: u64| compose(odom_frame(k), truth(k as f64 * 0.02));
    for k in 0..=50u64 {
        let m = ros2::odometry(&base_frames, ros2::time_of_ns(T0 + k * ODOM_PERIOD), base_odom(k), (0.0, 0.0));
        base.put(to_cdr(&m).unwrap()).wait().unwrap();
    }
    std::thread::sleep(Duration::from_millis(300));
    // Images at odometry samples (k = 10, 30) and between two (k = 20.5): the odometry there
    // is interpolated, so the chain holds to the interpolation's error.
    for (i, k) in [10.0, 20.5, 30.0].into_iter().enumerate() {
        let ns = T0 + (k * ODOM_PERIOD as f64) as u64;
        let beat = tracked_beat(i as u64 + 1, ns, truth(k * 0.02));
        telemetry.heartbeat(&beat).unwrap();
        let s = tf.recv_timeout(Duration::from_secs(5)).unwrap().expect("a map -> odom transform");
        let m: TfMessage = from_cdr(&s.payload().to_bytes()).unwrap();
        let t = &m.transforms[0];
        assert_eq!((t.header.frame_id.as_str(), t.child_frame_id.as_str()), ("map", "odom"));
        assert_eq!(ros2::stamp_ns(t.header.stamp), ns as i64);
        let q = t.transform.rotation;
        let map_from_odom = [t.transform.translation.x, t.transform.translation.y, 2.0 * q.z.atan2(q.w)];
        // What tf computes for map -> base_link: the map -> odom just sent, then the base's
        // odometry at the stamp (the samples around it, interpolated as tf interpolates).
        let (k0, k1) = (k.floor() as u64, k.ceil() as u64);
        let f = k - k.floor();
        let (a, b) = (base_odom(k0), base_odom(k1));
        let odom_at = [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])];
        let chained = compose(map_from_odom, odom_at);
        let slam = truth(k * 0.02);
        for j in 0..3 {
            assert!((chained[j] - slam[j]).abs() < 1e-9, "image at k = {k}: {chained:?} against SLAM's {slam:?}");
        }
        // And map -> odom is the odometry frame's offset, inverted.
        let expected = inverse(odom_frame(k0));
        if f == 0.0 {
            for j in 0..3 {
                assert!(
                    (map_from_odom[j] - expected[j]).abs() < 1e-9,
                    "k = {k}: {map_from_odom:?} against {expected:?}"
                );
            }
        }
    }
    // An image after the base stopped publishing (0.1 s past its last sample) gets none.
    let late = T0 + 50 * ODOM_PERIOD + 150_000_000;
    let beat = tracked_beat(9, late, truth(1.3));
    telemetry.heartbeat(&beat).unwrap();
    assert!(tf.recv_timeout(Duration::from_millis(500)).unwrap().is_none(), "no map -> odom without odometry");
}

//! The zenoh drive on loopback: a real zenoh subscriber (another session, as a ROS 2 bridge
//! would be) receives the exact CDR bytes of the Twist the runtime meant.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails
#![cfg(feature = "zenoh")]

use slamnav_runtime::config::ZenohConfig;
use slamnav_runtime::control::governor::StopReason;
use slamnav_runtime::io::DriveCommand;
use slamnav_runtime::io::DriveSink;
use slamnav_runtime::io::sink::zenoh::{DriveKey, ZenohDrive};
use slamnav_runtime::io::wire::{Twist, from_cdr, rmw_zenoh_key, to_cdr, twist};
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
    })
    .unwrap();
    (listener, robot)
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
    let key = rmw_zenoh_key(7, "tb3/cmd_vel", false);
    assert!(key.starts_with("7/tb3/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_"));
    let subscriber = listener.declare_subscriber(key.as_str()).wait().unwrap();
    let mut drive =
        ZenohDrive::new(&robot, DriveKey::RmwZenoh { domain_id: 7, topic: "/tb3/cmd_vel".into() }, false, None)
            .unwrap();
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
    let mut drive = ZenohDrive::new(&robot, DriveKey::Bridge("cmd_vel".into()), false, None).unwrap();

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

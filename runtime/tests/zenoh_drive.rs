//! The zenoh drive on loopback: a real zenoh subscriber (another session, as a ROS 2 bridge
//! would be) receives the exact CDR bytes of the Twist the runtime meant.
#![cfg(feature = "zenoh")]

use slamnav_runtime::config::ZenohConfig;
use slamnav_runtime::control::governor::{DriveCommand, StopReason};
use slamnav_runtime::io::DriveSink;
use slamnav_runtime::io::wire::{Twist, from_cdr, to_cdr, twist};
use slamnav_runtime::io::zenoh::{ZenohDrive, open_session};
use std::time::{Duration, Instant};
use zenoh::Wait;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

#[test]
fn twist_arrives_byte_exact() {
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let listener = open_session(&ZenohConfig {
        mode: "peer".into(),
        connect: vec![],
        listen: vec![endpoint.clone()],
        multicast_scouting: false,
    })
    .unwrap();
    let subscriber = listener.declare_subscriber("cmd_vel").wait().unwrap();
    let robot = open_session(&ZenohConfig {
        mode: "client".into(),
        connect: vec![endpoint],
        listen: vec![],
        multicast_scouting: false,
    })
    .unwrap();
    let mut drive = ZenohDrive::new(&robot, "cmd_vel", false, None).unwrap();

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

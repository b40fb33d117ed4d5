//! Who may drive the robot: zenoh over TLS with mutual authentication on loopback. The robot
//! side listens with the robot's CA; a runtime holding a certificate that CA signed publishes
//! `cmd_vel` and it arrives; a session without a certificate, or with one from another CA, never
//! connects, so nothing it publishes reaches the robot. Certificates are made by the deploy
//! recipe, `deploy/tls/make-certs.sh` (the `openssl` command line).

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails
#![cfg(feature = "zenoh")]

use slamnav_runtime::config::{ZenohConfig, ZenohTls};
use slamnav_runtime::io::DriveCommand;
use slamnav_runtime::io::DriveSink;
use slamnav_runtime::io::ros2::Graph;
use slamnav_runtime::io::sink::zenoh::ZenohDrive;
use slamnav_runtime::io::zenoh::open_session;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// The deploy recipe itself: `deploy/tls/make-certs.sh DIR localhost CLIENT` makes a CA and
/// certificates it signs (`robot` for the listener, `CLIENT` for a client).
fn make_certs(dir: &Path, client: &str) {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../deploy/tls/make-certs.sh");
    let out = Command::new("bash").arg(script).arg(dir).args(["localhost", client]).output().expect("bash");
    assert!(out.status.success(), "make-certs.sh: {}", String::from_utf8_lossy(&out.stderr));
}

fn tls(dir: &Path, name: &str) -> Option<ZenohTls> {
    Some(ZenohTls {
        root_ca_certificate: dir.join("ca.pem"),
        certificate: dir.join(format!("{name}.pem")),
        private_key: dir.join(format!("{name}.key")),
        mutual: true,
        verify_name: true,
    })
}

fn session(
    mode: &str,
    listen: Vec<String>,
    connect: Vec<String>,
    tls: Option<ZenohTls>,
) -> Result<zenoh::Session, String> {
    let cfg = ZenohConfig {
        mode: mode.into(),
        connect,
        listen,
        multicast_scouting: false,
        max_message_bytes: 16 * 1024 * 1024,
        tls,
        config_file: None,
        allow_insecure_listen: false,
    };
    open_session(&cfg).map_err(|e| e.to_string())
}

/// Commands that reach `robot` on `cmd_vel` from a drive on `session` within `wait`.
fn commands_arriving(robot: &zenoh::Session, session: &zenoh::Session, wait: Duration) -> usize {
    let subscriber = robot.declare_subscriber("cmd_vel").wait().unwrap();
    let mut drive = ZenohDrive::new(session, &Graph::default(), "cmd_vel", false, None, false).unwrap();
    let deadline = Instant::now() + wait;
    let mut got = 0;
    while Instant::now() < deadline {
        drive.send(DriveCommand { linear_mps: 0.2, angular_radps: 0.0 }, None).unwrap();
        while let Ok(Some(_)) = subscriber.try_recv() {
            got += 1;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    got
}

#[test]
fn only_a_certificate_from_the_robots_ca_can_publish_cmd_vel() {
    let dir = tempfile::tempdir().unwrap();
    let (robot_ca, rogue_ca) = (dir.path().join("robot"), dir.path().join("rogue"));
    make_certs(&robot_ca, "runtime");
    make_certs(&rogue_ca, "rogue");
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let endpoint = format!("tls/localhost:{port}");
    let robot = session("peer", vec![endpoint.clone()], vec![], tls(&robot_ca, "robot")).expect("the robot listens");

    let runtime = session("client", vec![], vec![endpoint.clone()], tls(&robot_ca, "runtime"))
        .expect("the runtime's certificate is accepted");
    let n = commands_arriving(&robot, &runtime, Duration::from_secs(3));
    assert!(n > 5, "the runtime's commands arrive ({n})");
    drop(runtime);

    // A certificate from another CA, and none at all (plain TCP to the TLS port): no session.
    let rogue = session("client", vec![], vec![endpoint.clone()], tls(&rogue_ca, "rogue"));
    assert!(rogue.is_err(), "a certificate from another CA connects");
    let plain = session("client", vec![], vec![format!("tcp/localhost:{port}")], None);
    assert!(plain.is_err(), "plain TCP to the TLS port connects");
    // A peer that only tries (and keeps trying) gets nothing through either.
    let peer = session("peer", vec![], vec![endpoint], tls(&rogue_ca, "rogue")).expect("a peer opens alone");
    assert_eq!(commands_arriving(&robot, &peer, Duration::from_secs(2)), 0, "the rogue peer's commands arrive");
}

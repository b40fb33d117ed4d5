//! Cross-crate integration and hardware-in-the-loop tests for slamnav (in `tests/tests/`).
//!
//! This library is their harness: it finds the two real binaries (`slamnav-sim` and
//! `slamnav-runtime`, with zenoh) as the test build made them, starts them as separate processes on loopback
//! ports chosen per test, bounds every wait, and kills what it started when a test ends.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is how it fails

use slamnav_runtime::config::ZenohConfig;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The workspace root (configs/ lives there).
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).unwrap_or_default()
}

/// Paths of the two binaries. `SLAMNAV_BIN_DIR` names a folder that has both; otherwise they
/// are the ones `cargo test --workspace` builds for the integration tests (test profile:
/// optimised, with debug assertions). Asking cargo for them again is a no-op when the outer
/// command was `cargo test --workspace`, and builds them once otherwise, so a test never runs a
/// stale binary and a machine compiles the workspace in one profile only.
pub struct Binaries {
    pub sim: PathBuf,
    pub runtime: PathBuf,
}

/// Environment variables cargo sets for a test process, by prefix (not `CARGO`, `CARGO_HOME`
/// or `CARGO_TARGET_DIR`, which the nested build needs).
const CARGO_TEST_VARS: &[&str] = &[
    "CARGO_MANIFEST_",
    "CARGO_PKG_",
    "CARGO_CRATE_",
    "CARGO_PRIMARY_PACKAGE",
    "CARGO_BIN_",
    "CARGO_TARGET_TMPDIR",
    "CARGO_RUSTC_CURRENT_DIR",
    "OUT_DIR",
];

pub fn binaries() -> &'static Binaries {
    static BINS: OnceLock<Binaries> = OnceLock::new();
    BINS.get_or_init(|| {
        if let Ok(dir) = std::env::var("SLAMNAV_BIN_DIR") {
            let dir = PathBuf::from(dir);
            return Binaries { sim: dir.join("slamnav-sim"), runtime: dir.join("slamnav-runtime") };
        }
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut command = Command::new(cargo);
        // Without the variables cargo sets for this test (its package's): build scripts that
        // watch them (ring's, for CARGO_MANIFEST_DIR) would see a change and rebuild half of
        // zenoh, and the outer `cargo test --workspace` would rebuild it back next time.
        for (key, _) in std::env::vars_os() {
            let k = key.to_string_lossy();
            if CARGO_TEST_VARS.iter().any(|p| k.starts_with(p)) {
                command.env_remove(&key);
            }
        }
        let out = command
            .current_dir(workspace())
            .args(["test", "--workspace", "--no-run", "--message-format=json"])
            .stderr(Stdio::inherit())
            .output()
            .expect("running cargo test --no-run for the HIL binaries");
        assert!(out.status.success(), "cargo test --no-run for slamnav-sim and slamnav-runtime failed");
        let mut found = (None, None);
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else { continue };
            let is_bin = v["target"]["kind"].as_array().is_some_and(|k| k.iter().any(|k| k == "bin"));
            let Some(exe) = v.get("executable").and_then(|e| e.as_str()).filter(|_| is_bin) else { continue };
            let exe = PathBuf::from(exe);
            match exe.file_stem().and_then(|s| s.to_str()) {
                Some("slamnav-sim") => found.0 = Some(exe),
                Some("slamnav-runtime") => found.1 = Some(exe),
                _ => {}
            }
        }
        match found {
            (Some(sim), Some(runtime)) => Binaries { sim, runtime },
            _ => panic!("cargo did not report both executables"),
        }
    })
}

/// Held by each HIL test for its whole run: real-time tests measure reaction times in control
/// periods, which a second pair of processes competing for two cores would distort.
pub fn exclusive() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// A loopback TCP port free at the time of asking.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).expect("a free port")
}

/// A child process that is killed when dropped; its stdout and stderr go to a log file.
pub struct Proc {
    pub name: &'static str,
    child: Child,
    pub log: PathBuf,
}

impl Proc {
    pub fn spawn(name: &'static str, cmd: &mut Command, log: PathBuf) -> Self {
        let file = std::fs::File::create(&log).expect("creating a log file");
        let err = file.try_clone().expect("cloning the log file");
        let child = cmd.stdout(file).stderr(err).spawn().unwrap_or_else(|e| panic!("starting {name}: {e}"));
        Self { name, child, log }
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Waits up to `limit` for the process to exit.
    pub fn wait(&mut self, limit: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + limit;
        loop {
            if let Ok(Some(status)) = self.child.try_wait() {
                return Some(status);
            }
            if Instant::now() > deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn signal(&self, signal: &str) {
        let ok = Command::new("kill").arg(format!("-{signal}")).arg(self.pid().to_string()).status();
        assert!(ok.is_ok_and(|s| s.success()), "kill -{signal} {}", self.name);
    }

    pub fn log_text(&self) -> String {
        let mut s = String::new();
        let _ = std::fs::File::open(&self.log).and_then(|mut f| f.read_to_string(&mut s));
        s
    }

    /// Waits for exit or panics with the log's tail.
    pub fn expect_exit(&mut self, limit: Duration) -> ExitStatus {
        match self.wait(limit) {
            Some(s) => s,
            None => panic!("{} did not exit within {limit:?}; log tail:\n{}", self.name, tail(&self.log_text())),
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub fn tail(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(30)..].join("\n")
}

/// Sets `a.b.c = value` in a TOML table, creating tables on the way.
pub fn set(table: &mut toml::Table, dotted: &str, value: toml::Value) {
    let mut t = table;
    let parts: Vec<&str> = dotted.split('.').collect();
    for p in &parts[..parts.len() - 1] {
        t = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .expect("a table on the dotted path");
    }
    t.insert(parts[parts.len() - 1].to_string(), value);
}

pub fn read_table(path: &Path) -> toml::Table {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.parse().unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A test session's zenoh config: `mode`, connecting to `endpoint` only.
fn test_config(mode: &str, endpoint: String, tls: Option<slamnav_runtime::config::ZenohTls>) -> ZenohConfig {
    ZenohConfig {
        mode: mode.into(),
        connect: vec![endpoint],
        listen: vec![],
        multicast_scouting: false,
        max_message_bytes: 16 * 1024 * 1024,
        tls,
        config_file: None,
        allow_insecure_listen: false,
    }
}

/// A zenoh session of the test's own, connected to one side of the link on loopback.
pub fn session_to(port: u16) -> zenoh::Session {
    let z = test_config("peer", format!("tcp/127.0.0.1:{port}"), None);
    slamnav_runtime::io::zenoh::open_session(&z).expect("test session")
}

/// The deploy recipe's certificates (`deploy/tls/make-certs.sh DIR localhost CLIENT...`): a CA,
/// `robot.{pem,key}` for the listening side, and one pair per client, its name as common name.
pub fn make_certs(dir: &Path, clients: &[&str]) {
    let out = Command::new("bash")
        .arg(workspace().join("deploy/tls/make-certs.sh"))
        .arg(dir)
        .arg("localhost")
        .args(clients)
        .output()
        .expect("running bash deploy/tls/make-certs.sh");
    assert!(out.status.success(), "make-certs.sh: {}", String::from_utf8_lossy(&out.stderr));
}

/// The `[zenoh.tls]` table for certificate `name` of the CA in `certs`.
fn tls_table(certs: &Path, name: &str) -> toml::Value {
    let mut t = toml::Table::new();
    let path = |f: String| toml::Value::String(certs.join(f).display().to_string());
    t.insert("root_ca_certificate".into(), path("ca.pem".into()));
    t.insert("certificate".into(), path(format!("{name}.pem")));
    t.insert("private_key".into(), path(format!("{name}.key")));
    toml::Value::Table(t)
}

/// A client session of the test's own over mutual TLS to `port` on loopback, holding
/// certificate `name` of the CA in `certs`; tried until `within` has passed (the other side may
/// still be starting).
pub fn tls_session_to(port: u16, certs: &Path, name: &str, within: Duration) -> Result<zenoh::Session, String> {
    let tls = slamnav_runtime::config::ZenohTls {
        root_ca_certificate: certs.join("ca.pem"),
        certificate: certs.join(format!("{name}.pem")),
        private_key: certs.join(format!("{name}.key")),
        mutual: true,
        verify_name: true,
    };
    let z = test_config("client", format!("tls/localhost:{port}"), Some(tls));
    let deadline = Instant::now() + within;
    loop {
        match slamnav_runtime::io::zenoh::open_session(&z) {
            Ok(s) => return Ok(s),
            Err(e) if Instant::now() > deadline => return Err(format!("no TLS session to port {port}: {e}")),
            Err(_) => std::thread::sleep(Duration::from_millis(200)),
        }
    }
}

/// Pacing for both sides.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Pacing {
    Lockstep,
    Realtime,
}

impl Pacing {
    fn as_str(self) -> &'static str {
        match self {
            Self::Lockstep => "lockstep",
            Self::Realtime => "realtime",
        }
    }
}

/// One HIL run: `serve` and the runtime on fresh loopback ports, from the shipped configs
/// (configs/hil-sim.toml and configs/hil.toml) with per-test changes.
pub struct Hil {
    pub dir: tempfile::TempDir,
    pub sim_port: u16,
    pub runtime_port: u16,
    pub sim_config: toml::Table,
    pub runtime_config: toml::Table,
    pub sim_flags: Vec<String>,
}

impl Hil {
    /// Episode `episode` of env2's committed evaluation set, both sides at `pacing`.
    pub fn new(episode: u64, pacing: Pacing) -> Self {
        Self::of_set(None, episode, pacing)
    }

    /// The env2 episode the shipped ours-24 policy solves (`tests/fixtures/env2-solved.json`:
    /// seed 1000157, a 1.07 m goal; episode 76 of the set drawn before the tracker's
    /// initialisation rule changed), both sides at `pacing`.
    pub fn solved(pacing: Pacing) -> Self {
        Self::of_set(Some(&workspace().join("tests/fixtures/env2-solved.json")), 0, pacing)
    }

    fn of_set(set_file: Option<&Path>, episode: u64, pacing: Pacing) -> Self {
        let root = workspace();
        let mut sim = read_table(&root.join("configs/hil-sim.toml"));
        if let Some(file) = set_file {
            set(&mut sim, "set", file.display().to_string().into());
        }
        let mut rt = read_table(&root.join("configs/hil.toml"));
        let (sim_port, runtime_port) = (free_port(), free_port());
        set(&mut sim, "episode", toml::Value::Integer(episode as i64));
        set(&mut sim, "pacing", pacing.as_str().into());
        set(&mut sim, "zenoh.listen", toml::Value::Array(vec![format!("tcp/127.0.0.1:{sim_port}").into()]));
        set(&mut rt, "loop.pacing", pacing.as_str().into());
        set(&mut rt, "zenoh.connect", toml::Value::Array(vec![format!("tcp/127.0.0.1:{sim_port}").into()]));
        set(&mut rt, "zenoh.listen", toml::Value::Array(vec![format!("tcp/127.0.0.1:{runtime_port}").into()]));
        let policy = root.join("configs/policies/ours-24.policy");
        set(&mut rt, "policy.file", policy.display().to_string().into());
        let dir = tempfile::tempdir().expect("a temporary folder");
        let mut hil = Self { dir, sim_port, runtime_port, sim_config: sim, runtime_config: rt, sim_flags: Vec::new() };
        hil.set_goal_from_sim(episode);
        hil
    }

    /// The runtime's goal: the episode's goal in the start frame, as `serve` prints it.
    fn set_goal_from_sim(&mut self, episode: u64) {
        let path = self.dir.path().join("probe.toml");
        let mut probe = self.sim_config.clone();
        set(&mut probe, "max_duration_s", toml::Value::Float(1e-3));
        set(&mut probe, "zenoh.listen", toml::Value::Array(vec![]));
        std::fs::write(&path, toml::to_string(&probe).expect("toml")).expect("writing the probe config");
        let out = Command::new(&binaries().sim)
            .args(["serve", "--config"])
            .arg(&path)
            .args(["--print-goal"])
            .output()
            .expect("running slamnav-sim serve --print-goal");
        let text = String::from_utf8_lossy(&out.stdout);
        let v: serde_json::Value = serde_json::from_str(text.trim())
            .unwrap_or_else(|e| panic!("serve --print-goal for episode {episode}: {e}: {text}"));
        let (x, y) = (v["goal_x_m"].as_f64().expect("goal_x_m"), v["goal_y_m"].as_f64().expect("goal_y_m"));
        set(&mut self.runtime_config, "goal.x_m", toml::Value::Float(x));
        set(&mut self.runtime_config, "goal.y_m", toml::Value::Float(y));
    }

    /// Both sides speak ROS 2 instead of `RgbdFrame`: `serve` publishes colour and depth
    /// `sensor_msgs/Image` and `CameraInfo` on `style` keys (`rmw-zenoh` or `bridge`), and the
    /// runtime reads them with its ROS 2 camera and publishes `cmd_vel` on the same kind of key.
    pub fn speak_ros2(&mut self, style: &str) -> &mut Self {
        let mut ros = toml::Table::new();
        ros.insert("key_style".into(), style.into());
        ros.insert("domain_id".into(), toml::Value::Integer(0));
        self.sim_config.insert("ros2".into(), toml::Value::Table(ros.clone()));
        ros.insert("odom_topic".into(), "slamnav/odom".into());
        self.runtime_config.insert("ros2".into(), toml::Value::Table(ros));
        let mount = self.runtime_config["camera"]["mount"].clone();
        let mut camera = toml::Table::new();
        camera.insert("source".into(), "ros2".into());
        camera.insert("color_topic".into(), "camera/color/image_raw".into());
        camera.insert("depth_topic".into(), "camera/depth/image_raw".into());
        camera.insert("info_topic".into(), "camera/color/camera_info".into());
        camera.insert("mount".into(), mount);
        self.runtime_config.insert("camera".into(), toml::Value::Table(camera));
        set(&mut self.runtime_config, "drive.key_style", style.into());
        self
    }

    /// The robot link as deployed for a runtime on another computer: `serve` plays the robot's
    /// bridge with the deploy recipe itself as its zenoh config
    /// (`deploy/zenoh/zenoh-bridge-ros2dds-tls.json5`: mutual TLS, access control), listening
    /// on loopback; the runtime connects with the `slamnav-runtime` certificate of `certs`.
    pub fn secure(&mut self, certs: &Path) -> &mut Self {
        let endpoint = toml::Value::Array(vec![format!("tls/localhost:{}", self.sim_port).into()]);
        let recipe = workspace().join("deploy/zenoh/zenoh-bridge-ros2dds-tls.json5");
        set(&mut self.sim_config, "zenoh.listen", endpoint.clone());
        set(&mut self.sim_config, "zenoh.config_file", recipe.display().to_string().into());
        set(&mut self.sim_config, "zenoh.tls", tls_table(certs, "robot"));
        set(&mut self.runtime_config, "zenoh.connect", endpoint);
        // A runtime with TLS listens on nothing (the config refuses it): it connects out only.
        set(&mut self.runtime_config, "zenoh.listen", toml::Value::Array(vec![]));
        set(&mut self.runtime_config, "zenoh.tls", tls_table(certs, "slamnav-runtime"));
        self
    }

    pub fn sim_flag(&mut self, flag: &str, value: impl ToString) -> &mut Self {
        self.sim_flags.push(flag.into());
        self.sim_flags.push(value.to_string());
        self
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// Starts `serve` (it listens first); its report goes to `sim-report.json`.
    pub fn start_sim(&self) -> Proc {
        let cfg = self.path("hil-sim.toml");
        std::fs::write(&cfg, toml::to_string(&self.sim_config).expect("toml")).expect("writing hil-sim.toml");
        let mut cmd = Command::new(&binaries().sim);
        cmd.args(["serve", "--config"]).arg(&cfg).arg("--report").arg(self.path("sim-report.json"));
        cmd.args(&self.sim_flags);
        Proc::spawn("slamnav-sim serve", &mut cmd, self.path("sim.log"))
    }

    /// Starts the runtime; its summary goes to `runtime-summary.json`.
    pub fn start_runtime(&self) -> Proc {
        let cfg = self.path("hil.toml");
        std::fs::write(&cfg, toml::to_string(&self.runtime_config).expect("toml")).expect("writing hil.toml");
        let mut cmd = Command::new(&binaries().runtime);
        cmd.arg("--config").arg(&cfg).arg("--summary-json").arg(self.path("runtime-summary.json"));
        Proc::spawn("slamnav-runtime", &mut cmd, self.path("runtime.log"))
    }

    pub fn sim_report(&self) -> serde_json::Value {
        read_json(&self.path("sim-report.json"))
    }

    pub fn runtime_summary(&self) -> serde_json::Value {
        read_json(&self.path("runtime-summary.json"))
    }

    /// Both started, both awaited (bounded); returns (sim report, runtime summary).
    pub fn run_to_end(&self, limit: Duration) -> (serde_json::Value, serde_json::Value) {
        let mut sim = self.start_sim();
        let mut rt = self.start_runtime();
        let s = sim.expect_exit(limit);
        assert!(s.success(), "serve failed ({s}):\n{}", tail(&sim.log_text()));
        let r = rt.expect_exit(Duration::from_secs(20));
        assert!(r.success(), "runtime failed ({r}):\n{}", tail(&rt.log_text()));
        (self.sim_report(), self.runtime_summary())
    }
}

pub fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

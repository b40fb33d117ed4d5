//! `slamnav-sim serve`: Be the robot for a runtime across zenoh (hardware-in-the-loop): publish
//! RgbdFrames, take the ROS 2 Twist on cmd_vel, integrate, judge the episode, optionally inject
//! faults.

use super::*;

/// The config file, and flags that override it (faults included).
#[derive(clap::Args)]
pub struct Args {
    /// Serve config (configs/hil-sim.toml).
    #[arg(long)]
    config: PathBuf,
    /// A shipped world name or a world file (overrides `world`).
    #[arg(long)]
    world: Option<String>,
    /// Episode of the world's committed evaluation set.
    #[arg(long)]
    episode: Option<usize>,
    #[arg(long, value_enum)]
    pacing: Option<slamnav_sim::hil::serve::ServePacing>,
    /// zenoh endpoints to listen on (replace the config's), e.g. tcp/127.0.0.1:7448.
    #[arg(long, num_args = 1..)]
    listen: Option<Vec<String>>,
    #[arg(long)]
    max_duration: Option<f64>,
    #[arg(long)]
    drop_rate: Option<f64>,
    #[arg(long)]
    delay: Option<f64>,
    #[arg(long)]
    jitter: Option<f64>,
    /// Camera stall: start (sim seconds) and length with --stall-for.
    #[arg(long)]
    stall_at: Option<f64>,
    #[arg(long)]
    stall_for: Option<f64>,
    /// Frozen camera: from this time (sim seconds) for --freeze-for seconds the camera re-sends
    /// its last image under new stamps, as a driver stuck on one frame.
    #[arg(long)]
    freeze_at: Option<f64>,
    #[arg(long)]
    freeze_for: Option<f64>,
    /// What the frozen camera sends: its last image (repeat), its last three in turn (cycle),
    /// or its last with one pixel changing (one-pixel).
    #[arg(long, value_enum)]
    freeze_kind: Option<slamnav_sim::hil::faults::FreezeKind>,
    /// Send this many malformed messages in place of frames, from --malformed-at.
    #[arg(long)]
    malformed: Option<u32>,
    #[arg(long)]
    malformed_at: Option<f64>,
    #[arg(long, value_enum)]
    malformed_kind: Option<slamnav_sim::hil::faults::MalformedKind>,
    /// Take the camera publisher down at this time for --restart-down seconds.
    #[arg(long)]
    restart_at: Option<f64>,
    #[arg(long)]
    restart_down: Option<f64>,
    /// The base stops itself after this long without a command, seconds.
    #[arg(long)]
    drive_timeout: Option<f64>,
    /// Write the episode report as JSON.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Print the report as one JSON line on stdout.
    #[arg(long)]
    json: bool,
    /// Print the episode's start (world) and goal (start frame, for the runtime's [goal]) as
    /// JSON and exit.
    #[arg(long)]
    print_goal: bool,
}

impl Args {
    fn resolve(&self) -> Result<slamnav_sim::hil::serve::ServeConfig> {
        let mut c = slamnav_sim::hil::serve::ServeConfig::load(&self.config)?;
        let f = &mut c.faults;
        macro_rules! set {
            ($dst:expr, $src:expr) => {
                if let Some(v) = $src.clone() {
                    $dst = v;
                }
            };
        }
        set!(f.drop_rate, self.drop_rate);
        set!(f.delay_s, self.delay);
        set!(f.jitter_s, self.jitter);
        set!(f.stall_s, self.stall_for);
        set!(f.freeze_s, self.freeze_for);
        set!(f.freeze_kind, self.freeze_kind);
        set!(f.malformed_count, self.malformed);
        set!(f.malformed_kind, self.malformed_kind);
        set!(f.restart_down_s, self.restart_down);
        if self.stall_at.is_some() {
            f.stall_at_s = self.stall_at;
        }
        if self.freeze_at.is_some() {
            f.freeze_at_s = self.freeze_at;
        }
        if self.malformed_at.is_some() {
            f.malformed_at_s = self.malformed_at;
        }
        if self.restart_at.is_some() {
            f.restart_at_s = self.restart_at;
        }
        set!(c.world, self.world);
        set!(c.episode, self.episode);
        set!(c.pacing, self.pacing);
        set!(c.zenoh.listen, self.listen);
        set!(c.max_duration_s, self.max_duration);
        set!(c.robot.drive_timeout_s, self.drive_timeout);
        c.validate(&format!("{} (with flags)", self.config.display()))?;
        Ok(c)
    }
}

pub fn run(args: Args) -> Result<()> {
    let cfg = args.resolve()?;
    if args.print_goal {
        let world = load_world(&cfg.world)?;
        let (start, goal) = slamnav_sim::hil::serve::episode_of(&world, cfg.set.as_deref(), cfg.episode)?;
        print_json(&serde_json::json!({ "start": start, "goal_x_m": goal[0], "goal_y_m": goal[1] }))?;
        return Ok(());
    }
    let shutdown = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, std::sync::Arc::clone(&shutdown))
            .context("installing the signal handler")?;
    }
    let report = slamnav_sim::hil::serve::serve(&cfg, &shutdown)?;
    eprintln!(
        "serve: {:?} after {:.1} s sim ({:.1} s wall): {} frames out, {} commands in, true goal distance {:.2} m, loc error {}, frame→command {}",
        report.outcome,
        report.sim_time_s,
        report.wall_s,
        report.frames_published,
        report.commands_received,
        report.final_goal_distance_true_m,
        report.final_loc_error_m.map_or("-".into(), |e| format!("{e:.3} m")),
        report.frame_to_command.map_or("-".into(), |l| format!("{:.2} ms median, {:.2} ms p99", l.median_ms, l.p99_ms)),
    );
    if let Some(path) = &args.report {
        std::fs::write(path, serde_json::to_string_pretty(&report)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if args.json {
        print_json(&report)?;
    }
    Ok(())
}

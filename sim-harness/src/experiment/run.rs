//! A training run as a folder on disk: its config, counters, logs and snapshots.
//!
//! Run folder:
//!
//! ```text
//! config.toml              the resolved method + training config (what --resume reads)
//! run.lock                 held by the session that trains the folder
//! progress.json            steps, episodes, updates, wall time (summed over sessions), at the last checkpoint
//! checkpoint/              the latest state: networks.safetensors, optimizer states, learner.json, replay.bin
//! checkpoints/step-N/      networks.safetensors at every checkpoint interval and at the end
//! eval.csv                 one row per evaluation on the fixed evaluation set
//! train.csv                losses and recent success per logging interval
//! episodes.csv             one row per training episode: when it was drawn (the run's clock),
//!                          the curriculum's band then, its goal distance, return and outcome
//! learning-curve.png       eval success rate (and collision / lost) against steps
//! ```
//!

use crate::SimError;
use crate::eval::Summary;
use crate::experiment::run_folder::{self, RunLock};
use crate::mdp::env::Outcome;
use crate::mdp::vec_env::EpisodeStart;
use crate::method::MethodConfig;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Counters saved with every checkpoint.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Progress {
    pub method: String,
    pub steps: u64,
    pub episodes: u64,
    pub updates: u64,
    pub wall_s: f64,
    pub sessions: u32,
    pub rng_state: u64,
    pub finished: bool,
    pub last_eval: Option<Summary>,
    /// Decisions stored again with a goal reached later (hindsight relabelling), and how many of
    /// them arrive.
    #[serde(default)]
    pub relabelled: u64,
    #[serde(default)]
    pub relabelled_arrivals: u64,
}

/// One evaluation row of eval.csv.
#[derive(Debug, Clone, Serialize)]
pub struct EvalRow {
    pub step: u64,
    pub wall_s: f64,
    #[serde(flatten)]
    pub summary: Summary,
}

pub(crate) fn io_err(path: &Path) -> impl Fn(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io { path: path.display().to_string(), source }
}

pub struct Run {
    pub dir: PathBuf,
    pub method: MethodConfig,
    pub config_text: String,
}

/// Snapshots of a run's networks, one per checkpoint: `checkpoints/step-N/`.
const SNAPSHOTS_DIR: &str = "checkpoints";
const SNAPSHOT_PREFIX: &str = "step-";

/// The environment steps a snapshot folder's name records (`step-000050007` → 50 007).
pub fn snapshot_steps(folder_name: &str) -> Option<u64> {
    folder_name.strip_prefix(SNAPSHOT_PREFIX).and_then(|n| n.parse().ok())
}

impl Run {
    /// A new run folder (refuses to overwrite one that has a checkpoint).
    pub fn create(dir: &Path, method: MethodConfig) -> Result<Self, SimError> {
        if dir.join("checkpoint").exists() {
            return Err(SimError::Invalid(format!(
                "{} already holds a run: continue it with --resume {}",
                dir.display(),
                dir.display()
            )));
        }
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        // A trainer still in its warm-up has no checkpoint yet, but holds the lock.
        let _lock = run_folder::lock(dir)?;
        let config_text =
            toml::to_string_pretty(&method).map_err(|e| SimError::Invalid(format!("serialising the config: {e}")))?;
        let path = dir.join("config.toml");
        run_folder::write_atomically(&path, &config_text)?;
        Ok(Self { dir: dir.to_path_buf(), method, config_text })
    }

    /// Takes the folder's lock for a training session (see [`run_folder::lock`]).
    pub fn lock(&self) -> Result<RunLock, SimError> {
        run_folder::lock(&self.dir)
    }

    /// Changes the run's budget and records it in `config.toml`, so that a later `--resume`
    /// trains to it too. Needs the folder's lock: a running trainer reads the file it rewrites.
    pub fn set_total_steps(&mut self, total_steps: u64, _lock: &RunLock) -> Result<(), SimError> {
        self.method.training.total_steps = total_steps;
        self.config_text = toml::to_string_pretty(&self.method)
            .map_err(|e| SimError::Invalid(format!("serialising the config: {e}")))?;
        run_folder::write_atomically(&self.dir.join("config.toml"), &self.config_text)
    }

    /// An existing run folder.
    pub fn open(dir: &Path) -> Result<Self, SimError> {
        let path = dir.join("config.toml");
        let method = MethodConfig::load(&path)?;
        let config_text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
        Ok(Self { dir: dir.to_path_buf(), method, config_text })
    }

    /// The counters of the latest checkpoint (None before the first).
    pub fn progress(&self) -> Result<Option<Progress>, SimError> {
        let path = self.dir.join("checkpoint").join("progress.json");
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
        serde_json::from_str(&text).map(Some).map_err(|e| SimError::Invalid(format!("{}: {e}", path.display())))
    }

    /// The folder of the snapshot taken at `steps`.
    pub fn snapshot_dir(&self, steps: u64) -> PathBuf {
        self.dir.join(SNAPSHOTS_DIR).join(format!("{SNAPSHOT_PREFIX}{steps:09}"))
    }

    /// The steps of every snapshot the run holds, ascending (none before the first checkpoint).
    pub fn snapshots(&self) -> Result<Vec<u64>, SimError> {
        let folder = self.dir.join(SNAPSHOTS_DIR);
        if !folder.exists() {
            return Ok(Vec::new());
        }
        let entries = std::fs::read_dir(&folder).map_err(io_err(&folder))?;
        let mut steps: Vec<u64> =
            entries.filter_map(Result::ok).filter_map(|e| e.file_name().to_str().and_then(snapshot_steps)).collect();
        steps.sort_unstable();
        Ok(steps)
    }
}

pub(crate) fn append_csv<T: Serialize>(path: &Path, header: &[&str], row: &T) -> Result<(), SimError> {
    let new = !path.exists();
    let mut f = std::fs::OpenOptions::new().create(true).append(true).open(path).map_err(io_err(path))?;
    if new {
        writeln!(f, "{}", header.join(",")).map_err(io_err(path))?;
    }
    let v = serde_json::to_value(row).map_err(|e| SimError::Invalid(e.to_string()))?;
    let cells: Vec<String> = header
        .iter()
        .map(|h| match v.get(*h) {
            Some(serde_json::Value::Null) | None => String::new(),
            // Names (outcomes) are kebab-case words: no quoting needed.
            Some(serde_json::Value::String(text)) => text.clone(),
            Some(x) => x.to_string(),
        })
        .collect();
    writeln!(f, "{}", cells.join(",")).map_err(io_err(path))
}

/// One training episode, as `episodes.csv` records it.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct EpisodeRow {
    pub(crate) episode: u64,
    pub(crate) env: usize,
    #[serde(flatten)]
    pub(crate) start: EpisodeStart,
    pub(crate) periods: u32,
    pub(crate) decisions: u32,
    #[serde(rename = "return")]
    pub(crate) episode_return: f64,
    /// Decisions that paid the pose penalty.
    pub(crate) pose_penalties: u32,
    pub(crate) outcome: Option<Outcome>,
}

pub(crate) const EPISODES_CSV_HEADER: &[&str] = &[
    "episode",
    "env",
    "seed",
    "clock",
    "max_goal_m",
    "goal_m",
    "periods",
    "decisions",
    "return",
    "pose_penalties",
    "outcome",
];

impl EpisodeRow {
    pub(crate) fn new(env: usize, start: EpisodeStart) -> Self {
        Self { episode: 0, env, start, periods: 0, decisions: 0, episode_return: 0.0, pose_penalties: 0, outcome: None }
    }
}

pub const EVAL_CSV_HEADER: &[&str] = &[
    "step",
    "wall_s",
    "episodes",
    "success_rate",
    "collision_rate",
    "slam_lost_rate",
    "pose_diverged_rate",
    "timeout_rate",
    "mean_final_loc_error_m",
    "mean_success_loc_error_m",
    "mean_path_length_m",
    "mean_time_s",
];

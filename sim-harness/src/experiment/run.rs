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
//! What keeps a run folder whole when its trainer is killed at any point or started twice: one
//! trainer per folder (an OS file lock), a checkpoint swap that can be completed or rolled back
//! from any intermediate state, and logs trimmed back to the checkpoint a session resumes from.
//!
//! The checkpoint swap in [`crate::experiment::train`] writes `checkpoint.tmp/` (its `progress.json`
//! last), renames `checkpoint/` to `checkpoint.old/`, renames `checkpoint.tmp/` to
//! `checkpoint/` and removes `checkpoint.old/`; the step's snapshot (`checkpoints/step-N/`) is
//! written from `checkpoint.tmp/` before the first rename. A kill between any two of these leaves
//! one of the states [`recover_checkpoint`] repairs, and a checkpoint found without its step's
//! snapshot gets it back.

use crate::SimError;
use crate::eval::Summary;
use crate::learn::checkpoint::NETWORKS_FILE;
pub use crate::learn::checkpoint::write_atomically;
use crate::mdp::env::Outcome;
use crate::mdp::vec_env::EpisodeStart;
use crate::method::MethodConfig;
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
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
            return Err(SimError::RunExists { dir: dir.display().to_string() });
        }
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        // A trainer still in its warm-up has no checkpoint yet, but holds the lock.
        let _lock = lock(dir)?;
        let config_text =
            toml::to_string_pretty(&method).map_err(|e| SimError::Invalid(format!("serialising the config: {e}")))?;
        let path = dir.join("config.toml");
        write_atomically(&path, &config_text)?;
        Ok(Self { dir: dir.to_path_buf(), method, config_text })
    }

    /// Takes the folder's lock for a training session (see [`lock`]).
    pub fn lock(&self) -> Result<RunLock, SimError> {
        lock(&self.dir)
    }

    /// Changes the run's budget and records it in `config.toml`, so that a later `--resume`
    /// trains to it too. Needs the folder's lock: a running trainer reads the file it rewrites.
    pub fn set_total_steps(&mut self, total_steps: u64, _lock: &RunLock) -> Result<(), SimError> {
        self.method.training.total_steps = total_steps;
        self.config_text = toml::to_string_pretty(&self.method)
            .map_err(|e| SimError::Invalid(format!("serialising the config: {e}")))?;
        write_atomically(&self.dir.join("config.toml"), &self.config_text)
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
        snapshot_path(&self.dir, steps)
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
        // A folder a kill left without its networks is no snapshot.
        steps.retain(|&s| snapshot_path(&self.dir, s).join(NETWORKS_FILE).exists());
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

// ---------------------------------------------------------------- keeping the folder whole

/// The lock file a training session holds in its run folder; it names the holder's process id.
pub const LOCK_FILE: &str = "run.lock";
/// The checkpoint folder a session resumes from, and the two names the swap passes through.
pub const CHECKPOINT_DIR: &str = "checkpoint";
pub const CHECKPOINT_TMP_DIR: &str = "checkpoint.tmp";
pub const CHECKPOINT_OLD_DIR: &str = "checkpoint.old";
/// Written last into a checkpoint folder: a folder whose `progress.json` parses is complete.
pub const PROGRESS_FILE: &str = "progress.json";

/// Held while a session trains; the OS releases it when the process ends, however it ends.
#[derive(Debug)]
pub struct RunLock {
    _file: File,
}

/// Takes the run folder's lock, or says which process holds it.
pub fn lock(dir: &Path) -> Result<RunLock, SimError> {
    let path = dir.join(LOCK_FILE);
    let mut file =
        OpenOptions::new().create(true).truncate(false).read(true).write(true).open(&path).map_err(io_err(&path))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let mut holder = String::new();
            // Best effort, for the message only: the lock already answered.
            let _ = file.read_to_string(&mut holder);
            let holder = holder.trim();
            let who = if holder.is_empty() { "another process".to_string() } else { format!("process {holder}") };
            return Err(SimError::RunLocked { dir: dir.display().to_string(), holder: who });
        }
        Err(TryLockError::Error(e)) => return Err(io_err(&path)(e)),
    }
    file.set_len(0).map_err(io_err(&path))?;
    file.rewind().map_err(io_err(&path))?;
    write!(file, "{}", std::process::id()).map_err(io_err(&path))?;
    Ok(RunLock { _file: file })
}

/// A checkpoint folder's `progress.json`, if it is there and parses.
fn checkpoint_progress(checkpoint: &Path) -> Option<serde_json::Value> {
    std::fs::read_to_string(checkpoint.join(PROGRESS_FILE)).ok().and_then(|t| serde_json::from_str(&t).ok())
}

fn is_complete(checkpoint: &Path) -> bool {
    checkpoint_progress(checkpoint).is_some()
}

/// What [`recover_checkpoint`] found and did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Recovery {
    /// Nothing to repair.
    Clean,
    /// A swap was interrupted after its new checkpoint was complete: the new one was installed.
    CompletedSwap,
    /// A swap was interrupted before its new checkpoint was complete: the previous one was kept.
    RolledBack,
}

/// Repairs an interrupted checkpoint swap, so that `checkpoint/` holds the newest complete
/// checkpoint and no intermediate folder is left, and gives that checkpoint back its step's
/// snapshot if it has none. Never deletes the only complete checkpoint.
pub fn recover_checkpoint(dir: &Path) -> Result<Recovery, SimError> {
    let recovery = recover_swap(dir)?;
    restore_snapshot(dir)?;
    Ok(recovery)
}

/// The folder of the run's snapshot taken at `steps`.
fn snapshot_path(dir: &Path, steps: u64) -> PathBuf {
    dir.join(SNAPSHOTS_DIR).join(format!("{SNAPSHOT_PREFIX}{steps:09}"))
}

/// Writes the networks of the checkpoint in `from` as the snapshot of its step: to a
/// temporary name first, so that a snapshot folder holding the file holds all of it.
pub(crate) fn write_snapshot(dir: &Path, from: &Path, steps: u64) -> Result<(), SimError> {
    let snap = snapshot_path(dir, steps);
    std::fs::create_dir_all(&snap).map_err(io_err(&snap))?;
    let target = snap.join(NETWORKS_FILE);
    let partial = snap.join(format!("{NETWORKS_FILE}.tmp"));
    std::fs::copy(from.join(NETWORKS_FILE), &partial).map_err(io_err(&partial))?;
    std::fs::rename(&partial, &target).map_err(io_err(&target))
}

/// A checkpoint whose step has no snapshot (a session killed between writing one and the other
/// under an older order of the two) gets it back from the checkpoint's own networks, so that
/// choosing a snapshot on validation finds every evaluated step.
fn restore_snapshot(dir: &Path) -> Result<(), SimError> {
    let ckpt = dir.join(CHECKPOINT_DIR);
    let Some(steps) = checkpoint_progress(&ckpt).and_then(|v| v.get("steps").and_then(serde_json::Value::as_u64))
    else {
        return Ok(());
    };
    if snapshot_path(dir, steps).join(NETWORKS_FILE).exists() || !ckpt.join(NETWORKS_FILE).exists() {
        return Ok(());
    }
    write_snapshot(dir, &ckpt, steps)
}

/// The swap half of [`recover_checkpoint`].
fn recover_swap(dir: &Path) -> Result<Recovery, SimError> {
    let (ckpt, tmp, old) = (dir.join(CHECKPOINT_DIR), dir.join(CHECKPOINT_TMP_DIR), dir.join(CHECKPOINT_OLD_DIR));
    let remove = |p: &PathBuf| -> Result<(), SimError> {
        if p.exists() { std::fs::remove_dir_all(p).map_err(io_err(p)) } else { Ok(()) }
    };
    let mut recovery = Recovery::Clean;
    if !ckpt.exists() {
        if tmp.exists() && is_complete(&tmp) {
            std::fs::rename(&tmp, &ckpt).map_err(io_err(&tmp))?;
            recovery = Recovery::CompletedSwap;
        } else if old.exists() && is_complete(&old) {
            std::fs::rename(&old, &ckpt).map_err(io_err(&old))?;
            recovery = Recovery::RolledBack;
        }
    } else if tmp.exists() {
        recovery = Recovery::RolledBack;
    }
    // `checkpoint/` is now the newest complete state (or absent): what is left is stale.
    if ckpt.exists() || !is_complete(&tmp) {
        remove(&tmp)?;
    }
    if ckpt.exists() {
        remove(&old)?;
    }
    Ok(recovery)
}

/// Keeps the header and the rows whose first column `keep` accepts (rows a killed session
/// wrote after the checkpoint it is resumed from would otherwise appear twice). A missing file
/// is left missing; the file is replaced atomically.
pub fn trim_csv(path: &Path, keep: impl Fn(&str) -> bool) -> Result<(), SimError> {
    let Ok(text) = std::fs::read_to_string(path) else { return Ok(()) };
    let mut lines = text.lines();
    let Some(header) = lines.next() else { return Ok(()) };
    let mut out = String::with_capacity(text.len());
    out.push_str(header);
    out.push('\n');
    for line in lines {
        if keep(line.split(',').next().unwrap_or("")) {
            out.push_str(line);
            out.push('\n');
        }
    }
    if out.len() == text.len() {
        return Ok(());
    }
    write_atomically(path, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checkpoint(dir: &Path, name: &str, steps: u64) {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("networks.safetensors"), format!("weights at {steps}")).unwrap();
        std::fs::write(d.join(PROGRESS_FILE), format!("{{\"steps\": {steps}}}")).unwrap();
    }

    fn partial(dir: &Path, name: &str) {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("networks.safetensors"), "half written").unwrap();
    }

    fn steps_of(dir: &Path) -> Option<String> {
        std::fs::read_to_string(dir.join(CHECKPOINT_DIR).join(PROGRESS_FILE)).ok()
    }

    /// A state of the run folder, what recovery reports, and the steps of the checkpoint left.
    type Case = (&'static str, fn(&Path), Recovery, Option<u64>);

    /// Every state a kill can leave the swap of checkpoint 10 → 20 in, and what survives it.
    #[test]
    fn every_interrupted_swap_recovers_to_a_complete_checkpoint() {
        let cases: [Case; 6] = [
            (
                "while writing tmp",
                |d| {
                    checkpoint(d, CHECKPOINT_DIR, 10);
                    partial(d, CHECKPOINT_TMP_DIR);
                },
                Recovery::RolledBack,
                Some(10),
            ),
            (
                "tmp complete, before the first rename",
                |d| {
                    checkpoint(d, CHECKPOINT_DIR, 10);
                    checkpoint(d, CHECKPOINT_TMP_DIR, 20);
                },
                Recovery::RolledBack,
                Some(10),
            ),
            (
                "between the two renames",
                |d| {
                    checkpoint(d, CHECKPOINT_OLD_DIR, 10);
                    checkpoint(d, CHECKPOINT_TMP_DIR, 20);
                },
                Recovery::CompletedSwap,
                Some(20),
            ),
            (
                "after the second rename",
                |d| {
                    checkpoint(d, CHECKPOINT_OLD_DIR, 10);
                    checkpoint(d, CHECKPOINT_DIR, 20);
                },
                Recovery::Clean,
                Some(20),
            ),
            (
                "between the renames, tmp only partly written",
                |d| {
                    checkpoint(d, CHECKPOINT_OLD_DIR, 10);
                    partial(d, CHECKPOINT_TMP_DIR);
                },
                Recovery::RolledBack,
                Some(10),
            ),
            ("first checkpoint, while writing tmp", |d| partial(d, CHECKPOINT_TMP_DIR), Recovery::Clean, None),
        ];
        for (what, setup, recovery, steps) in cases {
            let dir = tempfile::tempdir().unwrap();
            setup(dir.path());
            assert_eq!(recover_checkpoint(dir.path()).unwrap(), recovery, "{what}");
            assert_eq!(steps_of(dir.path()), steps.map(|s| format!("{{\"steps\": {s}}}")), "{what}");
            assert!(!dir.path().join(CHECKPOINT_TMP_DIR).exists(), "{what}: tmp left behind");
            assert!(!dir.path().join(CHECKPOINT_OLD_DIR).exists(), "{what}: old left behind");
            if let Some(s) = steps {
                let snap = snapshot_path(dir.path(), s).join(NETWORKS_FILE);
                assert_eq!(
                    std::fs::read_to_string(&snap).ok(),
                    Some(format!("weights at {s}")),
                    "{what}: the surviving checkpoint's snapshot"
                );
            }
            assert_eq!(
                recover_checkpoint(dir.path()).unwrap(),
                Recovery::Clean,
                "{what}: a second pass has nothing to do"
            );
        }
    }

    #[test]
    fn a_second_lock_on_a_folder_is_refused_and_names_the_holder() {
        let dir = tempfile::tempdir().unwrap();
        let held = lock(dir.path()).unwrap();
        let e = lock(dir.path()).unwrap_err().to_string();
        assert!(e.contains("is being trained by process") && e.contains(&std::process::id().to_string()), "{e}");
        drop(held);
        lock(dir.path()).expect("released when the holder drops it");
    }

    #[test]
    fn trimming_keeps_the_header_and_the_accepted_rows() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("train.csv");
        std::fs::write(&path, "step,loss\n100,1.0\n200,0.5\n300,0.2\n").unwrap();
        trim_csv(&path, |step| step.parse::<u64>().is_ok_and(|s| s <= 200)).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "step,loss\n100,1.0\n200,0.5\n");
        trim_csv(&dir.path().join("absent.csv"), |_| false).unwrap();
        assert!(!dir.path().join("absent.csv").exists());
    }
}

//! slamnav's simulation harness: worlds and camera (from `slamnav-world`), scripted drives and
//! dataset recording, and — built on the runtime's SLAM and encoder — the paper's MDP, training,
//! evaluation and the hardware-in-the-loop server.

pub mod baseline;
pub mod commands;
pub mod episodes;
pub mod eval;
pub mod experiment;
pub mod hazard;
pub mod hil;
pub mod learn;
pub mod mapview;
pub mod mdp;
pub mod method;
pub mod tour;

/// Errors of the simulation harness library.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    World(#[from] slamnav_world::WorldError),
    #[error(transparent)]
    Runtime(#[from] slamnav_runtime::Error),
    #[error(transparent)]
    Policy(#[from] slamnav_runtime::policy::PolicyError),
    #[error("{0}")]
    Invalid(String),
    /// Another process trains this run folder (it holds `run.lock`): wait for it or stop it.
    #[error("{dir} is being trained by {holder}: one trainer per run folder (wait for it, or stop it first)")]
    RunLocked { dir: String, holder: String },
    /// A new run was asked for in a folder that already holds one: resume it instead.
    #[error("{dir} already holds a run: continue it with --resume {dir}")]
    RunExists { dir: String },
    /// An environment worker failed or stopped (its episode is lost; the others may go on).
    #[error("environment {index}: {reason}")]
    Environment { index: usize, reason: String },
    /// A `VecEnv` call out of order (a receive with no step in flight, an index out of range):
    /// a bug in the caller, not in the input.
    #[error("{0}")]
    Usage(String),
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

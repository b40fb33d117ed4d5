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
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

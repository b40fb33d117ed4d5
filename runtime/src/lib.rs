//! The slamnav runtime library: what runs on the robot.
//!
//! Everything here is shared with the simulation harness, so the SLAM (`slamnav-slam`) and state
//! encoding that a policy is trained on are the very code that runs on the TurtleBot.

pub mod config;
pub mod control;
pub mod dataset;
pub mod encode;
pub mod io;
pub mod messages;
pub mod pipeline;
pub mod policy;

/// Errors of the runtime library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: PNG: {message}")]
    Png { path: String, message: String },
    #[error("{path}: {message}")]
    Dataset { path: String, message: String },
    #[error(transparent)]
    Policy(#[from] policy::PolicyError),
    #[error(transparent)]
    Config(#[from] config::ConfigError),
    #[error(transparent)]
    Device(#[from] io::IoError),
    #[error("SLAM: {0}")]
    Slam(#[from] slamnav_slam::SlamError),
}

impl Error {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        Self::Io { path: path.display().to_string(), source }
    }
}

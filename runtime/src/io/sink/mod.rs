//! Drive sinks: where commands go (the embedded simulator, zenoh, CAN, a log), called every
//! period with the command or a zero and its reason, and the heartbeat that telemetry sinks
//! publish.
//!
//! Each kind is one module owning its `[drive]` section (read by `config::DriveSinkConfig`,
//! where the kinds are listed), its checks and its opening: [`SinkKind`].

pub mod can;
pub mod log;
pub mod sim;
pub mod zenoh;

use super::{Edges, Invalid, IoError};

/// A kind of drive sink, as its config section describes it.
pub trait SinkKind {
    /// The section's own checks; keys relative to `[drive]`.
    fn validate(&self) -> Result<(), Invalid> {
        Ok(())
    }
    /// It publishes over zenoh (the config needs a `[zenoh]` section).
    fn uses_zenoh(&self) -> bool {
        false
    }
    /// The camera source is the robot and brings this drive (the embedded simulator).
    fn comes_with_the_camera(&self) -> bool {
        false
    }
    /// Why this binary cannot open it (a crate feature not built), known without opening it.
    fn not_built(&self) -> Option<IoError> {
        None
    }
    fn open(&self, edges: &mut Edges) -> Result<Box<dyn DriveSink>, IoError>;
}
use crate::messages::StopReason;
pub use crate::messages::{DriveCommand, Heartbeat};

/// Sends each period's heartbeat to a second sink as well (telemetry beside the drive).
pub struct Tee<'a> {
    pub drive: &'a mut dyn DriveSink,
    pub telemetry: &'a mut dyn DriveSink,
}

impl DriveSink for Tee<'_> {
    fn send(&mut self, command: DriveCommand, stop: Option<StopReason>) -> Result<(), IoError> {
        self.drive.send(command, stop)
    }

    fn heartbeat(&mut self, beat: &Heartbeat) -> Result<(), IoError> {
        self.drive.heartbeat(beat)?;
        self.telemetry.heartbeat(beat)
    }
}

/// Where commands go. Called every period, zero commands included (motor-side watchdogs stop
/// the wheels when commands stop).
pub trait DriveSink {
    fn send(&mut self, command: DriveCommand, stop: Option<StopReason>) -> Result<(), IoError>;
    /// Called after `send` every period with the runtime's state (sinks with a heartbeat
    /// message send it here).
    fn heartbeat(&mut self, _beat: &Heartbeat) -> Result<(), IoError> {
        Ok(())
    }
}

//! Drive sinks: where commands go (the embedded simulator, zenoh, CAN, a log), called every
//! period with the command or a zero and its reason, and the heartbeat that telemetry sinks
//! publish.

pub mod can;
pub mod log;
#[cfg(feature = "zenoh")]
pub mod zenoh;

use super::IoError;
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

//! Drive sinks that keep a record: one prints commands (dry runs on a machine without a robot),
//! one keeps them in memory beside another sink (tests, and comparing two runs command by
//! command).

use super::{DriveSink, IoError};
use crate::messages::DriveCommand;
use crate::messages::StopReason;
use std::io::Write;

pub struct LogSink<W: Write> {
    out: W,
    sent: u64,
}

impl<W: Write> LogSink<W> {
    pub fn new(out: W) -> Self {
        Self { out, sent: 0 }
    }

    pub fn into_inner(self) -> W {
        self.out
    }
}

impl<W: Write> DriveSink for LogSink<W> {
    fn send(&mut self, c: DriveCommand, stop: Option<StopReason>) -> Result<(), IoError> {
        self.sent += 1;
        let reason = stop.map_or("", |r| r.as_str());
        writeln!(self.out, "cmd {} v={:.4} m/s w={:.4} rad/s {reason}", self.sent, c.linear_mps, c.angular_radps)
            .map_err(|e| IoError::Unavailable { what: "log sink".into(), reason: e.to_string() })
    }
}

/// Passes every command on to `inner` and keeps it, with its stop reason, in `sent`.
pub struct Recording<D: DriveSink> {
    pub inner: D,
    pub sent: Vec<(DriveCommand, Option<StopReason>)>,
}

impl<D: DriveSink> Recording<D> {
    pub fn new(inner: D) -> Self {
        Self { inner, sent: Vec::new() }
    }
}

impl<D: DriveSink> DriveSink for Recording<D> {
    fn send(&mut self, c: DriveCommand, stop: Option<StopReason>) -> Result<(), IoError> {
        self.sent.push((c, stop));
        self.inner.send(c, stop)
    }
}

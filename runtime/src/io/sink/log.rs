//! Drive sinks that keep a record: one prints commands (dry runs on a machine without a robot),
//! one keeps them in memory beside another sink (tests, and comparing two runs command by
//! command).

use super::{DriveSink, IoError, SinkKind};
use crate::io::Edges;
use crate::messages::DriveCommand;
use crate::messages::StopReason;
use serde::{Deserialize, Serialize};
use std::io::Write;

/// `[drive]` with `sink = "log"`: every command printed on stdout (dry runs).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogSinkConfig {}

impl SinkKind for LogSinkConfig {
    fn open(&self, _edges: &mut Edges) -> Result<Box<dyn DriveSink>, IoError> {
        Ok(Box::new(LogSink::new(std::io::stdout())))
    }
}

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

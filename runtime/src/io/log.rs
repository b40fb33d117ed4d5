//! A drive sink that prints commands (dry runs on a machine without a robot).

use super::{DriveSink, IoError};
use crate::control::governor::{DriveCommand, StopReason};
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

//! Drive commands over CAN: the frames of `deploy/can/slamnav_drive.dbc`.
//!
//! The codec is pure (bytes in, bytes out) and tested here and, against the DBC itself, by
//! `scripts/check_can.py` (cantools). The SocketCAN I/O lives behind the `can` feature; on a
//! kernel without CAN sockets opening the interface fails with an error that names it.

use super::SinkKind;
use crate::io::{Edges, Invalid, IoError};
use crate::messages::DriveCommand;
use crate::messages::StopReason;
use serde::{Deserialize, Serialize};

/// The longest Linux network interface name, bytes (`IFNAMSIZ` − 1).
const MAX_INTERFACE_NAME_BYTES: usize = 15;

/// `[drive]` with `sink = "can"`: the frames of deploy/can/slamnav_drive.dbc via socketcan
/// (crate feature `can`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanSinkConfig {
    pub interface: String,
}

impl SinkKind for CanSinkConfig {
    fn validate(&self) -> Result<(), Invalid> {
        let name = &self.interface;
        if name.is_empty() || name.len() > MAX_INTERFACE_NAME_BYTES {
            return Err(Invalid::new("interface", format!("\"{name}\" is not a network interface name")));
        }
        Ok(())
    }

    fn not_built(&self) -> Option<IoError> {
        (!cfg!(feature = "can")).then(|| self.needs_the_feature())
    }

    #[cfg(feature = "can")]
    fn open(&self, _edges: &mut Edges) -> Result<Box<dyn super::DriveSink>, IoError> {
        Ok(Box::new(CanSink::open(&self.interface)?))
    }

    #[cfg(not(feature = "can"))]
    fn open(&self, _edges: &mut Edges) -> Result<Box<dyn super::DriveSink>, IoError> {
        Err(self.needs_the_feature())
    }
}

impl CanSinkConfig {
    fn needs_the_feature(&self) -> IoError {
        IoError::NotBuilt { what: format!("drive.sink = \"can\" (interface {})", self.interface), feature: "can" }
    }
}

/// SLAMNAV_DRIVE_CMD.
pub const DRIVE_COMMAND_ID: u16 = 0x101;
/// SLAMNAV_STATUS.
pub const STATUS_ID: u16 = 0x102;
/// LinearVelocity / AngularVelocity resolution: 0.001 m/s, 0.001 rad/s.
const VELOCITY_SCALE: f64 = 1000.0;
const COUNTER_MASK: u8 = 0x0F;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CanCodecError {
    #[error("frame 0x{id:03x}: checksum 0x{stored:02x}, expected 0x{computed:02x}")]
    Checksum { id: u16, stored: u8, computed: u8 },
    #[error("frame 0x{id:03x}: stop reason code {code} is not defined")]
    Reason { id: u16, code: u8 },
}

/// The DBC's StopReason values (0 = none).
pub fn reason_code(r: Option<StopReason>) -> u8 {
    match r {
        None => 0,
        Some(StopReason::NotInitialised) => 1,
        Some(StopReason::TrackingLost) => 2,
        Some(StopReason::FrameTimeout) => 3,
        Some(StopReason::Overrun) => 4,
        Some(StopReason::InvalidCommand) => 5,
        Some(StopReason::GoalReached) => 6,
        Some(StopReason::Shutdown) => 7,
        Some(StopReason::CameraFrozen) => 8,
        Some(StopReason::NoGoal) => 9,
        Some(StopReason::MotionMismatch) => 10,
    }
}

fn reason_of(code: u8, id: u16) -> Result<Option<StopReason>, CanCodecError> {
    Ok(match code {
        0 => None,
        1 => Some(StopReason::NotInitialised),
        2 => Some(StopReason::TrackingLost),
        3 => Some(StopReason::FrameTimeout),
        4 => Some(StopReason::Overrun),
        5 => Some(StopReason::InvalidCommand),
        6 => Some(StopReason::GoalReached),
        7 => Some(StopReason::Shutdown),
        8 => Some(StopReason::CameraFrozen),
        9 => Some(StopReason::NoGoal),
        10 => Some(StopReason::MotionMismatch),
        _ => return Err(CanCodecError::Reason { id, code }),
    })
}

/// 0xFF − (Σ bytes 0..7 + low byte of the id) mod 256.
pub fn checksum(id: u16, data: &[u8; 8]) -> u8 {
    let sum = data[..7].iter().fold(id as u8, |s, &b| s.wrapping_add(b));
    0xFF - sum
}

fn velocity_raw(v: f64) -> i16 {
    (v * VELOCITY_SCALE).round().clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

/// SLAMNAV_DRIVE_CMD for a governed command. `Enable` is 0 whenever the governor stops the
/// robot (and the velocities are then zero as well).
pub fn encode_drive(command: DriveCommand, stop: Option<StopReason>, counter: u8) -> [u8; 8] {
    let (v, w) =
        if stop.is_some() { (0, 0) } else { (velocity_raw(command.linear_mps), velocity_raw(command.angular_radps)) };
    let mut d = [0u8; 8];
    d[0..2].copy_from_slice(&v.to_le_bytes());
    d[2..4].copy_from_slice(&w.to_le_bytes());
    d[4] = u8::from(stop.is_none()) | (reason_code(stop) << 1);
    d[5] = counter & COUNTER_MASK;
    d[7] = checksum(DRIVE_COMMAND_ID, &d);
    d
}

/// A decoded SLAMNAV_DRIVE_CMD (what a base controller would do with it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecodedDrive {
    pub command: DriveCommand,
    pub enable: bool,
    pub stop: Option<StopReason>,
    pub counter: u8,
}

pub fn decode_drive(d: &[u8; 8]) -> Result<DecodedDrive, CanCodecError> {
    let computed = checksum(DRIVE_COMMAND_ID, d);
    if d[7] != computed {
        return Err(CanCodecError::Checksum { id: DRIVE_COMMAND_ID, stored: d[7], computed });
    }
    let v = i16::from_le_bytes([d[0], d[1]]);
    let w = i16::from_le_bytes([d[2], d[3]]);
    Ok(DecodedDrive {
        command: DriveCommand {
            linear_mps: f64::from(v) / VELOCITY_SCALE,
            angular_radps: f64::from(w) / VELOCITY_SCALE,
        },
        enable: d[4] & 1 == 1,
        stop: reason_of((d[4] >> 1) & 0x0F, DRIVE_COMMAND_ID)?,
        counter: d[5] & COUNTER_MASK,
    })
}

/// Tracking state codes of SLAMNAV_STATUS.
pub fn tracking_code(state: slamnav_slam::TrackingState) -> u8 {
    match state {
        slamnav_slam::TrackingState::NotInitialised => 0,
        slamnav_slam::TrackingState::Ok => 1,
        slamnav_slam::TrackingState::Lost => 2,
    }
}

/// SLAMNAV_STATUS: the runtime's heartbeat.
pub fn encode_status(
    tracking: u8,
    tracked_points: u16,
    stop: Option<StopReason>,
    deadline_misses: u16,
    counter: u8,
) -> [u8; 8] {
    let points = tracked_points.min(0x0FFF);
    let bits: u32 = u32::from(tracking & 0x3) | (u32::from(points) << 2) | (u32::from(reason_code(stop)) << 14);
    let mut d = [0u8; 8];
    d[0..3].copy_from_slice(&bits.to_le_bytes()[..3]);
    d[3..5].copy_from_slice(&deadline_misses.to_le_bytes());
    d[5] = counter & COUNTER_MASK;
    d[7] = checksum(STATUS_ID, &d);
    d
}

/// The drive sink over SocketCAN: one command frame (and a status frame) per period, with a
/// rolling counter.
#[cfg(feature = "can")]
pub struct CanSink {
    socket: socketcan::CanSocket,
    interface: String,
    counter: u8,
}

#[cfg(feature = "can")]
impl CanSink {
    pub fn open(interface: &str) -> Result<Self, super::IoError> {
        use socketcan::Socket;
        let socket = socketcan::CanSocket::open(interface).map_err(|e| super::IoError::Unavailable {
            what: format!("CAN interface {interface}"),
            reason: format!(
                "{e} (does it exist? `ip link show {interface}`; for a virtual bus: `ip link add dev {interface} type vcan && ip link set up {interface}`)"
            ),
        })?;
        Ok(Self { socket, interface: interface.into(), counter: 0 })
    }

    fn write(&self, id: u16, data: &[u8; 8]) -> Result<(), super::IoError> {
        use socketcan::{EmbeddedFrame, Socket, StandardId};
        let fail =
            |reason: String| super::IoError::Unavailable { what: format!("CAN interface {}", self.interface), reason };
        let sid = StandardId::new(id).ok_or_else(|| fail(format!("0x{id:x} is not a standard id")))?;
        let frame = socketcan::CanFrame::new(sid, data).ok_or_else(|| fail("frame too long".into()))?;
        self.socket.write_frame(&frame).map_err(|e| fail(e.to_string()))
    }
}

#[cfg(feature = "can")]
impl super::DriveSink for CanSink {
    fn send(&mut self, command: DriveCommand, stop: Option<StopReason>) -> Result<(), super::IoError> {
        let frame = encode_drive(command, stop, self.counter);
        self.counter = (self.counter + 1) & COUNTER_MASK;
        self.write(DRIVE_COMMAND_ID, &frame)
    }

    fn heartbeat(&mut self, beat: &super::Heartbeat) -> Result<(), super::IoError> {
        let frame = encode_status(
            tracking_code(beat.tracking),
            beat.tracked_points.min(usize::from(u16::MAX)) as u16,
            beat.stop,
            beat.deadline_misses.min(u64::from(u16::MAX)) as u16,
            self.counter,
        );
        self.write(STATUS_ID, &frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drive_frames_round_trip_and_stops_disable() {
        let cmd = DriveCommand { linear_mps: 0.055, angular_radps: -0.0734 };
        let f = encode_drive(cmd, None, 18);
        let d = decode_drive(&f).unwrap();
        assert!(d.enable && d.stop.is_none());
        assert_eq!(d.counter, 2, "counter wraps at 16");
        assert_eq!(d.command, DriveCommand { linear_mps: 0.055, angular_radps: -0.073 });
        assert_eq!(f[0..2], 55i16.to_le_bytes());

        let s = decode_drive(&encode_drive(cmd, Some(StopReason::TrackingLost), 3)).unwrap();
        assert!(!s.enable);
        assert_eq!(s.stop, Some(StopReason::TrackingLost));
        assert_eq!(s.command, DriveCommand::ZERO, "a stop frame carries zero velocities");
        for r in [
            StopReason::NotInitialised,
            StopReason::FrameTimeout,
            StopReason::Overrun,
            StopReason::InvalidCommand,
            StopReason::GoalReached,
            StopReason::Shutdown,
            StopReason::CameraFrozen,
            StopReason::NoGoal,
            StopReason::MotionMismatch,
        ] {
            assert_eq!(decode_drive(&encode_drive(cmd, Some(r), 0)).unwrap().stop, Some(r));
        }
    }

    #[test]
    fn corrupted_frames_are_refused() {
        let mut f = encode_drive(DriveCommand { linear_mps: 0.05, angular_radps: 0.0 }, None, 1);
        f[0] ^= 0x01;
        assert!(matches!(decode_drive(&f), Err(CanCodecError::Checksum { .. })));
        let mut g = [0u8; 8];
        g[4] = 15 << 1;
        g[7] = checksum(DRIVE_COMMAND_ID, &g);
        assert!(matches!(decode_drive(&g), Err(CanCodecError::Reason { code: 15, .. })));
    }

    #[test]
    fn status_packs_its_fields() {
        let f = encode_status(1, 5000, Some(StopReason::Overrun), 300, 7);
        let bits = u32::from_le_bytes([f[0], f[1], f[2], 0]);
        assert_eq!(bits & 3, 1);
        assert_eq!((bits >> 2) & 0xFFF, 4095, "saturates");
        assert_eq!((bits >> 14) & 0xF, 4);
        assert_eq!(u16::from_le_bytes([f[3], f[4]]), 300);
        assert_eq!(f[7], checksum(STATUS_ID, &f));
    }
}

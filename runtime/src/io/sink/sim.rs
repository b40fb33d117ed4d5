//! `drive.sink = "sim"`: the embedded simulator's robot, which its camera source brings
//! (`camera.source = "sim"`).

use super::{DriveSink, SinkKind};
use crate::io::{Edges, IoError};
use serde::{Deserialize, Serialize};

/// `[drive]` with `sink = "sim"`: no keys.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimDriveConfig {}

impl SinkKind for SimDriveConfig {
    fn comes_with_the_camera(&self) -> bool {
        true
    }

    fn open(&self, _edges: &mut Edges) -> Result<Box<dyn DriveSink>, IoError> {
        Err(IoError::Unavailable {
            what: "drive.sink = \"sim\"".into(),
            reason: "the embedded simulator's robot comes with camera.source = \"sim\"".into(),
        })
    }
}

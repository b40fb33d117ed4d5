//! A TUM RGB-D dataset folder as a camera: one frame per call, in order (bench and debugging;
//! the loop's pacing decides the rate).

use super::{CameraSource, Frame, IoError};
use crate::dataset::tum::TumSequence;
use slamnav_slam::PinholeCamera;
use std::path::Path;

pub struct TumSource {
    seq: TumSequence,
    camera: PinholeCamera,
    next: usize,
}

impl TumSource {
    /// Opens the folder; it must carry a camera.toml with its intrinsics.
    pub fn open(dir: &Path) -> Result<Self, crate::Error> {
        let seq = TumSequence::open(dir, None)?;
        let camera = seq.camera.as_ref().map(|c| c.pinhole()).ok_or_else(|| crate::Error::Dataset {
            path: dir.display().to_string(),
            message: "no camera.toml".into(),
        })?;
        Ok(Self { seq, camera, next: 0 })
    }

    pub fn camera(&self) -> PinholeCamera {
        self.camera
    }
}

impl CameraSource for TumSource {
    fn next_frame(&mut self, frame: &mut Frame) -> Result<bool, IoError> {
        let Some(f) = self.seq.frames.get(self.next) else {
            return Err(IoError::Ended { what: format!("dataset {}", self.seq.dir.display()) });
        };
        let (gray, depth) = self
            .seq
            .load(self.next, self.camera.width, self.camera.height)
            .map_err(|e| IoError::Unavailable { what: "dataset".into(), reason: e.to_string() })?;
        self.next += 1;
        frame.set_stamp_s(f.timestamp);
        frame.gray = gray;
        frame.depth_m = depth;
        Ok(true)
    }
}

//! `camera.source = "tum"`: a TUM RGB-D dataset folder as a camera, one frame per call, in
//! order (bench and debugging; the loop's pacing decides the rate).

use super::{CameraSource, Frame, IoError, Mount, OpenedCamera, SectionContext, SourceKind, check_mount};
use crate::dataset::tum::TumSequence;
use crate::io::{DriveSink, Edges, Invalid};
use serde::{Deserialize, Serialize};
use slamnav_slam::PinholeCamera;
use std::path::{Path, PathBuf};

/// `[camera]` with `source = "tum"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TumCameraConfig {
    /// The folder (relative to the config file's).
    pub dataset: PathBuf,
    pub mount: Mount,
}

impl SourceKind for TumCameraConfig {
    fn validate(&self, _ctx: &SectionContext) -> Result<(), Invalid> {
        check_mount(&self.mount)
    }

    fn resolve_paths(&mut self, base: &Path) {
        self.dataset = crate::io::session::resolve(base, &self.dataset);
    }

    fn simulated(&self) -> bool {
        true
    }

    fn model_before_opening(&self) -> Result<Option<PinholeCamera>, IoError> {
        Ok(Some(TumSource::open(&self.dataset).map_err(|e| unavailable(&self.dataset, e))?.camera()))
    }

    fn open(&self, _edges: &mut Edges, _drive: Option<&mut dyn DriveSink>) -> Result<OpenedCamera, IoError> {
        let source = TumSource::open(&self.dataset).map_err(|e| unavailable(&self.dataset, e))?;
        Ok(OpenedCamera {
            model: source.camera(),
            description: format!("TUM dataset {} ({} frames)", self.dataset.display(), source.seq.frames.len()),
            source: Box::new(source),
            robot_from_camera: self.mount.robot_from_camera(),
            drive: None,
            truth: None,
        })
    }
}

fn unavailable(dir: &Path, e: crate::Error) -> IoError {
    IoError::Unavailable { what: format!("camera.dataset {}", dir.display()), reason: e.to_string() }
}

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

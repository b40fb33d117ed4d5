//! The TUM RGB-D dataset layout (Sturm et al., 2012):
//!
//! ```text
//! DIR/rgb/<t>.png         8-bit colour
//! DIR/depth/<t>.png       16-bit depth, value = metres × depth factor (5000)
//! DIR/rgb.txt             "timestamp filename" lines, '#' comments
//! DIR/depth.txt
//! DIR/groundtruth.txt     "timestamp tx ty tz qx qy qz qw" (world_from_camera, optical frame)
//! ```
//!
//! Trajectories use the same line format, so the TUM benchmark's evaluation scripts and evo
//! read them directly.

use crate::Error;
use crate::dataset::png_io;
use nalgebra::Isometry3;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// TUM's depth PNG scale: a value of 5000 is one metre.
pub const TUM_DEPTH_FACTOR: f64 = 5000.0;

/// One trajectory line: `timestamp tx ty tz qx qy qz qw`.
pub fn format_pose(timestamp_s: f64, pose: &Isometry3<f64>) -> String {
    let t = pose.translation.vector;
    let q = pose.rotation.coords; // (i, j, k, w)
    format!("{timestamp_s:.6} {:.6} {:.6} {:.6} {:.7} {:.7} {:.7} {:.7}", t.x, t.y, t.z, q.x, q.y, q.z, q.w)
}

/// Writes a trajectory file in TUM format.
pub fn write_trajectory(path: &Path, poses: &[(f64, Isometry3<f64>)]) -> Result<(), Error> {
    let file = File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = BufWriter::new(file);
    let io = |e| Error::io(path, e);
    writeln!(w, "# timestamp tx ty tz qx qy qz qw").map_err(io)?;
    for (t, p) in poses {
        writeln!(w, "{}", format_pose(*t, p)).map_err(io)?;
    }
    w.flush().map_err(io)
}

/// Writes a TUM RGB-D sequence folder frame by frame.
pub struct TumWriter {
    dir: PathBuf,
    rgb_txt: BufWriter<File>,
    depth_txt: BufWriter<File>,
    groundtruth: BufWriter<File>,
    frames: usize,
}

impl TumWriter {
    /// Creates `dir` (and `rgb/`, `depth/`); existing files of the same names are replaced.
    pub fn create(dir: &Path, description: &str) -> Result<Self, Error> {
        for sub in ["rgb", "depth"] {
            std::fs::create_dir_all(dir.join(sub)).map_err(|e| Error::io(&dir.join(sub), e))?;
        }
        let open = |name: &str, header: &str| -> Result<BufWriter<File>, Error> {
            let p = dir.join(name);
            let mut w = BufWriter::new(File::create(&p).map_err(|e| Error::io(&p, e))?);
            write!(w, "{header}").map_err(|e| Error::io(&p, e))?;
            Ok(w)
        };
        let rgb_txt = open("rgb.txt", &format!("# color images\n# {description}\n# timestamp filename\n"))?;
        let depth_txt = open("depth.txt", &format!("# depth maps\n# {description}\n# timestamp filename\n"))?;
        let groundtruth = open(
            "groundtruth.txt",
            &format!("# ground truth trajectory\n# {description}\n# timestamp tx ty tz qx qy qz qw\n"),
        )?;
        Ok(Self { dir: dir.to_path_buf(), rgb_txt, depth_txt, groundtruth, frames: 0 })
    }

    /// Adds one frame: RGB8, depth in millimetres (0 = invalid) and the camera's true pose.
    pub fn push(
        &mut self,
        timestamp_s: f64,
        width: u32,
        height: u32,
        rgb: &[u8],
        depth_mm: &[u16],
        world_from_camera: &Isometry3<f64>,
    ) -> Result<(), Error> {
        let name = format!("{timestamp_s:.6}.png");
        png_io::write_rgb8(&self.dir.join("rgb").join(&name), width, height, rgb)?;
        let scale = TUM_DEPTH_FACTOR / 1000.0;
        let depth: Vec<u16> =
            depth_mm.iter().map(|&d| (d as f64 * scale).round().min(u16::MAX as f64) as u16).collect();
        png_io::write_gray16(&self.dir.join("depth").join(&name), width, height, &depth)?;
        let io = |p: &str| {
            let path = self.dir.join(p);
            move |e| Error::io(&path, e)
        };
        writeln!(self.rgb_txt, "{timestamp_s:.6} rgb/{name}").map_err(io("rgb.txt"))?;
        writeln!(self.depth_txt, "{timestamp_s:.6} depth/{name}").map_err(io("depth.txt"))?;
        writeln!(self.groundtruth, "{}", format_pose(timestamp_s, world_from_camera)).map_err(io("groundtruth.txt"))?;
        self.frames += 1;
        Ok(())
    }

    pub fn frames(&self) -> usize {
        self.frames
    }

    pub fn finish(mut self) -> Result<PathBuf, Error> {
        for (w, name) in [
            (&mut self.rgb_txt, "rgb.txt"),
            (&mut self.depth_txt, "depth.txt"),
            (&mut self.groundtruth, "groundtruth.txt"),
        ] {
            w.flush().map_err(|e| Error::io(&self.dir.join(name), e))?;
        }
        Ok(self.dir)
    }
}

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

/// One associated RGB-D pair of a sequence.
#[derive(Debug, Clone)]
pub struct TumFrame {
    pub timestamp: f64,
    pub rgb: PathBuf,
    pub depth: PathBuf,
}

/// Intrinsics file of a sequence (`camera.toml`, as written by `slamnav-sim record`).
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetCamera {
    #[serde(default)]
    pub world: Option<String>,
    #[serde(default)]
    pub rate_hz: Option<f64>,
    #[serde(default)]
    pub depth_factor: Option<f64>,
    pub intrinsics: DatasetIntrinsics,
    #[serde(default)]
    pub depth: Option<DatasetDepth>,
}

/// Projector–sensor baseline assumed when `camera.toml` gives none (Xtion / Kinect v1), metres.
pub const DEFAULT_BASELINE_M: f64 = 0.075;

impl DatasetCamera {
    /// Reads a `camera.toml`; errors name the file.
    pub fn load(path: &Path) -> Result<Self, Error> {
        let text = super::read_text(path)?;
        let camera: Self = toml::from_str(&text).map_err(|e| dataset_err(path, e.to_string()))?;
        camera.validate(path)?;
        Ok(camera)
    }

    /// A camera SLAM can use ([`slamnav_slam::PinholeCamera::intrinsics_problem`]) and depth
    /// settings that are numbers, refused naming the field.
    fn validate(&self, path: &Path) -> Result<(), Error> {
        let k = &self.intrinsics;
        let bad = |field: &str, reason: String| dataset_err(path, format!("intrinsics.{field}: {reason}"));
        if !(1..=png_io::MAX_SIDE_PX).contains(&k.width) || !(1..=png_io::MAX_SIDE_PX).contains(&k.height) {
            return Err(bad(
                "width",
                format!("{}x{}: each side must be 1–{} px", k.width, k.height, png_io::MAX_SIDE_PX),
            ));
        }
        if let Some((field, reason)) = self.pinhole().intrinsics_problem() {
            return Err(bad(field, reason));
        }
        if let Some(b) = self.depth.as_ref().and_then(|d| d.baseline_m)
            && !(b.is_finite() && b > 0.0)
        {
            return Err(dataset_err(path, format!("depth.baseline_m: must be a positive number of metres, got {b}")));
        }
        if let Some(f) = self.depth_factor
            && !(f.is_finite() && f > 0.0)
        {
            return Err(dataset_err(path, format!("depth_factor: must be a positive number, got {f}")));
        }
        Ok(())
    }

    /// The camera as SLAM uses it: intrinsics, distortion and the virtual stereo `bf`.
    pub fn pinhole(&self) -> slamnav_slam::PinholeCamera {
        let k = &self.intrinsics;
        let baseline = self.depth.as_ref().and_then(|d| d.baseline_m).unwrap_or(DEFAULT_BASELINE_M);
        slamnav_slam::PinholeCamera::rgbd(k.width, k.height, [k.fx, k.fy, k.cx, k.cy], k.distortion, baseline)
    }
}

#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetIntrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    #[serde(default)]
    pub distortion: Option<[f64; 5]>,
}

#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetDepth {
    pub min_m: Option<f64>,
    pub max_m: Option<f64>,
    pub baseline_m: Option<f64>,
    pub focal_px: Option<f64>,
    pub subpixel: Option<u32>,
    pub disparity_sigma_px: Option<f64>,
}

/// A TUM RGB-D sequence folder: associated frames and, where present, ground truth.
#[derive(Debug, Clone)]
pub struct TumSequence {
    pub dir: PathBuf,
    pub frames: Vec<TumFrame>,
    /// Ground-truth `world_from_camera` poses by timestamp, if `groundtruth.txt` exists.
    pub groundtruth: Option<Vec<(f64, Isometry3<f64>)>>,
    pub depth_factor: f64,
    pub camera: Option<DatasetCamera>,
    /// Colour frames with no depth image within [`MAX_ASSOCIATION_DT`]: skipped, and reported.
    pub unpaired: usize,
}

/// Largest |t_rgb − t_depth| for an association, seconds (the TUM tools' default).
pub const MAX_ASSOCIATION_DT: f64 = 0.02;
/// Largest share of colour frames that may lack a depth partner before the folder is refused:
/// the TUM sequences pair all but a handful, so more means the two lists are out of step (a
/// clock offset, a wrong depth.txt), and tracking on the rest would measure something else.
pub const MAX_UNPAIRED_SHARE: f64 = 0.1;

/// A list entry's file inside the dataset folder: relative, without `..` or a root, so that a
/// list cannot make the reader open files elsewhere.
fn inside(dir: &Path, list: &Path, entry: &str) -> Result<PathBuf, Error> {
    let rel = Path::new(entry);
    if rel.components().all(|c| matches!(c, std::path::Component::Normal(_) | std::path::Component::CurDir)) {
        Ok(dir.join(rel))
    } else {
        Err(dataset_err(list, format!("'{entry}' is not a path inside the dataset folder")))
    }
}

fn dataset_err(path: &Path, msg: impl Into<String>) -> Error {
    Error::Dataset { path: path.display().to_string(), message: msg.into() }
}

/// Reads a `timestamp value…` list, checking that timestamps are numbers and increase.
fn read_list(path: &Path, min_fields: usize) -> Result<Vec<(f64, Vec<String>)>, Error> {
    let text = super::read_text(path)?;
    let mut out: Vec<(f64, Vec<String>)> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<String> = line.split_whitespace().map(String::from).collect();
        if fields.len() < min_fields {
            return Err(dataset_err(path, format!("line {}: expected {min_fields} fields, got '{line}'", n + 1)));
        }
        let t: f64 =
            fields[0].parse().ok().filter(|t: &f64| t.is_finite()).ok_or_else(|| {
                dataset_err(path, format!("line {}: timestamp '{}' is not a number", n + 1, fields[0]))
            })?;
        if let Some((prev, _)) = out.last()
            && t <= *prev
        {
            return Err(dataset_err(
                path,
                format!("line {}: timestamp {t} does not increase (previous {prev})", n + 1),
            ));
        }
        out.push((t, fields[1..].to_vec()));
    }
    Ok(out)
}

/// Reads a TUM trajectory (`timestamp tx ty tz qx qy qz qw`).
pub fn read_trajectory(path: &Path) -> Result<Vec<(f64, Isometry3<f64>)>, Error> {
    let rows = read_list(path, 8)?;
    rows.into_iter()
        .enumerate()
        .map(|(k, (t, f))| {
            let v: Vec<f64> = f.iter().take(7).map(|x| x.parse::<f64>().unwrap_or(f64::NAN)).collect();
            if v.iter().any(|x| !x.is_finite()) {
                return Err(dataset_err(path, format!("pose {}: unreadable number in {:?}", k + 1, f)));
            }
            let q = nalgebra::Quaternion::new(v[6], v[3], v[4], v[5]);
            if (q.norm() - 1.0).abs() > 1e-3 {
                return Err(dataset_err(path, format!("pose {}: quaternion norm {} is not 1", k + 1, q.norm())));
            }
            Ok((
                t,
                Isometry3::from_parts(
                    nalgebra::Translation3::new(v[0], v[1], v[2]),
                    nalgebra::UnitQuaternion::from_quaternion(q),
                ),
            ))
        })
        .collect()
}

impl TumSequence {
    /// Opens a sequence; `depth_factor` overrides `camera.toml` (default 5000).
    pub fn open(dir: &Path, depth_factor: Option<f64>) -> Result<Self, Error> {
        if !dir.is_dir() {
            return Err(dataset_err(dir, "not a directory"));
        }
        let rgb = read_list(&dir.join("rgb.txt"), 2)?;
        let depth = read_list(&dir.join("depth.txt"), 2)?;
        if rgb.is_empty() {
            return Err(dataset_err(&dir.join("rgb.txt"), "no frames"));
        }
        let depth_times: Vec<f64> = depth.iter().map(|(t, _)| *t).collect();
        let mut frames = Vec::with_capacity(rgb.len());
        for (t, f) in &rgb {
            // nearest depth timestamp
            let i = depth_times.partition_point(|d| d < t);
            let best = [i.checked_sub(1), (i < depth_times.len()).then_some(i)]
                .into_iter()
                .flatten()
                .min_by(|&a, &b| (depth_times[a] - t).abs().total_cmp(&(depth_times[b] - t).abs()));
            if let Some(j) = best
                && (depth_times[j] - t).abs() <= MAX_ASSOCIATION_DT
            {
                let rgb_file = inside(dir, &dir.join("rgb.txt"), &f[0])?;
                let depth_file = inside(dir, &dir.join("depth.txt"), &depth[j].1[0])?;
                frames.push(TumFrame { timestamp: *t, rgb: rgb_file, depth: depth_file });
            }
        }
        if frames.is_empty() {
            return Err(dataset_err(dir, format!("no rgb/depth pair within {MAX_ASSOCIATION_DT} s")));
        }
        let unpaired = rgb.len() - frames.len();
        if unpaired as f64 > MAX_UNPAIRED_SHARE * rgb.len() as f64 {
            return Err(dataset_err(
                dir,
                format!(
                    "{unpaired} of {} colour frames have no depth image within {MAX_ASSOCIATION_DT} s \
                     (at most {:.0} % may): rgb.txt and depth.txt are out of step",
                    rgb.len(),
                    MAX_UNPAIRED_SHARE * 100.0
                ),
            ));
        }
        let gt_path = dir.join("groundtruth.txt");
        let groundtruth = if gt_path.exists() { Some(read_trajectory(&gt_path)?) } else { None };
        let cam_path = dir.join("camera.toml");
        let camera = if cam_path.exists() { Some(DatasetCamera::load(&cam_path)?) } else { None };
        let depth_factor = depth_factor.or(camera.as_ref().and_then(|c| c.depth_factor)).unwrap_or(TUM_DEPTH_FACTOR);
        if !(depth_factor.is_finite() && depth_factor > 0.0) {
            return Err(dataset_err(&cam_path, format!("depth_factor must be > 0, got {depth_factor}")));
        }
        Ok(Self { dir: dir.to_path_buf(), frames, groundtruth, depth_factor, camera, unpaired })
    }

    /// Loads frame `i`: grey image (BT.601 luma of RGB) and depth in metres (0 = invalid).
    pub fn load(&self, i: usize, width: u32, height: u32) -> Result<(slamnav_slam::image::GrayImage, Vec<f32>), Error> {
        let f = &self.frames[i];
        let rgb = png_io::read_sized(&f.rgb, width, height)?;
        // 16-bit colour keeps its high byte (its low byte alone would be noise).
        let shift = if rgb.bit_depth == 16 { 8 } else { 0 };
        let gray: Vec<u8> = match rgb.channels {
            1 => rgb.samples.iter().map(|&v| (v >> shift) as u8).collect(),
            3 | 4 => rgb
                .samples
                .chunks_exact(rgb.channels as usize)
                .map(|p| {
                    let (r, g, b) = ((p[0] >> shift) as u32, (p[1] >> shift) as u32, (p[2] >> shift) as u32);
                    ((77 * r + 150 * g + 29 * b + 128) >> 8) as u8
                })
                .collect(),
            c => return Err(dataset_err(&f.rgb, format!("{c} channels: expected grey or RGB"))),
        };
        let depth = png_io::read_sized(&f.depth, width, height)?;
        if (depth.width, depth.height) != (width, height) || depth.channels != 1 || depth.bit_depth != 16 {
            return Err(dataset_err(
                &f.depth,
                format!(
                    "depth is {}x{}, {} channel(s), {} bit; expected {width}x{height} 16-bit grey",
                    depth.width, depth.height, depth.channels, depth.bit_depth
                ),
            ));
        }
        let metres = depth.samples.iter().map(|&d| (d as f64 / self.depth_factor) as f32).collect();
        let gray = slamnav_slam::image::GrayImage::from_vec(width as usize, height as usize, gray)
            .ok_or_else(|| dataset_err(&f.rgb, "pixel count does not match"))?;
        Ok((gray, metres))
    }

    /// Ground-truth pose nearest to `t` within the association tolerance.
    pub fn groundtruth_at(&self, t: f64) -> Option<Isometry3<f64>> {
        let gt = self.groundtruth.as_ref()?;
        let i = gt.partition_point(|(g, _)| *g < t);
        [i.checked_sub(1), (i < gt.len()).then_some(i)]
            .into_iter()
            .flatten()
            .filter(|&j| (gt[j].0 - t).abs() <= MAX_ASSOCIATION_DT)
            .min_by(|&a, &b| (gt[a].0 - t).abs().total_cmp(&(gt[b].0 - t).abs()))
            .map(|j| gt[j].1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn write_seq(dir: &Path, n: usize, w: u32, h: u32) {
        let mut wr = TumWriter::create(dir, "test").unwrap();
        let rgb = vec![100u8; (w * h * 3) as usize];
        let depth = vec![1500u16; (w * h) as usize];
        for i in 0..n {
            let pose = Isometry3::new(Vector3::new(i as f64 * 0.1, 0.0, 0.45), Vector3::new(0.0, 0.0, 0.1 * i as f64));
            wr.push(i as f64 / 30.0, w, h, &rgb, &depth, &pose).unwrap();
        }
        wr.finish().unwrap();
    }

    #[test]
    fn write_then_read_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        write_seq(dir.path(), 5, 32, 24);
        let seq = TumSequence::open(dir.path(), None).unwrap();
        assert_eq!(seq.frames.len(), 5);
        let (gray, depth) = seq.load(3, 32, 24).unwrap();
        assert_eq!(gray.data[0], 100);
        assert!((depth[0] - 1.5).abs() < 1e-6, "mm → TUM 5000/m → metres");
        let gt = seq.groundtruth_at(3.0 / 30.0).unwrap();
        assert!((gt.translation.vector.x - 0.3).abs() < 1e-6);
        assert!(seq.groundtruth_at(10.0).is_none());
    }

    /// A FIFO where an image or a list should be is refused at once, naming it: reading it would
    /// block until someone writes to it, with the last drive command standing.
    #[test]
    fn a_fifo_in_the_folder_is_refused_not_waited_on() {
        let dir = tempfile::tempdir().unwrap();
        write_seq(dir.path(), 3, 32, 24);
        let seq = TumSequence::open(dir.path(), None).unwrap();
        let image = seq.frames[1].rgb.clone();
        std::fs::remove_file(&image).unwrap();
        let made = std::process::Command::new("mkfifo").arg(&image).status().unwrap();
        assert!(made.success(), "mkfifo");
        let e = seq.load(1, 32, 24).unwrap_err().to_string();
        assert!(e.contains("not a regular file") && e.contains(&image.display().to_string()), "{e}");
        seq.load(0, 32, 24).expect("the other frames still load");

        let list = dir.path().join("depth.txt");
        std::fs::remove_file(&list).unwrap();
        assert!(std::process::Command::new("mkfifo").arg(&list).status().unwrap().success());
        let e = TumSequence::open(dir.path(), None).unwrap_err().to_string();
        assert!(e.contains("not a regular file") && e.contains("depth.txt"), "{e}");
    }

    /// A 16-bit colour image is read by its high byte, as an 8-bit one would be, not truncated
    /// to its low byte.
    #[test]
    fn sixteen_bit_colour_keeps_its_high_byte() {
        let dir = tempfile::tempdir().unwrap();
        write_seq(dir.path(), 2, 8, 6);
        let seq = TumSequence::open(dir.path(), None).unwrap();
        let sample: u16 = (100 << 8) | 16; // high byte 100, low byte 16
        let bytes: Vec<u8> = std::iter::repeat_n(sample.to_be_bytes(), 8 * 6 * 3).flatten().collect();
        png_io::write(&seq.frames[1].rgb, 8, 6, png::ColorType::Rgb, png::BitDepth::Sixteen, &bytes).unwrap();
        let (gray, _) = seq.load(1, 8, 6).unwrap();
        assert!(gray.data.iter().all(|&g| g == 100), "grey {:?}", &gray.data[..4]);
    }

    /// camera.toml intrinsics SLAM cannot use are refused naming the file and the field.
    #[test]
    fn unusable_intrinsics_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        write_seq(dir.path(), 2, 16, 12);
        let path = dir.path().join("camera.toml");
        let good = "[intrinsics]\nwidth = 16\nheight = 12\nfx = 14.0\nfy = 14.0\ncx = 7.5\ncy = 5.5\n";
        std::fs::write(&path, good).unwrap();
        TumSequence::open(dir.path(), None).expect("a valid camera.toml");
        let fx_line = "fx = 14.0";
        for (bad, field) in
            [("fx = 0.0", "intrinsics.fx"), ("fx = nan", "intrinsics.fx"), ("fx = -5.0", "intrinsics.fx")]
        {
            std::fs::write(&path, good.replace(fx_line, bad)).unwrap();
            let e = TumSequence::open(dir.path(), None).unwrap_err().to_string();
            assert!(e.contains("camera.toml") && e.contains(field), "{bad}: {e}");
        }
        std::fs::write(&path, good.replace("cx = 7.5", "cx = nan")).unwrap();
        let e = TumSequence::open(dir.path(), None).unwrap_err().to_string();
        assert!(e.contains("intrinsics.cx"), "{e}");
    }

    /// Lists that point outside the folder, or whose depth stamps are out of step with the
    /// colour ones, are refused naming the list or the folder.
    #[test]
    fn lists_stay_inside_the_folder_and_in_step() {
        let dir = tempfile::tempdir().unwrap();
        write_seq(dir.path(), 10, 8, 6);
        let rgb = dir.path().join("rgb.txt");
        let good = std::fs::read_to_string(&rgb).unwrap();
        let first = good.lines().find(|l| !l.starts_with('#')).unwrap().split_whitespace().nth(1).unwrap().to_string();
        for bad in [format!("../{first}"), format!("/etc/{first}")] {
            std::fs::write(&rgb, good.replacen(&first, &bad, 1)).unwrap();
            let e = TumSequence::open(dir.path(), None).unwrap_err().to_string();
            assert!(e.contains("rgb.txt") && e.contains("not a path inside the dataset folder"), "{bad}: {e}");
        }
        std::fs::write(&rgb, &good).unwrap();
        assert_eq!(TumSequence::open(dir.path(), None).unwrap().unpaired, 0);
        // Half the depth stamps shifted by 0.5 s: half the colour frames lose their partner.
        let depth = dir.path().join("depth.txt");
        let text = std::fs::read_to_string(&depth).unwrap();
        let shifted: Vec<String> = text
            .lines()
            .enumerate()
            .map(|(i, l)| match l.split_once(' ') {
                Some((t, rest)) if !l.starts_with('#') && i % 2 == 0 => {
                    format!("{:.6} {rest}", t.parse::<f64>().unwrap() + 0.5)
                }
                _ => l.to_string(),
            })
            .collect();
        let mut sorted: Vec<&String> = shifted.iter().filter(|l| !l.starts_with('#')).collect();
        sorted.sort_by(|a, b| {
            let t = |l: &str| l.split_whitespace().next().unwrap().parse::<f64>().unwrap();
            t(a).total_cmp(&t(b))
        });
        std::fs::write(&depth, sorted.iter().map(|l| format!("{l}\n")).collect::<String>()).unwrap();
        let e = TumSequence::open(dir.path(), None).unwrap_err().to_string();
        assert!(e.contains("colour frames have no depth image") && e.contains("out of step"), "{e}");
    }

    #[test]
    fn errors_name_the_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        write_seq(dir.path(), 3, 16, 12);
        // non-monotonic timestamps
        let rgb = dir.path().join("rgb.txt");
        let text = std::fs::read_to_string(&rgb).unwrap();
        let mut lines: Vec<&str> = text.lines().collect();
        let n = lines.len();
        lines.swap(n - 1, n - 2);
        std::fs::write(&rgb, lines.join("\n")).unwrap();
        let e = TumSequence::open(dir.path(), None).unwrap_err().to_string();
        assert!(e.contains("rgb.txt") && e.contains("does not increase") && e.contains("line"), "{e}");
        std::fs::write(&rgb, text.replace("0.033333", "zero.1")).unwrap();
        let e = TumSequence::open(dir.path(), None).unwrap_err().to_string();
        assert!(e.contains("rgb.txt") && e.contains("not a number"), "{e}");
        std::fs::write(&rgb, &text).unwrap();
        // missing image file, wrong size
        let seq = TumSequence::open(dir.path(), None).unwrap();
        let e = seq.load(0, 32, 24).unwrap_err().to_string();
        assert!(e.contains(".png") && e.contains("16x12") && e.contains("32x24"), "{e}");
        std::fs::remove_file(&seq.frames[1].depth).unwrap();
        let e = seq.load(1, 16, 12).unwrap_err().to_string();
        assert!(e.contains("depth") && e.contains(".png"), "{e}");
        // missing list
        std::fs::remove_file(dir.path().join("depth.txt")).unwrap();
        let e = TumSequence::open(dir.path(), None).unwrap_err().to_string();
        assert!(e.contains("depth.txt"), "{e}");
    }

    #[test]
    fn bad_groundtruth_is_rejected() {
        let dir = tempfile::tempdir().unwrap();
        write_seq(dir.path(), 2, 16, 12);
        std::fs::write(dir.path().join("groundtruth.txt"), "0.0 1 2 3 0 0 0 2\n").unwrap();
        let e = TumSequence::open(dir.path(), None).unwrap_err().to_string();
        assert!(e.contains("groundtruth.txt") && e.contains("quaternion"), "{e}");
    }
}

//! A frame: ORB features with their depth, ready to be matched and localised.

use crate::camera::PinholeCamera;
use crate::orb::{Descriptor, KeyPoint};
use nalgebra::{Isometry3, Point3};

/// A map point's id: what a frame's matched keypoints refer to (defined here, below the map,
/// so that frames need not know the map).
pub type PointId = u64;

/// Grid cells across and down the image, for radius searches (ORB-SLAM2's 64 × 48).
pub const GRID_COLS: usize = 64;
pub const GRID_ROWS: usize = 48;

/// A spatial index of keypoints.
#[derive(Debug, Clone, Default)]
pub struct FeatureGrid {
    cell_w: f64,
    cell_h: f64,
    cells: Vec<Vec<u32>>,
}

impl FeatureGrid {
    pub fn new(keypoints: &[KeyPoint], width: u32, height: u32) -> Self {
        let cell_w = width as f64 / GRID_COLS as f64;
        let cell_h = height as f64 / GRID_ROWS as f64;
        let mut cells = vec![Vec::new(); GRID_COLS * GRID_ROWS];
        for (i, k) in keypoints.iter().enumerate() {
            let cx = ((k.x as f64 / cell_w) as usize).min(GRID_COLS - 1);
            let cy = ((k.y as f64 / cell_h) as usize).min(GRID_ROWS - 1);
            cells[cy * GRID_COLS + cx].push(i as u32);
        }
        Self { cell_w, cell_h, cells }
    }

    /// Indices of keypoints within `r` pixels (square window) of (x, y), on levels
    /// `min_level..=max_level`.
    #[allow(clippy::too_many_arguments)]
    pub fn in_area(
        &self,
        keypoints: &[KeyPoint],
        x: f64,
        y: f64,
        r: f64,
        min_level: u8,
        max_level: u8,
        out: &mut Vec<u32>,
    ) {
        out.clear();
        if self.cells.is_empty() {
            return;
        }
        let c0 = ((x - r) / self.cell_w).floor().max(0.0) as usize;
        let c1 = (((x + r) / self.cell_w).floor() as isize).clamp(-1, GRID_COLS as isize - 1);
        let r0 = ((y - r) / self.cell_h).floor().max(0.0) as usize;
        let r1 = (((y + r) / self.cell_h).floor() as isize).clamp(-1, GRID_ROWS as isize - 1);
        if c1 < 0 || r1 < 0 {
            return;
        }
        for cy in r0..=r1 as usize {
            for cx in c0..=c1 as usize {
                for &i in &self.cells[cy * GRID_COLS + cx] {
                    let k = &keypoints[i as usize];
                    if k.level < min_level || k.level > max_level {
                        continue;
                    }
                    if (k.x as f64 - x).abs() <= r && (k.y as f64 - y).abs() <= r {
                        out.push(i);
                    }
                }
            }
        }
    }
}

/// One RGB-D frame's features.
#[derive(Debug, Clone)]
pub struct Frame {
    pub id: u64,
    pub timestamp: f64,
    /// Undistorted keypoints.
    pub keypoints: Vec<KeyPoint>,
    pub descriptors: Vec<Descriptor>,
    /// Depth at each keypoint, metres (≤ 0: none).
    pub depth: Vec<f32>,
    /// Virtual right-image coordinate u − bf/z (< 0: none).
    pub u_right: Vec<f32>,
    /// Matched map point per keypoint.
    pub points: Vec<Option<PointId>>,
    /// Pose-optimisation outlier flags per keypoint.
    pub outlier: Vec<bool>,
    pub grid: FeatureGrid,
    /// `camera_from_world`, once estimated.
    pub camera_from_world: Option<Isometry3<f64>>,
}

/// A keypoint's depth, metres: the depth pixel under it (depth is registered to the raw,
/// distorted image), 0 where the sensor has none (≤ 0, non-finite, or outside the image). Only
/// keypoints with depth become map points without parallax; the hazard map counts them by this
/// same rule.
pub fn keypoint_depth(depth_m: &[f32], width: usize, k: &KeyPoint) -> f32 {
    let (x, y) = (k.x.round() as usize, k.y.round() as usize);
    depth_m.get(y * width + x).copied().filter(|d| d.is_finite() && *d > 0.0).unwrap_or(0.0)
}

impl Frame {
    /// Builds a frame from keypoints (in distorted pixel coordinates, as detected) and a depth
    /// image in metres (row-major, camera size; ≤ 0 or non-finite = invalid).
    pub fn new(
        id: u64,
        timestamp: f64,
        camera: &PinholeCamera,
        keypoints: Vec<KeyPoint>,
        descriptors: Vec<Descriptor>,
        depth_m: &[f32],
    ) -> Self {
        let w = camera.width as usize;
        let n = keypoints.len();
        let mut depth = Vec::with_capacity(n);
        let mut u_right = Vec::with_capacity(n);
        let mut undistorted = Vec::with_capacity(n);
        for k in &keypoints {
            let d = keypoint_depth(depth_m, w, k);
            let (ux, uy) = camera.undistort(k.x as f64, k.y as f64);
            depth.push(d);
            u_right.push(if d > 0.0 { (ux - camera.bf / d as f64) as f32 } else { -1.0 });
            undistorted.push(KeyPoint { x: ux as f32, y: uy as f32, ..*k });
        }
        let grid = FeatureGrid::new(&undistorted, camera.width, camera.height);
        Self {
            id,
            timestamp,
            keypoints: undistorted,
            descriptors,
            depth,
            u_right,
            points: vec![None; n],
            outlier: vec![false; n],
            grid,
            camera_from_world: None,
        }
    }

    pub fn len(&self) -> usize {
        self.keypoints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.keypoints.is_empty()
    }

    /// The world position of keypoint `i` from its depth, if it has depth and a pose is known.
    pub fn unproject(&self, camera: &PinholeCamera, i: usize) -> Option<Point3<f64>> {
        let z = self.depth[i] as f64;
        let pose = self.camera_from_world?;
        (z > 0.0).then(|| {
            let k = &self.keypoints[i];
            pose.inverse() * camera.unproject(k.x as f64, k.y as f64, z)
        })
    }

    /// World position of the camera centre.
    pub fn centre(&self) -> Option<Point3<f64>> {
        self.camera_from_world.map(|p| p.inverse() * Point3::origin())
    }
}

//! RGB-D rendering by per-column ray casting.
//!
//! Every wall and box side is vertical and the camera is level, so all pixels of one image
//! column lie in one vertical plane. The renderer intersects that plane's 2-D ray with each
//! visible face once per column, paints the faces' row spans far to near (box tops included),
//! then shades runs of rows with mip-mapped texture lookups and the structured-light depth model.
//! Depth is the distance along the optical axis, which with an unnormalised column direction
//! (forward + x·right) is exactly the ray parameter: no per-pixel division.

use crate::camera::{CameraConfig, DepthModel, Intrinsics};
use crate::texture::{Texture, fixed_small, scale_packed};
use crate::world::World;
use nalgebra::{Isometry3, Vector3};
use slamnav_util::rng::{hash32, mix64};

mod depth;
mod faces;
mod shading;

use depth::*;
use shading::*;

/// Most faces kept per column (nearest first); later ones are hidden behind full-height walls
/// in any sensible world.
const MAX_HITS: usize = 16;
/// Faces nearer than this to the optical centre are clipped, metres.
const NEAR_M: f64 = 0.01;
/// Fraction of light that reaches every face regardless of its orientation.
const AMBIENT: f64 = 0.62;
/// Direction of the (sky-light-like) key light in the floor plane; faces facing it are brighter.
const LIGHT_DIR: [f64; 2] = [0.6, 0.8];
const FLOOR_SHADE: f64 = 0.9;
const CEILING_SHADE: f64 = 0.97;
const TOP_SHADE: f64 = 1.0;
/// Cosine of incidence below which a face's texture footprint stops growing (grazing views).
const MIN_INCIDENCE_COS: f64 = 0.1;
/// Number of entries in the Gaussian lookup table (a power of two).
const GAUSS_BITS: u32 = 10;
/// Length of the per-camera sequence of depth-noise values (a power of two).
const NOISE_LEN: usize = 1 << 16;
const NOISE_MASK: usize = NOISE_LEN - 1;

/// Row codes of the per-column span buffer.
const CODE_CEILING: u8 = 0xFF;
const CODE_FLOOR: u8 = 0xFE;
const CODE_VOID: u8 = 0xFD;
const CODE_TOP: u8 = 0x40;

/// Millimetres per metre, for the depth image's `u16` millimetres.
const MM_PER_M: f32 = 1000.0;

/// An RGB-D image: RGB8, Gray8 and depth in millimetres along the optical axis (0 = invalid).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbdImage {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
    pub gray: Vec<u8>,
    pub depth_mm: Vec<u16>,
}

impl RgbdImage {
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Self { width, height, rgb: vec![0; 3 * n], gray: vec![0; n], depth_mm: vec![0; n] }
    }

    /// The depth in metres (0 where the sensor has none), into `out`: what SLAM takes.
    pub fn depth_m(&self, out: &mut [f32]) {
        for (d, &mm) in out.iter_mut().zip(&self.depth_mm) {
            *d = f32::from(mm) / MM_PER_M;
        }
    }

    pub fn valid_depth_fraction(&self) -> f64 {
        let valid = self.depth_mm.iter().filter(|&&d| d != 0).count();
        valid as f64 / self.depth_mm.len().max(1) as f64
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum HitKind {
    Wall,
    BoxFront(u16),
    BoxBack(u16),
}

/// One face crossing in one column.
#[derive(Debug, Clone, Copy)]
struct Hit {
    /// Depth along the optical axis, metres.
    z: f32,
    /// Texture coordinate along the face, metres.
    s: f32,
    /// Top of the face above the floor, metres.
    top: f32,
    surface: u16,
    level: u8,
    /// Brightness multiplier ×256.
    mult: u16,
    kind: HitKind,
}

/// A reusable renderer for one camera (buffers are allocated once).
pub struct Renderer {
    camera: CameraConfig,
    /// Normalised image coordinates of each row's centre, (v − cy)/fy.
    row_yn: Vec<f32>,
    /// Normalised image coordinates of each column's centre, (u − cx)/fx.
    col_xn: Vec<f32>,
    hits: Vec<Hit>,
    hit_count: Vec<u8>,
    codes: Vec<u8>,
    /// Row codes of an empty column (ceiling above the horizon, floor below).
    background: Vec<u8>,
    /// Depth in mm for each quantised disparity (0 where outside the valid range).
    disparity_mm: Vec<u16>,
    /// Baseline × focal × subpixel steps: disparity (in steps) = bf_steps / z.
    bf_steps: f32,
    /// A fixed sequence of independent N(0, σ²) disparity noise values (in quantisation steps).
    /// Each frame reads it from a fresh random offset per row, so pixels get independent
    /// noise for one add and one load instead of a per-pixel hash.
    noise: Vec<f32>,
    /// This frame's offset into `noise` for each row.
    row_noise: Vec<u32>,
    /// Index of the last disparity table entry, as a float.
    q_last: f32,
    /// Per-frame, per-row plane tables (floor, ceiling): depth and disparity.
    floor_rows: Vec<PlaneRow>,
    ceiling_rows: Vec<PlaneRow>,
    /// Floor and ceiling textures with their (constant) lighting applied, keyed by texture
    /// parameters and multiplier: saves a per-pixel multiply on half the image.
    shaded_planes: Vec<(crate::texture::TextureParams, u32, Texture)>,
    /// Column-major shading results, converted to the row-major image at the end of a frame:
    /// shading walks columns, and contiguous stores there beat strided stores into three planes.
    scratch: ColumnImage,
}

#[derive(Debug, Clone, Default)]
struct ColumnImage {
    height: usize,
    texel: Vec<u32>,
    depth: Vec<u16>,
    /// Row code of every pixel (column-major); floor and ceiling pixels are shaded in the
    /// row-major pass, where their texture coordinates step linearly along the row.
    code: Vec<u8>,
}

impl ColumnImage {
    /// The texel and depth slots of rows v0..v1 of column u.
    #[inline(always)]
    fn run(&mut self, u: usize, v0: usize, v1: usize) -> (&mut [u32], &mut [u16]) {
        let (a, b) = (u * self.height + v0, u * self.height + v1);
        (&mut self.texel[a..b], &mut self.depth[a..b])
    }
}

/// Depth, disparity and footprint of one image row on a horizontal plane (the same for every
/// column, because depth is measured along the optical axis).
#[derive(Debug, Clone, Copy, Default)]
struct PlaneRow {
    z: f32,
    disparity: f32,
    footprint: f32,
}

impl Renderer {
    pub fn new(camera: CameraConfig) -> Self {
        let k = camera.intrinsics;
        let row_yn = (0..k.height).map(|v| ((v as f64 - k.cy) / k.fy) as f32).collect();
        let col_xn = (0..k.width).map(|u| ((u as f64 - k.cx) / k.fx) as f32).collect();
        let d = camera.depth;
        let steps = d.subpixel.max(1) as f64;
        let bf_steps = d.baseline_m * d.focal_px * steps;
        let q_max = (bf_steps / d.min_m.max(0.05)).ceil() as usize + 2;
        let disparity_mm = (0..=q_max)
            .map(|q| {
                if q == 0 {
                    return 0;
                }
                let z = bf_steps / q as f64;
                if z >= d.min_m && z <= d.max_m { (z * 1000.0).round().min(u16::MAX as f64) as u16 } else { 0 }
            })
            .collect();
        Self {
            camera,
            row_yn,
            col_xn,
            hits: vec![
                Hit { z: 0.0, s: 0.0, top: 0.0, surface: 0, level: 0, mult: 0, kind: HitKind::Wall };
                MAX_HITS * k.width as usize
            ],
            hit_count: vec![0; k.width as usize],
            codes: vec![0; k.height as usize],
            background: (0..k.height)
                .map(|v| {
                    let yn = (v as f64 - k.cy) / k.fy;
                    if yn < 0.0 {
                        CODE_CEILING
                    } else if yn > 0.0 {
                        CODE_FLOOR
                    } else {
                        CODE_VOID
                    }
                })
                .collect(),
            disparity_mm,
            bf_steps: bf_steps as f32,
            noise: noise_sequence((d.disparity_sigma_px * steps) as f32),
            row_noise: vec![0; k.height as usize],
            q_last: q_max as f32,
            floor_rows: vec![PlaneRow::default(); k.height as usize],
            ceiling_rows: vec![PlaneRow::default(); k.height as usize],
            shaded_planes: Vec::new(),
            scratch: ColumnImage {
                height: k.height as usize,
                texel: vec![0; k.pixel_count()],
                depth: vec![0; k.pixel_count()],
                code: vec![0; k.pixel_count()],
            },
        }
    }

    pub fn camera(&self) -> &CameraConfig {
        &self.camera
    }

    pub fn intrinsics(&self) -> &Intrinsics {
        &self.camera.intrinsics
    }

    /// Allocates an image of this camera's size.
    pub fn new_image(&self) -> RgbdImage {
        RgbdImage::new(self.camera.intrinsics.width, self.camera.intrinsics.height)
    }

    /// Renders `world` seen from `world_from_camera` (optical frame: x right, y down, z forward;
    /// the camera must be level — roll and pitch are ignored). `frame_index` seeds the depth
    /// noise, so the same pose and index give identical bytes.
    pub fn render(&mut self, world: &World, world_from_camera: &Isometry3<f64>, frame_index: u64, out: &mut RgbdImage) {
        let k = self.camera.intrinsics;
        assert!(out.width == k.width && out.height == k.height, "image size must match the camera");
        let axis = world_from_camera.rotation * Vector3::z();
        let yaw = axis.y.atan2(axis.x);
        let o = world_from_camera.translation.vector;
        let cam = Frame2 { ox: o.x, oy: o.y, fwd: [yaw.cos(), yaw.sin()], right: [yaw.sin(), -yaw.cos()], h: o.z };

        self.hit_count.iter_mut().for_each(|c| *c = 0);
        self.floor_rows = self.plane_rows(cam.h as f32);
        self.ceiling_rows = self.plane_rows((cam.h - world.ceiling_height_m) as f32);
        self.collect_walls(world, &cam);
        self.collect_boxes(world, &cam);

        let noise_key = (mix64(self.camera.noise_seed ^ mix64(frame_index)) & 0xFFFF_FFFF) as u32;
        for (v, off) in self.row_noise.iter_mut().enumerate() {
            *off = hash32(noise_key ^ (v as u32).wrapping_mul(0x9E37_79B1));
        }
        let mut scratch = std::mem::take(&mut self.scratch);
        for u in 0..k.width as usize {
            self.shade_column(world, &cam, u, &mut scratch);
        }
        let floor_mult = shade_mult(world.light * FLOOR_SHADE);
        let ceiling_mult = shade_mult(world.light * CEILING_SHADE);
        let fi = self.shaded_plane(&world.surfaces[world.floor].texture, floor_mult);
        let ci = self.shaded_plane(&world.surfaces[world.ceiling].texture, ceiling_mult);
        self.row_pass(world, &cam, &scratch, out, fi, ci);
        self.scratch = scratch;
    }
}

struct Frame2 {
    ox: f64,
    oy: f64,
    fwd: [f64; 2],
    right: [f64; 2],
    h: f64,
}

struct ColumnRay {
    ox: f32,
    oy: f32,
    dx: f32,
    dy: f32,
}

struct PixelCtx {
    u: usize,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_table_is_standard() {
        let t = gaussian_table();
        let mean = t.iter().map(|&x| x as f64).sum::<f64>() / t.len() as f64;
        let var = t.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / t.len() as f64;
        assert!(mean.abs() < 1e-6);
        assert!((var - 1.0).abs() < 0.02, "variance {var}");
    }
}

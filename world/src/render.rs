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

    /// Row-major pass: shades floor and ceiling pixels (depth and mip level are constant along
    /// a row, texture coordinates step linearly: one fixed-point add per pixel), copies the
    /// column pass's wall and box pixels, and writes RGB, grey and depth sequentially.
    /// Index of the pre-shaded copy of `tex` under `mult` in the cache, making it if needed.
    fn shaded_plane(&mut self, tex: &Texture, mult: u32) -> usize {
        if let Some(i) = self.shaded_planes.iter().position(|(p, m, _)| p == tex.params() && *m == mult) {
            return i;
        }
        // A renderer sees few worlds; keep the cache small.
        const MAX_SHADED: usize = 8;
        if self.shaded_planes.len() >= MAX_SHADED {
            self.shaded_planes.remove(0);
        }
        self.shaded_planes.push((*tex.params(), mult, tex.shaded(mult)));
        self.shaded_planes.len() - 1
    }

    fn row_pass(&self, world: &World, cam: &Frame2, scratch: &ColumnImage, out: &mut RgbdImage, fi: usize, ci: usize) {
        let k = self.camera.intrinsics;
        let (w, h) = (k.width as usize, k.height as usize);
        // Widest column ray, for a conservative (anti-aliasing) row footprint.
        let xn_max = self.col_xn.iter().fold(0.0f32, |a, x| a.max(x.abs()));
        let dlen_max = (1.0 + xn_max * xn_max).sqrt();
        let ideal = self.camera.depth.disparity_sigma_px == 0.0 && self.camera.depth.subpixel == 0;
        // Per row and plane: texture, level, 24.24 fixed-point start and step along the row.
        let setup = |row: &PlaneRow, surface: usize| -> Option<PlaneStepper> {
            if row.z <= 0.0 {
                return None;
            }
            let tex = &world.surfaces[surface].texture;
            let level = tex.level_for(row.footprint * dlen_max);
            let scale = tex.fixed_scale(level) as f64;
            let z = row.z as f64;
            let xn0 = self.col_xn[0] as f64;
            let x0 = cam.ox + z * (cam.fwd[0] + xn0 * cam.right[0]);
            let y0 = cam.oy + z * (cam.fwd[1] + xn0 * cam.right[1]);
            let step = z / k.fx;
            const FRAC: f64 = 65536.0;
            Some(PlaneStepper {
                level,
                x: ((x0 * scale - 128.0) * FRAC) as i64,
                y: ((y0 * scale - 128.0) * FRAC) as i64,
                dx: (step * cam.right[0] * scale * FRAC) as i64,
                dy: (step * cam.right[1] * scale * FRAC) as i64,
                disparity: row.disparity,
                exact_mm: if ideal { exact_depth_mm(row.z, &self.camera.depth) } else { 0 },
            })
        };
        let floor_tex = &self.shaded_planes[fi].2;
        let ceiling_tex = &self.shaded_planes[ci].2;
        for v in 0..h {
            let mut floor = setup(&self.floor_rows[v], world.floor);
            let mut ceiling = setup(&self.ceiling_rows[v], world.ceiling);
            let row = v * w..(v + 1) * w;
            let rgb = out.rgb[3 * row.start..3 * row.end].chunks_exact_mut(3);
            let gray = &mut out.gray[row.clone()];
            let depth = &mut out.depth_mm[row];
            for (u, ((px, g), d)) in rgb.zip(gray.iter_mut()).zip(depth.iter_mut()).enumerate() {
                let ci = u * h + v;
                let (t, dm) = match scratch.code[ci] {
                    CODE_FLOOR => plane_pixel(self, floor_tex, floor.as_ref(), u, v),
                    CODE_CEILING => plane_pixel(self, ceiling_tex, ceiling.as_ref(), u, v),
                    _ => (scratch.texel[ci], scratch.depth[ci]),
                };
                if let Some(f) = floor.as_mut() {
                    f.x += f.dx;
                    f.y += f.dy;
                }
                if let Some(c) = ceiling.as_mut() {
                    c.x += c.dx;
                    c.y += c.dy;
                }
                let (r, gr, b) = (t & 0xFF, (t >> 8) & 0xFF, (t >> 16) & 0xFF);
                px[0] = r as u8;
                px[1] = gr as u8;
                px[2] = b as u8;
                // ITU-R BT.601 luma in 8.8 fixed point, as OpenCV's RGB→GRAY.
                *g = ((77 * r + 150 * gr + 29 * b + 128) >> 8) as u8;
                *d = dm;
            }
        }
    }

    /// Row tables of a horizontal plane `dh` metres below the camera (negative: above).
    fn plane_rows(&mut self, dh: f32) -> Vec<PlaneRow> {
        let k = &self.camera.intrinsics;
        let (fx, fy) = (k.fx as f32, k.fy as f32);
        let mut rows = std::mem::take(if dh > 0.0 { &mut self.floor_rows } else { &mut self.ceiling_rows });
        for (row, &yn) in rows.iter_mut().zip(&self.row_yn) {
            let z = dh / yn;
            *row = if z > 0.0 && z.is_finite() {
                // Pixel footprint: across the column z/fx, along it z²/(|Δh|·fy).
                PlaneRow { z, disparity: self.bf_steps / z, footprint: (z / fx).max(z * z / (dh.abs() * fy)) }
            } else {
                PlaneRow::default()
            };
        }
        rows
    }

    fn push_hit(&mut self, u: usize, hit: Hit) {
        let base = u * MAX_HITS;
        let n = self.hit_count[u] as usize;
        let list = &mut self.hits[base..base + MAX_HITS];
        // Sorted insertion by depth; when full, the farthest falls off.
        let mut i = n.min(MAX_HITS - 1);
        if n == MAX_HITS && hit.z >= list[MAX_HITS - 1].z {
            return;
        }
        while i > 0 && list[i - 1].z > hit.z {
            list[i] = list[i - 1];
            i -= 1;
        }
        list[i] = hit;
        if n < MAX_HITS {
            self.hit_count[u] += 1;
        }
    }

    /// Intersects the face a → b (world xy) with every column ray it spans.
    #[allow(clippy::too_many_arguments)]
    fn cast_face(
        &mut self,
        cam: &Frame2,
        a: [f64; 2],
        b: [f64; 2],
        s0: f64,
        top: f64,
        surface: usize,
        mult: u16,
        kind: HitKind,
        world: &World,
    ) {
        let k = self.camera.intrinsics;
        let to_cam = |p: [f64; 2]| {
            let (dx, dy) = (p[0] - cam.ox, p[1] - cam.oy);
            (dx * cam.right[0] + dy * cam.right[1], dx * cam.fwd[0] + dy * cam.fwd[1])
        };
        let (mut xa, mut za) = to_cam(a);
        let (mut xb, mut zb) = to_cam(b);
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let (mut ta, mut tb) = (0.0, 1.0);
        // Clip against the near plane.
        if za < NEAR_M && zb < NEAR_M {
            return;
        }
        if za < NEAR_M {
            let t = (NEAR_M - za) / (zb - za);
            xa += t * (xb - xa);
            za = NEAR_M;
            ta = t;
        } else if zb < NEAR_M {
            let t = (NEAR_M - zb) / (za - zb);
            xb += t * (xa - xb);
            zb = NEAR_M;
            tb = 1.0 - t;
        }
        let ua = k.cx + k.fx * xa / za;
        let ub = k.cx + k.fx * xb / zb;
        let (lo, hi) = if ua < ub { (ua, ub) } else { (ub, ua) };
        let u0 = lo.ceil().max(0.0) as i64;
        let u1 = hi.floor().min(k.width as f64 - 1.0) as i64;
        if u1 < u0 {
            return;
        }
        // Face normal in camera coordinates, for the texture footprint at grazing angles.
        let (ex, ez) = (xb - xa, zb - za);
        let elen = (ex * ex + ez * ez).sqrt().max(1e-12);
        let (nx, nz) = (-ez / elen, ex / elen);
        let tex = &world.surfaces[surface].texture;
        for u in u0..=u1 {
            let xn = self.col_xn[u as usize] as f64;
            let denom = ex - xn * ez;
            if denom.abs() < 1e-12 {
                continue;
            }
            let t = ((xn * za - xa) / denom).clamp(0.0, 1.0);
            let z = za + t * ez;
            if z < NEAR_M {
                continue;
            }
            let dlen = (1.0 + xn * xn).sqrt();
            let cos = ((nx * xn + nz) / dlen).abs().max(MIN_INCIDENCE_COS);
            let footprint = (z / k.fx * dlen / cos).max(z / k.fy);
            let s = s0 + (ta + t * (tb - ta)) * len;
            let hit = Hit {
                z: z as f32,
                s: s as f32,
                top: top as f32,
                surface: surface as u16,
                level: tex.level_for(footprint as f32) as u8,
                mult,
                kind,
            };
            self.push_hit(u as usize, hit);
        }
    }

    fn collect_walls(&mut self, world: &World, cam: &Frame2) {
        for (i, w) in world.walls.iter().enumerate() {
            let (a, b) = ([w.start.x, w.start.y], [w.end.x, w.end.y]);
            let side = (b[0] - a[0]) * (cam.oy - a[1]) - (b[1] - a[1]) * (cam.ox - a[0]);
            // The visible side's surface; its texture runs left to right as seen.
            let (surface, p, q) = if side >= 0.0 { (w.left, b, a) } else { (w.right, a, b) };
            let mult = face_mult(world, p, q);
            let s0 = texture_offset_m(i as u64, side >= 0.0);
            self.cast_face(cam, p, q, s0, w.height_m, surface, mult, HitKind::Wall, world);
        }
    }

    fn collect_boxes(&mut self, world: &World, cam: &Frame2) {
        for (i, f) in world.furniture.iter().enumerate() {
            let n = f.footprint.len();
            let top_visible = cam.h > f.height_m;
            let mut s0 = texture_offset_m(0x_B0C5 + i as u64, true);
            for e in 0..n {
                let (pa, pb) = (f.footprint[e], f.footprint[(e + 1) % n]);
                let (a, b) = ([pa.x, pa.y], [pb.x, pb.y]);
                let len = (pb - pa).norm();
                // Counter-clockwise footprint: outside is to the right of a → b.
                let side = (b[0] - a[0]) * (cam.oy - a[1]) - (b[1] - a[1]) * (cam.ox - a[0]);
                if side < 0.0 {
                    let mult = face_mult(world, a, b);
                    self.cast_face(cam, a, b, s0, f.height_m, f.side, mult, HitKind::BoxFront(i as u16), world);
                } else if top_visible {
                    self.cast_face(cam, a, b, s0, f.height_m, f.side, 0, HitKind::BoxBack(i as u16), world);
                }
                s0 += len;
            }
        }
    }

    fn shade_column(&mut self, world: &World, cam: &Frame2, u: usize, out: &mut ColumnImage) {
        let k = self.camera.intrinsics;
        let h = k.height as usize;
        let (cy, fy) = (k.cy, k.fy);
        let hcam = cam.h;
        let base = u * MAX_HITS;
        let n = self.hit_count[u] as usize;
        let hits = &self.hits[base..base + n];

        // Background: ceiling above the horizon, floor below.
        self.codes.copy_from_slice(&self.background);
        // Hits behind the first full-height face are hidden.
        let last = hits
            .iter()
            .position(|hit| !matches!(hit.kind, HitKind::BoxBack(_)) && hit.top as f64 >= world.ceiling_height_m - 1e-6)
            .map(|i| i + 1)
            .unwrap_or(n);
        let row_of = |height: f64, z: f64| cy + fy * (hcam - height) / z;
        for idx in (0..last).rev() {
            let hit = hits[idx];
            let z = hit.z as f64;
            match hit.kind {
                HitKind::BoxBack(_) => {}
                HitKind::Wall | HitKind::BoxFront(_) => {
                    let v0 = row_of(hit.top as f64, z).ceil().max(0.0) as i64;
                    let v1 = row_of(0.0, z).floor().min(h as f64 - 1.0) as i64;
                    if v1 >= v0 {
                        self.codes[v0 as usize..=v1 as usize].fill(idx as u8);
                    }
                    if let HitKind::BoxFront(b) = hit.kind
                        && hcam > hit.top as f64
                        && let Some(exit) = hits[idx + 1..n].iter().find(|x| x.kind == HitKind::BoxBack(b))
                    {
                        let va = row_of(hit.top as f64, exit.z as f64).ceil().max(0.0) as i64;
                        let vb = (v0 - 1).min(h as i64 - 1);
                        if vb >= va {
                            self.codes[va as usize..=vb as usize].fill(CODE_TOP | idx as u8);
                        }
                    }
                }
            }
        }

        let h_ = h;
        out.code[u * h_..(u + 1) * h_].copy_from_slice(&self.codes);
        // Shade runs of equal codes (floor and ceiling wait for the row pass).
        let col = ColumnRay {
            ox: cam.ox as f32,
            oy: cam.oy as f32,
            dx: (cam.fwd[0] + self.col_xn[u] as f64 * cam.right[0]) as f32,
            dy: (cam.fwd[1] + self.col_xn[u] as f64 * cam.right[1]) as f32,
        };
        let dlen = (col.dx * col.dx + col.dy * col.dy).sqrt();
        let mut v = 0usize;
        while v < h {
            let code = self.codes[v];
            let mut end = v + 1;
            while end < h && self.codes[end] == code {
                end += 1;
            }
            let ctx = PixelCtx { u };
            match code {
                CODE_CEILING | CODE_FLOOR => {}
                CODE_VOID => {
                    let (t, d) = out.run(u, v, end);
                    t.fill(0);
                    d.fill(0);
                }
                c if c & CODE_TOP != 0 => {
                    let hit = hits[(c & !CODE_TOP) as usize];
                    let surface = match hit.kind {
                        HitKind::BoxFront(b) => world.furniture[b as usize].top,
                        _ => hit.surface as usize,
                    };
                    let mult = shade_mult(world.light * TOP_SHADE);
                    self.shade_plane(world, surface, hit.top, mult, &col, dlen, hcam as f32, v, end, &ctx, out);
                }
                c => {
                    let hit = hits[c as usize];
                    self.shade_face(world, &hit, hcam as f32, v, end, &ctx, out);
                }
            }
            v = end;
        }
    }

    /// A run of rows on a vertical face: constant depth, texture column and mip level.
    #[allow(clippy::too_many_arguments)]
    fn shade_face(
        &self,
        world: &World,
        hit: &Hit,
        hcam: f32,
        v0: usize,
        v1: usize,
        ctx: &PixelCtx,
        out: &mut ColumnImage,
    ) {
        let tex = &world.surfaces[hit.surface as usize].texture;
        let level = hit.level as usize;
        let scale = tex.fixed_scale(level);
        let disparity = self.bf_steps / hit.z;
        let exact_mm = exact_depth_mm(hit.z, &self.camera.depth);
        // Wrapped into the tile once per run, so the per-pixel conversions stay small.
        let s = hit.s.rem_euclid(tex.params().scale_m as f32);
        let mut column = tex.column(level, fixed_small(s, scale));
        let (texels, depths) = out.run(ctx.u, v0, v1);
        let rows = texels.iter_mut().zip(depths.iter_mut()).zip(&self.row_yn[v0..v1]);
        for (v, ((t, d), &yn)) in (v0..v1).zip(rows) {
            let height = hcam - yn * hit.z;
            *t = scale_packed(column.sample(fixed_small(height, scale)), hit.mult as u32);
            *d = self.depth_sample(disparity, exact_mm, ctx.u, v);
        }
    }

    /// A run of rows on a box top at height `plane_h`.
    #[allow(clippy::too_many_arguments)]
    fn shade_plane(
        &self,
        world: &World,
        surface: usize,
        plane_h: f32,
        mult: u32,
        col: &ColumnRay,
        dlen: f32,
        hcam: f32,
        v0: usize,
        v1: usize,
        ctx: &PixelCtx,
        out: &mut ColumnImage,
    ) {
        let tex = &world.surfaces[surface].texture;
        let dh = hcam - plane_h;
        let (fx, fy) = (self.camera.intrinsics.fx as f32, self.camera.intrinsics.fy as f32);
        let ideal = self.camera.depth.disparity_sigma_px == 0.0 && self.camera.depth.subpixel == 0;
        let (texels, depths) = out.run(ctx.u, v0, v1);
        for (v, (t, d)) in (v0..v1).zip(texels.iter_mut().zip(depths.iter_mut())) {
            let z = dh / self.row_yn[v];
            let row = if z > 0.0 && z.is_finite() {
                PlaneRow { z, disparity: self.bf_steps / z, footprint: (z / fx).max(z * z / (dh.abs() * fy)) }
            } else {
                PlaneRow::default()
            };
            if row.z <= 0.0 {
                (*t, *d) = (0, 0);
                continue;
            }
            let (x, y) = (col.ox + row.z * col.dx, col.oy + row.z * col.dy);
            *t = scale_packed(tex.sample(tex.level_for(row.footprint * dlen), x, y), mult);
            let exact_mm = if ideal { exact_depth_mm(row.z, &self.camera.depth) } else { 0 };
            *d = self.depth_sample(row.disparity, exact_mm, ctx.u, v);
        }
    }

    /// One depth measurement: disparity noise, quantisation, range check.
    #[inline(always)]
    fn depth_sample(&self, disparity: f32, exact_mm: u16, u: usize, v: usize) -> u16 {
        let d = &self.camera.depth;
        if d.subpixel == 0 && d.disparity_sigma_px == 0.0 {
            return exact_mm;
        }
        let noisy = disparity + self.noise[(self.row_noise[v] as usize + u) & NOISE_MASK];
        if d.subpixel == 0 {
            let z = self.bf_steps / noisy;
            return range_mm(z, d);
        }
        // Round to the nearest step by the float-mantissa trick: adding 2²³ to a value in
        // [0, 2²²) leaves its rounded integer in the low mantissa bits. Much cheaper than a
        // saturating float → integer conversion, and exact here because the value is clamped
        // to the table first; the last entry is beyond the near limit and reads 0 (invalid).
        const MAGIC: f32 = 8_388_608.0; // 2^23
        let q = ((noisy.clamp(0.0, self.q_last) + MAGIC).to_bits() & 0x007F_FFFF) as usize;
        self.disparity_mm.get(q).copied().unwrap_or(0)
    }
}

/// Texture walk along one image row of a horizontal plane.
struct PlaneStepper {
    level: usize,
    /// 24.8 texel coordinates with 16 more fraction bits.
    x: i64,
    y: i64,
    dx: i64,
    dy: i64,
    disparity: f32,
    exact_mm: u16,
}

#[inline(always)]
fn plane_pixel(r: &Renderer, tex: &Texture, s: Option<&PlaneStepper>, u: usize, v: usize) -> (u32, u16) {
    match s {
        Some(s) => {
            let t = tex.sample_fixed(s.level, (s.x >> 16) as i32, (s.y >> 16) as i32);
            (t, r.depth_sample(s.disparity, s.exact_mm, u, v))
        }
        None => (0, 0),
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

fn exact_depth_mm(z: f32, d: &DepthModel) -> u16 {
    range_mm(z, d)
}

fn range_mm(z: f32, d: &DepthModel) -> u16 {
    let z = z as f64;
    if z >= d.min_m && z <= d.max_m { (z * 1000.0).round() as u16 } else { 0 }
}

/// A per-face offset into the texture tile, so that faces sharing a surface show different
/// parts of it: identical patterns on every wall would be perfect false matches for SLAM.
fn texture_offset_m(face: u64, side: bool) -> f64 {
    const SPAN_M: f64 = 97.0; // far beyond any tile period
    (mix64(face.wrapping_mul(2) + side as u64) >> 11) as f64 / (1u64 << 53) as f64 * SPAN_M
}

fn shade_mult(factor: f64) -> u32 {
    (factor.clamp(0.0, 1.0) * 256.0).round() as u32
}

/// Brightness of a vertical face running a → b: ambient plus the key light on its normal.
fn face_mult(world: &World, a: [f64; 2], b: [f64; 2]) -> u16 {
    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
    let len = (ex * ex + ey * ey).sqrt().max(1e-12);
    let (nx, ny) = (ey / len, -ex / len);
    let l = (LIGHT_DIR[0] * LIGHT_DIR[0] + LIGHT_DIR[1] * LIGHT_DIR[1]).sqrt();
    let lambert = ((nx * LIGHT_DIR[0] + ny * LIGHT_DIR[1]) / l).abs();
    shade_mult(world.light * (AMBIENT + (1.0 - AMBIENT) * lambert)) as u16
}

/// `NOISE_LEN` independent N(0, σ²) values: uniform bits from a fixed SplitMix64 stream mapped
/// through the Gaussian quantile table.
fn noise_sequence(sigma: f32) -> Vec<f32> {
    let table = gaussian_table();
    let mut rng = slamnav_util::rng::SplitMix64::new(0xD15_9A21);
    (0..NOISE_LEN).map(|_| table[(rng.next_u64() >> (64 - GAUSS_BITS)) as usize] * sigma).collect()
}

/// Standard-normal quantiles at the midpoints of 2^GAUSS_BITS equal-probability bins: indexing
/// it with uniform bits draws a (slightly tail-truncated) Gaussian without transcendental calls.
fn gaussian_table() -> Vec<f32> {
    let n = 1usize << GAUSS_BITS;
    (0..n).map(|i| inverse_normal_cdf((i as f64 + 0.5) / n as f64) as f32).collect()
}

/// Acklam's rational approximation of the standard normal quantile (|error| < 1.2e-9).
#[allow(clippy::excessive_precision)]
fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383577518672690e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] =
        [-5.447609879822406e1, 1.615858368580409e2, -1.556989798598866e2, 6.680131188771972e1, -1.328068155288572e1];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    const P_LOW: f64 = 0.02425;
    if p < P_LOW {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - P_LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -inverse_normal_cdf(1.0 - p)
    }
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

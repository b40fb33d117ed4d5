//! Painting a column: the faces' row spans far to near, floor and ceiling rows, texture
//! lookups at the mip level of the pixel footprint, and the depth each pixel reports.

use super::*;

impl Renderer {
    /// Index of the pre-shaded copy of `tex` under `mult` in the cache, making it if needed.
    pub(super) fn shaded_plane(&mut self, tex: &Texture, mult: u32) -> usize {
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

    /// Row-major pass: shades floor and ceiling pixels (depth and mip level are constant along
    /// a row, texture coordinates step linearly: one fixed-point add per pixel), copies the
    /// column pass's wall and box pixels, and writes RGB, grey and depth sequentially.
    pub(super) fn row_pass(
        &self,
        world: &World,
        cam: &Frame2,
        scratch: &ColumnImage,
        out: &mut RgbdImage,
        fi: usize,
        ci: usize,
    ) {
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
    pub(super) fn plane_rows(&mut self, dh: f32) -> Vec<PlaneRow> {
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

    pub(super) fn shade_column(&mut self, world: &World, cam: &Frame2, u: usize, out: &mut ColumnImage) {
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
    pub(super) fn shade_face(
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
    pub(super) fn shade_plane(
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
    pub(super) fn depth_sample(&self, disparity: f32, exact_mm: u16, u: usize, v: usize) -> u16 {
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
pub(super) struct PlaneStepper {
    pub(super) level: usize,
    /// 24.8 texel coordinates with 16 more fraction bits.
    pub(super) x: i64,
    pub(super) y: i64,
    pub(super) dx: i64,
    pub(super) dy: i64,
    pub(super) disparity: f32,
    pub(super) exact_mm: u16,
}

#[inline(always)]
pub(super) fn plane_pixel(r: &Renderer, tex: &Texture, s: Option<&PlaneStepper>, u: usize, v: usize) -> (u32, u16) {
    match s {
        Some(s) => {
            let t = tex.sample_fixed(s.level, (s.x >> 16) as i32, (s.y >> 16) as i32);
            (t, r.depth_sample(s.disparity, s.exact_mm, u, v))
        }
        None => (0, 0),
    }
}

/// A per-face offset into the texture tile, so that faces sharing a surface show different
/// parts of it: identical patterns on every wall would be perfect false matches for SLAM.
pub(super) fn texture_offset_m(face: u64, side: bool) -> f64 {
    const SPAN_M: f64 = 97.0; // far beyond any tile period
    (mix64(face.wrapping_mul(2) + side as u64) >> 11) as f64 / (1u64 << 53) as f64 * SPAN_M
}

pub(super) fn shade_mult(factor: f64) -> u32 {
    (factor.clamp(0.0, 1.0) * 256.0).round() as u32
}

/// Brightness of a vertical face running a → b: ambient plus the key light on its normal.
pub(super) fn face_mult(world: &World, a: [f64; 2], b: [f64; 2]) -> u16 {
    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
    let len = (ex * ex + ey * ey).sqrt().max(1e-12);
    let (nx, ny) = (ey / len, -ex / len);
    let l = (LIGHT_DIR[0] * LIGHT_DIR[0] + LIGHT_DIR[1] * LIGHT_DIR[1]).sqrt();
    let lambert = ((nx * LIGHT_DIR[0] + ny * LIGHT_DIR[1]) / l).abs();
    shade_mult(world.light * (AMBIENT + (1.0 - AMBIENT) * lambert)) as u16
}

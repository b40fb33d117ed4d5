//! Painting a texture's level 0 from its kind, seed and parameters: value noise and fBm,
//! the patterns built on them, and the mip chain made from the painted level.

use super::*;

impl MipLevel {
    pub(super) fn from_canvas(c: &Canvas) -> Self {
        let mut level = Self::empty(c.n);
        let q = |v: f32| (v.clamp(0.0, 255.0) + 0.5) as u32;
        for y in 0..c.n {
            for x in 0..c.n {
                let p = c.px[y * c.n + x];
                let i = level.index(x, y);
                level.texels[i] = q(p[0]) | (q(p[1]) << 8) | (q(p[2]) << 16);
            }
        }
        level
    }

    /// 2×2 box filter.
    pub(super) fn downsample(&self) -> Self {
        let n = self.size / 2;
        let mut level = Self::empty(n);
        for y in 0..n {
            for x in 0..n {
                let at = |dx: usize, dy: usize| self.texels[self.index(2 * x + dx, 2 * y + dy)];
                let quad = [at(0, 0), at(1, 0), at(0, 1), at(1, 1)];
                let mut px = 0u32;
                for ch in 0..3 {
                    let sum: u32 = quad.iter().map(|p| (p >> (8 * ch)) & 0xFF).sum();
                    px |= ((sum + 2) / 4) << (8 * ch);
                }
                let i = level.index(x, y);
                level.texels[i] = px;
            }
        }
        level
    }
}

/// A float RGB painting surface that wraps around at its edges (so the result tiles).
pub(super) struct Canvas {
    pub(super) n: usize,
    pub(super) px: Vec<[f32; 3]>,
}

impl Canvas {
    fn new(n: usize, colour: [f32; 3]) -> Self {
        Self { n, px: vec![colour; n * n] }
    }

    fn idx(&self, x: i64, y: i64) -> usize {
        let m = self.n as i64;
        (y.rem_euclid(m) as usize) * self.n + x.rem_euclid(m) as usize
    }

    /// Fills an axis-aligned rectangle (texel units, wrapping) with `colour` blended by `alpha`.
    fn rect(&mut self, x0: f64, y0: f64, w: f64, h: f64, colour: [f32; 3], alpha: f32) {
        let (xa, ya) = (x0.round() as i64, y0.round() as i64);
        let (xb, yb) = ((x0 + w).round() as i64, (y0 + h).round() as i64);
        for y in ya..yb {
            for x in xa..xb {
                let i = self.idx(x, y);
                blend(&mut self.px[i], colour, alpha);
            }
        }
    }

    /// Fills a disc with an anti-aliased one-texel edge.
    fn disc(&mut self, cx: f64, cy: f64, r: f64, colour: [f32; 3]) {
        let (xa, xb) = ((cx - r - 1.0).floor() as i64, (cx + r + 1.0).ceil() as i64);
        let (ya, yb) = ((cy - r - 1.0).floor() as i64, (cy + r + 1.0).ceil() as i64);
        for y in ya..=yb {
            for x in xa..=xb {
                let d = ((x as f64 + 0.5 - cx).powi(2) + (y as f64 + 0.5 - cy).powi(2)).sqrt();
                let cover = (r + 0.5 - d).clamp(0.0, 1.0) as f32;
                if cover > 0.0 {
                    let i = self.idx(x, y);
                    blend(&mut self.px[i], colour, cover);
                }
            }
        }
    }

    /// Fills a triangle (texel units) by half-plane tests at texel centres.
    fn triangle(&mut self, p: [[f64; 2]; 3], colour: [f32; 3]) {
        let xa = p.iter().map(|q| q[0]).fold(f64::MAX, f64::min).floor() as i64;
        let xb = p.iter().map(|q| q[0]).fold(f64::MIN, f64::max).ceil() as i64;
        let ya = p.iter().map(|q| q[1]).fold(f64::MAX, f64::min).floor() as i64;
        let yb = p.iter().map(|q| q[1]).fold(f64::MIN, f64::max).ceil() as i64;
        let edge = |a: [f64; 2], b: [f64; 2], x: f64, y: f64| (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]);
        let area = edge(p[0], p[1], p[2][0], p[2][1]);
        if area.abs() < 1e-9 {
            return;
        }
        for y in ya..yb {
            for x in xa..xb {
                let (fx, fy) = (x as f64 + 0.5, y as f64 + 0.5);
                let w0 = edge(p[1], p[2], fx, fy) * area.signum();
                let w1 = edge(p[2], p[0], fx, fy) * area.signum();
                let w2 = edge(p[0], p[1], fx, fy) * area.signum();
                if w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0 {
                    let i = self.idx(x, y);
                    blend(&mut self.px[i], colour, 1.0);
                }
            }
        }
    }

    /// Adds `amplitude`-scaled fractal value noise (grey) to every texel.
    fn add_noise(&mut self, seed: u64, base_period: usize, octaves: u32, amplitude: f32) {
        for y in 0..self.n {
            for x in 0..self.n {
                let v = fbm(x as f64, y as f64, self.n, base_period, octaves, seed) as f32 - 0.5;
                let p = &mut self.px[y * self.n + x];
                for c in p.iter_mut() {
                    *c += v * 2.0 * amplitude;
                }
            }
        }
    }
}

pub(super) fn blend(dst: &mut [f32; 3], src: [f32; 3], alpha: f32) {
    for c in 0..3 {
        dst[c] += (src[c] - dst[c]) * alpha;
    }
}

pub(super) fn rgb(c: [u8; 3]) -> [f32; 3] {
    [c[0] as f32, c[1] as f32, c[2] as f32]
}

/// Hash of an integer lattice point to [0, 1).
pub(super) fn lattice(seed: u64, ix: i64, iy: i64) -> f64 {
    let h = mix64(seed ^ mix64((ix as u64).wrapping_mul(0x9E37_79B9) ^ ((iy as u64) << 32)));
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Periodic value noise: lattice of `cells` cells across a texture of `n` texels.
pub(super) fn value_noise(x: f64, y: f64, n: usize, cells: usize, seed: u64) -> f64 {
    let cell = n as f64 / cells as f64;
    let (gx, gy) = (x / cell, y / cell);
    let (ix, iy) = (gx.floor() as i64, gy.floor() as i64);
    let (fx, fy) = (gx - ix as f64, gy - iy as f64);
    let smooth = |t: f64| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (smooth(fx), smooth(fy));
    let c = cells as i64;
    let at = |dx: i64, dy: i64| lattice(seed, (ix + dx).rem_euclid(c), (iy + dy).rem_euclid(c));
    let top = at(0, 0) + (at(1, 0) - at(0, 0)) * sx;
    let bottom = at(0, 1) + (at(1, 1) - at(0, 1)) * sx;
    top + (bottom - top) * sy
}

/// Fractal sum of periodic value noise, normalised to [0, 1].
pub(super) fn fbm(x: f64, y: f64, n: usize, base_cells: usize, octaves: u32, seed: u64) -> f64 {
    let mut sum = 0.0;
    let mut norm = 0.0;
    let mut amp = 1.0;
    for o in 0..octaves {
        let cells = (base_cells << o).min(n);
        sum += amp * value_noise(x, y, n, cells, seed.wrapping_add(o as u64 * 0x51_7CC1));
        norm += amp;
        amp *= 0.5;
    }
    sum / norm
}

/// A random saturated-ish colour.
pub(super) fn random_colour(rng: &mut SplitMix64) -> [f32; 3] {
    let palette: [[f32; 3]; 12] = [
        [200.0, 40.0, 40.0],
        [40.0, 90.0, 190.0],
        [240.0, 200.0, 40.0],
        [30.0, 140.0, 70.0],
        [250.0, 250.0, 245.0],
        [25.0, 25.0, 30.0],
        [230.0, 120.0, 30.0],
        [120.0, 50.0, 150.0],
        [90.0, 180.0, 200.0],
        [150.0, 100.0, 60.0],
        [220.0, 150.0, 170.0],
        [110.0, 110.0, 110.0],
    ];
    let base = palette[rng.below(palette.len() as u64) as usize];
    let jitter = rng.uniform(0.8, 1.1) as f32;
    [base[0] * jitter, base[1] * jitter, base[2] * jitter]
}

/// Paints the level-0 texels of a texture.
pub(super) fn paint(p: &TextureParams) -> Canvas {
    let n = TEXTURE_SIZE;
    let mut rng = SplitMix64::derive(p.seed, p.kind as u64);
    let base = rgb(p.colour);
    let texel_m = p.scale_m / n as f64;
    let m = |metres: f64| metres / texel_m; // metres → texels
    let mut c = Canvas::new(n, base);
    match p.kind {
        TextureKind::Plain => {
            // Shading over tens of centimetres: visible to the eye, invisible to FAST.
            let cells = (p.scale_m / 0.4).round().max(1.0) as usize;
            c.add_noise(p.seed, cells, 3, p.noise as f32);
        }
        TextureKind::Concrete => {
            let cells = (p.scale_m / 0.25).round().max(1.0) as usize;
            c.add_noise(p.seed, cells, 5, (p.noise * 4.0) as f32);
        }
        TextureKind::Carpet => {
            c.add_noise(p.seed, n / 8, 3, 28.0);
        }
        TextureKind::Posters => {
            c.add_noise(p.seed, 4, 3, p.noise as f32);
            let count = ((p.scale_m * p.scale_m) * 2.5).round().max(2.0) as usize;
            for _ in 0..count {
                let w = m(rng.uniform(0.25, 0.7));
                let h = m(rng.uniform(0.25, 0.8));
                let (x0, y0) = (rng.uniform(0.0, n as f64), rng.uniform(0.0, n as f64));
                // Frame, paper, then a layout of blocks, stripes or a picture.
                c.rect(x0 - m(0.015), y0 - m(0.015), w + m(0.03), h + m(0.03), [40.0, 36.0, 30.0], 1.0);
                let paper = random_colour(&mut rng);
                c.rect(x0, y0, w, h, paper, 1.0);
                match rng.below(3) {
                    0 => {
                        // text-like lines of dark bars
                        let lines = (h / m(0.04)) as usize;
                        for l in 1..lines.saturating_sub(1) {
                            let mut x = x0 + m(0.02);
                            while x < x0 + w - m(0.05) {
                                let wl = m(rng.uniform(0.02, 0.08));
                                if x + wl > x0 + w - m(0.02) {
                                    break;
                                }
                                c.rect(x, y0 + l as f64 * m(0.04), wl, m(0.018), [20.0, 20.0, 25.0], 0.9);
                                x += wl + m(0.012);
                            }
                        }
                    }
                    1 => {
                        let k = 2 + rng.below(5) as usize;
                        for s in 0..k {
                            let col = random_colour(&mut rng);
                            c.rect(x0 + s as f64 * w / k as f64, y0, w / (2 * k) as f64, h, col, 1.0);
                        }
                    }
                    _ => {
                        for _ in 0..6 {
                            let col = random_colour(&mut rng);
                            let r = m(rng.uniform(0.02, 0.12));
                            c.disc(x0 + rng.uniform(r, w - r), y0 + rng.uniform(r, h - r), r, col);
                        }
                    }
                }
            }
        }
        TextureKind::Books => {
            let shelf_h = m(0.36);
            let board = m(0.025);
            let mut y = 0.0;
            while y < n as f64 - 1.0 {
                c.rect(0.0, y, n as f64, board, [90.0, 60.0, 35.0], 1.0);
                let mut x = 0.0;
                while x < n as f64 {
                    let w = m(rng.uniform(0.018, 0.06));
                    let gap = rng.below(12) == 0;
                    if !gap {
                        let hb = (shelf_h - board) * rng.uniform(0.6, 0.95);
                        let col = random_colour(&mut rng);
                        c.rect(x, y + board, w, hb, col, 1.0);
                        // a label band on some spines
                        if rng.below(2) == 0 {
                            let lb = random_colour(&mut rng);
                            c.rect(x, y + board + hb * rng.uniform(0.5, 0.8), w, m(0.02), lb, 1.0);
                        }
                    }
                    x += w;
                }
                y += shelf_h;
            }
        }
        TextureKind::Bricks => {
            let (bw, bh, joint) = (m(0.21), m(0.075), m(0.012));
            c.px.iter_mut().for_each(|px| *px = [170.0, 165.0, 155.0]);
            let rows = (n as f64 / bh).round() as usize;
            let cols = (n as f64 / bw).round() as usize;
            let (bw, bh) = (n as f64 / cols as f64, n as f64 / rows as f64);
            for r in 0..rows {
                let offset = if r % 2 == 0 { 0.0 } else { bw / 2.0 };
                for k in 0..cols {
                    let j = rng.uniform(0.75, 1.15) as f32;
                    c.rect(
                        offset + k as f64 * bw,
                        r as f64 * bh,
                        bw - joint,
                        bh - joint,
                        [base[0] * j, base[1] * j, base[2] * j],
                        1.0,
                    );
                }
            }
            c.add_noise(p.seed, 32, 3, 10.0);
        }
        TextureKind::Tiles => {
            let tiles = (p.scale_m / 0.3).round().max(1.0) as usize;
            let t = n as f64 / tiles as f64;
            c.px.iter_mut().for_each(|px| *px = [110.0, 108.0, 100.0]);
            for ty in 0..tiles {
                for tx in 0..tiles {
                    let j = rng.uniform(0.9, 1.05) as f32;
                    c.rect(
                        tx as f64 * t,
                        ty as f64 * t,
                        t - m(0.008),
                        t - m(0.008),
                        [base[0] * j, base[1] * j, base[2] * j],
                        1.0,
                    );
                }
            }
            c.add_noise(p.seed, 16, 3, 6.0);
        }
        TextureKind::Wood => {
            let plank_w = m(0.14);
            let rows = (n as f64 / plank_w).round().max(1.0) as usize;
            let pw = n as f64 / rows as f64;
            for r in 0..rows {
                let j = rng.uniform(0.8, 1.15) as f32;
                let mut x = rng.uniform(0.0, n as f64);
                let len = m(rng.uniform(0.8, 1.6)).min(n as f64);
                for _ in 0..3 {
                    c.rect(x, r as f64 * pw, len, pw - m(0.004), [base[0] * j, base[1] * j, base[2] * j], 1.0);
                    c.rect(x + len - m(0.004), r as f64 * pw, m(0.004), pw, [60.0, 40.0, 25.0], 1.0);
                    x += len;
                }
            }
            // grain: stretched noise along the planks
            for y in 0..n {
                for x in 0..n {
                    let g = value_noise(x as f64, y as f64 * 8.0, n, 8, p.seed ^ 0xABCD) as f32 - 0.5;
                    let px = &mut c.px[y * n + x];
                    for ch in px.iter_mut() {
                        *ch += g * 24.0;
                    }
                }
            }
        }
        TextureKind::Checker => {
            let cells = (p.scale_m / 0.25).round().max(2.0) as usize & !1;
            let t = n / cells.max(2);
            let light = [235.0, 235.0, 230.0];
            for y in 0..n {
                for x in 0..n {
                    if ((x / t) + (y / t)).is_multiple_of(2) {
                        c.px[y * n + x] = light;
                    }
                }
            }
        }
        TextureKind::Abstract => {
            let count = ((p.scale_m * p.scale_m) * 12.0).round().max(6.0) as usize;
            for _ in 0..count {
                let col = random_colour(&mut rng);
                let (x, y) = (rng.uniform(0.0, n as f64), rng.uniform(0.0, n as f64));
                match rng.below(3) {
                    0 => c.disc(x, y, m(rng.uniform(0.04, 0.18)), col),
                    1 => c.rect(x, y, m(rng.uniform(0.05, 0.4)), m(rng.uniform(0.03, 0.25)), col, 1.0),
                    _ => {
                        let s = m(rng.uniform(0.08, 0.3));
                        c.triangle([[x, y], [x + s, y + rng.uniform(0.0, s)], [x + rng.uniform(0.0, s), y + s]], col)
                    }
                }
            }
        }
    }
    c
}

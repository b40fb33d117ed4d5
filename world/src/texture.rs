//! Procedural, tileable surface textures with mipmaps.
//!
//! Every texture is generated from (kind, seed, colour, parameters) alone, so a world file fully
//! determines what the camera sees. Textures tile with a period of `scale_m` metres and are
//! prefiltered into a mip chain: the renderer picks the level whose texels match the pixel
//! footprint, so distant texture detail blurs instead of aliasing into sparkling fake corners
//! that ORB would happily track.

use serde::{Deserialize, Serialize};
use slamnav_util::rng::{SplitMix64, mix64};

/// Level-0 resolution of every generated texture, texels per side (a power of two).
pub const TEXTURE_SIZE: usize = 512;

/// What a surface looks like. `Plain` is the localisation-hostile one: a colour with a barely
/// visible, low-frequency variation that gives ORB's FAST test nothing to fire on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TextureKind {
    /// Uniform paint with slight low-frequency shading.
    Plain,
    /// Mottled grey concrete: weak, blurry blobs (few, unstable features).
    Concrete,
    /// Pinned posters, notices and pictures on a painted wall: many strong corners.
    Posters,
    /// Book shelves: boards with book spines of random width, height and colour.
    Books,
    /// Running-bond brickwork with mortar joints and per-brick colour jitter.
    Bricks,
    /// Square floor or wall tiles with grout lines.
    Tiles,
    /// Wooden floor planks with grain.
    Wood,
    /// Fine-grained carpet: texture that vanishes into flat colour beyond a metre or two.
    Carpet,
    /// A two-colour checkerboard (calibration-target like).
    Checker,
    /// Overlapping discs, bars and triangles in many colours (murals, clutter).
    Abstract,
}

impl TextureKind {
    pub const ALL: [TextureKind; 10] = [
        TextureKind::Plain,
        TextureKind::Concrete,
        TextureKind::Posters,
        TextureKind::Books,
        TextureKind::Bricks,
        TextureKind::Tiles,
        TextureKind::Wood,
        TextureKind::Carpet,
        TextureKind::Checker,
        TextureKind::Abstract,
    ];

    /// True for the kinds that give ORB little or nothing to track.
    pub fn is_plain(self) -> bool {
        matches!(self, TextureKind::Plain | TextureKind::Concrete | TextureKind::Carpet)
    }

    pub fn name(self) -> &'static str {
        match self {
            TextureKind::Plain => "plain",
            TextureKind::Concrete => "concrete",
            TextureKind::Posters => "posters",
            TextureKind::Books => "books",
            TextureKind::Bricks => "bricks",
            TextureKind::Tiles => "tiles",
            TextureKind::Wood => "wood",
            TextureKind::Carpet => "carpet",
            TextureKind::Checker => "checker",
            TextureKind::Abstract => "abstract",
        }
    }

    fn default_colour(self) -> [u8; 3] {
        match self {
            TextureKind::Plain => [206, 202, 194],
            TextureKind::Concrete => [150, 150, 146],
            TextureKind::Posters => [214, 210, 200],
            TextureKind::Books => [120, 84, 52],
            TextureKind::Bricks => [150, 70, 50],
            TextureKind::Tiles => [196, 196, 190],
            TextureKind::Wood => [160, 112, 70],
            TextureKind::Carpet => [96, 100, 118],
            TextureKind::Checker => [30, 30, 30],
            TextureKind::Abstract => [200, 200, 200],
        }
    }
}

/// Everything that determines a texture's texels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TextureParams {
    pub kind: TextureKind,
    pub seed: u64,
    /// Base colour (sRGB 8-bit).
    pub colour: [u8; 3],
    /// Tile period in metres (the texture repeats every `scale_m` along both axes).
    pub scale_m: f64,
    /// Amplitude of the baked-in variation of plain-like kinds, in grey levels.
    pub noise: f64,
}

impl TextureParams {
    pub fn new(kind: TextureKind, seed: u64) -> Self {
        Self { kind, seed, colour: kind.default_colour(), scale_m: 2.0, noise: DEFAULT_PLAIN_NOISE }
    }

    pub fn default_colour(kind: TextureKind) -> [u8; 3] {
        kind.default_colour()
    }
}

/// Default amplitude of a plain surface's shading variation, grey levels (peak).
pub const DEFAULT_PLAIN_NOISE: f64 = 3.0;

/// One mip level: square, power-of-two, texels packed `0x00BBGGRR`, row-major. (A 4×4-tiled
/// layout for the renderer's column walks measured 19 % slower: the renderer is bound by
/// arithmetic, not by texture cache misses.)
#[derive(Debug, Clone)]
struct MipLevel {
    size: usize,
    /// `log2(size)`.
    shift: u32,
    texels: Vec<u32>,
}

impl MipLevel {
    #[inline(always)]
    fn index(&self, x: usize, y: usize) -> usize {
        (y << self.shift) + x
    }

    fn empty(size: usize) -> Self {
        Self { size, shift: size.trailing_zeros(), texels: vec![0; size * size] }
    }
}

/// A generated, mipmapped, tileable texture.
#[derive(Debug, Clone)]
pub struct Texture {
    levels: Vec<MipLevel>,
    /// Per level: texels per metre × 256, for fixed-point coordinates.
    fixed_scale: Vec<f32>,
    /// Texels per metre at level 0.
    texels_per_m: f32,
    params: TextureParams,
}

impl Texture {
    pub fn generate(params: TextureParams) -> Self {
        let canvas = paint(&params);
        let mut levels = vec![MipLevel::from_canvas(&canvas)];
        while levels.last().map(|l| l.size > 1).unwrap_or(false) {
            let next = levels[levels.len() - 1].downsample();
            levels.push(next);
        }
        let texels_per_m = TEXTURE_SIZE as f64 / params.scale_m;
        let fixed_scale = (0..levels.len()).map(|l| (texels_per_m / (1u64 << l) as f64 * 256.0) as f32).collect();
        Self { levels, fixed_scale, texels_per_m: texels_per_m as f32, params }
    }

    pub fn params(&self) -> &TextureParams {
        &self.params
    }

    pub fn level_count(&self) -> usize {
        self.levels.len()
    }

    /// Texels per metre at level 0.
    pub fn texels_per_m(&self) -> f32 {
        self.texels_per_m
    }

    /// The mip level whose texel size best matches a pixel footprint of `footprint_m` metres.
    #[inline]
    pub fn level_for(&self, footprint_m: f32) -> usize {
        let ratio = footprint_m * self.texels_per_m;
        if ratio <= 1.0 {
            return 0;
        }
        // round(log2(ratio)) from the float's exponent and mantissa, without a log call:
        // multiply by √2 and truncate the exponent.
        let bits = (ratio * std::f32::consts::SQRT_2).to_bits();
        let level = ((bits >> 23) & 0xFF) as i32 - 127;
        (level.max(0) as usize).min(self.levels.len() - 1)
    }

    /// Bilinear sample at texture coordinates in metres (wrapping), at a given mip level.
    #[inline(always)]
    pub fn sample(&self, level: usize, u_m: f32, v_m: f32) -> u32 {
        let k = self.fixed_scale[level];
        self.sample_fixed(level, fixed(u_m, k), fixed(v_m, k))
    }

    /// Multiplier from metres to 24.8 fixed-point texel coordinates at `level` (see [`fixed`]).
    #[inline(always)]
    pub fn fixed_scale(&self, level: usize) -> f32 {
        self.fixed_scale[level]
    }

    /// Bilinear sample at 24.8 fixed-point texel coordinates (wrapping).
    #[inline(always)]
    pub fn sample_fixed(&self, level: usize, x: i32, y: i32) -> u32 {
        let lvl = &self.levels[level];
        let mask = lvl.size as i32 - 1;
        let wx = (x & 0xFF) as u32;
        let wy = (y & 0xFF) as u32;
        let x0 = ((x >> 8) & mask) as usize;
        let y0 = ((y >> 8) & mask) as usize;
        let x1 = (x0 + 1) & mask as usize;
        let y1 = (y0 + 1) & mask as usize;
        let t = &lvl.texels;
        let top = lerp_packed(t[lvl.index(x0, y0)], t[lvl.index(x1, y0)], wx);
        let bottom = lerp_packed(t[lvl.index(x0, y1)], t[lvl.index(x1, y1)], wx);
        lerp_packed(top, bottom, wy)
    }

    /// A sampler for one texture column (fixed x), for runs of pixels down a vertical face.
    #[inline(always)]
    pub fn column(&self, level: usize, x: i32) -> ColumnSampler<'_> {
        let lvl = &self.levels[level];
        let mask = lvl.size as i32 - 1;
        let x0 = ((x >> 8) & mask) as usize;
        ColumnSampler {
            texels: &lvl.texels,
            shift: lvl.shift,
            mask,
            x0,
            x1: (x0 + 1) & mask as usize,
            wx: (x & 0xFF) as u32,
            cached_y: i32::MIN,
            h0: 0,
            h1: 0,
        }
    }

    /// This texture with every texel scaled by `mult / 256` (a surface under fixed lighting).
    pub fn shaded(&self, mult: u32) -> Texture {
        let mut t = self.clone();
        for level in &mut t.levels {
            level.texels.iter_mut().for_each(|p| *p = scale_packed(*p, mult));
        }
        t
    }

    /// Mean colour of the whole texture (its 1×1 mip), as 8-bit RGB.
    pub fn mean_colour(&self) -> [u8; 3] {
        let p = self.levels[self.levels.len() - 1].texels[0];
        [(p & 0xFF) as u8, ((p >> 8) & 0xFF) as u8, ((p >> 16) & 0xFF) as u8]
    }

    /// Level-0 texels as RGB8 rows (for previews and tests).
    pub fn level0_rgb(&self) -> (usize, Vec<u8>) {
        let l = &self.levels[0];
        let mut out = Vec::with_capacity(l.texels.len() * 3);
        for y in 0..l.size {
            for x in 0..l.size {
                let p = l.texels[l.index(x, y)];
                out.extend_from_slice(&[(p & 0xFF) as u8, ((p >> 8) & 0xFF) as u8, ((p >> 16) & 0xFF) as u8]);
            }
        }
        (l.size, out)
    }
}

/// Bilinear sampling down one texture column. The horizontal blend of a texel row is the same
/// for every pixel of the run, so it is computed once per texel row and reused while the pixels
/// walk down (or up) the texture — two blends a pixel instead of three, fewer loads.
pub struct ColumnSampler<'t> {
    texels: &'t [u32],
    shift: u32,
    mask: i32,
    x0: usize,
    x1: usize,
    wx: u32,
    cached_y: i32,
    h0: u32,
    h1: u32,
}

impl ColumnSampler<'_> {
    #[inline(always)]
    fn row(&self, y: i32) -> u32 {
        let base = ((y & self.mask) as usize) << self.shift;
        lerp_packed(self.texels[base + self.x0], self.texels[base + self.x1], self.wx)
    }

    /// The sample at 24.8 fixed-point texel row `y`.
    #[inline(always)]
    pub fn sample(&mut self, y: i32) -> u32 {
        let yi = y >> 8;
        if yi != self.cached_y {
            if yi + 1 == self.cached_y {
                self.h1 = self.h0;
                self.h0 = self.row(yi);
            } else if yi - 1 == self.cached_y {
                self.h0 = self.h1;
                self.h1 = self.row(yi + 1);
            } else {
                self.h0 = self.row(yi);
                self.h1 = self.row(yi + 1);
            }
            self.cached_y = yi;
        }
        lerp_packed(self.h0, self.h1, (y & 0xFF) as u32)
    }
}

/// Metres → 24.8 fixed-point texel coordinates, shifted by half a texel so that texel centres
/// sit at integers. `as i32` truncates towards zero, which for negative coordinates is off by at
/// most 1/256 texel — invisible, and it keeps a libm `floor` call out of the per-pixel path.
#[inline(always)]
pub fn fixed(coord_m: f32, fixed_scale: f32) -> i32 {
    (coord_m * fixed_scale - 128.0) as i32
}

/// [`fixed`] for coordinates within ±16 000 texels (e.g. already wrapped into the tile), by
/// the float-mantissa trick — adding 1.5·2²³ leaves the rounded integer in the low mantissa
/// bits — instead of a saturating float → integer conversion. Rounds to nearest.
#[inline(always)]
pub fn fixed_small(coord_m: f32, fixed_scale: f32) -> i32 {
    const MAGIC: f32 = 12_582_912.0; // 1.5 · 2^23
    let x = coord_m * fixed_scale - 128.0;
    debug_assert!(x.abs() < 4_194_304.0, "fixed_small out of range: {x}");
    ((x + MAGIC).to_bits() as i32) - 0x4B40_0000
}

/// Linear interpolation of two packed RGB texels with an 8-bit weight (0 = a, 255 ≈ b), two
/// channels per integer operation: a + (b − a)·w/256 per lane in wrapping arithmetic. A negative
/// lane difference borrows from the lane above, but the borrow only reaches bits that the mask
/// clears, so each channel is within one level of the exact blend (checked exhaustively enough
/// in the tests) at half the multiplies of the two-product form.
#[inline(always)]
pub fn lerp_packed(a: u32, b: u32, w: u32) -> u32 {
    const LANES: u32 = 0x00FF_00FF;
    let (ra, rb) = (a & LANES, b & LANES);
    let (ga, gb) = ((a >> 8) & LANES, (b >> 8) & LANES);
    let r = ((rb.wrapping_sub(ra).wrapping_mul(w) >> 8).wrapping_add(ra)) & LANES;
    let g = ((gb.wrapping_sub(ga).wrapping_mul(w) >> 8).wrapping_add(ga)) & LANES;
    r | (g << 8)
}

/// Scales a packed texel by `m / 256` (m ≤ 256).
#[inline(always)]
pub fn scale_packed(p: u32, m: u32) -> u32 {
    const LANES: u32 = 0x00FF_00FF;
    let rb = ((p & LANES) * m) >> 8;
    let g = (((p >> 8) & LANES) * m) >> 8;
    (rb & LANES) | ((g & LANES) << 8)
}

impl MipLevel {
    fn from_canvas(c: &Canvas) -> Self {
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
    fn downsample(&self) -> Self {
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
struct Canvas {
    n: usize,
    px: Vec<[f32; 3]>,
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

fn blend(dst: &mut [f32; 3], src: [f32; 3], alpha: f32) {
    for c in 0..3 {
        dst[c] += (src[c] - dst[c]) * alpha;
    }
}

fn rgb(c: [u8; 3]) -> [f32; 3] {
    [c[0] as f32, c[1] as f32, c[2] as f32]
}

/// Hash of an integer lattice point to [0, 1).
fn lattice(seed: u64, ix: i64, iy: i64) -> f64 {
    let h = mix64(seed ^ mix64((ix as u64).wrapping_mul(0x9E37_79B9) ^ ((iy as u64) << 32)));
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Periodic value noise: lattice of `cells` cells across a texture of `n` texels.
fn value_noise(x: f64, y: f64, n: usize, cells: usize, seed: u64) -> f64 {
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
fn fbm(x: f64, y: f64, n: usize, base_cells: usize, octaves: u32, seed: u64) -> f64 {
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
fn random_colour(rng: &mut SplitMix64) -> [f32; 3] {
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
fn paint(p: &TextureParams) -> Canvas {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generation_is_deterministic() {
        let p = TextureParams::new(TextureKind::Posters, 9);
        let a = Texture::generate(p).level0_rgb();
        let b = Texture::generate(p).level0_rgb();
        assert_eq!(a, b);
        let other = Texture::generate(TextureParams::new(TextureKind::Posters, 10)).level0_rgb();
        assert_ne!(a, other, "different seeds must give different textures");
    }

    #[test]
    fn mip_chain_ends_at_one_texel_with_mean_colour() {
        let t =
            Texture::generate(TextureParams { colour: [100, 150, 200], ..TextureParams::new(TextureKind::Plain, 1) });
        assert_eq!(t.level_count(), TEXTURE_SIZE.trailing_zeros() as usize + 1);
        let mean = t.mean_colour();
        for (m, want) in mean.iter().zip([100u8, 150, 200]) {
            assert!((*m as i32 - want as i32).abs() <= 3, "mean {mean:?}");
        }
    }

    #[test]
    fn level_selection_follows_footprint() {
        let t = Texture::generate(TextureParams::new(TextureKind::Plain, 1));
        let texel = 1.0 / t.texels_per_m();
        assert_eq!(t.level_for(texel * 0.5), 0);
        assert_eq!(t.level_for(texel), 0);
        assert_eq!(t.level_for(texel * 2.0), 1);
        assert_eq!(t.level_for(texel * 4.2), 2);
        assert_eq!(t.level_for(texel * 1e6), t.level_count() - 1);
    }

    #[test]
    fn packed_lerp_matches_per_channel() {
        let mut rng = SplitMix64::new(11);
        for _ in 0..200_000 {
            let (a, b) = (rng.next_u64() as u32 & 0x00FF_FFFF, rng.next_u64() as u32 & 0x00FF_FFFF);
            let w = rng.below(256) as u32;
            let m = lerp_packed(a, b, w);
            for ch in 0..3 {
                let (x, y) = ((a >> (8 * ch)) & 0xFF, (b >> (8 * ch)) & 0xFF);
                let want = ((x * (256 - w) + y * w) >> 8) as i32;
                let got = ((m >> (8 * ch)) & 0xFF) as i32;
                assert!((got - want).abs() <= 1, "a {a:06x} b {b:06x} w {w} ch {ch}: {got} vs {want}");
            }
            assert_eq!(m >> 24, 0, "nothing leaks above the blue channel");
        }
        let (a, b) = (10 | (200 << 8) | (30 << 16), 250 | (130 << 16));
        assert_eq!(lerp_packed(a, b, 0), a);
        assert_eq!(scale_packed(b, 256), b);
    }

    #[test]
    fn fixed_small_rounds_like_fixed() {
        for &(c, k) in &[(0.0f32, 65536.0f32), (1.234, 65536.0), (-0.77, 32768.0), (2.9, 131072.0), (0.001, 256.0)] {
            let a = fixed(c, k);
            let b = fixed_small(c, k);
            assert!((a - b).abs() <= 1, "{c} {k}: {a} vs {b}");
        }
    }

    #[test]
    fn column_sampler_equals_general_sampler() {
        let t = Texture::generate(TextureParams::new(TextureKind::Books, 4));
        for level in [0, 2, 5] {
            let k = t.fixed_scale(level);
            let x = fixed(0.731, k);
            let mut col = t.column(level, x);
            // down, up and jumping, as runs do
            let ys: Vec<f32> =
                (0..300).map(|i| 1.9 - i as f32 * 0.0031).chain((0..50).map(|i| i as f32 * 0.37)).collect();
            for y in ys {
                let yf = fixed(y, k);
                assert_eq!(col.sample(yf), t.sample_fixed(level, x, yf), "level {level} y {y}");
            }
        }
    }

    #[test]
    fn sampling_wraps_around_the_tile() {
        let t = Texture::generate(TextureParams::new(TextureKind::Abstract, 3));
        let s = t.params().scale_m as f32;
        for &(u, v) in &[(0.1f32, 0.2f32), (0.77, 1.3)] {
            assert_eq!(t.sample(0, u, v), t.sample(0, u + s, v - s));
        }
    }
}

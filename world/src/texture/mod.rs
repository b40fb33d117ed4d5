//! Procedural, tileable surface textures with mipmaps.
//!
//! Every texture is generated from (kind, seed, colour, parameters) alone, so a world file fully
//! determines what the camera sees. Textures tile with a period of `scale_m` metres and are
//! prefiltered into a mip chain: the renderer picks the level whose texels match the pixel
//! footprint, so distant texture detail blurs instead of aliasing into sparkling fake corners
//! that ORB would happily track.

use serde::{Deserialize, Serialize};
use slamnav_util::rng::{SplitMix64, mix64};

mod paint;
mod sample;

use paint::*;
pub use sample::{ColumnSampler, fixed, fixed_small, lerp_packed, scale_packed};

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

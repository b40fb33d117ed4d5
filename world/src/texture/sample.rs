//! Reading a texture fast: fixed-point texel coordinates, a column sampler that steps down
//! one image column at a fixed mip level, and packed-RGB arithmetic.

/// Bilinear sampling down one texture column. The horizontal blend of a texel row is the same
/// for every pixel of the run, so it is computed once per texel row and reused while the pixels
/// walk down (or up) the texture — two blends a pixel instead of three, fewer loads.
pub struct ColumnSampler<'t> {
    pub(super) texels: &'t [u32],
    pub(super) shift: u32,
    pub(super) mask: i32,
    pub(super) x0: usize,
    pub(super) x1: usize,
    pub(super) wx: u32,
    pub(super) cached_y: i32,
    pub(super) h0: u32,
    pub(super) h1: u32,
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

//! 8-bit grey images, the ORB pyramid's resampling and smoothing.

/// A row-major 8-bit grey image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GrayImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

impl GrayImage {
    pub fn new(width: usize, height: usize) -> Self {
        Self { width, height, data: vec![0; width * height] }
    }

    pub fn from_vec(width: usize, height: usize, data: Vec<u8>) -> Option<Self> {
        (data.len() == width * height).then_some(Self { width, height, data })
    }

    #[inline(always)]
    pub fn at(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }

    #[inline(always)]
    pub fn row(&self, y: usize) -> &[u8] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// Resizes `src` into `self` (whose size is the target) by bilinear interpolation with
    /// pixel-centre alignment, as OpenCV's `INTER_LINEAR` does for downscaling by < 2.
    pub fn resize_from(&mut self, src: &GrayImage) {
        let (sw, sh) = (src.width, src.height);
        let (dw, dh) = (self.width, self.height);
        if dw == 0 || dh == 0 {
            return;
        }
        let fx = sw as f32 / dw as f32;
        let fy = sh as f32 / dh as f32;
        // Column taps and weights (8-bit fixed point), computed once per call. The right tap is
        // always the left one + 1: the blended row carries one replicated pixel past its end,
        // so one two-element slice (one bounds check) serves both.
        let xs: Vec<(usize, u32)> = (0..dw)
            .map(|x| {
                let s = ((x as f32 + 0.5) * fx - 0.5).max(0.0);
                let x0 = (s as usize).min(sw - 1);
                (x0, ((s - x0 as f32) * 256.0) as u32)
            })
            .collect();
        // Separable: blend the two source rows element-wise (vectorises), then gather along x
        // from that one blended row.
        let mut blended = vec![0u16; sw + 1];
        for y in 0..dh {
            let s = ((y as f32 + 0.5) * fy - 0.5).max(0.0);
            let y0 = (s as usize).min(sh - 1);
            let y1 = (y0 + 1).min(sh - 1);
            let wy = ((s - y0 as f32) * 256.0) as u16;
            let (r0, r1) = (src.row(y0), src.row(y1));
            for ((b, &a0), &a1) in blended.iter_mut().zip(r0).zip(r1) {
                *b = a0 as u16 * (256 - wy) + a1 as u16 * wy;
            }
            blended[sw] = blended[sw - 1];
            let out = &mut self.data[y * dw..(y + 1) * dw];
            for (o, &(x0, wx)) in out.iter_mut().zip(&xs) {
                let pair = &blended[x0..x0 + 2];
                // a·(256 − w) + b·w with one multiplication
                let (a, b) = (pair[0] as i32, pair[1] as i32);
                let v = (a << 8) + (b - a) * wx as i32;
                *o = ((v + (1 << 15)) >> 16) as u8;
            }
        }
    }

    /// 7×7 Gaussian blur with σ = 2 (ORB's descriptor smoothing), separable, borders replicated.
    /// `tmp` is scratch of the same size, kept by the caller to avoid allocation.
    pub fn gaussian_blur_into(&self, tmp: &mut Vec<u16>, out: &mut GrayImage) {
        self.gaussian_blur_rows_into(0, self.height, tmp, out)
    }

    /// As [`Self::gaussian_blur_into`], but only output rows `y0..y1` are computed (the rest
    /// of `out` is left as it was): descriptors only read rows near their keypoints.
    pub fn gaussian_blur_rows_into(&self, y0: usize, y1: usize, tmp: &mut Vec<u16>, out: &mut GrayImage) {
        // exp(−x²/8) for x = −3..3 in 8-bit fixed point, summing to 256.
        const K: [u16; 7] = [18, 34, 49, 54, 49, 34, 18];
        let (w, h) = (self.width, self.height);
        let y1 = y1.min(h);
        let y0 = y0.min(y1);
        out.width = w;
        out.height = h;
        out.data.resize(w * h, 0);
        tmp.resize(w * h, 0);
        if w < 7 || h < 7 {
            out.data.copy_from_slice(&self.data);
            return;
        }
        // Horizontal pass, rounded back to 8 bits; the interior vectorises.
        for y in y0.saturating_sub(3)..(y1 + 3).min(h) {
            let src = self.row(y);
            let dst = &mut tmp[y * w..(y + 1) * w];
            for x in 0..3 {
                dst[x] = (tap(src, x as isize, &K) + 128) >> 8;
                dst[w - 1 - x] = (tap(src, (w - 1 - x) as isize, &K) + 128) >> 8;
            }
            for (x, d) in dst.iter_mut().enumerate().take(w - 3).skip(3) {
                let s = &src[x - 3..x + 4];
                let acc = K[0] * s[0] as u16
                    + K[1] * s[1] as u16
                    + K[2] * s[2] as u16
                    + K[3] * s[3] as u16
                    + K[4] * s[4] as u16
                    + K[5] * s[5] as u16
                    + K[6] * s[6] as u16;
                *d = (acc + 128) >> 8;
            }
        }
        // Vertical pass: seven rows combined element-wise in 16-bit lanes (≤ 256 · 255).
        for y in y0..y1 {
            let rows: [&[u16]; 7] = std::array::from_fn(|k| {
                let yy = (y as isize + k as isize - 3).clamp(0, h as isize - 1) as usize;
                &tmp[yy * w..(yy + 1) * w]
            });
            let dst = &mut out.data[y * w..(y + 1) * w];
            for (x, o) in dst.iter_mut().enumerate() {
                let acc = K[0] * rows[0][x]
                    + K[1] * rows[1][x]
                    + K[2] * rows[2][x]
                    + K[3] * rows[3][x]
                    + K[4] * rows[4][x]
                    + K[5] * rows[5][x]
                    + K[6] * rows[6][x];
                *o = ((acc as u32 + 128) >> 8) as u8;
            }
        }
    }
}

fn tap(src: &[u8], x: isize, k: &[u16; 7]) -> u16 {
    let n = src.len() as isize;
    (0..7).map(|i| k[i] * src[(x + i as isize - 3).clamp(0, n - 1) as usize] as u16).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_preserves_constant_and_smooths_a_step() {
        let mut img = GrayImage::new(40, 30);
        img.data.iter_mut().for_each(|p| *p = 100);
        let (mut tmp, mut out) = (Vec::new(), GrayImage::new(0, 0));
        img.gaussian_blur_into(&mut tmp, &mut out);
        assert!(out.data.iter().all(|&p| p == 100));
        for y in 0..30 {
            for x in 20..40 {
                img.data[y * 40 + x] = 200;
            }
        }
        img.gaussian_blur_into(&mut tmp, &mut out);
        let r = out.row(15);
        assert!(r[10] == 100 && r[30] == 200);
        assert!(r[18] > 100 && r[18] < 150 && r[21] > 150 && r[21] < 200, "{:?}", &r[15..25]);
    }

    #[test]
    fn resize_keeps_a_gradient_linear() {
        let mut src = GrayImage::new(120, 10);
        for y in 0..10 {
            for x in 0..120 {
                src.data[y * 120 + x] = (x * 2) as u8;
            }
        }
        let mut dst = GrayImage::new(100, 8);
        dst.resize_from(&src);
        for x in 5..95 {
            let want = ((x as f32 + 0.5) * 1.2 - 0.5) * 2.0;
            assert!((dst.at(x, 4) as f32 - want).abs() <= 1.0, "x {x}: {} vs {want}", dst.at(x, 4));
        }
    }

    /// The separable resize (blended rows, one padded gather) is bit-identical to the plain
    /// two-tap definition.
    #[test]
    fn resize_equals_the_two_tap_definition() {
        let mut seed = 12345u64;
        for (sw, sh, dw, dh) in [(640, 480, 533, 400), (533, 400, 444, 333), (31, 17, 26, 14), (9, 9, 8, 8)] {
            let data: Vec<u8> = (0..sw * sh)
                .map(|_| {
                    seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    (seed >> 56) as u8
                })
                .collect();
            let src = GrayImage::from_vec(sw, sh, data).unwrap();
            let mut fast = GrayImage::new(dw, dh);
            fast.resize_from(&src);
            let (fx, fy) = (sw as f32 / dw as f32, sh as f32 / dh as f32);
            for y in 0..dh {
                let s = ((y as f32 + 0.5) * fy - 0.5).max(0.0);
                let y0 = (s as usize).min(sh - 1);
                let y1 = (y0 + 1).min(sh - 1);
                let wy = ((s - y0 as f32) * 256.0) as u32;
                for x in 0..dw {
                    let s = ((x as f32 + 0.5) * fx - 0.5).max(0.0);
                    let x0 = (s as usize).min(sw - 1);
                    let x1 = (x0 + 1).min(sw - 1);
                    let wx = ((s - x0 as f32) * 256.0) as u32;
                    let col = |x: usize| src.at(x, y0) as u32 * (256 - wy) + src.at(x, y1) as u32 * wy;
                    let v = col(x0) * (256 - wx) + col(x1) * wx;
                    assert_eq!(fast.at(x, y), ((v + (1 << 15)) >> 16) as u8, "{sw}x{sh} -> {dw}x{dh} at ({x}, {y})");
                }
            }
        }
    }
}

//! FAST-9 corner detection (Rosten & Drummond): a pixel is a corner when 9 contiguous pixels of
//! the 16 on a radius-3 circle are all brighter than it by more than a threshold, or all darker.

use crate::image::GrayImage;
use wide::u8x16;

/// The radius-3 Bresenham circle, clockwise from the top.
pub const CIRCLE: [(i32, i32); 16] = [
    (0, -3),
    (1, -3),
    (2, -2),
    (3, -1),
    (3, 0),
    (3, 1),
    (2, 2),
    (1, 3),
    (0, 3),
    (-1, 3),
    (-2, 2),
    (-3, 1),
    (-3, 0),
    (-3, -1),
    (-2, -2),
    (-1, -3),
];

/// Pixels tested per SIMD step.
const LANES: usize = 16;

/// A detected corner in level coordinates; `score` is its strength: the largest threshold at
/// which it is still a corner (so it is a corner at threshold t iff `score > t`... and ≥ t+1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Corner {
    pub x: u16,
    pub y: u16,
    pub score: u8,
}

/// True when the circular 16-bit mask has a run of at least 9 set bits.
#[inline(always)]
fn has_arc(bits: u32) -> bool {
    let mut m = bits | (bits << 16);
    // After k steps, bit i is set iff bits i..i+2^k... are all set; 1+1+2+4+1 shifts cover 9.
    m &= m >> 1; // runs of 2
    m &= m >> 2; // runs of 4
    m &= m >> 4; // runs of 8
    m &= m >> 1; // runs of 9
    m != 0
}

/// Circle samples around (x, y).
#[inline(always)]
fn ring(img: &GrayImage, x: usize, y: usize) -> [i16; 16] {
    let w = img.width as isize;
    let base = (y * img.width + x) as isize;
    std::array::from_fn(|i| {
        let (dx, dy) = CIRCLE[i];
        img.data[(base + dy as isize * w + dx as isize) as usize] as i16
    })
}

/// Bright and dark bit masks of the ring at threshold t.
#[inline(always)]
fn masks(p: &[i16; 16], c: i16, t: i16) -> (u32, u32) {
    let (mut b, mut d) = (0u32, 0u32);
    for (i, &v) in p.iter().enumerate() {
        b |= ((v > c + t) as u32) << i;
        d |= ((v < c - t) as u32) << i;
    }
    (b, d)
}

/// The corner strength: the largest t for which (x, y) is a FAST-9 corner, 0 if none.
pub fn strength(img: &GrayImage, x: usize, y: usize) -> u8 {
    let p = ring(img, x, y);
    let c = img.at(x, y) as i16;
    // Differences on the doubled circle; the weakest difference of every 9-arc by a min-tree
    // (2, 4, 8, then 9 wide), for the brighter (d) and the darker (−d) side at once.
    let d: [i16; 32] = std::array::from_fn(|i| p[i & 15] - c);
    let n: [i16; 32] = std::array::from_fn(|i| c - p[i & 15]);
    let arc_min = |v: &[i16; 32]| -> i16 {
        let m2: [i16; 31] = std::array::from_fn(|i| v[i].min(v[i + 1]));
        let m4: [i16; 29] = std::array::from_fn(|i| m2[i].min(m2[i + 2]));
        let m8: [i16; 25] = std::array::from_fn(|i| m4[i].min(m4[i + 4]));
        (0..16).map(|i| m8[i].min(v[i + 8])).max().unwrap_or(0)
    };
    let best = arc_min(&d).max(arc_min(&n));
    // Corner at t iff every difference exceeds t, i.e. t < best.
    (best - 1).clamp(0, 255) as u8
}

/// Lanes whose 16 ring masks contain 9 consecutive set entries (circularly): AND-trees of
/// widths 2, 4, 8 and 9, OR-ed over the 16 starting points.
#[inline(always)]
fn arc9(m: &[u8x16; 16]) -> u8x16 {
    let m2: [u8x16; 16] = std::array::from_fn(|i| m[i] & m[(i + 1) & 15]);
    let m4: [u8x16; 16] = std::array::from_fn(|i| m2[i] & m2[(i + 2) & 15]);
    let m8: [u8x16; 16] = std::array::from_fn(|i| m4[i] & m4[(i + 4) & 15]);
    (0..16).fold(u8x16::splat(0), |acc, i| acc | (m8[i] & m[(i + 8) & 15]))
}

/// Appends the FAST-9 corners at `threshold` in the window [x0, x1) × [y0, y1) (clamped to a
/// 3-pixel border), in raster order. No non-maximum suppression.
pub fn detect(img: &GrayImage, window: [usize; 4], threshold: u8, out: &mut Vec<Corner>) {
    let [x0, x1, y0, y1] = window;
    let (w, h) = (img.width, img.height);
    let x0 = x0.max(3);
    let x1 = x1.min(w.saturating_sub(3));
    let y0 = y0.max(3);
    let y1 = y1.min(h.saturating_sub(3));
    if x0 >= x1 || y0 >= y1 {
        return;
    }
    let t = u8x16::splat(threshold);
    let zero = u8x16::splat(0);
    let load = |row: &[u8], x: usize| -> u8x16 {
        let mut a = [0u8; LANES];
        a.copy_from_slice(&row[x..x + LANES]);
        u8x16::new(a)
    };
    for y in y0..y1 {
        let (up, mid, down) = (img.row(y - 3), img.row(y), img.row(y + 3));
        let mut x = x0;
        while x < x1 {
            let n = LANES.min(x1 - x);
            // A short tail is handled by one more full block ending at x1, with the lanes
            // already processed masked off, so narrow windows (30-px cells) stay in SIMD.
            let (bx, skip) = if n == LANES {
                (x, 0)
            } else if x1 >= LANES + 3 {
                (x1 - LANES, LANES - n)
            } else {
                (x, usize::MAX)
            };
            // Compass test on 16 pixels at once: a 9-arc always covers two neighbouring
            // compass points (0/4/8/12), so both must be brighter, or both darker. Survivors
            // get the full 16-point arc test, still 16 pixels at a time.
            if skip != usize::MAX && bx + 3 + LANES <= w {
                let c = load(mid, bx);
                let hi = c.saturating_add(t);
                let lo = c.saturating_sub(t);
                let brighter = |p: u8x16| !p.saturating_sub(hi).cmp_eq(zero);
                let darker = |p: u8x16| !lo.saturating_sub(p).cmp_eq(zero);
                let pts = [load(up, bx), load(mid, bx + 3), load(down, bx), load(mid, bx - 3)];
                let pair = |m: [u8x16; 4]| (m[0] & m[1]) | (m[1] & m[2]) | (m[2] & m[3]) | (m[3] & m[0]);
                let quick = pair(pts.map(brighter)) | pair(pts.map(darker));
                let lanes = (0xFFFF_u32 << skip) & 0xFFFF;
                if quick.move_mask() as u32 & lanes != 0 {
                    let ring: [u8x16; 16] = std::array::from_fn(|i| {
                        let (dx, dy) = CIRCLE[i];
                        load(img.row((y as i32 + dy) as usize), (bx as i32 + dx) as usize)
                    });
                    let full = (arc9(&ring.map(brighter)) | arc9(&ring.map(darker))) & quick;
                    let mut bits = full.move_mask() as u32 & lanes;
                    while bits != 0 {
                        let xx = bx + bits.trailing_zeros() as usize;
                        bits &= bits - 1;
                        out.push(Corner { x: xx as u16, y: y as u16, score: strength(img, xx, y) });
                    }
                }
            } else {
                for (xx, &c) in mid.iter().enumerate().skip(x).take(n) {
                    let p = ring(img, xx, y);
                    let (b, d) = masks(&p, c as i16, threshold as i16);
                    if has_arc(b) || has_arc(d) {
                        out.push(Corner { x: xx as u16, y: y as u16, score: strength(img, xx, y) });
                    }
                }
            }
            x += n;
        }
    }
}

/// Keeps corners whose score is the strict maximum of their 3×3 neighbourhood among corners
/// (ties broken in raster order, so exactly one of two equal neighbours survives).
/// `scores` is a scratch map of the image size, all zero on entry and on exit.
pub fn nonmax_suppress(corners: &mut Vec<Corner>, width: usize, scores: &mut [u16]) {
    let mut keep = Vec::new();
    nonmax_suppress_with(corners, width, scores, &mut keep);
}

/// [`nonmax_suppress`] with a caller-owned flag buffer (no allocation once it has grown).
pub fn nonmax_suppress_with(corners: &mut Vec<Corner>, width: usize, scores: &mut [u16], keep: &mut Vec<bool>) {
    // Score + 1 so that 0 means "no corner".
    for c in corners.iter() {
        scores[c.y as usize * width + c.x as usize] = c.score as u16 + 1;
    }
    keep.clear();
    keep.extend(corners.iter().map(|c| {
        let (x, y) = (c.x as usize, c.y as usize);
        let s = c.score as u16 + 1;
        for dy in 0..3 {
            for dx in 0..3 {
                if dx == 1 && dy == 1 {
                    continue;
                }
                let n = scores[(y + dy - 1) * width + x + dx - 1];
                // earlier neighbours (raster order) win ties
                let earlier = dy == 0 || (dy == 1 && dx == 0);
                if n > s || (n == s && earlier) {
                    return false;
                }
            }
        }
        true
    }));
    for c in corners.iter() {
        scores[c.y as usize * width + c.x as usize] = 0;
    }
    let mut k = keep.iter();
    corners.retain(|_| *k.next().unwrap_or(&false));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bright square on a dark background: FAST fires at its four corners only.
    #[test]
    fn fires_on_square_corners_not_edges() {
        let mut img = GrayImage::new(64, 64);
        img.data.iter_mut().for_each(|p| *p = 40);
        for y in 20..44 {
            for x in 20..44 {
                img.data[y * 64 + x] = 200;
            }
        }
        let mut out = Vec::new();
        detect(&img, [0, 64, 0, 64], 20, &mut out);
        let mut scores = vec![0u16; 64 * 64];
        nonmax_suppress(&mut out, 64, &mut scores);
        assert!(scores.iter().all(|&s| s == 0), "scratch left clean");
        assert!(!out.is_empty());
        for c in &out {
            let near = [(20, 20), (43, 20), (20, 43), (43, 43)]
                .iter()
                .any(|&(x, y): &(i32, i32)| (c.x as i32 - x).abs() <= 2 && (c.y as i32 - y).abs() <= 2);
            assert!(near, "corner at ({}, {}) is not at a square corner", c.x, c.y);
        }
        for &(x, y) in &[(20u16, 20u16), (43, 20), (20, 43), (43, 43)] {
            assert!(out.iter().any(|c| (c.x as i32 - x as i32).abs() <= 2 && (c.y as i32 - y as i32).abs() <= 2));
        }
    }

    #[test]
    fn flat_and_noisy_low_contrast_images_have_no_corners() {
        let mut img = GrayImage::new(64, 48);
        for (i, p) in img.data.iter_mut().enumerate() {
            *p = 120 + ((i * 7919) % 5) as u8; // ±2 grey levels
        }
        let mut out = Vec::new();
        detect(&img, [0, 64, 0, 48], 7, &mut out);
        assert!(out.is_empty(), "{} corners on a flat wall", out.len());
    }

    #[test]
    fn simd_path_equals_scalar_definition() {
        let mut img = GrayImage::new(97, 61);
        let mut s = 12345u64;
        for p in img.data.iter_mut() {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            *p = (s >> 56) as u8;
        }
        for t in [7u8, 20, 50] {
            let mut out = Vec::new();
            detect(&img, [0, 97, 0, 61], t, &mut out);
            // narrow windows with short tails must find exactly the same corners
            for (x0, x1) in [(3usize, 33usize), (30, 60), (5, 20), (60, 94), (16, 47)] {
                let mut win = Vec::new();
                detect(&img, [x0, x1, 0, 61], t, &mut win);
                let want: Vec<_> = out.iter().filter(|c| (x0..x1).contains(&(c.x as usize))).copied().collect();
                assert_eq!(win, want, "window {x0}..{x1} at threshold {t}");
            }
            let mut want = Vec::new();
            for y in 3..58 {
                for x in 3..94 {
                    let p = ring(&img, x, y);
                    let (b, d) = masks(&p, img.at(x, y) as i16, t as i16);
                    if has_arc(b) || has_arc(d) {
                        want.push((x as u16, y as u16));
                    }
                }
            }
            let got: Vec<_> = out.iter().map(|c| (c.x, c.y)).collect();
            assert_eq!(got, want, "threshold {t}");
            // strength is consistent with the threshold test
            for c in &out {
                assert!(c.score >= t, "corner at t={t} with strength {}", c.score);
                let p = ring(&img, c.x as usize, c.y as usize);
                let (b, d) = masks(&p, img.at(c.x as usize, c.y as usize) as i16, c.score as i16 + 1);
                assert!(!(has_arc(b) || has_arc(d)), "strength must be the largest threshold");
            }
        }
    }

    #[test]
    fn arc_detection() {
        assert!(has_arc(0b1_1111_1111));
        assert!(!has_arc(0b1111_1111));
        assert!(has_arc(0b1111_0000_0000_0011_1111 & 0xFFFF | 0xF000)); // wraps around
        assert!(!has_arc(0b0101_0101_0101_0101));
    }
}

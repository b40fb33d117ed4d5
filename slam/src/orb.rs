//! The ORB extractor with ORB-SLAM2's behaviour: an 8-level pyramid at scale 1.2, FAST at
//! threshold 20 per 30-pixel cell with a fallback to 7 where a cell finds nothing, a quadtree
//! that spreads the per-level budget over the image, intensity-centroid orientation and a
//! rotated 256-bit BRIEF descriptor on the Gaussian-smoothed level.
//!
//! The BRIEF test pattern is our own: 256 point pairs drawn from an isotropic Gaussian
//! (σ = patch/5, Calonder et al.'s best sampling) with a fixed seed, clipped to a disk so
//! that any rotation stays inside the patch. Descriptors are therefore not bit-compatible with
//! OpenCV's ORB; matching only ever compares our own descriptors.

use crate::fast::{self, Corner};
use crate::image::GrayImage;
use serde::{Deserialize, Serialize};
use std::collections::BinaryHeap;

/// Radius of the orientation patch (ORB's HALF_PATCH_SIZE), pixels.
pub const HALF_PATCH: i32 = 15;
/// Keypoints keep this far from a level's border (ORB-SLAM2's EDGE_THRESHOLD − 3).
pub const BORDER: usize = 16;
/// Radius containing every rotated BRIEF test point, pixels (< BORDER − 1 for the blur).
const PATTERN_RADIUS: f64 = 13.0;
/// Side of the detection cells, pixels.
const CELL: usize = 30;
/// Orientation bins of the precomputed rotated patterns (a multiple of 4 so that quarter turns
/// map bins onto bins exactly).
const ANGLE_BINS: usize = 32;
/// Seed of the BRIEF pattern; changing it invalidates every stored map.
const PATTERN_SEED: u64 = 0x0B5E_ED00_0000_0001;

/// A 256-bit binary descriptor.
pub type Descriptor = [u64; 4];

/// Hamming distance between two descriptors.
#[inline(always)]
pub fn hamming(a: &Descriptor, b: &Descriptor) -> u32 {
    (a[0] ^ b[0]).count_ones() + (a[1] ^ b[1]).count_ones() + (a[2] ^ b[2]).count_ones() + (a[3] ^ b[3]).count_ones()
}

/// Extractor settings (ORB-SLAM2's defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OrbConfig {
    pub features: usize,
    pub levels: usize,
    pub scale_factor: f32,
    pub fast_threshold: u8,
    pub fast_min_threshold: u8,
}

impl Default for OrbConfig {
    fn default() -> Self {
        Self { features: 1000, levels: 8, scale_factor: 1.2, fast_threshold: 20, fast_min_threshold: 7 }
    }
}

/// A keypoint in level-0 pixel coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeyPoint {
    pub x: f32,
    pub y: f32,
    /// Pyramid level it was detected on.
    pub level: u8,
    /// Orientation, radians (image x axis towards y, i.e. clockwise on screen).
    pub angle: f32,
    /// FAST strength.
    pub response: f32,
}

/// A reusable extractor: pyramid and scratch buffers are allocated once per image size.
pub struct OrbExtractor {
    config: OrbConfig,
    /// Scale of each level relative to level 0 (1.2^i).
    scales: Vec<f32>,
    budgets: Vec<usize>,
    pyramid: Vec<GrayImage>,
    blurred: GrayImage,
    blur_tmp: Vec<u16>,
    scores: Vec<u16>,
    corners: Vec<Corner>,
    nms_keep: Vec<bool>,
    /// Half-widths of the circular orientation patch per row offset.
    umax: Vec<i32>,
    /// The pattern rotated to the centre of each orientation bin, as (dx, dy) offsets.
    rotated: Vec<[[(i8, i8); 2]; 256]>,
    /// Per pyramid level: the width the offsets were computed for, and the rotated patterns
    /// as pixel offsets in an image of that width.
    offsets: Vec<(usize, Vec<[[i32; 2]; 256]>)>,
}

impl OrbExtractor {
    pub fn new(config: OrbConfig) -> Self {
        let levels = config.levels.max(1);
        let scales: Vec<f32> = (0..levels).map(|i| config.scale_factor.powi(i as i32)).collect();
        // Geometric budget: n·(1−1/s)/(1−(1/s)^L) at level 0, shrinking by 1/s per level.
        let inv = 1.0 / config.scale_factor as f64;
        let mut per = config.features as f64 * (1.0 - inv) / (1.0 - inv.powi(levels as i32));
        let mut budgets = Vec::with_capacity(levels);
        let mut sum = 0;
        for _ in 0..levels.saturating_sub(1) {
            let n = per.round() as usize;
            budgets.push(n);
            sum += n;
            per *= inv;
        }
        budgets.push(config.features.saturating_sub(sum));
        let umax =
            (0..=HALF_PATCH).map(|v| (((HALF_PATCH * HALF_PATCH - v * v) as f64).sqrt()).floor() as i32).collect();
        Self {
            config,
            scales,
            budgets,
            pyramid: Vec::new(),
            blurred: GrayImage::new(0, 0),
            blur_tmp: Vec::new(),
            scores: Vec::new(),
            corners: Vec::new(),
            nms_keep: Vec::new(),
            umax,
            rotated: rotate_pattern(&brief_pattern()),
            offsets: Vec::new(),
        }
    }

    pub fn config(&self) -> &OrbConfig {
        &self.config
    }

    /// Scale factor of each pyramid level relative to level 0.
    pub fn scales(&self) -> &[f32] {
        &self.scales
    }

    /// Features the extractor aims for on each level.
    pub fn budgets(&self) -> &[usize] {
        &self.budgets
    }

    fn build_pyramid(&mut self, image: &GrayImage) {
        let levels = self.scales.len();
        if self.pyramid.len() != levels
            || self.pyramid[0].width != image.width
            || self.pyramid[0].height != image.height
        {
            self.pyramid = self
                .scales
                .iter()
                .map(|s| {
                    GrayImage::new(
                        (image.width as f32 / s).round() as usize,
                        (image.height as f32 / s).round() as usize,
                    )
                })
                .collect();
        }
        self.pyramid[0].data.copy_from_slice(&image.data);
        for i in 1..levels {
            let (lo, hi) = self.pyramid.split_at_mut(i);
            hi[0].resize_from(&lo[i - 1]);
        }
    }

    /// Extracts keypoints and descriptors (appended to the output vectors, which are cleared).
    pub fn extract(&mut self, image: &GrayImage, keypoints: &mut Vec<KeyPoint>, descriptors: &mut Vec<Descriptor>) {
        keypoints.clear();
        descriptors.clear();
        if image.width < 2 * BORDER + 8 || image.height < 2 * BORDER + 8 {
            return;
        }
        self.build_pyramid(image);
        let mut level_kps: Vec<Corner> = Vec::new();
        for level in 0..self.scales.len() {
            let img = &self.pyramid[level];
            if img.width < 2 * BORDER + 8 || img.height < 2 * BORDER + 8 {
                continue;
            }
            self.detect_level(level, &mut level_kps);
            let img = &self.pyramid[level];
            let selected = distribute_quadtree(&level_kps, self.budgets[level], img.width, img.height);
            self.blurred.width = 0;
            // Only the rows the descriptors will read (keypoint rows ± the pattern radius).
            let (ymin, ymax) =
                selected.iter().fold((usize::MAX, 0), |(a, b), c| (a.min(c.y as usize), b.max(c.y as usize)));
            let margin = PATTERN_RADIUS as usize + 1;
            img.gaussian_blur_rows_into(
                ymin.saturating_sub(margin),
                ymax + margin + 1,
                &mut self.blur_tmp,
                &mut self.blurred,
            );
            self.prepare_offsets(level, self.blurred.width);
            let img = &self.pyramid[level];
            let scale = self.scales[level];
            for c in selected {
                let angle = ic_angle(img, c.x as i32, c.y as i32, &self.umax);
                let bin = angle_bin(angle);
                descriptors.push(describe(&self.blurred, c.x as usize, c.y as usize, &self.offsets[level].1[bin]));
                // Level pixel centres map to level 0 with the resize's centre alignment.
                keypoints.push(KeyPoint {
                    x: (c.x as f32 + 0.5) * scale - 0.5,
                    y: (c.y as f32 + 0.5) * scale - 0.5,
                    level: level as u8,
                    angle,
                    response: c.score as f32,
                });
            }
        }
    }

    /// The rotated patterns as pixel offsets for `level`'s width, computed once per level and
    /// image size (each level has its own width; recomputing them per level and frame cost
    /// ≈ 3 % of an extraction).
    fn prepare_offsets(&mut self, level: usize, width: usize) {
        if self.offsets.len() != self.scales.len() {
            self.offsets = vec![(0, Vec::new()); self.scales.len()];
        }
        let (cached_width, offsets) = &mut self.offsets[level];
        if *cached_width == width && !offsets.is_empty() {
            return;
        }
        let w = width as i32;
        *offsets = self
            .rotated
            .iter()
            .map(|pat| std::array::from_fn(|i| pat[i].map(|(dx, dy)| dy as i32 * w + dx as i32)))
            .collect();
        *cached_width = width;
    }

    /// FAST at the high threshold everywhere, then at the low threshold in cells that found
    /// nothing; non-maximum suppression within each pass.
    fn detect_level(&mut self, level: usize, out: &mut Vec<Corner>) {
        let img = &self.pyramid[level];
        let (w, h) = (img.width, img.height);
        self.scores.resize(w * h, 0);
        out.clear();
        let (x0, x1, y0, y1) = (BORDER, w - BORDER, BORDER, h - BORDER);
        fast::detect(img, [x0, x1, y0, y1], self.config.fast_threshold, out);
        fast::nonmax_suppress_with(out, w, &mut self.scores, &mut self.nms_keep);
        let cols = ((x1 - x0) / CELL).max(1);
        let rows = ((y1 - y0) / CELL).max(1);
        let (cw, ch) = ((x1 - x0).div_ceil(cols), (y1 - y0).div_ceil(rows));
        let mut occupied = vec![false; cols * rows];
        for c in out.iter() {
            let cx = ((c.x as usize - x0) / cw).min(cols - 1);
            let cy = ((c.y as usize - y0) / ch).min(rows - 1);
            occupied[cy * cols + cx] = true;
        }
        for cy in 0..rows {
            for cx in 0..cols {
                if occupied[cy * cols + cx] {
                    continue;
                }
                let wx0 = x0 + cx * cw;
                let wy0 = y0 + cy * ch;
                let wx1 = (wx0 + cw).min(x1);
                let wy1 = (wy0 + ch).min(y1);
                self.corners.clear();
                fast::detect(img, [wx0, wx1, wy0, wy1], self.config.fast_min_threshold, &mut self.corners);
                fast::nonmax_suppress_with(&mut self.corners, w, &mut self.scores, &mut self.nms_keep);
                out.extend_from_slice(&self.corners);
            }
        }
    }
}

/// Intensity-centroid orientation over a radius-15 disk.
///
/// Row pairs ±v are read as slices so that the inner sums run without bounds checks and
/// vectorise (this runs for every kept keypoint: ≈ 700 pixels each, 1000 times a frame).
fn ic_angle(img: &GrayImage, x: i32, y: i32, umax: &[i32]) -> f32 {
    let (x, y, w) = (x as usize, y as usize, img.width);
    let hp = HALF_PATCH as usize;
    let row = |yy: usize, d: usize| &img.data[yy * w + x - d..=yy * w + x + d];
    let mut m10: i32 = row(y, hp).iter().zip(-HALF_PATCH..).map(|(&p, u)| u * p as i32).sum();
    let mut m01 = 0i32;
    for (v, &d) in umax.iter().enumerate().take(hp + 1).skip(1) {
        let d = d as usize;
        let (plus, minus) = (row(y + v, d), row(y - v, d));
        let (mut vsum, mut moment) = (0i32, 0i32);
        for ((&p, &m), u) in plus.iter().zip(minus).zip(-(d as i32)..) {
            vsum += p as i32 - m as i32;
            moment += u * (p as i32 + m as i32);
        }
        m10 += moment;
        m01 += v as i32 * vsum;
    }
    (m01 as f32).atan2(m10 as f32)
}

/// The orientation bin whose centre is nearest to `angle`.
fn angle_bin(angle: f32) -> usize {
    let t = angle.rem_euclid(std::f32::consts::TAU) / std::f32::consts::TAU * ANGLE_BINS as f32;
    (t + 0.5) as usize % ANGLE_BINS
}

/// Rotated BRIEF on the smoothed level, with the pattern of the keypoint's orientation bin.
fn describe(img: &GrayImage, x: usize, y: usize, offsets: &[[i32; 2]; 256]) -> Descriptor {
    let centre = (y * img.width + x) as i32;
    let px = |o: i32| img.data[(centre + o) as usize];
    let mut d = [0u64; 4];
    for (i, pair) in offsets.iter().enumerate() {
        d[i / 64] |= ((px(pair[0]) < px(pair[1])) as u64) << (i % 64);
    }
    d
}

/// The pattern rotated to each bin's centre angle, rounded to whole pixels. Bins are 11.25°
/// wide: the rounding of a rotated point moves it by ≤ 0.7 px, less than the σ = 2 smoothing.
fn rotate_pattern(pattern: &[[(i8, i8); 2]]) -> Vec<[[(i8, i8); 2]; 256]> {
    (0..ANGLE_BINS)
        .map(|b| {
            let a = b as f64 / ANGLE_BINS as f64 * std::f64::consts::TAU;
            let (s, c) = a.sin_cos();
            let rot = |(x, y): (i8, i8)| {
                let (x, y) = (x as f64, y as f64);
                ((x * c - y * s).round() as i8, (x * s + y * c).round() as i8)
            };
            std::array::from_fn(|i| [rot(pattern[i][0]), rot(pattern[i][1])])
        })
        .collect()
}

/// 256 test pairs, Gaussian (σ = 31/5 px) around the keypoint, inside the pattern disk.
fn brief_pattern() -> Vec<[(i8, i8); 2]> {
    let mut rng = slamnav_util::rng::SplitMix64::new(PATTERN_SEED);
    let sigma = 31.0 / 5.0;
    let mut point = || loop {
        let (x, y) = (rng.normal() * sigma, rng.normal() * sigma);
        let (xi, yi) = (x.round(), y.round());
        if (xi * xi + yi * yi).sqrt() <= PATTERN_RADIUS {
            return (xi as i8, yi as i8);
        }
    };
    let mut pairs = Vec::with_capacity(256);
    while pairs.len() < 256 {
        let (a, b) = (point(), point());
        if a != b {
            pairs.push([a, b]);
        }
    }
    pairs
}

/// A node of the quadtree: a rectangle and the corners inside it.
struct Node {
    x0: f32,
    y0: f32,
    x1: f32,
    y1: f32,
    items: Vec<Corner>,
}

impl PartialEq for Node {
    fn eq(&self, other: &Self) -> bool {
        self.items.len() == other.items.len()
    }
}
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Node {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.items.len().cmp(&other.items.len())
    }
}

/// Spreads `target` keypoints over the image: split the most crowded quadtree node into four
/// until there are `target` non-empty nodes (or none can split), then keep each node's
/// strongest corner. Dense texture gets subdivided finely; isolated corners survive.
fn distribute_quadtree(corners: &[Corner], target: usize, width: usize, height: usize) -> Vec<Corner> {
    if corners.is_empty() || target == 0 {
        return Vec::new();
    }
    if corners.len() <= target {
        return corners.to_vec();
    }
    // Initial square-ish nodes across the width, as ORB-SLAM2 does for wide images.
    let (x0, x1, y0, y1) = (BORDER as f32, (width - BORDER) as f32, BORDER as f32, (height - BORDER) as f32);
    let n_ini = ((x1 - x0) / (y1 - y0)).round().max(1.0) as usize;
    let step = (x1 - x0) / n_ini as f32;
    let mut heap = BinaryHeap::new();
    let mut singles: Vec<Node> = Vec::new();
    for i in 0..n_ini {
        let (a, b) = (x0 + i as f32 * step, x0 + (i + 1) as f32 * step);
        let items: Vec<Corner> = corners
            .iter()
            .filter(|c| {
                let x = c.x as f32;
                x >= a && (x < b || i == n_ini - 1)
            })
            .copied()
            .collect();
        if !items.is_empty() {
            heap.push(Node { x0: a, y0, x1: b, y1, items });
        }
    }
    while heap.len() + singles.len() < target {
        let Some(node) = heap.pop() else { break };
        if node.items.len() == 1 || (node.x1 - node.x0) < 1.0 {
            singles.push(node);
            continue;
        }
        let (mx, my) = ((node.x0 + node.x1) / 2.0, (node.y0 + node.y1) / 2.0);
        let mut quads: [Vec<Corner>; 4] = Default::default();
        for c in node.items {
            let q = (c.x as f32 >= mx) as usize + 2 * (c.y as f32 >= my) as usize;
            quads[q].push(c);
        }
        let rects = [
            (node.x0, node.y0, mx, my),
            (mx, node.y0, node.x1, my),
            (node.x0, my, mx, node.y1),
            (mx, my, node.x1, node.y1),
        ];
        for (items, r) in quads.into_iter().zip(rects) {
            if !items.is_empty() {
                heap.push(Node { x0: r.0, y0: r.1, x1: r.2, y1: r.3, items });
            }
        }
    }
    let mut best: Vec<Corner> = heap
        .into_iter()
        .chain(singles)
        .filter_map(|n| n.items.into_iter().max_by_key(|c| (c.score, std::cmp::Reverse((c.y, c.x)))))
        .collect();
    // Splitting can overshoot by up to three nodes: keep the strongest.
    best.sort_by_key(|c| (std::cmp::Reverse(c.score), c.y, c.x));
    best.truncate(target);
    best.sort_by_key(|c| (c.y, c.x));
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn textured(width: usize, height: usize, seed: u64) -> GrayImage {
        // Random rectangles: plenty of corners at every scale.
        let mut img = GrayImage::new(width, height);
        img.data.iter_mut().for_each(|p| *p = 128);
        let mut rng = slamnav_util::rng::SplitMix64::new(seed);
        for _ in 0..400 {
            let (x, y) = (rng.below(width as u64) as usize, rng.below(height as u64) as usize);
            let (w, h) = (4 + rng.below(40) as usize, 4 + rng.below(40) as usize);
            let v = rng.below(256) as u8;
            for yy in y..(y + h).min(height) {
                for xx in x..(x + w).min(width) {
                    img.data[yy * width + xx] = v;
                }
            }
        }
        img
    }

    #[test]
    fn budgets_follow_the_geometric_rule() {
        let ex = OrbExtractor::new(OrbConfig::default());
        let b = ex.budgets();
        assert_eq!(b.len(), 8);
        assert_eq!(b.iter().sum::<usize>(), 1000);
        assert_eq!(b[0], 217, "1000·(1−1/1.2)/(1−1.2⁻⁸) ≈ 217");
        for i in 1..7 {
            assert!(b[i] < b[i - 1]);
        }
    }

    #[test]
    fn extracts_about_the_budget_spread_over_the_image() {
        let img = textured(640, 480, 1);
        let mut ex = OrbExtractor::new(OrbConfig::default());
        let (mut kps, mut desc) = (Vec::new(), Vec::new());
        ex.extract(&img, &mut kps, &mut desc);
        assert_eq!(kps.len(), desc.len());
        assert!(kps.len() > 900 && kps.len() <= 1000, "{} keypoints", kps.len());
        // spread: every quarter of the image holds at least 10 %
        let mut quarters = [0usize; 4];
        for k in &kps {
            quarters[(k.x >= 320.0) as usize + 2 * (k.y >= 240.0) as usize] += 1;
        }
        assert!(quarters.iter().all(|&q| q > kps.len() / 10), "{quarters:?}");
        assert!(kps.iter().all(|k| k.x >= 15.0 && k.x < 625.0 && k.y >= 15.0 && k.y < 465.0));
        let levels: std::collections::BTreeSet<u8> = kps.iter().map(|k| k.level).collect();
        assert_eq!(levels.len(), 8, "every level contributes");
    }

    #[test]
    fn deterministic() {
        let img = textured(320, 240, 3);
        let mut ex = OrbExtractor::new(OrbConfig { features: 500, ..Default::default() });
        let (mut k1, mut d1, mut k2, mut d2) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        ex.extract(&img, &mut k1, &mut d1);
        ex.extract(&img, &mut k2, &mut d2);
        assert_eq!(k1, k2);
        assert_eq!(d1, d2);
    }

    /// Rotating the image by 90° (exactly, by transposition and flip) turns the orientation by
    /// 90° and leaves the descriptor of the same physical point nearly unchanged.
    #[test]
    fn descriptor_is_rotation_invariant() {
        let img = textured(400, 400, 5);
        let mut rot = GrayImage::new(400, 400);
        for y in 0..400 {
            for x in 0..400 {
                // rotate 90° clockwise on screen: (x, y) → (399 − y, x)
                rot.data[x * 400 + (399 - y)] = img.at(x, y);
            }
        }
        let mut ex = OrbExtractor::new(OrbConfig { features: 300, levels: 1, ..Default::default() });
        let (mut ka, mut da) = (Vec::new(), Vec::new());
        ex.extract(&img, &mut ka, &mut da);
        let mut ex2 = OrbExtractor::new(OrbConfig::default());
        let (mut tmp, mut blurred) = (Vec::new(), GrayImage::new(0, 0));
        rot.gaussian_blur_into(&mut tmp, &mut blurred);
        ex2.prepare_offsets(0, 400);
        let mut close = 0;
        for (k, d) in ka.iter().zip(&da) {
            let (x, y) = (399 - k.y as i32, k.x as i32);
            let angle = ic_angle(&rot, x, y, &ex2.umax);
            let mut turn = (angle - k.angle - std::f32::consts::FRAC_PI_2).rem_euclid(std::f32::consts::TAU);
            if turn > std::f32::consts::PI {
                turn -= std::f32::consts::TAU;
            }
            assert!(turn.abs() < 1e-3, "orientation turns with the image: off by {turn}");
            if hamming(d, &describe(&blurred, x as usize, y as usize, &ex2.offsets[0].1[angle_bin(angle)])) <= 25 {
                close += 1;
            }
        }
        assert!(ka.len() > 250);
        // Rounding of rotated test points differs slightly at non-right angles of the keypoint.
        assert!(close as f64 > 0.9 * ka.len() as f64, "{close}/{} descriptors within 25 bits", ka.len());
        // And different points are far apart (≈ 128 bits): the descriptor discriminates.
        let far = (1..da.len()).filter(|&i| hamming(&da[0], &da[i]) > 64).count();
        assert!(far as f64 > 0.9 * (da.len() - 1) as f64);
    }

    #[test]
    fn flat_image_gives_no_features_and_tiny_images_do_not_panic() {
        let mut ex = OrbExtractor::new(OrbConfig::default());
        let (mut k, mut d) = (Vec::new(), Vec::new());
        let mut flat = GrayImage::new(640, 480);
        flat.data.iter_mut().for_each(|p| *p = 90);
        ex.extract(&flat, &mut k, &mut d);
        assert!(k.is_empty());
        ex.extract(&GrayImage::new(10, 10), &mut k, &mut d);
        assert!(k.is_empty());
    }

    /// The slice-based centroid equals the textbook per-pixel sums over the disk.
    #[test]
    fn orientation_equals_the_per_pixel_definition() {
        let img = textured(96, 80, 7);
        let ex = OrbExtractor::new(OrbConfig::default());
        for (x, y) in [(20, 20), (48, 40), (75, 59), (33, 61)] {
            let at = |dx: i32, dy: i32| img.at((x + dx) as usize, (y + dy) as usize) as i64;
            let (mut m01, mut m10) = (0i64, 0i64);
            for v in -HALF_PATCH..=HALF_PATCH {
                let d = ex.umax[v.unsigned_abs() as usize];
                for u in -d..=d {
                    m10 += u as i64 * at(u, v);
                    m01 += v as i64 * at(u, v);
                }
            }
            assert_eq!(ic_angle(&img, x, y, &ex.umax), (m01 as f32).atan2(m10 as f32), "at ({x}, {y})");
        }
    }
}

//! OpenCV's `cv::ORB` behind the `opencv` cargo feature: an alternative extractor backend and
//! the reference our own extractor ([`super::orb`]) is measured and cross-checked against.
//!
//! It is configured as ORB-SLAM2 configures its extractor (and as [`OrbConfig`] defaults to):
//! `nfeatures` from the config, scale factor 1.2, 8 levels, FAST threshold 20, edge threshold 19
//! (ORB-SLAM2's `EDGE_THRESHOLD`), patch size 31, Harris scoring and 2-point BRIEF tests. It
//! selects keypoints differently from ours: no per-cell fallback to a lower FAST threshold and
//! no quadtree spreading (OpenCV keeps the best Harris responses per level). And it uses
//! OpenCV's learned BRIEF pattern, so descriptors of the two backends are never comparable with
//! each other, only within one backend.
//!
//! The default build does not need OpenCV; this module exists only with `--features opencv`
//! (which needs `libopencv-dev`, `clang` and `libclang-dev` to generate and link the bindings).

use crate::SlamError;
use crate::image::GrayImage;
use crate::orb::{Descriptor, KeyPoint, OrbConfig};
use opencv::core::{self as cv, Mat, Ptr, Vector};
use opencv::features2d::{ORB, ORB_ScoreType};
use opencv::prelude::*;

/// Border OpenCV keeps keypoints away from, pixels per level (ORB-SLAM2's `EDGE_THRESHOLD`).
pub const EDGE_THRESHOLD: i32 = 19;
/// Side of the orientation and BRIEF patch, pixels (ORB's 31).
pub const PATCH_SIZE: i32 = 31;
/// Bytes per OpenCV ORB descriptor row (256 bits).
const DESCRIPTOR_BYTES: usize = 32;

/// Maps an OpenCV error to ours, naming the OpenCV operation that failed: OpenCV's own
/// messages name the C++ function deep inside, rarely the call we made.
fn cv_error(operation: &'static str) -> impl FnOnce(opencv::Error) -> SlamError {
    move |e| SlamError::OpenCv { operation, message: e.to_string() }
}

/// Makes OpenCV run its parallel loops on the calling thread only.
///
/// The image operations `cv::ORB` calls (resizing, blurring) may run as parallel loops on
/// OpenCV's own thread pool; the robot budget (and our extractor) is one core, so benchmarks and
/// comparisons must pin OpenCV to one thread too. This is process-global OpenCV state, which is why [`OpenCvOrb::new`] does
/// not do it behind the caller's back.
pub fn set_single_threaded() -> Result<(), SlamError> {
    cv::set_num_threads(1).map_err(cv_error("cv::setNumThreads(1)"))
}

/// A reusable `cv::ORB` extractor producing our [`KeyPoint`] and [`Descriptor`] types.
///
/// The OpenCV keypoint vector and descriptor matrix are kept between calls so that, like
/// [`super::orb::OrbExtractor`], steady-state extraction does not reallocate them.
pub struct OpenCvOrb {
    orb: Ptr<ORB>,
    cv_keypoints: Vector<cv::KeyPoint>,
    cv_descriptors: Mat,
}

impl OpenCvOrb {
    /// Creates `cv::ORB` with the config's feature count, levels, scale factor and FAST
    /// threshold, and ORB-SLAM2's edge threshold and patch size. `fast_min_threshold` has no
    /// OpenCV counterpart and is ignored.
    pub fn new(config: &OrbConfig) -> Result<Self, SlamError> {
        const CREATE: &str = "cv::ORB::create";
        let to_i32 = |value: usize, what: &str| {
            i32::try_from(value).map_err(|_| SlamError::OpenCv {
                operation: CREATE,
                message: format!("{what} {value} does not fit an int"),
            })
        };
        let orb = ORB::create(
            to_i32(config.features, "nfeatures")?,
            config.scale_factor,
            to_i32(config.levels, "nlevels")?,
            EDGE_THRESHOLD,
            0, // firstLevel: level 0 is the input image, as in our extractor
            2, // WTA_K: plain 2-point BRIEF tests, 256 bits
            ORB_ScoreType::HARRIS_SCORE,
            PATCH_SIZE,
            i32::from(config.fast_threshold),
        )
        .map_err(cv_error(CREATE))?;
        Ok(Self { orb, cv_keypoints: Vector::new(), cv_descriptors: Mat::default() })
    }

    /// Extracts keypoints and descriptors into the output vectors (which are cleared first).
    ///
    /// OpenCV reports keypoints in level-0 pixels like ours; its angle (degrees, [0, 360),
    /// image x towards y) becomes radians in the same sense, its octave becomes the level and
    /// each 32-byte descriptor row becomes a [`Descriptor`] whose word `i` holds bytes
    /// `8i..8i + 8` little-endian, so bit `j` of the row is bit `j % 64` of word `j / 64`.
    pub fn extract(
        &mut self,
        image: &GrayImage,
        keypoints: &mut Vec<KeyPoint>,
        descriptors: &mut Vec<Descriptor>,
    ) -> Result<(), SlamError> {
        keypoints.clear();
        descriptors.clear();
        if image.width == 0 || image.height == 0 {
            return Ok(());
        }
        const WRAP: &str = "cv::Mat(rows, cols, CV_8UC1, data)";
        let size_error = |_| SlamError::OpenCv {
            operation: WRAP,
            message: format!("{}x{} image too large", image.width, image.height),
        };
        let rows = i32::try_from(image.height).map_err(size_error)?;
        let cols = i32::try_from(image.width).map_err(size_error)?;
        // A header over our pixels: no copy.
        let mat = Mat::new_rows_cols_with_data(rows, cols, &image.data).map_err(cv_error(WRAP))?;
        self.orb
            .detect_and_compute(&mat, &cv::no_array(), &mut self.cv_keypoints, &mut self.cv_descriptors, false)
            .map_err(cv_error("cv::ORB::detectAndCompute"))?;
        let n = self.cv_keypoints.len();
        if n == 0 {
            return Ok(());
        }
        let d = &self.cv_descriptors;
        if d.rows() as usize != n || d.cols() as usize != DESCRIPTOR_BYTES || d.typ() != cv::CV_8UC1 {
            return Err(SlamError::OpenCv {
                operation: "cv::ORB::detectAndCompute",
                message: format!(
                    "{n} keypoints but a {}x{} descriptor matrix of type {} (expected {n}x{DESCRIPTOR_BYTES} CV_8UC1)",
                    d.rows(),
                    d.cols(),
                    d.typ()
                ),
            });
        }
        let bytes = d.data_bytes().map_err(cv_error("cv::Mat::data (descriptors)"))?;
        let (rows, _) = bytes.as_chunks::<DESCRIPTOR_BYTES>();
        keypoints.reserve(n);
        descriptors.reserve(n);
        for (kp, row) in self.cv_keypoints.iter().zip(rows) {
            let pt = kp.pt();
            keypoints.push(KeyPoint {
                x: pt.x,
                y: pt.y,
                level: kp.octave().clamp(0, i32::from(u8::MAX)) as u8,
                angle: kp.angle().to_radians(),
                response: kp.response(),
            });
            descriptors.push(descriptor_from_row(row));
        }
        Ok(())
    }
}

/// Packs a 32-byte descriptor row into four little-endian words.
fn descriptor_from_row(row: &[u8; DESCRIPTOR_BYTES]) -> Descriptor {
    let (words, _) = row.as_chunks::<8>();
    std::array::from_fn(|i| u64::from_le_bytes(words[i]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::orb::{OrbExtractor, hamming};
    use slamnav_util::rng::SplitMix64;

    /// Random grey rectangles on mid grey: corners at every scale, like the orb tests' image.
    fn textured(width: usize, height: usize, seed: u64) -> GrayImage {
        let mut img = GrayImage::new(width, height);
        img.data.iter_mut().for_each(|p| *p = 128);
        let mut rng = SplitMix64::new(seed);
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

    /// A similarity warp: rotation by `angle` about the image centre, then a shift. Returns the
    /// warped image (bilinear, mid grey outside) and the map from source to warped pixels.
    fn warp(src: &GrayImage, angle: f32, shift: (f32, f32)) -> (GrayImage, impl Fn(f32, f32) -> (f32, f32)) {
        let (w, h) = (src.width, src.height);
        let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
        let (s, c) = angle.sin_cos();
        let forward = move |x: f32, y: f32| {
            let (dx, dy) = (x - cx, y - cy);
            (c * dx - s * dy + cx + shift.0, s * dx + c * dy + cy + shift.1)
        };
        let mut out = GrayImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as f32 - cx - shift.0, y as f32 - cy - shift.1);
                let (sx, sy) = (c * dx + s * dy + cx, -s * dx + c * dy + cy);
                let (x0, y0) = (sx.floor(), sy.floor());
                let v = if x0 < 0.0 || y0 < 0.0 || x0 + 1.0 >= w as f32 || y0 + 1.0 >= h as f32 {
                    128.0
                } else {
                    let (fx, fy) = (sx - x0, sy - y0);
                    let (x0, y0) = (x0 as usize, y0 as usize);
                    let p = |xx: usize, yy: usize| src.at(xx, yy) as f32;
                    (p(x0, y0) * (1.0 - fx) + p(x0 + 1, y0) * fx) * (1.0 - fy)
                        + (p(x0, y0 + 1) * (1.0 - fx) + p(x0 + 1, y0 + 1) * fx) * fy
                };
                out.data[y * w + x] = v.round() as u8;
            }
        }
        (out, forward)
    }

    /// Mutual nearest-neighbour matches by Hamming distance (≤ 64 of 256 bits), and how many of
    /// them land within 3 px × 1.2^level of where `truth` maps the first keypoint.
    fn match_stats(
        a: (&[KeyPoint], &[Descriptor]),
        b: (&[KeyPoint], &[Descriptor]),
        truth: impl Fn(f32, f32) -> (f32, f32),
    ) -> (usize, usize) {
        let nearest = |d: &Descriptor, set: &[Descriptor]| {
            set.iter().enumerate().map(|(i, e)| (hamming(d, e), i)).min().unwrap_or((u32::MAX, usize::MAX))
        };
        let (mut matches, mut correct) = (0, 0);
        for (i, da) in a.1.iter().enumerate() {
            let (dist, j) = nearest(da, b.1);
            if dist > 64 || nearest(&b.1[j], a.1).1 != i {
                continue;
            }
            matches += 1;
            let (ka, kb) = (a.0[i], b.0[j]);
            let (tx, ty) = truth(ka.x, ka.y);
            let tol = 3.0 * 1.2f32.powi(ka.level as i32);
            if (tx - kb.x).hypot(ty - kb.y) <= tol {
                correct += 1;
            }
        }
        (matches, correct)
    }

    fn opencv(config: &OrbConfig) -> OpenCvOrb {
        set_single_threaded().expect("setNumThreads");
        OpenCvOrb::new(config).expect("cv::ORB::create")
    }

    fn run_opencv(orb: &mut OpenCvOrb, img: &GrayImage) -> (Vec<KeyPoint>, Vec<Descriptor>) {
        let (mut k, mut d) = (Vec::new(), Vec::new());
        orb.extract(img, &mut k, &mut d).expect("cv::ORB extraction");
        (k, d)
    }

    fn run_ours(ex: &mut OrbExtractor, img: &GrayImage) -> (Vec<KeyPoint>, Vec<Descriptor>) {
        let (mut k, mut d) = (Vec::new(), Vec::new());
        ex.extract(img, &mut k, &mut d);
        (k, d)
    }

    #[test]
    fn descriptor_rows_pack_little_endian() {
        let row: [u8; 32] = std::array::from_fn(|i| i as u8);
        let d = descriptor_from_row(&row);
        assert_eq!(d[0], 0x0706_0504_0302_0100);
        assert_eq!(d[3], 0x1F1E_1D1C_1B1A_1918);
    }

    #[test]
    fn empty_flat_and_tiny_images_are_handled() {
        let mut orb = opencv(&OrbConfig::default());
        let (k, d) = run_opencv(&mut orb, &GrayImage::new(0, 0));
        assert!(k.is_empty() && d.is_empty());
        let mut flat = GrayImage::new(320, 240);
        flat.data.fill(90);
        let (k, d) = run_opencv(&mut orb, &flat);
        assert!(k.is_empty() && d.is_empty());
        // Smaller than one patch: no error, nothing outside the image.
        let (k, d) = run_opencv(&mut orb, &textured(24, 20, 5));
        assert_eq!(k.len(), d.len());
        assert!(k.iter().all(|k| k.x >= 0.0 && k.y >= 0.0 && k.x < 24.0 && k.y < 20.0));
    }

    /// On the textured image both backends find about their budget, so the counts agree within
    /// a factor 1.3 either way. Measured (seed 7): 640×480/1000 ours 1000, OpenCV 831 (1.20);
    /// 320×240/500 ours 500, OpenCV 459 (1.09). OpenCV falls short because it keeps the best
    /// Harris responses per level without redistributing, we fill the budget with the
    /// threshold-7 fallback. (On plain rendered views the gap grows: env1's 320×240 tour gives
    /// ours 2783, OpenCV 2129, ratio 1.31, hence the synthetic image here.) Every OpenCV
    /// keypoint is inside the image, on a level below 8, with an angle in [0, 2π).
    #[test]
    fn keypoint_counts_are_comparable_and_inside_the_image() {
        for (w, h, n) in [(640, 480, 1000), (320, 240, 500)] {
            let config = OrbConfig { features: n, ..Default::default() };
            let img = textured(w, h, 7);
            let (kc, dc) = run_opencv(&mut opencv(&config), &img);
            let (ko, _) = run_ours(&mut OrbExtractor::new(config), &img);
            assert_eq!(kc.len(), dc.len());
            let ratio = ko.len() as f64 / kc.len() as f64;
            assert!(
                (1.0 / 1.3..=1.3).contains(&ratio),
                "{w}x{h}/{n}: ours {} vs opencv {} keypoints (ratio {ratio:.3})",
                ko.len(),
                kc.len()
            );
            assert!(kc.len() as f64 >= 0.8 * n as f64, "opencv found only {} of {n}", kc.len());
            for k in &kc {
                assert!(k.x >= 0.0 && k.y >= 0.0 && k.x < w as f32 && k.y < h as f32, "{k:?} outside {w}x{h}");
                assert!(k.level < 8, "{k:?}");
                assert!(k.angle.is_finite() && (0.0..std::f32::consts::TAU + 1e-4).contains(&k.angle), "{k:?}");
            }
        }
    }

    #[test]
    fn extraction_is_deterministic() {
        let config = OrbConfig::default();
        let img = textured(640, 480, 3);
        let mut orb = opencv(&config);
        let first = run_opencv(&mut orb, &img);
        // Reused buffers, then a fresh extractor: bit-identical output both times.
        let again = run_opencv(&mut orb, &img);
        let fresh = run_opencv(&mut opencv(&config), &img);
        assert!(!first.0.is_empty());
        assert_eq!(first, again);
        assert_eq!(first, fresh);
    }

    #[cfg(feature = "sim")]
    fn rendered(world: &str, w: u32, h: u32) -> Vec<GrayImage> {
        use nalgebra::{Isometry2, Vector2};
        use slamnav_world::{CameraConfig, DiffDrive, Renderer, RobotConfig, load_world};
        let world = load_world(world).expect("shipped world");
        let mut r = Renderer::new(CameraConfig::xtion(w, h));
        let mut img = r.new_image();
        let pts = world.tour.as_ref().map(|t| t.0.clone()).unwrap_or_default();
        pts.iter()
            .enumerate()
            .map(|(i, p)| {
                let robot =
                    DiffDrive::new(RobotConfig::default(), Isometry2::new(Vector2::new(p.x, p.y), i as f64 * 0.9));
                r.render(&world, &robot.world_from_camera(&world), i as u64, &mut img);
                GrayImage::from_vec(w as usize, h as usize, img.gray.clone()).expect("size matches")
            })
            .collect()
    }

    /// Matching totals of one backend over a set of (image, warped copy) pairs.
    #[derive(Debug, Default)]
    struct Totals {
        keypoints: usize,
        matches: usize,
        correct: usize,
        /// Level-0 keypoints landing exactly on each other under an integer shift…
        coincident: usize,
        /// …and of those, the ones whose descriptors are identical.
        identical: usize,
    }

    impl Totals {
        fn precision(&self) -> f64 {
            self.correct as f64 / self.matches.max(1) as f64
        }
    }

    /// Extracts on every image and its warped copy with both backends and sums the mutual
    /// nearest-neighbour matches of each. Under an integer shift it also counts the level-0
    /// keypoints that land exactly on each other and how many of them kept their descriptor:
    /// BRIEF of an exactly shifted neighbourhood should not change, whichever backend.
    fn match_both(config: OrbConfig, images: &[GrayImage], angle: f32, shift: (f32, f32)) -> (Totals, Totals) {
        let mut orb = opencv(&config);
        let mut ours = OrbExtractor::new(config);
        let (mut cv_totals, mut our_totals) = (Totals::default(), Totals::default());
        let integer_shift = angle == 0.0 && shift.0.fract() == 0.0 && shift.1.fract() == 0.0;
        for img in images {
            let (warped, truth) = warp(img, angle, shift);
            let cv_pair = (run_opencv(&mut orb, img), run_opencv(&mut orb, &warped));
            let our_pair = (run_ours(&mut ours, img), run_ours(&mut ours, &warped));
            for ((a, b), totals) in [(cv_pair, &mut cv_totals), (our_pair, &mut our_totals)] {
                let (matches, correct) = match_stats((&a.0, &a.1), (&b.0, &b.1), &truth);
                totals.keypoints += a.0.len();
                totals.matches += matches;
                totals.correct += correct;
                if !integer_shift {
                    continue;
                }
                for (ka, da) in a.0.iter().zip(&a.1).filter(|(k, _)| k.level == 0) {
                    let (tx, ty) = truth(ka.x, ka.y);
                    for (_, db) in b.0.iter().zip(&b.1).filter(|(k, _)| k.level == 0 && k.x == tx && k.y == ty) {
                        totals.coincident += 1;
                        totals.identical += usize::from(da == db);
                    }
                }
            }
        }
        (cv_totals, our_totals)
    }

    type Set = (&'static str, OrbConfig, Vec<GrayImage>);

    /// The image sets of the matching cross-checks: four textured images at both sizes and,
    /// with `sim`, the gallery tour rendered at both sizes.
    fn matching_sets() -> Vec<Set> {
        let small = OrbConfig { features: 500, ..Default::default() };
        let textured_set = |w, h| (1..=4).map(|seed| textured(w, h, seed)).collect();
        [
            ("textured 640x480", OrbConfig::default(), textured_set(640, 480)),
            ("textured 320x240", small, textured_set(320, 240)),
        ]
        .into_iter()
        .chain(rendered_sets(small))
        .collect()
    }

    #[cfg(feature = "sim")]
    fn rendered_sets(small: OrbConfig) -> Vec<Set> {
        vec![
            ("gallery 640x480", OrbConfig::default(), rendered("gallery", 640, 480)),
            ("gallery 320x240", small, rendered("gallery", 320, 240)),
        ]
    }

    #[cfg(not(feature = "sim"))]
    fn rendered_sets(_: OrbConfig) -> Vec<Set> {
        Vec::new()
    }

    /// The cross-check: match each image against a copy shifted by (7, 5) px (mutual nearest
    /// neighbours by Hamming distance ≤ 64, correct within 3 px × 1.2^level of the true
    /// position). OpenCV must match ≥ 60 % of its keypoints at ≥ 95 % precision; ours must reach
    /// ≥ 85 % precision and ≥ 55 % of OpenCV's correct matches.
    ///
    /// Measured (4 textured images; with `sim` also the gallery tour, 6 frames), correct/matches:
    ///
    /// | set              | OpenCV              | ours                | ours/OpenCV correct |
    /// |------------------|---------------------|---------------------|---------------------|
    /// | textured 640×480 | 2389/2419 = 0.988   | 2028/2216 = 0.915   | 0.85                |
    /// | textured 320×240 | 1304/1314 = 0.992   | 981/1071 = 0.916    | 0.75                |
    /// | gallery 640×480  | 4420/4564 = 0.968   | 2779/3194 = 0.870   | 0.63                |
    /// | gallery 320×240  | 2251/2287 = 0.984   | 1535/1675 = 0.916   | 0.68                |
    ///
    /// So ours is *not* yet in OpenCV's league here. Its descriptors are exact (identical under
    /// the integer shift at level 0, checked here); the loss is in which keypoints are kept:
    /// on gallery frame 3 at 640×480 only 127 of our 217 level-0 keypoints reappear in the shifted
    /// copy, against 203 of OpenCV's 217, because the cell grid and quadtree are anchored to the
    /// image border and move relative to the content. The bounds are regression floors below
    /// these numbers, not targets.
    #[test]
    fn shifted_copy_matches_correctly() {
        for (name, config, images) in matching_sets() {
            let (cv, ours) = match_both(config, &images, 0.0, (7.0, 5.0));
            let summary = format!("{name}: opencv {cv:?}, ours {ours:?}");
            assert!(cv.precision() >= 0.95 && cv.correct as f64 >= 0.6 * cv.keypoints as f64, "{summary}");
            assert!(ours.precision() >= 0.85, "{summary}");
            assert!(ours.correct as f64 >= 0.55 * cv.correct as f64, "{summary}");
            // Ours is exactly shift-equivariant (1950 of 1950 coincident pairs identical over the
            // four sets); OpenCV very nearly (2198 of 2199: one textured 320×240 pair differs by
            // one bit).
            assert!(ours.coincident > 0 && ours.identical == ours.coincident, "{summary}");
            assert!(cv.coincident > 0 && cv.identical as f64 >= 0.99 * cv.coincident as f64, "{summary}");
        }
    }

    /// The same under a 15° rotation about the centre plus a sub-pixel shift (3.5, −2.25), which
    /// exercises orientation and steered BRIEF: OpenCV ≥ 90 % precision; ours ≥ 70 % precision
    /// and ≥ 45 % of OpenCV's correct matches.
    ///
    /// Measured, correct/matches:
    ///
    /// | set              | OpenCV              | ours                | ours/OpenCV correct |
    /// |------------------|---------------------|---------------------|---------------------|
    /// | textured 640×480 | 2135/2228 = 0.958   | 1345/1656 = 0.812   | 0.63                |
    /// | textured 320×240 | 1087/1142 = 0.952   | 797/901 = 0.885     | 0.73                |
    /// | gallery 640×480  | 3506/3785 = 0.926   | 1906/2571 = 0.741   | 0.54                |
    /// | gallery 320×240  | 1994/2045 = 0.975   | 1269/1461 = 0.869   | 0.64                |
    #[test]
    fn rotated_copy_matches_correctly() {
        for (name, config, images) in matching_sets() {
            let (cv, ours) = match_both(config, &images, 15f32.to_radians(), (3.5, -2.25));
            let summary = format!("{name}: opencv {cv:?}, ours {ours:?}");
            assert!(cv.precision() >= 0.9, "{summary}");
            assert!(ours.precision() >= 0.7, "{summary}");
            assert!(ours.correct as f64 >= 0.45 * cv.correct as f64, "{summary}");
        }
    }
}

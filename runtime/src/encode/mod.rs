//! The policy's observation (paper §3.3, eq. 6): O = O_dis ‖ O_tgt ‖ O_dep ‖ O_vel.
//!
//! Pure and allocation-free per call after construction: the robot runs it every control
//! period, training runs it every step, and both run this same code.
//!
//! * **O_dis** — the spatial distribution of SLAM map points around the robot: a polar grid of
//!   S sectors × 2 rings; per region η(p) = [N, σ²x, σ²y, σ²z] of the points' robot-frame
//!   coordinates. η(T) (points tracked in this frame) only over the regions the camera's field
//!   of view overlaps, η(M) (all stored points) over every region.
//! * **O_tgt** — goal distance and bearing in the robot frame, from whatever pose the caller
//!   gives (SLAM for the method, ground truth for the NP-GT baseline).
//! * **O_dep** — eq. 5's pseudo laser scan: block minima of the depth image's rows m/2 … 3m/4.
//! * **O_vel** — the last command.
//!
//! Region numbering (docs/mdp.md, "State"): region 1 is the inner-ring sector just left of straight ahead,
//! numbers run counter-clockwise round the ring, the outer ring continues (13–24 for 24 regions).
//!
//! Normalisation (every feature roughly in [−1, 1]):
//! * N → ln(1 + N) / ln(1 + `count_ref`) (1 at `count_ref` points; log because counts span
//!   three orders of magnitude between plain and textured views);
//! * σ² → σ² / `variance_ref_m2`, clipped at `variance_clip`;
//! * d → d / `goal_range_ref_m` clipped at 1, θ → θ / π;
//! * depth → z / `depth_max_m` (invalid depth counts as `depth_max_m`, i.e. 1);
//! * v → v / v_max, ω → ω / ω_max.

use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};

/// Version of the encoding itself; bump on any change of meaning or order.
pub const ENCODER_VERSION: u32 = 1;
/// Rings of the polar grid (the paper's layouts all have two).
pub const RINGS: usize = 2;
/// Features per region: [N, σ²x, σ²y, σ²z].
pub const ETA: usize = 4;
/// Values of O_tgt: goal distance and bearing.
pub const TARGET_DIMS: usize = 2;

/// Errors from building an encoder or encoding.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EncodeError {
    #[error("observation spec: {field}: {reason}")]
    Spec { field: &'static str, reason: String },
    #[error("output buffer holds {got} values, the spec needs {need}")]
    Output { got: usize, need: usize },
    #[error("depth image has {got} values, expected {width}x{height} = {need}")]
    Depth { got: usize, need: usize, width: usize, height: usize },
}

/// Which parts the observation contains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// The method: O_dis ‖ O_tgt ‖ O_dep ‖ O_vel.
    Full,
    /// The naive-policy baselines: O_tgt ‖ O_dep ‖ O_vel.
    NoPointDistribution,
}

/// Everything that fixes the meaning of each observation value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationSpec {
    pub variant: Variant,
    /// Angular sectors per ring: 8, 12 or 18 for the paper's 16 / 24 / 36 regions.
    pub sectors: usize,
    /// Boundary between the inner and outer ring, metres.
    pub ring_radius_m: f64,
    /// Points farther than this from the robot are ignored, metres.
    pub max_range_m: f64,
    /// The camera's horizontal field of view, degrees (selects the T regions).
    pub camera_hfov_deg: f64,
    /// Pseudo-scan bins across the image width (eq. 5's n/p).
    pub depth_bins: usize,
    pub depth_max_m: f64,
    pub count_ref: f64,
    pub variance_ref_m2: f64,
    pub variance_clip: f64,
    pub goal_range_ref_m: f64,
    pub max_linear_mps: f64,
    pub max_angular_radps: f64,
}

impl ObservationSpec {
    /// The paper's layout with `sectors` × 2 regions and our normalisation defaults, for the
    /// paper's camera (58°, the Xtion) and speed limits. A training method builds its own spec
    /// from this with its camera's field of view and its action's limits
    /// (`slamnav_sim::method::MethodConfig::observation_spec`); tests and the hand-written
    /// baselines use it as it is.
    pub fn paper(sectors: usize) -> Self {
        Self {
            variant: Variant::Full,
            sectors,
            ring_radius_m: 1.5,
            max_range_m: 8.0,
            camera_hfov_deg: 58.0,
            depth_bins: 20,
            depth_max_m: 4.0,
            count_ref: 200.0,
            variance_ref_m2: 1.0,
            variance_clip: 4.0,
            goal_range_ref_m: 5.0,
            max_linear_mps: 0.06,
            max_angular_radps: 0.1,
        }
    }

    /// The naive-policy observation (no map-point distribution).
    pub fn naive() -> Self {
        Self { variant: Variant::NoPointDistribution, ..Self::paper(12) }
    }

    pub fn regions(&self) -> usize {
        self.sectors * RINGS
    }

    /// 0-based sector indices the camera's field of view overlaps (in each ring).
    pub fn t_sectors(&self) -> Vec<usize> {
        let w = 360.0 / self.sectors as f64;
        let half = self.camera_hfov_deg / 2.0;
        (0..self.sectors)
            .filter(|&k| {
                // sector k spans [k·w, (k+1)·w) counter-clockwise from straight ahead; as a
                // signed interval around 0 it is [lo, hi) with lo in (−180, 180].
                let lo = k as f64 * w;
                let hi = lo + w;
                let (lo, hi) = if lo >= 180.0 { (lo - 360.0, hi - 360.0) } else { (lo, hi) };
                lo < half && hi > -half
            })
            .collect()
    }

    /// 0-based region indices of T (inner-ring sectors, then the same in the outer ring).
    pub fn t_regions(&self) -> Vec<usize> {
        let s = self.t_sectors();
        s.iter().copied().chain(s.iter().map(|k| k + self.sectors)).collect()
    }

    /// Where O_tgt starts in the observation (it is [`TARGET_DIMS`] long).
    pub fn target_offset(&self) -> usize {
        match self.variant {
            Variant::Full => ETA * (self.t_regions().len() + self.regions()),
            Variant::NoPointDistribution => 0,
        }
    }

    /// O_tgt for a robot pose and a goal: the goal's distance (÷ `goal_range_ref_m`, clipped
    /// at 1) and bearing (÷ π) in the robot frame. The one definition, so that a goal relabelled
    /// in hindsight rewrites exactly what the encoder would have written.
    pub fn target(&self, world_from_robot: &Isometry3<f64>, goal: &Point3<f64>) -> [f32; TARGET_DIMS] {
        let g = world_from_robot.inverse() * goal;
        let d = (g.x * g.x + g.y * g.y).sqrt();
        [(d / self.goal_range_ref_m).min(1.0) as f32, (g.y.atan2(g.x) / std::f64::consts::PI) as f32]
    }

    /// Length of the observation vector.
    pub fn dims(&self) -> usize {
        let dis = match self.variant {
            Variant::Full => ETA * (self.t_regions().len() + self.regions()),
            Variant::NoPointDistribution => 0,
        };
        dis + TARGET_DIMS + self.depth_bins + 2
    }

    pub fn validate(&self) -> Result<(), EncodeError> {
        let bad = |field, reason: String| Err(EncodeError::Spec { field, reason });
        if !(4..=72).contains(&self.sectors) {
            return bad("sectors", format!("must be in 4..=72, got {}", self.sectors));
        }
        if !(1..=1024).contains(&self.depth_bins) {
            return bad("depth_bins", format!("must be in 1..=1024, got {}", self.depth_bins));
        }
        for (field, v) in [
            ("ring_radius_m", self.ring_radius_m),
            ("max_range_m", self.max_range_m),
            ("camera_hfov_deg", self.camera_hfov_deg),
            ("depth_max_m", self.depth_max_m),
            ("count_ref", self.count_ref),
            ("variance_ref_m2", self.variance_ref_m2),
            ("variance_clip", self.variance_clip),
            ("goal_range_ref_m", self.goal_range_ref_m),
            ("max_linear_mps", self.max_linear_mps),
            ("max_angular_radps", self.max_angular_radps),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, format!("must be > 0, got {v}"));
            }
        }
        if self.ring_radius_m >= self.max_range_m {
            return bad("ring_radius_m", format!("must be below max_range_m ({})", self.max_range_m));
        }
        if self.camera_hfov_deg >= 360.0 {
            return bad("camera_hfov_deg", "must be below 360".into());
        }
        Ok(())
    }

    /// A canonical text of every field, in a fixed order and format.
    pub fn canonical(&self) -> String {
        format!(
            "slamnav-observation v{ENCODER_VERSION}; variant={:?}; sectors={}; rings={RINGS}; ring_radius_m={:.6}; \
             max_range_m={:.6}; camera_hfov_deg={:.6}; depth_bins={}; depth_max_m={:.6}; count_ref={:.6}; \
             variance_ref_m2={:.6}; variance_clip={:.6}; goal_range_ref_m={:.6}; max_linear_mps={:.6}; \
             max_angular_radps={:.6}",
            self.variant,
            self.sectors,
            self.ring_radius_m,
            self.max_range_m,
            self.camera_hfov_deg,
            self.depth_bins,
            self.depth_max_m,
            self.count_ref,
            self.variance_ref_m2,
            self.variance_clip,
            self.goal_range_ref_m,
            self.max_linear_mps,
            self.max_angular_radps
        )
    }

    /// Stable 64-bit hash (FNV-1a of [`Self::canonical`]): a policy file records it, and the
    /// runtime refuses a policy trained for another encoding.
    pub fn hash(&self) -> u64 {
        let mut h: u64 = 0xCBF2_9CE4_8422_2325;
        for b in self.canonical().bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01B3);
        }
        h
    }
}

/// A full turn in diamond-angle units.
const DIAMOND_TURN: f64 = 4.0;
/// Lookup-table bins per diamond-angle unit. A power of two, so that scaling a diamond angle
/// to its bin is exact and monotone; 256 per unit (≈ 0.2° wide at worst) leaves at most one
/// sector boundary per bin for any layout `validate` accepts (≤ 72 sectors, ≥ 5° each).
const SECTOR_LUT_PER_UNIT: f64 = 256.0;
const SECTOR_LUT_BINS: usize = (DIAMOND_TURN * SECTOR_LUT_PER_UNIT) as usize;

/// The lookup bin of a diamond angle: one definition for building the table and reading it.
#[inline]
fn lut_bin(d: f64) -> usize {
    ((d * SECTOR_LUT_PER_UNIT) as usize).min(SECTOR_LUT_BINS - 1)
}

/// The "diamond angle" of (x, y) ≠ 0: a value in [0, 4) that grows monotonically with the angle
/// counter-clockwise from +x (0 at +x, 1 at +y, 2 at −x, 3 at −y), from one division and no
/// trigonometry — comparing it with the boundaries' own diamond angles bins exactly as atan2.
#[inline]
fn diamond(x: f64, y: f64) -> f64 {
    // Quadrant by quadrant: y/(x+y), 1 + |x|/(|x|+y), 2 + |y|/(|x|+|y|), 3 + x/(x+|y|); written
    // with selects instead of branches, because map points come in no angular order and a
    // mispredicted branch per point cost more than the division.
    let (ax, ay) = (x.abs(), y.abs());
    let odd_quadrant = (x < 0.0) != (y < 0.0);
    let num = if odd_quadrant { ax } else { ay };
    let offset = if y < 0.0 { 2.0 } else { 0.0 } + if odd_quadrant { 1.0 } else { 0.0 };
    offset + num / (ax + ay)
}

/// One region's running sums.
#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    n: f64,
    sum: [f64; 3],
    sq: [f64; 3],
}

impl Acc {
    #[inline]
    fn add(&mut self, p: &Point3<f64>) {
        self.n += 1.0;
        for k in 0..3 {
            self.sum[k] += p[k];
            self.sq[k] += p[k] * p[k];
        }
    }
}

/// What one encoding needs; points are in the map (world) frame.
pub struct EncoderInput<'a, T, M>
where
    T: Iterator<Item = &'a Point3<f64>>,
    M: Iterator<Item = &'a Point3<f64>>,
{
    /// Robot pose in the map frame (SLAM's, or ground truth for NP-GT).
    pub world_from_robot: Isometry3<f64>,
    /// Goal position in the map frame, metres (z ignored).
    pub goal: Point3<f64>,
    pub tracked: T,
    pub map: M,
    /// Depth image in metres, row-major (≤ 0, NaN: invalid).
    pub depth_m: &'a [f32],
    pub depth_width: usize,
    pub depth_height: usize,
    /// Last command sent (v m/s, ω rad/s).
    pub last_command: (f64, f64),
}

/// A reusable encoder for one spec.
pub struct Encoder {
    spec: ObservationSpec,
    /// Sector boundaries k·(2π/sectors), k = 0..=sectors, as diamond angles (see [`diamond`]).
    sector_bounds: Vec<f64>,
    /// Per lookup bin of the diamond angle, the last sector whose lower boundary lies in an
    /// earlier bin: the point's sector is this one or the next (one comparison decides), which
    /// replaces a branchy binary search per map point.
    sector_lut: Vec<u8>,
    t_of_region: Vec<Option<usize>>,
    acc_t: Vec<Acc>,
    acc_m: Vec<Acc>,
    /// Per-column depth minima of the scan rows; sized on the first frame (and again only if
    /// the image width changes), so encoding allocates nothing per period.
    column_min: Vec<f32>,
    dims: usize,
}

impl Encoder {
    pub fn new(spec: ObservationSpec) -> Result<Self, EncodeError> {
        spec.validate()?;
        let regions = spec.regions();
        let t = spec.t_regions();
        let mut t_of_region = vec![None; regions];
        for (slot, &r) in t.iter().enumerate() {
            t_of_region[r] = Some(slot);
        }
        let w = std::f64::consts::TAU / spec.sectors as f64;
        let mut sector_bounds: Vec<f64> =
            (0..spec.sectors).map(|k| diamond((k as f64 * w).cos(), (k as f64 * w).sin())).collect();
        sector_bounds[0] = 0.0;
        sector_bounds.push(DIAMOND_TURN);
        let sector_lut = (0..SECTOR_LUT_BINS)
            .map(|bin| {
                let last = sector_bounds[..spec.sectors].iter().rposition(|&b| lut_bin(b) < bin).unwrap_or(0);
                // `validate` caps sectors at 72, so every index fits a byte.
                last as u8
            })
            .collect();
        Ok(Self {
            spec,
            sector_bounds,
            sector_lut,
            t_of_region,
            acc_t: vec![Acc::default(); t.len()],
            acc_m: vec![Acc::default(); regions],
            column_min: Vec::new(),
            dims: spec.dims(),
        })
    }

    pub fn spec(&self) -> &ObservationSpec {
        &self.spec
    }

    pub fn dims(&self) -> usize {
        self.dims
    }

    /// 0-based region of a robot-frame point, None beyond `max_range_m` or at the origin.
    ///
    /// The sector comes from the point's diamond angle against the sectors' precomputed
    /// boundaries instead of an atan2 per point (this runs for every map point every period);
    /// it agrees with [`Self::region_of_atan2`] except within rounding of a boundary.
    ///
    /// `#[inline]` matters: `encode` is generic, so it is compiled in the calling crate, which
    /// could not inline this (called for every map point) without it.
    #[inline]
    pub fn region_of(&self, p: &Point3<f64>) -> Option<usize> {
        let r2 = p.x * p.x + p.y * p.y;
        let max = self.spec.max_range_m;
        if r2 > max * max || r2 == 0.0 {
            return None;
        }
        let sector = self.sector_of(diamond(p.x, p.y));
        let ring_r = self.spec.ring_radius_m;
        let ring = usize::from(r2 >= ring_r * ring_r);
        Some(ring * self.spec.sectors + sector)
    }

    /// Sector of a diamond angle: the lookup table narrows it to two, one comparison picks.
    #[inline]
    fn sector_of(&self, d: f64) -> usize {
        let base = self.sector_lut[lut_bin(d)] as usize;
        let sector = base + usize::from(self.sector_bounds[base + 1] <= d);
        sector.min(self.spec.sectors - 1)
    }

    /// [`Self::sector_of`] by binary search over the boundaries: its test reference.
    #[cfg(test)]
    fn sector_by_search(&self, d: f64) -> usize {
        (self.sector_bounds.partition_point(|&b| b <= d).saturating_sub(1)).min(self.spec.sectors - 1)
    }

    /// The textbook definition of [`Self::region_of`] (atan2 of every point): the reference
    /// the fast path is tested and benchmarked against.
    pub fn region_of_atan2(&self, p: &Point3<f64>) -> Option<usize> {
        let r = (p.x * p.x + p.y * p.y).sqrt();
        if r > self.spec.max_range_m || r == 0.0 {
            return None;
        }
        let a = p.y.atan2(p.x).rem_euclid(std::f64::consts::TAU);
        let w = std::f64::consts::TAU / self.spec.sectors as f64;
        let sector = ((a / w) as usize).min(self.spec.sectors - 1);
        let ring = usize::from(r >= self.spec.ring_radius_m);
        Some(ring * self.spec.sectors + sector)
    }

    /// Writes the observation into `out` (length [`Self::dims`]).
    pub fn encode<'a, T, M>(&mut self, input: EncoderInput<'a, T, M>, out: &mut [f32]) -> Result<(), EncodeError>
    where
        T: Iterator<Item = &'a Point3<f64>>,
        M: Iterator<Item = &'a Point3<f64>>,
    {
        let s = self.spec;
        if out.len() != self.dims {
            return Err(EncodeError::Output { got: out.len(), need: self.dims });
        }
        let need = input.depth_width * input.depth_height;
        if input.depth_m.len() != need || input.depth_width < s.depth_bins || input.depth_height < 4 {
            return Err(EncodeError::Depth {
                got: input.depth_m.len(),
                need,
                width: input.depth_width,
                height: input.depth_height,
            });
        }
        let robot_from_world = input.world_from_robot.inverse();
        let mut k = 0;
        if s.variant == Variant::Full {
            self.acc_t.iter_mut().for_each(|a| *a = Acc::default());
            self.acc_m.iter_mut().for_each(|a| *a = Acc::default());
            // The rotation as a matrix: 9 multiplications per point instead of the quaternion's
            // ≈ 30, over every map point every period.
            let rotation = robot_from_world.rotation.to_rotation_matrix().into_inner();
            let translation = robot_from_world.translation.vector;
            let to_robot = |p: &Point3<f64>| Point3::from(rotation * p.coords + translation);
            for p in input.tracked {
                let q = to_robot(p);
                if let Some(slot) = self.region_of(&q).and_then(|r| self.t_of_region[r]) {
                    self.acc_t[slot].add(&q);
                }
            }
            for p in input.map {
                let q = to_robot(p);
                if let Some(r) = self.region_of(&q) {
                    self.acc_m[r].add(&q);
                }
            }
            for acc in self.acc_t.iter().chain(self.acc_m.iter()) {
                let eta = eta(acc, &s);
                out[k..k + ETA].copy_from_slice(&eta);
                k += ETA;
            }
        }
        // O_tgt
        out[k..k + TARGET_DIMS].copy_from_slice(&s.target(&input.world_from_robot, &input.goal));
        k += TARGET_DIMS;
        // O_dep (eq. 5): rows m/2 .. 3m/4, column blocks of width n/bins, block minima. Row by
        // row into per-column minima first: an element-wise min the compiler vectorises (a
        // float min-reduction per block it may not reorder, so it would not).
        let (w, h) = (input.depth_width, input.depth_height);
        let (a, b) = (h / 2, (3 * h) / 4);
        let max = s.depth_max_m as f32;
        self.column_min.clear();
        self.column_min.resize(w, max);
        for row in input.depth_m[a * w..b * w].chunks_exact(w) {
            for (m, &z) in self.column_min.iter_mut().zip(row) {
                // Invalid (0, negative, NaN) and +inf read as the maximum range.
                let v = if z > 0.0 && z < max { z } else { max };
                *m = if v < *m { v } else { *m };
            }
        }
        for bin in 0..s.depth_bins {
            let (c0, c1) = (bin * w / s.depth_bins, (bin + 1) * w / s.depth_bins);
            let m = self.column_min[c0..c1].iter().fold(max, |m, &v| m.min(v));
            out[k + bin] = m / max;
        }
        k += s.depth_bins;
        // O_vel
        let (v, om) = input.last_command;
        out[k] = (v / s.max_linear_mps).clamp(-1.0, 1.0) as f32;
        out[k + 1] = (om / s.max_angular_radps).clamp(-1.0, 1.0) as f32;
        debug_assert_eq!(k + 2, self.dims);
        Ok(())
    }
}

/// η of one region, normalised.
fn eta(acc: &Acc, s: &ObservationSpec) -> [f32; ETA] {
    if acc.n == 0.0 {
        return [0.0; ETA];
    }
    let n = (acc.n.ln_1p() / s.count_ref.ln_1p()) as f32;
    let var = |k: usize| {
        let mean = acc.sum[k] / acc.n;
        let v = (acc.sq[k] / acc.n - mean * mean).max(0.0);
        ((v / s.variance_ref_m2).min(s.variance_clip)) as f32
    };
    [n, var(0), var(1), var(2)]
}

#[cfg(test)]
mod tests;

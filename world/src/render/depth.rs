//! The structured-light depth model: quantised disparity, range limits and the noise
//! sequence (a fixed Gaussian table, so that a frame's noise is a pure function of its seed).

use super::*;

pub(super) fn exact_depth_mm(z: f32, d: &DepthModel) -> u16 {
    range_mm(z, d)
}

pub(super) fn range_mm(z: f32, d: &DepthModel) -> u16 {
    let z = z as f64;
    if z >= d.min_m && z <= d.max_m { (z * 1000.0).round() as u16 } else { 0 }
}

/// `NOISE_LEN` independent N(0, σ²) values: uniform bits from a fixed SplitMix64 stream mapped
/// through the Gaussian quantile table.
pub(super) fn noise_sequence(sigma: f32) -> Vec<f32> {
    let table = gaussian_table();
    let mut rng = slamnav_util::rng::SplitMix64::new(0xD15_9A21);
    (0..NOISE_LEN).map(|_| table[(rng.next_u64() >> (64 - GAUSS_BITS)) as usize] * sigma).collect()
}

/// Standard-normal quantiles at the midpoints of 2^GAUSS_BITS equal-probability bins: indexing
/// it with uniform bits draws a (slightly tail-truncated) Gaussian without transcendental calls.
pub(super) fn gaussian_table() -> Vec<f32> {
    let n = 1usize << GAUSS_BITS;
    (0..n).map(|i| inverse_normal_cdf((i as f64 + 0.5) / n as f64) as f32).collect()
}

/// Acklam's rational approximation of the standard normal quantile (|error| < 1.2e-9).
#[allow(clippy::excessive_precision)]
pub(super) fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383577518672690e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] =
        [-5.447609879822406e1, 1.615858368580409e2, -1.556989798598866e2, 6.680131188771972e1, -1.328068155288572e1];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    const P_LOW: f64 = 0.02425;
    if p < P_LOW {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - P_LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -inverse_normal_cdf(1.0 - p)
    }
}

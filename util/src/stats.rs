//! Order statistics and intervals for the benchmark, run and evaluation summaries of every binary
//! (one definition, so a "median" means the same in every report).

/// Nearest-rank quantile `q` ∈ [0, 1] of `xs` (sorts in place); 0 for an empty slice.
pub fn quantile(xs: &mut [f64], q: f64) -> f64 {
    xs.sort_by(f64::total_cmp);
    quantile_of_sorted(xs, q)
}

/// [`quantile`] of a slice already sorted ascending (several quantiles, one sort).
pub fn quantile_of_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    sorted[((sorted.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize]
}

/// Median (the mean of the two middle values for an even count; sorts in place); 0 for an
/// empty slice.
pub fn median(xs: &mut [f64]) -> f64 {
    if xs.is_empty() {
        return 0.0;
    }
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n % 2 == 1 { xs[n / 2] } else { 0.5 * (xs[n / 2 - 1] + xs[n / 2]) }
}

/// Arithmetic mean; 0 for an empty slice. For a per-frame time it is what a cost paid on some
/// frames only (a keyframe's local mapping) adds to every frame, which the median does not see.
pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return 0.0;
    }
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// z of a two-sided 95 % interval.
const Z_95: f64 = 1.959_963_984_540_054;

/// The 95 % Wilson score interval of `successes` out of `n` (as shares); (0, 1) for n = 0.
///
/// Unlike the normal approximation it stays inside [0, 1] and is honest at 0 % and 100 %, the
/// rates a navigation policy often has.
pub fn wilson_interval(successes: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (successes.min(n) as f64, n as f64);
    let p = k / n;
    let z2 = Z_95 * Z_95;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z_95 / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_and_medians_of_known_samples() {
        let mut v = vec![5.0, 1.0, 4.0, 2.0, 3.0];
        assert_eq!(median(&mut v), 3.0);
        assert_eq!(quantile(&mut v, 0.0), 1.0);
        assert_eq!(quantile(&mut v, 1.0), 5.0);
        assert_eq!(quantile(&mut v, 0.5), 3.0);
        let mut even = vec![4.0, 1.0, 3.0, 2.0];
        assert_eq!(median(&mut even), 2.5);
        let mut hundred: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(&mut hundred, 0.99), 99.0);
        assert_eq!(median(&mut []), 0.0);
        assert_eq!(quantile(&mut [], 0.5), 0.0);
        // One slow frame in ten moves the mean and not the median.
        let frames = [2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 22.0];
        assert_eq!(mean(&frames), 4.0);
        assert_eq!(median(&mut frames.to_vec()), 2.0);
        assert_eq!(mean(&[]), 0.0);
    }

    #[test]
    fn wilson_intervals_match_published_values() {
        // 4 of 100: 1.6–9.8 % (the textbook value); 0 of 100: 0–3.7 %; 50 of 100: 40.4–59.6 %.
        let close = |(a, b): (f64, f64), (x, y): (f64, f64)| (a - x).abs() < 5e-4 && (b - y).abs() < 5e-4;
        assert!(close(wilson_interval(4, 100), (0.0157, 0.0984)), "{:?}", wilson_interval(4, 100));
        assert!(close(wilson_interval(0, 100), (0.0, 0.0370)), "{:?}", wilson_interval(0, 100));
        assert!(close(wilson_interval(50, 100), (0.4038, 0.5962)), "{:?}", wilson_interval(50, 100));
        assert_eq!(wilson_interval(0, 0), (0.0, 1.0));
        let (lo, hi) = wilson_interval(100, 100);
        assert!(hi == 1.0 && (lo - 0.9630).abs() < 5e-4);
    }
}

//! Descriptor matching: by projection (motion model, local map) and by brute force with a ratio
//! test (reference keyframe, relocalisation), with ORB-SLAM2's rotation-consistency check.

use crate::orb::{Descriptor, KeyPoint, hamming};

/// Accept a match at or below this Hamming distance.
pub const TH_HIGH: u32 = 100;
/// Strict matches (brute force).
pub const TH_LOW: u32 = 50;
/// Bins of the orientation-difference histogram.
const HISTO_BINS: usize = 30;

/// Keeps matches whose keypoint-orientation change falls in the three most populated bins
/// (a rigid motion rotates all features alike). `pairs` are (query keypoint, train keypoint).
pub fn rotation_consistent(pairs: &mut Vec<(usize, usize)>, query: &[KeyPoint], train: &[KeyPoint]) {
    if pairs.len() < 3 {
        return;
    }
    let bin_of = |&(q, t): &(usize, usize)| {
        let d = (query[q].angle - train[t].angle).rem_euclid(std::f32::consts::TAU);
        ((d / std::f32::consts::TAU * HISTO_BINS as f32) as usize).min(HISTO_BINS - 1)
    };
    let mut hist = [0usize; HISTO_BINS];
    for p in pairs.iter() {
        hist[bin_of(p)] += 1;
    }
    let mut order: Vec<usize> = (0..HISTO_BINS).collect();
    order.sort_by_key(|&b| std::cmp::Reverse(hist[b]));
    let max = hist[order[0]];
    // ORB-SLAM2: the second and third maxima count only if they reach 10 % of the first.
    let keep: Vec<usize> = order.iter().take(3).copied().filter(|&b| hist[b] as f64 >= 0.1 * max as f64).collect();
    pairs.retain(|p| keep.contains(&bin_of(p)));
}

/// Best and second-best distance of `d` among `candidates` (indices into `descs`).
pub fn best_two(
    d: &Descriptor,
    candidates: impl Iterator<Item = usize>,
    descs: &[Descriptor],
) -> (u32, u32, Option<usize>) {
    let (mut best, mut second, mut idx) = (u32::MAX, u32::MAX, None);
    for c in candidates {
        let dist = hamming(d, &descs[c]);
        if dist < best {
            second = best;
            best = dist;
            idx = Some(c);
        } else if dist < second {
            second = dist;
        }
    }
    (best, second, idx)
}

/// Brute-force matching of `query` descriptors against `train` ones: nearest neighbour within
/// `max_dist`, a Lowe ratio test, and one-to-one (the closer query wins a contested train).
pub fn match_brute_force(query: &[Descriptor], train: &[Descriptor], max_dist: u32, ratio: f32) -> Vec<(usize, usize)> {
    let mut best_for_train: Vec<Option<(u32, usize)>> = vec![None; train.len()];
    for (q, d) in query.iter().enumerate() {
        let (best, second, idx) = best_two(d, 0..train.len(), train);
        let Some(t) = idx else { continue };
        if best > max_dist || (best as f32) >= ratio * second as f32 {
            continue;
        }
        match best_for_train[t] {
            Some((b, _)) if b <= best => {}
            _ => best_for_train[t] = Some((best, q)),
        }
    }
    best_for_train.iter().enumerate().filter_map(|(t, m)| m.map(|(_, q)| (q, t))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use slamnav_util::rng::SplitMix64;

    fn random_desc(rng: &mut SplitMix64) -> Descriptor {
        [rng.next_u64(), rng.next_u64(), rng.next_u64(), rng.next_u64()]
    }

    fn flip_bits(d: &Descriptor, n: usize, rng: &mut SplitMix64) -> Descriptor {
        let mut o = *d;
        for _ in 0..n {
            let b = rng.below(256) as usize;
            o[b / 64] ^= 1 << (b % 64);
        }
        o
    }

    #[test]
    fn brute_force_finds_noisy_copies_and_rejects_strangers() {
        let mut rng = SplitMix64::new(4);
        let train: Vec<Descriptor> = (0..200).map(|_| random_desc(&mut rng)).collect();
        let mut query: Vec<Descriptor> = train.iter().take(100).map(|d| flip_bits(d, 12, &mut rng)).collect();
        query.extend((0..50).map(|_| random_desc(&mut rng)));
        let m = match_brute_force(&query, &train, TH_LOW, 0.7);
        assert!(m.len() >= 95, "{} matches", m.len());
        assert!(m.iter().all(|&(q, t)| q == t), "every match is the right one");
    }

    #[test]
    fn one_to_one() {
        let mut rng = SplitMix64::new(8);
        let t = random_desc(&mut rng);
        let train = vec![t, random_desc(&mut rng)];
        let query = vec![flip_bits(&t, 10, &mut rng), flip_bits(&t, 3, &mut rng)];
        let m = match_brute_force(&query, &train, TH_LOW, 0.9);
        assert_eq!(m, vec![(1, 0)], "the closer query keeps the train descriptor");
    }

    #[test]
    fn rotation_histogram_drops_inconsistent_matches() {
        let kp = |angle: f32| KeyPoint { x: 0.0, y: 0.0, level: 0, angle, response: 0.0 };
        let query: Vec<KeyPoint> =
            (0..40).map(|i| kp(if i < 35 { 0.5 } else { 2.5 + (i - 35) as f32 * 0.4 })).collect();
        let train: Vec<KeyPoint> = (0..40).map(|_| kp(0.3)).collect();
        let mut pairs: Vec<(usize, usize)> = (0..40).map(|i| (i, i)).collect();
        rotation_consistent(&mut pairs, &query, &train);
        assert_eq!(pairs.len(), 35);
    }
}

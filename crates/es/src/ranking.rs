//! Sorting, ranking and recombination weights.

use serde::{Deserialize, Serialize};

/// Indices that sort `fitness` ascending (best first); stable, NaN-free input
/// assumed (`tell` rejects NaN), `+inf` sorts last.
pub fn argsort(fitness: &[f64], idx: &mut Vec<usize>) {
    idx.clear();
    idx.extend(0..fitness.len());
    idx.sort_by(|&a, &b| fitness[a].total_cmp(&fitness[b]));
}

/// How the log-linear recombination weights are anchored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeightScheme {
    /// `w_i ∝ ln(μ+1) − ln i` (Li & Zhang 2018, the R1-ES paper).
    #[default]
    LiZhang,
    /// `w_i ∝ ln((λ+1)/2) − ln i` (PyPop7's `ES._compute_weights`, as in
    /// CMA-ES). Equal to `LiZhang` for odd λ.
    Pypop7,
}

/// μ = ⌊λ/2⌋ (at least 1).
pub fn parents(lambda: usize) -> usize {
    (lambda / 2).max(1)
}

/// The μ = ⌊λ/2⌋ positive recombination weights (summing to 1) and
/// μ_eff = 1/Σw_i² (eq. 12's μ_w).
pub fn recombination_weights(lambda: usize, scheme: WeightScheme) -> (Vec<f64>, f64) {
    let mu = parents(lambda);
    let base = match scheme {
        WeightScheme::LiZhang => ((mu + 1) as f64).ln(),
        WeightScheme::Pypop7 => ((lambda as f64 + 1.0) / 2.0).ln(),
    };
    let raw: Vec<f64> = (1..=mu).map(|i| base - (i as f64).ln()).collect();
    let sum: f64 = raw.iter().sum();
    let w: Vec<f64> = raw.iter().map(|r| r / sum).collect();
    let mu_eff = 1.0 / w.iter().map(|x| x * x).sum::<f64>();
    (w, mu_eff)
}

/// Rank-based success rule, eq. (13), as PyPop7's `R1ES._update_distribution`:
/// the best `k = w.len()` of the previous generation (`prev_sorted`, ascending)
/// and of the current one (`cur_sorted`, ascending) are merged and ranked
/// 1..2k (ties: the previous generation first, a stable sort of
/// `prev ++ cur` as NumPy's `argsort` gives for these sizes); `R_t(i)` and
/// `R_{t+1}(i)` are the ranks of the i-th best of each, and
/// `q = (1/k) Σ w_i (R_t(i) − R_{t+1}(i)) ∈ [−1, 1]`, positive when the
/// current generation is better.
pub fn success_rank_difference(prev_sorted: &[f64], cur_sorted: &[f64], w: &[f64]) -> f64 {
    let k = w.len();
    debug_assert!(prev_sorted.len() >= k && cur_sorted.len() >= k);
    // Merge two sorted runs; ranks are 1-based positions in the merged order.
    let (mut i, mut j, mut pos) = (0usize, 0usize, 1usize);
    let mut q = 0.0;
    while i < k || j < k {
        let take_prev = j >= k || (i < k && prev_sorted[i].total_cmp(&cur_sorted[j]).is_le());
        if take_prev {
            q += w[i] * pos as f64; // R_t(i+1) = pos
            i += 1;
        } else {
            q -= w[j] * pos as f64; // R_{t+1}(j+1) = pos
            j += 1;
        }
        pos += 1;
    }
    q / k as f64
}

/// Mid-ranks (1-based, ties share the average of the positions they span) of
/// every value of `a ++ b` in their merged set; returns the sums of the ranks
/// of `a`'s and of `b`'s members.
pub fn merged_rank_sums(a: &[f64], b: &[f64]) -> (f64, f64) {
    // (value, from_b)
    let mut all: Vec<(f64, bool)> = a
        .iter()
        .map(|&v| (v, false))
        .chain(b.iter().map(|&v| (v, true)))
        .collect();
    all.sort_by(|x, y| x.0.total_cmp(&y.0));
    let (mut sum_a, mut sum_b) = (0.0, 0.0);
    let mut start = 0;
    while start < all.len() {
        let mut end = start + 1;
        while end < all.len() && all[end].0.total_cmp(&all[start].0).is_eq() {
            end += 1;
        }
        // positions start+1 ..= end share their mean rank
        let rank = (start + 1 + end) as f64 / 2.0;
        for item in &all[start..end] {
            if item.1 {
                sum_b += rank;
            } else {
                sum_a += rank;
            }
        }
        start = end;
    }
    (sum_a, sum_b)
}

/// Mid-ranks of the values of `v` (1-based), in input order.
pub fn midranks(v: &[f64]) -> Vec<f64> {
    let mut idx = Vec::new();
    argsort(v, &mut idx);
    let mut ranks = vec![0.0; v.len()];
    let mut start = 0;
    while start < idx.len() {
        let mut end = start + 1;
        while end < idx.len() && v[idx[end]].total_cmp(&v[idx[start]]).is_eq() {
            end += 1;
        }
        let rank = (start + 1 + end) as f64 / 2.0;
        for &i in &idx[start..end] {
            ranks[i] = rank;
        }
        start = end;
    }
    ranks
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn weights_known_values() {
        // λ = 10, μ = 5, LiZhang: ln 6 − ln i.
        let (w, mu_eff) = recombination_weights(10, WeightScheme::LiZhang);
        let raw: Vec<f64> = (1..=5).map(|i| 6f64.ln() - (i as f64).ln()).collect();
        let s: f64 = raw.iter().sum();
        for (a, b) in w.iter().zip(&raw) {
            assert_relative_eq!(*a, b / s, epsilon = 1e-15);
        }
        assert_relative_eq!(mu_eff, 1.0 / w.iter().map(|x| x * x).sum::<f64>());
        // PyPop7 anchors at ln(5.5) for λ = 10 and agrees with LiZhang for odd λ.
        let (wp, _) = recombination_weights(10, WeightScheme::Pypop7);
        assert!(wp[0] > w[0]);
        assert_eq!(
            recombination_weights(11, WeightScheme::Pypop7).0,
            recombination_weights(11, WeightScheme::LiZhang).0
        );
    }

    #[test]
    fn success_rule_extremes() {
        let (w, _) = recombination_weights(10, WeightScheme::LiZhang);
        let prev = [5.0, 6.0, 7.0, 8.0, 9.0];
        let better = [0.0, 1.0, 2.0, 3.0, 4.0];
        assert_relative_eq!(
            success_rank_difference(&prev, &better, &w),
            1.0,
            epsilon = 1e-12
        );
        assert_relative_eq!(
            success_rank_difference(&better, &prev, &w),
            -1.0,
            epsilon = 1e-12
        );
        // Interleaved, previous first in each pair: each R_t(i) − R_{t+1}(i) = −1.
        let cur = [5.5, 6.5, 7.5, 8.5, 9.5];
        assert_relative_eq!(
            success_rank_difference(&prev, &cur, &w),
            -1.0 / 5.0,
            epsilon = 1e-12
        );
    }

    #[test]
    fn success_rule_matches_pypop7_formula() {
        // A direct transcription of PyPop7's argsort-based code.
        let (w, _) = recombination_weights(8, WeightScheme::LiZhang);
        let prev = [0.1, 0.4, 0.5, 2.0];
        let cur = [0.2, 0.3, 0.45, 3.0];
        let merged: Vec<f64> = prev.iter().chain(&cur).copied().collect();
        let mut r = Vec::new();
        argsort(&merged, &mut r);
        let rr: Vec<usize> = (1..=8).collect();
        let rp: Vec<f64> = (0..8).filter(|&k| r[k] < 4).map(|k| rr[k] as f64).collect();
        let rc: Vec<f64> = (0..8)
            .filter(|&k| r[k] >= 4)
            .map(|k| rr[k] as f64)
            .collect();
        let q: f64 = (0..4).map(|i| w[i] * (rp[i] - rc[i])).sum::<f64>() / 4.0;
        assert_relative_eq!(success_rank_difference(&prev, &cur, &w), q, epsilon = 1e-14);
    }

    #[test]
    fn midranks_handle_ties() {
        assert_eq!(midranks(&[3.0, 1.0, 3.0, 2.0]), vec![3.5, 1.0, 3.5, 2.0]);
        let (a, b) = merged_rank_sums(&[1.0, 1.0], &[1.0, 1.0, 1.0]);
        assert_relative_eq!(a, 2.0 * 3.0);
        assert_relative_eq!(b, 3.0 * 3.0);
    }
}

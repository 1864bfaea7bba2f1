//! Statistics over seeds: mean, sample standard deviation, linear
//! interpolation, the trapezoid mean of a curve, a seeded bootstrap CI of the
//! mean, Welch's unequal-variance t-test, the paired t-test, and the
//! probability of improvement across tasks with its stratified bootstrap CI
//! (Agarwal et al. 2021, "Deep reinforcement learning at the edge of the
//! statistical precipice", the `rliable` library's
//! `probability_of_improvement`).

/// Arithmetic mean (NaN for an empty slice).
pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// Sample variance with Bessel's correction (n − 1); 0 for n < 2.
pub fn sample_var(xs: &[f64]) -> f64 {
    if xs.len() < 2 {
        return 0.0;
    }
    let m = mean(xs);
    xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64
}

/// Sample standard deviation (n − 1); 0 for n < 2.
pub fn sample_std(xs: &[f64]) -> f64 {
    sample_var(xs).sqrt()
}

/// Linear interpolation of the curve (xs, ys) at x; xs increasing. Outside
/// the range the end value is held.
pub fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    debug_assert_eq!(xs.len(), ys.len());
    match xs.len() {
        0 => f64::NAN,
        _ if x <= xs[0] => ys[0],
        n if x >= xs[n - 1] => ys[n - 1],
        _ => {
            // First index with xs[i] > x; xs[i-1] <= x < xs[i].
            let i = xs.partition_point(|&v| v <= x);
            let (x0, x1, y0, y1) = (xs[i - 1], xs[i], ys[i - 1], ys[i]);
            y0 + (y1 - y0) * (x - x0) / (x1 - x0)
        }
    }
}

/// Area under (xs, ys) by the trapezoid rule divided by the range of xs: the
/// mean return over training. A single point gives its value.
pub fn trapezoid_mean(xs: &[f64], ys: &[f64]) -> f64 {
    match xs.len() {
        0 => f64::NAN,
        1 => ys[0],
        n => {
            let area: f64 = (1..n)
                .map(|i| 0.5 * (ys[i] + ys[i - 1]) * (xs[i] - xs[i - 1]))
                .sum();
            area / (xs[n - 1] - xs[0])
        }
    }
}

/// SplitMix64: a small, seeded generator for the bootstrap (results must not
/// depend on a global generator).
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        // Multiply-shift: unbiased enough for n ≪ 2^64.
        ((self.next() as u128 * n as u128) >> 64) as usize
    }
}

/// Percentile bootstrap confidence interval of the mean of `xs` at `level`
/// (e.g. 0.95), from `resamples` seeded resamples. (mean, mean) for n < 2.
pub fn bootstrap_ci(xs: &[f64], level: f64, resamples: usize, seed: u64) -> (f64, f64) {
    let m = mean(xs);
    if xs.len() < 2 || resamples == 0 {
        return (m, m);
    }
    let mut rng = SplitMix64(seed);
    let mut means: Vec<f64> = (0..resamples)
        .map(|_| (0..xs.len()).map(|_| xs[rng.below(xs.len())]).sum::<f64>() / xs.len() as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let alpha = (1.0 - level) / 2.0;
    (quantile(&means, alpha), quantile(&means, 1.0 - alpha))
}

/// P(X > Y) on one task: the share of (x, y) pairs, one seed of each, with
/// x > y, ties counting one half (the Mann–Whitney U statistic over n·m).
/// NaN when either sample is empty.
pub fn prob_greater(xs: &[f64], ys: &[f64]) -> f64 {
    if xs.is_empty() || ys.is_empty() {
        return f64::NAN;
    }
    let wins: f64 = xs
        .iter()
        .flat_map(|x| {
            ys.iter().map(move |y| match x.partial_cmp(y) {
                Some(std::cmp::Ordering::Greater) => 1.0,
                Some(std::cmp::Ordering::Equal) => 0.5,
                _ => 0.0,
            })
        })
        .sum();
    wins / (xs.len() * ys.len()) as f64
}

/// The probability of improvement of X over Y across tasks: the mean over
/// tasks of [`prob_greater`], each task given as (X's seeds, Y's seeds).
pub fn prob_improvement(tasks: &[(&[f64], &[f64])]) -> f64 {
    mean(
        &tasks
            .iter()
            .map(|(x, y)| prob_greater(x, y))
            .collect::<Vec<_>>(),
    )
}

/// Percentile CI at `level` of [`prob_improvement`] by the stratified
/// bootstrap: each resample draws, within every task and independently for X
/// and Y, as many seeds as it has, with replacement. (p, p) when no task has
/// two seeds on either side.
pub fn prob_improvement_ci(
    tasks: &[(&[f64], &[f64])],
    level: f64,
    resamples: usize,
    seed: u64,
) -> (f64, f64) {
    let p = prob_improvement(tasks);
    if resamples == 0 || tasks.iter().all(|(x, y)| x.len() < 2 && y.len() < 2) {
        return (p, p);
    }
    let mut rng = SplitMix64(seed);
    let mut draw =
        |v: &[f64]| -> Vec<f64> { (0..v.len()).map(|_| v[rng.below(v.len())]).collect() };
    let mut ps: Vec<f64> = (0..resamples)
        .map(|_| {
            let re: Vec<(Vec<f64>, Vec<f64>)> =
                tasks.iter().map(|(x, y)| (draw(x), draw(y))).collect();
            let views: Vec<(&[f64], &[f64])> = re
                .iter()
                .map(|(x, y)| (x.as_slice(), y.as_slice()))
                .collect();
            prob_improvement(&views)
        })
        .collect();
    ps.sort_by(f64::total_cmp);
    let alpha = (1.0 - level) / 2.0;
    (quantile(&ps, alpha), quantile(&ps, 1.0 - alpha))
}

/// Linear-interpolated quantile of sorted values.
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let pos = p * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// The result of Welch's t-test of mean(a) − mean(b).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Welch {
    /// t = (mean a − mean b) / sqrt(var a / n_a + var b / n_b).
    pub t: f64,
    /// Welch–Satterthwaite degrees of freedom.
    pub df: f64,
    /// Two-sided p-value: P(|T_df| ≥ |t|).
    pub p: f64,
}

/// Welch's two-sample t-test (unequal variances, two-sided). `None` when
/// either sample has fewer than 2 values.
///
/// When both samples have zero variance the statistic is undefined: equal
/// means give p = 1, different means p = 0 (t = ±∞, df = n_a + n_b − 2).
pub fn welch_t_test(a: &[f64], b: &[f64]) -> Option<Welch> {
    if a.len() < 2 || b.len() < 2 {
        return None;
    }
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (va, vb) = (sample_var(a) / na, sample_var(b) / nb);
    let diff = mean(a) - mean(b);
    let se2 = va + vb;
    if se2 <= 0.0 {
        let df = na + nb - 2.0;
        return Some(if diff == 0.0 {
            Welch { t: 0.0, df, p: 1.0 }
        } else {
            Welch {
                t: diff.signum() * f64::INFINITY,
                df,
                p: 0.0,
            }
        });
    }
    let t = diff / se2.sqrt();
    let df = se2 * se2 / (va * va / (na - 1.0) + vb * vb / (nb - 1.0));
    Some(Welch {
        t,
        df,
        p: student_t_two_sided_p(t, df),
    })
}

/// The result of a paired t-test of mean(a − b) = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairedT {
    /// t = mean(d) / (sd(d) / √n), d = a − b pair by pair.
    pub t: f64,
    /// n − 1.
    pub df: f64,
    /// Two-sided p-value: P(|T_df| ≥ |t|).
    pub p: f64,
}

/// The paired (one-sample on the differences) two-sided t-test of
/// `a[i] − b[i]`, pair i being `a[i]` and `b[i]`. `None` when the slices
/// differ in length or hold fewer than 2 pairs.
///
/// When every difference is the same the statistic is undefined: all zero
/// gives p = 1, otherwise p = 0 (t = ±∞).
pub fn paired_t_test(a: &[f64], b: &[f64]) -> Option<PairedT> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let n = d.len() as f64;
    let df = n - 1.0;
    let m = mean(&d);
    let se2 = sample_var(&d) / n;
    if se2 <= 0.0 {
        return Some(if m == 0.0 {
            PairedT { t: 0.0, df, p: 1.0 }
        } else {
            PairedT {
                t: m.signum() * f64::INFINITY,
                df,
                p: 0.0,
            }
        });
    }
    let t = m / se2.sqrt();
    Some(PairedT {
        t,
        df,
        p: student_t_two_sided_p(t, df),
    })
}

/// P(|T| ≥ |t|) for Student's t with `df` degrees of freedom:
/// I_{df/(df+t²)}(df/2, 1/2), the regularized incomplete beta function (statrs).
pub fn student_t_two_sided_p(t: f64, df: f64) -> f64 {
    if !t.is_finite() {
        return if t.is_nan() { f64::NAN } else { 0.0 };
    }
    let x = df / (df + t * t);
    statrs::function::beta::beta_reg(df / 2.0, 0.5, x).clamp(0.0, 1.0)
}

/// The smallest difference of means that Welch's two-sided test at level
/// `alpha` detects with probability `power`, for samples with the spread of
/// `a` and `b`: (t_{1−α/2, df} + t_{power, df}) · se, with se and df as in
/// [`welch_t_test`] (the usual approximation of the noncentral t). `None`
/// when either sample has fewer than 2 values; 0 when both have no spread.
pub fn welch_mde(a: &[f64], b: &[f64], alpha: f64, power: f64) -> Option<f64> {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    if a.len() < 2 || b.len() < 2 {
        return None;
    }
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (va, vb) = (sample_var(a) / na, sample_var(b) / nb);
    let se2 = va + vb;
    if se2 <= 0.0 {
        return Some(0.0);
    }
    let df = se2 * se2 / (va * va / (na - 1.0) + vb * vb / (nb - 1.0));
    let t = StudentsT::new(0.0, 1.0, df).ok()?;
    Some((t.inverse_cdf(1.0 - alpha / 2.0) + t.inverse_cdf(power)) * se2.sqrt())
}

/// Holm–Bonferroni adjusted p-values of a family of tests, in the order
/// given: the i-th smallest p is multiplied by (m − i) (i from 0), made
/// monotone, and capped at 1. A NaN p stays NaN and does not count in m.
pub fn holm_adjust(ps: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..ps.len()).filter(|&i| !ps[i].is_nan()).collect();
    idx.sort_by(|&a, &b| ps[a].total_cmp(&ps[b]));
    let m = idx.len();
    let mut out = vec![f64::NAN; ps.len()];
    let mut running = 0.0f64;
    for (rank, &i) in idx.iter().enumerate() {
        running = running.max(((m - rank) as f64 * ps[i]).min(1.0));
        out[i] = running;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn mean_std_interp_trapezoid() {
        assert_relative_eq!(mean(&[1.0, 2.0, 3.0, 4.0]), 2.5);
        // var = ((1.5² + 0.5²) × 2) / 3 = 5/3
        assert_relative_eq!(
            sample_var(&[1.0, 2.0, 3.0, 4.0]),
            5.0 / 3.0,
            epsilon = 1e-15
        );
        assert_eq!(sample_std(&[7.0]), 0.0);
        let (xs, ys) = ([0.0, 10.0, 30.0], [0.0, 10.0, -10.0]);
        assert_relative_eq!(interp(&xs, &ys, 5.0), 5.0);
        assert_relative_eq!(interp(&xs, &ys, 20.0), 0.0);
        assert_relative_eq!(interp(&xs, &ys, 10.0), 10.0);
        assert_relative_eq!(interp(&xs, &ys, -1.0), 0.0);
        assert_relative_eq!(interp(&xs, &ys, 99.0), -10.0);
        // Area: 0.5·10·10 + 0.5·(10 − 10)·20 = 50, over a range of 30.
        assert_relative_eq!(trapezoid_mean(&xs, &ys), 50.0 / 30.0);
        // A constant curve's mean is the constant; a line's is its midpoint value.
        assert_relative_eq!(trapezoid_mean(&[0.0, 1.0, 5.0], &[3.0, 3.0, 3.0]), 3.0);
        assert_relative_eq!(trapezoid_mean(&[0.0, 2.0, 4.0], &[0.0, 2.0, 4.0]), 2.0);
        assert_relative_eq!(trapezoid_mean(&[5.0], &[7.0]), 7.0);
    }

    /// Closed forms: df = 1 is Cauchy, p = 1 − (2/π)·atan|t|; df = 2 has
    /// p = 1 − |t| / sqrt(2 + t²).
    #[test]
    fn student_t_p_matches_closed_forms() {
        for t in [0.0, 0.3, 1.0, 2.5, 12.7, -4.0] {
            let p1 = 1.0 - 2.0 / std::f64::consts::PI * f64::atan(f64::abs(t));
            assert_relative_eq!(student_t_two_sided_p(t, 1.0), p1, epsilon = 1e-12);
            let p2 = 1.0 - f64::abs(t) / (2.0 + t * t).sqrt();
            assert_relative_eq!(student_t_two_sided_p(t, 2.0), p2, epsilon = 1e-12);
        }
        // Large df approaches the normal: P(|Z| ≥ 1.959964) = 0.05.
        assert_relative_eq!(
            student_t_two_sided_p(1.959_963_984_540_054, 1e7),
            0.05,
            epsilon = 1e-6
        );
    }

    #[test]
    fn welch_by_hand() {
        // Two samples of two with equal variance: df = 2 exactly.
        // a = [0, 2], b = [1, 3]: means 1, 2; var 2 each; se = sqrt(1 + 1); t = −1/√2.
        let w = welch_t_test(&[0.0, 2.0], &[1.0, 3.0]).unwrap();
        assert_relative_eq!(w.t, -1.0 / 2f64.sqrt(), epsilon = 1e-14);
        assert_relative_eq!(w.df, 2.0, epsilon = 1e-12);
        let t = w.t.abs();
        assert_relative_eq!(w.p, 1.0 - t / (2.0 + t * t).sqrt(), epsilon = 1e-12);
        // Unequal variances, computed by hand: a = [1..5], b = [2, 4, .., 10]:
        // var/n = 0.5 and 2; t = −3/√2.5; df = 6.25 / (0.25/4 + 4/4) = 5.882352941...
        let w = welch_t_test(&[1.0, 2.0, 3.0, 4.0, 5.0], &[2.0, 4.0, 6.0, 8.0, 10.0]).unwrap();
        assert_relative_eq!(w.t, -3.0 / 2.5f64.sqrt(), epsilon = 1e-14);
        assert_relative_eq!(w.df, 6.25 / 1.0625, epsilon = 1e-12);
        // The p-value, against a numerical integral of the t density (no SciPy here).
        assert_relative_eq!(w.p, numeric_p(w.t, w.df), epsilon = 1e-6);
        // Symmetry and degenerate cases.
        let w2 = welch_t_test(&[2.0, 4.0, 6.0, 8.0, 10.0], &[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        assert_relative_eq!(w2.t, -w.t);
        assert_relative_eq!(w2.p, w.p);
        assert!(welch_t_test(&[1.0], &[1.0, 2.0]).is_none());
        assert_eq!(welch_t_test(&[1.0, 1.0], &[1.0, 1.0]).unwrap().p, 1.0);
        assert_eq!(welch_t_test(&[1.0, 1.0], &[2.0, 2.0]).unwrap().p, 0.0);
    }

    /// 2·∫_{|t|}^{∞} pdf, by Simpson's rule on u = atan(x) (independent of the beta function).
    fn numeric_p(t: f64, df: f64) -> f64 {
        let ln_c = statrs::function::gamma::ln_gamma((df + 1.0) / 2.0)
            - statrs::function::gamma::ln_gamma(df / 2.0)
            - 0.5 * (df * std::f64::consts::PI).ln();
        let pdf = |x: f64| (ln_c - (df + 1.0) / 2.0 * (1.0 + x * x / df).ln()).exp();
        let (a, b) = (t.abs().atan(), std::f64::consts::FRAC_PI_2);
        let n = 20_000;
        let h = (b - a) / n as f64;
        let f = |u: f64| {
            if u >= b {
                0.0
            } else {
                pdf(u.tan()) / u.cos().powi(2)
            }
        };
        let mut s = f(a) + f(b);
        for i in 1..n {
            s += f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        2.0 * s * h / 3.0
    }

    /// Hand-computed cases; the p-values against the closed forms of the t
    /// distribution at df = 2 and df = 4 and against the numerical integral.
    #[test]
    fn paired_t_by_hand() {
        // d = [1, 2, 3]: mean 2, sd 1, se = 1/√3, t = 2√3, df = 2;
        // p = 1 − t / √(2 + t²) = 0.0741799.
        let p = paired_t_test(&[5.0, 7.0, 12.0], &[4.0, 5.0, 9.0]).unwrap();
        assert_relative_eq!(p.t, 2.0 * 3f64.sqrt(), epsilon = 1e-12);
        assert_eq!(p.df, 2.0);
        assert_relative_eq!(p.p, 0.074_179_900_227_448_6, epsilon = 1e-12);
        // d = [1, 2, 3, 4, 10] (b's seeds far apart, so Welch sees nothing):
        // mean 4, var 50/4, se = √2.5, t = 4/√2.5, df = 4;
        // p = 1 − (3/4)·(t/√u)·(1 − t²/(12u)), u = 1 + t²/4: 0.0646769.
        let b = [100.0, -50.0, 0.0, 300.0, 20.0];
        let a: Vec<f64> = b
            .iter()
            .zip([1.0, 2.0, 3.0, 4.0, 10.0])
            .map(|(x, d)| x + d)
            .collect();
        let p = paired_t_test(&a, &b).unwrap();
        assert_relative_eq!(p.t, 4.0 / 2.5f64.sqrt(), epsilon = 1e-12);
        assert_eq!(p.df, 4.0);
        assert_relative_eq!(p.p, 0.064_676_893_956_353_1, epsilon = 1e-12);
        assert_relative_eq!(p.p, numeric_p(p.t, p.df), epsilon = 1e-6);
        assert!(welch_t_test(&a, &b).unwrap().p > 0.9);
        // The order of a pair matters, the order of the pairs does not.
        let q = paired_t_test(&b, &a).unwrap();
        assert_relative_eq!(q.t, -p.t);
        assert_relative_eq!(q.p, p.p);
        let (mut ra, mut rb) = (a.clone(), b.to_vec());
        ra.reverse();
        rb.reverse();
        assert_relative_eq!(paired_t_test(&ra, &rb).unwrap().t, p.t, epsilon = 1e-12);
        // Degenerate and bad input.
        assert!(paired_t_test(&[1.0], &[0.0]).is_none());
        assert!(paired_t_test(&[1.0, 2.0], &[0.0]).is_none());
        assert_eq!(paired_t_test(&[1.0, 2.0], &[1.0, 2.0]).unwrap().p, 1.0);
        let c = paired_t_test(&[3.0, 4.0], &[1.0, 2.0]).unwrap();
        assert_eq!((c.t, c.p), (f64::INFINITY, 0.0));
    }

    #[test]
    fn mde_by_hand() {
        // Variances 2.5, n = 5 each: se = 1, df = 8; t_0.975 = 2.306, t_0.8 = 0.889.
        let a = [1.0, 2.0, 3.0, 4.0, 5.0];
        let b = [11.0, 12.0, 13.0, 14.0, 15.0];
        let m = welch_mde(&a, &b, 0.05, 0.8).unwrap();
        assert_relative_eq!(m, 2.306_004 + 0.888_9, epsilon = 1e-3);
        // Stricter level or more power: larger; no spread: 0; n < 2: none.
        assert!(welch_mde(&a, &b, 0.01, 0.8).unwrap() > m);
        assert!(welch_mde(&a, &b, 0.05, 0.9).unwrap() > m);
        assert_eq!(welch_mde(&[1.0, 1.0], &[2.0, 2.0], 0.05, 0.8), Some(0.0));
        assert_eq!(welch_mde(&[1.0], &b, 0.05, 0.8), None);
    }

    #[test]
    fn holm_by_hand() {
        // p sorted 0.01, 0.02, 0.04 (m = 3): 0.03, 0.04, 0.04 (monotone).
        let adj = holm_adjust(&[0.04, 0.01, f64::NAN, 0.02]);
        assert_relative_eq!(adj[1], 0.03, epsilon = 1e-12);
        assert_relative_eq!(adj[3], 0.04, epsilon = 1e-12);
        assert_relative_eq!(adj[0], 0.04, epsilon = 1e-12);
        assert!(adj[2].is_nan());
        assert_eq!(holm_adjust(&[0.6, 0.9]), vec![1.0, 1.0]);
        assert!(holm_adjust(&[]).is_empty());
    }

    #[test]
    fn bootstrap_is_seeded_and_brackets_the_mean() {
        let xs = [1.0, 2.0, 3.0, 4.0, 10.0];
        let (lo, hi) = bootstrap_ci(&xs, 0.95, 2000, 7);
        assert_eq!((lo, hi), bootstrap_ci(&xs, 0.95, 2000, 7));
        assert!(
            lo < mean(&xs) && mean(&xs) < hi && lo >= 1.0 && hi <= 10.0,
            "{lo} {hi}"
        );
        assert_eq!(bootstrap_ci(&[3.0], 0.95, 100, 0), (3.0, 3.0));
    }

    #[test]
    fn prob_greater_counts_pairs_and_half_ties() {
        // x = 1: beats 0 only; x = 2: ties 2 twice, beats 0; x = 3: beats all.
        assert_relative_eq!(
            prob_greater(&[1.0, 2.0, 3.0], &[2.0, 2.0, 0.0]),
            6.0 / 9.0,
            epsilon = 1e-12
        );
        assert_eq!(prob_greater(&[5.0], &[1.0, 2.0]), 1.0);
        assert_eq!(prob_greater(&[1.0, 2.0], &[5.0]), 0.0);
        assert!(prob_greater(&[], &[1.0]).is_nan());
        // Symmetry: P(X > Y) + P(Y > X) = 1.
        let (x, y) = ([0.3, 1.7, 2.0, 2.0], [2.0, 0.1, 5.0]);
        assert_relative_eq!(
            prob_greater(&x, &y) + prob_greater(&y, &x),
            1.0,
            epsilon = 1e-12
        );
    }

    #[test]
    fn prob_improvement_averages_tasks_and_its_ci_is_seeded_and_brackets_it() {
        let (a1, b1) = ([10.0, 11.0, 12.0, 9.0, 13.0], [1.0, 2.0, 3.0, 4.0, 5.0]);
        let (a2, b2) = ([1.0, 2.0, 3.0, 4.0, 5.0], [1.5, 2.5, 3.5, 4.5, 0.5]);
        let tasks: [(&[f64], &[f64]); 2] = [(&a1, &b1), (&a2, &b2)];
        let p = prob_improvement(&tasks);
        assert_relative_eq!(p, 0.5 * (1.0 + prob_greater(&a2, &b2)), epsilon = 1e-12);
        let ci = prob_improvement_ci(&tasks, 0.95, 2000, 3);
        assert_eq!(ci, prob_improvement_ci(&tasks, 0.95, 2000, 3));
        assert_ne!(ci, prob_improvement_ci(&tasks, 0.95, 2000, 4));
        assert!(
            ci.0 <= p && p <= ci.1 && ci.0 >= 0.5 && ci.1 <= 1.0,
            "{ci:?} {p}"
        );
        // Task 1 is always won, so no resample falls below one half.
        assert!(ci.0 > 0.5, "{ci:?}");
        // One seed a side: nothing to resample.
        let one: [(&[f64], &[f64]); 1] = [(&[2.0], &[1.0])];
        assert_eq!(prob_improvement_ci(&one, 0.95, 100, 0), (1.0, 1.0));
        // Each task counts once, whatever its number of seeds.
        let (c, d) = ([1.0; 8], [0.0; 2]);
        let uneven: [(&[f64], &[f64]); 2] = [(&c, &d), (&d, &c)];
        assert_relative_eq!(prob_improvement(&uneven), 0.5, epsilon = 1e-12);
    }
}

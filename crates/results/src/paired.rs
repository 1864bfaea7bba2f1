//! RPSA's primary test: the paired difference of the ES mean's test return,
//! RPSA-RL − R1-ES-RL, seed by seed ([`PRIMARY`]).
//!
//! R1-ES-RL is RPSA-RL's loop with λ fixed, so the two runs with the same
//! seed number are a pair, and their difference is RPSA's effect on that
//! seed. The ES mean is the policy RPSA's population-size control acts on; a
//! hybrid's reported policy can be its SAC actor, so the ES mean carries this
//! test (`rpsa report --policy es_mean`).
//!
//! Per task and statistic (final return at the budget, and the AUC of
//! [`crate::report`]): over the seeds both algorithms have, matched by seed
//! number (a seed on one side only is left out), the mean and sample sd of
//! the differences, the paired two-sided t-test (df = pairs − 1,
//! [`stats::paired_t_test`]), its p Holm-adjusted over the tasks of the same
//! statistic, and a seeded percentile-bootstrap 95% CI of the mean difference
//! over the pairs. The verdict follows the claims' rule of
//! [`crate::report`]. Pooled over the tasks: P(d > 0), the mean over tasks of
//! each task's share of positive differences (ties one half), with the
//! stratified bootstrap CI of [`stats::prob_improvement_ci`] (the pairs
//! resampled within each task).

use std::collections::BTreeMap;

use crate::error::{Result, ResultsError};
use crate::report::{
    ALPHA, Metric, Pair, RESAMPLES, Row, Verdict, bootstrap_seed, fmt_diff, fmt_num, fmt_p, join,
    to_csv,
};
use crate::stats::{self, PairedT};

/// The pair of the primary test: RPSA-RL against R1-ES-RL.
pub const PRIMARY: Pair = Pair {
    algo: "rpsa-rl",
    against: "r1es-rl",
    what: "RPSA's primary test: paired ES-mean difference, RPSA-RL − R1-ES-RL (same seed)",
};

/// The paired test of `algo` against `against` on one task and statistic.
#[derive(Debug, Clone, PartialEq)]
pub struct PairedTest {
    pub env: String,
    pub algo: String,
    pub against: String,
    pub metric: Metric,
    /// The seed numbers both algorithms have, ascending.
    pub seeds: Vec<u64>,
    /// algo's value − against's, seed by seed (in the order of `seeds`).
    pub diffs: Vec<f64>,
    /// (algorithm, seed) of each run without a partner: left out.
    pub unmatched: Vec<(String, u64)>,
    /// Mean of `diffs` (NaN without pairs).
    pub mean: f64,
    /// Sample standard deviation of `diffs` (n − 1).
    pub sd: f64,
    /// The paired t-test (None with fewer than 2 pairs).
    pub test: Option<PairedT>,
    /// Holm-adjusted p over the tasks of the same statistic.
    pub p_holm: f64,
    /// Percentile bootstrap 95% CI of `mean` over the pairs ([`RESAMPLES`]
    /// resamples, seeded by task, pair and statistic).
    pub ci95: (f64, f64),
}

impl PairedTest {
    /// *supported* when the Holm-adjusted p < [`ALPHA`] and the mean
    /// difference is positive, *contradicted* when it is negative, else
    /// *not shown*.
    pub fn verdict(&self) -> Verdict {
        match self.test {
            Some(_) if self.p_holm < ALPHA && self.mean > 0.0 => Verdict::Supported,
            Some(_) if self.p_holm < ALPHA && self.mean < 0.0 => Verdict::Contradicted,
            _ => Verdict::NotShown,
        }
    }
}

/// Seed → value of one row's statistic; a seed twice in one row is an error
/// (the pairing would be ambiguous).
fn by_seed(row: &Row, metric: Metric) -> Result<BTreeMap<u64, f64>> {
    let values = &row.stat(metric).per_seed;
    if values.len() != row.seeds.len() {
        return Err(ResultsError::Empty(format!(
            "{} {}: {} seeds but {} values",
            row.env,
            row.algo,
            row.seeds.len(),
            values.len()
        )));
    }
    let mut out = BTreeMap::new();
    for (&seed, &v) in row.seeds.iter().zip(values) {
        if out.insert(seed, v).is_some() {
            return Err(ResultsError::Config(format!(
                "{} {}: seed {seed} has more than one run, so the paired test cannot match it \
                 (select one root per algorithm)",
                row.env, row.algo
            )));
        }
    }
    Ok(out)
}

/// The paired tests of `algo` against `against` on every task that has
/// both, each statistic Holm-adjusted over the tasks; tasks in the rows'
/// order, for each the final return, then the AUC. Empty when no task has
/// both algorithms.
pub fn paired_tests(rows: &[Row], algo: &str, against: &str) -> Result<Vec<PairedTest>> {
    let mut envs: Vec<&str> = Vec::new();
    for r in rows {
        if !envs.contains(&r.env.as_str()) {
            envs.push(&r.env);
        }
    }
    let mut out = Vec::new();
    for env in envs {
        let find = |a: &str| rows.iter().find(|r| r.env == env && r.algo == a);
        let (Some(ra), Some(rb)) = (find(algo), find(against)) else {
            continue;
        };
        for metric in Metric::ALL {
            let (va, vb) = (by_seed(ra, metric)?, by_seed(rb, metric)?);
            let seeds: Vec<u64> = va.keys().filter(|s| vb.contains_key(s)).copied().collect();
            let xa: Vec<f64> = seeds.iter().map(|s| va[s]).collect();
            let xb: Vec<f64> = seeds.iter().map(|s| vb[s]).collect();
            let diffs: Vec<f64> = xa.iter().zip(&xb).map(|(a, b)| a - b).collect();
            let unmatched = va
                .keys()
                .filter(|s| !vb.contains_key(s))
                .map(|&s| (algo.to_string(), s))
                .chain(
                    vb.keys()
                        .filter(|s| !va.contains_key(s))
                        .map(|&s| (against.to_string(), s)),
                )
                .collect();
            let seed = bootstrap_seed(env, &format!("{algo}-{against} paired"), metric);
            out.push(PairedTest {
                env: env.to_string(),
                algo: algo.to_string(),
                against: against.to_string(),
                metric,
                mean: stats::mean(&diffs),
                sd: stats::sample_std(&diffs),
                test: stats::paired_t_test(&xa, &xb),
                p_holm: f64::NAN,
                ci95: stats::bootstrap_ci(&diffs, 0.95, RESAMPLES, seed),
                seeds,
                diffs,
                unmatched,
            });
        }
    }
    for metric in Metric::ALL {
        let idx: Vec<usize> = (0..out.len())
            .filter(|&i| out[i].metric == metric)
            .collect();
        let ps: Vec<f64> = idx
            .iter()
            .map(|&i| out[i].test.map_or(f64::NAN, |t| t.p))
            .collect();
        for (i, p) in idx.into_iter().zip(stats::holm_adjust(&ps)) {
            out[i].p_holm = p;
        }
    }
    Ok(out)
}

/// The paired differences of one statistic pooled over the tasks.
#[derive(Debug, Clone, PartialEq)]
pub struct PairedAggregate {
    pub algo: String,
    pub against: String,
    pub metric: Metric,
    /// The tasks pooled (those with at least one pair).
    pub envs: Vec<String>,
    /// P(d > 0): the mean over tasks of the share of pairs with d > 0, ties
    /// counting one half.
    pub prob: f64,
    /// Stratified percentile bootstrap 95% CI of `prob`.
    pub ci95: (f64, f64),
}

impl PairedAggregate {
    /// [`crate::report::probability_verdict`] of the CI.
    pub fn verdict(&self) -> Verdict {
        crate::report::probability_verdict(self.ci95)
    }
}

/// One [`PairedAggregate`] per statistic of `tests` that has a task with
/// pairs. P(d > 0) is [`stats::prob_improvement`] of each task's differences
/// over the single value 0, so its bootstrap resamples only the pairs.
pub fn paired_aggregates(tests: &[PairedTest]) -> Vec<PairedAggregate> {
    const ZERO: [f64; 1] = [0.0];
    Metric::ALL
        .into_iter()
        .filter_map(|metric| {
            let of: Vec<&PairedTest> = tests
                .iter()
                .filter(|t| t.metric == metric && !t.diffs.is_empty())
                .collect();
            let first = of.first()?;
            let tasks: Vec<(&[f64], &[f64])> = of
                .iter()
                .map(|t| (t.diffs.as_slice(), ZERO.as_slice()))
                .collect();
            let seed = bootstrap_seed(
                "pooled",
                &format!("{}-{} paired", first.algo, first.against),
                metric,
            );
            Some(PairedAggregate {
                algo: first.algo.clone(),
                against: first.against.clone(),
                metric,
                envs: of.iter().map(|t| t.env.clone()).collect(),
                prob: stats::prob_improvement(&tasks),
                ci95: stats::prob_improvement_ci(&tasks, 0.95, RESAMPLES, seed),
            })
        })
        .collect()
}

/// The Markdown section of the primary test (nothing without tests).
pub fn markdown(s: &mut String, tests: &[PairedTest], pooled: &[PairedAggregate]) {
    use std::fmt::Write as _;
    if tests.is_empty() {
        return;
    }
    let _ = writeln!(s, "## {}\n", PRIMARY.what);
    let _ = writeln!(
        s,
        "| task | pairs | final: d̄ ± sd | 95% CI | p (Holm) | verdict | AUC: d̄ ± sd | 95% CI | p (Holm) | verdict |"
    );
    let _ = writeln!(s, "|---|---:|---:|---|---:|---|---:|---|---:|---|");
    let cell = |t: &PairedTest| {
        format!(
            "{} ± {} | [{}, {}] | {} ({}) | {}",
            fmt_diff(t.mean),
            fmt_num(t.sd),
            fmt_num(t.ci95.0),
            fmt_num(t.ci95.1),
            fmt_p(t.test.map_or(f64::NAN, |x| x.p)),
            fmt_p(t.p_holm),
            t.verdict().name()
        )
    };
    for f in tests.iter().filter(|t| t.metric == Metric::Final) {
        let Some(a) = tests
            .iter()
            .find(|t| t.metric == Metric::Auc && t.env == f.env)
        else {
            continue;
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            f.env,
            f.seeds.len(),
            cell(f),
            cell(a)
        );
    }
    for m in Metric::ALL {
        let of: Vec<&PairedTest> = tests.iter().filter(|t| t.metric == m).collect();
        let count = |v: Verdict| of.iter().filter(|t| t.verdict() == v).count();
        let _ = writeln!(
            s,
            "{}{}: supported on {} of {} tasks, contradicted on {}, not shown on {}.",
            if m == Metric::Final { "\n" } else { "" },
            m.title(),
            count(Verdict::Supported),
            of.len(),
            count(Verdict::Contradicted),
            count(Verdict::NotShown)
        );
    }
    let left: Vec<String> = tests
        .iter()
        .filter(|t| t.metric == Metric::Final)
        .flat_map(|t| {
            t.unmatched
                .iter()
                .map(move |(a, seed)| format!("{} `{a}` seed {seed}", t.env))
        })
        .collect();
    if !left.is_empty() {
        let _ = writeln!(
            s,
            "\nLeft out (no run of the other algorithm with the same seed): {}.",
            left.join(", ")
        );
    }
    if !pooled.is_empty() {
        let _ = writeln!(
            s,
            "\n| across tasks | tasks | P(d > 0) | 95% CI | verdict |"
        );
        let _ = writeln!(s, "|---|---:|---:|---|---|");
        for a in pooled {
            let _ = writeln!(
                s,
                "| {} | {} | {:.2} | [{:.2}, {:.2}] | {} |",
                a.metric.title(),
                a.envs.len(),
                a.prob,
                a.ci95.0,
                a.ci95.1,
                a.verdict().name()
            );
        }
    }
    let _ = writeln!(
        s,
        "\nd: the ES mean's value (final return at the budget, or AUC over the task's steps \
         range as above) in RPSA-RL's run minus that in R1-ES-RL's run with the same seed \
         number; a seed that only one of them has is left out. R1-ES-RL is RPSA-RL's loop with \
         λ fixed, so d is RPSA's effect on one seed; the ES mean is the policy RPSA's \
         population size acts on, while a hybrid's reported policy can be its SAC actor. \
         d̄ ± sd: mean ± sample standard deviation (n − 1) of d over the pairs; 95% CI: \
         percentile bootstrap of d̄ ({RESAMPLES} seeded resamples of the pairs). p: paired \
         two-sided t-test of d̄ = 0 (df = pairs − 1); in brackets, Holm–Bonferroni adjusted \
         over the tasks of the same statistic. Verdict: *supported* if adjusted p < {ALPHA} and \
         d̄ > 0, *contradicted* if adjusted p < {ALPHA} and d̄ < 0, else *not shown*. \
         P(d > 0): over the tasks with pairs, the mean of each task's share of pairs with \
         d > 0, ties counting one half; its 95% CI is the percentile stratified bootstrap \
         ({RESAMPLES} seeded resamples of the pairs within each task), and its verdict \
         *supported* if the CI lies above 0.5, *contradicted* if below, else *not shown*; \
         where every pair of a task goes one way no resample moves that task's share. The \
         claims below test the same two algorithms unpaired (Welch). t, df and each pair's d \
         are in `paired.csv`, the pooled values in `paired_aggregates.csv`.\n"
    );
}

/// One line of `paired.csv`.
#[derive(serde::Serialize)]
struct PairedRecord<'a> {
    algo: &'a str,
    against: &'a str,
    metric: &'static str,
    env: &'a str,
    n_pairs: usize,
    seeds: String,
    mean_diff: f64,
    sd_diff: f64,
    t: Option<f64>,
    df: Option<f64>,
    p: Option<f64>,
    p_holm: Option<f64>,
    ci95_lo: f64,
    ci95_hi: f64,
    verdict: &'static str,
    diffs: String,
    /// `algo:seed` of each run left out, `;`-joined.
    unmatched: String,
}

/// The CSV of the paired tests: one line per (statistic, task).
pub fn csv(tests: &[PairedTest]) -> Result<String> {
    to_csv(tests.iter().map(|t| {
        PairedRecord {
            algo: &t.algo,
            against: &t.against,
            metric: t.metric.name(),
            env: &t.env,
            n_pairs: t.seeds.len(),
            seeds: join(&t.seeds),
            mean_diff: t.mean,
            sd_diff: t.sd,
            t: t.test.map(|x| x.t),
            df: t.test.map(|x| x.df),
            p: t.test.map(|x| x.p),
            p_holm: (!t.p_holm.is_nan()).then_some(t.p_holm),
            ci95_lo: t.ci95.0,
            ci95_hi: t.ci95.1,
            verdict: t.verdict().name(),
            diffs: join(&t.diffs),
            unmatched: t
                .unmatched
                .iter()
                .map(|(a, s)| format!("{a}:{s}"))
                .collect::<Vec<_>>()
                .join(";"),
        }
    }))
}

/// One line of `paired_aggregates.csv`.
#[derive(serde::Serialize)]
struct PairedAggregateRecord<'a> {
    algo: &'a str,
    against: &'a str,
    metric: &'static str,
    n_tasks: usize,
    envs: String,
    prob_positive: f64,
    ci95_lo: f64,
    ci95_hi: f64,
    verdict: &'static str,
}

/// The CSV of the pooled paired differences: one line per statistic.
pub fn aggregates_csv(pooled: &[PairedAggregate]) -> Result<String> {
    to_csv(pooled.iter().map(|a| PairedAggregateRecord {
        algo: &a.algo,
        against: &a.against,
        metric: a.metric.name(),
        n_tasks: a.envs.len(),
        envs: a.envs.join(";"),
        prob_positive: a.prob,
        ci95_lo: a.ci95.0,
        ci95_hi: a.ci95.1,
        verdict: a.verdict().name(),
    }))
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use super::*;
    use crate::report::{Report, Stat};
    use crate::run::Policy;
    use approx::assert_relative_eq;

    fn stat(vals: &[f64]) -> Stat {
        Stat {
            per_seed: vals.to_vec(),
            mean: stats::mean(vals),
            std: stats::sample_std(vals),
            ci95: (0.0, 0.0),
            vs_sac: None,
        }
    }

    /// A row whose AUC is half its final return, seed by seed.
    fn row(env: &str, algo: &str, seeds: &[u64], vals: &[f64]) -> Row {
        let half: Vec<f64> = vals.iter().map(|v| v / 2.0).collect();
        Row {
            env: env.into(),
            algo: algo.into(),
            seeds: seeds.to_vec(),
            range: (0.0, 100.0),
            final_return: stat(vals),
            auc: stat(&half),
        }
    }

    /// Both algorithms on seeds 0..n, RPSA-RL = R1-ES-RL + d.
    fn pair(env: &str, base: &[f64], d: &[f64]) -> [Row; 2] {
        let seeds: Vec<u64> = (0..base.len() as u64).collect();
        let up: Vec<f64> = base.iter().zip(d).map(|(b, d)| b + d).collect();
        [
            row(env, "rpsa-rl", &seeds, &up),
            row(env, "r1es-rl", &seeds, base),
        ]
    }

    /// A: pairs by seed number, not by position. RPSA-RL has seeds 3, 0, 1,
    /// 2 and R1-ES-RL 0, 1, 2, 4: the pairs are seeds 0, 1, 2 with
    /// d = [1, 2, 3] (by position it would be [90, −1, 2, 65]).
    fn task_a() -> [Row; 2] {
        [
            row("A", "rpsa-rl", &[3, 0, 1, 2], &[100.0, 11.0, 14.0, 15.0]),
            row("A", "r1es-rl", &[0, 1, 2, 4], &[10.0, 12.0, 12.0, -50.0]),
        ]
    }

    #[test]
    fn pairs_by_seed_number_and_drops_a_seed_on_one_side() {
        let rows = task_a();
        let ts = paired_tests(&rows, "rpsa-rl", "r1es-rl").unwrap();
        assert_eq!(ts.len(), 2);
        let f = &ts[0];
        assert_eq!((f.env.as_str(), f.metric), ("A", Metric::Final));
        assert_eq!(f.seeds, [0, 1, 2]);
        assert_eq!(f.diffs, [1.0, 2.0, 3.0]);
        assert_eq!(
            f.unmatched,
            [("rpsa-rl".to_string(), 3), ("r1es-rl".to_string(), 4)]
        );
        assert_eq!((f.mean, f.sd), (2.0, 1.0));
        // t = 2 / (1/√3), df = 2, p = 1 − t/√(2 + t²); a family of one.
        let t = f.test.unwrap();
        assert_relative_eq!(t.t, 2.0 * 3f64.sqrt(), epsilon = 1e-12);
        assert_eq!(t.df, 2.0);
        assert_relative_eq!(t.p, 0.074_179_900_227_448_6, epsilon = 1e-12);
        assert_eq!(f.p_holm, t.p);
        assert_eq!(f.verdict(), Verdict::NotShown);
        assert!(f.ci95.0 >= 1.0 && f.ci95.0 < 2.0 && f.ci95.1 > 2.0 && f.ci95.1 <= 3.0);
        // The AUC is each seed's half: d halves, t does not.
        let a = &ts[1];
        assert_eq!(
            (a.metric, a.diffs.as_slice()),
            (Metric::Auc, &[0.5, 1.0, 1.5][..])
        );
        assert_relative_eq!(a.test.unwrap().t, t.t, epsilon = 1e-12);
        // Written out: the pairs, the left-out runs.
        let csv = csv(&ts).unwrap();
        let line = csv.lines().nth(1).unwrap();
        assert!(
            line.starts_with("rpsa-rl,r1es-rl,final,A,3,0;1;2,2.0,1.0,"),
            "{line}"
        );
        assert!(
            line.ends_with(",not shown,1;2;3,rpsa-rl:3;r1es-rl:4"),
            "{line}"
        );
        // No common seed: no test, no CI, no pooled value.
        let apart = [
            row("B", "rpsa-rl", &[0, 1], &[1.0, 2.0]),
            row("B", "r1es-rl", &[2, 3], &[1.0, 2.0]),
        ];
        let ts = paired_tests(&apart, "rpsa-rl", "r1es-rl").unwrap();
        assert!(ts[0].test.is_none() && ts[0].p_holm.is_nan());
        assert_eq!(ts[0].unmatched.len(), 4);
        assert_eq!(ts[0].verdict(), Verdict::NotShown);
        assert!(paired_aggregates(&ts).is_empty());
    }

    #[test]
    fn a_seed_with_two_runs_is_an_error() {
        let rows = [
            row("A", "rpsa-rl", &[0, 1, 1], &[1.0, 2.0, 3.0]),
            row("A", "r1es-rl", &[0, 1], &[1.0, 2.0]),
        ];
        let e = paired_tests(&rows, "rpsa-rl", "r1es-rl").unwrap_err();
        assert!(e.to_string().contains("seed 1"), "{e}");
    }

    #[test]
    fn holm_over_the_tasks_of_one_statistic() {
        let base = [0.0, 100.0, -40.0, 7.0, 300.0];
        let mut rows: Vec<Row> = task_a().into();
        // B: far ahead; C: far behind; E: d = [1, 3, 4, 5, 10], t = 4.6/√2.26,
        // p ≈ 0.038 alone, 0.075 once adjusted (third smallest of four: × 2).
        rows.extend(pair("B", &base, &[10.0, 10.1, 9.9, 10.05, 9.95]));
        rows.extend(pair("C", &base[..3], &[-5.0, -5.1, -4.9]));
        rows.extend(pair("E", &base, &[1.0, 3.0, 4.0, 5.0, 10.0]));
        // SAC rows do not enter.
        rows.push(row("B", "sac", &[0, 1], &[0.0, 1.0]));
        let ts = paired_tests(&rows, "rpsa-rl", "r1es-rl").unwrap();
        assert_eq!(ts.len(), 8);
        for m in Metric::ALL {
            let fam: Vec<&PairedTest> = ts.iter().filter(|t| t.metric == m).collect();
            let envs: Vec<&str> = fam.iter().map(|t| t.env.as_str()).collect();
            assert_eq!(envs, ["A", "B", "C", "E"]);
            let raw: Vec<f64> = fam.iter().map(|t| t.test.unwrap().p).collect();
            for (t, h) in fam.iter().zip(stats::holm_adjust(&raw)) {
                assert_eq!(t.p_holm, h);
            }
            let v: Vec<Verdict> = fam.iter().map(|t| t.verdict()).collect();
            assert_eq!(
                v,
                [
                    Verdict::NotShown,
                    Verdict::Supported,
                    Verdict::Contradicted,
                    Verdict::NotShown
                ]
            );
        }
        let e = &ts[6];
        assert_eq!((e.env.as_str(), e.metric), ("E", Metric::Final));
        let p = e.test.unwrap().p;
        assert_relative_eq!(e.test.unwrap().t, 4.6 / 2.26f64.sqrt(), epsilon = 1e-12);
        assert!(p < ALPHA && e.p_holm >= ALPHA, "p {p}, Holm {}", e.p_holm);
        assert_relative_eq!(e.p_holm, 2.0 * p, epsilon = 1e-12);
        // A: 0.074 alone, raised to E's 0.075 by monotonicity.
        assert_eq!(ts[0].p_holm, e.p_holm);
        // Pooled: A, B and E won in every pair, C in none.
        let pooled = paired_aggregates(&ts);
        assert_eq!(pooled.len(), 2);
        assert_eq!(pooled[0].envs, ["A", "B", "C", "E"]);
        assert_relative_eq!(pooled[0].prob, 0.75, epsilon = 1e-12);
        assert!(pooled[0].ci95.0 <= 0.75 && pooled[0].ci95.1 >= 0.75);
        // Mixed signs on one task: the share moves under resampling.
        let mixed = pair("M", &base, &[1.0, -1.0, 2.0, -2.0, 3.0]);
        let pm = paired_aggregates(&paired_tests(&mixed, "rpsa-rl", "r1es-rl").unwrap());
        assert_relative_eq!(pm[0].prob, 0.6, epsilon = 1e-12);
        assert!(pm[0].ci95.0 < 0.5 && pm[0].ci95.1 > 0.5, "{:?}", pm[0].ci95);
        assert_eq!(pm[0].verdict(), Verdict::NotShown);
    }

    fn report(rows: Vec<Row>) -> Report {
        Report {
            comparisons: crate::report::comparisons(&rows, &[]),
            aggregates: crate::report::aggregates(&rows, &[]),
            rows,
            sources: vec![PathBuf::from("runs")],
            references: vec![],
            machines: vec![],
            paired: vec![],
            paired_aggregates: vec![],
        }
    }

    const TITLE: &str =
        "## RPSA's primary test: paired ES-mean difference, RPSA-RL − R1-ES-RL (same seed)";

    #[test]
    fn the_section_is_shown_for_the_es_mean_with_both_algorithms_only() {
        let both = report(task_a().into());
        // The reported policy: nothing added, and no paired CSV.
        let plain = both.clone().with_primary_test(Policy::Reported).unwrap();
        assert_eq!(plain, both);
        assert!(!plain.markdown().contains("primary test"));
        let sac = both.clone().with_primary_test(Policy::Sac).unwrap();
        assert!(sac.paired.is_empty());
        let dir = tempfile::tempdir().unwrap();
        let names = |r: &Report, sub: &str| -> Vec<String> {
            r.write(&dir.path().join(sub))
                .unwrap()
                .iter()
                .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
                .collect()
        };
        assert_eq!(
            names(&plain, "plain"),
            ["report.md", "report.csv", "tests.csv", "aggregates.csv"]
        );
        // The ES mean with one of the two algorithms: nothing either.
        let one = report(task_a()[..1].to_vec())
            .with_primary_test(Policy::EsMean)
            .unwrap();
        assert!(one.paired.is_empty() && !one.markdown().contains(TITLE));
        // The ES mean with both: the section, before the claims, and two CSVs.
        let es = both.with_primary_test(Policy::EsMean).unwrap();
        let md = es.markdown();
        let at = md.find(TITLE).expect("section");
        assert!(at < md.find("## The paper's claims").unwrap());
        assert!(md.contains("| A | 3 | +2.00 ± 1.00 | ["), "{md}");
        assert!(
            md.contains("| 0.074 (0.074) | not shown | +1.00 ± 0.50 |"),
            "{md}"
        );
        assert!(
            md.contains("A `rpsa-rl` seed 3, A `r1es-rl` seed 4"),
            "{md}"
        );
        assert!(
            md.contains("| final return | 1 | 1.00 | [1.00, 1.00] | supported |"),
            "{md}"
        );
        let files = names(&es, "es");
        assert_eq!(files[4..], ["paired.csv", "paired_aggregates.csv"]);
        let agg = std::fs::read_to_string(dir.path().join("es/paired_aggregates.csv")).unwrap();
        assert!(
            agg.contains("rpsa-rl,r1es-rl,final,1,A,1.0,1.0,1.0,supported"),
            "{agg}"
        );
    }
}

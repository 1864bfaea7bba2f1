//! The results tables: final and area-under-curve return per algorithm and
//! task (mean ± std over seeds and a seeded percentile-bootstrap 95% CI of
//! the mean), and the tests of the paper's two claims.
//!
//! *Final return*: each seed's last evaluation, made once it reached the
//! budget. *AUC*: the trapezoid integral of each seed's curve over the
//! environment's report range (see `curves`) divided by its length, i.e. the
//! mean evaluation return over training.
//!
//! *Claims* ([`CLAIMS`]): RPSA-RL against SAC, and RPSA-RL against R1-ES-RL
//! (the same loop with λ fixed: the test of RPSA itself). Each is tested per
//! task with Welch's unequal-variance t-test (two-sided) on the seeds' final
//! returns and, separately, on their AUCs; the p-values of one claim and one
//! statistic are Holm-adjusted over the tasks. A verdict is *supported* when
//! the adjusted p < [`ALPHA`] and RPSA-RL is ahead, *contradicted* when
//! adjusted p < [`ALPHA`] and it is behind, and *not shown* otherwise. The
//! other comparisons ([`COMPARISONS`], and each of [`AGAINST_REFERENCES`]
//! against each reference row) are reported the same way, without a verdict.
//! `*↑` / `*↓` in the tables marks a difference from SAC at unadjusted
//! p < [`ALPHA`]. Where the report shows the ES mean, RPSA's primary test,
//! RPSA-RL against R1-ES-RL paired by seed, comes before the claims
//! ([`crate::paired`], [`Report::with_primary_test`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::curves::EnvCurves;
use crate::error::{Result, ResultsError};
use crate::paired::{self, PRIMARY, PairedAggregate, PairedTest};
use crate::run::Policy;
use crate::stats::{self, Welch};

/// The algorithm the table marks compare against.
pub const BASELINE: &str = rpsa_core::Algo::Sac.name();
/// Significance level of the marks and the verdicts.
pub const ALPHA: f64 = 0.05;
/// The power at which [`Comparison::mde`] is given.
pub const POWER: f64 = 0.8;
/// Bootstrap resamples of each CI.
pub const RESAMPLES: usize = 10_000;

/// A comparison `algo` against `against` on every task that has both.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pair {
    pub algo: &'static str,
    pub against: &'static str,
    /// What it tests, in words.
    pub what: &'static str,
}

/// The paper's two claims (section 5): RPSA-RL beats SAC, and RPSA-RL beats
/// R1-ES-RL (RPSA's population-size control helps).
pub const CLAIMS: [Pair; 2] = [
    Pair {
        algo: "rpsa-rl",
        against: "sac",
        what: "RPSA-RL beats SAC",
    },
    Pair {
        algo: "rpsa-rl",
        against: "r1es-rl",
        what: "RPSA-RL beats R1-ES-RL (the test of RPSA's population-size control)",
    },
];

/// Further comparisons, reported without a verdict: each hybrid against the
/// parts it combines, SAC against R1-ES alone, and the learners grid's two
/// hybrids over TD3 (the paper's framework and CEM-RL) against TD3.
pub const COMPARISONS: [Pair; 6] = [
    Pair {
        algo: "r1es-rl",
        against: "sac",
        what: "R1-ES-RL against SAC",
    },
    Pair {
        algo: "rpsa-rl",
        against: "r1es",
        what: "RPSA-RL against R1-ES alone",
    },
    Pair {
        algo: "r1es-rl",
        against: "r1es",
        what: "R1-ES-RL against R1-ES alone",
    },
    Pair {
        algo: "sac",
        against: "r1es",
        what: "SAC against R1-ES alone",
    },
    Pair {
        algo: "rpsa-td3",
        against: "td3",
        what: "RPSA-TD3 (R1-ES + RPSA + TD3) against TD3",
    },
    Pair {
        algo: "cem-rl",
        against: "td3",
        what: "CEM-RL (over TD3) against TD3",
    },
];

/// The two statistics of a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    Final,
    Auc,
}

impl Metric {
    pub const ALL: [Metric; 2] = [Metric::Final, Metric::Auc];

    pub fn name(self) -> &'static str {
        match self {
            Metric::Final => "final",
            Metric::Auc => "auc",
        }
    }

    pub(crate) fn title(self) -> &'static str {
        match self {
            Metric::Final => "final return",
            Metric::Auc => "AUC",
        }
    }
}

/// One statistic (final or AUC) of one algorithm on one task.
#[derive(Debug, Clone, PartialEq)]
pub struct Stat {
    pub per_seed: Vec<f64>,
    pub mean: f64,
    pub std: f64,
    /// Percentile bootstrap 95% CI of the mean over seeds ([`RESAMPLES`]
    /// resamples, seeded by task, algorithm and statistic).
    pub ci95: (f64, f64),
    /// Welch's test against SAC (None for SAC itself, without SAC, or n < 2).
    pub vs_sac: Option<Welch>,
}

impl Stat {
    fn new(per_seed: Vec<f64>, seed: u64) -> Self {
        Self {
            mean: stats::mean(&per_seed),
            std: stats::sample_std(&per_seed),
            ci95: stats::bootstrap_ci(&per_seed, 0.95, RESAMPLES, seed),
            per_seed,
            vs_sac: None,
        }
    }

    /// `*↑` / `*↓` when p < 0.05, else empty.
    pub fn mark(&self) -> &'static str {
        match self.vs_sac {
            Some(w) if w.p < ALPHA && w.t > 0.0 => " *↑",
            Some(w) if w.p < ALPHA && w.t < 0.0 => " *↓",
            _ => "",
        }
    }
}

/// One row: an algorithm on a task.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub env: String,
    pub algo: String,
    pub seeds: Vec<u64>,
    /// The environment's report range (environment steps): AUC's interval; its end is the budget.
    pub range: (f64, f64),
    pub final_return: Stat,
    pub auc: Stat,
}

impl Row {
    pub fn stat(&self, m: Metric) -> &Stat {
        match m {
            Metric::Final => &self.final_return,
            Metric::Auc => &self.auc,
        }
    }
}

/// A stable seed for one (task, algorithm, statistic)'s bootstrap (FNV-1a).
pub(crate) fn bootstrap_seed(env: &str, algo: &str, metric: Metric) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in env
        .bytes()
        .chain([0])
        .chain(algo.bytes())
        .chain([0])
        .chain(metric.name().bytes())
    {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Rows of every (task, algorithm), tests against SAC filled in.
pub fn rows(envs: &[EnvCurves]) -> Vec<Row> {
    let mut out = Vec::new();
    for e in envs {
        let mut rows: Vec<Row> = e
            .curves
            .iter()
            .map(|c| Row {
                env: e.env.clone(),
                algo: c.algo.clone(),
                seeds: c.seeds.clone(),
                range: e.range,
                final_return: Stat::new(
                    c.final_per_seed.clone(),
                    bootstrap_seed(&e.env, &c.algo, Metric::Final),
                ),
                auc: Stat::new(
                    c.auc_per_seed.clone(),
                    bootstrap_seed(&e.env, &c.algo, Metric::Auc),
                ),
            })
            .collect();
        if let Some(base) = rows.iter().find(|r| r.algo == BASELINE).cloned() {
            for r in rows.iter_mut().filter(|r| r.algo != BASELINE) {
                r.final_return.vs_sac =
                    stats::welch_t_test(&r.final_return.per_seed, &base.final_return.per_seed);
                r.auc.vs_sac = stats::welch_t_test(&r.auc.per_seed, &base.auc.per_seed);
            }
        }
        out.extend(rows);
    }
    out
}

/// What a claim's test says on one task.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Adjusted p < α and the algorithm is ahead.
    Supported,
    /// Adjusted p < α and the algorithm is behind.
    Contradicted,
    /// Not significant after adjustment (or no test: n < 2).
    NotShown,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Supported => "supported",
            Verdict::Contradicted => "contradicted",
            Verdict::NotShown => "not shown",
        }
    }
}

/// One test of `algo` against `against` on one task and statistic.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub env: String,
    pub algo: String,
    pub against: String,
    pub metric: Metric,
    /// mean(algo) − mean(against).
    pub diff: f64,
    pub welch: Option<Welch>,
    /// Holm-adjusted p over the tasks of the same pair and statistic.
    pub p_holm: f64,
    /// Is this one of the paper's claims ([`CLAIMS`])?
    pub claim: bool,
    /// The smallest |Δ| this test would detect with 80% power at p < α
    /// (unadjusted), given the two samples' spread ([`stats::welch_mde`]).
    pub mde: Option<f64>,
}

impl Comparison {
    /// "raw p (Holm-adjusted p)", as the tables show it.
    fn p_text(&self) -> String {
        format!(
            "{} ({})",
            fmt_p(self.welch.map_or(f64::NAN, |w| w.p)),
            fmt_p(self.p_holm)
        )
    }

    pub fn verdict(&self) -> Verdict {
        match self.welch {
            Some(_) if self.p_holm < ALPHA && self.diff > 0.0 => Verdict::Supported,
            Some(_) if self.p_holm < ALPHA && self.diff < 0.0 => Verdict::Contradicted,
            _ => Verdict::NotShown,
        }
    }
}

/// The tests of [`CLAIMS`], [`COMPARISONS`], and of each of
/// [`AGAINST_REFERENCES`] against each of `references` (labels of reference
/// rows), on every task that has both algorithms; Holm-adjusted per (pair,
/// statistic) over the tasks.
pub fn comparisons(rows: &[Row], references: &[String]) -> Vec<Comparison> {
    comparisons_of(&families(rows, references))
}

/// One pair on one statistic, with the two rows' values on each task that
/// has both algorithms: what [`comparisons`] tests task by task (one Holm
/// family) and [`aggregates`] pools.
struct Family<'a> {
    algo: String,
    against: String,
    claim: bool,
    metric: Metric,
    /// (task, algo's stat, against's stat), in the rows' task order.
    tasks: Vec<(&'a str, &'a Stat, &'a Stat)>,
}

/// The algorithms tested against each reference row (a peer's run of a
/// learner, or another preset of it): the paper grid's two and the learners
/// grid's three. One without runs on a task is left out there.
const AGAINST_REFERENCES: [&str; 5] = ["rpsa-rl", "sac", "td3", "rpsa-td3", "cem-rl"];

/// The families of [`CLAIMS`], [`COMPARISONS`], and of each of
/// [`AGAINST_REFERENCES`] against each reference row, each statistic its own.
fn families<'a>(rows: &'a [Row], references: &[String]) -> Vec<Family<'a>> {
    let mut pairs: Vec<(String, String, bool)> = CLAIMS
        .iter()
        .map(|p| (p.algo.to_string(), p.against.to_string(), true))
        .chain(
            COMPARISONS
                .iter()
                .map(|p| (p.algo.to_string(), p.against.to_string(), false)),
        )
        .collect();
    for r in references {
        for a in AGAINST_REFERENCES {
            pairs.push((a.to_string(), r.clone(), false));
        }
    }
    let mut envs: Vec<&str> = Vec::new();
    for r in rows {
        if !envs.contains(&r.env.as_str()) {
            envs.push(&r.env);
        }
    }
    let mut out = Vec::new();
    for (algo, against, claim) in &pairs {
        for metric in Metric::ALL {
            let tasks = envs
                .iter()
                .filter_map(|env| {
                    let find = |a: &str| rows.iter().find(|r| r.env == *env && r.algo == a);
                    Some((*env, find(algo)?.stat(metric), find(against)?.stat(metric)))
                })
                .collect();
            out.push(Family {
                algo: algo.clone(),
                against: against.clone(),
                claim: *claim,
                metric,
                tasks,
            });
        }
    }
    out
}

/// Welch's test of each family's tasks, Holm-adjusted within the family.
fn comparisons_of(families: &[Family]) -> Vec<Comparison> {
    let mut out = Vec::new();
    for f in families {
        let mut family: Vec<Comparison> = f
            .tasks
            .iter()
            .map(|(env, sa, sb)| Comparison {
                env: env.to_string(),
                algo: f.algo.clone(),
                against: f.against.clone(),
                metric: f.metric,
                diff: sa.mean - sb.mean,
                welch: stats::welch_t_test(&sa.per_seed, &sb.per_seed),
                p_holm: f64::NAN,
                claim: f.claim,
                mde: stats::welch_mde(&sa.per_seed, &sb.per_seed, ALPHA, POWER),
            })
            .collect();
        let ps: Vec<f64> = family
            .iter()
            .map(|c| c.welch.map_or(f64::NAN, |w| w.p))
            .collect();
        for (c, p) in family.iter_mut().zip(stats::holm_adjust(&ps)) {
            c.p_holm = p;
        }
        out.extend(family);
    }
    out
}

/// The probability of improvement of `algo` over `against` across every
/// task that has both ([`stats::prob_improvement`]), with its stratified
/// bootstrap 95% CI: the pooled answer to a comparison that five seeds per
/// task leave open task by task.
#[derive(Debug, Clone, PartialEq)]
pub struct Aggregate {
    pub algo: String,
    pub against: String,
    pub metric: Metric,
    /// The tasks pooled.
    pub envs: Vec<String>,
    /// P(algo > against): the mean over tasks of the share of seed pairs won.
    pub prob: f64,
    pub ci95: (f64, f64),
    /// Is this one of the paper's claims ([`CLAIMS`])?
    pub claim: bool,
}

/// The verdict on a pooled probability from its 95% CI: *supported* when
/// the CI lies above one half, *contradicted* when it lies below, else *not
/// shown*.
pub(crate) fn probability_verdict(ci95: (f64, f64)) -> Verdict {
    if ci95.0 > 0.5 {
        Verdict::Supported
    } else if ci95.1 < 0.5 {
        Verdict::Contradicted
    } else {
        Verdict::NotShown
    }
}

impl Aggregate {
    /// [`probability_verdict`] of the CI.
    pub fn verdict(&self) -> Verdict {
        probability_verdict(self.ci95)
    }
}

/// [`Aggregate`]s of the same pairs as [`comparisons`] (claims first), one
/// per pair and statistic, over the tasks that pair is tested on.
pub fn aggregates(rows: &[Row], references: &[String]) -> Vec<Aggregate> {
    aggregates_of(&families(rows, references))
}

/// Each family's tasks pooled; a family with no task has no aggregate.
fn aggregates_of(families: &[Family]) -> Vec<Aggregate> {
    families
        .iter()
        .filter(|f| !f.tasks.is_empty())
        .map(|f| {
            let tasks: Vec<(&[f64], &[f64])> = f
                .tasks
                .iter()
                .map(|(_, sa, sb)| (sa.per_seed.as_slice(), sb.per_seed.as_slice()))
                .collect();
            let seed = bootstrap_seed(&f.algo, &f.against, f.metric) ^ 0x5052_4f42;
            Aggregate {
                algo: f.algo.clone(),
                against: f.against.clone(),
                metric: f.metric,
                envs: f.tasks.iter().map(|(env, ..)| env.to_string()).collect(),
                prob: stats::prob_improvement(&tasks),
                ci95: stats::prob_improvement_ci(&tasks, 0.95, RESAMPLES, seed),
                claim: f.claim,
            }
        })
        .collect()
}

pub(crate) fn fmt_num(x: f64) -> String {
    if !x.is_finite() {
        return "n/a".into();
    }
    let a = x.abs();
    if a >= 100.0 {
        format!("{x:.0}")
    } else if a >= 10.0 {
        format!("{x:.1}")
    } else {
        format!("{x:.2}")
    }
}

pub(crate) fn fmt_p(p: f64) -> String {
    if p.is_nan() {
        "n/a".into()
    } else if p < 1e-3 {
        format!("{p:.1e}")
    } else {
        format!("{p:.3}")
    }
}

pub(crate) fn fmt_diff(x: f64) -> String {
    if x > 0.0 {
        format!("+{}", fmt_num(x))
    } else {
        fmt_num(x)
    }
}

/// One line of `report.csv`.
#[derive(serde::Serialize)]
struct RowRecord<'a> {
    env: &'a str,
    algo: &'a str,
    metric: &'static str,
    n: usize,
    seeds: String,
    range_start: f64,
    range_end: f64,
    mean: f64,
    std: f64,
    t_vs_sac: Option<f64>,
    df_vs_sac: Option<f64>,
    p_vs_sac: Option<f64>,
    significant: &'static str,
    per_seed: String,
    ci95_lo: f64,
    ci95_hi: f64,
}

/// One line of `tests.csv`.
#[derive(serde::Serialize)]
struct TestRecord<'a> {
    algo: &'a str,
    against: &'a str,
    metric: &'static str,
    env: &'a str,
    claim: bool,
    diff: f64,
    t: Option<f64>,
    df: Option<f64>,
    p: Option<f64>,
    p_holm: Option<f64>,
    verdict: &'static str,
    mde: Option<f64>,
}

/// One line of `aggregates.csv`.
#[derive(serde::Serialize)]
struct AggregateRecord<'a> {
    algo: &'a str,
    against: &'a str,
    metric: &'static str,
    claim: bool,
    n_tasks: usize,
    envs: String,
    prob: f64,
    ci95_lo: f64,
    ci95_hi: f64,
    verdict: &'static str,
}

/// `;`-joined values: a list in one CSV cell.
pub(crate) fn join<T: ToString>(xs: &[T]) -> String {
    xs.iter().map(T::to_string).collect::<Vec<_>>().join(";")
}

/// The records as CSV (the `csv` crate: header from the field names, quoting
/// where a cell needs it, `None` as an empty cell).
pub(crate) fn to_csv<T: serde::Serialize>(records: impl IntoIterator<Item = T>) -> Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let bad = |e: &dyn std::fmt::Display| ResultsError::Csv(e.to_string());
    for r in records {
        w.serialize(r).map_err(|e| bad(&e))?;
    }
    let bytes = w.into_inner().map_err(|e| bad(&e))?;
    String::from_utf8(bytes).map_err(|e| bad(&e))
}

/// Everything `rpsa report` writes: the rows, the tests, and where they came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub rows: Vec<Row>,
    pub comparisons: Vec<Comparison>,
    /// Each comparison pooled over its tasks ([`aggregates`]).
    pub aggregates: Vec<Aggregate>,
    /// The run roots of the grid.
    pub sources: Vec<PathBuf>,
    /// Reference rows: (label, root); their runs carry the label as algorithm.
    pub references: Vec<(String, PathBuf)>,
    /// The machines behind each task's runs ([`Report::with_machines`]);
    /// empty: no such section.
    pub machines: Vec<crate::provenance::TaskMachines>,
    /// RPSA's primary test ([`Report::with_primary_test`]); empty: no such
    /// section and no `paired.csv`.
    pub paired: Vec<PairedTest>,
    /// The primary test pooled over the tasks.
    pub paired_aggregates: Vec<PairedAggregate>,
}

impl Report {
    pub fn new(envs: &[EnvCurves], sources: &[PathBuf], references: &[(String, PathBuf)]) -> Self {
        let rows = rows(envs);
        let labels: Vec<String> = references.iter().map(|(l, _)| l.clone()).collect();
        let families = families(&rows, &labels);
        let comparisons = comparisons_of(&families);
        let aggregates = aggregates_of(&families);
        Self {
            rows,
            comparisons,
            aggregates,
            sources: sources.to_vec(),
            references: references.to_vec(),
            machines: Vec::new(),
            paired: Vec::new(),
            paired_aggregates: Vec::new(),
        }
    }

    /// Adds RPSA's primary test ([`crate::paired`]) when the report shows
    /// the ES mean (`policy`) and some task has both RPSA-RL and R1-ES-RL;
    /// otherwise the report is unchanged. An error when a seed has more than
    /// one run of one algorithm on a task.
    pub fn with_primary_test(mut self, policy: Policy) -> Result<Self> {
        if policy == Policy::EsMean {
            self.paired = paired::paired_tests(&self.rows, PRIMARY.algo, PRIMARY.against)?;
            self.paired_aggregates = paired::paired_aggregates(&self.paired);
        }
        Ok(self)
    }

    /// Adds the section on the machines the runs were computed on
    /// ([`crate::provenance::machines`]).
    pub fn with_machines(mut self, machines: Vec<crate::provenance::TaskMachines>) -> Self {
        self.machines = machines;
        self
    }

    fn algos_and_envs(&self) -> (Vec<&str>, Vec<&str>) {
        let mut algos: Vec<&str> = Vec::new();
        let mut envs: Vec<&str> = Vec::new();
        for r in &self.rows {
            if !algos.contains(&r.algo.as_str()) {
                algos.push(&r.algo);
            }
            if !envs.contains(&r.env.as_str()) {
                envs.push(&r.env);
            }
        }
        algos.sort_by_key(|a| crate::order_key(crate::ALGO_ORDER, a));
        (algos, envs)
    }

    /// The Markdown report: the two task × algorithm tables (final, AUC),
    /// RPSA's primary test where it was added, the claims with their
    /// verdicts, the other comparisons, and a note on the tests.
    pub fn markdown(&self) -> String {
        let (algos, envs) = self.algos_and_envs();
        let mut s = String::new();
        let src: Vec<String> = self
            .sources
            .iter()
            .map(|p| format!("`{}`", p.display()))
            .collect();
        let _ = write!(s, "# Results\n\nRuns under {}", src.join(", "));
        if !self.references.is_empty() {
            let refs: Vec<String> = self
                .references
                .iter()
                .map(|(l, p)| format!("`{l}` = `{}`", p.display()))
                .collect();
            let _ = write!(s, "; reference rows: {}", refs.join(", "));
        }
        let _ = writeln!(s, ".\n");
        for (title, metric) in [
            ("Final evaluation return", Metric::Final),
            (
                "Mean evaluation return over training (area under the curve / steps)",
                Metric::Auc,
            ),
        ] {
            let _ = writeln!(s, "## {title}\n");
            let _ = writeln!(s, "| task | steps | {} |", algos.join(" | "));
            let _ = writeln!(s, "|---|---:|{}", "---:|".repeat(algos.len()));
            for env in &envs {
                let range = self
                    .rows
                    .iter()
                    .find(|r| r.env == *env)
                    .map(|r| r.range)
                    .unwrap_or((f64::NAN, f64::NAN));
                let cell = match metric {
                    Metric::Auc => format!("{:.0}–{:.0}", range.0, range.1),
                    Metric::Final => format!("{:.0}", range.1),
                };
                let mut line = format!("| {env} | {cell} |");
                for a in &algos {
                    match self.rows.iter().find(|r| r.env == *env && r.algo == *a) {
                        Some(r) => {
                            let st = r.stat(metric);
                            let _ = write!(
                                line,
                                " {} ± {} [{}, {}] (n={}){} |",
                                fmt_num(st.mean),
                                fmt_num(st.std),
                                fmt_num(st.ci95.0),
                                fmt_num(st.ci95.1),
                                st.per_seed.len(),
                                st.mark()
                            );
                        }
                        None => line.push_str(" – |"),
                    }
                }
                let _ = writeln!(s, "{line}");
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(
            s,
            "Mean ± sample standard deviation over seeds (n − 1) [percentile bootstrap 95% CI of the \
             mean, {RESAMPLES} seeded resamples]. *Final*: each seed's last evaluation return, made \
             once the run reached its budget (`steps` column). *AUC*: the trapezoid integral of each \
             seed's evaluation curve (linear between its evaluations, held at its ends) over the steps \
             range shown, the same for every algorithm of the task, divided by the range's length. \
             `*↑` / `*↓`: better / worse than SAC on the same task by Welch's two-sided t-test \
             (unequal variances, Welch–Satterthwaite df), p < {ALPHA} before adjustment; no mark: not \
             significant, or SAC itself. With few seeds the bootstrap CI is too narrow and the test \
             has little power: an unmarked difference is not evidence of equality.\n"
        );
        paired::markdown(&mut s, &self.paired, &self.paired_aggregates);
        self.claims_markdown(&mut s, &envs);
        self.others_markdown(&mut s);
        let _ = writeln!(
            s,
            "Δ: mean difference (first algorithm minus second). MDE: the smallest |Δ| the test \
             would detect with {:.0}% power at p < {ALPHA} before adjustment, given the two \
             samples' spread (a larger one is needed after it). p: Welch's two-sided t-test on the \
             seeds' values; in brackets, Holm–Bonferroni adjusted over the tasks of the same \
             comparison and statistic. Verdict: *supported* if adjusted p < {ALPHA} and RPSA-RL is \
             ahead, *contradicted* if adjusted p < {ALPHA} and it is behind, else *not shown* (this \
             budget and these seeds cannot tell). t, df, both p and the MDE of every test are in \
             `tests.csv`.",
            POWER * 100.0
        );
        self.aggregates_markdown(&mut s);
        if !self.machines.is_empty() {
            let _ = write!(s, "\n{}", crate::provenance::markdown(&self.machines));
        }
        s
    }

    fn claims_markdown(&self, s: &mut String, envs: &[&str]) {
        let _ = writeln!(s, "## The paper's claims\n");
        for pair in CLAIMS {
            let _ = writeln!(
                s,
                "### {} (`{}` against `{}`)\n",
                pair.what, pair.algo, pair.against
            );
            let tests: Vec<&Comparison> = self
                .comparisons
                .iter()
                .filter(|c| c.claim && c.algo == pair.algo && c.against == pair.against)
                .collect();
            if tests.is_empty() {
                let _ = writeln!(s, "Not tested: the runs lack one of the two algorithms.\n");
                continue;
            }
            let _ = writeln!(
                s,
                "| task | final: Δ | MDE | p (Holm) | verdict | AUC: Δ | MDE | p (Holm) | verdict |"
            );
            let _ = writeln!(s, "|---|---:|---:|---:|---|---:|---:|---:|---|");
            for env in envs {
                let find = |m: Metric| tests.iter().find(|c| c.env == *env && c.metric == m);
                let (Some(f), Some(a)) = (find(Metric::Final), find(Metric::Auc)) else {
                    continue;
                };
                let p = Comparison::p_text;
                let mde = |c: &Comparison| c.mde.map_or("n/a".into(), fmt_num);
                let _ = writeln!(
                    s,
                    "| {env} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    fmt_diff(f.diff),
                    mde(f),
                    p(f),
                    f.verdict().name(),
                    fmt_diff(a.diff),
                    mde(a),
                    p(a),
                    a.verdict().name()
                );
            }
            for m in Metric::ALL {
                let of: Vec<&&Comparison> = tests.iter().filter(|c| c.metric == m).collect();
                let count = |v: Verdict| of.iter().filter(|c| c.verdict() == v).count();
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
            let _ = writeln!(s);
        }
    }

    fn others_markdown(&self, s: &mut String) {
        let others: Vec<&Comparison> = self.comparisons.iter().filter(|c| !c.claim).collect();
        if others.is_empty() {
            return;
        }
        let _ = writeln!(s, "## Other comparisons (no verdict)\n");
        let _ = writeln!(
            s,
            "| comparison | task | final: Δ | p (Holm) | AUC: Δ | p (Holm) |"
        );
        let _ = writeln!(s, "|---|---|---:|---:|---:|---:|");
        for f in others.iter().filter(|c| c.metric == Metric::Final) {
            let Some(a) = others.iter().find(|c| {
                c.metric == Metric::Auc
                    && c.env == f.env
                    && c.algo == f.algo
                    && c.against == f.against
            }) else {
                continue;
            };
            let p = Comparison::p_text;
            let _ = writeln!(
                s,
                "| `{}` − `{}` | {} | {} | {} | {} | {} |",
                f.algo,
                f.against,
                f.env,
                fmt_diff(f.diff),
                p(f),
                fmt_diff(a.diff),
                p(a)
            );
        }
        let _ = writeln!(s);
    }

    fn aggregates_markdown(&self, s: &mut String) {
        if self.aggregates.is_empty() {
            return;
        }
        let _ = writeln!(s, "\n## Across tasks: probability of improvement\n");
        let _ = writeln!(
            s,
            "| comparison | tasks | final: P(X > Y) | 95% CI | verdict | AUC: P(X > Y) | 95% CI | verdict |"
        );
        let _ = writeln!(s, "|---|---:|---:|---|---|---:|---|---|");
        for f in self.aggregates.iter().filter(|a| a.metric == Metric::Final) {
            let Some(a) = self
                .aggregates
                .iter()
                .find(|a| a.metric == Metric::Auc && a.algo == f.algo && a.against == f.against)
            else {
                continue;
            };
            let verdict = |x: &Aggregate| {
                if x.claim { x.verdict().name() } else { "–" }
            };
            let ci = |x: &Aggregate| format!("[{:.2}, {:.2}]", x.ci95.0, x.ci95.1);
            let _ = writeln!(
                s,
                "| `{}` over `{}`{} | {} | {:.2} | {} | {} | {:.2} | {} | {} |",
                f.algo,
                f.against,
                if f.claim { " (claim)" } else { "" },
                f.envs.len(),
                f.prob,
                ci(f),
                verdict(f),
                a.prob,
                ci(a),
                verdict(a)
            );
        }
        let _ = writeln!(
            s,
            "\nP(X > Y): over the tasks that have both algorithms, the mean of each task's share \
             of seed pairs (one run of X, one of Y) in which X's value is higher, ties counting \
             one half (Agarwal et al. 2021, `rliable`'s probability of improvement). It does not \
             depend on the tasks' return scales, and it pools the tasks where the tests above \
             look at one at a time. 95% CI: percentile stratified bootstrap ({RESAMPLES} seeded \
             resamples of the seeds within each task and algorithm). Verdict (claims only): \
             *supported* if the CI lies above 0.5, *contradicted* if below, else *not shown*. \
             With 5 seeds a task the bootstrap is too narrow, as above, and where every \
             pair of a task goes one way no resample moves that task's share.\n"
        );
    }

    /// The CSV of the rows: one line per (task, algorithm, statistic).
    pub fn csv(&self) -> Result<String> {
        to_csv(self.rows.iter().flat_map(|r| {
            Metric::ALL.into_iter().map(move |metric| {
                let st = r.stat(metric);
                RowRecord {
                    env: &r.env,
                    algo: &r.algo,
                    metric: metric.name(),
                    n: st.per_seed.len(),
                    seeds: join(&r.seeds),
                    range_start: r.range.0,
                    range_end: r.range.1,
                    mean: st.mean,
                    std: st.std,
                    t_vs_sac: st.vs_sac.map(|w| w.t),
                    df_vs_sac: st.vs_sac.map(|w| w.df),
                    p_vs_sac: st.vs_sac.map(|w| w.p),
                    significant: match st.mark() {
                        " *↑" => "better",
                        " *↓" => "worse",
                        _ => "",
                    },
                    per_seed: join(&st.per_seed),
                    ci95_lo: st.ci95.0,
                    ci95_hi: st.ci95.1,
                }
            })
        }))
    }

    /// The CSV of the tests: one line per (pair, statistic, task).
    pub fn tests_csv(&self) -> Result<String> {
        to_csv(self.comparisons.iter().map(|c| TestRecord {
            algo: &c.algo,
            against: &c.against,
            metric: c.metric.name(),
            env: &c.env,
            claim: c.claim,
            diff: c.diff,
            t: c.welch.map(|w| w.t),
            df: c.welch.map(|w| w.df),
            p: c.welch.map(|w| w.p),
            p_holm: (!c.p_holm.is_nan()).then_some(c.p_holm),
            verdict: if c.claim { c.verdict().name() } else { "" },
            mde: c.mde,
        }))
    }

    /// The CSV of the across-task comparisons: one line per (pair, statistic).
    pub fn aggregates_csv(&self) -> Result<String> {
        to_csv(self.aggregates.iter().map(|a| AggregateRecord {
            algo: &a.algo,
            against: &a.against,
            metric: a.metric.name(),
            claim: a.claim,
            n_tasks: a.envs.len(),
            envs: a.envs.join(";"),
            prob: a.prob,
            ci95_lo: a.ci95.0,
            ci95_hi: a.ci95.1,
            verdict: if a.claim { a.verdict().name() } else { "" },
        }))
    }

    /// Writes `report.md`, `report.csv`, `tests.csv` and `aggregates.csv` into `out`
    /// (atomically), and with the primary test `paired.csv` and
    /// `paired_aggregates.csv`; returns their paths.
    pub fn write(&self, out: &Path) -> Result<Vec<PathBuf>> {
        std::fs::create_dir_all(out).map_err(|e| ResultsError::io(out, e))?;
        let mut paths = Vec::new();
        let mut files = vec![
            ("report.md", self.markdown()),
            ("report.csv", self.csv()?),
            ("tests.csv", self.tests_csv()?),
            ("aggregates.csv", self.aggregates_csv()?),
        ];
        if !self.paired.is_empty() {
            files.push(("paired.csv", paired::csv(&self.paired)?));
            files.push((
                "paired_aggregates.csv",
                paired::aggregates_csv(&self.paired_aggregates)?,
            ));
        }
        for (name, text) in files {
            let path = out.join(name);
            rpsa_core::fsio::atomic_write(&path, text.as_bytes())?;
            paths.push(path);
        }
        Ok(paths)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(env: &str, algo: &str, vals: &[f64]) -> Row {
        Row {
            env: env.into(),
            algo: algo.into(),
            seeds: (0..vals.len() as u64).collect(),
            range: (0.0, 100.0),
            final_return: Stat::new(vals.to_vec(), 1),
            auc: Stat::new(vals.iter().map(|v| v / 2.0).collect(), 2),
        }
    }

    /// The learners grid's question: each hybrid over TD3 is tested
    /// against TD3, Holm-adjusted over the tasks that have both; and with a
    /// peer's TD3 as a reference row, TD3 and the hybrids are tested against
    /// it, task by task (an algorithm without runs is not).
    #[test]
    fn the_hybrids_over_td3_are_tested_against_td3_and_a_reference_row() {
        let low: Vec<f64> = (0..5).map(f64::from).collect();
        let up: Vec<f64> = (10..15).map(f64::from).collect();
        let rows = vec![
            row("A", "td3", &low),
            row("A", "rpsa-td3", &up),
            row("A", "cem-rl", &up),
            row("A", "sb3-td3", &up),
            row("B", "td3", &up),
            row("B", "cem-rl", &low),
            row("B", "sb3-td3", &up),
        ];
        let refs = ["sb3-td3".to_string()];
        let tests = comparisons(&rows, &refs);
        let of = |algo: &str, against: &str| -> Vec<&Comparison> {
            tests
                .iter()
                .filter(|c| c.algo == algo && c.against == against && c.metric == Metric::Final)
                .collect()
        };
        let envs = |cs: &[&Comparison]| cs.iter().map(|c| c.env.clone()).collect::<Vec<_>>();
        let cem = of("cem-rl", "td3");
        assert_eq!(envs(&cem), ["A", "B"]);
        assert!(cem[0].diff > 0.0 && cem[1].diff < 0.0);
        assert!(cem.iter().all(|c| c.p_holm >= c.welch.unwrap().p));
        assert_eq!(of("rpsa-td3", "td3").len(), 1);
        assert!(!cem[0].claim);
        let td3 = of("td3", "sb3-td3");
        assert_eq!(envs(&td3), ["A", "B"]);
        assert!(td3[0].diff < 0.0 && td3[1].diff == 0.0);
        assert_eq!(of("cem-rl", "sb3-td3").len(), 2);
        assert_eq!(of("rpsa-td3", "sb3-td3").len(), 1);
        assert!(of("sac", "sb3-td3").is_empty());
        let pooled = aggregates(&rows, &refs);
        assert!(
            pooled
                .iter()
                .any(|a| a.algo == "td3" && a.against == "sb3-td3")
        );
        assert!(!pooled.iter().any(|a| a.algo == "sac"));
    }

    #[test]
    fn verdicts_use_holm_adjusted_p_per_claim_and_statistic() {
        let up: Vec<f64> = (10..15).map(f64::from).collect();
        let low: Vec<f64> = (0..5).map(f64::from).collect();
        let base: Vec<f64> = (1..6).map(f64::from).collect();
        let shifted: Vec<f64> = base.iter().map(|v| v + 2.5).collect();
        let rows = vec![
            row("A", "rpsa-rl", &up),
            row("A", "sac", &low),
            row("B", "rpsa-rl", &low),
            row("B", "sac", &up),
            row("C", "rpsa-rl", &[0.0, 5.0, 10.0]),
            row("C", "sac", &[1.0, 6.0, 9.0]),
            // t = 2.5 at df = 8: p ≈ 0.037 alone, above 0.05 once adjusted.
            row("D", "rpsa-rl", &shifted),
            row("D", "sac", &base),
            row("D", "r1es-rl", &base),
        ];
        let cs = comparisons(&rows, &[]);
        let of = |env: &str, against: &str, m: Metric| {
            cs.iter()
                .find(|c| c.env == env && c.against == against && c.metric == m && c.claim)
                .unwrap()
        };
        assert_eq!(of("A", "sac", Metric::Final).verdict(), Verdict::Supported);
        assert_eq!(
            of("B", "sac", Metric::Final).verdict(),
            Verdict::Contradicted
        );
        assert_eq!(of("C", "sac", Metric::Final).verdict(), Verdict::NotShown);
        let d = of("D", "sac", Metric::Final);
        let p = d.welch.unwrap().p;
        assert!(p < ALPHA && d.p_holm >= ALPHA, "p {p}, Holm {}", d.p_holm);
        assert_eq!(d.verdict(), Verdict::NotShown);
        assert!(d.mde.is_some_and(|m| (m - 3.195).abs() < 1e-3));
        // The family is one claim and one statistic over the four tasks.
        let fam: Vec<&Comparison> = cs
            .iter()
            .filter(|c| c.against == "sac" && c.algo == "rpsa-rl" && c.metric == Metric::Final)
            .collect();
        assert_eq!(fam.len(), 4);
        let raw: Vec<f64> = fam.iter().map(|c| c.welch.unwrap().p).collect();
        for (c, h) in fam.iter().zip(stats::holm_adjust(&raw)) {
            assert_eq!(c.p_holm, h);
            assert!(c.p_holm >= c.welch.unwrap().p);
        }
        // R1-ES-RL only on D: its claim is a family of one, so unadjusted.
        let r = of("D", "r1es-rl", Metric::Final);
        assert_eq!(r.p_holm, r.welch.unwrap().p);
        assert_eq!(r.verdict(), Verdict::Supported);
        assert_eq!(cs.iter().filter(|c| c.against == "r1es-rl").count(), 2);
        // The AUC is its own family.
        assert!(cs.iter().any(|c| c.metric == Metric::Auc && c.env == "A"));
        // Markdown: the claim tables and the summary line.
        let ags = aggregates(&rows, &[]);
        let ag = |against: &str, m: Metric| {
            ags.iter()
                .find(|a| a.algo == "rpsa-rl" && a.against == against && a.metric == m)
                .unwrap()
        };
        // A: 1, B: 0, C: 4/9, D: 22/25 of the seed pairs won.
        let vs_sac = ag("sac", Metric::Final);
        assert_eq!(vs_sac.envs, ["A", "B", "C", "D"]);
        assert!((vs_sac.prob - (1.0 + 0.0 + 4.0 / 9.0 + 0.88) / 4.0).abs() < 1e-12);
        assert!(vs_sac.claim && vs_sac.ci95.0 < 0.5 && vs_sac.ci95.1 > 0.5);
        assert_eq!(vs_sac.verdict(), Verdict::NotShown);
        let vs_r1 = ag("r1es-rl", Metric::Final);
        assert_eq!((vs_r1.envs.len(), vs_r1.prob), (1, 0.88));
        assert_eq!(vs_r1.verdict(), Verdict::Supported, "{vs_r1:?}");
        // The two claims and R1-ES-RL against SAC (on D), each × two statistics.
        assert_eq!(ags.len(), 6, "{ags:?}");
        assert!(ags[..4].iter().all(|a| a.claim) && !ags[4].claim);
        let rep = Report {
            rows: rows.clone(),
            comparisons: cs,
            aggregates: ags,
            sources: vec![PathBuf::from("runs")],
            references: vec![],
            machines: vec![],
            paired: vec![],
            paired_aggregates: vec![],
        };
        let md = rep.markdown();
        assert!(
            md.contains(
                "final return: supported on 1 of 4 tasks, contradicted on 1, not shown on 2."
            ),
            "{md}"
        );
        // D: variances 2.5, n = 5 each, so se = 1 and df = 8: MDE = 2.306 + 0.889.
        assert!(md.contains("| D | +2.50 | 3.19 |"), "{md}");
        let tests = rep.tests_csv().unwrap();
        assert!(tests.contains("rpsa-rl,sac,final,A,true,10.0,"), "{tests}");
        assert!(
            md.contains("| `rpsa-rl` over `r1es-rl` (claim) | 1 | 0.88 | ["),
            "{md}"
        );
        let agg = rep.aggregates_csv().unwrap();
        assert!(
            agg.contains("rpsa-rl,r1es-rl,final,true,1,D,0.88,"),
            "{agg}"
        );
        assert!(agg.lines().nth(1).unwrap().ends_with(",not shown"), "{agg}");
    }

    #[test]
    fn bootstrap_seeds_differ_by_task_algorithm_and_statistic() {
        let a = bootstrap_seed("Hopper-v5", "sac", Metric::Final);
        assert_eq!(a, bootstrap_seed("Hopper-v5", "sac", Metric::Final));
        assert_ne!(a, bootstrap_seed("Hopper-v5", "sac", Metric::Auc));
        assert_ne!(a, bootstrap_seed("Hopper-v5", "rpsa-rl", Metric::Final));
        assert_ne!(a, bootstrap_seed("Hopper-v", "5sac", Metric::Final));
    }
}

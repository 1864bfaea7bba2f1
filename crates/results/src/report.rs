//! The results table: final and area-under-curve return per algorithm and
//! task, mean ± std over seeds, and Welch's t-test against SAC.
//!
//! *Final return*: each seed's last evaluation, made once it reached the
//! budget. *AUC*: the trapezoid integral of each seed's curve over the
//! environment's report range (see `curves`) divided by its length, i.e. the
//! mean evaluation return over training. Significance: Welch's unequal-variance
//! t-test (two-sided) of the algorithm's seeds against SAC's on the same
//! task; `*` marks p < 0.05, with ↑ (better than SAC) or ↓ (worse).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::curves::EnvCurves;
use crate::error::{Result, ResultsError};
use crate::stats::{self, Welch};

/// The algorithm the significance tests compare against.
pub const BASELINE: &str = rpsa_core::Algo::Sac.name();
/// Significance level of the mark.
pub const ALPHA: f64 = 0.05;

/// One statistic (final or AUC) of one algorithm on one task.
#[derive(Debug, Clone, PartialEq)]
pub struct Stat {
    pub per_seed: Vec<f64>,
    pub mean: f64,
    pub std: f64,
    /// Welch's test against SAC (None for SAC itself, without SAC, or n < 2).
    pub vs_sac: Option<Welch>,
}

impl Stat {
    fn new(per_seed: Vec<f64>) -> Self {
        Self {
            mean: stats::mean(&per_seed),
            std: stats::sample_std(&per_seed),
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
                final_return: Stat::new(c.final_per_seed.clone()),
                auc: Stat::new(c.auc_per_seed.clone()),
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

fn fmt_num(x: f64) -> String {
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

/// The Markdown report: two task × algorithm tables (final, AUC) and a note
/// on the test. `sources` lists the run roots it was made from.
pub fn markdown(rows: &[Row], sources: &[PathBuf]) -> String {
    let mut algos: Vec<&str> = Vec::new();
    let mut envs: Vec<&str> = Vec::new();
    for r in rows {
        if !algos.contains(&r.algo.as_str()) {
            algos.push(&r.algo);
        }
        if !envs.contains(&r.env.as_str()) {
            envs.push(&r.env);
        }
    }
    algos.sort_by_key(|a| crate::order_key(crate::ALGO_ORDER, a));
    let mut s = String::new();
    let src: Vec<String> = sources
        .iter()
        .map(|p| format!("`{}`", p.display()))
        .collect();
    let _ = writeln!(s, "# Results\n\nRuns under {}.\n", src.join(", "));
    for (title, auc, pick) in [
        (
            "Final evaluation return",
            false,
            (|r: &Row| &r.final_return) as fn(&Row) -> &Stat,
        ),
        (
            "Mean evaluation return over training (area under the curve / steps)",
            true,
            |r: &Row| &r.auc,
        ),
    ] {
        let _ = writeln!(s, "## {title}\n");
        let _ = writeln!(s, "| task | steps | {} |", algos.join(" | "));
        let _ = writeln!(s, "|---|---:|{}", "---:|".repeat(algos.len()));
        for env in &envs {
            let range = rows
                .iter()
                .find(|r| r.env == *env)
                .map(|r| r.range)
                .unwrap_or((f64::NAN, f64::NAN));
            let cell = if auc {
                format!("{:.0}–{:.0}", range.0, range.1)
            } else {
                format!("{:.0}", range.1)
            };
            let mut line = format!("| {env} | {cell} |");
            for a in &algos {
                match rows.iter().find(|r| r.env == *env && r.algo == *a) {
                    Some(r) => {
                        let st = pick(r);
                        let _ = write!(
                            line,
                            " {} ± {} (n={}){} |",
                            fmt_num(st.mean),
                            fmt_num(st.std),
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
        "Mean ± sample standard deviation over seeds (n − 1). *Final*: each seed's last evaluation \
         return, made once the run reached its budget (`steps` column). *AUC*: the trapezoid integral of \
         each seed's evaluation curve (linear between its evaluations, held at its ends) over the steps \
         range shown, the same for every algorithm of the task, divided by the range's length. \
         `*↑` / `*↓`: better / worse than SAC on the same task by Welch's two-sided t-test \
         (unequal variances, Welch–Satterthwaite df), p < {ALPHA}; no mark: not significant, or SAC \
         itself. With 3 seeds the test has little power: an unmarked difference is not evidence of equality. \
         t, df and p of every test are in `report.csv`."
    );
    s
}

/// The CSV report: one line per (task, algorithm, statistic).
pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "env,algo,metric,n,seeds,range_start,range_end,mean,std,t_vs_sac,df_vs_sac,p_vs_sac,significant,per_seed\n",
    );
    for r in rows {
        for (metric, st) in [("final", &r.final_return), ("auc", &r.auc)] {
            let (t, df, p) = st
                .vs_sac
                .map(|w| (w.t.to_string(), w.df.to_string(), w.p.to_string()))
                .unwrap_or_default();
            let sig = match st.mark() {
                " *↑" => "better",
                " *↓" => "worse",
                _ => "",
            };
            let seeds: Vec<String> = r.seeds.iter().map(|x| x.to_string()).collect();
            let vals: Vec<String> = st.per_seed.iter().map(|x| x.to_string()).collect();
            let _ = writeln!(
                s,
                "{},{},{metric},{},{},{},{},{},{},{t},{df},{p},{sig},{}",
                r.env,
                r.algo,
                st.per_seed.len(),
                seeds.join(";"),
                r.range.0,
                r.range.1,
                st.mean,
                st.std,
                vals.join(";")
            );
        }
    }
    s
}

/// Writes `report.md` and `report.csv` into `out`; returns their paths.
pub fn write(rows: &[Row], sources: &[PathBuf], out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).map_err(|e| ResultsError::io(out, e))?;
    let md = out.join("report.md");
    let cs = out.join("report.csv");
    std::fs::write(&md, markdown(rows, sources)).map_err(|e| ResultsError::io(&md, e))?;
    std::fs::write(&cs, csv(rows)).map_err(|e| ResultsError::io(&cs, e))?;
    Ok(vec![md, cs])
}

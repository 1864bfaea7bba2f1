//! Learning curves over seeds on common step grids.
//!
//! Algorithms take environment steps in chunks of different sizes (a whole
//! ES generation of λ episodes, or one SAC episode), so their evaluations fall
//! on different points of the `eval.every_steps` grid. Two grids follow:
//!
//! - *Plot grid*, per (environment, algorithm): the union of its seeds'
//!   `grid_step` values within the range all its seeds cover (largest first
//!   evaluation to smallest last one). Each seed's `eval/return` is
//!   interpolated linearly onto it; the band is mean ± std (sample std,
//!   n − 1) or a percentile-bootstrap 95% CI of the mean.
//! - *Report range*, per environment: from the latest first evaluation of any
//!   run to the budget (`steps`; for an unfinished run its last evaluation),
//!   the same for every algorithm. AUC integrates each seed's curve over the
//!   union of all grid steps in that range (a curve is held at its end values
//!   outside its evaluations). The final return is each seed's last
//!   evaluation, made once it reached the budget. [`build_curves_from`]
//!   starts the range later, at a given step: the mean return over a later
//!   part of training.

use std::collections::BTreeMap;

use crate::error::{Result, ResultsError};
use crate::run::RunData;
use crate::stats;

/// What the shaded band around the mean shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Band {
    /// Mean ± sample standard deviation over seeds.
    Std,
    /// Percentile bootstrap 95% CI of the mean over seeds (seeded resamples).
    Ci95 { resamples: usize, seed: u64 },
}

impl Band {
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "std" => Ok(Band::Std),
            "ci95" | "ci" | "bootstrap" => Ok(Band::Ci95 {
                resamples: 10_000,
                seed: 0,
            }),
            _ => Err(ResultsError::Config(format!(
                "band {s:?}: allowed: std, ci95"
            ))),
        }
    }

    /// Legend text of the band for `n` seeds.
    pub fn label(&self, n: usize) -> String {
        match self {
            Band::Std => format!("mean ± std over {n} seeds"),
            Band::Ci95 { .. } => format!("mean and bootstrap 95% CI over {n} seeds"),
        }
    }
}

/// One algorithm's curve on one environment.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    pub algo: String,
    pub seeds: Vec<u64>,
    /// The plot grid of this algorithm (environment steps).
    pub grid: Vec<f64>,
    /// `per_seed[k][i]`: seed k's return at grid point i.
    pub per_seed: Vec<Vec<f64>>,
    pub mean: Vec<f64>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    /// Each seed's last evaluation return.
    pub final_per_seed: Vec<f64>,
    /// Each seed's mean return over the environment's report range (trapezoid AUC / length).
    pub auc_per_seed: Vec<f64>,
}

/// All algorithms' curves on one environment.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvCurves {
    pub env: String,
    /// The report range (first, last) in environment steps (see the module docs).
    pub range: (f64, f64),
    /// In the paper's legend order.
    pub curves: Vec<Curve>,
}

impl EnvCurves {
    pub fn curve(&self, algo: &str) -> Option<&Curve> {
        self.curves.iter().find(|c| c.algo == algo)
    }
}

/// (position in the paper's order, name).
type SortKey = (usize, String);

fn xs_ys(r: &RunData) -> (Vec<f64>, Vec<f64>) {
    (
        r.evals.iter().map(|e| e.grid_step as f64).collect(),
        r.evals.iter().map(|e| e.ret).collect(),
    )
}

/// The plot grid of one algorithm's runs (see the module docs). When the
/// seeds' ranges do not overlap, every grid step of every seed is used.
pub fn common_grid(runs: &[&RunData]) -> Result<Vec<f64>> {
    let mut lo = 0u64;
    let mut hi = u64::MAX;
    for r in runs {
        let (Some(first), Some(last)) = (r.evals.first(), r.evals.last()) else {
            return Err(ResultsError::Empty(format!(
                "{}: no evaluations",
                r.dir.display()
            )));
        };
        lo = lo.max(first.grid_step);
        hi = hi.min(last.grid_step);
    }
    if runs.is_empty() {
        return Err(ResultsError::Empty("no runs".into()));
    }
    if lo > hi {
        (lo, hi) = (0, u64::MAX);
    }
    let mut grid: Vec<u64> = runs
        .iter()
        .flat_map(|r| r.evals.iter().map(|e| e.grid_step))
        .filter(|&g| g >= lo && g <= hi)
        .collect();
    grid.sort_unstable();
    grid.dedup();
    Ok(grid.into_iter().map(|g| g as f64).collect())
}

/// The report range of an environment's runs and the integration points in
/// it; `from` starts the range there if that is later than its start. A
/// `from` at or past the range's end is an error naming both.
fn report_grid(env: &str, runs: &[&RunData], from: Option<u64>) -> Result<((f64, f64), Vec<f64>)> {
    let reach = |r: &RunData| {
        let last = r.evals.last().map(|e| e.grid_step).unwrap_or(0);
        if r.finished() {
            r.steps
        } else {
            last.min(r.steps)
        }
    };
    let hi = runs.iter().map(|r| reach(r)).min().unwrap_or(0);
    let lo = runs
        .iter()
        .filter_map(|r| r.evals.first().map(|e| e.grid_step))
        .max()
        .unwrap_or(0)
        .min(hi);
    let lo = match from {
        Some(f) if f >= hi => {
            return Err(ResultsError::Config(format!(
                "{env}: the AUC range cannot start at {f} (--auc-from): its runs reach {hi} steps"
            )));
        }
        Some(f) => lo.max(f),
        None => lo,
    };
    let mut pts: Vec<u64> = runs
        .iter()
        .flat_map(|r| r.evals.iter().map(|e| e.grid_step))
        .filter(|&g| g > lo && g < hi)
        .chain([lo, hi])
        .collect();
    pts.sort_unstable();
    pts.dedup();
    Ok((
        (lo as f64, hi as f64),
        pts.into_iter().map(|g| g as f64).collect(),
    ))
}

/// Groups runs by environment then algorithm and builds the curves and the
/// per-seed final and AUC values. Two runs with the same (env, algo, seed)
/// are an error naming both directories.
pub fn build_curves(runs: &[RunData], band: Band) -> Result<Vec<EnvCurves>> {
    build_curves_from(runs, band, None)
}

/// [`build_curves`] with the AUC range of every environment starting at
/// `auc_from` steps where that is later than its own start (`rpsa report
/// --auc-from`).
pub fn build_curves_from(
    runs: &[RunData],
    band: Band,
    auc_from: Option<u64>,
) -> Result<Vec<EnvCurves>> {
    let mut by_env: BTreeMap<SortKey, BTreeMap<SortKey, Vec<&RunData>>> = BTreeMap::new();
    for r in runs {
        if r.evals.is_empty() {
            return Err(ResultsError::Empty(format!(
                "{}: no evaluations",
                r.dir.display()
            )));
        }
        by_env
            .entry(crate::order_key(crate::ENV_ORDER, &r.env))
            .or_default()
            .entry(crate::order_key(crate::ALGO_ORDER, &r.algo))
            .or_default()
            .push(r);
    }
    let mut out = Vec::new();
    for ((_, env), algos) in by_env {
        let all: Vec<&RunData> = algos.values().flatten().copied().collect();
        let (range, pts) = report_grid(&env, &all, auc_from)?;
        let mut curves = Vec::new();
        for ((_, algo), mut group) in algos {
            group.sort_by_key(|r| r.seed);
            if let Some(w) = group.windows(2).find(|w| w[0].seed == w[1].seed) {
                return Err(ResultsError::Config(format!(
                    "{env} {algo} seed {} appears twice: {} and {}",
                    w[0].seed,
                    w[0].dir.display(),
                    w[1].dir.display()
                )));
            }
            let grid = common_grid(&group)?;
            let per_seed: Vec<Vec<f64>> = group
                .iter()
                .map(|r| {
                    let (xs, ys) = xs_ys(r);
                    grid.iter().map(|&g| stats::interp(&xs, &ys, g)).collect()
                })
                .collect();
            let (mut mean, mut lo, mut hi) = (Vec::new(), Vec::new(), Vec::new());
            for i in 0..grid.len() {
                let col: Vec<f64> = per_seed.iter().map(|s| s[i]).collect();
                let m = stats::mean(&col);
                let (l, h) = match band {
                    Band::Std => {
                        let s = stats::sample_std(&col);
                        (m - s, m + s)
                    }
                    Band::Ci95 { resamples, seed } => {
                        stats::bootstrap_ci(&col, 0.95, resamples, seed ^ i as u64)
                    }
                };
                mean.push(m);
                lo.push(l);
                hi.push(h);
            }
            let final_per_seed = group
                .iter()
                .map(|r| r.evals.last().map(|e| e.ret).unwrap_or(f64::NAN))
                .collect();
            let auc_per_seed = group
                .iter()
                .map(|r| {
                    let (xs, ys) = xs_ys(r);
                    let vals: Vec<f64> = pts.iter().map(|&g| stats::interp(&xs, &ys, g)).collect();
                    stats::trapezoid_mean(&pts, &vals)
                })
                .collect();
            curves.push(Curve {
                algo,
                seeds: group.iter().map(|r| r.seed).collect(),
                grid,
                per_seed,
                mean,
                lo,
                hi,
                final_per_seed,
                auc_per_seed,
            });
        }
        out.push(EnvCurves { env, range, curves });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::EvalPoint;
    use approx::assert_relative_eq;
    use std::path::PathBuf;

    fn run(env: &str, algo: &str, seed: u64, pts: &[(u64, f64)]) -> RunData {
        RunData {
            dir: PathBuf::from(format!("{env}/{algo}/seed{seed}")),
            algo: algo.into(),
            env: env.into(),
            seed,
            steps: pts.last().map(|p| p.0).unwrap_or(0),
            evals: pts
                .iter()
                .map(|&(g, r)| EvalPoint {
                    step: g,
                    grid_step: g,
                    ret: r,
                    ret_std: 0.0,
                })
                .collect(),
        }
    }

    #[test]
    fn grids_interpolate_and_report_range_is_shared() {
        let runs = vec![
            run(
                "Hopper-v5",
                "sac",
                0,
                &[(0, 0.0), (100, 10.0), (200, 20.0), (230, 23.0)],
            ),
            run("Hopper-v5", "sac", 1, &[(0, 0.0), (100, 30.0), (210, 40.0)]),
            run(
                "Hopper-v5",
                "rpsa-rl",
                0,
                &[(0, 5.0), (100, 5.0), (200, 5.0), (205, 5.0)],
            ),
            run("Ant-v5", "sac", 0, &[(0, 1.0), (50, 2.0)]),
        ];
        let envs = build_curves(&runs, Band::Std).unwrap();
        // Paper order: Hopper before Ant; rpsa-rl before sac.
        assert_eq!(
            envs.iter().map(|e| e.env.as_str()).collect::<Vec<_>>(),
            ["Hopper-v5", "Ant-v5"]
        );
        let h = &envs[0];
        assert_eq!(
            h.curves.iter().map(|c| c.algo.as_str()).collect::<Vec<_>>(),
            ["rpsa-rl", "sac"]
        );
        assert_eq!(h.range, (0.0, 205.0));
        let sac = h.curve("sac").unwrap();
        assert_eq!(sac.seeds, vec![0, 1]);
        assert_eq!(sac.grid, vec![0.0, 100.0, 200.0, 210.0]);
        assert_eq!(
            h.curve("rpsa-rl").unwrap().grid,
            vec![0.0, 100.0, 200.0, 205.0]
        );
        // Seed 1 at 200: 30 + 10·100/110; seed 0 at 210: 20 + 3·10/30.
        assert_relative_eq!(sac.per_seed[1][2], 30.0 + 1000.0 / 110.0);
        assert_relative_eq!(sac.per_seed[0][3], 21.0);
        assert_relative_eq!(sac.mean[3], 30.5);
        let s = stats::sample_std(&[21.0, 40.0]);
        assert_relative_eq!(sac.hi[3] - sac.mean[3], s, epsilon = 1e-12);
        assert_relative_eq!(sac.mean[3] - sac.lo[3], s, epsilon = 1e-12);
        assert_eq!(sac.final_per_seed, vec![23.0, 40.0]);
        // AUC over [0, 205] on the points 0, 100, 200, 205 of every run.
        let pts = [0.0, 100.0, 200.0, 205.0];
        let v1 = [0.0, 30.0, 30.0 + 1000.0 / 110.0, 30.0 + 1050.0 / 110.0];
        assert_relative_eq!(sac.auc_per_seed[1], stats::trapezoid_mean(&pts, &v1));
        assert_relative_eq!(h.curve("rpsa-rl").unwrap().auc_per_seed[0], 5.0);
    }

    /// A later start of the AUC range: the mean of each curve over
    /// [from, end], the curve interpolated at `from`; the final return is
    /// unchanged, and a start at or past the end is an error.
    #[test]
    fn the_auc_range_can_start_later() {
        let runs = vec![
            run("E", "sac", 0, &[(0, 0.0), (100, 10.0), (200, 30.0)]),
            run("E", "td3", 0, &[(0, -1.0), (150, 5.0), (200, 5.0)]),
        ];
        let e = build_curves_from(&runs, Band::Std, Some(50)).unwrap();
        assert_eq!(e[0].range, (50.0, 200.0));
        // sac over [50, 200]: (5+10)/2·50 + (10+30)/2·100 = 2375, / 150.
        assert_relative_eq!(e[0].curve("sac").unwrap().auc_per_seed[0], 2375.0 / 150.0);
        // td3 at 50: 1, at 100: 3; (1+3)/2·50 + (3+5)/2·50 + 5·50 = 550, / 150.
        assert_relative_eq!(e[0].curve("td3").unwrap().auc_per_seed[0], 550.0 / 150.0);
        assert_eq!(e[0].curve("sac").unwrap().final_per_seed, vec![30.0]);
        let whole = build_curves(&runs, Band::Std).unwrap();
        assert_eq!(whole[0].range, (0.0, 200.0));
        assert!(whole[0].curve("sac").unwrap().auc_per_seed[0] != 2375.0 / 150.0);
        let err = build_curves_from(&runs, Band::Std, Some(200))
            .unwrap_err()
            .to_string();
        assert!(err.contains("E") && err.contains("200"), "{err}");
        // A start before the runs' first evaluations changes nothing.
        let early = build_curves_from(&runs, Band::Std, Some(0)).unwrap();
        assert_eq!(early[0].range, whole[0].range);
    }

    #[test]
    fn duplicate_seeds_are_errors_and_disjoint_seeds_use_all_points() {
        let runs = vec![
            run("E", "sac", 0, &[(0, 0.0), (10, 1.0)]),
            run("E", "sac", 0, &[(0, 0.0), (10, 1.0)]),
        ];
        assert!(
            build_curves(&runs, Band::Std)
                .unwrap_err()
                .to_string()
                .contains("twice")
        );
        let runs = vec![
            run("E", "sac", 0, &[(0, 0.0), (10, 1.0)]),
            run("E", "sac", 1, &[(20, 0.0), (30, 1.0)]),
        ];
        let e = build_curves(&runs, Band::Std).unwrap();
        assert_eq!(e[0].curves[0].grid, vec![0.0, 10.0, 20.0, 30.0]);
        // Different chunk sizes: an ES run whose only evaluation is past the
        // budget, SAC evaluated along the way (the case of a tiny grid).
        let runs = vec![
            run("E", "r1es", 0, &[(800, -5.0)]),
            run("E", "sac", 0, &[(200, 1.0), (400, 2.0), (600, 3.0)]),
        ];
        let e = build_curves(&runs, Band::Std).unwrap();
        assert_eq!(e[0].range, (600.0, 600.0));
        assert_eq!(e[0].curve("r1es").unwrap().auc_per_seed, vec![-5.0]);
        assert_eq!(e[0].curve("sac").unwrap().auc_per_seed, vec![3.0]);
    }
}

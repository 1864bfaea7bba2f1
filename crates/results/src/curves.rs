//! Learning curves over seeds on a common step grid.
//!
//! Per environment, the grid is the union of every run's `grid_step` values
//! (all algorithms of that environment) restricted to the range every run
//! covers: from the largest first evaluation to the smallest last one. Each
//! run's `eval/return` is interpolated linearly onto it; a band is mean ± std
//! (sample std, n − 1) or a percentile-bootstrap 95% CI of the mean.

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
    /// `per_seed[k][i]`: seed k's return at grid point i.
    pub per_seed: Vec<Vec<f64>>,
    pub mean: Vec<f64>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

/// All algorithms' curves on one environment, on one grid.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvCurves {
    pub env: String,
    pub grid: Vec<f64>,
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

/// The common grid of a set of runs (see the module docs).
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
    if runs.is_empty() || lo > hi {
        return Err(ResultsError::Empty(format!(
            "the runs' evaluation ranges do not overlap (latest first evaluation {lo}, earliest last {hi})"
        )));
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

/// Groups runs by environment then algorithm, builds the common grid per
/// environment and the curves on it. Two runs with the same (env, algo,
/// seed) are an error (naming both directories).
pub fn build_curves(runs: &[RunData], band: Band) -> Result<Vec<EnvCurves>> {
    let mut by_env: BTreeMap<SortKey, BTreeMap<SortKey, Vec<&RunData>>> = BTreeMap::new();
    for r in runs {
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
        let grid = common_grid(&all)?;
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
            let per_seed: Vec<Vec<f64>> = group
                .iter()
                .map(|r| {
                    let xs: Vec<f64> = r.evals.iter().map(|e| e.grid_step as f64).collect();
                    let ys: Vec<f64> = r.evals.iter().map(|e| e.ret).collect();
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
            curves.push(Curve {
                algo,
                seeds: group.iter().map(|r| r.seed).collect(),
                per_seed,
                mean,
                lo,
                hi,
            });
        }
        out.push(EnvCurves { env, grid, curves });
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
    fn grid_is_union_within_common_range_and_curves_interpolate() {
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
        // Paper order: Hopper before Ant.
        assert_eq!(
            envs.iter().map(|e| e.env.as_str()).collect::<Vec<_>>(),
            ["Hopper-v5", "Ant-v5"]
        );
        let h = &envs[0];
        assert_eq!(h.grid, vec![0.0, 100.0, 200.0, 205.0]);
        assert_eq!(
            h.curves.iter().map(|c| c.algo.as_str()).collect::<Vec<_>>(),
            ["rpsa-rl", "sac"]
        );
        let sac = h.curve("sac").unwrap();
        assert_eq!(sac.seeds, vec![0, 1]);
        // Seed 1 at 200: 30 + 10·100/110; at 205: 30 + 10·105/110.
        assert_relative_eq!(sac.per_seed[1][2], 30.0 + 1000.0 / 110.0);
        assert_relative_eq!(sac.per_seed[0][3], 20.5);
        let m = (20.5 + 30.0 + 1050.0 / 110.0) / 2.0;
        assert_relative_eq!(sac.mean[3], m);
        let s = stats::sample_std(&[20.5, 30.0 + 1050.0 / 110.0]);
        assert_relative_eq!(sac.hi[3] - sac.mean[3], s, epsilon = 1e-12);
        assert_relative_eq!(sac.mean[3] - sac.lo[3], s, epsilon = 1e-12);
    }

    #[test]
    fn duplicate_seeds_and_disjoint_ranges_are_errors() {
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
        assert!(
            build_curves(&runs, Band::Std)
                .unwrap_err()
                .to_string()
                .contains("overlap")
        );
    }
}

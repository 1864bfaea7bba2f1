//! Conformance of the large-scale strategies with their PyPop7 0.0.82
//! classes (sep-CMA-ES with `SEPCMAES`, LM-MA-ES with `LMMAES`, Rm-ES with
//! `RMES`), in the setup
//! of `rpsa es --es KIND --fn F --dim N --sigma0 20/3 --x0 uniform:-10:10
//! --target 1e-8 --max-evals B`: median evaluations to f <= 1e-8 within ±20%
//! of PyPop7's on sphere-100, cigar-100 and sphere-1000, and within ±35% on
//! rosenbrock-100; where PyPop7's median run does not get there, the median
//! log10 best f at the budget within 0.5. On seeds other than the reference's.
//!
//! The references are `tests/data/pypop7_<KIND>.json`, written by
//! `scripts/reference/pypop7/run_es.py --class KIND` (pinned venv:
//! `scripts/reference/pypop7/setup.sh`), seeds 0-10.

use std::ops::ControlFlow;

use rpsa_es::functions::{Problem, TestFunction};
use rpsa_es::registry::{self, EsConfig};
use rpsa_es::{Driver, InitialMean, LambdaControl, Stopping};
use serde_json::Value;

fn reference(kind: &str) -> Value {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(format!("tests/data/pypop7_{kind}.json"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let k = v.len();
    if k % 2 == 1 {
        v[k / 2]
    } else {
        0.5 * (v[k / 2 - 1] + v[k / 2])
    }
}

/// (evaluations to 1e-8 or +inf, log10 best f) of our runs on `seeds`.
fn ours(
    kind: &str,
    function: TestFunction,
    dim: usize,
    budget: u64,
    seeds: std::ops::Range<u64>,
) -> Vec<(f64, f64)> {
    let problem = Problem::new(function, dim);
    seeds
        .map(|seed| {
            let m0 = InitialMean::Uniform {
                lo: -10.0,
                hi: 10.0,
            }
            .sample(dim, seed);
            let es = registry::build(&EsConfig {
                kind: kind.into(),
                options: Value::Null,
                lambda: LambdaControl::Fixed,
                seed,
                m0,
                sigma0: 20.0 / 3.0,
                maximize: false,
            })
            .unwrap();
            let stop = Stopping {
                target: Some(1e-8),
                max_evaluations: Some(budget),
                ..Stopping::default()
            };
            let s = Driver::new(es, stop)
                .run(|x| problem.eval(x), |_| ControlFlow::Continue(()))
                .unwrap();
            let ev = if s.best_f <= 1e-8 {
                s.evaluations as f64
            } else {
                f64::INFINITY
            };
            (ev, s.best_f.max(1e-300).log10())
        })
        .collect()
}

fn check(kind: &str, function: TestFunction, dim: usize, tolerance: f64) {
    let reference = reference(kind);
    let row = reference["convergence"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["function"] == function.name() && r["dim"] == dim)
        .unwrap_or_else(|| panic!("no PyPop7 row for {function} n={dim}"));
    let budget = row["budget"].as_u64().unwrap();
    let seeds = row["runs"].as_array().unwrap().len() as u64;
    assert!(seeds >= 5);
    // Seeds the reference did not use.
    let runs = ours(kind, function, dim, budget, 1000..1000 + seeds);
    let evals = median(runs.iter().map(|r| r.0).collect());
    match row["median_evaluations"].as_f64() {
        Some(theirs) => {
            let ratio = evals / theirs;
            assert!(
                (1.0 - tolerance..=1.0 + tolerance).contains(&ratio),
                "{kind} {function} n={dim}: median evaluations {evals} against PyPop7's {theirs} (ratio {ratio:.3})"
            );
        }
        None => {
            let theirs = row["median_log10_best_f"].as_f64().unwrap();
            let log_f = median(runs.iter().map(|r| r.1).collect());
            assert!(
                (log_f - theirs).abs() <= 0.5,
                "{kind} {function} n={dim}: median log10 best f {log_f:.2} against PyPop7's {theirs:.2}"
            );
        }
    }
}

#[test]
fn sepcmaes_sphere_100() {
    check("sepcmaes", TestFunction::Sphere, 100, 0.20);
}

#[test]
fn sepcmaes_cigar_100() {
    check("sepcmaes", TestFunction::Cigar, 100, 0.20);
}

#[test]
fn sepcmaes_sphere_1000() {
    check("sepcmaes", TestFunction::Sphere, 1000, 0.20);
}

#[test]
fn sepcmaes_rosenbrock_100() {
    check("sepcmaes", TestFunction::Rosenbrock, 100, 0.35);
}

#[test]
fn lmmaes_sphere_100() {
    check("lmmaes", TestFunction::Sphere, 100, 0.20);
}

#[test]
fn lmmaes_cigar_100() {
    check("lmmaes", TestFunction::Cigar, 100, 0.20);
}

#[test]
fn lmmaes_sphere_1000() {
    check("lmmaes", TestFunction::Sphere, 1000, 0.20);
}

#[test]
fn lmmaes_rosenbrock_100() {
    check("lmmaes", TestFunction::Rosenbrock, 100, 0.35);
}

#[test]
fn rmes_sphere_100() {
    check("rmes", TestFunction::Sphere, 100, 0.20);
}

#[test]
fn rmes_cigar_100() {
    check("rmes", TestFunction::Cigar, 100, 0.20);
}

#[test]
fn rmes_sphere_1000() {
    check("rmes", TestFunction::Sphere, 1000, 0.20);
}

#[test]
fn rmes_rosenbrock_100() {
    check("rmes", TestFunction::Rosenbrock, 100, 0.35);
}

//! Conformance with PyPop7's `R1ES` (0.0.82): median evaluations to reach
//! f <= 1e-8 over the same seeds (0-4, or 0-14 at n = 10) agree within ±15% on the noiseless test functions.
//!
//! The reference is `tests/data/pypop7_r1es.json`, written by
//! `scripts/reference/pypop7/run_r1es.py`. The cases run here are those cheap
//! enough for a debug build; the full table (n = 1000 and the expensive ones)
//! comes from `cargo run --release -p rpsa-es --example convergence`, and is
//! in the crate README.

use std::ops::ControlFlow;

use rpsa_es::functions::{Problem, TestFunction};
use rpsa_es::{Driver, InitialMean, R1es, R1esConfig, Stopping};
use serde_json::Value;

fn reference() -> Value {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/pypop7_r1es.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Our median evaluations to f <= 1e-8 over seeds 0..seeds (None if the
/// median run fails).
fn ours(function: TestFunction, dim: usize, budget: u64, seeds: u64) -> Option<f64> {
    let problem = Problem::new(function, dim);
    let mut evals = Vec::new();
    for seed in 0..seeds {
        let m0 = InitialMean::Uniform {
            lo: -10.0,
            hi: 10.0,
        }
        .sample(dim, seed);
        let es = R1es::new(
            R1esConfig {
                seed,
                ..R1esConfig::default()
            },
            m0,
            20.0 / 3.0,
        )
        .unwrap();
        let stop = Stopping {
            target: Some(1e-8),
            max_evaluations: Some(budget),
            ..Stopping::default()
        };
        let s = Driver::new(es, stop)
            .run(|x| problem.eval(x), |_| ControlFlow::Continue(()))
            .unwrap();
        evals.push(if s.best_f <= 1e-8 {
            s.evaluations as f64
        } else {
            f64::INFINITY
        });
    }
    evals.sort_by(f64::total_cmp);
    let k = evals.len();
    let m = if k % 2 == 1 {
        evals[k / 2]
    } else {
        0.5 * (evals[k / 2 - 1] + evals[k / 2])
    };
    m.is_finite().then_some(m)
}

fn check(function: TestFunction, dim: usize) {
    let reference = reference();
    let budget = reference["setting"]["budget"][dim.to_string()]
        .as_u64()
        .unwrap();
    let row = reference["convergence"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["function"] == function.name() && r["dim"] == dim)
        .unwrap_or_else(|| panic!("no PyPop7 row for {function} n={dim}"));
    let theirs = row["median_evaluations"].as_f64();
    let seeds = row["runs"].as_array().unwrap().len() as u64;
    assert!(seeds >= 5);
    let ours = ours(function, dim, budget, seeds);
    match (ours, theirs) {
        (Some(a), Some(b)) => {
            let ratio = a / b;
            assert!(
                (0.85..=1.15).contains(&ratio),
                "{function} n={dim}: ours {a} vs PyPop7 {b} (ratio {ratio:.3})"
            );
        }
        (None, None) => {}
        _ => panic!(
            "{function} n={dim}: ours {ours:?} vs PyPop7 {theirs:?} (None: a seed did not reach 1e-8 in {budget})"
        ),
    }
}

#[test]
fn sphere_10() {
    check(TestFunction::Sphere, 10);
}

#[test]
fn sphere_100() {
    check(TestFunction::Sphere, 100);
}

#[test]
fn cigar_100() {
    check(TestFunction::Cigar, 100);
}

#[test]
fn rosenbrock_10() {
    check(TestFunction::Rosenbrock, 10);
}

#[test]
fn ellipsoid_10_is_not_solved_by_either() {
    check(TestFunction::Ellipsoid, 10);
}

#[test]
fn sphere_1000() {
    check(TestFunction::Sphere, 1000);
}

#[test]
fn rosenbrock_100() {
    check(TestFunction::Rosenbrock, 100);
}

#[test]
fn cigar_10_and_discus_10_are_not_solved_by_either() {
    check(TestFunction::Cigar, 10);
    check(TestFunction::Discus, 10);
}

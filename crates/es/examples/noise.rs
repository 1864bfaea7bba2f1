//! RPSA against fixed-λ R1-ES on the noisy sphere at an equal evaluation
//! budget: the true (noise-free) f of the final mean and the λ reached.
//!
//! ```text
//! cargo run --release -p rpsa-es --example noise -- [DIM] [BUDGET] [SEEDS]
//!     [R_STAR] [C_LAMBDA] [LAMBDA_MAX_FACTOR]      # the table, one config
//! cargo run --release -p rpsa-es --example noise -- sweep [DIM] [BUDGET] [SEEDS]
//! ```
//! Defaults: n = 10, budget 5e4, 10 seeds, RPSA defaults. A run stops at the
//! budget or at σ < 1e-12 (where fixed-λ R1-ES ends under noise long before
//! the budget: "evals" shows it). Markdown on stdout.

use std::ops::ControlFlow;

use rpsa_es::functions::{Noise, NoisyProblem, Problem, TestFunction};
use rpsa_es::registry::{self, EsConfig};
use rpsa_es::{Driver, InitialMean, LambdaControl, RpsaConfig, Stopping, Strategy};

const NOISES: [Noise; 7] = [
    Noise::None,
    Noise::Additive(0.01),
    Noise::Additive(0.1),
    Noise::Additive(1.0),
    Noise::Multiplicative(0.1),
    Noise::Multiplicative(0.3),
    Noise::Multiplicative(0.5),
];

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Medians over seeds of one (noise, strategy) cell.
struct Cell {
    true_f: f64,
    final_lambda: f64,
    mean_lambda: f64,
    evals: f64,
}

fn run(dim: usize, budget: u64, seeds: u64, noise: Noise, rpsa: Option<&RpsaConfig>) -> Cell {
    let (mut f, mut fl, mut ml, mut ev) = (vec![], vec![], vec![], vec![]);
    for seed in 0..seeds {
        let m0 = InitialMean::Uniform {
            lo: -10.0,
            hi: 10.0,
        }
        .sample(dim, seed);
        let es = registry::build(&EsConfig {
            kind: "r1es".into(),
            options: serde_json::Value::Null,
            lambda: rpsa
                .cloned()
                .map_or(LambdaControl::Fixed, LambdaControl::Rpsa),
            seed,
            m0,
            sigma0: 20.0 / 3.0,
            maximize: false,
        })
        .expect("valid config");
        let mut problem = NoisyProblem::new(Problem::new(TestFunction::Sphere, dim), noise, seed);
        let stopping = Stopping {
            max_evaluations: Some(budget),
            ..Stopping::default()
        };
        let mut driver = Driver::new(es, stopping);
        let (mut lsum, mut gens) = (0.0, 0.0);
        driver
            .run(
                |x| problem.eval(x),
                |m| {
                    lsum += m.get("es/lambda").unwrap_or(0.0);
                    gens += 1.0;
                    ControlFlow::Continue(())
                },
            )
            .expect("run");
        f.push(problem.true_value(driver.strategy.mean()));
        ev.push(driver.evaluations() as f64);
        fl.push(driver.strategy.lambda() as f64);
        ml.push(lsum / f64::max(gens, 1.0));
    }
    Cell {
        true_f: median(f),
        final_lambda: median(fl),
        mean_lambda: median(ml),
        evals: median(ev),
    }
}

fn rpsa_config(r_star: f64, c_lambda: f64, lambda_max_factor: usize, lambda0: usize) -> RpsaConfig {
    RpsaConfig {
        r_star,
        c_lambda,
        lambda_max: Some(lambda_max_factor * lambda0),
        ..RpsaConfig::default()
    }
}

fn table(dim: usize, budget: u64, seeds: u64, rpsa: &RpsaConfig) {
    println!(
        "sphere n = {dim}, budget {budget}, {seeds} seeds, RPSA r* = {}, c_λ = {}, d_λ = {}, λ_max = {:?}",
        rpsa.r_star, rpsa.c_lambda, rpsa.d_lambda, rpsa.lambda_max
    );
    println!();
    println!(
        "| noise | strength | RPSA final λ | RPSA mean λ | RPSA true f | R1-ES true f | RPSA | evals RPSA / R1-ES |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for noise in NOISES {
        let fixed = run(dim, budget, seeds, noise, None);
        let ours = run(dim, budget, seeds, noise, Some(rpsa));
        let (kind, strength) = match noise {
            Noise::None => ("none", 0.0),
            Noise::Additive(s) => ("additive", s),
            Noise::Multiplicative(s) => ("multiplicative", s),
        };
        let verdict = if noise == Noise::None {
            "—"
        } else if ours.true_f < fixed.true_f {
            "win"
        } else if ours.true_f == fixed.true_f {
            "tie"
        } else {
            "lose"
        };
        println!(
            "| {kind} | {strength} | {} | {:.1} | {:.3e} | {:.3e} | {verdict} | {} / {} |",
            ours.final_lambda, ours.mean_lambda, ours.true_f, fixed.true_f, ours.evals, fixed.evals
        );
    }
}

fn sweep(dim: usize, budget: u64, seeds: u64) {
    let lambda0 = rpsa_es::r1es::default_lambda(dim);
    let noisy: Vec<Noise> = NOISES
        .iter()
        .copied()
        .filter(|n| *n != Noise::None)
        .collect();
    let fixed: Vec<f64> = noisy
        .iter()
        .map(|&n| run(dim, budget, seeds, n, None).true_f)
        .collect();
    println!(
        "sphere n = {dim}, budget {budget}, {seeds} seeds. wins: noisy cases (of {}) where RPSA's median true f beats R1-ES's; \
         log10 ratio: mean over them of log10(RPSA f / R1-ES f) (negative is better); \
         mean λ at each strength (additive 0.01/0.1/1, multiplicative 0.1/0.3/0.5); noiseless: mean λ and evaluations to the σ stop.",
        noisy.len()
    );
    println!();
    println!(
        "| r* | c_λ | λ_max/λ0 | wins | mean log10 ratio | worst log10 ratio | mean λ by strength | noiseless mean λ |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for r_star in [0.05, 0.1, 0.15, 0.2, 0.25] {
        for c_lambda in [0.1, 0.3, 1.0] {
            for factor in [10, 50] {
                let cfg = rpsa_config(r_star, c_lambda, factor, lambda0);
                let mut wins = 0;
                let mut logs = Vec::new();
                let mut lambdas = Vec::new();
                for (k, &n) in noisy.iter().enumerate() {
                    let c = run(dim, budget, seeds, n, Some(&cfg));
                    if c.true_f < fixed[k] {
                        wins += 1;
                    }
                    logs.push((c.true_f.max(1e-300) / fixed[k].max(1e-300)).log10());
                    lambdas.push(format!("{:.0}", c.mean_lambda));
                }
                let clean = run(dim, budget, seeds, Noise::None, Some(&cfg));
                let mean_log = logs.iter().sum::<f64>() / logs.len() as f64;
                let worst = logs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                println!(
                    "| {r_star} | {c_lambda} | {factor} | {wins} | {mean_log:+.2} | {worst:+.2} | {} | {:.1} |",
                    lambdas.join(" / "),
                    clean.mean_lambda
                );
            }
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let do_sweep = args.first().is_some_and(|a| a == "sweep");
    if do_sweep {
        args.remove(0);
    }
    let num = |i: usize, d: f64| -> Result<f64, std::num::ParseFloatError> {
        args.get(i).map_or(Ok(d), |s| s.parse())
    };
    let dim = num(0, 10.0)? as usize;
    let budget = num(1, 50_000.0)? as u64;
    let seeds = num(2, 10.0)? as u64;
    if do_sweep {
        sweep(dim, budget, seeds);
        return Ok(());
    }
    let d = RpsaConfig::default();
    let lambda0 = rpsa_es::r1es::default_lambda(dim);
    let factor = match args.get(5) {
        Some(s) => s.parse()?,
        None => d.validate(lambda0)?.max / lambda0,
    };
    let cfg = RpsaConfig {
        r_star: num(3, d.r_star)?,
        c_lambda: num(4, d.c_lambda)?,
        lambda_max: Some(factor * lambda0),
        ..d
    };
    table(dim, budget, seeds, &cfg);
    Ok(())
}

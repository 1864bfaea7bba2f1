//! Evaluations to reach f <= target on the noiseless test functions, in
//! PyPop7's setting (m0 uniform in [−10, 10]^n, σ0 = 20/3), one line per
//! (function, dimension) with the median over seeds.
//!
//! `cargo run --release -p rpsa-es --example convergence -- [FN,..] [DIM,..] [SEEDS] [weights]`
//! e.g. `... -- sphere,cigar 10,100 5 li_zhang`. Prints JSON lines.

use rpsa_es::functions::{Problem, TestFunction};
use rpsa_es::{Driver, InitialMean, R1es, R1esConfig, Stopping, WeightScheme};

fn budget(dim: usize) -> u64 {
    match dim {
        d if d <= 10 => 100_000,
        d if d <= 100 => 400_000,
        _ => 500_000,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let fns: Vec<TestFunction> = match args.first() {
        Some(s) => s.split(',').map(str::parse).collect::<Result<_, _>>()?,
        None => TestFunction::ALL.to_vec(),
    };
    let dims: Vec<usize> = match args.get(1) {
        Some(s) => s.split(',').map(str::parse).collect::<Result<_, _>>()?,
        None => vec![10, 100, 1000],
    };
    let seeds: u64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(5);
    let weights = match args.get(3).map(String::as_str) {
        Some("pypop7") => WeightScheme::Pypop7,
        _ => WeightScheme::LiZhang,
    };
    for &f in &fns {
        for &dim in &dims {
            let problem = Problem::new(f, dim);
            let mut evals = Vec::new();
            let mut bests = Vec::new();
            let start = std::time::Instant::now();
            for seed in 0..seeds {
                let m0 = InitialMean::Uniform {
                    lo: -10.0,
                    hi: 10.0,
                }
                .sample(dim, seed);
                let cfg = R1esConfig {
                    seed,
                    weights,
                    ..R1esConfig::default()
                };
                let es = R1es::new(cfg, m0, 20.0 / 3.0)?;
                let stopping = Stopping {
                    target: Some(1e-8),
                    max_evaluations: Some(budget(dim)),
                    ..Stopping::default()
                };
                let s = Driver::new(es, stopping)
                    .run(|x| problem.eval(x), |_| std::ops::ControlFlow::Continue(()))?;
                evals.push(if s.best_f <= 1e-8 {
                    s.evaluations as f64
                } else {
                    f64::INFINITY
                });
                bests.push(s.best_f);
            }
            let median = |v: &mut Vec<f64>| {
                v.sort_by(f64::total_cmp);
                let n = v.len();
                if n % 2 == 1 {
                    v[n / 2]
                } else {
                    0.5 * (v[n / 2 - 1] + v[n / 2])
                }
            };
            let mut e = evals.clone();
            let mut b = bests.clone();
            let opt = |v: f64| {
                if v.is_finite() {
                    serde_json::json!(v)
                } else {
                    serde_json::Value::Null
                }
            };
            let evals_json: Vec<serde_json::Value> = evals.iter().map(|&v| opt(v)).collect();
            let median_evals = opt(median(&mut e));
            let median_best = median(&mut b);
            let line = serde_json::json!({
                "function": f.name(), "dim": dim, "seeds": seeds,
                "evaluations": evals_json, "median_evaluations": median_evals,
                "best_f": bests, "median_best_f": median_best,
                "budget": budget(dim), "seconds": start.elapsed().as_secs_f64(),
            });
            println!("{line}");
        }
    }
    Ok(())
}

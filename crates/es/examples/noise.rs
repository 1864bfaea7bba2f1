//! RPSA against fixed-λ R1-ES on the noisy sphere at an equal evaluation
//! budget: the true (noise-free) f of the final mean and the λ reached.
//!
//! `cargo run --release -p rpsa-es --example noise -- [DIM] [BUDGET] [SEEDS] [sign]`
//! (sign: `noise_grows` (default) or `literal`). Prints one JSON line per
//! (noise model, strength).

use std::ops::ControlFlow;

use rpsa_es::functions::{Noise, NoisyProblem, Problem, TestFunction};
use rpsa_es::{
    Driver, InitialMean, R1es, R1esConfig, RpsaConfig, SignConvention, Stopping, Strategy,
};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dim: usize = args.first().map(|s| s.parse()).transpose()?.unwrap_or(10);
    let budget: u64 = args
        .get(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(100_000);
    let seeds: u64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(5);
    let sign = match args.get(3).map(String::as_str) {
        Some("literal") => SignConvention::Literal,
        _ => SignConvention::NoiseGrows,
    };
    let defaults = RpsaConfig::default();
    let r_star: f64 = args
        .get(4)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(defaults.r_star);
    let c_lambda: f64 = args
        .get(5)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(defaults.c_lambda);
    let noises = [
        Noise::None,
        Noise::Additive(0.01),
        Noise::Additive(0.1),
        Noise::Additive(1.0),
        Noise::Multiplicative(0.1),
        Noise::Multiplicative(0.3),
        Noise::Multiplicative(0.5),
    ];
    for noise in noises {
        let mut row = serde_json::Map::new();
        row.insert("noise".into(), noise.to_string().into());
        for rpsa in [false, true] {
            let (mut true_f, mut final_lambda, mut max_lambda, mut evals) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for seed in 0..seeds {
                let m0 = InitialMean::Uniform {
                    lo: -10.0,
                    hi: 10.0,
                }
                .sample(dim, seed);
                let cfg = R1esConfig {
                    seed,
                    rpsa: rpsa.then(|| RpsaConfig {
                        sign,
                        r_star,
                        c_lambda,
                        ..RpsaConfig::default()
                    }),
                    ..R1esConfig::default()
                };
                let es = R1es::new(cfg, m0, 20.0 / 3.0)?;
                let mut problem =
                    NoisyProblem::new(Problem::new(TestFunction::Sphere, dim), noise, seed);
                let stopping = Stopping {
                    max_evaluations: Some(budget),
                    ..Stopping::default()
                };
                let mut driver = Driver::new(es, stopping);
                let mut lmax = 0.0f64;
                driver.run(
                    |x| problem.eval(x),
                    |m| {
                        lmax = lmax.max(m.get("es/lambda").unwrap_or(0.0));
                        ControlFlow::Continue(())
                    },
                )?;
                true_f.push(problem.true_value(driver.strategy.mean()));
                evals.push(driver.evaluations() as f64);
                final_lambda.push(driver.strategy.lambda() as f64);
                max_lambda.push(lmax);
            }
            let key = if rpsa { "rpsa" } else { "r1es" };
            row.insert(
                key.into(),
                serde_json::json!({
                    "median_true_f": median(true_f.clone()),
                    "true_f": true_f,
                    "median_final_lambda": median(final_lambda),
                    "median_max_lambda": median(max_lambda),
                    "median_evaluations": median(evals),
                }),
            );
        }
        println!("{}", serde_json::Value::Object(row));
    }
    Ok(())
}

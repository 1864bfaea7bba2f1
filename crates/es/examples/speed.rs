//! Time per generation (ask, sphere evaluations, tell), λ = 10, of each ES
//! kind by sampling threads: the best of `REPEATS` runs of a block of
//! generations (about 2·10⁷ coordinates sampled each).
//!
//! `cargo run --release -p rpsa-es --example speed -- [DIMS] [THREADS] [REPEATS] [KINDS] [WARMUP]`
//! (defaults `10000,100000,1000000`, `1,2`, `5`, `r1es`, `0`; KINDS any of the
//! registry's, comma-separated; WARMUP generations run untimed first, e.g.
//! LM-MA-ES's path count, after which all its paths are in use). With `--json` last, one JSON line per
//! (kind, dim, threads). `scripts/bench/es_vs_pypop7.py` runs it beside
//! PyPop7's classes; `cargo bench --bench r1es` is the criterion measurement
//! of R1-ES alone.
//!
//! The setup is PyPop7's in that script: m0 uniform in [−10, 10]ⁿ, σ0 = 20/3,
//! sphere, every other option the kind's default.

use std::time::Instant;

use rpsa_es::functions::sphere;
use rpsa_es::registry::{self, EsConfig};
use rpsa_es::{InitialMean, LambdaControl};

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let json = args.last().is_some_and(|a| a == "--json");
    if json {
        args.pop();
    }
    let list = |i: usize, d: &str| -> Vec<String> {
        args.get(i)
            .map_or(d, String::as_str)
            .split(',')
            .map(str::to_string)
            .collect()
    };
    let num = |s: &String| -> usize { s.parse().expect("a number") };
    let dims: Vec<usize> = list(0, "10000,100000,1000000").iter().map(num).collect();
    let threads: Vec<usize> = list(1, "1,2").iter().map(num).collect();
    let repeats = num(&list(2, "5")[0]);
    let kinds = list(3, "r1es");
    let warmup = num(&list(4, "0")[0]);
    for kind in &kinds {
        for &dim in &dims {
            for &th in &threads {
                let m0 = InitialMean::Uniform {
                    lo: -10.0,
                    hi: 10.0,
                }
                .sample(dim, 0);
                let mut es = registry::build(&EsConfig {
                    kind: kind.clone(),
                    options: serde_json::json!({ "lambda": 10 }),
                    lambda: LambdaControl::Fixed,
                    seed: 0,
                    m0,
                    sigma0: 20.0 / 3.0,
                    maximize: false,
                })
                .unwrap_or_else(|e| panic!("{kind}: {e}"));
                es.set_threads(Some(th));
                let gens = (20_000_000 / dim).clamp(3, 2000);
                let mut f = vec![0.0; 10];
                let mut generation = || {
                    let pop = es.ask();
                    for (f, x) in f.iter_mut().zip(pop.iter()) {
                        *f = sphere(x);
                    }
                    es.tell(&f).expect("finite");
                };
                for _ in 0..warmup {
                    generation();
                }
                let mut best = f64::INFINITY;
                for _ in 0..repeats {
                    let t0 = Instant::now();
                    for _ in 0..gens {
                        generation();
                    }
                    best = best.min(t0.elapsed().as_secs_f64() / gens as f64);
                }
                if json {
                    println!(
                        "{}",
                        serde_json::json!({"kind": kind, "dim": dim, "threads": th,
                            "lambda": 10, "generations": gens, "repeats": repeats, "warmup": warmup,
                            "seconds_per_generation": best})
                    );
                } else {
                    println!(
                        "{kind} n={dim} threads={th} {:.4} ms/generation",
                        best * 1e3
                    );
                }
            }
        }
    }
}

//! Time per R1-ES generation (ask, sphere evaluations, tell), λ = 10, by
//! sampling threads: the best of `REPEATS` runs of `GENS` generations.
//! `cargo run --release -p rpsa-es --example speed -- [DIMS] [THREADS] [REPEATS]`
//! (defaults `10000,100000,1000000`, `1,2`, `5`). `cargo bench --bench r1es`
//! is the reference measurement; this one is quicker and shows the threads.

use std::time::Instant;

use rpsa_es::functions::sphere;
use rpsa_es::{InitialMean, R1es, R1esConfig, Strategy};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let list = |i: usize, d: &str| -> Vec<usize> {
        args.get(i)
            .map_or(d, String::as_str)
            .split(',')
            .map(|s| s.parse().expect("a number"))
            .collect()
    };
    let dims = list(0, "10000,100000,1000000");
    let threads = list(1, "1,2");
    let repeats = list(2, "5")[0];
    for &dim in &dims {
        for &th in &threads {
            let m0 = InitialMean::Uniform {
                lo: -10.0,
                hi: 10.0,
            }
            .sample(dim, 0);
            let cfg = R1esConfig {
                seed: 0,
                lambda: Some(10),
                ..R1esConfig::default()
            };
            let mut es = R1es::new(cfg, m0, 20.0 / 3.0).expect("valid config");
            es.set_threads(Some(th));
            let gens = (20_000_000 / dim).clamp(3, 2000);
            let mut f = vec![0.0; 10];
            let mut best = f64::INFINITY;
            for _ in 0..repeats {
                let t0 = Instant::now();
                for _ in 0..gens {
                    let pop = es.ask();
                    for (f, x) in f.iter_mut().zip(pop.iter()) {
                        *f = sphere(x);
                    }
                    es.tell(&f).expect("finite");
                }
                best = best.min(t0.elapsed().as_secs_f64() / gens as f64);
            }
            println!("n={dim} threads={th} {:.4} ms/generation", best * 1e3);
        }
    }
}

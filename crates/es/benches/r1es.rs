//! Time per R1-ES generation (ask, sphere evaluations, tell) at n = 1e4, 1e5,
//! 1e6 with λ = 10, the setting `scripts/reference/pypop7/run_r1es.py` times
//! PyPop7 in. `cargo bench -p rpsa-es --bench r1es`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rpsa_es::functions::sphere;
use rpsa_es::{InitialMean, R1es, R1esConfig, Strategy};

fn generation(c: &mut Criterion) {
    let mut group = c.benchmark_group("r1es_generation_lambda10");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    for dim in [10_000usize, 100_000, 1_000_000] {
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
        let mut fitness = vec![0.0; 10];
        group.bench_with_input(BenchmarkId::from_parameter(dim), &dim, |b, _| {
            b.iter(|| {
                let pop = es.ask();
                for (f, x) in fitness.iter_mut().zip(pop.iter()) {
                    *f = sphere(x);
                }
                black_box(es.tell(&fitness).expect("finite fitness"));
            })
        });
    }
    group.finish();
}

criterion_group!(benches, generation);
criterion_main!(benches);

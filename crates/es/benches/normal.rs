//! Standard-normal throughput: the population sampler's stream
//! ([`rpsa_es::sampler`]) per instruction set, against ChaCha8 + the
//! `rand_distr` ziggurat it replaced. `cargo bench -p rpsa-es --bench normal`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::Rng as _;
use rand_distr::StandardNormal;
use rpsa_es::sampler::{Isa, NormalStream, fill_with};

const N: usize = 1 << 20;

fn normals(c: &mut Criterion) {
    let mut group = c.benchmark_group("normals_1M");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(2))
        .throughput(Throughput::Elements(N as u64));
    let mut out = vec![0.0; N];
    group.bench_function("chacha8_ziggurat", |b| {
        let mut rng = rpsa_core::rng::derive_rng(0, &[1]);
        b.iter(|| {
            for o in out.iter_mut() {
                *o = rng.sample(StandardNormal);
            }
            black_box(&out);
        })
    });
    for isa in Isa::available() {
        let mut st = NormalStream::new(0, &[1]);
        group.bench_function(format!("xoshiro_box_muller_{isa:?}"), |b| {
            b.iter(|| {
                fill_with(isa, &mut st, &mut out);
                black_box(&out);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, normals);
criterion_main!(benches);

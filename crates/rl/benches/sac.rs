//! Criterion benchmarks: the batch-1 deterministic action of a flat vector
//! (17-256-256-6, Humanoid-sized input, Walker/HalfCheetah-sized output), one
//! SAC gradient step at batch 256 with 256-256 networks on Hopper's shapes
//! (obs 11, act 3), and the single-core `gemm` rate at 256×256×256 (and
//! burn-flex's, with the cargo feature `burn`).
//!
//! `cargo bench -p rpsa-agents --bench sac [--features burn]` (or
//! `--profile dev` to reuse the dev build; `rpsa-agents` itself is built at
//! opt-level 3 there).

use std::hint::black_box;

#[cfg(feature = "burn")]
use burn::prelude::*;
#[cfg(feature = "burn")]
use burn::tensor::TensorData;
use criterion::{Criterion, criterion_group, criterion_main};
use rand::Rng as _;
use rpsa_agents::{ActorLayout, FlatPolicy, ReplayBuffer, Sac, SacConfig, SacEngine, Scratch};
use rpsa_core::derive_rng;

fn flat_policy(c: &mut Criterion) {
    let layout = ActorLayout::new(17, vec![256, 256], vec![-1.0; 6], vec![1.0; 6]).unwrap();
    let sac = Sac::new(SacConfig::sb3(), 17, &[-1.0; 6], &[1.0; 6], 0).unwrap();
    let pol = FlatPolicy::new(layout.clone(), &sac.actor_flat()).unwrap();
    let mut rng = derive_rng(0, &[1]);
    let obs: Vec<f64> = (0..17).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut out = [0.0; 6];
    let mut scratch = Scratch::new(&layout);
    c.bench_function("flat_policy_act_17-256-256-6", |b| {
        b.iter(|| {
            pol.act_with(black_box(&obs), &mut out, &mut scratch)
                .unwrap();
            black_box(out[0])
        })
    });
    c.bench_function("flat_policy_act_thread_local_17-256-256-6", |b| {
        b.iter(|| {
            pol.act(black_box(&obs), &mut out).unwrap();
            black_box(out[0])
        })
    });
}

fn update(c: &mut Criterion) {
    let (o, a) = (11, 3);
    let mut rng = derive_rng(0, &[2]);
    let mut buf = ReplayBuffer::new(20_000, o, a).unwrap();
    for _ in 0..20_000 {
        let s: Vec<f64> = (0..o).map(|_| rng.random_range(-1.0..1.0)).collect();
        let s2: Vec<f64> = (0..o).map(|_| rng.random_range(-1.0..1.0)).collect();
        let act: Vec<f64> = (0..a).map(|_| rng.random_range(-1.0..1.0)).collect();
        buf.push(
            &s,
            &act,
            rng.random_range(-1.0..1.0),
            &s2,
            rng.random_bool(0.01),
        )
        .unwrap();
    }
    // Each engine on one thread; the fused one also with the twin critics on
    // two (a 2-thread rayon pool, as the trainer's `grad_threads = 2`).
    for (name, cfg) in [
        ("sac_update_b256_256-256_hopper", SacConfig::sb3()),
        ("sac_update_b128_256-256_hopper_paper", SacConfig::paper()),
    ] {
        for (engine, threads) in [
            (SacEngine::Burn, 1),
            (SacEngine::Fused, 1),
            (SacEngine::Fused, 2),
        ] {
            if !engine.is_built() {
                continue;
            }
            let cfg = SacConfig {
                engine,
                ..cfg.clone()
            };
            let mut sac = Sac::new(cfg, o, &[-1.0; 3], &[1.0; 3], 0).unwrap();
            let mut urng = derive_rng(0, &[3]);
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let id = format!("{name}/{engine:?}/{threads}t").to_lowercase();
            c.bench_function(&id, |b| {
                pool.install(|| b.iter(|| black_box(sac.update(&buf, &mut urng).unwrap())))
            });
        }
    }
    let mut sac = Sac::new(SacConfig::sb3(), o, &[-1.0; 3], &[1.0; 3], 0).unwrap();
    let obs = vec![0.1; o];
    c.bench_function("sac_act_stochastic_11-256-256-3", |b| {
        b.iter(|| black_box(sac.act(black_box(&obs), &mut rng).unwrap()))
    });
}

fn gemm(c: &mut Criterion) {
    let n = 256;
    let mk = |seed: u64| -> Vec<f32> {
        let mut r = derive_rng(seed, &[]);
        (0..n * n).map(|_| r.random_range(-1.0..1.0)).collect()
    };
    let (xv, wv) = (mk(1), mk(2));
    // 2·256³ = 33.6 MFLOP per call.
    #[cfg(feature = "burn")]
    {
        let dev = Device::flex();
        let t = |v: &[f32]| Tensor::<2>::from_data(TensorData::new(v.to_vec(), vec![n, n]), &dev);
        let (x, w) = (t(&xv), t(&wv));
        c.bench_function("burn_flex_matmul_256x256x256", |b| {
            b.iter(|| black_box(x.clone().matmul(w.clone()).into_data()))
        });
    }
    // The same product on the `gemm` crate directly, as the fused engine calls it.
    let mut y = vec![0.0f32; n * n];
    c.bench_function("gemm_sgemm_256x256x256", |b| {
        b.iter(|| {
            rpsa_agents::bench::matmul(n, n, n, &mut y, &xv, &wv);
            black_box(y[0])
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(4));
    targets = flat_policy, update, gemm
}
criterion_main!(benches);

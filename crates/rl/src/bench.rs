//! Measurement helpers behind `rpsa bench sac`: the FLOP count of one SAC
//! update, the time of updates on a synthetic buffer for each engine and
//! thread count, and the single-core `gemm` rate at the hidden layers' shape.

use std::hint::black_box;
use std::time::Instant;

use rand::Rng as _;
use rpsa_core::derive_rng;

use crate::{ReplayBuffer, RlError, Sac, SacConfig, SacEngine};

pub use crate::nn::matmul;

/// Floating-point operations (a multiply-add counts 2) of the matrix products
/// of one update, as both engines compute it: the actor forward on `s` and
/// `s'`; both critics forward on `(s', ã')` (targets), on `(s, a)` and on
/// `(s, ã)`; the critics' backward to their weights and inputs on `(s, a)`;
/// their backward to the action only on `(s, ã)`; the actor's backward.
/// Element-wise work is left out (under 1 % at 256-256).
pub fn update_flops(obs_dim: usize, act_dim: usize, hidden: &[usize], batch: usize) -> f64 {
    let (o, a) = (obs_dim, act_dim);
    let hk = *hidden.last().unwrap_or(&0);
    let mut actor_sizes = vec![o];
    actor_sizes.extend(hidden);
    let trunk: usize = actor_sizes.windows(2).map(|w| w[0] * w[1]).sum();
    let actor_fwd = trunk + 2 * hk * a;
    // Input gradients of the trunk layers after the first, and of the heads.
    let actor_dx = trunk - o * hidden[0] + 2 * hk * a;
    let mut critic_sizes = vec![o + a];
    critic_sizes.extend(hidden);
    critic_sizes.push(1);
    let critic_fwd: usize = critic_sizes.windows(2).map(|w| w[0] * w[1]).sum();
    let first = (o + a) * hidden[0];
    let critic_dx = critic_fwd - first;
    let critic_da = critic_dx + a * hidden[0];
    let macs = 3 * actor_fwd + actor_dx + 2 * (4 * critic_fwd + critic_dx + critic_da);
    2.0 * (macs * batch) as f64
}

/// One engine and thread count of [`time_updates`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct UpdateTiming {
    pub engine: SacEngine,
    pub threads: usize,
    pub updates: usize,
    pub ms_per_update: f64,
    pub gflops: f64,
}

/// A buffer of `n` uniform random transitions (seeded).
pub fn synthetic_buffer(
    n: usize,
    obs_dim: usize,
    act_dim: usize,
    seed: u64,
) -> Result<ReplayBuffer, RlError> {
    let mut rng = derive_rng(seed, &[0xBE]);
    let mut buf = ReplayBuffer::new(n, obs_dim, act_dim)?;
    let mut draw = |k: usize| -> Vec<f64> { (0..k).map(|_| rng.random_range(-1.0..1.0)).collect() };
    for _ in 0..n {
        let (s, act, s2, r) = (draw(obs_dim), draw(act_dim), draw(obs_dim), draw(1)[0]);
        buf.push(&s, &act, r, &s2, r > 0.98)?;
    }
    Ok(buf)
}

/// Times `updates` gradient steps (after `warmup` untimed ones, which also
/// bring Adam's moments to a steady state) for each `(engine, threads)`,
/// in `rounds` rounds that alternate the cases so that a noisy machine
/// affects them alike. Returns the mean over rounds per case.
#[allow(clippy::too_many_arguments)]
pub fn time_updates(
    config: &SacConfig,
    obs_dim: usize,
    act_dim: usize,
    cases: &[(SacEngine, usize)],
    warmup: usize,
    updates: usize,
    rounds: usize,
    seed: u64,
) -> Result<Vec<UpdateTiming>, RlError> {
    let buf = synthetic_buffer(20_000.max(config.batch_size), obs_dim, act_dim, seed)?;
    let (low, high) = (vec![-1.0; act_dim], vec![1.0; act_dim]);
    let flops = update_flops(obs_dim, act_dim, &config.hidden, config.batch_size);
    let mut learners = Vec::new();
    for &(engine, threads) in cases {
        let cfg = SacConfig {
            engine,
            ..config.clone()
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| RlError::Env(format!("cannot start {threads} threads: {e}")))?;
        let mut sac = Sac::new(cfg, obs_dim, &low, &high, seed)?;
        let mut rng = derive_rng(seed, &[0xBF]);
        pool.install(|| (0..warmup).try_for_each(|_| sac.update(&buf, &mut rng).map(|_| ())))?;
        learners.push((pool, sac, rng, 0.0f64));
    }
    for _ in 0..rounds {
        for (pool, sac, rng, total) in &mut learners {
            let t = Instant::now();
            pool.install(|| {
                (0..updates).try_for_each(|_| sac.update(&buf, rng).map(|m| drop(black_box(m))))
            })?;
            *total += t.elapsed().as_secs_f64();
        }
    }
    Ok(cases
        .iter()
        .zip(&learners)
        .map(|(&(engine, threads), (_, _, _, total))| {
            let per = total / (rounds * updates) as f64;
            UpdateTiming {
                engine,
                threads,
                updates: rounds * updates,
                ms_per_update: per * 1e3,
                gflops: flops / per / 1e9,
            }
        })
        .collect())
}

/// Single-thread `gemm` rate (GFLOP/s) of `[m, k] · [k, n]`, row-major
/// operands, over `reps` products (the best of three passes).
pub fn gemm_gflops(m: usize, k: usize, n: usize, reps: usize) -> f64 {
    let mut rng = derive_rng(0, &[0xC0]);
    let lhs: Vec<f32> = (0..m * k).map(|_| rng.random_range(-1.0..1.0)).collect();
    let rhs: Vec<f32> = (0..k * n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut dst = vec![0.0f32; m * n];
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        for _ in 0..reps {
            matmul(m, n, k, &mut dst, &lhs, &rhs);
            black_box(dst[0]);
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    2.0 * (m * n * k * reps) as f64 / best / 1e9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flops_of_the_hopper_update() {
        // 4·69,888·… by hand: actor 276,736 and critics 819,712 MACs per row.
        let f = update_flops(11, 3, &[256, 256], 256);
        assert_eq!(f, 2.0 * 256.0 * (276_736.0 + 819_712.0));
    }

    #[test]
    fn timing_runs_every_built_engine() {
        let cfg = SacConfig {
            hidden: vec![16, 16],
            batch_size: 8,
            ..SacConfig::sb3()
        };
        let mut cases = vec![(SacEngine::Fused, 1), (SacEngine::Fused, 2)];
        cases.extend(
            SacEngine::built()
                .into_iter()
                .filter(|&e| e != SacEngine::Fused)
                .map(|e| (e, 1)),
        );
        let t = time_updates(&cfg, 3, 1, &cases, 2, 3, 2, 0).unwrap();
        assert_eq!(t.len(), cases.len());
        assert!(
            t.iter()
                .all(|x| x.updates == 6 && x.ms_per_update > 0.0 && x.gflops > 0.0)
        );
        assert!(gemm_gflops(8, 8, 8, 10) > 0.0);
        if !SacEngine::Burn.is_built() {
            let e = time_updates(&cfg, 3, 1, &[(SacEngine::Burn, 1)], 1, 1, 1, 0)
                .unwrap_err()
                .to_string();
            assert!(e.contains("--features burn"), "{e}");
        }
    }
}

//! Speed of the environments against raw MuJoCo (`rpsa bench env`).
//!
//! For a MuJoCo task: env steps/s of `make(id)` with pre-drawn uniform random
//! actions, resetting on terminated/truncated, against a bare loop of
//! `ctrl = action; frame_skip × mj_step` on the same model with the same
//! actions and resets (`mj_resetData` + `mj_forward` where the env reset),
//! expressed in env steps/s (raw `mj_step` calls/s ÷ frame_skip). Their ratio
//! is what the wrapper costs. Then the same env loop on 1, 2, … threads (one
//! environment per thread, shared model) for the scaling.

use std::time::Instant;

use mujoco_rs::wrappers::MjData;
use rand::Rng as _;

use crate::mujoco::{shared_model, task_model};
use crate::rollout::parallel_map;
use crate::{Env, EnvError, Kwargs, make};

/// One benchmark's figures.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EnvBench {
    pub id: String,
    pub frame_skip: usize,
    /// Env steps per repeat.
    pub steps: usize,
    /// Median over repeats, single thread.
    pub env_steps_per_s: f64,
    /// Raw `mj_step` calls/s (median over repeats).
    pub mj_steps_per_s: f64,
    /// `mj_steps_per_s / frame_skip`.
    pub raw_env_steps_per_s: f64,
    /// `env_steps_per_s / raw_env_steps_per_s` (1.0: the wrapper costs nothing).
    pub ratio: f64,
    /// `(threads, total env steps/s)`.
    pub threads: Vec<(usize, f64)>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Steps `env` through `actions`, resetting (seed = step index) when an
/// episode ends; returns the step indices after which it reset.
fn env_loop(env: &mut dyn Env, actions: &[f64], act_dim: usize) -> Result<Vec<usize>, EnvError> {
    let mut resets = Vec::new();
    env.reset(0);
    for (t, a) in actions.chunks_exact(act_dim).enumerate() {
        let s = env.step(a)?;
        if s.terminated || s.truncated {
            env.reset(t as u64 + 1);
            resets.push(t);
        }
        std::hint::black_box(&s.obs);
    }
    Ok(resets)
}

/// Measures task `id` over `steps` env steps per repeat (`repeats` ≥ 1), and
/// the pool's throughput on each entry of `threads`.
pub fn bench_env(
    id: &str,
    steps: usize,
    repeats: usize,
    threads: &[usize],
) -> Result<EnvBench, EnvError> {
    let (xml, frame_skip) = task_model(id).ok_or_else(|| EnvError::UnknownEnv {
        id: id.to_string(),
        available: crate::mujoco::registrations()
            .iter()
            .map(|r| r.id)
            .collect::<Vec<_>>()
            .join(", "),
    })?;
    let mut env = make(id, &Kwargs::default(), None)?;
    let space = env.action_space().clone();
    let act_dim = space.dim();
    let mut rng = rpsa_core::derive_rng(0, &[99]);
    let actions: Vec<f64> = (0..steps)
        .flat_map(|_| {
            (0..act_dim)
                .map(|i| space.low[i] + (space.high[i] - space.low[i]) * rng.random::<f64>())
                .collect::<Vec<_>>()
        })
        .collect();
    let model = shared_model(xml)?;
    let mut data = MjData::new(model.clone());

    // Warm-up, and the reset points the raw loop mirrors.
    let resets = env_loop(env.as_mut(), &actions[..act_dim * steps.min(2000)], act_dim)?;
    drop(resets);
    let resets = env_loop(env.as_mut(), &actions, act_dim)?;

    let (mut env_rates, mut raw_rates) = (Vec::new(), Vec::new());
    for _ in 0..repeats.max(1) {
        let t0 = Instant::now();
        env_loop(env.as_mut(), &actions, act_dim)?;
        env_rates.push(steps as f64 / t0.elapsed().as_secs_f64());

        data.reset();
        data.forward();
        let mut next_reset = resets.iter().peekable();
        let t0 = Instant::now();
        for (t, a) in actions.chunks_exact(act_dim).enumerate() {
            data.ctrl_mut().copy_from_slice(a);
            for _ in 0..frame_skip {
                data.step();
            }
            if next_reset.peek() == Some(&&t) {
                next_reset.next();
                data.reset();
                data.forward();
            }
        }
        std::hint::black_box(data.qpos());
        raw_rates.push((steps * frame_skip) as f64 / t0.elapsed().as_secs_f64());
    }
    let env_steps_per_s = median(env_rates);
    let mj_steps_per_s = median(raw_rates);
    let raw_env_steps_per_s = mj_steps_per_s / frame_skip as f64;

    let mut scaling = Vec::new();
    for &n in threads {
        let jobs: Vec<usize> = (0..n).collect();
        let t0 = Instant::now();
        parallel_map(
            &jobs,
            n,
            || make(id, &Kwargs::default(), None),
            |env, _, _| env_loop(env.as_mut(), &actions, act_dim),
        )?;
        scaling.push((n, (n * steps) as f64 / t0.elapsed().as_secs_f64()));
    }
    Ok(EnvBench {
        id: id.to_string(),
        frame_skip,
        steps,
        env_steps_per_s,
        mj_steps_per_s,
        raw_env_steps_per_s,
        ratio: env_steps_per_s / raw_env_steps_per_s,
        threads: scaling,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_runs_and_reports() {
        let b = bench_env("Hopper-v5", 200, 1, &[1, 2]).unwrap();
        assert_eq!(b.frame_skip, 4);
        assert!(b.env_steps_per_s > 0.0 && b.mj_steps_per_s > 0.0);
        assert_eq!(b.threads.len(), 2);
        assert!(bench_env("Pendulum-v1", 10, 1, &[]).is_err());
    }
}

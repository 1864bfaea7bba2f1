//! Speed of the environments against raw MuJoCo (`rpsa bench env`).
//!
//! For a MuJoCo task: env steps/s of `make(id)` with pre-drawn uniform random
//! actions, restarting (`reset_to_state`, from a fixed list of noisy initial
//! states) on terminated/truncated, against a bare loop of `ctrl = action;
//! frame_skip × mj_step` on the same model with the same actions and the same
//! restarts (`mj_resetData`, qpos/qvel, `mj_forward`), so both simulate the
//! very same trajectory; expressed in env steps/s (raw `mj_step` calls/s ÷
//! frame_skip). Their ratio is what the wrapper costs (observation, reward,
//! info, checks, `mj_rnePostConstraint` for Ant and Humanoid). Then the same env loop on 1, 2, … threads (one
//! environment per thread, shared model) for the scaling.

use std::time::Instant;

use mujoco_rs::wrappers::MjData;
use rand::Rng as _;

use crate::mujoco::{shared_model, task_model};
use crate::rollout::parallel_map;
use crate::{Env, EnvError, EnvState, Kwargs, make};

/// One benchmark's figures.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EnvBench {
    pub id: String,
    pub frame_skip: usize,
    /// Env steps per repeat.
    pub steps: usize,
    /// Single thread, over all repeats (env and raw loops alternate in blocks of 500 steps).
    pub env_steps_per_s: f64,
    /// Raw `mj_step` calls/s, measured alongside.
    pub mj_steps_per_s: f64,
    /// `mj_steps_per_s / frame_skip`.
    pub raw_env_steps_per_s: f64,
    /// `env_steps_per_s / raw_env_steps_per_s` (1.0: the wrapper costs nothing).
    pub ratio: f64,
    /// `(threads, total env steps/s)`: each thread runs the same loop on its own env (fastest of up to 3 runs).
    pub threads: Vec<(usize, f64)>,
}

/// The fastest repeat: on a shared machine the least disturbed one.
fn best(v: Vec<f64>) -> f64 {
    v.into_iter().fold(0.0, f64::max)
}

/// Steps `env` through `actions`, restarting from the next of `starts` when an
/// episode ends; returns the step indices after which it restarted.
fn env_loop(
    env: &mut dyn Env,
    actions: &[f64],
    act_dim: usize,
    starts: &[EnvState],
) -> Result<Vec<usize>, EnvError> {
    let mut resets = Vec::new();
    env.reset_to_state(&starts[0])?;
    for (t, a) in actions.chunks_exact(act_dim).enumerate() {
        let s = env.step(a)?;
        if s.terminated || s.truncated {
            resets.push(t);
            env.reset_to_state(&starts[resets.len() % starts.len()])?;
        }
        std::hint::black_box(&s.obs);
    }
    Ok(resets)
}

/// `mj_resetData`, then qpos/qvel from `start`, then `mj_forward` (what `reset_to_state` does).
fn raw_reset(data: &mut MjData<crate::mujoco::SharedModel>, start: &EnvState) {
    data.reset();
    if let EnvState::Mujoco { qpos, qvel } = start {
        data.qpos_mut().copy_from_slice(qpos);
        data.qvel_mut().copy_from_slice(qvel);
    }
    data.forward();
}

/// Measures task `id` over `steps` env steps per repeat (`repeats` ≥ 1), and
/// (fastest of up to 3 runs)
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
    // Episode starts: the initial state plus uniform noise of ±0.01, shared by
    // both loops, so that they simulate the very same trajectories.
    let starts: Vec<EnvState> = (0..64)
        .map(|_| EnvState::Mujoco {
            qpos: data
                .qpos()
                .iter()
                .map(|q| q + 0.02 * (rng.random::<f64>() - 0.5))
                .collect(),
            qvel: data
                .qvel()
                .iter()
                .map(|v| v + 0.02 * (rng.random::<f64>() - 0.5))
                .collect(),
        })
        .collect();

    // Warm-up, and the reset points the raw loop mirrors.
    env_loop(
        env.as_mut(),
        &actions[..act_dim * steps.min(2000)],
        act_dim,
        &starts,
    )?;
    let resets = env_loop(env.as_mut(), &actions, act_dim, &starts)?;

    // The two loops alternate in blocks of CHUNK steps, each resuming where it
    // stopped, so that a shared machine's load disturbs both alike; the rates
    // are total steps over total time.
    const CHUNK: usize = 500;
    let (mut env_time, mut raw_time) = (0.0, 0.0);
    for _ in 0..repeats.max(1) {
        env.reset_to_state(&starts[0])?;
        raw_reset(&mut data, &starts[0]);
        let (mut env_resets, mut raw_resets) = (0, 0);
        for (c, block) in actions.chunks(CHUNK * act_dim).enumerate() {
            let t0 = Instant::now();
            for a in block.chunks_exact(act_dim) {
                let s = env.step(a)?;
                if s.terminated || s.truncated {
                    env_resets += 1;
                    env.reset_to_state(&starts[env_resets % starts.len()])?;
                }
                std::hint::black_box(&s.obs);
            }
            env_time += t0.elapsed().as_secs_f64();

            let t0 = Instant::now();
            for (i, a) in block.chunks_exact(act_dim).enumerate() {
                data.ctrl_mut().copy_from_slice(a);
                for _ in 0..frame_skip {
                    data.step();
                }
                if resets.get(raw_resets) == Some(&(c * CHUNK + i)) {
                    raw_resets += 1;
                    raw_reset(&mut data, &starts[raw_resets % starts.len()]);
                }
            }
            std::hint::black_box(data.qpos());
            raw_time += t0.elapsed().as_secs_f64();
        }
    }
    let total = (steps * repeats.max(1)) as f64;
    let env_steps_per_s = total / env_time;
    let mj_steps_per_s = total * frame_skip as f64 / raw_time;
    let raw_env_steps_per_s = mj_steps_per_s / frame_skip as f64;

    let mut scaling = Vec::new();
    for &n in threads {
        let jobs: Vec<usize> = (0..n).collect();
        let mut rates = Vec::new();
        for _ in 0..repeats.clamp(1, 3) {
            let t0 = Instant::now();
            parallel_map(
                &jobs,
                n,
                || make(id, &Kwargs::default(), None),
                |env, _, _| env_loop(env.as_mut(), &actions, act_dim, &starts),
            )?;
            rates.push((n * steps) as f64 / t0.elapsed().as_secs_f64());
        }
        scaling.push((n, best(rates)));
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

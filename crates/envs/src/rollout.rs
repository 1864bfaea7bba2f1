//! Running many episodes concurrently: a deterministic parallel map over jobs.
//!
//! Each worker thread makes its own environment once (for MuJoCo tasks: its
//! own `MjData` on the process-wide shared `Arc<MjModel>`) and takes jobs in
//! turn from a shared counter. Results come back in job order, and a job's
//! result depends only on the job (every episode starts with a reset from the
//! job's seed, which restores the whole simulation state), so they are
//! identical for any number of threads.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::EnvError;
use crate::env::Env;

/// The number of worker threads to use when the caller says 0: the machine's
/// available parallelism.
pub fn default_threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Maps `run(env, index, job)` over `jobs` on `threads` workers (0: all
/// cores), each with its own environment from `make_env`. Returns the results
/// in job order. The first error from `make_env` or `run` is returned.
pub fn parallel_map<J, R, E, M, F>(
    jobs: &[J],
    threads: usize,
    make_env: M,
    run: F,
) -> Result<Vec<R>, EnvError>
where
    J: Sync,
    R: Send,
    E: Env,
    M: Fn() -> Result<E, EnvError> + Sync,
    F: Fn(&mut E, usize, &J) -> Result<R, EnvError> + Sync,
{
    let threads = if threads == 0 {
        default_threads()
    } else {
        threads
    }
    .min(jobs.len())
    .max(1);
    if threads == 1 {
        let mut env = make_env()?;
        return jobs
            .iter()
            .enumerate()
            .map(|(i, j)| run(&mut env, i, j))
            .collect();
    }
    let next = AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<Result<R, EnvError>>>> =
        jobs.iter().map(|_| Mutex::new(None)).collect();
    let failed = std::sync::atomic::AtomicBool::new(false);
    let make_errors: Mutex<Vec<EnvError>> = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                let mut env = match make_env() {
                    Ok(e) => e,
                    Err(e) => {
                        failed.store(true, Ordering::Relaxed);
                        make_errors
                            .lock()
                            .unwrap_or_else(|p| p.into_inner())
                            .push(e);
                        return;
                    }
                };
                loop {
                    if failed.load(Ordering::Relaxed) {
                        return;
                    }
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= jobs.len() {
                        return;
                    }
                    let r = run(&mut env, i, &jobs[i]);
                    if r.is_err() {
                        failed.store(true, Ordering::Relaxed);
                    }
                    *slots[i].lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
                }
            });
        }
    });
    if let Some(e) = make_errors
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
        .into_iter()
        .next()
    {
        return Err(e);
    }
    let mut out = Vec::with_capacity(jobs.len());
    for slot in slots {
        match slot.into_inner().unwrap_or_else(|p| p.into_inner()) {
            Some(r) => out.push(r?),
            // Only reachable after another job failed (workers stop early).
            None => continue,
        }
    }
    Ok(out)
}

/// The transitions of one episode, flat (struct of arrays), ready for a replay buffer.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Transitions {
    pub obs_dim: usize,
    pub act_dim: usize,
    /// `[len, obs_dim]`
    pub obs: Vec<f64>,
    /// `[len, act_dim]`
    pub actions: Vec<f64>,
    /// `[len]`
    pub rewards: Vec<f64>,
    /// `[len, obs_dim]`: the observation after each action (bootstrap from it
    /// unless `terminated`).
    pub next_obs: Vec<f64>,
    /// `[len]`
    pub terminated: Vec<bool>,
}

impl Transitions {
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
}

/// The outcome of one episode.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Episode {
    /// Sum of rewards (the undiscounted return).
    pub ret: f64,
    /// Steps taken.
    pub len: usize,
    pub terminated: bool,
    pub truncated: bool,
    /// Filled when recording was asked for.
    pub transitions: Option<Transitions>,
}

/// Runs one episode from `env.reset(seed)` until terminated or truncated (or
/// `max_steps`, if given, whichever comes first), with actions from
/// `policy(obs, action_out)`.
pub fn run_episode<E: Env + ?Sized>(
    env: &mut E,
    seed: u64,
    max_steps: Option<usize>,
    record: bool,
    policy: &mut dyn FnMut(&[f64], &mut [f64]),
) -> Result<Episode, EnvError> {
    let obs_dim = env.observation_space().dim();
    let act_dim = env.action_space().dim();
    let mut obs = env.reset(seed);
    let mut action = vec![0.0; act_dim];
    let mut tr = record.then(|| Transitions {
        obs_dim,
        act_dim,
        ..Default::default()
    });
    let (mut ret, mut len) = (0.0, 0);
    let limit = max_steps.unwrap_or(usize::MAX);
    while len < limit {
        policy(&obs, &mut action);
        let s = env.step(&action)?;
        ret += s.reward;
        len += 1;
        if let Some(tr) = tr.as_mut() {
            tr.obs.extend_from_slice(&obs);
            tr.actions.extend_from_slice(&action);
            tr.rewards.push(s.reward);
            tr.next_obs.extend_from_slice(&s.obs);
            tr.terminated.push(s.terminated);
        }
        if s.terminated || s.truncated {
            return Ok(Episode {
                ret,
                len,
                terminated: s.terminated,
                truncated: s.truncated,
                transitions: tr,
            });
        }
        obs = s.obs;
    }
    Ok(Episode {
        ret,
        len,
        terminated: false,
        truncated: false,
        transitions: tr,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Kwargs, make};

    /// A deterministic "policy" per job: a linear map with job-dependent weights.
    fn linear(w: f64) -> impl FnMut(&[f64], &mut [f64]) {
        move |obs, act| {
            for (i, a) in act.iter_mut().enumerate() {
                *a = (w * obs
                    .iter()
                    .enumerate()
                    .map(|(j, o)| o * ((i + j) as f64).sin())
                    .sum::<f64>())
                .tanh();
            }
        }
    }

    fn run_all(id: &str, threads: usize) -> Vec<Episode> {
        let jobs: Vec<(f64, u64)> = (0..9).map(|k| (0.1 * k as f64 - 0.4, 100 + k)).collect();
        parallel_map(
            &jobs,
            threads,
            || make(id, &Kwargs::default(), Some(120)),
            |env, _i, &(w, seed)| run_episode(env, seed, None, true, &mut linear(w)),
        )
        .unwrap()
    }

    #[test]
    fn results_do_not_depend_on_thread_count() {
        let mut ids = vec!["Pendulum-v1"];
        if cfg!(feature = "mujoco") {
            ids.extend(["Hopper-v5", "Ant-v5"]);
        }
        for id in ids {
            let one = run_all(id, 1);
            assert_eq!(one.len(), 9);
            for threads in [2, 3, 8] {
                assert_eq!(one, run_all(id, threads), "{id}, {threads} threads");
            }
            let tr = one[0].transitions.as_ref().unwrap();
            assert_eq!(tr.len(), one[0].len);
            assert_eq!(tr.obs.len(), tr.len() * tr.obs_dim);
        }
    }

    #[test]
    fn errors_come_back() {
        let jobs = [1u64, 2, 3];
        let r = parallel_map(
            &jobs,
            2,
            || make("Pendulum-v1", &Kwargs::default(), None),
            |env, _, &s| {
                env.reset(s);
                env.step(&[0.0, 0.0]).map(|_| ())
            },
        );
        assert!(matches!(r, Err(EnvError::ActionDim { .. })));
        let r = parallel_map(
            &jobs,
            2,
            || make("Nope-v0", &Kwargs::default(), None),
            |_, _, _| Ok(()),
        );
        assert!(matches!(r, Err(EnvError::UnknownEnv { .. })));
    }
}

//! Running many episodes concurrently: a deterministic parallel map over jobs.
//!
//! Each worker thread makes its own environment once (for MuJoCo tasks: its
//! own `MjData` on the process-wide shared `Arc<MjModel>`) and takes jobs in
//! turn from a shared counter. Results come back in job order, and a job's
//! result depends only on the job (every episode starts with a reset from the
//! job's seed, which restores the whole simulation state), so they are
//! identical for any number of threads.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use crate::EnvError;
use crate::env::Env;

/// The number of worker threads to use when the caller says 0: the machine's
/// available parallelism.
pub fn default_threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// The ordered parallel map's bookkeeping, written once for every worker
/// path (this crate's [`parallel_map`], the trainer's episode workers, the
/// MPI coordinator): workers take job indices from one counter and put each
/// result in its job's slot, so the results come out in job order whoever
/// played them.
pub struct OrderedJobs<R> {
    next: AtomicUsize,
    stopped: AtomicBool,
    slots: Vec<Mutex<Option<R>>>,
}

impl<R: Send> OrderedJobs<R> {
    /// `n` jobs, none taken.
    pub fn new(n: usize) -> Self {
        Self {
            next: AtomicUsize::new(0),
            stopped: AtomicBool::new(false),
            slots: (0..n).map(|_| Mutex::new(None)).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.slots.len()
    }

    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The next job to play, or `None` once every job is taken (or after
    /// [`stop`](Self::stop)).
    pub fn take(&self) -> Option<usize> {
        if self.stopped.load(Ordering::Relaxed) {
            return None;
        }
        let i = self.next.fetch_add(1, Ordering::Relaxed);
        (i < self.slots.len()).then_some(i)
    }

    /// The result of job `i`.
    pub fn put(&self, i: usize, r: R) {
        *self.slots[i].lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
    }

    /// Hands out no more jobs (a worker failed).
    pub fn stop(&self) {
        self.stopped.store(true, Ordering::Relaxed);
    }

    /// The loop of a worker: takes jobs and plays them with `run` until none
    /// is left, or until a result `stops` says to.
    pub fn work<W>(
        &self,
        w: &mut W,
        run: &(impl Fn(&mut W, usize) -> R + Sync),
        stops: &(impl Fn(&R) -> bool + Sync),
    ) {
        while let Some(i) = self.take() {
            let r = run(w, i);
            if stops(&r) {
                self.stop();
            }
            self.put(i, r);
        }
    }

    /// Plays the jobs on `workers`, one thread each: `workers[0]` on the
    /// calling thread through `first` (a plain worker's loop, [`work`](Self::work),
    /// or a coordinator's), the others in scoped threads running `work`.
    /// Returns what `first` returned.
    pub fn run_on<W: Send, T>(
        &self,
        workers: &mut [W],
        first: impl FnOnce(&mut W) -> T,
        run: impl Fn(&mut W, usize) -> R + Sync,
        stops: impl Fn(&R) -> bool + Sync,
    ) -> T {
        let Some((w0, rest)) = workers.split_first_mut() else {
            panic!("run_on: no workers");
        };
        if rest.is_empty() {
            return first(w0);
        }
        std::thread::scope(|s| {
            for w in rest.iter_mut() {
                let (run, stops) = (&run, &stops);
                s.spawn(move || self.work(w, run, stops));
            }
            first(w0)
        })
    }

    /// Plays the jobs on `workers`, one thread each, every one of them
    /// running [`work`](Self::work) (the calling thread `workers[0]`'s).
    pub fn run_all<W: Send>(
        &self,
        workers: &mut [W],
        run: impl Fn(&mut W, usize) -> R + Sync,
        stops: impl Fn(&R) -> bool + Sync,
    ) {
        self.run_on(workers, |w| self.work(w, &run, &stops), &run, &stops);
    }

    /// Each job's result, in job order (`None`: never played).
    pub fn into_slots(self) -> Vec<Option<R>> {
        self.slots
            .into_iter()
            .map(|m| m.into_inner().unwrap_or_else(|p| p.into_inner()))
            .collect()
    }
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
    E: Env + Send,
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
    let mut envs = (0..threads)
        .map(|_| make_env())
        .collect::<Result<Vec<E>, _>>()?;
    let queue = OrderedJobs::new(jobs.len());
    let run = |env: &mut E, i: usize| run(env, i, &jobs[i]);
    let stops = |r: &Result<R, EnvError>| r.is_err();
    queue.run_all(&mut envs, run, stops);
    let mut out = Vec::with_capacity(jobs.len());
    for slot in queue.into_slots() {
        match slot {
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

/// How an episode ended: its return, length and end flags.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ending {
    ret: f64,
    len: usize,
    terminated: bool,
    truncated: bool,
}

/// The one episode loop: from `env.reset(seed)` until terminated or
/// truncated, or `limit` steps, with actions from `policy(obs, action_out)`;
/// `on_step(obs, action, step)` sees every step before the next action.
/// Generic over the hook, so each caller gets its own monomorphised loop.
/// An observation (the reset's or a step's) or a reward that is not finite
/// ends it with [`EnvError::NotFinite`], naming the step. The reset's is
/// checked once the first step has gone through, so that an environment that
/// failed to reset (a foreign one returns NaN and reports its own error at
/// the next step) is reported as it says.
fn drive<E: Env + ?Sized, F: FnMut(&[f64], &[f64], &crate::env::Step)>(
    env: &mut E,
    seed: u64,
    limit: usize,
    policy: &mut dyn FnMut(&[f64], &mut [f64]),
    mut on_step: F,
) -> Result<Ending, EnvError> {
    let mut obs = env.reset(seed);
    let mut action = vec![0.0; env.action_space().dim()];
    let (mut ret, mut len) = (0.0, 0);
    while len < limit {
        policy(&obs, &mut action);
        let s = env.step(&action)?;
        if len == 0 {
            check_finite(env, &obs, 0, None)?;
        }
        check_finite(env, &s.obs, len + 1, Some(s.reward))?;
        ret += s.reward;
        len += 1;
        on_step(&obs, &action, &s);
        if s.terminated || s.truncated {
            return Ok(Ending {
                ret,
                len,
                terminated: s.terminated,
                truncated: s.truncated,
            });
        }
        obs = s.obs;
    }
    Ok(Ending {
        ret,
        len,
        terminated: false,
        truncated: false,
    })
}

/// `obs` (and `reward`, after a step) of episode step `step` are finite, else
/// [`EnvError::NotFinite`] naming the first value that is not.
pub fn check_finite<E: Env + ?Sized>(
    env: &E,
    obs: &[f64],
    step: usize,
    reward: Option<f64>,
) -> Result<(), EnvError> {
    let bad = |what: String, value: f64| EnvError::NotFinite {
        env: env.id().to_string(),
        what,
        value,
        step,
    };
    if let Some(r) = reward.filter(|r| !r.is_finite()) {
        return Err(bad("reward".into(), r));
    }
    match obs.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(bad(format!("observation[{i}]"), obs[i])),
        None => Ok(()),
    }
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
    let mut tr = record.then(|| Transitions {
        obs_dim: env.observation_space().dim(),
        act_dim: env.action_space().dim(),
        ..Default::default()
    });
    let limit = max_steps.unwrap_or(usize::MAX);
    let end = drive(env, seed, limit, policy, |obs, action, s| {
        if let Some(tr) = tr.as_mut() {
            tr.obs.extend_from_slice(obs);
            tr.actions.extend_from_slice(action);
            tr.rewards.push(s.reward);
            tr.next_obs.extend_from_slice(&s.obs);
            tr.terminated.push(s.terminated);
        }
    })?;
    Ok(Episode {
        ret: end.ret,
        len: end.len,
        terminated: end.terminated,
        truncated: end.truncated,
        transitions: tr,
    })
}

/// What an episode did, beyond its return: its length and how it ended, the
/// sum over its steps of every scalar `reward_*` term of `info` (Gymnasium's
/// decomposition of the reward: `reward_forward`, `reward_survive`,
/// `reward_ctrl`, ...), and, where the task reports them, the mean
/// `x_velocity` and the last `x_position`. It tells a policy that walks from
/// one that stands still collecting the healthy reward.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeBreakdown {
    pub ret: f64,
    pub len: usize,
    pub terminated: bool,
    pub truncated: bool,
    /// `(key, sum over the steps)` of every `reward_*` scalar, in the order
    /// the task first reported them.
    pub terms: Vec<(String, f64)>,
    pub mean_x_velocity: Option<f64>,
    pub final_x_position: Option<f64>,
}

impl EpisodeBreakdown {
    /// The sum of `key` over the episode, if the task reports it.
    pub fn term(&self, key: &str) -> Option<f64> {
        self.terms.iter().find(|(k, _)| k == key).map(|(_, v)| *v)
    }
}

/// [`run_episode`] (no recording), also summing `info`'s reward terms; the
/// same loop and actions, so the same return.
pub fn run_episode_breakdown<E: Env + ?Sized>(
    env: &mut E,
    seed: u64,
    policy: &mut dyn FnMut(&[f64], &mut [f64]),
) -> Result<EpisodeBreakdown, EnvError> {
    let mut terms: Vec<(String, f64)> = Vec::new();
    let mut x_velocity_sum: Option<f64> = None;
    let mut final_x_position = None;
    let end = drive(env, seed, usize::MAX, policy, |_, _, s| {
        for (key, value) in &s.info.items {
            let crate::InfoValue::Scalar(v) = value else {
                continue;
            };
            if key.starts_with("reward_") {
                match terms.iter_mut().find(|(k, _)| k == key) {
                    Some((_, sum)) => *sum += v,
                    None => terms.push((key.to_string(), *v)),
                }
            } else if *key == "x_velocity" {
                *x_velocity_sum.get_or_insert(0.0) += v;
            } else if *key == "x_position" {
                final_x_position = Some(*v);
            }
        }
    })?;
    Ok(EpisodeBreakdown {
        ret: end.ret,
        len: end.len,
        terminated: end.terminated,
        truncated: end.truncated,
        terms,
        mean_x_velocity: x_velocity_sum.map(|v| v / end.len as f64),
        final_x_position,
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

    /// The breakdown's episode is `run_episode`'s, bit for bit, and its
    /// reward terms add up to the return (Gymnasium's decomposition).
    #[test]
    fn breakdown_is_the_same_episode_and_its_terms_add_up() {
        if !cfg!(feature = "mujoco") {
            return;
        }
        // (task, the reward terms it reports, whether it reports x)
        let cases = [
            (
                "Hopper-v5",
                &["reward_forward", "reward_ctrl", "reward_survive"][..],
                true,
            ),
            (
                "HalfCheetah-v5",
                &["reward_forward", "reward_ctrl"][..],
                true,
            ),
            (
                "Ant-v5",
                &[
                    "reward_forward",
                    "reward_ctrl",
                    "reward_contact",
                    "reward_survive",
                ][..],
                true,
            ),
            ("Reacher-v5", &["reward_dist", "reward_ctrl"][..], false),
        ];
        for (id, keys, has_x) in cases {
            for (w, seed) in [(0.3, 7u64), (-0.2, 8)] {
                let mut env = make(id, &Kwargs::default(), Some(200)).unwrap();
                let ep = run_episode(env.as_mut(), seed, None, false, &mut linear(w)).unwrap();
                let b = run_episode_breakdown(env.as_mut(), seed, &mut linear(w)).unwrap();
                assert_eq!(
                    (b.ret, b.len, b.terminated, b.truncated),
                    (ep.ret, ep.len, ep.terminated, ep.truncated),
                    "{id}"
                );
                let names: Vec<&str> = b.terms.iter().map(|(k, _)| k.as_str()).collect();
                let mut sorted = names.clone();
                sorted.sort_unstable();
                let mut want = keys.to_vec();
                want.sort_unstable();
                assert_eq!(sorted, want, "{id}");
                let sum: f64 = b.terms.iter().map(|(_, v)| v).sum();
                assert!(
                    (sum - b.ret).abs() <= 1e-9 * (1.0 + b.ret.abs()),
                    "{id}: terms {sum} vs return {}",
                    b.ret
                );
                assert_eq!(b.mean_x_velocity.is_some(), has_x, "{id}");
                assert_eq!(b.final_x_position.is_some(), has_x, "{id}");
            }
        }
        // Hopper: the healthy reward is 1 per step it stays healthy.
        let mut env = make("Hopper-v5", &Kwargs::default(), Some(200)).unwrap();
        let b = run_episode_breakdown(env.as_mut(), 3, &mut linear(0.0)).unwrap();
        let survive = b.term("reward_survive").unwrap();
        let healthy_steps = if b.terminated { b.len - 1 } else { b.len };
        assert_eq!(survive, healthy_steps as f64);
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

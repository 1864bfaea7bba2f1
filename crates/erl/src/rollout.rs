//! Episodes of policies on environments, in parallel.
//!
//! Each worker thread owns one environment (for MuJoCo: one `MjData` on a
//! shared model); jobs are taken in any order but each job's episode depends
//! only on its policy and its reset seed, and results come back in job order,
//! so the outcome is the same for any number of threads.

use rpsa_agents::{FlatPolicy, Scratch};
use rpsa_envs::Env;
use rpsa_envs::rollout::OrderedJobs;

use crate::ErlError;

pub use rpsa_envs::rollout::{Episode, EpisodeBreakdown, Transitions};

/// Pushes every transition of an episode into `buffer`.
pub fn push_transitions(
    tr: &Transitions,
    buffer: &mut rpsa_agents::ReplayBuffer,
) -> Result<(), ErlError> {
    let (od, ad) = (tr.obs_dim, tr.act_dim);
    for t in 0..tr.len() {
        buffer.push(
            &tr.obs[t * od..(t + 1) * od],
            &tr.actions[t * ad..(t + 1) * ad],
            tr.rewards[t],
            &tr.next_obs[t * od..(t + 1) * od],
            tr.terminated[t],
        )?;
    }
    Ok(())
}

/// A policy: writes the action for an observation.
pub type PolicyFn<'a> = dyn FnMut(&[f64], &mut [f64]) -> Result<(), ErlError> + 'a;

/// Runs one episode from `reset(seed)` (the environments crate's
/// [`rpsa_envs::rollout::run_episode`]), choosing actions with a fallible
/// `policy`: its first error, or a non-finite return, is this call's error.
pub fn run_episode(
    env: &mut dyn Env,
    seed: u64,
    record: bool,
    policy: &mut PolicyFn<'_>,
) -> Result<Episode, ErlError> {
    let ep = with_fallible_policy(env, policy, |env, act| {
        rpsa_envs::rollout::run_episode(env, seed, None, record, act)
    })?;
    check_return(env, ep.ret, ep.len)?;
    Ok(ep)
}

/// [`run_episode`] (no recording) with what the episode did
/// ([`rpsa_envs::rollout::run_episode_breakdown`]), with the same errors.
pub fn run_episode_breakdown(
    env: &mut dyn Env,
    seed: u64,
    policy: &mut PolicyFn<'_>,
) -> Result<EpisodeBreakdown, ErlError> {
    let b = with_fallible_policy(env, policy, |env, act| {
        rpsa_envs::rollout::run_episode_breakdown(env, seed, act)
    })?;
    check_return(env, b.ret, b.len)?;
    Ok(b)
}

/// Plays `play` with actions from the fallible `policy`; the policy's first
/// error is the result's.
fn with_fallible_policy<T>(
    env: &mut dyn Env,
    policy: &mut PolicyFn<'_>,
    play: impl FnOnce(
        &mut dyn Env,
        &mut dyn FnMut(&[f64], &mut [f64]),
    ) -> Result<T, rpsa_envs::EnvError>,
) -> Result<T, ErlError> {
    let mut err: Option<ErlError> = None;
    let mut act = |obs: &[f64], out: &mut [f64]| {
        if err.is_none()
            && let Err(e) = policy(obs, out)
        {
            err = Some(e);
        }
    };
    let r = play(env, &mut act)?;
    match err {
        Some(e) => Err(e),
        None => Ok(r),
    }
}

fn check_return(env: &dyn Env, ret: f64, len: usize) -> Result<(), ErlError> {
    if !ret.is_finite() {
        return Err(ErlError::Data(format!(
            "{}: non-finite episode return {ret} after {len} steps",
            env.id()
        )));
    }
    Ok(())
}

/// One deterministic-policy episode to run.
pub struct Job<'a> {
    pub policy: &'a FlatPolicy,
    pub seed: u64,
    /// Candidate i of the ES generation being played, when it is one: other
    /// ranks rebuild it from their ES replica instead of receiving it
    /// ([`crate::dist`]).
    pub candidate: Option<usize>,
}

/// Plays job `i` of `jobs` on `env` (the episode of its policy from its seed).
pub(crate) fn play_job(
    env: &mut dyn Env,
    job: &Job<'_>,
    record: bool,
) -> Result<Episode, ErlError> {
    play_job_polling(env, job, record, usize::MAX, &mut || Ok(()))
}

/// [`play_job`], calling `between` every `every` steps of the episode: rank
/// 0 of a distributed run answers the serving ranks while it plays, so that
/// none waits a whole episode of rank 0's for its next job. An error of
/// `between` is the episode's (its later steps act no more).
pub(crate) fn play_job_polling(
    env: &mut dyn Env,
    job: &Job<'_>,
    record: bool,
    every: usize,
    between: &mut dyn FnMut() -> Result<(), ErlError>,
) -> Result<Episode, ErlError> {
    let mut scratch = Scratch::new(job.policy.layout());
    let mut steps = 0usize;
    let every = every.max(1);
    let mut act = |obs: &[f64], out: &mut [f64]| -> Result<(), ErlError> {
        steps += 1;
        if steps.is_multiple_of(every) {
            between()?;
        }
        job.policy.act_with(obs, out, &mut scratch)?;
        Ok(())
    };
    run_episode(env, job.seed, record, &mut act)
}

/// The episodes of `slots` in job order; a job never played is an error
/// (a worker stopped early on another job's error, which comes first).
pub(crate) fn in_job_order(
    slots: Vec<Option<Result<Episode, ErlError>>>,
) -> Result<Vec<Episode>, ErlError> {
    let mut out = Vec::with_capacity(slots.len());
    let mut missing = None;
    for (i, s) in slots.into_iter().enumerate() {
        match s {
            Some(r) => out.push(r?),
            None => missing = missing.or(Some(i)),
        }
    }
    match missing {
        Some(i) => Err(ErlError::Data(format!("job {i} was never played"))),
        None => Ok(out),
    }
}

/// Runs `jobs` on the environments in `envs` (one worker thread each, through
/// [`OrderedJobs`]), returning the episodes in job order.
pub fn run_parallel(
    envs: &mut [Box<dyn Env>],
    jobs: &[Job<'_>],
    record: bool,
) -> Result<Vec<Episode>, ErlError> {
    if envs.is_empty() {
        return Err(ErlError::Data("run_parallel: no environments".into()));
    }
    if jobs.is_empty() {
        return Ok(Vec::new());
    }
    let workers = envs.len().min(jobs.len());
    let queue = OrderedJobs::new(jobs.len());
    let run = |env: &mut Box<dyn Env>, i: usize| play_job(env.as_mut(), &jobs[i], record);
    let stops = |r: &Result<Episode, ErlError>| r.is_err();
    queue.run_all(&mut envs[..workers], run, stops);
    in_job_order(queue.into_slots())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rpsa_agents::ActorLayout;
    use rpsa_envs::{Kwargs, make};

    fn envs(n: usize) -> Vec<Box<dyn Env>> {
        (0..n)
            .map(|_| make("Pendulum-v1", &Kwargs::default(), None).unwrap())
            .collect()
    }

    #[test]
    fn results_do_not_depend_on_thread_count() {
        let layout = ActorLayout::new(3, vec![8], vec![-2.0], vec![2.0]).unwrap();
        let policies: Vec<FlatPolicy> = (0..5)
            .map(|k| {
                let p: Vec<f64> = (0..layout.dim())
                    .map(|i| ((i * 7 + k * 13) % 17) as f64 / 17.0 - 0.5)
                    .collect();
                FlatPolicy::from_f64(layout.clone(), &p).unwrap()
            })
            .collect();
        let jobs: Vec<Job> = policies
            .iter()
            .enumerate()
            .map(|(i, p)| Job {
                policy: p,
                seed: 100 + i as u64,
                candidate: None,
            })
            .collect();
        let one = run_parallel(&mut envs(1), &jobs, true).unwrap();
        let two = run_parallel(&mut envs(2), &jobs, true).unwrap();
        let three = run_parallel(&mut envs(3), &jobs, true).unwrap();
        assert_eq!(one, two);
        assert_eq!(one, three);
        assert!(one.iter().all(|e| e.len == 200
            && !e.terminated
            && e.transitions.as_ref().is_some_and(|t| t.len() == 200)));
        assert_ne!(one[0].ret, one[1].ret);
    }
}

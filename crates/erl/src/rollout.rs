//! Episodes of policies on environments, in parallel.
//!
//! Each worker thread owns one environment (for MuJoCo: one `MjData` on a
//! shared model); jobs are taken in any order but each job's episode depends
//! only on its policy and its reset seed, and results come back in job order,
//! so the outcome is the same for any number of threads.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use rpsa_agents::{FlatPolicy, Scratch};
use rpsa_envs::Env;

use crate::ErlError;

/// One finished episode, with its transitions when recorded.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Episode {
    /// Undiscounted return (the ES fitness, maximised).
    pub ret: f64,
    pub len: usize,
    /// Ended by `terminated` (not by the time limit).
    pub terminated: bool,
    /// Row-major `[len, obs_dim]` observations s_t.
    pub obs: Vec<f64>,
    /// Row-major `[len, act_dim]` actions a_t (environment scale).
    pub actions: Vec<f64>,
    pub rewards: Vec<f64>,
    /// Row-major `[len, obs_dim]` next observations s_{t+1}.
    pub next_obs: Vec<f64>,
    /// Per step: s_{t+1} is terminal (truncation is not).
    pub dones: Vec<bool>,
}

impl Episode {
    /// Pushes every transition into `buffer`.
    pub fn push_into(&self, buffer: &mut rpsa_agents::ReplayBuffer) -> Result<(), ErlError> {
        let od = buffer.obs_dim();
        let ad = buffer.act_dim();
        for t in 0..self.len {
            buffer.push(
                &self.obs[t * od..(t + 1) * od],
                &self.actions[t * ad..(t + 1) * ad],
                self.rewards[t],
                &self.next_obs[t * od..(t + 1) * od],
                self.dones[t],
            )?;
        }
        Ok(())
    }
}

/// A policy: writes the action for an observation.
pub type PolicyFn<'a> = dyn FnMut(&[f64], &mut [f64]) -> Result<(), ErlError> + 'a;

/// Runs one episode from `reset(seed)`, choosing actions with `policy`.
/// `record` keeps the transitions. A non-finite reward is an error.
pub fn run_episode(
    env: &mut dyn Env,
    seed: u64,
    record: bool,
    policy: &mut PolicyFn<'_>,
) -> Result<Episode, ErlError> {
    let act_dim = env.action_space().dim();
    let mut obs = env.reset(seed);
    let mut action = vec![0.0; act_dim];
    let mut ep = Episode::default();
    loop {
        policy(&obs, &mut action)?;
        let step = env.step(&action)?;
        if !step.reward.is_finite() {
            return Err(ErlError::Data(format!(
                "{}: non-finite reward {} at step {}",
                env.id(),
                step.reward,
                ep.len
            )));
        }
        ep.ret += step.reward;
        ep.len += 1;
        if record {
            ep.obs.extend_from_slice(&obs);
            ep.actions.extend_from_slice(&action);
            ep.rewards.push(step.reward);
            ep.next_obs.extend_from_slice(&step.obs);
            ep.dones.push(step.terminated);
        }
        if step.terminated || step.truncated {
            ep.terminated = step.terminated;
            return Ok(ep);
        }
        obs = step.obs;
    }
}

/// One deterministic-policy episode to run.
pub struct Job<'a> {
    pub policy: &'a FlatPolicy,
    pub seed: u64,
}

/// Runs `jobs` on the environments in `envs` (one worker thread each),
/// returning the episodes in job order.
pub fn run_parallel(
    envs: &mut [Box<dyn Env>],
    jobs: &[Job<'_>],
    record: bool,
) -> Result<Vec<Episode>, ErlError> {
    if envs.is_empty() {
        return Err(ErlError::Data("run_parallel: no environments".into()));
    }
    let results: Vec<Mutex<Option<Result<Episode, ErlError>>>> =
        (0..jobs.len()).map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    let work = |env: &mut Box<dyn Env>| {
        let mut scratch = Scratch::new(
            jobs.first()
                .map(|j| j.policy.layout())
                .expect("non-empty jobs"),
        );
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            if i >= jobs.len() {
                break;
            }
            let job = &jobs[i];
            let mut act = |obs: &[f64], out: &mut [f64]| -> Result<(), ErlError> {
                job.policy.act_with(obs, out, &mut scratch)?;
                Ok(())
            };
            let r = run_episode(env.as_mut(), job.seed, record, &mut act);
            *results[i].lock().expect("no poisoned result slot") = Some(r);
        }
    };
    if jobs.is_empty() {
        return Ok(Vec::new());
    }
    let workers = envs.len().min(jobs.len());
    if workers == 1 {
        work(&mut envs[0]);
    } else {
        std::thread::scope(|s| {
            for env in envs[..workers].iter_mut() {
                s.spawn(|| work(env));
            }
        });
    }
    results
        .into_iter()
        .map(|m| {
            m.into_inner()
                .expect("no poisoned result slot")
                .expect("every job ran")
        })
        .collect()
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
            })
            .collect();
        let one = run_parallel(&mut envs(1), &jobs, true).unwrap();
        let two = run_parallel(&mut envs(2), &jobs, true).unwrap();
        let three = run_parallel(&mut envs(3), &jobs, true).unwrap();
        assert_eq!(one, two);
        assert_eq!(one, three);
        assert!(one.iter().all(|e| e.len == 200 && !e.terminated));
        assert_ne!(one[0].ret, one[1].ret);
    }
}

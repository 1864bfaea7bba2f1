//! A non-finite observation or reward is caught where the environment gives
//! it, in every rollout of the trainer (the ES candidates' episodes, the
//! evaluations, the learner's collection): the error names the environment,
//! the step and the value. A learner update gone non-finite names the
//! learner, the network and the update. The checkpoint before either stays
//! byte for byte as it was.

mod common;

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use rpsa_core::Rng;
use rpsa_envs::{BoxSpace, Env, EnvError, EnvState, Kwargs, Step, make};
use rpsa_erl::trainer::EnvFactory;
use rpsa_erl::{Algo, ErlError, RunEnd, TrainConfig, Trainer};

/// What [`Faulty`] spoils.
#[derive(Clone, Copy)]
enum Fault {
    /// Observation entry 1 of its `n`-th step.
    StepObs,
    /// The reward of its `n`-th step.
    Reward,
    /// Observation entry 0 of its `n`-th reset.
    ResetObs,
    /// A finite reward of 3e38 at its `n`-th step, whose square overflows
    /// a learner's critic loss.
    HugeReward,
}

/// Pendulum-v1 that gives NaN once, at its `n`-th step or reset.
struct Faulty {
    inner: Box<dyn Env>,
    fault: Fault,
    n: usize,
    steps: usize,
    resets: usize,
}

impl Env for Faulty {
    fn id(&self) -> &str {
        self.inner.id()
    }
    fn observation_space(&self) -> &BoxSpace {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &BoxSpace {
        self.inner.action_space()
    }
    fn reset_with(&mut self, rng: &mut Rng) -> Vec<f64> {
        let mut obs = self.inner.reset_with(rng);
        self.resets += 1;
        if matches!(self.fault, Fault::ResetObs) && self.resets == self.n {
            obs[0] = f64::NAN;
        }
        obs
    }
    fn reset_to_state(&mut self, state: &EnvState) -> Result<Vec<f64>, EnvError> {
        self.inner.reset_to_state(state)
    }
    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        let mut s = self.inner.step(action)?;
        self.steps += 1;
        if self.steps == self.n {
            match self.fault {
                Fault::StepObs => s.obs[1] = f64::NAN,
                Fault::Reward => s.reward = f64::NAN,
                Fault::HugeReward => s.reward = 3.0e38,
                Fault::ResetObs => {}
            }
        }
        Ok(s)
    }
    fn max_episode_steps(&self) -> Option<usize> {
        self.inner.max_episode_steps()
    }
}

/// Environments for a run: the `which`-th one made (0: the first rollout
/// worker's, which also plays the evaluations; 1: the learner's) is faulty.
fn factory(which: usize, fault: Fault, n: usize) -> EnvFactory {
    let made = Arc::new(AtomicUsize::new(0));
    Arc::new(move || -> Result<Box<dyn Env>, ErlError> {
        let inner = make("Pendulum-v1", &Kwargs::default(), None)?;
        if made.fetch_add(1, Ordering::SeqCst) != which {
            return Ok(inner);
        }
        Ok(Box::new(Faulty {
            inner,
            fault,
            n,
            steps: 0,
            resets: 0,
        }))
    })
}

fn cfg(algo: Algo, every: u64) -> TrainConfig {
    let extra = [
        "threads=1".to_string(),
        format!("checkpoint_every_steps={every}"),
    ];
    common::pendulum(algo, 4000, 3, &common::small_sets(algo, &extra))
}

/// Trains to the first checkpoint at `every` steps, then on until the fault;
/// returns the error, after checking that the checkpoint is the same bytes
/// and that nothing written after it holds a `null`.
fn fails_after_checkpoint(algo: Algo, every: u64, env: EnvFactory) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let mut t = Trainer::create_with_envs(cfg(algo, every), &dir, env).unwrap();
    t.stop_after_checkpoint_at = Some(every);
    assert_eq!(t.run(|_| {}).unwrap(), RunEnd::Paused);
    let read = |f: &str| std::fs::read(dir.join(f)).unwrap();
    let (ck, metrics, eval) = (
        read("checkpoint.bin"),
        read("metrics.jsonl"),
        read("eval.jsonl"),
    );
    t.stop_after_checkpoint_at = None;
    let err = t
        .run(|_| {})
        .expect_err("the fault stops the run")
        .to_string();
    drop(t);
    assert_eq!(read("checkpoint.bin"), ck, "the checkpoint changed");
    for (f, before) in [("metrics.jsonl", metrics), ("eval.jsonl", eval)] {
        let now = read(f);
        assert!(now.starts_with(&before), "{f}");
        let tail = String::from_utf8_lossy(&now[before.len()..]).into_owned();
        assert!(!tail.contains("null"), "{f}: {tail}");
    }
    assert!(Path::new(&dir).join("config.toml").exists());
    err
}

#[test]
fn a_non_finite_observation_of_an_es_episode_is_named() {
    // r1es: the evaluation at step 0 plays 400 steps and a generation 800,
    // so env step 1537 is step 137 of candidate 1 of generation 1.
    let err = fails_after_checkpoint(Algo::R1es, 800, factory(0, Fault::StepObs, 1537));
    assert!(
        err.contains("Pendulum-v1: non-finite observation[1] = NaN at episode step 137"),
        "{err}"
    );
}

#[test]
fn a_non_finite_reward_of_an_es_episode_is_named() {
    let err = fails_after_checkpoint(Algo::R1es, 800, factory(0, Fault::Reward, 1537));
    assert!(
        err.contains("Pendulum-v1: non-finite reward = NaN at episode step 137"),
        "{err}"
    );
}

#[test]
fn a_non_finite_reward_or_reset_observation_of_the_learner_is_named() {
    // SAC alone: its own environment's steps are the run's.
    let err = fails_after_checkpoint(Algo::Sac, 400, factory(1, Fault::Reward, 537));
    assert!(
        err.contains("non-finite reward = NaN at episode step 137")
            && err.contains("the run's step 537"),
        "{err}"
    );
    // Its third episode's reset, after 400 steps.
    let err = fails_after_checkpoint(Algo::Sac, 400, factory(1, Fault::ResetObs, 3));
    assert!(
        err.contains("non-finite observation[0] = NaN at episode step 0")
            && err.contains("the run's step 400"),
        "{err}"
    );
}

#[test]
fn a_learner_update_gone_non_finite_is_named() {
    // The huge reward enters the buffer at step 537; the first batch that
    // draws it gives an infinite critic loss.
    for algo in [Algo::Sac, Algo::Td3] {
        let err = fails_after_checkpoint(algo, 400, factory(1, Fault::HugeReward, 537));
        let kind = algo.learner().unwrap();
        assert!(
            err.contains(&format!("{kind}: non-finite critic loss"))
                && err.contains("at update")
                && err.contains("the update was not applied"),
            "{algo:?}: {err}"
        );
    }
}

#[test]
fn a_non_finite_observation_of_an_evaluation_is_named() {
    // The rollout worker's first 400 steps are the evaluation at step 0.
    let tmp = tempfile::tempdir().unwrap();
    let env = factory(0, Fault::StepObs, 250);
    let mut t =
        Trainer::create_with_envs(cfg(Algo::R1es, 800), &tmp.path().join("r"), env).unwrap();
    let err = t.run(|_| {}).unwrap_err().to_string();
    assert!(
        err.contains("non-finite observation[1] = NaN at episode step 50"),
        "{err}"
    );
}

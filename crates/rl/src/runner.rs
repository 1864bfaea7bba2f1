//! SAC alone on one environment: uniformly random actions for
//! `learning_starts` steps, then the stochastic policy with `gradient_steps`
//! updates every `train_freq` steps (SB3's schedule: an update follows env
//! step `t` when `t > learning_starts`), and deterministic evaluations.
//!
//! The environment is reached through [`TrainEnv`], so this crate does not
//! depend on `rpsa-envs`. A [`Runner`] is checkpointed between episodes
//! ([`Runner::save`]); resuming there continues bit-exactly, because every
//! episode's reset noise comes from the saved `reset_rng`.

use rand::Rng as _;
use rpsa_core::rng::streams;
use rpsa_core::{Metrics, Rng, derive_rng};
use serde::{Deserialize, Serialize};

use crate::codec::{Reader, Writer};
use crate::{ReplayBuffer, RlError, Sac};

/// What [`TrainEnv::step`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvStep {
    pub obs: Vec<f64>,
    pub reward: f64,
    /// Terminal state of the MDP: do not bootstrap.
    pub terminated: bool,
    /// Time limit: bootstrap from `obs`.
    pub truncated: bool,
}

/// The two calls the loop needs from an environment.
pub trait TrainEnv {
    /// Starts an episode with reset noise from `rng`; the first observation.
    fn reset(&mut self, rng: &mut Rng) -> Result<Vec<f64>, RlError>;
    fn step(&mut self, action: &[f64]) -> Result<EnvStep, RlError>;
}

/// Counters and generators of a run (plain data, serialisable).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunnerState {
    pub seed: u64,
    /// Environment steps taken.
    pub step: u64,
    pub episodes: u64,
    pub evals: u64,
    /// Actions: random warm-up and the policy's noise.
    pub act_rng: Rng,
    /// Batch sampling and reparameterisation noise of the updates.
    pub update_rng: Rng,
    /// Environment resets of training episodes.
    pub reset_rng: Rng,
}

/// One finished (or cut) training episode.
#[derive(Debug, Clone, Default)]
pub struct EpisodeReport {
    pub episode: u64,
    /// Environment steps after this episode.
    pub step: u64,
    pub episode_return: f64,
    pub length: u64,
    /// Whether the episode ended (terminated or truncated) rather than being cut by `max_step`.
    pub finished: bool,
    /// Metrics of the episode's last update, if any.
    pub last_update: Option<Metrics>,
    pub updates: u64,
    /// Seconds spent in updates / in the whole episode.
    pub update_seconds: f64,
    pub seconds: f64,
    /// Evaluations that fell due during the episode: (step, mean return, returns).
    pub evals: Vec<(u64, f64, Vec<f64>)>,
}

/// SAC, its replay buffer and the run's counters.
pub struct Runner {
    pub sac: Sac,
    pub buffer: ReplayBuffer,
    pub state: RunnerState,
}

const MAGIC: &[u8; 8] = b"RPSARUN1";

/// Mean return of `episodes` deterministic episodes of `policy`; episode `k`
/// resets from the stream `(seed, EVAL, eval_index, k)`.
pub fn evaluate(
    sac: &Sac,
    env: &mut dyn TrainEnv,
    episodes: usize,
    seed: u64,
    eval_index: u64,
) -> Result<Vec<f64>, RlError> {
    let policy = sac.flat_policy()?;
    let mut out = vec![0.0; sac.act_dim()];
    let mut returns = Vec::with_capacity(episodes);
    for k in 0..episodes {
        let mut rng = derive_rng(seed, &[streams::EVAL, eval_index, k as u64]);
        let mut obs = env.reset(&mut rng)?;
        let mut ret = 0.0;
        loop {
            policy.act(&obs, &mut out)?;
            let s = env.step(&out)?;
            ret += s.reward;
            if s.terminated || s.truncated {
                break;
            }
            obs = s.obs;
        }
        returns.push(ret);
    }
    Ok(returns)
}

impl Runner {
    pub fn new(sac: Sac, seed: u64) -> Result<Self, RlError> {
        let buffer = ReplayBuffer::new(sac.config().buffer_size, sac.obs_dim(), sac.act_dim())?;
        let state = RunnerState {
            seed,
            step: 0,
            episodes: 0,
            evals: 0,
            act_rng: derive_rng(seed, &[streams::POLICY]),
            update_rng: derive_rng(seed, &[streams::REPLAY]),
            reset_rng: derive_rng(seed, &[streams::ENV_RESET]),
        };
        Ok(Self { sac, buffer, state })
    }

    /// Runs one training episode, stopping early once `max_step` env steps
    /// have been taken in total. Evaluates (`eval_episodes` deterministic
    /// episodes on `eval_env`) whenever the step count reaches a multiple of
    /// `eval_every` (0: never).
    pub fn run_episode(
        &mut self,
        env: &mut dyn TrainEnv,
        eval_env: &mut dyn TrainEnv,
        max_step: u64,
        eval_every: u64,
        eval_episodes: usize,
    ) -> Result<EpisodeReport, RlError> {
        let t0 = std::time::Instant::now();
        let cfg = self.sac.config().clone();
        let low = self.sac.actor_layout().act_low.clone();
        let high = self.sac.actor_layout().act_high.clone();
        let mut rep = EpisodeReport {
            episode: self.state.episodes,
            ..Default::default()
        };
        let mut obs = env.reset(&mut self.state.reset_rng)?;
        let mut action = vec![0.0; low.len()];
        while self.state.step < max_step {
            if (self.state.step as usize) < cfg.learning_starts {
                for (j, a) in action.iter_mut().enumerate() {
                    *a = self.state.act_rng.random_range(low[j]..high[j]);
                }
            } else {
                action = self.sac.act(&obs, &mut self.state.act_rng)?;
            }
            let s = env.step(&action)?;
            self.buffer
                .push(&obs, &action, s.reward, &s.obs, s.terminated)?;
            self.state.step += 1;
            rep.episode_return += s.reward;
            rep.length += 1;
            let t = self.state.step;
            if t > cfg.learning_starts as u64 && t.is_multiple_of(cfg.train_freq as u64) {
                let tu = std::time::Instant::now();
                for _ in 0..cfg.gradient_steps {
                    rep.last_update =
                        Some(self.sac.update(&self.buffer, &mut self.state.update_rng)?);
                    rep.updates += 1;
                }
                rep.update_seconds += tu.elapsed().as_secs_f64();
            }
            if eval_every > 0 && t.is_multiple_of(eval_every) {
                let returns = evaluate(
                    &self.sac,
                    eval_env,
                    eval_episodes,
                    self.state.seed,
                    self.state.evals,
                )?;
                self.state.evals += 1;
                let mean = returns.iter().sum::<f64>() / returns.len().max(1) as f64;
                rep.evals.push((t, mean, returns));
            }
            if s.terminated || s.truncated {
                rep.finished = true;
                break;
            }
            obs = s.obs;
        }
        if rep.finished {
            self.state.episodes += 1;
        }
        rep.step = self.state.step;
        rep.seconds = t0.elapsed().as_secs_f64();
        Ok(rep)
    }

    /// The whole run (agent, buffer, counters and generators) as bytes.
    pub fn save(&self) -> Result<Vec<u8>, RlError> {
        let mut w = Writer::new(MAGIC);
        w.str(
            &serde_json::to_string(&self.state).map_err(|e| RlError::Checkpoint {
                what: "runner",
                reason: e.to_string(),
            })?,
        );
        w.bytes(&self.sac.save_state()?);
        w.bytes(&self.buffer.to_bytes());
        Ok(w.buf)
    }

    /// Inverse of [`save`](Self::save).
    pub fn load(bytes: &[u8]) -> Result<Self, RlError> {
        let mut r = Reader::new(bytes, MAGIC, "runner")?;
        let state: RunnerState =
            serde_json::from_str(&r.str()?).map_err(|e| r.err(format!("state: {e}")))?;
        let sac = Sac::load_state(r.bytes()?)?;
        let buffer = ReplayBuffer::from_bytes(r.bytes()?)?;
        r.finish()?;
        if buffer.obs_dim() != sac.obs_dim() || buffer.act_dim() != sac.act_dim() {
            return Err(r.err("buffer and agent dimensions differ"));
        }
        Ok(Self { sac, buffer, state })
    }
}

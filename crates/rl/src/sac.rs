//! Soft Actor-Critic (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and
//! Applications"; the paper's eqs. (6)-(9)): tanh-squashed Gaussian actor,
//! twin critics with the minimum, Polyak-averaged target critics, automatic
//! entropy temperature, Adam.
//!
//! The parameters live on the host ([`crate::params`]); a gradient engine
//! (`engine.rs`, picked by `sac.engine`) computes the losses and
//! gradients of a step:
//! - `fused` (the presets): the forward and backward passes written out over
//!   preallocated buffers, the matmuls on the `gemm` crate, the twin critics
//!   on two threads when the pool has them ([`crate::fused`]);
//! - `burn` (cargo feature `burn`; Flex CPU backend, autodiff): the twin
//!   critics as one batched network.
//!
//! In both the actor step treats the critic weights as constants, so no
//! gradient of theirs is computed there. They agree to rounding (tested); they
//! do not give the same bits.
//!
//! One update follows Stable-Baselines3's order: sample a batch; actor on `s`
//! (`ã, log π(ã|s)`); temperature step on `−log α · (log π + H̄)`; critic
//! target (eq. 6) with the pre-step α; critic step (eq. 7); actor step (eq. 8)
//! against the stepped critics; target update (eq. 9).

use rand_distr::{Distribution, StandardNormal};
use rpsa_core::{Metrics, Rng};

use crate::RlError;
use crate::actor_critic::{ActorCritic, actor_critic_methods, load_header, overwrite};
use crate::buffer::{Batch, ReplayBuffer};
use crate::checks::shared_settings;
use crate::codec::Reader;
use crate::config::SacConfig;
use crate::engine::{self, GradEngine, StepBatch};
use crate::params::{ParamSet, ScalarAdam, all_finite, polyak};
use crate::policy::{ActorLayout, Scratch, actor_heads};

const MAGIC: &[u8; 8] = b"RPSASAC1";

/// A SAC learner: actor, twin critics, target critics, temperature, optimisers.
pub struct Sac {
    config: SacConfig,
    core: ActorCritic,
    target: ParamSet,
    log_alpha: f32,
    alpha_opt: ScalarAdam,
    target_entropy: f32,
    /// Computes the losses and gradients of a step (`config.engine`).
    engine: Box<dyn GradEngine>,
    // Scratch, not state.
    heads: (Vec<f32>, Vec<f32>),
}

/// The scalars one update reports.
struct StepMetrics {
    critic: f32,
    actor: f32,
    alpha_loss: f32,
    alpha: f32,
    logp_mean: f32,
    q_mean: f32,
}

/// Losses and gradients of one batch from the current networks, nothing
/// stepped ([`Sac::probe`]); a check of the engines against an outside
/// reference (`crates/rl/tests/torch_reference.rs`), not for training.
#[doc(hidden)]
#[derive(Debug, Clone, PartialEq)]
pub struct Probe {
    /// `½ Σ_k mean (Q_k(s, a) − y)²`
    pub critic_loss: f32,
    /// `mean(α log π(ã|s) − min_k Q_k(s, ã))`, against the unstepped critics.
    pub actor_loss: f32,
    /// `−log α · (mean log π + H̄)`
    pub alpha_loss: f32,
    /// `∂ alpha_loss / ∂ log α = −(mean log π + H̄)`
    pub log_alpha_grad: f32,
    /// Mean `log π(ã|s)`.
    pub logp_mean: f32,
    /// Mean of both critics' `Q(s, a)`.
    pub q_mean: f32,
    /// In the critics' layout ([`Sac::critic_blocks`]).
    pub critic_grad: Vec<f32>,
    /// In the actor's flat layout ([`Sac::actor_layout`]).
    pub actor_grad: Vec<f32>,
}

impl std::fmt::Debug for Sac {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sac")
            .field("layout", &self.core.layout)
            .field("updates", &self.core.updates)
            .field("log_alpha", &self.log_alpha)
            .finish_non_exhaustive()
    }
}

impl Sac {
    /// A fresh learner. Weights are drawn from the streams
    /// `(seed, NET_INIT, 0)` (actor) and `(seed, NET_INIT, 1)` (critics);
    /// the targets start as copies of the critics.
    pub fn new(
        config: SacConfig,
        obs_dim: usize,
        act_low: &[f64],
        act_high: &[f64],
        seed: u64,
    ) -> Result<Self, RlError> {
        config.validate()?;
        let settings = shared_settings!("SAC", config);
        let mut core = ActorCritic::new(
            &settings,
            obs_dim,
            act_low,
            act_high,
            seed,
            ActorLayout::blocks,
        )?;
        let act_dim = core.act_dim();
        let target_entropy = config.target_entropy.unwrap_or(-(act_dim as f64)) as f32;
        let engine = engine::build(
            config.engine,
            config.batch_size,
            obs_dim,
            act_dim,
            &config.hidden,
        )?;
        core.adam.flush_subnormal = engine.flush_subnormal();
        Ok(Self {
            target: core.critic.clone(),
            log_alpha: (config.init_alpha.ln()) as f32,
            alpha_opt: ScalarAdam::default(),
            target_entropy,
            engine,
            heads: (vec![0.0; act_dim], vec![0.0; act_dim]),
            config,
            core,
        })
    }

    actor_critic_methods!(SacConfig);

    /// Gradient steps taken.
    pub fn updates(&self) -> u64 {
        self.core.updates
    }
    /// The current entropy temperature α.
    pub fn alpha(&self) -> f64 {
        (self.log_alpha as f64).exp()
    }
    /// The actor's shapes and action bounds.
    pub fn actor_layout(&self) -> &ActorLayout {
        &self.core.layout
    }

    /// The actor's parameters as one flat vector (layout: [`crate::policy`]).
    pub fn actor_flat(&self) -> Vec<f32> {
        self.core.actor.data.clone()
    }

    /// A stochastic action `tanh(μ + σε)`, `ε ~ N(0, I)` from `rng`
    /// (`act_dim` normal draws), rescaled to the action bounds.
    pub fn act(&mut self, obs: &[f64], rng: &mut Rng) -> Result<Vec<f64>, RlError> {
        self.core.check_obs(obs)?;
        let (lo, hi) = self.ls_bounds();
        let c = &mut self.core;
        let (mean, log_std) = &mut self.heads;
        actor_heads(&c.layout, &c.actor.data, obs, &mut c.scratch, mean, log_std);
        let layout = &c.layout;
        let mut out = vec![0.0; layout.act_dim];
        for j in 0..layout.act_dim {
            let e: f32 = StandardNormal.sample(rng);
            let u = mean[j] + log_std[j].clamp(lo, hi).exp() * e;
            let t = (u as f64).tanh();
            out[j] = layout.act_low[j] + 0.5 * (t + 1.0) * (layout.act_high[j] - layout.act_low[j]);
        }
        Ok(out)
    }

    /// The deterministic action `tanh(μ(s))`, rescaled to the action bounds.
    pub fn act_deterministic(&self, obs: &[f64]) -> Result<Vec<f64>, RlError> {
        self.core.check_obs(obs)?;
        let layout = &self.core.layout;
        let mut out = vec![0.0; layout.act_dim];
        let mut scratch = Scratch::new(layout);
        crate::policy::actor_deterministic(
            layout,
            &self.core.actor.data,
            obs,
            &mut out,
            &mut scratch,
        );
        Ok(out)
    }

    /// One gradient step on a batch sampled from `buffer` with `rng`
    /// (`batch_size` index draws, then `2 · batch_size · act_dim` normal draws).
    ///
    /// Metrics: `losses/critic` (½ Σ_k mean (Q_k − y)², eq. 7), `losses/actor`
    /// (mean α log π − min Q, eq. 8), `losses/alpha` (−log α · (mean log π + H̄)),
    /// `charts/alpha` (α used in this step), `charts/entropy` (−mean log π),
    /// `charts/q_mean` (mean of both critics' Q(s, a) on the batch), `charts/updates`.
    ///
    /// A non-finite loss or gradient returns an error naming it and the update
    /// index; if it is found before the critic step nothing changes, after it
    /// the agent is marked poisoned and [`save_state`](Self::save_state) refuses.
    pub fn update(&mut self, buffer: &ReplayBuffer, rng: &mut Rng) -> Result<Metrics, RlError> {
        self.core.check_update(buffer)?;
        let update = self.core.updates + 1;
        self.sample_step(buffer, rng)?;
        let (c, alpha, alpha_loss) = self.critic_step(update)?;
        let actor_loss = match self.actor_grads(alpha) {
            Ok(l) => l,
            // After the critic step: an error here leaves a half-done update.
            Err(e) => return Err(self.core.poison(e)),
        };
        self.core
            .commit_actor(actor_loss, self.config.actor_lr, update)?;
        let m = StepMetrics {
            critic: c.loss,
            actor: actor_loss,
            alpha_loss,
            alpha,
            logp_mean: c.logp_mean,
            q_mean: c.q_mean,
        };
        Ok(self.finish(update, m))
    }

    /// The engine's critic half on the prepared batch with temperature
    /// `alpha`, the gradient into `core.g_critic`.
    /// CEM-RL's training of one population member by the shared critic
    /// (Pourchot & Sigaud 2019, Algorithm 1, as [`crate::Td3::train_member`]
    /// does it for TD3): the actor := `x` (a vector of
    /// [`actor_flat_f64`](Self::actor_flat_f64)'s length) with fresh Adam
    /// moments; `critic_steps` critic steps with `x` as the policy, each
    /// the first half of [`update`](Self::update) (the temperature step and
    /// the critic step, the target critics' Polyak update at their interval);
    /// then `actor_steps` actor steps (eq. 8) at the temperature the critic
    /// steps left, each on its own batch (the engine's critic half runs for
    /// the actor's sample on it; the critic is not stepped). Returns the trained actor and the mean losses
    /// (`losses/critic`, `losses/alpha`, `losses/actor`).
    ///
    /// The CEM searches the deterministic part of the actor (trunk and mean
    /// head), the policy its episodes play; the log-std head and α are not
    /// searched and stay the learner's: a member is trained with the log-std
    /// head the caller hands in (the learner's, as the last training left
    /// it), and its trained head stays in the learner for the next. SAC's
    /// critic target and actor loss need the policy's entropy, and a head
    /// and a temperature that followed the trained members keep that term
    /// the one the shared critic has been learning with; a member's own
    /// head would be a random draw from the CEM's distribution of a part
    /// no episode plays.
    ///
    /// Draws from `rng`: per step a batch and its reparameterisation noise
    /// (as [`update`](Self::update)).
    pub fn train_member(
        &mut self,
        x: &[f32],
        critic_steps: usize,
        actor_steps: usize,
        buffer: &ReplayBuffer,
        rng: &mut Rng,
    ) -> Result<(Vec<f32>, Metrics), RlError> {
        self.core.check_update(buffer)?;
        self.core.set_actor("population member", x)?;
        self.reset_actor_optimizer();
        let (mut closs, mut aloss, mut alpha_sum) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..critic_steps {
            let update = self.core.updates + 1;
            self.sample_step(buffer, rng)?;
            let (c, _, alpha_loss) = self.critic_step(update)?;
            if update.is_multiple_of(self.config.target_update_interval as u64) {
                polyak(&mut self.target, &self.core.critic, self.config.tau);
            }
            self.core.updates = update;
            closs += c.loss as f64;
            alpha_sum += alpha_loss as f64;
        }
        let alpha = self.log_alpha.exp();
        for _ in 0..actor_steps {
            self.sample_step(buffer, rng)?;
            // The engine's actor half uses the actor's sample on `s` that
            // its critic half takes; the critic gradient is not applied.
            self.critic_grads(alpha)?;
            let loss = match self.actor_grads(alpha) {
                Ok(l) => l,
                Err(e) => return Err(self.core.poison(e)),
            };
            self.core
                .commit_actor(loss, self.config.actor_lr, self.core.updates)?;
            aloss += loss as f64;
        }
        let mut m = Metrics::new();
        if critic_steps > 0 {
            m.set("losses/critic", closs / critic_steps as f64)
                .set("losses/alpha", alpha_sum / critic_steps as f64);
        }
        if actor_steps > 0 {
            m.set("losses/actor", aloss / actor_steps as f64);
        }
        Ok((self.core.actor.data.clone(), m))
    }

    /// The first half of update `update` on the prepared batch, at the
    /// current temperature α: the critic's gradient, the temperature step and
    /// the critic step (both checked before either is applied). Returns the
    /// critic half, that α and the temperature's loss.
    fn critic_step(&mut self, update: u64) -> Result<(engine::CriticHalf, f32, f32), RlError> {
        let alpha = self.log_alpha.exp();
        let c = self.critic_grads(alpha)?;
        let (new_log_alpha, alpha_opt, alpha_loss) = self.temperature(c.logp_mean, update)?;
        self.core.check_critic(c.loss, update)?;
        self.log_alpha = new_log_alpha;
        self.alpha_opt = alpha_opt;
        self.core.step_critic(self.config.critic_lr, update)?;
        Ok((c, alpha, alpha_loss))
    }

    /// A batch from `buffer` and its reparameterisation noise (for `s` and
    /// `s'`) from `rng`, prepared for a step.
    fn sample_step(&mut self, buffer: &ReplayBuffer, rng: &mut Rng) -> Result<(), RlError> {
        let (bs, a) = (self.config.batch_size, self.core.act_dim());
        buffer.sample_into(bs, rng, &mut self.core.batch)?;
        self.core.noise.clear();
        for _ in 0..2 * bs * a {
            self.core.noise.push(StandardNormal.sample(rng));
        }
        self.core.prepare_batch(self.config.gamma);
        Ok(())
    }

    fn critic_grads(&mut self, alpha: f32) -> Result<engine::CriticHalf, RlError> {
        let bounds = self.ls_bounds();
        let c = &mut self.core;
        self.engine.critic_grads(
            &c.actor,
            &c.critic,
            &self.target,
            &StepBatch::new(&c.batch, &c.obs_act, &c.disc, &c.noise),
            alpha,
            bounds,
            &mut c.g_critic,
        )
    }

    /// The engine's actor half on the sample of the critic half, against the
    /// critics as they are, the gradient into `core.g_actor`.
    fn actor_grads(&mut self, alpha: f32) -> Result<f32, RlError> {
        let bounds = self.ls_bounds();
        let c = &mut self.core;
        self.engine.actor_grads(
            &c.actor,
            &c.critic,
            &StepBatch::new(&c.batch, &c.obs_act, &c.disc, &c.noise),
            alpha,
            bounds,
            &mut c.g_actor,
        )
    }

    fn ls_bounds(&self) -> (f32, f32) {
        (
            self.config.log_std_min as f32,
            self.config.log_std_max as f32,
        )
    }

    /// The temperature step from the batch's mean `log π(ã|s)`: the new
    /// `log α`, its optimiser and the loss `−log α · (mean log π + H̄)`.
    /// Nothing is committed here.
    fn temperature(&self, logp_mean: f32, update: u64) -> Result<(f32, ScalarAdam, f32), RlError> {
        if !logp_mean.is_finite() {
            return Err(RlError::NonFiniteLoss {
                loss: "alpha (log-probability of the actor)",
                value: logp_mean as f64,
                update,
            });
        }
        let (alpha_loss, grad) = self.alpha_loss(logp_mean);
        let mut alpha_opt = self.alpha_opt;
        let new_log_alpha = if self.config.auto_alpha {
            alpha_opt.step(self.log_alpha, grad, self.core.hp(self.config.alpha_lr))
        } else {
            self.log_alpha
        };
        if !new_log_alpha.is_finite() {
            return Err(RlError::NonFiniteParameter {
                network: "temperature",
                tensor: "log_alpha".into(),
                update,
            });
        }
        Ok((new_log_alpha, alpha_opt, alpha_loss))
    }

    /// The temperature loss `−log α · (mean log π + H̄)` and its gradient
    /// with respect to `log α`, `−(mean log π + H̄)`.
    fn alpha_loss(&self, logp_mean: f32) -> (f32, f32) {
        (
            -self.log_alpha * (logp_mean + self.target_entropy),
            -(logp_mean + self.target_entropy),
        )
    }

    /// Target update (eq. 9), the update count, the metrics.
    fn finish(&mut self, update: u64, m: StepMetrics) -> Metrics {
        if update.is_multiple_of(self.config.target_update_interval as u64) {
            polyak(&mut self.target, &self.core.critic, self.config.tau);
        }
        self.core.updates = update;
        let mut out = Metrics::new();
        out.set("losses/critic", m.critic as f64)
            .set("losses/actor", m.actor as f64)
            .set("losses/alpha", m.alpha_loss as f64)
            .set("charts/alpha", m.alpha as f64)
            .set("charts/entropy", -m.logp_mean as f64)
            .set("charts/q_mean", m.q_mean as f64)
            .set("charts/updates", update as f64);
        out
    }

    /// Overwrites the critics and the target critics with flat vectors in
    /// the layout of [`critic_blocks`](Self::critic_blocks). Their Adam
    /// moments are kept. Wrong lengths or non-finite values are errors and
    /// change nothing.
    #[doc(hidden)]
    pub fn set_critics_flat(&mut self, critic: &[f32], target: &[f32]) -> Result<(), RlError> {
        overwrite([
            ("critic flat vector", &mut self.core.critic, critic),
            ("target critic flat vector", &mut self.target, target),
        ])
    }

    /// The losses and gradients of one step on `batch` with the
    /// reparameterisation noise `noise` (`ε` for the actor on `s`, `[b, a]`,
    /// then `ε'` on `s'`), computed by this learner's engine through the same
    /// batch preparation and calls as [`update`](Self::update), with the actor
    /// loss taken against the critics as they are (no step in between).
    /// Changes no parameter, optimiser or count. `batch.size` must be the
    /// configured `batch_size`; wrong lengths or non-finite values are errors.
    #[doc(hidden)]
    pub fn probe(&mut self, batch: &Batch, noise: &[f32]) -> Result<Probe, RlError> {
        self.core.not_poisoned()?;
        let bs = self.config.batch_size;
        let noise_len = 2 * bs * self.core.act_dim();
        self.core
            .set_probe_batch(batch, noise, noise_len, bs, self.config.gamma)?;
        let alpha = self.log_alpha.exp();
        let c = self.critic_grads(alpha)?;
        let actor_loss = self.actor_grads(alpha)?;
        let (alpha_loss, log_alpha_grad) = self.alpha_loss(c.logp_mean);
        Ok(Probe {
            critic_loss: c.loss,
            actor_loss,
            alpha_loss,
            log_alpha_grad,
            logp_mean: c.logp_mean,
            q_mean: c.q_mean,
            critic_grad: self.core.g_critic.clone(),
            actor_grad: self.core.g_actor.clone(),
        })
    }

    /// Everything needed to continue training bit-exactly: config, shapes,
    /// bounds, all networks and targets, Adam moments and step counts,
    /// `log α` and its optimiser, the update count. Refused once poisoned.
    pub fn save_state(&self) -> Result<Vec<u8>, RlError> {
        let c = &self.core;
        let mut w = c.save_header(MAGIC, "SAC", &self.config)?;
        w.f32s(&[self.log_alpha, self.alpha_opt.m, self.alpha_opt.v]);
        w.u64(self.alpha_opt.t);
        w.networks(
            &[&c.actor, &c.critic, &self.target],
            &[&c.actor_opt, &c.critic_opt],
        );
        Ok(w.buf)
    }

    /// Inverse of [`save_state`](Self::save_state).
    pub fn load_state(bytes: &[u8]) -> Result<Self, RlError> {
        let mut r = Reader::new(bytes, MAGIC, "SAC")?;
        let mut sac = load_header(&mut r, Sac::new, |s: &mut Sac| &mut s.core)?;
        let la = r.f32s_exact(3, "log_alpha")?;
        (sac.log_alpha, sac.alpha_opt.m, sac.alpha_opt.v) = (la[0], la[1], la[2]);
        sac.alpha_opt.t = r.u64()?;
        let c = &mut sac.core;
        r.networks(
            &mut [
                ("actor", &mut c.actor),
                ("critic", &mut c.critic),
                ("target critic", &mut sac.target),
            ],
            &mut [&mut c.actor_opt, &mut c.critic_opt],
        )?;
        if !(sac.log_alpha.is_finite() && all_finite(&[sac.alpha_opt.m, sac.alpha_opt.v])) {
            return Err(r.err("log_alpha is not finite"));
        }
        Ok(sac)
    }
}

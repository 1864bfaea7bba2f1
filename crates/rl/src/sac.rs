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
use rpsa_core::rng::streams;
use rpsa_core::{Metrics, Rng, derive_rng};

use crate::RlError;
use crate::buffer::{Batch, ReplayBuffer};
use crate::codec::{Reader, Writer};
use crate::config::SacConfig;
use crate::engine::{self, GradEngine, StepBatch};
use crate::params::{AdamHp, AdamState, ParamSet, ScalarAdam, all_finite, polyak};
use crate::policy::{ActorLayout, FlatPolicy, Scratch, actor_heads, check_bounds};

const MAGIC: &[u8; 8] = b"RPSASAC1";

/// Twin critics `[s, a] → h1 → … → 1` in one [`ParamSet`] (layout:
/// [`Sac::critic_blocks`]), PyTorch's default `nn.Linear` initialisation
/// drawn from `rng`, each twin its own draw per layer, like two separate
/// `nn.Linear` modules. SAC's and TD3's critics.
pub(crate) fn twin_critics(rng: &mut Rng, in_dim: usize, hidden: &[usize]) -> ParamSet {
    let mut critic = ParamSet::new();
    let mut sizes = vec![in_dim];
    sizes.extend(hidden);
    sizes.push(1);
    for (l, w) in sizes.windows(2).enumerate() {
        let (n_in, n_out) = (w[0], w[1]);
        let mut weight = Vec::with_capacity(2 * n_in * n_out);
        let mut bias = Vec::with_capacity(2 * n_out);
        for _ in 0..2 {
            weight.extend(ParamSet::uniform(rng, n_in * n_out, n_in));
            bias.extend(ParamSet::uniform(rng, n_out, n_in));
        }
        critic.push(format!("critic.{l}.weight"), vec![2, n_in, n_out], weight);
        critic.push(format!("critic.{l}.bias"), vec![2, 1, n_out], bias);
    }
    critic
}

/// The critics' input `obs_act` (`[s, a]`, the stored environment-scale
/// actions mapped to `[-1, 1]`) and `disc` (`γ (1 − terminated)`) of `batch`.
pub(crate) fn obs_act_disc(
    batch: &Batch,
    layout: &ActorLayout,
    gamma: f64,
    obs_act: &mut Vec<f32>,
    disc: &mut Vec<f32>,
) {
    let (bs, o, a) = (batch.size, layout.obs_dim, layout.act_dim);
    obs_act.clear();
    for r in 0..bs {
        obs_act.extend_from_slice(&batch.obs[r * o..(r + 1) * o]);
        for j in 0..a {
            let (lo, hi) = (layout.act_low[j], layout.act_high[j]);
            let x = batch.actions[r * a + j] as f64;
            obs_act.push((2.0 * (x - lo) / (hi - lo) - 1.0) as f32);
        }
    }
    let gamma = gamma as f32;
    disc.clear();
    disc.extend(batch.terminated.iter().map(|&d| gamma * (1.0 - d)));
}

/// A SAC learner: actor, twin critics, target critics, temperature, optimisers.
pub struct Sac {
    config: SacConfig,
    layout: ActorLayout,
    obs_dim: usize,
    act_dim: usize,
    actor: ParamSet,
    critic: ParamSet,
    target: ParamSet,
    actor_opt: AdamState,
    critic_opt: AdamState,
    log_alpha: f32,
    alpha_opt: ScalarAdam,
    target_entropy: f32,
    updates: u64,
    poisoned: Option<String>,
    /// Computes the losses and gradients of a step (`config.engine`).
    engine: Box<dyn GradEngine>,
    // Scratch, not state.
    batch: Batch,
    scratch: Scratch,
    obs_act: Vec<f32>,
    noise: Vec<f32>,
    disc: Vec<f32>,
    g_critic: Vec<f32>,
    g_actor: Vec<f32>,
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
            .field("layout", &self.layout)
            .field("updates", &self.updates)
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
        check_bounds(act_low, act_high)?;
        let layout = ActorLayout::new(
            obs_dim,
            config.hidden.clone(),
            act_low.to_vec(),
            act_high.to_vec(),
        )?;
        let act_dim = act_low.len();

        let mut rng = derive_rng(seed, &[streams::NET_INIT, 0]);
        let mut actor = ParamSet::new();
        for b in layout.blocks() {
            // fan-in of a block: the weight's input width (biases share their weight's).
            let fan_in = if b.name.ends_with("weight") {
                b.shape[0]
            } else {
                actor.shapes.last().map(|s| s[0]).unwrap_or(1)
            };
            let data = ParamSet::uniform(&mut rng, b.len(), fan_in);
            actor.push(b.name, b.shape.to_vec(), data);
        }

        let mut rng = derive_rng(seed, &[streams::NET_INIT, 1]);
        let critic = twin_critics(&mut rng, obs_dim + act_dim, &config.hidden);
        let target = critic.clone();
        let target_entropy = config.target_entropy.unwrap_or(-(act_dim as f64)) as f32;
        let engine = engine::build(
            config.engine,
            config.batch_size,
            obs_dim,
            act_dim,
            &config.hidden,
        )?;
        Ok(Self {
            actor_opt: AdamState::new(&actor),
            critic_opt: AdamState::new(&critic),
            log_alpha: (config.init_alpha.ln()) as f32,
            alpha_opt: ScalarAdam::default(),
            target_entropy,
            updates: 0,
            poisoned: None,
            engine,
            batch: Batch::default(),
            scratch: Scratch::new(&layout),
            obs_act: Vec::new(),
            noise: Vec::new(),
            disc: Vec::new(),
            g_critic: Vec::new(),
            g_actor: Vec::new(),
            heads: (vec![0.0; act_dim], vec![0.0; act_dim]),
            config,
            layout,
            obs_dim,
            act_dim,
            actor,
            critic,
            target,
        })
    }

    pub fn config(&self) -> &SacConfig {
        &self.config
    }
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }
    /// Gradient steps taken.
    pub fn updates(&self) -> u64 {
        self.updates
    }
    /// The current entropy temperature α.
    pub fn alpha(&self) -> f64 {
        (self.log_alpha as f64).exp()
    }
    /// The actor's shapes and action bounds.
    pub fn actor_layout(&self) -> &ActorLayout {
        &self.layout
    }
    /// Length of the actor's flat vector.
    pub fn actor_dim(&self) -> usize {
        self.actor.numel()
    }

    /// The actor's parameters as one flat vector (layout: [`crate::policy`]).
    pub fn actor_flat(&self) -> Vec<f32> {
        self.actor.data.clone()
    }

    /// The actor's flat vector, borrowed.
    pub fn actor_params(&self) -> &[f32] {
        &self.actor.data
    }

    /// [`actor_flat`](Self::actor_flat) widened to `f64`.
    pub fn actor_flat_f64(&self) -> Vec<f64> {
        self.actor.data.iter().map(|&x| x as f64).collect()
    }

    /// Overwrites the actor with a flat vector. The actor's Adam moments are
    /// kept (call [`reset_actor_optimizer`](Self::reset_actor_optimizer) to
    /// clear them). Wrong length or non-finite values are errors and change nothing.
    pub fn set_actor_flat(&mut self, flat: &[f32]) -> Result<(), RlError> {
        if flat.len() != self.actor_dim() {
            return Err(RlError::Dim {
                what: "actor flat vector",
                expected: self.actor_dim(),
                got: flat.len(),
            });
        }
        if let Some(i) = flat.iter().position(|x| !x.is_finite()) {
            return Err(RlError::NonFiniteInput {
                what: "actor flat vector",
                index: i,
                value: flat[i] as f64,
            });
        }
        self.actor.data.copy_from_slice(flat);
        Ok(())
    }

    /// [`set_actor_flat`](Self::set_actor_flat) from `f64` (rounded to `f32`).
    pub fn set_actor_flat_f64(&mut self, flat: &[f64]) -> Result<(), RlError> {
        if let Some(i) = flat
            .iter()
            .position(|x| !x.is_finite() || x.abs() > f32::MAX as f64)
        {
            return Err(RlError::NonFiniteInput {
                what: "actor flat vector",
                index: i,
                value: flat[i],
            });
        }
        let v: Vec<f32> = flat.iter().map(|&x| x as f32).collect();
        self.set_actor_flat(&v)
    }

    /// Clears the actor's Adam moments and step count.
    pub fn reset_actor_optimizer(&mut self) {
        self.actor_opt = AdamState::new(&self.actor);
    }

    /// The current deterministic policy as a standalone [`FlatPolicy`].
    pub fn flat_policy(&self) -> Result<FlatPolicy, RlError> {
        FlatPolicy::new(self.layout.clone(), &self.actor.data)
    }

    fn check_obs(&self, obs: &[f64]) -> Result<(), RlError> {
        if obs.len() != self.obs_dim {
            return Err(RlError::Dim {
                what: "observation",
                expected: self.obs_dim,
                got: obs.len(),
            });
        }
        if let Some(i) = obs.iter().position(|x| !x.is_finite()) {
            return Err(RlError::NonFiniteInput {
                what: "observation",
                index: i,
                value: obs[i],
            });
        }
        Ok(())
    }

    /// A stochastic action `tanh(μ + σε)`, `ε ~ N(0, I)` from `rng`
    /// (`act_dim` normal draws), rescaled to the action bounds.
    pub fn act(&mut self, obs: &[f64], rng: &mut Rng) -> Result<Vec<f64>, RlError> {
        self.check_obs(obs)?;
        let (mean, log_std) = &mut self.heads;
        actor_heads(
            &self.layout,
            &self.actor.data,
            obs,
            &mut self.scratch,
            mean,
            log_std,
        );
        let (lo, hi) = (
            self.config.log_std_min as f32,
            self.config.log_std_max as f32,
        );
        let mut out = vec![0.0; self.act_dim];
        for j in 0..self.act_dim {
            let e: f32 = StandardNormal.sample(rng);
            let u = mean[j] + log_std[j].clamp(lo, hi).exp() * e;
            let t = (u as f64).tanh();
            out[j] = self.layout.act_low[j]
                + 0.5 * (t + 1.0) * (self.layout.act_high[j] - self.layout.act_low[j]);
        }
        Ok(out)
    }

    /// The deterministic action `tanh(μ(s))`, rescaled to the action bounds.
    pub fn act_deterministic(&self, obs: &[f64]) -> Result<Vec<f64>, RlError> {
        self.check_obs(obs)?;
        let mut out = vec![0.0; self.act_dim];
        let mut scratch = Scratch::new(&self.layout);
        crate::policy::actor_deterministic(
            &self.layout,
            &self.actor.data,
            obs,
            &mut out,
            &mut scratch,
        );
        Ok(out)
    }

    fn hp(&self, lr: f64) -> AdamHp {
        AdamHp {
            lr,
            beta1: self.config.adam_beta1,
            beta2: self.config.adam_beta2,
            eps: self.config.adam_eps,
            flush_subnormal: self.engine.flush_subnormal(),
        }
    }

    fn poison(&mut self, e: RlError) -> RlError {
        self.poisoned = Some(e.to_string());
        e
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
        if let Some(p) = &self.poisoned {
            return Err(RlError::Poisoned(p.clone()));
        }
        if buffer.obs_dim() != self.obs_dim || buffer.act_dim() != self.act_dim {
            return Err(RlError::Dim {
                what: "replay buffer obs_dim + act_dim",
                expected: self.obs_dim + self.act_dim,
                got: buffer.obs_dim() + buffer.act_dim(),
            });
        }
        let update = self.updates + 1;
        let (bs, a) = (self.config.batch_size, self.act_dim);
        buffer.sample_into(bs, rng, &mut self.batch)?;
        self.noise.clear();
        for _ in 0..2 * bs * a {
            self.noise.push(StandardNormal.sample(rng));
        }
        self.prepare_batch();
        let alpha = self.log_alpha.exp();
        let bounds = self.ls_bounds();
        let c = self.engine.critic_grads(
            &self.actor,
            &self.critic,
            &self.target,
            &StepBatch::new(&self.batch, &self.obs_act, &self.disc, &self.noise),
            alpha,
            bounds,
            &mut self.g_critic,
        )?;
        let (new_log_alpha, alpha_opt, alpha_loss) = self.temperature(c.logp_mean, update)?;
        self.commit_critic(c.loss, (new_log_alpha, alpha_opt), update)?;
        let actor_loss = self.engine.actor_grads(
            &self.actor,
            &self.critic,
            &StepBatch::new(&self.batch, &self.obs_act, &self.disc, &self.noise),
            alpha,
            bounds,
            &mut self.g_actor,
        );
        let actor_loss = match actor_loss {
            Ok(l) => l,
            // After the critic step: an error here leaves a half-done update.
            Err(e) => return Err(self.poison(e)),
        };
        self.commit_actor(actor_loss, update)?;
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

    /// `obs_act` (`[s, a]`, the stored env-scale actions mapped to `[-1, 1]`
    /// for the critics) and `disc` (`γ (1 − terminated)`) from `self.batch`.
    fn prepare_batch(&mut self) {
        obs_act_disc(
            &self.batch,
            &self.layout,
            self.config.gamma,
            &mut self.obs_act,
            &mut self.disc,
        );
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
            alpha_opt.step(self.log_alpha, grad, self.hp(self.config.alpha_lr))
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

    /// Checks the critic loss and `self.g_critic`, then commits the
    /// temperature and critic steps. An error before the commit changes nothing.
    fn commit_critic(
        &mut self,
        loss: f32,
        (new_log_alpha, alpha_opt): (f32, ScalarAdam),
        update: u64,
    ) -> Result<(), RlError> {
        if !loss.is_finite() {
            return Err(RlError::NonFiniteLoss {
                loss: "critic",
                value: loss as f64,
                update,
            });
        }
        if let Some(k) = self.critic.first_non_finite(&self.g_critic) {
            return Err(RlError::NonFiniteGradient {
                network: "critic",
                tensor: self.critic.names[k].clone(),
                update,
            });
        }
        self.log_alpha = new_log_alpha;
        self.alpha_opt = alpha_opt;
        let hp = self.hp(self.config.critic_lr);
        if let Some(k) = self.critic_opt.step(&mut self.critic, &self.g_critic, hp) {
            let e = RlError::NonFiniteParameter {
                network: "critic",
                tensor: self.critic.names[k].clone(),
                update,
            };
            return Err(self.poison(e));
        }
        Ok(())
    }

    /// Checks the actor loss and `self.g_actor`, then takes the actor step.
    /// Runs after the critic step, so any error poisons the agent.
    fn commit_actor(&mut self, loss: f32, update: u64) -> Result<(), RlError> {
        if !loss.is_finite() {
            let e = RlError::NonFiniteLoss {
                loss: "actor",
                value: loss as f64,
                update,
            };
            return Err(self.poison(e));
        }
        if let Some(k) = self.actor.first_non_finite(&self.g_actor) {
            let e = RlError::NonFiniteGradient {
                network: "actor",
                tensor: self.actor.names[k].clone(),
                update,
            };
            return Err(self.poison(e));
        }
        let hp = self.hp(self.config.actor_lr);
        if let Some(k) = self.actor_opt.step(&mut self.actor, &self.g_actor, hp) {
            let e = RlError::NonFiniteParameter {
                network: "actor",
                tensor: self.actor.names[k].clone(),
                update,
            };
            return Err(self.poison(e));
        }
        Ok(())
    }

    /// Target update (eq. 9), the update count, the metrics.
    fn finish(&mut self, update: u64, m: StepMetrics) -> Metrics {
        if update.is_multiple_of(self.config.target_update_interval as u64) {
            polyak(&mut self.target, &self.critic, self.config.tau);
        }
        self.updates = update;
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

    /// The names and shapes of the critics' tensors, in the order of their
    /// flat vector: per layer `l`, `critic.{l}.weight` `[2, n_in, n_out]`
    /// (twin `k`'s `[n_in, n_out]` block at `k · n_in · n_out`, `y = x·W + b`)
    /// and `critic.{l}.bias` `[2, 1, n_out]`; the input is `[s, a]` with `a`
    /// in `[-1, 1]`. The target critics have the same layout.
    #[doc(hidden)]
    pub fn critic_blocks(&self) -> Vec<(String, Vec<usize>)> {
        self.critic
            .names
            .iter()
            .cloned()
            .zip(self.critic.shapes.iter().cloned())
            .collect()
    }

    /// Overwrites the critics and the target critics with flat vectors in
    /// the layout of [`critic_blocks`](Self::critic_blocks). Their Adam
    /// moments are kept. Wrong lengths or non-finite values are errors and
    /// change nothing.
    #[doc(hidden)]
    pub fn set_critics_flat(&mut self, critic: &[f32], target: &[f32]) -> Result<(), RlError> {
        for (what, v) in [
            ("critic flat vector", critic),
            ("target critic flat vector", target),
        ] {
            if v.len() != self.critic.numel() {
                return Err(RlError::Dim {
                    what,
                    expected: self.critic.numel(),
                    got: v.len(),
                });
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(RlError::NonFiniteInput {
                    what,
                    index: i,
                    value: v[i] as f64,
                });
            }
        }
        self.critic.data.copy_from_slice(critic);
        self.target.data.copy_from_slice(target);
        Ok(())
    }

    /// The losses and gradients of one step on `batch` with the
    /// reparameterisation noise `noise` (`ε` for the actor on `s`, `[b, a]`,
    /// then `ε'` on `s'`), computed by this learner's engine through the same
    /// batch preparation and calls as [`update`](Self::update), with the actor
    /// loss taken against the critics as they are (no step in between).
    /// Changes no parameter, optimiser or count. `batch.size` must be the
    /// configured `batch_size`.
    #[doc(hidden)]
    pub fn probe(&mut self, batch: &Batch, noise: &[f32]) -> Result<Probe, RlError> {
        if let Some(p) = &self.poisoned {
            return Err(RlError::Poisoned(p.clone()));
        }
        let (bs, o, a) = (self.config.batch_size, self.obs_dim, self.act_dim);
        for (what, got, expected) in [
            ("probe batch size", batch.size, bs),
            ("probe batch obs", batch.obs.len(), bs * o),
            ("probe batch next_obs", batch.next_obs.len(), bs * o),
            ("probe batch actions", batch.actions.len(), bs * a),
            ("probe batch rewards", batch.rewards.len(), bs),
            ("probe batch terminated", batch.terminated.len(), bs),
            ("probe noise", noise.len(), 2 * bs * a),
        ] {
            if got != expected {
                return Err(RlError::Dim {
                    what,
                    expected,
                    got,
                });
            }
        }
        for (what, v) in [
            ("probe batch obs", &batch.obs[..]),
            ("probe batch next_obs", &batch.next_obs),
            ("probe batch actions", &batch.actions),
            ("probe batch rewards", &batch.rewards),
            ("probe batch terminated", &batch.terminated),
            ("probe noise", noise),
        ] {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(RlError::NonFiniteInput {
                    what,
                    index: i,
                    value: v[i] as f64,
                });
            }
        }
        self.batch.clone_from(batch);
        self.noise.clear();
        self.noise.extend_from_slice(noise);
        self.prepare_batch();
        let alpha = self.log_alpha.exp();
        let bounds = self.ls_bounds();
        let step = StepBatch::new(&self.batch, &self.obs_act, &self.disc, &self.noise);
        let mut critic_grad = Vec::new();
        let c = self.engine.critic_grads(
            &self.actor,
            &self.critic,
            &self.target,
            &step,
            alpha,
            bounds,
            &mut critic_grad,
        )?;
        let mut actor_grad = Vec::new();
        let actor_loss = self.engine.actor_grads(
            &self.actor,
            &self.critic,
            &step,
            alpha,
            bounds,
            &mut actor_grad,
        )?;
        let (alpha_loss, log_alpha_grad) = self.alpha_loss(c.logp_mean);
        Ok(Probe {
            critic_loss: c.loss,
            actor_loss,
            alpha_loss,
            log_alpha_grad,
            logp_mean: c.logp_mean,
            q_mean: c.q_mean,
            critic_grad,
            actor_grad,
        })
    }

    /// Everything needed to continue training bit-exactly: config, shapes,
    /// bounds, all networks and targets, Adam moments and step counts,
    /// `log α` and its optimiser, the update count. Refused once poisoned.
    pub fn save_state(&self) -> Result<Vec<u8>, RlError> {
        if let Some(p) = &self.poisoned {
            return Err(RlError::Poisoned(p.clone()));
        }
        let mut w = Writer::new(MAGIC);
        w.str(
            &serde_json::to_string(&self.config).map_err(|e| RlError::Checkpoint {
                what: "SAC",
                reason: e.to_string(),
            })?,
        );
        w.u64(self.obs_dim as u64);
        w.f64s(&self.layout.act_low);
        w.f64s(&self.layout.act_high);
        w.u64(self.updates);
        w.f32s(&[self.log_alpha, self.alpha_opt.m, self.alpha_opt.v]);
        w.u64(self.alpha_opt.t);
        for p in [&self.actor, &self.critic, &self.target] {
            w.f32s(&p.data);
        }
        for s in [&self.actor_opt, &self.critic_opt] {
            w.u64(s.t);
            w.f32s(&s.m);
            w.f32s(&s.v);
        }
        Ok(w.buf)
    }

    /// Inverse of [`save_state`](Self::save_state).
    pub fn load_state(bytes: &[u8]) -> Result<Self, RlError> {
        let mut r = Reader::new(bytes, MAGIC, "SAC")?;
        let config: SacConfig =
            serde_json::from_str(&r.str()?).map_err(|e| r.err(format!("config: {e}")))?;
        let obs_dim = r.usize()?;
        let (low, high) = (r.f64s()?, r.f64s()?);
        let mut sac =
            Sac::new(config, obs_dim, &low, &high, 0).map_err(|e| r.err(e.to_string()))?;
        sac.updates = r.u64()?;
        let la = r.f32s_exact(3, "log_alpha")?;
        (sac.log_alpha, sac.alpha_opt.m, sac.alpha_opt.v) = (la[0], la[1], la[2]);
        sac.alpha_opt.t = r.u64()?;
        for (p, name) in [
            (&mut sac.actor, "actor"),
            (&mut sac.critic, "critic"),
            (&mut sac.target, "target critic"),
        ] {
            p.data = r.f32s_exact(p.data.len(), name)?;
        }
        for s in [&mut sac.actor_opt, &mut sac.critic_opt] {
            s.t = r.u64()?;
            s.m = r.f32s_exact(s.m.len(), "adam first moment")?;
            s.v = r.f32s_exact(s.v.len(), "adam second moment")?;
        }
        r.finish()?;
        for (net, p) in [
            ("actor", &sac.actor),
            ("critic", &sac.critic),
            ("target critic", &sac.target),
        ] {
            if let Some(k) = p.first_non_finite(&p.data) {
                return Err(r.err(format!("{net} parameter `{}` is not finite", p.names[k])));
            }
        }
        if !(sac.log_alpha.is_finite() && all_finite(&[sac.alpha_opt.m, sac.alpha_opt.v])) {
            return Err(r.err("log_alpha is not finite"));
        }
        Ok(sac)
    }
}

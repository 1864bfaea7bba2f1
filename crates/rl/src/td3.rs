//! TD3, Twin Delayed DDPG (Fujimoto, van Hoof & Meger 2018, "Addressing
//! Function Approximation Error in Actor-Critic Methods"): a deterministic
//! tanh actor, twin critics whose minimum forms the target (clipped double
//! Q-learning), target policy smoothing, and actor and target updates every
//! `policy_delay` critic steps.
//!
//! One update follows Stable-Baselines3's `TD3.train` (stable_baselines3/
//! td3/td3.py), line for line:
//! 1. sample a batch (`batch_size` index draws), then the target policy
//!    noise `ε ~ N(0, σ̃²)` clipped at `±c` (`batch_size · act_dim` normal
//!    draws, always, whether or not the actor steps);
//! 2. `y = r + γ(1 − d) min_k Q̄_k(s', clip(μ̄(s') + ε, −1, 1))`;
//! 3. critic loss `Σ_k mean_b (Q_k(s, a) − y)²` (SB3's sum of the two MSEs,
//!    no ½), one Adam step;
//! 4. every `policy_delay`-th update: actor loss `−mean_b Q_1(s, μ(s))`
//!    against the stepped critics (the first critic only), one Adam step,
//!    then the Polyak update of the target critics and the target actor.
//!
//! The actor is the trunk and mean head of [`crate::policy`]'s layout with
//! no log-std head: its flat vector is the [`ActorLayout::deterministic_dim`]
//! prefix, the same space the ES searches for SAC, so a [`FlatPolicy`] of
//! it is the deterministic policy `tanh(μ(s))` rescaled to the bounds.
//! Actions are stored at environment scale and mapped to `[-1, 1]` for the
//! networks, as SB3's `scale_action` does.
//!
//! Exploration (SB3's `_sample_action` with the RL Zoo's `NormalActionNoise`):
//! `clip(tanh μ(s) + σ ε, −1, 1)`, `ε ~ N(0, I)`, rescaled; `σ` is
//! `action_noise` (SB3 has no noise by default; the Zoo's MuJoCo setting is
//! 0.1).
//!
//! The gradient step is written out over preallocated buffers on the
//! kernels of [`crate::nn`] (the twin critics on two threads when the pool
//! has them), checked against central differences here and against
//! PyTorch running SB3's own TD3 code (`crates/rl/tests/td3_torch_reference.rs`).

// The element-wise loops walk several arrays by one index.
#![allow(clippy::needless_range_loop)]

use rand_distr::{Distribution, StandardNormal};
use rpsa_core::rng::streams;
use rpsa_core::{Metrics, Rng, derive_rng};
use serde::{Deserialize, Serialize};

use crate::RlError;
use crate::buffer::{Batch, ReplayBuffer};
use crate::codec::{Reader, Writer};
use crate::nn::{
    Dims, Twin, back_input, back_weights, both, concat, critic_regression, linear, par, relu_mask,
    scatter_twin_grads, trunk_backward, trunk_forward,
};
use crate::params::{AdamHp, AdamState, ParamSet, polyak};
use crate::policy::{ActorLayout, FlatPolicy, Scratch, actor_mean, check_bounds};

const MAGIC: &[u8; 8] = b"RPSATD31";

/// TD3 hyperparameters. `Default` is [`Td3Config::sb3_zoo`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Td3Config {
    /// Hidden layer widths of the actor and of each critic (ReLU between layers).
    pub hidden: Vec<usize>,
    /// Adam learning rate of the actor.
    pub actor_lr: f64,
    /// Adam learning rate of the twin critics.
    pub critic_lr: f64,
    /// Transitions per gradient step.
    pub batch_size: usize,
    /// Replay buffer capacity (transitions); the oldest are overwritten.
    pub buffer_size: usize,
    /// Discount factor γ.
    pub gamma: f64,
    /// Polyak coefficient τ: `target ← (1 − τ) target + τ online`.
    pub tau: f64,
    /// Environment steps with uniformly random actions before the first gradient step.
    pub learning_starts: usize,
    /// Environment steps between rounds of gradient steps.
    pub train_freq: usize,
    /// Gradient steps per round.
    pub gradient_steps: usize,
    /// Critic steps per actor step (and per target update).
    pub policy_delay: usize,
    /// Standard deviation σ̃ of the target policy smoothing noise.
    pub target_policy_noise: f64,
    /// The smoothing noise is clipped to `[−c, c]`.
    pub target_noise_clip: f64,
    /// Standard deviation of the Gaussian exploration noise, in the
    /// actor's `[-1, 1]` units (0: none, SB3's default).
    pub action_noise: f64,
    /// Adam β₁.
    pub adam_beta1: f64,
    /// Adam β₂.
    pub adam_beta2: f64,
    /// Adam ε (added to the bias-corrected √v, as in PyTorch).
    pub adam_eps: f64,
}

impl Default for Td3Config {
    fn default() -> Self {
        Self::sb3_zoo()
    }
}

impl Td3Config {
    /// Stable-Baselines3 2.x `TD3` defaults (lr 1e-3, batch 256, τ 0.005,
    /// γ 0.99, buffer 1e6, learning_starts 100, one gradient step per
    /// environment step, policy delay 2, target noise 0.2 clipped at 0.5),
    /// 256-256 networks (Fujimoto's published code since 2019; SB3's own
    /// default is 400-300), and the RL Zoo's Gaussian exploration noise
    /// σ = 0.1 for MuJoCo (SB3 has none by default).
    pub fn sb3_zoo() -> Self {
        Self {
            hidden: vec![256, 256],
            actor_lr: 1e-3,
            critic_lr: 1e-3,
            batch_size: 256,
            buffer_size: 1_000_000,
            gamma: 0.99,
            tau: 0.005,
            learning_starts: 100,
            train_freq: 1,
            gradient_steps: 1,
            policy_delay: 2,
            target_policy_noise: 0.2,
            target_noise_clip: 0.5,
            action_noise: 0.1,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
        }
    }

    /// Checks every field; the error names the field and its allowed range.
    pub fn validate(&self) -> Result<(), RlError> {
        fn err(
            field: &'static str,
            value: impl std::fmt::Display,
            allowed: &'static str,
        ) -> Result<(), RlError> {
            Err(RlError::Config {
                learner: "TD3",
                field,
                value: value.to_string(),
                allowed,
            })
        }
        if self.hidden.is_empty() || self.hidden.iter().any(|&h| h == 0 || h > 1 << 16) {
            return err(
                "hidden",
                format!("{:?}", self.hidden),
                "one or more widths in 1..=65536",
            );
        }
        for (field, v) in [("actor_lr", self.actor_lr), ("critic_lr", self.critic_lr)] {
            if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                return err(field, v, "(0, 1]");
            }
        }
        if self.batch_size == 0 || self.batch_size > 1 << 20 {
            return err("batch_size", self.batch_size, "1..=1048576");
        }
        if self.buffer_size == 0 || self.buffer_size > 1 << 31 {
            return err("buffer_size", self.buffer_size, "1..=2^31");
        }
        if !(self.gamma.is_finite() && (0.0..=1.0).contains(&self.gamma)) {
            return err("gamma", self.gamma, "[0, 1]");
        }
        if !(self.tau.is_finite() && self.tau > 0.0 && self.tau <= 1.0) {
            return err("tau", self.tau, "(0, 1]");
        }
        if self.train_freq == 0 {
            return err("train_freq", self.train_freq, ">= 1");
        }
        if self.policy_delay == 0 || self.policy_delay > 1_000_000 {
            return err("policy_delay", self.policy_delay, "1..=1000000");
        }
        for (field, v) in [
            ("target_policy_noise", self.target_policy_noise),
            ("target_noise_clip", self.target_noise_clip),
            ("action_noise", self.action_noise),
        ] {
            if !(v.is_finite() && (0.0..=100.0).contains(&v)) {
                return err(field, v, "a finite number in [0, 100]");
            }
        }
        for (field, v) in [
            ("adam_beta1", self.adam_beta1),
            ("adam_beta2", self.adam_beta2),
        ] {
            if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                return err(field, v, "[0, 1)");
            }
        }
        if !(self.adam_eps.is_finite() && self.adam_eps > 0.0) {
            return err("adam_eps", self.adam_eps, "finite and > 0");
        }
        Ok(())
    }
}

/// Losses and gradients of one batch from the current networks, nothing
/// stepped ([`Td3::probe`]); a check against an outside reference, not for
/// training.
#[doc(hidden)]
#[derive(Debug, Clone, PartialEq)]
pub struct Td3Probe {
    /// `Σ_k mean (Q_k(s, a) − y)²`
    pub critic_loss: f32,
    /// `−mean Q_1(s, μ(s))`, against the unstepped critics.
    pub actor_loss: f32,
    /// Mean of both critics' `Q(s, a)`.
    pub q_mean: f32,
    /// In the critics' layout ([`Td3::critic_blocks`]).
    pub critic_grad: Vec<f32>,
    /// In the actor's flat layout.
    pub actor_grad: Vec<f32>,
}

/// A TD3 learner: actor, target actor, twin critics, target critics, optimisers.
pub struct Td3 {
    config: Td3Config,
    layout: ActorLayout,
    obs_dim: usize,
    act_dim: usize,
    actor: ParamSet,
    actor_target: ParamSet,
    critic: ParamSet,
    critic_target: ParamSet,
    actor_opt: AdamState,
    critic_opt: AdamState,
    updates: u64,
    /// The actor loss of the last actor step (reported by every update).
    last_actor_loss: f32,
    poisoned: Option<String>,
    engine: Engine,
    // Scratch, not state.
    batch: Batch,
    scratch: Scratch,
    obs_act: Vec<f32>,
    noise: Vec<f32>,
    disc: Vec<f32>,
    g_critic: Vec<f32>,
    g_actor: Vec<f32>,
    mean: Vec<f32>,
}

impl std::fmt::Debug for Td3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Td3")
            .field("layout", &self.layout)
            .field("updates", &self.updates)
            .finish_non_exhaustive()
    }
}

/// The actor's parameter tensors: the trunk and the mean head of `layout`.
fn actor_blocks(layout: &ActorLayout) -> Vec<crate::policy::Block> {
    let n = 2 * layout.hidden.len() + 2;
    layout.blocks().into_iter().take(n).collect()
}

impl Td3 {
    /// A fresh learner. Weights are drawn (PyTorch's default `nn.Linear`
    /// initialisation) from the streams `(seed, NET_INIT, 0)` (actor) and
    /// `(seed, NET_INIT, 1)` (critics), as SAC's are; the targets start as
    /// copies.
    pub fn new(
        config: Td3Config,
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
        for b in actor_blocks(&layout) {
            let fan_in = if b.name.ends_with("weight") {
                b.shape[0]
            } else {
                actor.shapes.last().map(|s| s[0]).unwrap_or(1)
            };
            let data = ParamSet::uniform(&mut rng, b.len(), fan_in);
            actor.push(b.name, b.shape.to_vec(), data);
        }
        let mut rng = derive_rng(seed, &[streams::NET_INIT, 1]);
        let critic = crate::sac::twin_critics(&mut rng, obs_dim + act_dim, &config.hidden);
        let engine = Engine::new(config.batch_size, obs_dim, act_dim, &config.hidden);
        Ok(Self {
            actor_opt: AdamState::new(&actor),
            critic_opt: AdamState::new(&critic),
            actor_target: actor.clone(),
            critic_target: critic.clone(),
            updates: 0,
            last_actor_loss: 0.0,
            poisoned: None,
            engine,
            batch: Batch::default(),
            scratch: Scratch::new(&layout),
            obs_act: Vec::new(),
            noise: Vec::new(),
            disc: Vec::new(),
            g_critic: vec![0.0; critic.numel()],
            g_actor: vec![0.0; actor.numel()],
            mean: vec![0.0; act_dim],
            config,
            layout,
            obs_dim,
            act_dim,
            actor,
            critic,
        })
    }

    pub fn config(&self) -> &Td3Config {
        &self.config
    }
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }
    /// Gradient steps taken (critic steps; the actor steps every `policy_delay`).
    pub fn updates(&self) -> u64 {
        self.updates
    }
    /// The actor's shapes and action bounds (its flat vector is the
    /// layout's deterministic prefix).
    pub fn actor_layout(&self) -> &ActorLayout {
        &self.layout
    }
    /// Length of the actor's flat vector.
    pub fn actor_dim(&self) -> usize {
        self.actor.numel()
    }
    /// The actor's flat vector, borrowed.
    pub fn actor_params(&self) -> &[f32] {
        &self.actor.data
    }

    /// Overwrites the actor (not its target) with a flat vector. Wrong
    /// length or non-finite values are errors and change nothing.
    pub fn set_actor_flat(&mut self, flat: &[f32]) -> Result<(), RlError> {
        check_flat("actor flat vector", flat, self.actor.numel())?;
        self.actor.data.copy_from_slice(flat);
        Ok(())
    }

    /// Clears the actor's Adam moments and step count.
    pub fn reset_actor_optimizer(&mut self) {
        self.actor_opt = AdamState::new(&self.actor);
    }

    /// The deterministic policy as a standalone [`FlatPolicy`].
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

    /// The exploration action `clip(tanh μ(s) + σ ε, −1, 1)` rescaled to the
    /// bounds, `ε ~ N(0, I)` from `rng` (`act_dim` normal draws, also when
    /// `σ = 0`).
    pub fn act(&mut self, obs: &[f64], rng: &mut Rng) -> Result<Vec<f64>, RlError> {
        self.check_obs(obs)?;
        actor_mean(
            &self.layout,
            &self.actor.data,
            obs,
            &mut self.scratch,
            &mut self.mean,
        );
        let sigma = self.config.action_noise;
        let mut out = vec![0.0; self.act_dim];
        for j in 0..self.act_dim {
            let e: f64 = StandardNormal.sample(rng);
            let t = ((self.mean[j] as f64).tanh() + sigma * e).clamp(-1.0, 1.0);
            let (lo, hi) = (self.layout.act_low[j], self.layout.act_high[j]);
            out[j] = lo + 0.5 * (t + 1.0) * (hi - lo);
        }
        Ok(out)
    }

    /// The deterministic action `tanh(μ(s))`, rescaled to the bounds.
    pub fn act_deterministic(&self, obs: &[f64]) -> Result<Vec<f64>, RlError> {
        self.check_obs(obs)?;
        let mut out = vec![0.0; self.act_dim];
        self.flat_policy()?.act(obs, &mut out)?;
        Ok(out)
    }

    fn hp(&self, lr: f64) -> AdamHp {
        AdamHp {
            lr,
            beta1: self.config.adam_beta1,
            beta2: self.config.adam_beta2,
            eps: self.config.adam_eps,
            flush_subnormal: true,
        }
    }

    fn poison(&mut self, e: RlError) -> RlError {
        self.poisoned = Some(e.to_string());
        e
    }

    /// `obs_act` (`[s, a]` with `a` mapped to `[-1, 1]`) and `disc`
    /// (`γ (1 − terminated)`) from `self.batch`.
    fn prepare_batch(&mut self) {
        crate::sac::obs_act_disc(
            &self.batch,
            &self.layout,
            self.config.gamma,
            &mut self.obs_act,
            &mut self.disc,
        );
    }

    /// One gradient step (see the module docs for its order) on a batch
    /// sampled from `buffer` with `rng`.
    ///
    /// Metrics: `losses/critic` (Σ_k mean (Q_k − y)²), `losses/actor` (−mean
    /// Q_1(s, μ(s)) of the last actor step, 0 before the first),
    /// `charts/q_mean` (mean of both critics' Q(s, a) on the batch),
    /// `charts/updates`.
    ///
    /// A non-finite loss or gradient is an error naming it and the update;
    /// found before the critic step it changes nothing, after it the agent
    /// is poisoned and [`save_state`](Self::save_state) refuses.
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
        let (loss, q_mean) = self.critic_step(buffer, rng, update)?;
        if update.is_multiple_of(self.config.policy_delay as u64) {
            let al = self.engine.actor_half(
                &self.actor,
                &self.critic,
                &self.batch.obs,
                &mut self.g_actor,
            );
            self.commit_actor(al, update)?;
            polyak(&mut self.critic_target, &self.critic, self.config.tau);
            polyak(&mut self.actor_target, &self.actor, self.config.tau);
        }
        self.updates = update;
        let mut out = Metrics::new();
        out.set("losses/critic", loss as f64)
            .set("losses/actor", self.last_actor_loss as f64)
            .set("charts/q_mean", q_mean as f64)
            .set("charts/updates", update as f64);
        Ok(out)
    }

    /// CEM-RL's training of one population member (Pourchot & Sigaud 2019,
    /// Algorithm 1; `es_grad.py`): the actor and the target actor become
    /// `x` (the actor's flat vector) with fresh Adam moments, the shared
    /// critic takes `critic_steps` TD3 critic steps against it (each
    /// followed by the Polyak update of the target critics), then the actor
    /// `actor_steps` steps on `−mean Q_1(s, μ(s))` (each followed by the
    /// Polyak update of the target actor). Returns the trained actor and the
    /// mean losses (`losses/critic`, `losses/actor`).
    ///
    /// Draws from `rng`: per critic step a batch and its smoothing noise
    /// (as [`update`](Self::update)), per actor step a batch.
    pub fn train_member(
        &mut self,
        x: &[f32],
        critic_steps: usize,
        actor_steps: usize,
        buffer: &ReplayBuffer,
        rng: &mut Rng,
    ) -> Result<(Vec<f32>, Metrics), RlError> {
        if let Some(p) = &self.poisoned {
            return Err(RlError::Poisoned(p.clone()));
        }
        check_flat("population member", x, self.actor.numel())?;
        self.actor.data.copy_from_slice(x);
        self.actor_target.data.copy_from_slice(x);
        self.reset_actor_optimizer();
        let (mut closs, mut aloss) = (0.0f64, 0.0f64);
        for _ in 0..critic_steps {
            let update = self.updates + 1;
            closs += self.critic_step(buffer, rng, update)?.0 as f64;
            polyak(&mut self.critic_target, &self.critic, self.config.tau);
            self.updates = update;
        }
        for _ in 0..actor_steps {
            buffer.sample_into(self.config.batch_size, rng, &mut self.batch)?;
            let al = self.engine.actor_half(
                &self.actor,
                &self.critic,
                &self.batch.obs,
                &mut self.g_actor,
            );
            self.commit_actor(al, self.updates)?;
            polyak(&mut self.actor_target, &self.actor, self.config.tau);
            aloss += al as f64;
        }
        let mut m = Metrics::new();
        if critic_steps > 0 {
            m.set("losses/critic", closs / critic_steps as f64);
        }
        if actor_steps > 0 {
            m.set("losses/actor", aloss / actor_steps as f64);
        }
        Ok((self.actor.data.clone(), m))
    }

    /// One critic step (the first half of [`update`](Self::update)): a batch
    /// and its smoothing noise from `rng`, the target from the target actor
    /// and target critics, one Adam step. Returns the loss and the mean Q.
    fn critic_step(
        &mut self,
        buffer: &ReplayBuffer,
        rng: &mut Rng,
        update: u64,
    ) -> Result<(f32, f32), RlError> {
        let (bs, a) = (self.config.batch_size, self.act_dim);
        buffer.sample_into(bs, rng, &mut self.batch)?;
        let (sd, clip) = (
            self.config.target_policy_noise as f32,
            self.config.target_noise_clip as f32,
        );
        self.noise.clear();
        for _ in 0..bs * a {
            let e: f32 = StandardNormal.sample(rng);
            self.noise.push((e * sd).clamp(-clip, clip));
        }
        self.prepare_batch();
        let (loss, q_mean) = self.engine.critic_half(
            &self.actor_target,
            &self.critic,
            &self.critic_target,
            &self.batch,
            &self.obs_act,
            &self.disc,
            &self.noise,
            &mut self.g_critic,
        );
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
        let hp = self.hp(self.config.critic_lr);
        if let Some(k) = self.critic_opt.step(&mut self.critic, &self.g_critic, hp) {
            let e = RlError::NonFiniteParameter {
                network: "critic",
                tensor: self.critic.names[k].clone(),
                update,
            };
            return Err(self.poison(e));
        }
        Ok((loss, q_mean))
    }

    /// Checks the actor loss and gradient, then takes the actor step. Runs
    /// after the critic step, so any error poisons the agent.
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
        self.last_actor_loss = loss;
        Ok(())
    }

    /// The names and shapes of the critics' tensors (SAC's twin layout,
    /// [`crate::Sac::critic_blocks`]).
    #[doc(hidden)]
    pub fn critic_blocks(&self) -> Vec<(String, Vec<usize>)> {
        self.critic
            .names
            .iter()
            .cloned()
            .zip(self.critic.shapes.iter().cloned())
            .collect()
    }

    /// Overwrites the networks: the actor, the target actor, the critics and
    /// the target critics (flat vectors in their layouts). Their Adam
    /// moments are kept. Wrong lengths or non-finite values change nothing.
    #[doc(hidden)]
    pub fn set_networks_flat(
        &mut self,
        actor: &[f32],
        actor_target: &[f32],
        critic: &[f32],
        critic_target: &[f32],
    ) -> Result<(), RlError> {
        let (na, nc) = (self.actor.numel(), self.critic.numel());
        check_flat("actor flat vector", actor, na)?;
        check_flat("target actor flat vector", actor_target, na)?;
        check_flat("critic flat vector", critic, nc)?;
        check_flat("target critic flat vector", critic_target, nc)?;
        self.actor.data.copy_from_slice(actor);
        self.actor_target.data.copy_from_slice(actor_target);
        self.critic.data.copy_from_slice(critic);
        self.critic_target.data.copy_from_slice(critic_target);
        Ok(())
    }

    /// The losses and gradients of one step on `batch` with the target
    /// smoothing noise `noise` (`[b, a]`, already scaled and clipped), by
    /// the same batch preparation and passes as [`update`](Self::update),
    /// the actor loss against the critics as they are. Changes nothing.
    #[doc(hidden)]
    pub fn probe(&mut self, batch: &Batch, noise: &[f32]) -> Result<Td3Probe, RlError> {
        let (bs, o, a) = (self.config.batch_size, self.obs_dim, self.act_dim);
        for (what, got, expected) in [
            ("probe batch size", batch.size, bs),
            ("probe batch obs", batch.obs.len(), bs * o),
            ("probe batch next_obs", batch.next_obs.len(), bs * o),
            ("probe batch actions", batch.actions.len(), bs * a),
            ("probe batch rewards", batch.rewards.len(), bs),
            ("probe batch terminated", batch.terminated.len(), bs),
            ("probe noise", noise.len(), bs * a),
        ] {
            if got != expected {
                return Err(RlError::Dim {
                    what,
                    expected,
                    got,
                });
            }
        }
        self.batch.clone_from(batch);
        self.noise.clear();
        self.noise.extend_from_slice(noise);
        self.prepare_batch();
        let mut critic_grad = vec![0.0; self.critic.numel()];
        let (critic_loss, q_mean) = self.engine.critic_half(
            &self.actor_target,
            &self.critic,
            &self.critic_target,
            &self.batch,
            &self.obs_act,
            &self.disc,
            &self.noise,
            &mut critic_grad,
        );
        let mut actor_grad = vec![0.0; self.actor.numel()];
        let actor_loss =
            self.engine
                .actor_half(&self.actor, &self.critic, &self.batch.obs, &mut actor_grad);
        Ok(Td3Probe {
            critic_loss,
            actor_loss,
            q_mean,
            critic_grad,
            actor_grad,
        })
    }

    /// Everything needed to continue training bit-exactly: config, shapes,
    /// bounds, the networks and their targets, Adam moments and step
    /// counts, the update count. Refused once poisoned.
    pub fn save_state(&self) -> Result<Vec<u8>, RlError> {
        if let Some(p) = &self.poisoned {
            return Err(RlError::Poisoned(p.clone()));
        }
        let mut w = Writer::new(MAGIC);
        w.str(
            &serde_json::to_string(&self.config).map_err(|e| RlError::Checkpoint {
                what: "TD3",
                reason: e.to_string(),
            })?,
        );
        w.u64(self.obs_dim as u64);
        w.f64s(&self.layout.act_low);
        w.f64s(&self.layout.act_high);
        w.u64(self.updates);
        w.f32s(&[self.last_actor_loss]);
        for p in [
            &self.actor,
            &self.actor_target,
            &self.critic,
            &self.critic_target,
        ] {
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
        let mut r = Reader::new(bytes, MAGIC, "TD3")?;
        let config: Td3Config =
            serde_json::from_str(&r.str()?).map_err(|e| r.err(format!("config: {e}")))?;
        let obs_dim = r.usize()?;
        let (low, high) = (r.f64s()?, r.f64s()?);
        let mut t = Td3::new(config, obs_dim, &low, &high, 0).map_err(|e| r.err(e.to_string()))?;
        t.updates = r.u64()?;
        t.last_actor_loss = r.f32s_exact(1, "last actor loss")?[0];
        for (p, name) in [
            (&mut t.actor, "actor"),
            (&mut t.actor_target, "target actor"),
            (&mut t.critic, "critic"),
            (&mut t.critic_target, "target critic"),
        ] {
            p.data = r.f32s_exact(p.data.len(), name)?;
        }
        for s in [&mut t.actor_opt, &mut t.critic_opt] {
            s.t = r.u64()?;
            s.m = r.f32s_exact(s.m.len(), "adam first moment")?;
            s.v = r.f32s_exact(s.v.len(), "adam second moment")?;
        }
        r.finish()?;
        for (net, p) in [
            ("actor", &t.actor),
            ("target actor", &t.actor_target),
            ("critic", &t.critic),
            ("target critic", &t.critic_target),
        ] {
            if let Some(k) = p.first_non_finite(&p.data) {
                return Err(r.err(format!("{net} parameter `{}` is not finite", p.names[k])));
            }
        }
        Ok(t)
    }
}

fn check_flat(what: &'static str, v: &[f32], n: usize) -> Result<(), RlError> {
    if v.len() != n {
        return Err(RlError::Dim {
            what,
            expected: n,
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
    Ok(())
}

/// A deterministic actor pass on a batch: trunk activations, the mean head,
/// the action `tanh(μ)`.
#[derive(Debug, Clone)]
struct DetPass {
    h: Vec<Vec<f32>>,
    act: Vec<f32>,
}

impl DetPass {
    fn new(d: &Dims) -> Self {
        Self {
            h: d.hidden.iter().map(|&w| vec![0.0; d.b * w]).collect(),
            act: vec![0.0; d.b * d.a],
        }
    }

    /// `act = tanh(h_k · W_μ + b_μ)` on `obs` `[b, o]`.
    fn forward(&mut self, d: &Dims, p: &ParamSet, obs: &[f32]) {
        let nh = d.hidden.len();
        trunk_forward(d, p, obs, &mut self.h);
        let k = d.hidden[nh - 1];
        linear(
            &self.h[nh - 1],
            p.tensor(2 * nh),
            p.tensor(2 * nh + 1),
            &mut self.act,
            d.b,
            k,
            d.a,
            false,
        );
        for x in &mut self.act {
            *x = x.tanh();
        }
    }
}

/// The preallocated passes of TD3's gradient step.
#[derive(Debug, Clone)]
struct Engine {
    d: Dims,
    pi: DetPass,
    next: DetPass,
    x_next: Vec<f32>,
    x_pi: Vec<f32>,
    y: Vec<f32>,
    twins: [Twin; 2],
    d_mean: Vec<f32>,
    g0: Vec<f32>,
    g1: Vec<f32>,
}

impl Engine {
    fn new(batch: usize, obs_dim: usize, act_dim: usize, hidden: &[usize]) -> Self {
        let d = Dims::new(batch, obs_dim, act_dim, hidden);
        let wmax = *hidden.iter().max().unwrap_or(&1);
        Self {
            pi: DetPass::new(&d),
            next: DetPass::new(&d),
            x_next: vec![0.0; batch * (obs_dim + act_dim)],
            x_pi: vec![0.0; batch * (obs_dim + act_dim)],
            y: vec![0.0; batch],
            twins: [Twin::new(&d), Twin::new(&d)],
            d_mean: vec![0.0; batch * act_dim],
            g0: vec![0.0; batch * wmax],
            g1: vec![0.0; batch * wmax],
            d,
        }
    }

    /// The target `y = r + disc · min_k Q̄_k(s', clip(μ̄(s') + ε, −1, 1))`,
    /// the critic loss `Σ_k mean_b (Q_k(s, a) − y)²` and its gradient into
    /// `g_critic` (`∂L/∂Q_k = 2(Q_k − y)/b`). Returns the loss and the mean
    /// of both critics' `Q(s, a)`.
    #[allow(clippy::too_many_arguments)]
    fn critic_half(
        &mut self,
        actor_target: &ParamSet,
        critic: &ParamSet,
        critic_target: &ParamSet,
        batch: &Batch,
        obs_act: &[f32],
        disc: &[f32],
        noise: &[f32],
        g_critic: &mut [f32],
    ) -> (f32, f32) {
        let d = &self.d;
        let (b, o, a) = (d.b, d.o, d.a);
        self.next.forward(d, actor_target, &batch.next_obs);
        for (x, &e) in self.next.act.iter_mut().zip(noise) {
            *x = (*x + e).clamp(-1.0, 1.0);
        }
        concat(&mut self.x_next, &batch.next_obs, &self.next.act, o, a);
        let x_next = &self.x_next;
        both(&mut self.twins, |t, tw| {
            tw.forward(d, critic_target, t, x_next)
        });
        for r in 0..b {
            let qn = self.twins[0].q[r].min(self.twins[1].q[r]);
            self.y[r] = batch.rewards[r] + disc[r] * qn;
        }
        let (sq, qs) = critic_regression(
            &mut self.twins,
            d,
            critic,
            obs_act,
            &self.y,
            (2.0, b as f32),
        );
        scatter_twin_grads(&self.twins, d, critic, g_critic);
        (sq / b as f32, qs / (2 * b) as f32)
    }

    /// The actor loss `−mean_b Q_1(s, μ(s))` against `critic` (as
    /// constants: only `∂Q_1/∂a` is formed) and its gradient into `g_actor`:
    /// `∂L/∂u = ∂L/∂a · (1 − a²)` through `a = tanh u`, then the mean head
    /// and the trunk.
    fn actor_half(
        &mut self,
        actor: &ParamSet,
        critic: &ParamSet,
        obs: &[f32],
        g_actor: &mut [f32],
    ) -> f32 {
        let d = &self.d;
        let (b, o, a) = (d.b, d.o, d.a);
        self.pi.forward(d, actor, obs);
        concat(&mut self.x_pi, obs, &self.pi.act, o, a);
        let tw = &mut self.twins[0];
        tw.forward(d, critic, 0, &self.x_pi);
        let mut loss = 0.0f32;
        for r in 0..b {
            loss -= tw.q[r];
            tw.g0[r] = -1.0 / b as f32;
        }
        tw.backward(d, critic, 0, &self.x_pi, false);
        for j in 0..b * a {
            let at = self.pi.act[j];
            self.d_mean[j] = tw.d_act[j] * (1.0 - at * at);
        }
        let nh = d.hidden.len();
        let k = d.hidden[nh - 1];
        let hk = &self.pi.h[nh - 1];
        let mut g = std::mem::take(&mut self.g0);
        let mut gn = std::mem::take(&mut self.g1);
        {
            let d_mean = &self.d_mean;
            let (rw, rb) = (actor.range(2 * nh), actor.range(2 * nh + 1));
            let head = &mut g_actor[rw.start..rb.end];
            let g = &mut g;
            par(
                || {
                    let (gw, gb) = head.split_at_mut(k * a);
                    back_weights(hk, d_mean, gw, gb, b, k, a);
                },
                || {
                    back_input(d_mean, actor.tensor(2 * nh), g, b, k, a, false);
                    relu_mask(&mut g[..b * k], hk);
                },
            );
        }
        trunk_backward(d, actor, obs, &self.pi.h, &mut g, &mut gn, g_actor);
        (self.g0, self.g1) = (g, gn);
        loss / b as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const B: usize = 5;
    const O: usize = 3;
    const A: usize = 2;
    const LOW: [f64; 2] = [-2.0, -0.5];
    const HIGH: [f64; 2] = [2.0, 1.5];

    fn vals(n: usize, f: f32) -> Vec<f32> {
        (0..n).map(|i| ((i as f32 + 1.0) * f).sin()).collect()
    }

    fn learner(hidden: &[usize]) -> Td3 {
        let cfg = Td3Config {
            hidden: hidden.to_vec(),
            batch_size: B,
            ..Td3Config::sb3_zoo()
        };
        let mut t = Td3::new(cfg, O, &LOW, &HIGH, 3).unwrap();
        // Targets moved off the online networks, so that a mix-up shows.
        let shift = |v: &[f32], f: f32| -> Vec<f32> {
            v.iter()
                .enumerate()
                .map(|(i, x)| x + 0.05 * ((i as f32 + 1.0) * f).sin())
                .collect()
        };
        // Critics scaled up, so that the actor's gradient through them is
        // well above the differences' rounding.
        let (a, c) = (
            t.actor.data.clone(),
            t.critic.data.iter().map(|x| 4.0 * x).collect::<Vec<_>>(),
        );
        t.set_networks_flat(&a, &shift(&a, 0.3), &c, &shift(&c, 0.7))
            .unwrap();
        t
    }

    fn batch() -> (Batch, Vec<f32>) {
        let b = Batch {
            size: B,
            obs: vals(B * O, 0.71),
            next_obs: vals(B * O, 1.37),
            actions: vals(B * A, 0.53),
            rewards: vals(B, 2.1),
            terminated: (0..B).map(|r| if r == 2 { 1.0 } else { 0.0 }).collect(),
        };
        let noise = vals(B * A, 0.91).iter().map(|x| 0.2 * x).collect();
        (b, noise)
    }

    /// Central differences of an f32 loss (as the SAC engine's check does):
    /// each coordinate agrees at one of several steps, or lies at a ReLU
    /// kink (at most one in ten).
    fn check(p: &[f32], grad: &[f32], loss: impl Fn(&[f32]) -> f32) {
        let fd = |i: usize, h: f32| {
            let mut q = p.to_vec();
            q[i] += h;
            let up = loss(&q) as f64;
            q[i] -= 2.0 * h;
            (up - loss(&q) as f64) / (2.0 * h as f64)
        };
        let max_g = grad.iter().fold(0.0f64, |m, g| m.max(g.abs() as f64));
        assert!(max_g > 1e-2, "gradient is all but zero: {max_g}");
        let tol = 2e-3 * max_g.max(1.0);
        let mut kinks = 0;
        for (i, &g) in grad.iter().enumerate() {
            let est: Vec<f64> = [1e-2, 5e-3, 2e-3, 1e-3, 5e-4].map(|h| fd(i, h)).to_vec();
            if est.iter().any(|f| (f - g as f64).abs() < tol) {
                continue;
            }
            let spread = est.iter().fold(f64::NEG_INFINITY, |m, &f| m.max(f))
                - est.iter().fold(f64::INFINITY, |m, &f| m.min(f));
            assert!(
                spread > tol / 2.0,
                "[{i}]: central differences {est:?} against {g}"
            );
            kinks += 1;
        }
        assert!(
            kinks * 10 <= grad.len(),
            "{kinks} of {} at a kink",
            grad.len()
        );
    }

    #[test]
    fn gradients_match_central_differences() {
        for hidden in [vec![6, 4], vec![7], vec![5, 6, 4]] {
            let t0 = learner(&hidden);
            let (b, noise) = batch();
            let p = t0.clone_probe(&b, &noise);
            let critic = t0.critic.data.clone();
            check(&critic, &p.critic_grad, |c| {
                let mut t = learner(&hidden);
                let (a, at, ct) = (
                    t.actor.data.clone(),
                    t.actor_target.data.clone(),
                    t.critic_target.data.clone(),
                );
                t.set_networks_flat(&a, &at, c, &ct).unwrap();
                t.probe(&b, &noise).unwrap().critic_loss
            });
            let actor = t0.actor.data.clone();
            check(&actor, &p.actor_grad, |x| {
                let mut t = learner(&hidden);
                let (at, c, ct) = (
                    t.actor_target.data.clone(),
                    t.critic.data.clone(),
                    t.critic_target.data.clone(),
                );
                t.set_networks_flat(x, &at, &c, &ct).unwrap();
                t.probe(&b, &noise).unwrap().actor_loss
            });
        }
    }

    impl Td3 {
        fn clone_probe(&self, b: &Batch, noise: &[f32]) -> Td3Probe {
            let mut t = Td3::load_state(&self.save_state().unwrap()).unwrap();
            t.probe(b, noise).unwrap()
        }
    }

    fn filled_buffer(n: usize) -> ReplayBuffer {
        let mut buf = ReplayBuffer::new(1000, O, A).unwrap();
        for i in 0..n {
            let f = i as f64;
            let obs = [(f * 0.1).sin(), (f * 0.2).cos(), (f * 0.3).sin()];
            let next = [(f * 0.1 + 0.1).sin(), (f * 0.2).sin(), (f * 0.3).cos()];
            let act = [1.5 * (f * 0.7).sin(), 0.5 + (f * 0.4).cos() * 0.9];
            buf.push(&obs, &act, (f * 0.05).cos(), &next, i % 17 == 0)
                .unwrap();
        }
        buf
    }

    #[test]
    fn the_actor_and_targets_move_every_policy_delay_updates() {
        let mut t = learner(&[8, 8]);
        let buf = filled_buffer(64);
        let mut rng = derive_rng(1, &[2]);
        let (a0, at0) = (t.actor.data.clone(), t.actor_target.data.clone());
        let ct0 = t.critic_target.data.clone();
        let c0 = t.critic.data.clone();
        t.update(&buf, &mut rng).unwrap();
        assert_ne!(t.critic.data, c0, "the critic steps every update");
        assert_eq!(t.actor.data, a0, "no actor step at update 1");
        assert_eq!(t.actor_target.data, at0);
        assert_eq!(t.critic_target.data, ct0);
        let m = t.update(&buf, &mut rng).unwrap();
        assert_ne!(t.actor.data, a0, "the actor steps at update 2");
        assert_ne!(t.actor_target.data, at0);
        assert_ne!(t.critic_target.data, ct0);
        assert!(m.get("losses/actor").is_some_and(|l| l != 0.0));
        assert_eq!(m.get("charts/updates"), Some(2.0));
    }

    #[test]
    fn state_round_trips_and_continues_bit_exactly() {
        let buf = filled_buffer(100);
        let mut a = learner(&[8, 8]);
        let mut rng = derive_rng(4, &[5]);
        for _ in 0..3 {
            a.update(&buf, &mut rng).unwrap();
        }
        let mut b = Td3::load_state(&a.save_state().unwrap()).unwrap();
        let mut rng_b = rng.clone();
        for _ in 0..4 {
            let ma = a.update(&buf, &mut rng).unwrap();
            let mb = b.update(&buf, &mut rng_b).unwrap();
            assert_eq!(ma, mb);
        }
        assert_eq!(a.save_state().unwrap(), b.save_state().unwrap());
        let mut bytes = a.save_state().unwrap();
        bytes.truncate(bytes.len() - 3);
        let e = Td3::load_state(&bytes).unwrap_err().to_string();
        assert!(e.contains("TD3"), "{e}");
    }

    #[test]
    fn exploration_is_clipped_noise_around_the_deterministic_action() {
        let cfg = Td3Config {
            hidden: vec![8],
            action_noise: 0.0,
            ..Td3Config::sb3_zoo()
        };
        let mut t = Td3::new(cfg, O, &LOW, &HIGH, 1).unwrap();
        let obs = [0.3, -0.2, 0.9];
        let mut rng = derive_rng(0, &[1]);
        let det = t.act_deterministic(&obs).unwrap();
        let noisy0 = t.act(&obs, &mut rng).unwrap();
        for (x, y) in det.iter().zip(&noisy0) {
            assert!((x - y).abs() < 1e-6, "{det:?} vs {noisy0:?}");
        }
        t.config.action_noise = 50.0;
        for _ in 0..20 {
            let a = t.act(&obs, &mut rng).unwrap();
            for j in 0..A {
                assert!((LOW[j]..=HIGH[j]).contains(&a[j]), "{a:?}");
            }
        }
        let e = t.act(&[0.0, f64::NAN, 0.0], &mut rng).unwrap_err();
        assert!(e.to_string().contains("observation"), "{e}");
    }

    #[test]
    fn twin_threads_give_the_same_bits() {
        let run = || {
            let mut t = learner(&[16, 16]);
            let buf = filled_buffer(200);
            let mut rng = derive_rng(9, &[9]);
            for _ in 0..4 {
                t.update(&buf, &mut rng).unwrap();
            }
            t.save_state().unwrap()
        };
        let pool = |n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        };
        assert_eq!(pool(1).install(run), pool(2).install(run));
    }

    #[test]
    fn bad_settings_are_named() {
        for (cfg, field) in [
            (
                Td3Config {
                    policy_delay: 0,
                    ..Td3Config::sb3_zoo()
                },
                "policy_delay",
            ),
            (
                Td3Config {
                    target_noise_clip: f64::NAN,
                    ..Td3Config::sb3_zoo()
                },
                "target_noise_clip",
            ),
            (
                Td3Config {
                    tau: 0.0,
                    ..Td3Config::sb3_zoo()
                },
                "tau",
            ),
        ] {
            let e = cfg.validate().unwrap_err().to_string();
            assert!(e.contains("TD3") && e.contains(field), "{e}");
        }
        Td3Config::sb3_zoo().validate().unwrap();
    }
}

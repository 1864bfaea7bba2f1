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
//! prefix, the same space the ES searches for SAC, so a [`crate::FlatPolicy`] of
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
use rpsa_core::{Metrics, Rng};
use serde::{Deserialize, Serialize};

use crate::RlError;
use crate::actor_critic::{ActorCritic, actor_critic_methods, load_header, overwrite};
use crate::buffer::{Batch, ReplayBuffer};
use crate::checks::shared_settings;
use crate::codec::Reader;
use crate::nn::{
    Dims, StepBuffers, actor_backward, actor_head, concat, critic_regression, trunk_forward,
};
use crate::params::{ParamSet, polyak};
use crate::policy::{ActorLayout, actor_mean};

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
        let s = shared_settings!("TD3", self);
        s.check_head(&[("actor_lr", self.actor_lr), ("critic_lr", self.critic_lr)])?;
        if self.policy_delay == 0 || self.policy_delay > 1_000_000 {
            return Err(s.err("policy_delay", self.policy_delay, "1..=1000000"));
        }
        for (field, v) in [
            ("target_policy_noise", self.target_policy_noise),
            ("target_noise_clip", self.target_noise_clip),
            ("action_noise", self.action_noise),
        ] {
            if !(v.is_finite() && (0.0..=100.0).contains(&v)) {
                return Err(s.err(field, v, "a finite number in [0, 100]"));
            }
        }
        s.check_adam()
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
    core: ActorCritic,
    actor_target: ParamSet,
    critic_target: ParamSet,
    /// The actor loss of the last actor step (reported by every update).
    last_actor_loss: f32,
    engine: Engine,
    // Scratch, not state.
    mean: Vec<f32>,
}

impl std::fmt::Debug for Td3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Td3")
            .field("layout", &self.core.layout)
            .field("updates", &self.core.updates)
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
        let settings = shared_settings!("TD3", config);
        let core = ActorCritic::new(&settings, obs_dim, act_low, act_high, seed, actor_blocks)?;
        let act_dim = core.act_dim();
        Ok(Self {
            actor_target: core.actor.clone(),
            critic_target: core.critic.clone(),
            last_actor_loss: 0.0,
            engine: Engine::new(config.batch_size, obs_dim, act_dim, &config.hidden),
            mean: vec![0.0; act_dim],
            config,
            core,
        })
    }

    actor_critic_methods!(Td3Config);

    /// Gradient steps taken (critic steps; the actor steps every `policy_delay`).
    pub fn updates(&self) -> u64 {
        self.core.updates
    }
    /// The actor's shapes and action bounds (its flat vector is the
    /// layout's deterministic prefix).
    pub fn actor_layout(&self) -> &ActorLayout {
        &self.core.layout
    }

    /// The exploration action `clip(tanh μ(s) + σ ε, −1, 1)` rescaled to the
    /// bounds, `ε ~ N(0, I)` from `rng` (`act_dim` normal draws, also when
    /// `σ = 0`).
    pub fn act(&mut self, obs: &[f64], rng: &mut Rng) -> Result<Vec<f64>, RlError> {
        self.core.check_obs(obs)?;
        let c = &mut self.core;
        actor_mean(
            &c.layout,
            &c.actor.data,
            obs,
            &mut c.scratch,
            &mut self.mean,
        );
        let sigma = self.config.action_noise;
        let mut out = vec![0.0; c.act_dim()];
        for j in 0..c.act_dim() {
            let e: f64 = StandardNormal.sample(rng);
            let t = ((self.mean[j] as f64).tanh() + sigma * e).clamp(-1.0, 1.0);
            let (lo, hi) = (c.layout.act_low[j], c.layout.act_high[j]);
            out[j] = lo + 0.5 * (t + 1.0) * (hi - lo);
        }
        Ok(out)
    }

    /// The deterministic action `tanh(μ(s))`, rescaled to the bounds.
    pub fn act_deterministic(&self, obs: &[f64]) -> Result<Vec<f64>, RlError> {
        self.core.check_obs(obs)?;
        let mut out = vec![0.0; self.core.act_dim()];
        self.flat_policy()?.act(obs, &mut out)?;
        Ok(out)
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
        self.core.check_update(buffer)?;
        let update = self.core.updates + 1;
        let (loss, q_mean) = self.critic_step(buffer, rng, update)?;
        if update.is_multiple_of(self.config.policy_delay as u64) {
            self.actor_step(update)?;
            polyak(&mut self.critic_target, &self.core.critic, self.config.tau);
            polyak(&mut self.actor_target, &self.core.actor, self.config.tau);
        }
        self.core.updates = update;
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
        self.core.not_poisoned()?;
        self.core.set_actor("population member", x)?;
        self.actor_target.data.copy_from_slice(x);
        self.reset_actor_optimizer();
        let (mut closs, mut aloss) = (0.0f64, 0.0f64);
        for _ in 0..critic_steps {
            let update = self.core.updates + 1;
            closs += self.critic_step(buffer, rng, update)?.0 as f64;
            polyak(&mut self.critic_target, &self.core.critic, self.config.tau);
            self.core.updates = update;
        }
        for _ in 0..actor_steps {
            buffer.sample_into(self.config.batch_size, rng, &mut self.core.batch)?;
            aloss += self.actor_step(self.core.updates)? as f64;
            polyak(&mut self.actor_target, &self.core.actor, self.config.tau);
        }
        let mut m = Metrics::new();
        if critic_steps > 0 {
            m.set("losses/critic", closs / critic_steps as f64);
        }
        if actor_steps > 0 {
            m.set("losses/actor", aloss / actor_steps as f64);
        }
        Ok((self.core.actor.data.clone(), m))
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
        let (bs, a) = (self.config.batch_size, self.core.act_dim());
        buffer.sample_into(bs, rng, &mut self.core.batch)?;
        let (sd, clip) = (
            self.config.target_policy_noise as f32,
            self.config.target_noise_clip as f32,
        );
        self.core.noise.clear();
        for _ in 0..bs * a {
            let e: f32 = StandardNormal.sample(rng);
            self.core.noise.push((e * sd).clamp(-clip, clip));
        }
        self.core.prepare_batch(self.config.gamma);
        let (loss, q_mean) = self.critic_grads();
        self.core.check_critic(loss, update)?;
        self.core.step_critic(self.config.critic_lr, update)?;
        Ok((loss, q_mean))
    }

    /// The actor's loss and gradient on the observations of the batch, then
    /// the checked actor step (any error poisons the agent). Returns the loss.
    fn actor_step(&mut self, update: u64) -> Result<f32, RlError> {
        let loss = self.actor_grads();
        self.core.commit_actor(loss, self.config.actor_lr, update)?;
        self.last_actor_loss = loss;
        Ok(loss)
    }

    /// The critic loss and the mean Q of the prepared batch
    /// ([`Engine::critic_half`]), the gradient into `core.g_critic`.
    fn critic_grads(&mut self) -> (f32, f32) {
        let c = &mut self.core;
        self.engine.critic_half(
            &self.actor_target,
            &c.critic,
            &self.critic_target,
            &c.batch,
            &c.obs_act,
            &c.disc,
            &c.noise,
            &mut c.g_critic,
        )
    }

    /// The actor loss against the critics as they are
    /// ([`Engine::actor_half`]), the gradient into `core.g_actor`.
    fn actor_grads(&mut self) -> f32 {
        let c = &mut self.core;
        self.engine
            .actor_half(&c.actor, &c.critic, &c.batch.obs, &mut c.g_actor)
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
        let c = &mut self.core;
        overwrite([
            ("actor flat vector", &mut c.actor, actor),
            (
                "target actor flat vector",
                &mut self.actor_target,
                actor_target,
            ),
            ("critic flat vector", &mut c.critic, critic),
            (
                "target critic flat vector",
                &mut self.critic_target,
                critic_target,
            ),
        ])
    }

    /// The losses and gradients of one step on `batch` with the target
    /// smoothing noise `noise` (`[b, a]`, already scaled and clipped), by
    /// the same batch preparation and passes as [`update`](Self::update),
    /// the actor loss against the critics as they are. Changes nothing.
    /// `batch.size` must be the configured `batch_size`; wrong lengths or
    /// non-finite values are errors.
    #[doc(hidden)]
    pub fn probe(&mut self, batch: &Batch, noise: &[f32]) -> Result<Td3Probe, RlError> {
        let noise_len = self.config.batch_size * self.core.act_dim();
        self.core.set_probe_batch(
            batch,
            noise,
            noise_len,
            self.config.batch_size,
            self.config.gamma,
        )?;
        let (critic_loss, q_mean) = self.critic_grads();
        let actor_loss = self.actor_grads();
        Ok(Td3Probe {
            critic_loss,
            actor_loss,
            q_mean,
            critic_grad: self.core.g_critic.clone(),
            actor_grad: self.core.g_actor.clone(),
        })
    }

    /// Everything needed to continue training bit-exactly: config, shapes,
    /// bounds, the networks and their targets, Adam moments and step
    /// counts, the update count. Refused once poisoned.
    pub fn save_state(&self) -> Result<Vec<u8>, RlError> {
        let c = &self.core;
        let mut w = c.save_header(MAGIC, "TD3", &self.config)?;
        w.f32s(&[self.last_actor_loss]);
        w.networks(
            &[&c.actor, &self.actor_target, &c.critic, &self.critic_target],
            &[&c.actor_opt, &c.critic_opt],
        );
        Ok(w.buf)
    }

    /// Inverse of [`save_state`](Self::save_state).
    pub fn load_state(bytes: &[u8]) -> Result<Self, RlError> {
        let mut r = Reader::new(bytes, MAGIC, "TD3")?;
        let mut t = load_header(&mut r, Td3::new, |t: &mut Td3| &mut t.core)?;
        t.last_actor_loss = r.f32s_exact(1, "last actor loss")?[0];
        let c = &mut t.core;
        r.networks(
            &mut [
                ("actor", &mut c.actor),
                ("target actor", &mut t.actor_target),
                ("critic", &mut c.critic),
                ("target critic", &mut t.critic_target),
            ],
            &mut [&mut c.actor_opt, &mut c.critic_opt],
        )?;
        Ok(t)
    }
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
            h: d.hidden_buffers(),
            act: vec![0.0; d.b * d.a],
        }
    }

    /// `act = tanh(h_k · W_μ + b_μ)` on `obs` `[b, o]`.
    fn forward(&mut self, d: &Dims, p: &ParamSet, obs: &[f32]) {
        trunk_forward(d, p, obs, &mut self.h);
        actor_head(d, p, &self.h, 0, &mut self.act);
        for x in &mut self.act {
            *x = x.tanh();
        }
    }
}

/// The preallocated passes of TD3's gradient step.
#[derive(Debug, Clone)]
struct Engine {
    s: StepBuffers,
    pi: DetPass,
    next: DetPass,
}

impl Engine {
    fn new(batch: usize, obs_dim: usize, act_dim: usize, hidden: &[usize]) -> Self {
        let s = StepBuffers::new(batch, obs_dim, act_dim, hidden);
        Self {
            pi: DetPass::new(&s.d),
            next: DetPass::new(&s.d),
            s,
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
        let s = &mut self.s;
        let b = s.d.b;
        self.next.forward(&s.d, actor_target, &batch.next_obs);
        for (x, &e) in self.next.act.iter_mut().zip(noise) {
            *x = (*x + e).clamp(-1.0, 1.0);
        }
        s.min_q_next(critic_target, &batch.next_obs, &self.next.act);
        for r in 0..b {
            s.y[r] = batch.rewards[r] + disc[r] * s.y[r];
        }
        let scale = (2.0, b as f32);
        let (sq, qs) =
            critic_regression(&mut s.twins, &s.d, critic, obs_act, &s.y, scale, g_critic);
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
        let s = &mut self.s;
        let d = &s.d;
        let (b, o, a) = (d.b, d.o, d.a);
        self.pi.forward(d, actor, obs);
        concat(&mut s.x_pi, obs, &self.pi.act, o, a);
        let tw = &mut s.twins[0];
        tw.forward(d, critic, 0, &s.x_pi);
        let mut loss = 0.0f32;
        for r in 0..b {
            loss -= tw.q[r];
            tw.g0[r] = -1.0 / b as f32;
        }
        tw.backward(d, critic, 0, &s.x_pi, false);
        for j in 0..b * a {
            let at = self.pi.act[j];
            s.d_mean[j] = tw.d_act[j] * (1.0 - at * at);
        }
        let dys: [&[f32]; 1] = [&s.d_mean];
        actor_backward(
            d, actor, obs, &self.pi.h, &dys, &mut s.g0, &mut s.g1, g_actor,
        );
        loss / b as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::buffer::ReplayBuffer;
    use crate::testutil::{check_central_differences, vals};
    use rpsa_core::derive_rng;

    const B: usize = 5;
    const O: usize = 3;
    const A: usize = 2;
    const LOW: [f64; 2] = [-2.0, -0.5];
    const HIGH: [f64; 2] = [2.0, 1.5];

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
            t.core.actor.data.clone(),
            t.core
                .critic
                .data
                .iter()
                .map(|x| 4.0 * x)
                .collect::<Vec<_>>(),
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

    #[test]
    fn gradients_match_central_differences() {
        for hidden in [vec![6, 4], vec![7], vec![5, 6, 4]] {
            let t0 = learner(&hidden);
            let (b, noise) = batch();
            let p = t0.clone_probe(&b, &noise);
            check_central_differences(&t0.core.critic, &p.critic_grad, |c| {
                let mut t = learner(&hidden);
                let (a, at, ct) = (
                    t.core.actor.data.clone(),
                    t.actor_target.data.clone(),
                    t.critic_target.data.clone(),
                );
                t.set_networks_flat(&a, &at, c, &ct).unwrap();
                t.probe(&b, &noise).unwrap().critic_loss
            });
            check_central_differences(&t0.core.actor, &p.actor_grad, |x| {
                let mut t = learner(&hidden);
                let (at, c, ct) = (
                    t.actor_target.data.clone(),
                    t.core.critic.data.clone(),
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
        let (a0, at0) = (t.core.actor.data.clone(), t.actor_target.data.clone());
        let ct0 = t.critic_target.data.clone();
        let c0 = t.core.critic.data.clone();
        t.update(&buf, &mut rng).unwrap();
        assert_ne!(t.core.critic.data, c0, "the critic steps every update");
        assert_eq!(t.core.actor.data, a0, "no actor step at update 1");
        assert_eq!(t.actor_target.data, at0);
        assert_eq!(t.critic_target.data, ct0);
        let m = t.update(&buf, &mut rng).unwrap();
        assert_ne!(t.core.actor.data, a0, "the actor steps at update 2");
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

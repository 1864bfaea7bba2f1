//! Soft Actor-Critic (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and
//! Applications"; the paper's eqs. (6)-(9)): tanh-squashed Gaussian actor,
//! twin critics with the minimum, Polyak-averaged target critics, automatic
//! entropy temperature, Adam.
//!
//! Two engines compute a gradient step ([`SacEngine`], `sac.engine`); the
//! parameters live on the host ([`crate::params`]) for both:
//! - `fused` (the presets): the forward and backward passes written out over
//!   preallocated buffers, the matmuls on the `gemm` crate, the twin critics
//!   on two threads when the pool has them ([`crate::fused`]);
//! - `burn` (Flex CPU backend, autodiff): the twin critics are one batched
//!   network, weights `[2, n_in, n_out]`, one batched matmul per layer.
//!
//! In both the actor step treats the critic weights as constants, so no
//! gradient of theirs is computed there. They agree to rounding (tested); they
//! do not give the same bits.
//!
//! One update follows Stable-Baselines3's order: sample a batch; actor on `s`
//! (`ã, log π(ã|s)`); temperature step on `−log α · (log π + H̄)`; critic
//! target (eq. 6) with the pre-step α; critic step (eq. 7); actor step (eq. 8)
//! against the stepped critics; target update (eq. 9).

use burn::prelude::*;
use burn::tensor::TensorData;
use burn::tensor::activation::{log_sigmoid, relu};
use rand_distr::{Distribution, StandardNormal};
use rpsa_core::rng::streams;
use rpsa_core::{Metrics, Rng, derive_rng};

use crate::RlError;
use crate::buffer::{Batch, ReplayBuffer};
use crate::codec::{Reader, Writer};
use crate::config::{SacConfig, SacEngine};
use crate::fused::Fused;
use crate::params::{AdamHp, AdamState, ParamSet, ScalarAdam, all_finite, polyak};
use crate::policy::{ActorLayout, FlatPolicy, Scratch, actor_heads, check_bounds};

const MAGIC: &[u8; 8] = b"RPSASAC1";
const LN_2: f32 = std::f32::consts::LN_2;
/// ½ ln(2π)
const HALF_LN_2PI: f32 = 0.918_938_5;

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
    // Scratch, not state.
    device: Device,
    batch: Batch,
    scratch: Scratch,
    obs_act: Vec<f32>,
    noise: Vec<f32>,
    disc: Vec<f32>,
    g_critic: Vec<f32>,
    g_actor: Vec<f32>,
    heads: (Vec<f32>, Vec<f32>),
    fused: Option<Box<Fused>>,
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

impl std::fmt::Debug for Sac {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sac")
            .field("layout", &self.layout)
            .field("updates", &self.updates)
            .field("log_alpha", &self.log_alpha)
            .finish_non_exhaustive()
    }
}

fn upload<const D: usize>(data: &[f32], shape: &[usize], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(data.to_vec(), shape.to_vec()), device)
}

fn download<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>, RlError> {
    t.into_data()
        .try_into_vec::<f32>()
        .map_err(|e| RlError::Env(format!("burn tensor read-back: {e:?}")))
}

fn scalar<const D: usize>(t: Tensor<D>) -> Result<f32, RlError> {
    let v = download(t)?;
    v.first()
        .copied()
        .ok_or_else(|| RlError::Env("burn returned an empty scalar".into()))
}

/// The gradient of `loss` (when its value `loss_v` is finite: a non-finite
/// one is refused by the caller) with respect to `params`, tensor by tensor
/// into `out`.
fn grads_into<const D: usize>(
    loss: Tensor<1>,
    loss_v: f32,
    params: &[Tensor<D>],
    out: &mut Vec<f32>,
    net: &str,
) -> Result<(), RlError> {
    out.clear();
    if loss_v.is_finite() {
        let grads = loss.backward();
        for t in params {
            let g = t
                .grad(&grads)
                .ok_or_else(|| RlError::Env(format!("{net} gradient missing")))?;
            out.extend(download(g)?);
        }
    }
    Ok(())
}

/// Actor forward: `[batch, obs_dim] -> ([batch, act_dim] mean, [batch, act_dim] clamped log_std)`.
fn actor_forward(
    w: &[Tensor<2>],
    obs: Tensor<2>,
    n_hidden: usize,
    ls_min: f32,
    ls_max: f32,
) -> (Tensor<2>, Tensor<2>) {
    let mut x = obs;
    for l in 0..n_hidden {
        // [batch, n_in] -> [batch, n_out]
        x = relu(x.matmul(w[2 * l].clone()).add(w[2 * l + 1].clone()));
    }
    let k = 2 * n_hidden;
    let mean = x.clone().matmul(w[k].clone()).add(w[k + 1].clone());
    let log_std = x
        .matmul(w[k + 2].clone())
        .add(w[k + 3].clone())
        .clamp(ls_min, ls_max);
    (mean, log_std)
}

/// Reparameterised tanh-Gaussian sample and its log-density:
/// `u = μ + σ ε`, `a = tanh u`,
/// `log π(a|s) = Σ_j [−ε_j²/2 − log σ_j − ½ln 2π] − Σ_j log(1 − tanh² u_j)`,
/// with the correction in its stable form `log(1 − tanh² u) = 2(ln 2 − u + log σ(2u))`.
/// Shapes: `[batch, act_dim]` in, (`[batch, act_dim]`, `[batch, 1]`) out.
fn squash(mean: Tensor<2>, log_std: Tensor<2>, eps: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
    let u = mean.add(log_std.clone().exp().mul(eps.clone()));
    let a = u.clone().tanh();
    let gauss = eps
        .square()
        .mul_scalar(-0.5)
        .sub(log_std)
        .sub_scalar(HALF_LN_2PI);
    let corr = log_sigmoid(u.clone().mul_scalar(2.0))
        .sub(u)
        .add_scalar(LN_2)
        .mul_scalar(2.0);
    let logp = gauss.sub(corr).sum_dim(1);
    (a, logp)
}

/// Twin critic forward: `[batch, obs_dim + act_dim] -> [2, batch, 1]`.
fn critic_forward(w: &[Tensor<3>], x: Tensor<2>) -> Tensor<3> {
    let [b, n] = x.dims();
    // [batch, n] -> [2, batch, n]
    let mut h: Tensor<3> = x.unsqueeze::<3>().expand([2, b, n]);
    let layers = w.len() / 2;
    for l in 0..layers {
        // [2, batch, n_in] -> [2, batch, n_out]
        h = h.matmul(w[2 * l].clone()).add(w[2 * l + 1].clone());
        if l + 1 < layers {
            h = relu(h);
        }
    }
    h
}

/// `min(Q1, Q2)`: `[2, batch, 1] -> [batch, 1]`.
fn twin_min(q: Tensor<3>) -> Tensor<2> {
    let [_, b, _] = q.dims();
    let q1 = q.clone().narrow(0, 0, 1);
    let q2 = q.narrow(0, 1, 1);
    q1.min_pair(q2).reshape([b, 1])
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
        let mut critic = ParamSet::new();
        let mut sizes = vec![obs_dim + act_dim];
        sizes.extend(&config.hidden);
        sizes.push(1);
        for (l, w) in sizes.windows(2).enumerate() {
            let (n_in, n_out) = (w[0], w[1]);
            // Each twin its own draw, like two separate nn.Linear modules.
            let mut weight = Vec::with_capacity(2 * n_in * n_out);
            let mut bias = Vec::with_capacity(2 * n_out);
            for _ in 0..2 {
                weight.extend(ParamSet::uniform(&mut rng, n_in * n_out, n_in));
                bias.extend(ParamSet::uniform(&mut rng, n_out, n_in));
            }
            critic.push(format!("critic.{l}.weight"), vec![2, n_in, n_out], weight);
            critic.push(format!("critic.{l}.bias"), vec![2, 1, n_out], bias);
        }
        let target = critic.clone();
        let target_entropy = config.target_entropy.unwrap_or(-(act_dim as f64)) as f32;
        Ok(Self {
            actor_opt: AdamState::new(&actor),
            critic_opt: AdamState::new(&critic),
            log_alpha: (config.init_alpha.ln()) as f32,
            alpha_opt: ScalarAdam::default(),
            target_entropy,
            updates: 0,
            poisoned: None,
            device: Device::flex(),
            batch: Batch::default(),
            scratch: Scratch::new(&layout),
            obs_act: Vec::new(),
            noise: Vec::new(),
            disc: Vec::new(),
            g_critic: Vec::new(),
            g_actor: Vec::new(),
            heads: (vec![0.0; act_dim], vec![0.0; act_dim]),
            fused: None,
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
            // The burn engine keeps PyTorch's Adam bit for bit.
            flush_subnormal: self.config.engine == SacEngine::Fused,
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
        let (bs, o, a) = (self.config.batch_size, self.obs_dim, self.act_dim);
        buffer.sample_into(bs, rng, &mut self.batch)?;
        self.noise.clear();
        for _ in 0..2 * bs * a {
            self.noise.push(StandardNormal.sample(rng));
        }
        // Stored actions are at env scale: map to [-1, 1] for the critics.
        self.obs_act.clear();
        for r in 0..bs {
            self.obs_act
                .extend_from_slice(&self.batch.obs[r * o..(r + 1) * o]);
            for j in 0..a {
                let (lo, hi) = (self.layout.act_low[j], self.layout.act_high[j]);
                let x = self.batch.actions[r * a + j] as f64;
                self.obs_act.push((2.0 * (x - lo) / (hi - lo) - 1.0) as f32);
            }
        }
        let gamma = self.config.gamma as f32;
        self.disc.clear();
        self.disc
            .extend(self.batch.terminated.iter().map(|&d| gamma * (1.0 - d)));
        match self.config.engine {
            SacEngine::Burn => self.update_burn(update),
            SacEngine::Fused => self.update_fused(update),
        }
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
        let alpha_loss = -self.log_alpha * (logp_mean + self.target_entropy);
        let mut alpha_opt = self.alpha_opt;
        let new_log_alpha = if self.config.auto_alpha {
            alpha_opt.step(
                self.log_alpha,
                -(logp_mean + self.target_entropy),
                self.hp(self.config.alpha_lr),
            )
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

    /// The fused engine ([`crate::fused`]) on the sampled batch.
    fn update_fused(&mut self, update: u64) -> Result<Metrics, RlError> {
        let (bs, o, a) = (self.config.batch_size, self.obs_dim, self.act_dim);
        let mut f = match self.fused.take() {
            Some(f) if f.fits(bs, o, a, &self.config.hidden) => f,
            _ => Box::new(Fused::new(bs, o, a, &self.config.hidden)),
        };
        let alpha = self.log_alpha.exp();
        let bounds = self.ls_bounds();
        self.g_critic.resize(self.critic.numel(), 0.0);
        self.g_actor.resize(self.actor.numel(), 0.0);
        let c = f.critic_half(
            &self.actor,
            &self.critic,
            &self.target,
            &self.batch.obs,
            &self.batch.next_obs,
            &self.obs_act,
            &self.batch.rewards,
            &self.disc,
            &self.noise,
            alpha,
            bounds,
            &mut self.g_critic,
        );
        let result = (|| {
            let (new_log_alpha, alpha_opt, alpha_loss) = self.temperature(c.logp_mean, update)?;
            self.commit_critic(c.loss, (new_log_alpha, alpha_opt), update)?;
            let actor_loss = f.actor_half(
                &self.actor,
                &self.critic,
                &self.batch.obs,
                &self.noise,
                alpha,
                bounds,
                &mut self.g_actor,
            );
            self.commit_actor(actor_loss, update)?;
            Ok(StepMetrics {
                critic: c.loss,
                actor: actor_loss,
                alpha_loss,
                alpha,
                logp_mean: c.logp_mean,
                q_mean: c.q_mean,
            })
        })();
        self.fused = Some(f);
        Ok(self.finish(update, result?))
    }

    /// The burn engine on the sampled batch.
    fn update_burn(&mut self, update: u64) -> Result<Metrics, RlError> {
        let (bs, o, a) = (self.config.batch_size, self.obs_dim, self.act_dim);
        let dev = self.device.clone();
        let ad = dev.clone().autodiff();
        let nh = self.config.hidden.len();
        let (ls_min, ls_max) = self.ls_bounds();

        let actor_ad: Vec<Tensor<2>> = (0..self.actor.len())
            .map(|k| upload::<2>(self.actor.tensor(k), &self.actor.shapes[k], &ad).require_grad())
            .collect();
        // The same buffers without autodiff tracking (no copy).
        let actor_in: Vec<Tensor<2>> = actor_ad.iter().map(|t| t.clone().inner()).collect();
        let target_in: Vec<Tensor<3>> = (0..self.target.len())
            .map(|k| upload::<3>(self.target.tensor(k), &self.target.shapes[k], &dev))
            .collect();

        // 1. Policy on s (tracked): ã ~ π(·|s), log π(ã|s)   [bs, a], [bs, 1]
        let obs_t: Tensor<2> = upload(&self.batch.obs, &[bs, o], &ad);
        let (mean, log_std) = actor_forward(&actor_ad, obs_t.clone(), nh, ls_min, ls_max);
        let eps_pi: Tensor<2> = upload(&self.noise[..bs * a], &[bs, a], &ad);
        let (a_pi, logp_pi) = squash(mean, log_std, eps_pi);
        let logp_mean = scalar(logp_pi.clone().inner().mean())?;

        // 2. Temperature: loss −log α · (log π + H̄), gradient −(mean log π + H̄).
        let alpha = self.log_alpha.exp();
        let (new_log_alpha, alpha_opt, alpha_loss) = self.temperature(logp_mean, update)?;

        // 3. Critic target, eq. (6): y = r + γ(1 − d)(min_k Q_targ,k(s', ã') − α log π(ã'|s')).
        let next_obs_t: Tensor<2> = upload(&self.batch.next_obs, &[bs, o], &dev);
        let (mean2, log_std2) = actor_forward(&actor_in, next_obs_t.clone(), nh, ls_min, ls_max);
        let eps_next: Tensor<2> = upload(&self.noise[bs * a..], &[bs, a], &dev);
        let (a_next, logp_next) = squash(mean2, log_std2, eps_next);
        let q_next = twin_min(critic_forward(
            &target_in,
            Tensor::cat(vec![next_obs_t, a_next], 1),
        ));
        let rew: Tensor<2> = upload(&self.batch.rewards, &[bs, 1], &dev);
        let disc_t: Tensor<2> = upload(&self.disc, &[bs, 1], &dev);
        let y = q_next.sub(logp_next.mul_scalar(alpha)).mul(disc_t).add(rew);

        // 4. Critic step, eq. (7): ½ Σ_k mean (Q_k(s, a) − y)² = mean over both twins.
        let critic_ad: Vec<Tensor<3>> = (0..self.critic.len())
            .map(|k| upload::<3>(self.critic.tensor(k), &self.critic.shapes[k], &ad).require_grad())
            .collect();
        let x: Tensor<2> = upload(&self.obs_act, &[bs, o + a], &ad);
        let q = critic_forward(&critic_ad, x); // [2, bs, 1]
        let q_mean = scalar(q.clone().inner().mean())?;
        let critic_loss = q.sub(y.reshape([1, bs, 1])).square().mean();
        let critic_loss_v = scalar(critic_loss.clone().inner())?;
        grads_into(
            critic_loss,
            critic_loss_v,
            &critic_ad,
            &mut self.g_critic,
            "critic",
        )?;
        self.commit_critic(critic_loss_v, (new_log_alpha, alpha_opt), update)?;

        // 5. Actor step, eq. (8): mean(α log π(ã|s) − min_k Q_k(s, ã)); critics are constants.
        let critic_in: Vec<Tensor<3>> = (0..self.critic.len())
            .map(|k| upload::<3>(self.critic.tensor(k), &self.critic.shapes[k], &dev))
            .collect();
        let q_pi = twin_min(critic_forward(
            &critic_in,
            Tensor::cat(vec![obs_t, a_pi], 1),
        ));
        let actor_loss = logp_pi.mul_scalar(alpha).sub(q_pi).mean();
        let actor_loss_v = scalar(actor_loss.clone().inner())?;
        grads_into(
            actor_loss,
            actor_loss_v,
            &actor_ad,
            &mut self.g_actor,
            "actor",
        )?;
        self.commit_actor(actor_loss_v, update)?;

        let m = StepMetrics {
            critic: critic_loss_v,
            actor: actor_loss_v,
            alpha_loss,
            alpha,
            logp_mean,
            q_mean,
        };
        Ok(self.finish(update, m))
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The stable log-density against the textbook formula
    /// `log N(u; μ, σ) − log(1 − tanh² u)`, in f64.
    #[test]
    #[allow(clippy::needless_range_loop)]
    fn squash_log_prob_matches_naive() {
        let dev = Device::flex();
        let mean = [0.3f32, -1.2, 2.5, 0.0];
        let log_std = [-0.5f32, 0.2, -1.0, 0.7];
        let eps = [1.1f32, -0.4, 0.05, -2.0];
        let t = |v: &[f32]| upload::<2>(v, &[2, 2], &dev);
        let (a, logp) = squash(t(&mean), t(&log_std), t(&eps));
        let (a, logp) = (download(a).unwrap(), download(logp).unwrap());
        for r in 0..2 {
            let mut want = 0.0f64;
            for j in 0..2 {
                let k = 2 * r + j;
                let (m, s, e) = (mean[k] as f64, (log_std[k] as f64).exp(), eps[k] as f64);
                let u = m + s * e;
                want +=
                    -0.5 * ((u - m) / s).powi(2) - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln();
                want -= (1.0 - u.tanh().powi(2)).ln();
                approx::assert_relative_eq!(a[k] as f64, u.tanh(), epsilon = 1e-6);
            }
            approx::assert_relative_eq!(logp[r] as f64, want, epsilon = 1e-4, max_relative = 1e-5);
        }
    }

    #[test]
    fn twin_critic_halves_are_independent_networks() {
        // Q of the batched twin equals each half evaluated on its own.
        let dev = Device::flex();
        let w0: Vec<f32> = (0..2 * 3 * 4).map(|i| (i as f32 * 0.37).sin()).collect();
        let b0: Vec<f32> = (0..2 * 4).map(|i| (i as f32 * 0.11).cos()).collect();
        let w1: Vec<f32> = (0..2 * 4).map(|i| (i as f32 * 0.73).sin()).collect();
        let b1 = vec![0.5f32, -0.5];
        let x = [0.2f32, -0.7, 1.3, 0.9, 0.1, -0.4];
        let ws = vec![
            upload::<3>(&w0, &[2, 3, 4], &dev),
            upload::<3>(&b0, &[2, 1, 4], &dev),
            upload::<3>(&w1, &[2, 4, 1], &dev),
            upload::<3>(&b1, &[2, 1, 1], &dev),
        ];
        let q = download(critic_forward(&ws, upload::<2>(&x, &[2, 3], &dev))).unwrap();
        for k in 0..2 {
            for r in 0..2 {
                let h: Vec<f32> = (0..4)
                    .map(|j| {
                        (b0[k * 4 + j]
                            + (0..3)
                                .map(|i| x[r * 3 + i] * w0[k * 12 + i * 4 + j])
                                .sum::<f32>())
                        .max(0.0)
                    })
                    .collect();
                let want = b1[k] + (0..4).map(|j| h[j] * w1[k * 4 + j]).sum::<f32>();
                approx::assert_relative_eq!(q[k * 2 + r], want, epsilon = 1e-5);
            }
        }
    }
}

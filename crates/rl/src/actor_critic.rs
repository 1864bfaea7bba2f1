//! What SAC and TD3 hold and do alike, beyond the kernels of `nn.rs`: the
//! actor and the twin critics with their Adam states, the update count, the
//! poisoned flag and the scratch of a step ([`ActorCritic`]); their
//! initialisation; the critics' input from a batch; the checked optimiser
//! steps; the checkpoint header; and the public methods both learners have
//! ([`actor_critic_methods!`]).

use rpsa_core::rng::streams;
use rpsa_core::{Rng, derive_rng};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::RlError;
use crate::buffer::{Batch, ReplayBuffer};
use crate::checks::{SharedSettings, finite_of_len, probe_lengths};
use crate::codec::{Reader, Writer};
use crate::params::{AdamHp, AdamState, ParamSet};
use crate::policy::{ActorLayout, Block, Scratch};

/// Twin critics `[s, a] → h1 → … → 1` in one [`ParamSet`] (layout:
/// [`crate::Sac::critic_blocks`]), PyTorch's default `nn.Linear`
/// initialisation drawn from `rng`, each twin its own draw per layer, like
/// two separate `nn.Linear` modules.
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

/// The actor's tensors `blocks`, PyTorch's default `nn.Linear`
/// initialisation drawn from `rng`.
fn actor_net(rng: &mut Rng, blocks: Vec<Block>) -> ParamSet {
    let mut actor = ParamSet::new();
    for b in blocks {
        // fan-in of a block: the weight's input width (biases share their weight's).
        let fan_in = if b.name.ends_with("weight") {
            b.shape[0]
        } else {
            actor.shapes.last().map(|s| s[0]).unwrap_or(1)
        };
        let data = ParamSet::uniform(rng, b.len(), fan_in);
        actor.push(b.name, b.shape.to_vec(), data);
    }
    actor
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

/// The actor, the twin critics, their Adam states and what a step works in.
#[derive(Debug)]
pub(crate) struct ActorCritic {
    pub layout: ActorLayout,
    pub actor: ParamSet,
    pub critic: ParamSet,
    pub actor_opt: AdamState,
    pub critic_opt: AdamState,
    /// Gradient steps taken.
    pub updates: u64,
    /// The error that left the learner half-updated, if one did.
    pub poisoned: Option<String>,
    /// Adam's settings (flushing subnormal moments unless the learner's
    /// engine says otherwise); the learning rate is given per step.
    pub adam: AdamHp,
    // Scratch, not state.
    pub batch: Batch,
    pub scratch: Scratch,
    pub obs_act: Vec<f32>,
    pub noise: Vec<f32>,
    pub disc: Vec<f32>,
    pub g_critic: Vec<f32>,
    pub g_actor: Vec<f32>,
}

impl ActorCritic {
    /// The layout for `obs_dim`, `settings.hidden` and the action bounds;
    /// the actor (the `actor_blocks` of the layout) drawn from the stream
    /// `(seed, NET_INIT, 0)`, the twin critics from `(seed, NET_INIT, 1)`
    /// (PyTorch's default `nn.Linear` initialisation); fresh optimisers with
    /// `settings.adam`, flushing subnormal moments.
    pub fn new(
        settings: &SharedSettings<'_>,
        obs_dim: usize,
        act_low: &[f64],
        act_high: &[f64],
        seed: u64,
        actor_blocks: fn(&ActorLayout) -> Vec<Block>,
    ) -> Result<Self, RlError> {
        settings.check_memory(obs_dim, act_low.len())?;
        let hidden = settings.hidden;
        let [beta1, beta2, eps] = settings.adam;
        let layout = ActorLayout::new(
            obs_dim,
            hidden.to_vec(),
            act_low.to_vec(),
            act_high.to_vec(),
        )?;
        let actor = actor_net(
            &mut derive_rng(seed, &[streams::NET_INIT, 0]),
            actor_blocks(&layout),
        );
        let mut rng = derive_rng(seed, &[streams::NET_INIT, 1]);
        let critic = twin_critics(&mut rng, obs_dim + layout.act_dim, hidden);
        Ok(Self {
            actor_opt: AdamState::new(&actor),
            critic_opt: AdamState::new(&critic),
            updates: 0,
            poisoned: None,
            adam: AdamHp {
                lr: 0.0,
                beta1,
                beta2,
                eps,
                flush_subnormal: true,
            },
            batch: Batch::default(),
            scratch: Scratch::new(&layout),
            obs_act: Vec::new(),
            noise: Vec::new(),
            disc: Vec::new(),
            g_critic: vec![0.0; critic.numel()],
            g_actor: vec![0.0; actor.numel()],
            layout,
            actor,
            critic,
        })
    }

    pub fn obs_dim(&self) -> usize {
        self.layout.obs_dim
    }

    pub fn act_dim(&self) -> usize {
        self.layout.act_dim
    }

    /// Adam's settings with the learning rate `lr`.
    pub fn hp(&self, lr: f64) -> AdamHp {
        AdamHp { lr, ..self.adam }
    }

    /// `Ok` unless an earlier error poisoned the learner.
    pub fn not_poisoned(&self) -> Result<(), RlError> {
        match &self.poisoned {
            Some(p) => Err(RlError::Poisoned(p.clone())),
            None => Ok(()),
        }
    }

    /// Marks the learner poisoned by `e`; returns `e`.
    pub fn poison(&mut self, e: RlError) -> RlError {
        self.poisoned = Some(e.to_string());
        e
    }

    /// Before an update: not poisoned, and `buffer` of this learner's widths.
    pub fn check_update(&self, buffer: &ReplayBuffer) -> Result<(), RlError> {
        self.not_poisoned()?;
        if buffer.obs_dim() != self.obs_dim() || buffer.act_dim() != self.act_dim() {
            return Err(RlError::Dim {
                what: "replay buffer obs_dim + act_dim",
                expected: self.obs_dim() + self.act_dim(),
                got: buffer.obs_dim() + buffer.act_dim(),
            });
        }
        Ok(())
    }

    /// An observation of the learner's width, every value finite.
    pub fn check_obs(&self, obs: &[f64]) -> Result<(), RlError> {
        finite_of_len("observation", obs, self.obs_dim())
    }

    /// `obs_act` and `disc` ([`obs_act_disc`]) of `self.batch`.
    pub fn prepare_batch(&mut self, gamma: f64) {
        obs_act_disc(
            &self.batch,
            &self.layout,
            gamma,
            &mut self.obs_act,
            &mut self.disc,
        );
    }

    /// A probe's `batch` and `noise` as the step's, and the critics' input
    /// prepared from them. The lengths must be those of a step
    /// (`batch_size` rows, `noise_len` noise values) and every value finite;
    /// an error changes nothing.
    pub fn set_probe_batch(
        &mut self,
        batch: &Batch,
        noise: &[f32],
        noise_len: usize,
        batch_size: usize,
        gamma: f64,
    ) -> Result<(), RlError> {
        let dims = (batch_size, self.obs_dim(), self.act_dim());
        probe_lengths(batch, noise, noise_len, dims)?;
        for (what, v) in [
            ("probe batch obs", &batch.obs[..]),
            ("probe batch next_obs", &batch.next_obs),
            ("probe batch actions", &batch.actions),
            ("probe batch rewards", &batch.rewards),
            ("probe batch terminated", &batch.terminated),
            ("probe noise", noise),
        ] {
            finite_of_len(what, v, v.len())?;
        }
        self.batch.clone_from(batch);
        self.noise.clear();
        self.noise.extend_from_slice(noise);
        self.prepare_batch(gamma);
        Ok(())
    }

    /// The critic loss and `self.g_critic` are finite; nothing changes either way.
    pub fn check_critic(&self, loss: f32, update: u64) -> Result<(), RlError> {
        check_loss_grad("critic", loss, &self.critic, &self.g_critic, update)
    }

    /// The critics' Adam step on `self.g_critic`; a non-finite parameter
    /// after it poisons the learner.
    pub fn step_critic(&mut self, lr: f64, update: u64) -> Result<(), RlError> {
        let hp = self.hp(lr);
        adam_step(
            "critic",
            &mut self.critic,
            &mut self.critic_opt,
            &self.g_critic,
            hp,
            update,
        )
        .map_err(|e| self.poison(e))
    }

    /// Checks the actor loss and `self.g_actor`, then takes the actor step.
    /// Runs after a critic step, so any error poisons the learner.
    pub fn commit_actor(&mut self, loss: f32, lr: f64, update: u64) -> Result<(), RlError> {
        let hp = self.hp(lr);
        check_loss_grad("actor", loss, &self.actor, &self.g_actor, update)
            .and_then(|()| {
                adam_step(
                    "actor",
                    &mut self.actor,
                    &mut self.actor_opt,
                    &self.g_actor,
                    hp,
                    update,
                )
            })
            .map_err(|e| self.poison(e))
    }

    /// Overwrites the actor with `flat`; wrong length or non-finite values
    /// (`what` names them) change nothing.
    pub fn set_actor(&mut self, what: &'static str, flat: &[f32]) -> Result<(), RlError> {
        overwrite([(what, &mut self.actor, flat)])
    }

    /// A writer with the checkpoint's header: `config` as JSON, the
    /// observation width, the action bounds, the update count. Refused once
    /// poisoned.
    pub fn save_header(
        &self,
        magic: &[u8; 8],
        what: &'static str,
        config: &impl Serialize,
    ) -> Result<Writer, RlError> {
        self.not_poisoned()?;
        let mut w = Writer::new(magic);
        w.str(
            &serde_json::to_string(config).map_err(|e| RlError::Checkpoint {
                what,
                reason: e.to_string(),
            })?,
        );
        w.u64(self.obs_dim() as u64);
        w.f64s(&self.layout.act_low);
        w.f64s(&self.layout.act_high);
        w.u64(self.updates);
        Ok(w)
    }
}

/// Overwrites each network with its flat vector, once all have been checked
/// (length and finiteness, the error naming the vector): an error changes
/// nothing.
pub(crate) fn overwrite<const N: usize>(
    nets: [(&'static str, &mut ParamSet, &[f32]); N],
) -> Result<(), RlError> {
    for (what, p, v) in &nets {
        finite_of_len(what, v, p.numel())?;
    }
    for (_, p, v) in nets {
        p.data.copy_from_slice(v);
    }
    Ok(())
}

/// A learner's constructor (`Sac::new`, `Td3::new`): config, observation
/// width, action bounds, seed.
type Constructor<C, L> = fn(C, usize, &[f64], &[f64], u64) -> Result<L, RlError>;

/// The learner of a checkpoint's header ([`ActorCritic::save_header`]),
/// built by `new` (seed 0: its weights are read next) with the update count
/// read back.
pub(crate) fn load_header<C: DeserializeOwned, L>(
    r: &mut Reader<'_>,
    new: Constructor<C, L>,
    core: fn(&mut L) -> &mut ActorCritic,
) -> Result<L, RlError> {
    let config: C = serde_json::from_str(&r.str()?).map_err(|e| r.err(format!("config: {e}")))?;
    let obs_dim = r.usize()?;
    let (low, high) = (r.f64s()?, r.f64s()?);
    let mut l = new(config, obs_dim, &low, &high, 0).map_err(|e| r.err(e.to_string()))?;
    core(&mut l).updates = r.u64()?;
    Ok(l)
}

/// `loss` and `grad` (laid out like `p`) are finite; the error names `network`.
fn check_loss_grad(
    network: &'static str,
    loss: f32,
    p: &ParamSet,
    grad: &[f32],
    update: u64,
) -> Result<(), RlError> {
    if !loss.is_finite() {
        return Err(RlError::NonFiniteLoss {
            loss: network,
            value: loss as f64,
            update,
        });
    }
    if let Some(k) = p.first_non_finite(grad) {
        return Err(RlError::NonFiniteGradient {
            network,
            tensor: p.names[k].clone(),
            update,
        });
    }
    Ok(())
}

/// One Adam step of `p` on `grad`; a parameter that became non-finite is an
/// error naming `network` and the tensor.
fn adam_step(
    network: &'static str,
    p: &mut ParamSet,
    opt: &mut AdamState,
    grad: &[f32],
    hp: AdamHp,
    update: u64,
) -> Result<(), RlError> {
    match opt.step(p, grad, hp) {
        Some(k) => Err(RlError::NonFiniteParameter {
            network,
            tensor: p.names[k].clone(),
            update,
        }),
        None => Ok(()),
    }
}

/// The public methods SAC and TD3 share, for a learner type with the fields
/// `config` (of type `$config`) and `core` ([`ActorCritic`]).
macro_rules! actor_critic_methods {
    ($config:ty) => {
        pub fn config(&self) -> &$config {
            &self.config
        }
        pub fn obs_dim(&self) -> usize {
            self.core.obs_dim()
        }
        pub fn act_dim(&self) -> usize {
            self.core.act_dim()
        }
        /// Length of the actor's flat vector.
        pub fn actor_dim(&self) -> usize {
            self.core.actor.numel()
        }
        /// The actor's flat vector, borrowed.
        pub fn actor_params(&self) -> &[f32] {
            &self.core.actor.data
        }
        /// The actor's flat vector widened to `f64`.
        pub fn actor_flat_f64(&self) -> Vec<f64> {
            self.core.actor.data.iter().map(|&x| x as f64).collect()
        }
        /// Overwrites the actor (not a target) with a flat vector. Its Adam
        /// moments are kept (call
        /// [`reset_actor_optimizer`](Self::reset_actor_optimizer) to clear
        /// them). Wrong length or non-finite values are errors and change
        /// nothing.
        pub fn set_actor_flat(&mut self, flat: &[f32]) -> Result<(), $crate::RlError> {
            self.core.set_actor("actor flat vector", flat)
        }
        /// [`set_actor_flat`](Self::set_actor_flat) from `f64` (rounded to `f32`).
        pub fn set_actor_flat_f64(&mut self, flat: &[f64]) -> Result<(), $crate::RlError> {
            let v = $crate::checks::to_f32("actor flat vector", flat)?;
            self.set_actor_flat(&v)
        }
        /// Clears the actor's Adam moments and step count.
        pub fn reset_actor_optimizer(&mut self) {
            self.core.actor_opt = $crate::params::AdamState::new(&self.core.actor);
        }
        /// The deterministic policy `tanh(μ(s))` as a standalone [`crate::FlatPolicy`].
        pub fn flat_policy(&self) -> Result<$crate::FlatPolicy, $crate::RlError> {
            $crate::FlatPolicy::new(self.core.layout.clone(), &self.core.actor.data)
        }
        /// The names and shapes of the critics' tensors, in the order of
        /// their flat vector: per layer `l`, `critic.{l}.weight`
        /// `[2, n_in, n_out]` (twin `k`'s `[n_in, n_out]` block at
        /// `k · n_in · n_out`, `y = x·W + b`) and `critic.{l}.bias`
        /// `[2, 1, n_out]`; the input is `[s, a]` with `a` in `[-1, 1]`. The
        /// target critics have the same layout.
        #[doc(hidden)]
        pub fn critic_blocks(&self) -> Vec<(String, Vec<usize>)> {
            let c = &self.core.critic;
            c.names
                .iter()
                .cloned()
                .zip(c.shapes.iter().cloned())
                .collect()
        }
    };
}
pub(crate) use actor_critic_methods;

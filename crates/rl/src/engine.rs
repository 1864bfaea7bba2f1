//! The gradient engines of [`crate::Sac`], behind one trait.
//!
//! [`crate::Sac::update`] owns the order of a step (Stable-Baselines3's):
//! sample, critic half, temperature step, critic step, actor half against the
//! stepped critics, actor step, target update. An engine computes the two
//! halves' losses and gradients; the parameters, Adam, the checks for
//! non-finite values and every commit stay in `Sac`, so the engines differ
//! only in how they differentiate.
//!
//! - [`SacEngine::Fused`] ([`crate::fused`]): hand-written passes on `gemm`.
//! - [`SacEngine::Burn`] (`crate::burn_engine`, cargo feature `burn`): burn's
//!   Flex backend with autodiff.

use crate::RlError;
use crate::buffer::Batch;
use crate::config::SacEngine;
use crate::params::ParamSet;

pub(crate) const LN_2: f32 = std::f32::consts::LN_2;
/// ½ ln(2π)
pub(crate) const HALF_LN_2PI: f32 = 0.918_938_5;

/// One update's batch as the engines read it, row-major `f32`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepBatch<'a> {
    /// `s`, `[b, o]`.
    pub obs: &'a [f32],
    /// `s'`, `[b, o]`.
    pub next_obs: &'a [f32],
    /// `[s, a]` with `a` mapped to `[-1, 1]`, `[b, o + a]`.
    pub obs_act: &'a [f32],
    /// `r`, `[b]`.
    pub rewards: &'a [f32],
    /// `γ (1 − terminated)`, `[b]`.
    pub disc: &'a [f32],
    /// `ε` for the actor on `s` (`[b, a]`), then `ε'` for `s'` (`[b, a]`).
    pub noise: &'a [f32],
}

impl<'a> StepBatch<'a> {
    /// `batch`'s observations and rewards with the prepared `obs_act`, `disc`
    /// and `noise`.
    pub fn new(batch: &'a Batch, obs_act: &'a [f32], disc: &'a [f32], noise: &'a [f32]) -> Self {
        Self {
            obs: &batch.obs,
            next_obs: &batch.next_obs,
            obs_act,
            rewards: &batch.rewards,
            disc,
            noise,
        }
    }
}

/// Results of the critic half of an update.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CriticHalf {
    /// Mean `log π(ã|s)` of the actor's sample on `s`.
    pub logp_mean: f32,
    /// `½ Σ_k mean (Q_k − y)²`.
    pub loss: f32,
    /// Mean of both critics' `Q(s, a)`.
    pub q_mean: f32,
}

/// How one SAC gradient step is differentiated.
///
/// [`critic_grads`](Self::critic_grads) is called first on a batch, then
/// [`actor_grads`](Self::actor_grads) on the same batch (with the critic
/// stepped in between, or not); an engine may keep what the second needs.
/// Gradients are written in their [`ParamSet`]'s layout. A non-finite loss
/// need not come with a gradient (the caller checks the loss first).
pub(crate) trait GradEngine: Send + Sync {
    /// The actor's sample on `s` (kept for the actor half) and on `s'`, the
    /// target `y = r + γ(1 − d)(min_k Q̄_k(s', ã') − α log π(ã'|s'))`
    /// (eq. 6), the critic loss `½ Σ_k mean_b (Q_k(s, a) − y)²` (eq. 7) and
    /// its gradient into `g_critic`.
    #[allow(clippy::too_many_arguments)]
    fn critic_grads(
        &mut self,
        actor: &ParamSet,
        critic: &ParamSet,
        target: &ParamSet,
        batch: &StepBatch<'_>,
        alpha: f32,
        log_std_bounds: (f32, f32),
        g_critic: &mut Vec<f32>,
    ) -> Result<CriticHalf, RlError>;

    /// The actor loss `mean_b(α log π(ã|s) − min_k Q_k(s, ã))` (eq. 8) on the
    /// sample of the critic half, against `critic` (as constants), and its
    /// gradient into `g_actor`.
    fn actor_grads(
        &mut self,
        actor: &ParamSet,
        critic: &ParamSet,
        batch: &StepBatch<'_>,
        alpha: f32,
        log_std_bounds: (f32, f32),
        g_actor: &mut Vec<f32>,
    ) -> Result<f32, RlError>;

    /// Whether Adam flushes subnormal moments to zero for this engine (the
    /// burn engine keeps PyTorch's Adam bit for bit, so it does not).
    fn flush_subnormal(&self) -> bool;
}

/// The engine `kind` for batches of `batch` and these shapes; an engine left
/// out of this build (cargo feature) is an error that says how to get it.
pub(crate) fn build(
    kind: SacEngine,
    batch: usize,
    obs_dim: usize,
    act_dim: usize,
    hidden: &[usize],
) -> Result<Box<dyn GradEngine>, RlError> {
    match kind {
        SacEngine::Fused => Ok(Box::new(crate::fused::Fused::new(
            batch, obs_dim, act_dim, hidden,
        ))),
        #[cfg(feature = "burn")]
        SacEngine::Burn => Ok(Box::new(crate::burn_engine::Burn::new(
            batch,
            obs_dim,
            act_dim,
            hidden.len(),
        ))),
        #[cfg(not(feature = "burn"))]
        SacEngine::Burn => Err(kind.not_built()),
    }
}

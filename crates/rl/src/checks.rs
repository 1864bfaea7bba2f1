//! The input checks SAC and TD3 share: the ranges of the settings their
//! configs have in common, and the lengths and finiteness of what a caller
//! hands a learner. Every failure is an [`RlError`] that names the value.

use crate::RlError;
use crate::buffer::Batch;

/// The settings SAC's and TD3's configs share (under the same names),
/// borrowed by [`shared_settings!`] for their `validate`.
pub(crate) struct SharedSettings<'a> {
    /// The learner the errors name ("SAC", "TD3").
    pub learner: &'static str,
    pub hidden: &'a [usize],
    pub batch_size: usize,
    pub buffer_size: usize,
    pub gamma: f64,
    pub tau: f64,
    pub train_freq: usize,
    /// Adam's β₁, β₂, ε.
    pub adam: [f64; 3],
}

/// The [`SharedSettings`] of a config (`$c`: a `SacConfig` or a
/// `Td3Config`), its errors naming `$learner`.
macro_rules! shared_settings {
    ($learner:expr, $c:expr) => {
        $crate::checks::SharedSettings {
            learner: $learner,
            hidden: &$c.hidden,
            batch_size: $c.batch_size,
            buffer_size: $c.buffer_size,
            gamma: $c.gamma,
            tau: $c.tau,
            train_freq: $c.train_freq,
            adam: [$c.adam_beta1, $c.adam_beta2, $c.adam_eps],
        }
    };
}
pub(crate) use shared_settings;

impl SharedSettings<'_> {
    /// The error for `field` = `value` outside `allowed`.
    pub fn err(
        &self,
        field: &'static str,
        value: impl std::fmt::Display,
        allowed: &'static str,
    ) -> RlError {
        RlError::Config {
            learner: self.learner,
            field,
            value: value.to_string(),
            allowed,
        }
    }

    /// In this order: `hidden`, the `learning_rates` (each in `(0, 1]`),
    /// `batch_size`, `buffer_size`, `gamma`, `tau`, `train_freq`.
    pub fn check_head(&self, learning_rates: &[(&'static str, f64)]) -> Result<(), RlError> {
        if self.hidden.is_empty() || self.hidden.iter().any(|&h| h == 0 || h > 1 << 16) {
            return Err(self.err(
                "hidden",
                format!("{:?}", self.hidden),
                "one or more widths in 1..=65536",
            ));
        }
        self.check_memory(1, 1)?;
        for &(field, v) in learning_rates {
            if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                return Err(self.err(field, v, "(0, 1]"));
            }
        }
        if self.batch_size == 0 || self.batch_size > 1 << 20 {
            return Err(self.err("batch_size", self.batch_size, "1..=1048576"));
        }
        if self.buffer_size == 0 || self.buffer_size > 1 << 31 {
            return Err(self.err("buffer_size", self.buffer_size, "1..=2^31"));
        }
        if !(self.gamma.is_finite() && (0.0..=1.0).contains(&self.gamma)) {
            return Err(self.err("gamma", self.gamma, "[0, 1]"));
        }
        if !(self.tau.is_finite() && self.tau > 0.0 && self.tau <= 1.0) {
            return Err(self.err("tau", self.tau, "(0, 1]"));
        }
        if self.train_freq == 0 {
            return Err(self.err("train_freq", self.train_freq, ">= 1"));
        }
        Ok(())
    }

    /// The memory of the replay buffer (`buffer_size`), of the networks with
    /// their targets, gradients and Adam moments (`hidden`) and of a batch's
    /// activations (`batch_size`) for `obs_dim`-wide observations and
    /// `act_dim`-wide actions, each within the machine's before anything is
    /// allocated; the error names the setting (`sac.buffer_size`) and the
    /// memory it would take. With dimensions of 1 it is a lower bound that
    /// needs no environment.
    pub fn check_memory(&self, obs_dim: usize, act_dim: usize) -> Result<(), RlError> {
        use rpsa_core::memory::{check, product};
        let key = |field: &str| format!("{}.{field}", self.learner.to_lowercase());
        // obs, next_obs (f32 × obs_dim each), action, reward, terminated.
        let buffer = product(&[self.buffer_size, obs_dim, 8])
            .saturating_add(product(&[self.buffer_size, act_dim, 4]))
            .saturating_add(product(&[self.buffer_size, 8]));
        check(&key("buffer_size"), self.buffer_size, buffer)?;
        // Weights and biases of the actor (obs -> hidden -> 2 act) and of
        // one critic (obs + act -> hidden -> 1).
        let layers = |input: usize, output: usize| -> u128 {
            let mut widths = vec![input];
            widths.extend_from_slice(self.hidden);
            widths.push(output);
            widths.windows(2).fold(0u128, |acc, w| {
                acc.saturating_add(product(&[w[0].saturating_add(1), w[1]]))
            })
        };
        let actor = layers(obs_dim, act_dim.saturating_mul(2));
        let critic = layers(obs_dim.saturating_add(act_dim), 1);
        // The actor with its gradient and two moments; the twin critics
        // with their targets, gradients and two moments; f32 each.
        let networks = actor
            .saturating_mul(4)
            .saturating_add(critic.saturating_mul(10))
            .saturating_mul(4);
        check(&key("hidden"), format!("{:?}", self.hidden), networks)?;
        // A batch's activations and their gradients through the actor and
        // the twin critics, forward and backward.
        let width = self
            .hidden
            .iter()
            .fold(obs_dim.saturating_add(act_dim), |a, &h| a.saturating_add(h));
        let activations = product(&[self.batch_size, width, 4, 6]);
        check(&key("batch_size"), self.batch_size, activations)?;
        Ok(())
    }

    /// `adam_beta1` and `adam_beta2` in `[0, 1)`, `adam_eps` finite and > 0.
    pub fn check_adam(&self) -> Result<(), RlError> {
        let [beta1, beta2, eps] = self.adam;
        for (field, v) in [("adam_beta1", beta1), ("adam_beta2", beta2)] {
            if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                return Err(self.err(field, v, "[0, 1)"));
            }
        }
        if !(eps.is_finite() && eps > 0.0) {
            return Err(self.err("adam_eps", eps, "finite and > 0"));
        }
        Ok(())
    }
}

/// `got == expected`; otherwise a length error naming `what`.
pub(crate) fn length(what: &'static str, got: usize, expected: usize) -> Result<(), RlError> {
    if got != expected {
        return Err(RlError::Dim {
            what,
            expected,
            got,
        });
    }
    Ok(())
}

/// `v` has length `n` and only finite values; the error names `what`.
pub(crate) fn finite_of_len<T: Copy + Into<f64>>(
    what: &'static str,
    v: &[T],
    n: usize,
) -> Result<(), RlError> {
    length(what, v.len(), n)?;
    if let Some(i) = v.iter().position(|&x| !x.into().is_finite()) {
        return Err(RlError::NonFiniteInput {
            what,
            index: i,
            value: v[i].into(),
        });
    }
    Ok(())
}

/// Every value of `v` finite and within `f32`'s range; the error names `what`.
pub(crate) fn within_f32(what: &'static str, v: &[f64]) -> Result<(), RlError> {
    if let Some(i) = v
        .iter()
        .position(|x| !x.is_finite() || x.abs() > f32::MAX as f64)
    {
        return Err(RlError::NonFiniteInput {
            what,
            index: i,
            value: v[i],
        });
    }
    Ok(())
}

/// `v` rounded to `f32`, after [`within_f32`].
pub(crate) fn to_f32(what: &'static str, v: &[f64]) -> Result<Vec<f32>, RlError> {
    within_f32(what, v)?;
    Ok(v.iter().map(|&x| x as f32).collect())
}

/// The lengths of a probe's `batch` (`bs` rows of `o`-wide observations and
/// `a`-wide actions) and of its `noise` (`noise_len` values).
pub(crate) fn probe_lengths(
    batch: &Batch,
    noise: &[f32],
    noise_len: usize,
    (bs, o, a): (usize, usize, usize),
) -> Result<(), RlError> {
    for (what, got, expected) in [
        ("probe batch size", batch.size, bs),
        ("probe batch obs", batch.obs.len(), bs * o),
        ("probe batch next_obs", batch.next_obs.len(), bs * o),
        ("probe batch actions", batch.actions.len(), bs * a),
        ("probe batch rewards", batch.rewards.len(), bs),
        ("probe batch terminated", batch.terminated.len(), bs),
        ("probe noise", noise.len(), noise_len),
    ] {
        length(what, got, expected)?;
    }
    Ok(())
}

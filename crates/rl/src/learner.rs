//! One interface for the off-policy learners (in the spirit of
//! Stable-Baselines3's `OffPolicyAlgorithm`) and their registry: what the
//! hybrid trainer needs of a learner, whichever it is.
//!
//! - [`OffPolicyLearner`]: act (exploration and deterministic), one gradient
//!   step from the replay buffer, the actor's flat parameters (the ES↔RL
//!   bridge, [`FlatPolicy`]), save/load of the whole state, and the
//!   collection rules every learner shares ([`Collection`]).
//! - [`build`] / [`load`]: a learner from its kind and settings, or from the
//!   bytes of [`OffPolicyLearner::save_state`]. Kinds: [`KINDS`].
//!
//! The name a learner goes by ([`OffPolicyLearner::kind`]) is the one place
//! its columns (`eval/<kind>`, `select/<kind>`, `charts/<kind>_return`) and
//! checkpoint key come from.

use rpsa_core::{Metrics, Rng};

use crate::checks::to_f32;
use crate::policy::{ActorLayout, FlatPolicy};
use crate::{ReplayBuffer, RlError, Sac, SacConfig, Td3, Td3Config};

/// The learners this build knows, by the name their configs use.
pub const KINDS: [&str; 2] = ["sac", "td3"];

/// When a learner collects and trains (SB3's `learning_starts`,
/// `train_freq`, `gradient_steps`): uniformly random actions while the step
/// count j ≤ `learning_starts`, then after each step j > `learning_starts`
/// that is a multiple of `train_freq`, `gradient_steps` updates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Collection {
    pub learning_starts: usize,
    pub train_freq: usize,
    pub gradient_steps: usize,
}

/// An off-policy actor-critic learner with a deterministic actor the ES can
/// search (a flat vector in [`crate::policy`]'s layout).
pub trait OffPolicyLearner: Send {
    /// Its registry name (`"sac"`, `"td3"`).
    fn kind(&self) -> &'static str;
    /// The actor's shapes and action bounds.
    fn actor_layout(&self) -> &ActorLayout;
    /// The actor's parameters as one flat vector, widened to `f64`: the
    /// layout's full vector for SAC (its log-std head last), the
    /// deterministic prefix for TD3. The ES searches its
    /// [`ActorLayout::deterministic_dim`] prefix either way.
    fn actor_flat_f64(&self) -> Vec<f64>;
    /// Overwrites the actor with a vector of [`actor_flat_f64`]'s length
    /// (rounded to `f32`); wrong length or non-finite values change nothing.
    ///
    /// [`actor_flat_f64`]: Self::actor_flat_f64
    fn set_actor_flat_f64(&mut self, flat: &[f64]) -> Result<(), RlError>;
    /// Clears the actor's optimiser moments.
    fn reset_actor_optimizer(&mut self);
    /// The deterministic policy as a standalone [`FlatPolicy`].
    fn flat_policy(&self) -> Result<FlatPolicy, RlError>;
    /// An exploration action for `obs` (environment scale), its noise from `rng`.
    fn act(&mut self, obs: &[f64], rng: &mut Rng) -> Result<Vec<f64>, RlError>;
    /// The deterministic action for `obs` (environment scale).
    fn act_deterministic(&self, obs: &[f64]) -> Result<Vec<f64>, RlError>;
    /// One gradient step on a batch drawn from `buffer` with `rng`; its metrics.
    fn update(&mut self, buffer: &ReplayBuffer, rng: &mut Rng) -> Result<Metrics, RlError>;
    /// Gradient steps taken.
    fn updates(&self) -> u64;
    /// What a training episode's record says of the learner beside its
    /// return (SAC: `charts/alpha`).
    fn episode_metrics(&self) -> Metrics;
    /// The collection rules of its settings.
    fn collection(&self) -> Collection;
    /// The replay buffer capacity of its settings.
    fn buffer_size(&self) -> usize;
    /// Everything needed to continue bit-exactly ([`load`] reads it back).
    fn save_state(&self) -> Result<Vec<u8>, RlError>;

    /// CEM-RL's training of one population member `x` (a vector of
    /// [`actor_flat_f64`](Self::actor_flat_f64)'s length) by the shared
    /// critic: `critic_steps` critic steps with `x` as the policy, then
    /// `actor_steps` actor steps from `x`; returns the trained actor and the
    /// mean losses. Learners that do not implement it say so (SAC and TD3
    /// do).
    fn train_member(
        &mut self,
        x: &[f64],
        critic_steps: usize,
        actor_steps: usize,
        buffer: &ReplayBuffer,
        rng: &mut Rng,
    ) -> Result<(Vec<f64>, Metrics), RlError> {
        let _ = (x, critic_steps, actor_steps, buffer, rng);
        Err(RlError::Unsupported {
            learner: self.kind(),
            what: "CEM-RL's member training (hybrid.scheme = \"cem-rl\")",
        })
    }
}

/// Settings of one learner kind.
#[derive(Debug, Clone, PartialEq)]
pub enum LearnerConfig {
    Sac(SacConfig),
    Td3(Td3Config),
}

impl LearnerConfig {
    /// The kind's registry name.
    pub fn kind(&self) -> &'static str {
        match self {
            LearnerConfig::Sac(_) => "sac",
            LearnerConfig::Td3(_) => "td3",
        }
    }

    /// The actor's hidden widths.
    pub fn hidden(&self) -> &[usize] {
        match self {
            LearnerConfig::Sac(c) => &c.hidden,
            LearnerConfig::Td3(c) => &c.hidden,
        }
    }

    pub fn validate(&self) -> Result<(), RlError> {
        match self {
            LearnerConfig::Sac(c) => c.validate(),
            LearnerConfig::Td3(c) => c.validate(),
        }
    }
}

/// A fresh learner of `config`'s kind for observations of `obs_dim` and
/// actions in `[act_low, act_high]`, its weights drawn from `seed`.
pub fn build(
    config: &LearnerConfig,
    obs_dim: usize,
    act_low: &[f64],
    act_high: &[f64],
    seed: u64,
) -> Result<Box<dyn OffPolicyLearner>, RlError> {
    Ok(match config {
        LearnerConfig::Sac(c) => Box::new(Sac::new(c.clone(), obs_dim, act_low, act_high, seed)?),
        LearnerConfig::Td3(c) => Box::new(Td3::new(c.clone(), obs_dim, act_low, act_high, seed)?),
    })
}

/// The learner of `kind` from the bytes of its `save_state`.
pub fn load(kind: &str, bytes: &[u8]) -> Result<Box<dyn OffPolicyLearner>, RlError> {
    match kind {
        "sac" => Ok(Box::new(Sac::load_state(bytes)?)),
        "td3" => Ok(Box::new(Td3::load_state(bytes)?)),
        other => Err(RlError::Checkpoint {
            what: "learner",
            reason: format!(
                "unknown learner kind {other:?}; known: {}",
                KINDS.join(", ")
            ),
        }),
    }
}

/// The [`OffPolicyLearner`] methods a learner type implements by its
/// inherent methods of the same names, and the collection rules and buffer
/// size of its config.
macro_rules! by_inherent_methods {
    ($t:ty) => {
        fn actor_layout(&self) -> &ActorLayout {
            <$t>::actor_layout(self)
        }
        fn actor_flat_f64(&self) -> Vec<f64> {
            <$t>::actor_flat_f64(self)
        }
        fn set_actor_flat_f64(&mut self, flat: &[f64]) -> Result<(), RlError> {
            <$t>::set_actor_flat_f64(self, flat)
        }
        fn reset_actor_optimizer(&mut self) {
            <$t>::reset_actor_optimizer(self)
        }
        fn flat_policy(&self) -> Result<FlatPolicy, RlError> {
            <$t>::flat_policy(self)
        }
        fn act(&mut self, obs: &[f64], rng: &mut Rng) -> Result<Vec<f64>, RlError> {
            <$t>::act(self, obs, rng)
        }
        fn act_deterministic(&self, obs: &[f64]) -> Result<Vec<f64>, RlError> {
            <$t>::act_deterministic(self, obs)
        }
        fn update(&mut self, buffer: &ReplayBuffer, rng: &mut Rng) -> Result<Metrics, RlError> {
            <$t>::update(self, buffer, rng)
        }
        fn updates(&self) -> u64 {
            <$t>::updates(self)
        }
        fn collection(&self) -> Collection {
            let c = self.config();
            Collection {
                learning_starts: c.learning_starts,
                train_freq: c.train_freq,
                gradient_steps: c.gradient_steps,
            }
        }
        fn buffer_size(&self) -> usize {
            self.config().buffer_size
        }
        fn save_state(&self) -> Result<Vec<u8>, RlError> {
            <$t>::save_state(self)
        }
        fn train_member(
            &mut self,
            x: &[f64],
            critic_steps: usize,
            actor_steps: usize,
            buffer: &ReplayBuffer,
            rng: &mut Rng,
        ) -> Result<(Vec<f64>, Metrics), RlError> {
            let x = to_f32("population member", x)?;
            let (out, m) = <$t>::train_member(self, &x, critic_steps, actor_steps, buffer, rng)?;
            Ok((out.iter().map(|&v| v as f64).collect(), m))
        }
    };
}

impl OffPolicyLearner for Sac {
    fn kind(&self) -> &'static str {
        "sac"
    }
    by_inherent_methods!(Sac);
    fn episode_metrics(&self) -> Metrics {
        let mut m = Metrics::new();
        m.set("charts/alpha", self.alpha());
        m
    }
}

impl OffPolicyLearner for Td3 {
    fn kind(&self) -> &'static str {
        "td3"
    }
    by_inherent_methods!(Td3);
    fn episode_metrics(&self) -> Metrics {
        Metrics::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_trains_a_member_from_the_vector_it_is_handed() {
        use rpsa_core::rng::derive_rng;
        let mut buffer = ReplayBuffer::new(200, 3, 2).unwrap();
        let mut r = derive_rng(1, &[2]);
        for i in 0..100 {
            let f = i as f64 / 100.0;
            let obs = [f, -f, 0.5];
            let act = [
                rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, &mut r).tanh(),
                f - 0.5,
            ];
            buffer
                .push(&obs, &act, f, &[f, f, -0.5], i % 37 == 0)
                .unwrap();
        }
        for cfg in [
            LearnerConfig::Sac(SacConfig {
                hidden: vec![8],
                batch_size: 16,
                ..SacConfig::sb3()
            }),
            LearnerConfig::Td3(Td3Config {
                hidden: vec![8],
                batch_size: 16,
                ..Td3Config::sb3_zoo()
            }),
        ] {
            let mut l = build(&cfg, 3, &[-1.0, -2.0], &[1.0, 2.0], 5).unwrap();
            let before = l.save_state().unwrap();
            // A member other than the learner's actor.
            let mut x = l.actor_flat_f64();
            for (i, v) in x.iter_mut().enumerate() {
                *v += 0.01 * ((i % 7) as f64 - 3.0);
            }
            let mut rng = derive_rng(3, &[4]);
            let (out, m) = l.train_member(&x, 5, 4, &buffer, &mut rng).unwrap();
            assert_eq!(out.len(), x.len(), "{}", cfg.kind());
            assert_ne!(out, x, "{}: the member was not trained", cfg.kind());
            assert_eq!(l.actor_flat_f64(), out, "{}", cfg.kind());
            assert_eq!(l.updates(), 5, "{}: one update per critic step", cfg.kind());
            assert!(m.get("losses/critic").is_some_and(f64::is_finite));
            assert!(m.get("losses/actor").is_some_and(f64::is_finite));
            // The same state, member and draws give the same bits.
            let mut again = load(cfg.kind(), &before).unwrap();
            let mut rng = derive_rng(3, &[4]);
            let (out2, _) = again.train_member(&x, 5, 4, &buffer, &mut rng).unwrap();
            assert_eq!(out2, out, "{}", cfg.kind());
            // A member of the wrong length changes nothing.
            assert!(l.train_member(&x[1..], 1, 1, &buffer, &mut rng).is_err());
            assert_eq!(l.actor_flat_f64(), out, "{}", cfg.kind());
        }
    }

    #[test]
    fn every_kind_builds_saves_and_loads_under_its_name() {
        for cfg in [
            LearnerConfig::Sac(SacConfig {
                hidden: vec![8],
                ..SacConfig::sb3()
            }),
            LearnerConfig::Td3(Td3Config {
                hidden: vec![8],
                ..Td3Config::sb3_zoo()
            }),
        ] {
            let l = build(&cfg, 3, &[-1.0, -2.0], &[1.0, 2.0], 5).unwrap();
            assert_eq!(l.kind(), cfg.kind());
            assert!(KINDS.contains(&l.kind()));
            let back = load(l.kind(), &l.save_state().unwrap()).unwrap();
            assert_eq!(back.save_state().unwrap(), l.save_state().unwrap());
            assert_eq!(back.actor_flat_f64(), l.actor_flat_f64());
            let det = l.actor_layout().deterministic_dim();
            assert!(l.actor_flat_f64().len() >= det);
        }
        let e = load("ppo", &[]).err().unwrap().to_string();
        assert!(e.contains("ppo") && e.contains("td3"), "{e}");
        // A SAC checkpoint is not a TD3 one.
        let sac = build(&LearnerConfig::Sac(SacConfig::sb3()), 3, &[-1.0], &[1.0], 0).unwrap();
        assert!(load("td3", &sac.save_state().unwrap()).is_err());
    }
}

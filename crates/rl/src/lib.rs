//! Off-policy reinforcement learning behind one interface
//! ([`OffPolicyLearner`], with a registry in [`learner`]): SAC and TD3 on
//! shared network kernels (`nn.rs`) and a shared actor-critic core
//! (`actor_critic.rs`: networks, optimisers, checks, checkpoint header), a
//! replay buffer, Soft Actor-Critic (its
//! gradient engines behind one trait, `engine.rs`: a fused CPU engine on the
//! `gemm` crate, and, with the cargo feature `burn`, burn's Flex backend with
//! autodiff), the actor's flat-vector view and a hand-written deterministic
//! policy over it, and a training loop over a small environment trait.
//!
//! - [`SacConfig`]: hyperparameters, presets [`SacConfig::paper`] and [`SacConfig::sb3`];
//!   [`SacEngine`] picks how a gradient step is computed.
//! - [`ReplayBuffer`]: struct-of-arrays ring buffer, seeded sampling, binary checkpoints.
//! - [`Sac`]: `act`, `act_deterministic`, `update`, `actor_flat`/`set_actor_flat`,
//!   `save_state`/`load_state`.
//! - [`Td3`], [`Td3Config`]: TD3 with SB3's defaults and the RL Zoo's exploration noise.
//! - [`FlatPolicy`], [`ActorLayout`]: the flat-vector layout (see [`policy`]).
//! - [`export`]: a policy out as safetensors or ONNX, in PyTorch's tensor layout.
//!
//! The SAC collection loop (warm-up, when updates start, evaluations) is the
//! trainer's, in `rpsa-erl` (`Trainer::sac_episode`): one loop for `rpsa
//! train --algo sac`, the hybrids' SAC episode and the learning tests.

mod actor_critic;
pub mod bench;
pub mod buffer;
#[cfg(feature = "burn")]
mod burn_engine;
mod checks;
mod codec;
pub mod config;
mod engine;
pub mod error;
pub mod export;
mod fused;
pub mod learner;
mod nn;
mod params;
pub mod policy;
pub mod sac;
pub mod td3;
#[cfg(test)]
mod testutil;

pub use buffer::{Batch, ReplayBuffer};
pub use config::{SacConfig, SacEngine};
pub use error::RlError;
pub use learner::{Collection, LearnerConfig, OffPolicyLearner};
pub use policy::{ActorLayout, Block, FlatPolicy, Scratch};
pub use sac::Sac;
pub use td3::{Td3, Td3Config};

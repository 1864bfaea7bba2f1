//! The hybrid trainer: Algorithm 1 of the RPSA-RL paper.
//!
//! One code path, four presets ([`Algo`]): `rpsa-rl` (R1-ES with RPSA + SAC),
//! `r1es-rl` (fixed λ), `r1es` (no SAC, no buffer, no gradient steps) and
//! `sac` (no ES). See [`trainer`] for one generation's data flow and the
//! decisions this crate makes where the paper is silent.

pub mod config;
pub mod dist;
pub mod error;
mod factory;
pub mod rollout;
pub mod trainer;
pub mod workers;

pub use config::{
    Algo, Budget, InjectionMode, LearnerSection, LogSection, NO_LEARNER, RunArgs, Scheme,
    TrainConfig,
};
pub use error::ErlError;
pub use trainer::{
    EnvFactory, EpisodeRecord, GenerationReport, IsaChange, RunEnd, Trainer, Trajectory,
};

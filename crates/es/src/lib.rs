//! Evolution strategies with an ask/tell interface (minimising), R1-ES
//! (eqs. 10-15 of the paper) and RPSA population-size control (eqs. 16-20).
//!
//! - [`Strategy`]: the ask/tell trait every strategy implements; [`Maximize`]
//!   wraps one to maximise (RL returns).
//! - [`R1es`]: R1-ES; [`Rmes`]: Rm-ES, R1-ES with m evolution paths;
//!   [`OpenAiEs`]: OpenAI-ES (mirrored sampling, centred ranks, Adam);
//!   [`SepCmaes`], [`Lmmaes`], [`Cem`]: the other registered kinds; [`Rpsa`]: RPSA's λ control over any [`Resizable`]
//!   strategy ([`RpsaConfig`], [`LambdaControl`]).
//! - [`DynStrategy`] and [`registry`]: any strategy by name, as a trait object.
//! - [`Driver`]: stopping, observers, checkpoints on top of ask/tell.
//! - [`functions`]: sphere, ellipsoid, rosenbrock, cigar, discus and noise.
//!
//! See `crates/es/README.md` for the decisions this crate makes where the
//! paper is silent (RPSA's sign, ranking of unequal generations, injection).

pub mod cem;
pub mod driver;
pub mod dynamic;
pub mod error;
pub mod functions;
pub mod init;
pub mod lambda;
pub mod lmmaes;
pub mod nonfinite;
pub mod openai_es;
pub mod parallel;
pub mod r1es;
pub mod ranking;
pub mod registry;
pub mod rmes;
pub mod rpsa;
pub mod sampler;
pub mod sepcmaes;
pub mod strategy;

pub use cem::{Cem, CemConfig, CemState};
pub use driver::{Checkpoint, Driver, StopReason, Stopping, Summary};
pub use dynamic::DynStrategy;
pub use error::EsError;
pub use init::InitialMean;
pub use lambda::{LambdaControl, Resizable, Rpsa, RpsaLayerState};
pub use lmmaes::{Lmmaes, LmmaesConfig, LmmaesState};
pub use openai_es::{OpenAiEs, OpenAiEsConfig, OpenAiEsState};
pub use r1es::{R1es, R1esConfig, R1esState};
pub use ranking::WeightScheme;
pub use rmes::{Rmes, RmesConfig, RmesState};
pub use rpsa::{RpsaConfig, RpsaState, SignConvention};
pub use sepcmaes::{SepCmaes, SepCmaesConfig, SepCmaesState};
pub use strategy::{Injection, Maximize, Objective, Population, Strategy};

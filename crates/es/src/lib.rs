//! Evolution strategies with an ask/tell interface (minimising), R1-ES
//! (eqs. 10-15 of the paper) and RPSA population-size control (eqs. 16-20).
//!
//! - [`Strategy`]: the ask/tell trait every strategy implements; [`Maximize`]
//!   wraps one to maximise (RL returns).
//! - [`R1es`]: R1-ES with optional RPSA ([`RpsaConfig`]).
//! - [`Driver`]: stopping, observers, checkpoints on top of ask/tell.
//! - [`functions`]: sphere, ellipsoid, rosenbrock, cigar, discus and noise.
//!
//! See `crates/es/README.md` for the decisions this crate makes where the
//! paper is silent (RPSA's sign, ranking of unequal generations, injection).

pub mod driver;
pub mod error;
pub mod functions;
pub mod init;
pub mod r1es;
pub mod ranking;
pub mod rpsa;
pub mod sampler;
pub mod strategy;

pub use driver::{Checkpoint, Driver, StopReason, Stopping, Summary};
pub use error::EsError;
pub use init::InitialMean;
pub use r1es::{R1es, R1esConfig, R1esState};
pub use ranking::WeightScheme;
pub use rpsa::{RpsaConfig, RpsaState, SignConvention};
pub use strategy::{Injection, Maximize, Objective, Population, Strategy};

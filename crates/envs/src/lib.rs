//! Environments with Gymnasium's semantics.
//!
//! The MuJoCo v5 tasks run on the real MuJoCo 3.17.0 library through
//! `mujoco-rs` (feature `mujoco`, on by default); their MJCF models are the
//! ones Gymnasium 1.4.0 ships, laid out by `scripts/setup.sh` and checked by
//! SHA-256 when loaded ([`assets`]).

pub mod error;
#[cfg(feature = "mujoco")]
pub mod assets;

pub use error::EnvError;

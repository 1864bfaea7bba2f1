//! Environments with Gymnasium's semantics.
//!
//! - [`Env`]: `reset(seed)` → first observation; `step(action)` →
//!   [`Step`] `{ obs, reward, terminated, truncated, info }`.
//! - [`make`]: environments by Gymnasium ID, wrapped in the `TimeLimit`
//!   Gymnasium registers, with constructor keyword arguments by name.
//! - Classic control ([`classic`]) in pure Rust; the MuJoCo v5 tasks run on
//!   the real MuJoCo 3.17.0 library through `mujoco-rs` (feature `mujoco`, on
//!   by default), on the MJCF models Gymnasium 1.4.0 ships, laid out by
//!   `scripts/setup.sh` and checked by SHA-256 when loaded ([`assets`]).

#[cfg(feature = "mujoco")]
pub mod assets;
#[cfg(feature = "mujoco")]
pub mod bench;
pub mod classic;
pub mod env;
pub mod error;
pub mod kwargs;
#[cfg(feature = "mujoco")]
pub mod mujoco;
pub mod numpy;
pub mod registry;
pub mod replay;
pub mod rollout;

pub use env::{BoxSpace, Env, EnvState, Info, InfoValue, Step, TimeLimit, check_action};
pub use error::EnvError;
pub use kwargs::Kwargs;
pub use numpy::ActionDtype;
pub use registry::{Registration, make, registry};
pub use replay::{Replay, ReplayInput, ReplayOptions, ReplayStep, replay};

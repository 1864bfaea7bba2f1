//! Foundations shared by every crate of rpsa-rl.
//!
//! - [`rng`]: seeded random streams derived from `(seed, stream ids...)`, so that
//!   a result never depends on the number of threads that computed it.
//! - [`fsio`]: atomic file writes (temp file, fsync, rename).
//! - [`metrics`]: key-value metric records with namespaced keys.
//! - [`rundir`]: the run directory's files, their writers and offsets.

pub mod checkpoint;
pub mod fsio;
pub mod metrics;
pub mod observers;
pub mod rng;
pub mod rundir;

pub use checkpoint::{Checkpoint, CheckpointError};
pub use fsio::{FsError, atomic_write};
pub use metrics::Metrics;
pub use rng::{Rng, derive_rng};
pub use rundir::{LogOffsets, RunDir, RunLogs};

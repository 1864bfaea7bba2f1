//! Foundations shared by every crate of rpsa-rl.
//!
//! - [`rng`]: seeded random streams derived from `(seed, stream ids...)`, so that
//!   a result never depends on the number of threads that computed it.
//! - [`fsio`]: atomic file writes (temp file, fsync, rename).
//! - [`metrics`]: key-value metric records with namespaced keys.
//! - [`rundir`]: the run directory's files, their writers and offsets.
//! - [`algo`]: the algorithms and their names, defined once.
//! - [`isa`]: the instruction-set dispatch of the hand-written kernels.
//! - [`lock`]: the lock on a run directory.
//! - [`tensorboard`]: a run's records as TensorBoard event files.

pub mod algo;
pub mod checkpoint;
pub mod fsio;
pub mod isa;
pub mod lock;
pub mod memory;
pub mod metrics;
pub mod observers;
pub mod rng;
pub mod rundir;
pub mod tensorboard;

pub use algo::{Algo, UnknownAlgo};
pub use checkpoint::{Checkpoint, CheckpointError};
pub use fsio::{FsError, atomic_write};
pub use isa::{Isa, Machine};
pub use lock::{LockError, RunLock};
pub use metrics::Metrics;
pub use rng::{Rng, derive_rng};
pub use rundir::{LogOffsets, RunDir, RunLogs};

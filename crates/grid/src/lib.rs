//! Experiment grids: algorithms × environments × seeds (× overrides), run
//! resumably as child processes of the `rpsa` binary.
//!
//! - [`spec`]: the experiment file and the plan of its runs.
//! - [`lock`]: who holds a run directory (rpsa-core's [`RunLock`](rpsa_core::RunLock)).
//! - [`status`]: the state of each run from its files, the ETA, the `--status` table.
//! - [`scheduler`]: starting and resuming runs, `parallel` at once.
//!
//! An experiment file:
//! ```toml
//! name = "pendulum_demo"
//! out = "results/pendulum_demo/runs"     # relative to the current directory
//! algos = ["rpsa-rl", "r1es-rl", "r1es", "sac"]
//! envs = ["Pendulum-v1"]
//! seeds = [0, 1, 2]
//! steps = 6000
//! parallel = 2                           # runs at once (default: the cores)
//! [overrides]                            # `--set` of every run; nested tables are dotted keys
//! "sac.hidden" = [64, 64]
//! [env_overrides."Hopper-v5"]            # only for that environment
//! "eval.every_steps" = 5000
//! [algo_overrides."r1es"]                # only for that algorithm
//! "es.sigma0" = 0.1
//! ```
//! Run directory of each run: `OUT/<env>/<algo>/seed<k>`. Each run gets
//! `threads = 1`: the grid uses the cores by running runs side by side.
//!
//! State of a run ([`status::classify`]): *done* when its last evaluation and
//! its last metrics line are at `step >= steps` (with or without its
//! checkpoint: a finished run whose logs were copied without the checkpoint
//! is never trained again); *running* when its lock file names a live
//! process; *partial* when it has a checkpoint (it is resumed with `rpsa
//! resume`); *left* otherwise: a run never started, or one with logs but no
//! checkpoint (killed before its first one, or its checkpoint lost), whose
//! files are removed before it starts again from 0; the runner says so, with
//! the step its logs had reached.
//!
//! Grids too large for one sitting can be run breadth-first: with `until = N`
//! (the file's key, or `rpsa experiment --until N`) each run trains to its
//! first checkpoint at or after N steps and stops there (`rpsa train
//! --pause-at N`); such a run is *paused* and counts as finished for that
//! sitting (so is a run whose logs reach N without a checkpoint). A later sitting with a larger `until`, or none, resumes it from
//! that checkpoint, bit for bit as if it had never stopped. `rpsa plot` and
//! `rpsa report` with `--steps N` cut every run at N for a common budget.
//! [`run_grid`] takes a run's lock exclusively and classifies it again just
//! before starting it, then hands the lock to the child it starts (see
//! [`rpsa_core::lock`]), so several processes, grids or single `rpsa
//! resume`s, can share one grid.

pub mod error;
pub mod lock;
pub mod scheduler;
pub mod spec;
pub mod status;

pub use error::{GridError, Result};
pub use lock::{LOCK_FILE, live_lock};
pub use scheduler::{
    CHILD_BLOCKED_SIGNALS, GridOutcome, LOG_FILE, NO_MPI_ENV, NoRemote, Remote, STOPPED_EXIT,
    ask_to_stop, mask_stop_signals, run_grid, run_grid_on, spawn_child,
};
pub use spec::{ExperimentSpec, RunPlan};
pub use status::{RunState, RunStatus, classify, eta_s, fmt_duration, status, status_table};

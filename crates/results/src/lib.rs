//! Everything after training: loading run directories written by `rpsa train`
//! (`run`), putting seeds on a common step grid (`curves`), statistics
//! (`stats`: mean ± std, bootstrap CI, Welch's and the paired t-test), Figure
//! 2 of the paper (`plot`), the final/AUC tables with the tests of the
//! paper's claims (`report`), and RPSA's primary test, the paired ES-mean
//! difference of RPSA-RL and R1-ES-RL (`paired`).
//!
//! The crate reads run directories as files (config.toml, eval.jsonl,
//! metrics.jsonl, timing.jsonl); it does not link the trainer, so it builds
//! and tests quickly. The experiment grids that produce those directories
//! are the `rpsa-grid` crate.

use rpsa_core::Algo;

pub mod curves;
pub mod error;
pub mod paired;
pub mod plot;
pub mod provenance;
pub mod report;
pub mod run;
pub mod stats;

pub use curves::{Band, Curve, EnvCurves, build_curves, build_curves_from};
pub use error::{Result, ResultsError};
pub use run::{
    EvalPoint, Policy, RunData, discover_runs, keep_algos, keep_envs, load_runs, load_runs_at,
    load_runs_metric, load_runs_of, load_runs_with_references, parse_reference,
};

/// The paper's algorithms in the order of its legend ([`Algo::ALL`]); others
/// follow alphabetically.
pub const ALGO_ORDER: &[&str] = &Algo::NAMES;
/// The paper's six tasks in the order of Figure 2; others follow alphabetically.
pub const ENV_ORDER: &[&str] = &[
    "HalfCheetah",
    "Hopper",
    "Walker2d",
    "Ant",
    "Swimmer",
    "Reacher",
];

/// Sort key: position in `order` by prefix match (so `Hopper-v5` matches `Hopper`), then the name.
pub(crate) fn order_key(order: &[&str], name: &str) -> (usize, String) {
    let pos = order
        .iter()
        .position(|o| name == *o || name.strip_prefix(o).is_some_and(|r| r.starts_with('-')))
        .unwrap_or(order.len());
    (pos, name.to_string())
}

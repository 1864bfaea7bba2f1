//! Who plays a run's episodes: one interface for this process's threads and
//! for MPI ranks, so that the trainer does not branch on the layout.
//!
//! - [`LocalThreads`]: the rollout environments' threads ([`run_parallel`]).
//! - [`crate::dist::Coordinator`] (its impl is in `dist.rs`): this
//!   process's threads and the serving ranks, which rebuild ES candidates
//!   from their replicas.
//!
//! Both take jobs from one [`rpsa_envs::rollout::OrderedJobs`] and return the
//! episodes in job order, so the files of a run do not depend on which.

use rpsa_envs::Env;
use rpsa_envs::rollout::Episode;

use crate::ErlError;
use crate::dist::{DistStats, EsTell};
use crate::rollout::{Job, run_parallel};

/// Plays batches of episodes for the trainer.
pub trait Workers: Send {
    /// Plays `jobs` on `envs` (and wherever else the workers reach); the
    /// episodes in job order. Jobs with a `candidate` belong to ES generation
    /// `generation`.
    fn play(
        &mut self,
        envs: &mut [Box<dyn Env>],
        jobs: &[Job<'_>],
        record: bool,
        generation: Option<u64>,
    ) -> Result<Vec<Episode>, ErlError>;

    /// Whether the workers keep ES replicas that must hear every tell
    /// ([`es_told`](Self::es_told)); the trainer builds the message only then.
    fn keeps_es_replicas(&self) -> bool {
        false
    }

    /// The ES was told a generation (workers that keep ES replicas follow).
    fn es_told(&mut self, _tell: EsTell) -> Result<(), ErlError> {
        Ok(())
    }

    /// Traffic of a run across processes (`None` in one process).
    fn stats(&self) -> Option<DistStats> {
        None
    }
}

/// This process's threads, one per rollout environment.
#[derive(Debug, Default, Clone, Copy)]
pub struct LocalThreads;

impl Workers for LocalThreads {
    fn play(
        &mut self,
        envs: &mut [Box<dyn Env>],
        jobs: &[Job<'_>],
        record: bool,
        _generation: Option<u64>,
    ) -> Result<Vec<Episode>, ErlError> {
        run_parallel(envs, jobs, record)
    }
}

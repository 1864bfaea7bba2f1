//! A small driver on top of ask/tell: stopping criteria, an observer callback
//! and checkpoints. It counts evaluations as PyPop7 does: the initial mean is
//! evaluated first (one evaluation), and a run that reaches the target stops at
//! the first evaluation at or below it, mid-generation.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use rpsa_core::Metrics;
use serde::{Deserialize, Serialize};

use crate::EsError;
use crate::strategy::{Objective, Strategy};

/// When to stop. Every criterion is optional; a run with none stops only when
/// the observer says so.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Stopping {
    /// Stop at the first evaluation at or better than this value.
    pub target: Option<f64>,
    /// Stop when this many evaluations have been made (mid-generation).
    pub max_evaluations: Option<u64>,
    /// Stop after this many generations.
    pub max_generations: Option<u64>,
    /// Stop when σ falls below this (PyPop7's `sigma_threshold`). Default 1e-12.
    pub min_sigma: Option<f64>,
}

impl Default for Stopping {
    fn default() -> Self {
        Self {
            target: None,
            max_evaluations: None,
            max_generations: None,
            min_sigma: Some(1e-12),
        }
    }
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    TargetReached,
    MaxEvaluations,
    MaxGenerations,
    SigmaTooSmall,
    /// σ became infinite, NaN or zero.
    SigmaNotFinite,
    ObserverStopped,
}

impl StopReason {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::TargetReached => "target_reached",
            Self::MaxEvaluations => "max_evaluations",
            Self::MaxGenerations => "max_generations",
            Self::SigmaTooSmall => "sigma_too_small",
            Self::SigmaNotFinite => "sigma_not_finite",
            Self::ObserverStopped => "observer_stopped",
        }
    }
}

/// The outcome of [`Driver::run`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Evaluations made, the initial mean's included.
    pub evaluations: u64,
    /// Best fitness seen (in the strategy's objective sign).
    pub best_f: f64,
    /// Where it was seen.
    pub best_x: Vec<f64>,
    /// Generations told.
    pub generations: u64,
    /// λ of the next generation.
    pub final_lambda: usize,
    pub reason: StopReason,
}

/// What a checkpoint holds: the strategy's state and the driver's counters.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint<St> {
    pub strategy: St,
    pub evaluations: u64,
    /// `inf` (`-inf` maximising) until a finite fitness is seen: written as
    /// a string ([`crate::nonfinite`]), finite values as plain numbers.
    #[serde(with = "crate::nonfinite")]
    pub best_f: f64,
    pub best_x: Vec<f64>,
    pub mean_evaluated: bool,
}

/// Runs a strategy on an objective `f(x)` until a [`Stopping`] criterion holds.
pub struct Driver<S: Strategy> {
    pub strategy: S,
    pub stopping: Stopping,
    evaluations: u64,
    best_f: f64,
    best_x: Vec<f64>,
    mean_evaluated: bool,
    checkpoint: Option<(PathBuf, u64)>,
}

impl<S: Strategy> Driver<S> {
    pub fn new(strategy: S, stopping: Stopping) -> Self {
        let worst = match strategy.objective() {
            Objective::Minimise => f64::INFINITY,
            Objective::Maximise => f64::NEG_INFINITY,
        };
        Self {
            strategy,
            stopping,
            evaluations: 0,
            best_f: worst,
            best_x: Vec::new(),
            mean_evaluated: false,
            checkpoint: None,
        }
    }

    /// Writes a checkpoint to `path` every `every` generations (atomically).
    pub fn checkpoint_every(mut self, path: impl Into<PathBuf>, every: u64) -> Self {
        self.checkpoint = Some((path.into(), every.max(1)));
        self
    }

    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    pub fn best_f(&self) -> f64 {
        self.best_f
    }

    /// The state to save.
    pub fn to_checkpoint(&self) -> Checkpoint<S::State> {
        Checkpoint {
            strategy: self.strategy.state().clone(),
            evaluations: self.evaluations,
            best_f: self.best_f,
            best_x: self.best_x.clone(),
            mean_evaluated: self.mean_evaluated,
        }
    }

    /// Restores from a checkpoint (the strategy must be built with the same
    /// configuration).
    pub fn restore(&mut self, cp: Checkpoint<S::State>) -> Result<(), EsError> {
        self.strategy.set_state(cp.strategy)?;
        self.evaluations = cp.evaluations;
        self.best_f = cp.best_f;
        self.best_x = cp.best_x;
        self.mean_evaluated = cp.mean_evaluated;
        Ok(())
    }

    /// Saves a JSON checkpoint to `path`, atomically.
    pub fn save(&self, path: &Path) -> Result<(), EsError> {
        let json =
            serde_json::to_vec(&self.to_checkpoint()).map_err(|source| EsError::Checkpoint {
                path: path.display().to_string(),
                source,
            })?;
        rpsa_core::atomic_write(path, &json)?;
        Ok(())
    }

    /// Loads a JSON checkpoint from `path` and restores it.
    pub fn load(&mut self, path: &Path) -> Result<(), EsError> {
        let bytes = rpsa_core::fsio::read(path)?;
        let cp: Checkpoint<S::State> =
            serde_json::from_slice(&bytes).map_err(|source| EsError::Checkpoint {
                path: path.display().to_string(),
                source,
            })?;
        self.restore(cp)
    }

    fn record(&mut self, f: f64, x: &[f64]) -> bool {
        let objective = self.strategy.objective();
        record(
            objective,
            self.stopping.target,
            &mut self.evaluations,
            &mut self.best_f,
            &mut self.best_x,
            f,
            x,
        )
    }

    fn out_of_evaluations(&self) -> bool {
        self.stopping
            .max_evaluations
            .is_some_and(|m| self.evaluations >= m)
    }

    fn summary(&self, reason: StopReason) -> Summary {
        Summary {
            evaluations: self.evaluations,
            best_f: self.best_f,
            best_x: self.best_x.clone(),
            generations: self.strategy.generation(),
            final_lambda: self.strategy.lambda(),
            reason,
        }
    }

    /// Runs until a stopping criterion holds. `observer` sees the metrics of
    /// every generation (the strategy's plus `es/evaluations` and
    /// `es/best_so_far_f`) and may stop the run with `ControlFlow::Break`.
    pub fn run<F, O>(&mut self, mut f: F, mut observer: O) -> Result<Summary, EsError>
    where
        F: FnMut(&[f64]) -> f64,
        O: FnMut(&Metrics) -> ControlFlow<()>,
    {
        if !self.mean_evaluated {
            let m = self.strategy.mean().to_vec();
            let fm = f(&m);
            self.mean_evaluated = true;
            self.strategy.tell_initial_fitness(fm);
            if self.record(fm, &m) {
                return Ok(self.summary(StopReason::TargetReached));
            }
        }
        let mut fitness = Vec::new();
        loop {
            if self.out_of_evaluations() {
                return Ok(self.summary(StopReason::MaxEvaluations));
            }
            if self
                .stopping
                .max_generations
                .is_some_and(|g| self.strategy.generation() >= g)
            {
                return Ok(self.summary(StopReason::MaxGenerations));
            }
            let sigma = self.strategy.sigma();
            if !(sigma.is_finite() && sigma > 0.0) {
                return Ok(self.summary(StopReason::SigmaNotFinite));
            }
            if self.stopping.min_sigma.is_some_and(|s| sigma < s) {
                return Ok(self.summary(StopReason::SigmaTooSmall));
            }
            fitness.clear();
            let objective = self.strategy.objective();
            let Self {
                strategy,
                stopping,
                evaluations,
                best_f,
                best_x,
                ..
            } = self;
            let pop = strategy.ask();
            let lambda = pop.len();
            let mut early = None;
            for (i, x) in pop.iter().enumerate() {
                let fx = f(x);
                fitness.push(fx);
                if record(
                    objective,
                    stopping.target,
                    evaluations,
                    best_f,
                    best_x,
                    fx,
                    x,
                ) {
                    early = Some(StopReason::TargetReached);
                    break;
                }
                if stopping.max_evaluations.is_some_and(|m| *evaluations >= m) && i + 1 < lambda {
                    early = Some(StopReason::MaxEvaluations);
                    break;
                }
            }
            if let Some(reason) = early {
                return Ok(self.summary(reason));
            }
            let mut metrics = self.strategy.tell(&fitness)?;
            metrics
                .set("es/evaluations", self.evaluations as f64)
                .set("es/best_so_far_f", self.best_f);
            if let Some((path, every)) = &self.checkpoint
                && self.strategy.generation().is_multiple_of(*every)
            {
                let path = path.clone();
                self.save(&path)?;
            }
            if observer(&metrics).is_break() {
                return Ok(self.summary(StopReason::ObserverStopped));
            }
        }
    }
}

/// Counts one evaluation, tracks the best, and tells whether the target is reached.
fn record(
    objective: Objective,
    target: Option<f64>,
    evaluations: &mut u64,
    best_f: &mut f64,
    best_x: &mut Vec<f64>,
    f: f64,
    x: &[f64],
) -> bool {
    *evaluations += 1;
    if objective.is_worse(*best_f, f) {
        *best_f = f;
        best_x.clear();
        best_x.extend_from_slice(x);
    }
    target.is_some_and(|t| !objective.is_worse(*best_f, t))
}

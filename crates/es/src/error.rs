//! Typed errors of the ES library.

/// Everything that can go wrong in `rpsa-es`. Each message names the field or
/// argument at fault and the allowed range.
#[derive(Debug, thiserror::Error)]
pub enum EsError {
    /// A configuration value outside its allowed range.
    #[error("invalid config: `{field}` = {value}, {allowed}")]
    InvalidConfig {
        field: &'static str,
        value: String,
        allowed: &'static str,
    },
    /// A vector of the wrong length.
    #[error("dimension mismatch for `{what}`: expected {expected}, got {got}")]
    Dimension {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// `tell` was called with a fitness vector whose length is not λ.
    #[error("fitness has {got} values, but the population asked has {expected}")]
    FitnessLength { expected: usize, got: usize },
    /// A fitness value that cannot be ranked.
    #[error("fitness[{index}] is NaN; every fitness must be a number (+inf is allowed)")]
    NanFitness { index: usize },
    /// A coordinate of a user-given vector is not finite.
    #[error("`{what}`[{index}] = {value} is not finite")]
    NonFinite {
        what: &'static str,
        index: usize,
        value: f64,
    },
    /// A quantity of the state that a `tell` left non-finite: the strategy
    /// diverged (a step size or learning rate far too large).
    #[error(
        "state {quantity}[{index}] = {value} after the tell of generation {generation} is not \
         finite (the strategy diverged: es.sigma0 or its step-size settings too large?)"
    )]
    NonFiniteState {
        quantity: &'static str,
        index: usize,
        value: f64,
        generation: u64,
    },
    /// `tell` or `inject` without a preceding `ask`.
    #[error("`{call}` called without a preceding `ask` for generation {generation}")]
    NotAsked { call: &'static str, generation: u64 },
    /// An injection index outside the population.
    #[error("injection index {index} is outside the population of {lambda}")]
    InjectIndex { index: usize, lambda: usize },
    /// More injections than candidates.
    #[error("{injections} injections do not fit into a population of {lambda}")]
    TooManyInjections { injections: usize, lambda: usize },
    /// A state handed to `set_state` that does not fit the strategy.
    #[error("incompatible state: {0}")]
    IncompatibleState(String),
    /// An unknown or ill-configured kind in the [`crate::registry`].
    #[error("{0}")]
    Registry(String),
    /// A size whose memory exceeds the machine's (λ × n).
    #[error(transparent)]
    Memory(#[from] rpsa_core::memory::TooLarge),
    /// A string that does not parse (test function, noise model, initial mean).
    #[error("cannot parse {what} from {input:?}: {expected}")]
    Parse {
        what: &'static str,
        input: String,
        expected: &'static str,
    },
    /// Checkpoint file I/O.
    #[error(transparent)]
    Fs(#[from] rpsa_core::FsError),
    /// Checkpoint (de)serialisation.
    #[error("checkpoint {path}: {source}")]
    Checkpoint {
        path: String,
        #[source]
        source: serde_json::Error,
    },
}

/// Checks that every element of `v` is finite.
pub(crate) fn check_finite(what: &'static str, v: &[f64]) -> Result<(), EsError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(EsError::NonFinite {
            what,
            index,
            value: v[index],
        }),
        None => Ok(()),
    }
}

/// Checks each `(what, vector, expected length)` of a state being restored:
/// its length first, then that every element is finite.
pub(crate) fn check_vectors(vectors: &[(&'static str, &[f64], usize)]) -> Result<(), EsError> {
    for &(what, v, expected) in vectors {
        if v.len() != expected {
            return Err(EsError::Dimension {
                what,
                expected,
                got: v.len(),
            });
        }
        check_finite(what, v)?;
    }
    Ok(())
}

/// An [`EsError::InvalidConfig`] for `field` = `value`.
pub(crate) fn bad(field: &'static str, value: String, allowed: &'static str) -> EsError {
    EsError::InvalidConfig {
        field,
        value,
        allowed,
    }
}

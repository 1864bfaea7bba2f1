//! The ask/tell interface shared by every strategy, the population buffer and
//! the [`Maximize`] adapter.
//!
//! The caller owns the loop:
//! ```
//! use rpsa_es::{R1es, R1esConfig, Strategy, functions::sphere};
//! let mut es = R1es::new(R1esConfig::default(), vec![1.0; 10], 0.5).unwrap();
//! for _ in 0..50 {
//!     let fitness: Vec<f64> = es.ask().iter().map(sphere).collect();
//!     es.tell(&fitness).unwrap();
//! }
//! assert!(sphere(es.mean()) < 1e-2);
//! ```

use rpsa_core::Metrics;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::EsError;
use crate::error::check_finite;

/// λ candidate solutions of dimension n, stored row-major in one flat buffer
/// that a strategy reuses from generation to generation (no allocation per
/// `ask` once the largest λ has been seen).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Population {
    dim: usize,
    len: usize,
    data: Vec<f64>,
}

impl Population {
    /// An empty population of vectors of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        Self {
            dim,
            len: 0,
            data: Vec::new(),
        }
    }

    /// Resizes to `len` candidates, keeping the allocation where possible.
    /// New coordinates are zero; existing ones are left as they were.
    pub fn resize(&mut self, len: usize) {
        self.len = len;
        self.data.resize(len * self.dim, 0.0);
    }

    /// Number of candidates λ.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Dimension n of each candidate.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Candidate `i` (panics if `i >= len`, like slice indexing).
    pub fn get(&self, i: usize) -> &[f64] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// Candidate `i`, mutably.
    pub fn get_mut(&mut self, i: usize) -> &mut [f64] {
        &mut self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// The candidates in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &[f64]> + '_ {
        self.as_flat().chunks_exact(self.dim.max(1)).take(self.len)
    }

    /// All candidates as one row-major slice of `len * dim` values (for
    /// `par_chunks(dim)` and similar).
    pub fn as_flat(&self) -> &[f64] {
        &self.data[..self.len * self.dim]
    }

    /// All candidates as one mutable row-major slice.
    pub fn as_flat_mut(&mut self) -> &mut [f64] {
        let n = self.len * self.dim;
        &mut self.data[..n]
    }
}

/// The direction of optimisation a fitness value is read in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
pub enum Objective {
    /// Smaller is better (every strategy in this crate, internally).
    Minimise,
    /// Larger is better (RL returns): see [`Maximize`].
    Maximise,
}

impl Objective {
    /// `true` if `a` is strictly worse than `b` in this direction.
    pub fn is_worse(self, a: f64, b: f64) -> bool {
        match self {
            Objective::Minimise => a.total_cmp(&b).is_gt(),
            Objective::Maximise => a.total_cmp(&b).is_lt(),
        }
    }
}

/// An external solution (e.g. the SAC actor of the hybrid trainer) to put into
/// the population in place of the worst candidate, with its fitness measured
/// by the caller (in the caller's sign, see [`Strategy::objective`]).
#[derive(Debug, Clone, Copy)]
pub struct Injection<'a> {
    pub x: &'a [f64],
    pub fitness: f64,
}

/// An evolution strategy with an ask/tell interface over `R^n`.
///
/// One generation is `ask` → evaluate → (`inject`) → `tell`. `ask` samples into
/// a buffer the strategy owns and reuses, and lends it out; `tell` takes the
/// fitness of those candidates in the same order. Strategies minimise; wrap one
/// in [`Maximize`] to maximise.
///
/// The trait makes no assumption about the sampling distribution or its
/// update, so OpenAI-ES (mirrored Gaussian, gradient step), CMA-ES variants
/// (full covariance) or a population-size controller can implement it as they
/// are: each keeps what it needs in its own `State`.
pub trait Strategy {
    /// Everything that changes from generation to generation, as plain
    /// serialisable data (a checkpoint).
    type State: Serialize + DeserializeOwned + Clone + std::fmt::Debug;

    /// Dimension n of the search space.
    fn dim(&self) -> usize;

    /// Population size λ of the next `ask`.
    fn lambda(&self) -> usize;

    /// Index t of the generation the next `ask` samples (0 for the first).
    fn generation(&self) -> u64;

    /// Samples the population of the current generation into the strategy's
    /// reusable buffer and lends it out. Asking twice without a `tell` gives the
    /// same population again (the samples are a function of seed, t and i).
    fn ask(&mut self) -> &Population;

    /// Replaces candidate `index` of the population asked with `x`. A strategy
    /// may bound the search step `(x − m)/σ` (R1-ES clips its Mahalanobis norm
    /// as Hansen does for CMA-ES) so that one foreign solution cannot derail
    /// the adaptation; the returned factor (≤ 1) is how much it was shortened.
    /// The fitness told for `index` must then be that of `x` itself.
    fn inject(&mut self, index: usize, x: &[f64]) -> Result<f64, EsError>;

    /// Updates the distribution from the fitness of the population asked
    /// (same order, in the sign of [`Strategy::objective`]) and returns metrics
    /// with `es/` keys.
    fn tell(&mut self, fitness: &[f64]) -> Result<Metrics, EsError>;

    /// Current mean m of the search distribution.
    fn mean(&self) -> &[f64];

    /// Current global step size σ (for stopping rules and progress lines).
    fn sigma(&self) -> f64;

    /// The state's quantities that a `tell` must leave finite, by name,
    /// besides σ (checked after every tell through [`crate::DynStrategy`]):
    /// the mean, and whatever else a strategy adapts (R1-ES's evolution path
    /// and rank rate, RPSA's ψ and λ).
    fn finite_state(&self) -> Vec<(&'static str, &[f64])> {
        vec![("mean", self.mean())]
    }

    /// The full state (checkpoint), as an owned copy.
    fn state(&self) -> Self::State;

    /// Restores a state from [`Strategy::state`] of a strategy built with the
    /// same configuration.
    fn set_state(&mut self, state: Self::State) -> Result<(), EsError>;

    /// Decodes a state written as JSON by [`crate::DynStrategy::state_bytes`]
    /// (a checkpoint). A strategy whose state layout changed overrides this to
    /// read its older layouts too.
    fn decode_state(&self, json: &[u8]) -> Result<Self::State, EsError> {
        serde_json::from_slice(json)
            .map_err(|e| EsError::IncompatibleState(format!("ES state: {e}")))
    }

    /// Threads `ask` may use to sample (`None`: the strategy's own choice).
    /// The population must not depend on it. Default: ignored.
    fn set_threads(&mut self, _threads: Option<usize>) {}

    /// The fitness of the initial mean, evaluated before the first generation.
    /// Strategies that compare consecutive generations (R1-ES's rank-based
    /// success rule, RPSA) use it as the generation before the first, as
    /// PyPop7 does (λ copies of f(m0)). Default: ignored.
    fn tell_initial_fitness(&mut self, _fitness_of_mean: f64) {}

    /// The direction in which `tell` reads fitness.
    fn objective(&self) -> Objective {
        Objective::Minimise
    }

    /// `tell` after putting each injection in place of the worst remaining
    /// candidate (worst by `fitness`, in the sign of [`Strategy::objective`]).
    /// Returns the metrics of `tell` plus `es/injected` (how many) and
    /// `es/inject_clip` (the smallest shortening factor applied).
    fn tell_with_injection(
        &mut self,
        fitness: &[f64],
        injections: &[Injection<'_>],
    ) -> Result<Metrics, EsError> {
        let lambda = self.lambda();
        if fitness.len() != lambda {
            return Err(EsError::FitnessLength {
                expected: lambda,
                got: fitness.len(),
            });
        }
        if injections.len() > lambda {
            return Err(EsError::TooManyInjections {
                injections: injections.len(),
                lambda,
            });
        }
        let objective = self.objective();
        let mut fitness = fitness.to_vec();
        let mut replaced = vec![false; lambda];
        let mut min_clip = 1.0f64;
        for inj in injections {
            if inj.fitness.is_nan() {
                return Err(EsError::NanFitness { index: lambda });
            }
            let mut worst: Option<usize> = None;
            for i in (0..lambda).filter(|&i| !replaced[i]) {
                match worst {
                    Some(w) if !objective.is_worse(fitness[i], fitness[w]) => {}
                    _ => worst = Some(i),
                }
            }
            let Some(w) = worst else {
                return Err(EsError::TooManyInjections {
                    injections: injections.len(),
                    lambda,
                });
            };
            min_clip = min_clip.min(self.inject(w, inj.x)?);
            fitness[w] = inj.fitness;
            replaced[w] = true;
        }
        let mut m = self.tell(&fitness)?;
        m.set("es/injected", injections.len() as f64);
        m.set("es/inject_clip", min_clip);
        Ok(m)
    }
}

/// Maximises with a minimising strategy: `tell` negates every fitness before
/// handing it on, and the `es/*_f` metrics are negated back, so that everything
/// the caller sees is in the caller's sign (`es/best_f` is the highest return).
///
/// This is the one place where the sign flips; use it for RL returns.
#[derive(Debug, Clone)]
pub struct Maximize<S>(pub S);

impl<S> Maximize<S> {
    pub fn new(inner: S) -> Self {
        Self(inner)
    }
    pub fn inner(&self) -> &S {
        &self.0
    }
    pub fn into_inner(self) -> S {
        self.0
    }
}

/// Metric keys holding fitness values (negated by [`Maximize`]).
const FITNESS_KEYS: [&str; 3] = ["es/best_f", "es/median_f", "es/worst_f"];

impl<S: Strategy> Strategy for Maximize<S> {
    type State = S::State;

    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn lambda(&self) -> usize {
        self.0.lambda()
    }
    fn generation(&self) -> u64 {
        self.0.generation()
    }
    fn ask(&mut self) -> &Population {
        self.0.ask()
    }
    fn inject(&mut self, index: usize, x: &[f64]) -> Result<f64, EsError> {
        self.0.inject(index, x)
    }
    fn tell(&mut self, fitness: &[f64]) -> Result<Metrics, EsError> {
        let negated: Vec<f64> = fitness.iter().map(|f| -f).collect();
        let mut m = self.0.tell(&negated)?;
        for key in FITNESS_KEYS {
            if let Some(v) = m.get(key) {
                m.set(key, -v);
            }
        }
        Ok(m)
    }
    fn mean(&self) -> &[f64] {
        self.0.mean()
    }
    fn sigma(&self) -> f64 {
        self.0.sigma()
    }
    fn state(&self) -> Self::State {
        self.0.state()
    }
    fn set_state(&mut self, state: Self::State) -> Result<(), EsError> {
        self.0.set_state(state)
    }
    fn decode_state(&self, json: &[u8]) -> Result<Self::State, EsError> {
        self.0.decode_state(json)
    }
    fn set_threads(&mut self, threads: Option<usize>) {
        self.0.set_threads(threads)
    }
    fn tell_initial_fitness(&mut self, fitness_of_mean: f64) {
        self.0.tell_initial_fitness(-fitness_of_mean)
    }
    fn objective(&self) -> Objective {
        match self.0.objective() {
            Objective::Minimise => Objective::Maximise,
            Objective::Maximise => Objective::Minimise,
        }
    }
}

/// The accessors of a strategy whose struct keeps `dim` and a `state`
/// with `lambda` and `generation` (every built-in one): `dim`, `lambda`,
/// `generation` of [`Strategy`], written once.
macro_rules! state_accessors {
    () => {
        fn dim(&self) -> usize {
            self.dim
        }
        fn lambda(&self) -> usize {
            self.state.lambda
        }
        fn generation(&self) -> u64 {
            self.state.generation
        }
    };
}
pub(crate) use state_accessors;

/// The checks of a strategy's starting point: a non-empty, finite `m0` and
/// a finite σ0 > 0. Returns the dimension n.
pub(crate) fn check_start(m0: &[f64], sigma0: f64) -> Result<usize, EsError> {
    if m0.is_empty() {
        return Err(EsError::InvalidConfig {
            field: "m0",
            value: "[]".into(),
            allowed: "allowed: at least one coordinate",
        });
    }
    check_finite("m0", m0)?;
    if !(sigma0 > 0.0 && sigma0.is_finite()) {
        return Err(EsError::InvalidConfig {
            field: "sigma0",
            value: sigma0.to_string(),
            allowed: "allowed: finite sigma0 > 0",
        });
    }
    Ok(m0.len())
}

/// The checks every strategy's `inject` makes before it touches the
/// population: a population asked, an index inside it, a finite `x` of
/// dimension `dim`.
pub(crate) fn check_inject(
    asked: bool,
    generation: u64,
    index: usize,
    lambda: usize,
    x: &[f64],
    dim: usize,
) -> Result<(), EsError> {
    if !asked {
        return Err(EsError::NotAsked {
            call: "inject",
            generation,
        });
    }
    if index >= lambda {
        return Err(EsError::InjectIndex { index, lambda });
    }
    if x.len() != dim {
        return Err(EsError::Dimension {
            what: "injected x",
            expected: dim,
            got: x.len(),
        });
    }
    check_finite("injected x", x)
}

/// The checks every strategy's `tell` makes: a population asked, one
/// fitness per candidate, no NaN.
pub(crate) fn check_tell(
    asked: bool,
    generation: u64,
    fitness: &[f64],
    lambda: usize,
) -> Result<(), EsError> {
    if !asked {
        return Err(EsError::NotAsked {
            call: "tell",
            generation,
        });
    }
    if fitness.len() != lambda {
        return Err(EsError::FitnessLength {
            expected: lambda,
            got: fitness.len(),
        });
    }
    match fitness.iter().position(|f| f.is_nan()) {
        Some(index) => Err(EsError::NanFitness { index }),
        None => Ok(()),
    }
}

/// The metrics every strategy's `tell` starts with: generation t, λ, μ and
/// the best, median and worst of the fitness `ranked` (ascending), σ after
/// the update.
pub(crate) fn generation_metrics(t: u64, mu: usize, ranked: &[f64], sigma: f64) -> Metrics {
    let lambda = ranked.len();
    let mut m = Metrics::new();
    m.set("es/generation", t as f64)
        .set("es/lambda", lambda as f64)
        .set("es/mu", mu as f64)
        .set("es/best_f", ranked[0])
        .set("es/median_f", ranked[lambda / 2])
        .set("es/worst_f", ranked[lambda - 1])
        .set("es/sigma", sigma);
    m
}

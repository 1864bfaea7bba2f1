//! R1-ES (Li & Zhang, IEEE TEVC 2018): eqs. (10)-(15) of the paper and
//! Algorithm 1, lines 7-19. RPSA's population-size control (eqs. 16-20) is a
//! layer over it, [`crate::Rpsa`]: R1-ES takes a new λ between generations
//! through [`crate::Resizable`].
//!
//! The covariance is `C = (1 − c_cov) I + c_cov p pᵀ`, never formed: sampling,
//! the update and the injection norm are O(n) per candidate.
//!
//! Differences from the paper as printed, all following Li & Zhang and
//! PyPop7's `R1ES` (0.0.82):
//! - eq. (12) prints `√(c(2−c)) μ_w`; the original has `√(c(2−c) μ_w)`, which
//!   keeps `p` at unit scale under random selection. We use the original.
//! - the success rule (eq. 13) ranks the best μ of the previous and of the
//!   current generation in their merged set of 2μ values (Algorithm 1 line 16
//!   says "F_t, F_{t+1}"); when λ changes (RPSA) the two μ may differ, and the best
//!   `min(μ_t, μ_{t+1})` of each are compared, with the weights of the smaller
//!   generation.
//! - the generation before the first is λ copies of f(m0) when the caller hands
//!   it in with [`Strategy::tell_initial_fitness`] (PyPop7 evaluates the initial
//!   mean first); without it, the first `tell` leaves σ, s and λ unchanged.

use rpsa_core::Metrics;
use rpsa_core::rng::streams;
use serde::{Deserialize, Serialize};

use crate::EsError;
use crate::error::check_finite;
use crate::lambda::Resizable;
use crate::parallel::{Rows, sampling_threads};
use crate::ranking::{
    WeightScheme, argsort, parents, recombination_weights, success_rank_difference,
};
use crate::sampler::NormalStream;
use crate::strategy::{Population, Strategy, check_inject, generation_metrics};

/// Parameters of R1-ES; `Default` holds Li & Zhang's values. Unknown keys are
/// an error. The initial mean m0 and step size σ0 are arguments of
/// [`R1es::new`], as they are problem-specific.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct R1esConfig {
    /// Seed of every random draw (generation t, candidate i use the stream
    /// `(seed, ES, t, i)`).
    pub seed: u64,
    /// Initial population size λ ≥ 2; `None`: 4 + ⌊3 ln n⌋.
    pub lambda: Option<usize>,
    /// Learning rate of the rank-one covariance; `None`: 1/(3√n + 5).
    pub c_cov: Option<f64>,
    /// Learning rate of the evolution path (eq. 12); `None`: 2/(n + 7).
    pub c: Option<f64>,
    /// Learning rate of the cumulative rank rate (eq. 14). Default 0.3.
    pub c_s: f64,
    /// Target rank difference q* (eq. 14). Default 0.3.
    pub q_star: f64,
    /// Step-size damping d_σ (eq. 15). Default 1.
    pub d_sigma: f64,
    /// Anchor of the log-linear weights. Default Li & Zhang's ln(μ+1).
    pub weights: WeightScheme,
    /// Whether [`Strategy::inject`] shortens an injected solution's search
    /// step `(x − m)/σ` to Mahalanobis norm `√n + 2n/(n + 2)` (Hansen 2011;
    /// default `true`), or puts it in as it is: the paper's plain replacement
    /// of the worst candidate (Algorithm 1 line 29). Left out of a written
    /// config when `true`.
    #[serde(skip_serializing_if = "is_true")]
    pub clip_injection: bool,
}

fn is_true(b: &bool) -> bool {
    *b
}

impl Default for R1esConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            lambda: None,
            c_cov: None,
            c: None,
            c_s: 0.3,
            q_star: 0.3,
            d_sigma: 1.0,
            weights: WeightScheme::LiZhang,
            clip_injection: true,
        }
    }
}

pub use crate::parallel::PARALLEL_MIN_COORDS;

/// Coordinates per block when sampling (m and p of a block stay in L1/L2).
const SAMPLE_BLOCK: usize = 2048;

/// Default population size 4 + ⌊3 ln n⌋.
pub fn default_lambda(dim: usize) -> usize {
    4 + (3.0 * (dim as f64).ln()).floor() as usize
}

/// Everything R1-ES changes from generation to generation: plain data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct R1esState {
    /// Index t of the next generation to sample.
    pub generation: u64,
    /// Mean m_t.
    #[serde(with = "crate::nonfinite::vec")]
    pub mean: Vec<f64>,
    /// Step size σ_t.
    #[serde(with = "crate::nonfinite")]
    pub sigma: f64,
    /// Evolution path (principal search direction) p_t.
    #[serde(with = "crate::nonfinite::vec")]
    pub path: Vec<f64>,
    /// Cumulative rank rate s_t (eq. 14).
    #[serde(with = "crate::nonfinite")]
    pub s: f64,
    /// Population size λ_t of the next generation.
    pub lambda: usize,
    /// Fitness of the previous generation, sorted ascending (F_t); empty before
    /// the first generation unless [`Strategy::tell_initial_fitness`] was used.
    /// Non-finite values (a fitness of `inf`) are written as strings
    /// ([`crate::nonfinite`]); finite ones as plain numbers.
    #[serde(with = "crate::nonfinite::vec")]
    pub prev_fitness: Vec<f64>,
    /// The `rpsa` entry of states written when RPSA lived inside R1-ES: read
    /// and dropped (RPSA's state is now [`crate::Rpsa`]'s, which takes it
    /// over from such a state), never written.
    #[serde(default, rename = "rpsa", skip_serializing)]
    pub legacy_rpsa: Option<serde_json::Value>,
}

/// R1-ES over `R^n`, minimising. See the module docs.
#[derive(Debug, Clone)]
pub struct R1es {
    cfg: R1esConfig,
    dim: usize,
    c_cov: f64,
    c: f64,
    state: R1esState,
    // Derived from state.lambda, recomputed when it changes.
    weights: Vec<f64>,
    mu_eff: f64,
    // Reusable buffers.
    pop: Population,
    asked: bool,
    idx: Vec<usize>,
    sorted: Vec<f64>,
    new_mean: Vec<f64>,
    threads: Option<usize>,
}

impl R1es {
    /// A new R1-ES from a configuration, initial mean `m0` (its length is n) and
    /// initial step size `sigma0 > 0`.
    pub fn new(cfg: R1esConfig, m0: Vec<f64>, sigma0: f64) -> Result<Self, EsError> {
        let dim = m0.len();
        let bad = |field, value: String, allowed| {
            Err(EsError::InvalidConfig {
                field,
                value,
                allowed,
            })
        };
        if dim == 0 {
            return bad("m0", "[]".into(), "allowed: at least one coordinate");
        }
        check_finite("m0", &m0)?;
        if !(sigma0 > 0.0 && sigma0.is_finite()) {
            return bad("sigma0", sigma0.to_string(), "allowed: finite sigma0 > 0");
        }
        let lambda = cfg.lambda.unwrap_or_else(|| default_lambda(dim));
        if lambda < 2 {
            return bad("lambda", lambda.to_string(), "allowed: lambda >= 2");
        }
        let n = dim as f64;
        let c_cov = cfg.c_cov.unwrap_or(1.0 / (3.0 * n.sqrt() + 5.0));
        let c = cfg.c.unwrap_or(2.0 / (n + 7.0));
        if !(c_cov > 0.0 && c_cov < 1.0) {
            return bad("c_cov", c_cov.to_string(), "allowed: 0 < c_cov < 1");
        }
        if !(c > 0.0 && c <= 1.0) {
            return bad("c", c.to_string(), "allowed: 0 < c <= 1");
        }
        if !(cfg.c_s > 0.0 && cfg.c_s <= 1.0) {
            return bad("c_s", cfg.c_s.to_string(), "allowed: 0 < c_s <= 1");
        }
        if !(cfg.q_star > 0.0 && cfg.q_star < 1.0) {
            return bad("q_star", cfg.q_star.to_string(), "allowed: 0 < q_star < 1");
        }
        if !(cfg.d_sigma > 0.0 && cfg.d_sigma.is_finite()) {
            return bad(
                "d_sigma",
                cfg.d_sigma.to_string(),
                "allowed: finite d_sigma > 0",
            );
        }
        let state = R1esState {
            generation: 0,
            mean: m0,
            sigma: sigma0,
            path: vec![0.0; dim],
            s: 0.0,
            lambda,
            prev_fitness: Vec::new(),
            legacy_rpsa: None,
        };
        let (weights, mu_eff) = recombination_weights(lambda, cfg.weights);
        Ok(Self {
            cfg,
            dim,
            c_cov,
            c,
            state,
            weights,
            mu_eff,
            pop: Population::new(dim),
            asked: false,
            idx: Vec::new(),
            sorted: Vec::new(),
            new_mean: vec![0.0; dim],
            threads: None,
        })
    }

    pub fn config(&self) -> &R1esConfig {
        &self.cfg
    }

    /// The state, borrowed ([`Strategy::state`] gives a copy).
    pub fn state_ref(&self) -> &R1esState {
        &self.state
    }

    /// c_cov in use.
    pub fn c_cov(&self) -> f64 {
        self.c_cov
    }

    /// c in use.
    pub fn c(&self) -> f64 {
        self.c
    }

    /// The recombination weights of the current λ.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// μ_eff = 1/Σw² of the current λ.
    pub fn mu_eff(&self) -> f64 {
        self.mu_eff
    }

    /// Threads `ask` may use to sample the population; `None` (the default):
    /// as many as the machine has, for populations of at least
    /// [`PARALLEL_MIN_COORDS`] coordinates. The population is the same
    /// whatever the number (each candidate has its own stream).
    pub fn set_threads(&mut self, threads: Option<usize>) {
        self.threads = threads.map(|t| t.max(1));
    }

    /// Samples candidates `first..first + rows.len()/n` of generation `t` into
    /// `rows` (Algorithm 1 lines 7-8): `x = m + σ (√(1−c_cov) z + √c_cov r p)`,
    /// z ~ N(0, I), r ~ N(0, 1), all from the normal stream `(seed, ES, t, i)`
    /// of candidate i: r first, then z_1..z_n. Coordinates are visited in
    /// blocks across the candidates, so m and p are read from cache once per
    /// block rather than once per candidate.
    #[allow(clippy::too_many_arguments)]
    fn sample_rows(
        seed: u64,
        t: u64,
        first: usize,
        mean: &[f64],
        path: &[f64],
        a: f64,
        b0: f64,
        rows: &mut [f64],
    ) {
        let n = mean.len();
        let mut cands: Vec<(NormalStream, f64, &mut [f64])> = rows
            .chunks_exact_mut(n)
            .enumerate()
            .map(|(k, row)| {
                let mut st = NormalStream::new(seed, &[streams::ES, t, (first + k) as u64]);
                let r = st.next_normal();
                (st, b0 * r, row)
            })
            .collect();
        let mut lo = 0;
        while lo < n {
            let hi = (lo + SAMPLE_BLOCK).min(n);
            for (st, b, row) in cands.iter_mut() {
                st.fill_affine(&mut row[lo..hi], &mean[lo..hi], &path[lo..hi], a, *b);
            }
            lo = hi;
        }
    }

    /// Samples the population of the current generation (λ candidates,
    /// row-major) into `rows`: what [`Strategy::ask`] puts into its own buffer.
    fn sample_into(&self, rows: &mut [f64]) {
        let lambda = self.state.lambda;
        let t = self.state.generation;
        let n = self.dim;
        let seed = self.cfg.seed;
        let a = self.state.sigma * (1.0 - self.c_cov).sqrt();
        let b0 = self.state.sigma * self.c_cov.sqrt();
        let (mean, path) = (&self.state.mean[..], &self.state.path[..]);
        let threads = sampling_threads(self.threads, lambda, n);
        Rows::new(lambda, [rows]).per_group(threads, |first, [mine]| {
            Self::sample_rows(seed, t, first, mean, path, a, b0, mine)
        });
    }

    /// Eqs. (11)-(20) from the fitness of the population `pop` (λ rows of n,
    /// row-major); `check_parents` checks that the μ rows recombined are
    /// finite (a population that did not come from [`Strategy::ask`]).
    fn tell_rows(
        &mut self,
        pop: &[f64],
        fitness: &[f64],
        check_parents: bool,
    ) -> Result<Metrics, EsError> {
        let lambda = self.state.lambda;
        if fitness.len() != lambda {
            return Err(EsError::FitnessLength {
                expected: lambda,
                got: fitness.len(),
            });
        }
        if let Some(index) = fitness.iter().position(|f| f.is_nan()) {
            return Err(EsError::NanFitness { index });
        }
        let mu = self.weights.len();
        let sigma = self.state.sigma;

        if pop.len() != lambda * self.dim {
            return Err(EsError::Dimension {
                what: "population",
                expected: lambda * self.dim,
                got: pop.len(),
            });
        }

        // Line 13: sort.
        argsort(fitness, &mut self.idx);
        self.sorted.clear();
        self.sorted.extend(self.idx.iter().map(|&i| fitness[i]));
        if check_parents {
            // The rows recombination reads (a caller's population may hold anything).
            for &i in &self.idx[..mu] {
                check_finite("population row", &pop[i * self.dim..(i + 1) * self.dim])?;
            }
        }

        // Eq. (11) / line 14: m_{t+1} = Σ_{i≤μ} w_i x_{i:λ}, and eq. (12) /
        // line 15 (with √(c(2−c)μ_w), see the module docs), in blocks of
        // coordinates so that the new mean and the path stay in cache.
        let p1 = 1.0 - self.c;
        let p2 = (self.c * (2.0 - self.c) * self.mu_eff).sqrt();
        let mut path_sq = 0.0;
        let n = self.dim;
        let mut lo = 0;
        while lo < n {
            let hi = (lo + SAMPLE_BLOCK).min(n);
            let nm = &mut self.new_mean[lo..hi];
            nm.iter_mut().for_each(|v| *v = 0.0);
            for (k, &w) in self.weights.iter().enumerate() {
                let x = &pop[self.idx[k] * n..(self.idx[k] + 1) * n][lo..hi];
                for (v, xi) in nm.iter_mut().zip(x) {
                    *v += w * xi;
                }
            }
            for ((p, nm), m) in self.state.path[lo..hi]
                .iter_mut()
                .zip(&*nm)
                .zip(&self.state.mean[lo..hi])
            {
                *p = p1 * *p + p2 * (nm - m) / sigma;
                path_sq += *p * *p;
            }
            lo = hi;
        }
        std::mem::swap(&mut self.state.mean, &mut self.new_mean);

        let t = self.state.generation;
        let mut q = f64::NAN;
        if !self.state.prev_fitness.is_empty() {
            // Eqs. (13)-(15) / lines 16-19.
            let prev = &self.state.prev_fitness;
            let prev_lambda = prev.len();
            let (wq, _) = if parents(prev_lambda) < mu {
                recombination_weights(prev_lambda, self.cfg.weights)
            } else {
                (self.weights.clone(), self.mu_eff)
            };
            q = success_rank_difference(prev, &self.sorted, &wq); // eq. (13)
            self.state.s =
                (1.0 - self.cfg.c_s) * self.state.s + self.cfg.c_s * (q - self.cfg.q_star); // eq. (14)
            self.state.sigma = sigma * (self.state.s / self.cfg.d_sigma).exp(); // eq. (15)
        }
        std::mem::swap(&mut self.state.prev_fitness, &mut self.sorted);
        self.state.generation += 1;
        self.asked = false;

        let mut metrics = generation_metrics(t, mu, &self.state.prev_fitness, self.state.sigma);
        metrics
            .set("es/q", q)
            .set("es/s", self.state.s)
            .set("es/path_norm", path_sq.sqrt());
        Ok(metrics)
    }

    /// The population of the current generation written into `out` (λ·n
    /// values, row-major): the values [`Strategy::ask`] would lend, for a
    /// caller that owns the array (the Python binding samples straight into
    /// NumPy's). Leaves the strategy's own buffer alone.
    pub fn ask_into(&self, out: &mut [f64]) -> Result<(), EsError> {
        let expected = self.state.lambda * self.dim;
        if out.len() != expected {
            return Err(EsError::Dimension {
                what: "ask_into buffer",
                expected,
                got: out.len(),
            });
        }
        self.sample_into(out);
        Ok(())
    }

    /// [`Strategy::tell`] with the population in `pop` (λ·n values,
    /// row-major) in place of the one `ask` lent: each row is used as it is
    /// (a row the caller changed enters unclipped, as in pycma's
    /// `tell(solutions, f)`); the rows recombined must be finite. Needs no
    /// preceding `ask`.
    pub fn tell_population(&mut self, pop: &[f64], fitness: &[f64]) -> Result<Metrics, EsError> {
        let r = self.tell_rows(pop, fitness, true);
        if r.is_ok() {
            self.asked = false;
        }
        r
    }

    /// Squared Mahalanobis norm `yᵀ C⁻¹ y` for `C = a I + b p pᵀ`
    /// (Sherman-Morrison, O(n)).
    fn mahalanobis_sq(&self, y: &[f64]) -> f64 {
        let a = 1.0 - self.c_cov;
        let b = self.c_cov;
        let (mut yy, mut py, mut pp) = (0.0, 0.0, 0.0);
        for (&yi, &pi) in y.iter().zip(&self.state.path) {
            yy += yi * yi;
            py += pi * yi;
            pp += pi * pi;
        }
        ((yy - b * py * py / (a + b * pp)) / a).max(0.0)
    }

    /// Sets λ and recomputes μ, the weights and μ_eff.
    fn resize(&mut self, lambda: usize) {
        self.state.lambda = lambda;
        let (w, mu_eff) = recombination_weights(lambda, self.cfg.weights);
        self.weights = w;
        self.mu_eff = mu_eff;
    }
}

impl Resizable for R1es {
    fn set_lambda(&mut self, lambda: usize) -> Result<(), EsError> {
        if lambda < 2 {
            return Err(EsError::InvalidConfig {
                field: "lambda",
                value: lambda.to_string(),
                allowed: "allowed: lambda >= 2",
            });
        }
        if lambda != self.state.lambda {
            self.resize(lambda);
            self.asked = false;
        }
        Ok(())
    }

    fn ranked_fitness(&self) -> &[f64] {
        &self.state.prev_fitness
    }
}

impl Strategy for R1es {
    type State = R1esState;

    crate::strategy::state_accessors!();

    fn finite_state(&self) -> Vec<(&'static str, &[f64])> {
        let st = &self.state;
        vec![
            ("mean", &st.mean),
            ("path", &st.path),
            ("s", std::slice::from_ref(&st.s)),
        ]
    }

    fn ask(&mut self) -> &Population {
        if !self.asked {
            let mut pop = std::mem::take(&mut self.pop);
            pop.resize(self.state.lambda);
            self.sample_into(pop.as_flat_mut());
            self.pop = pop;
            self.asked = true;
        }
        &self.pop
    }

    fn inject(&mut self, index: usize, x: &[f64]) -> Result<f64, EsError> {
        let st = &self.state;
        check_inject(self.asked, st.generation, index, st.lambda, x, self.dim)?;
        // Hansen (2011), "Injecting external solutions into CMA-ES": the step
        // y = (x − m)/σ is shortened to Mahalanobis norm at most
        // c_y = √n + 2n/(n + 2).
        let sigma = self.state.sigma;
        let y: Vec<f64> = x
            .iter()
            .zip(&self.state.mean)
            .map(|(xi, mi)| (xi - mi) / sigma)
            .collect();
        let n = self.dim as f64;
        let c_y = n.sqrt() + 2.0 * n / (n + 2.0);
        let norm = self.mahalanobis_sq(&y).sqrt();
        let factor = if self.cfg.clip_injection && norm > c_y {
            c_y / norm
        } else {
            1.0
        };
        let row = self.pop.get_mut(index);
        for ((o, yi), mi) in row.iter_mut().zip(&y).zip(&self.state.mean) {
            *o = mi + sigma * factor * yi;
        }
        Ok(factor)
    }

    fn tell(&mut self, fitness: &[f64]) -> Result<Metrics, EsError> {
        if !self.asked {
            return Err(EsError::NotAsked {
                call: "tell",
                generation: self.state.generation,
            });
        }
        let pop = std::mem::take(&mut self.pop);
        let r = self.tell_rows(pop.as_flat(), fitness, false);
        self.pop = pop;
        r
    }

    fn mean(&self) -> &[f64] {
        &self.state.mean
    }

    fn sigma(&self) -> f64 {
        self.state.sigma
    }

    fn state(&self) -> R1esState {
        self.state.clone()
    }

    fn set_threads(&mut self, threads: Option<usize>) {
        R1es::set_threads(self, threads)
    }

    fn set_state(&mut self, state: R1esState) -> Result<(), EsError> {
        if state.mean.len() != self.dim {
            return Err(EsError::Dimension {
                what: "state.mean",
                expected: self.dim,
                got: state.mean.len(),
            });
        }
        if state.path.len() != self.dim {
            return Err(EsError::Dimension {
                what: "state.path",
                expected: self.dim,
                got: state.path.len(),
            });
        }
        check_finite("state.mean", &state.mean)?;
        check_finite("state.path", &state.path)?;
        // σ may have overflowed to inf or underflowed to 0 in a run (the
        // `sigma_not_finite` stop of the driver and rpsa.R1ES): such a state
        // is restored as it was written.
        if state.sigma.is_nan() || state.sigma < 0.0 {
            return Err(EsError::IncompatibleState(format!(
                "sigma = {} must be >= 0",
                state.sigma
            )));
        }
        if state.lambda < 2 {
            return Err(EsError::IncompatibleState(format!(
                "lambda = {} must be >= 2",
                state.lambda
            )));
        }
        if state.prev_fitness.iter().any(|f| f.is_nan()) {
            return Err(EsError::IncompatibleState(
                "prev_fitness contains NaN".into(),
            ));
        }
        let lambda = state.lambda;
        self.state = R1esState {
            legacy_rpsa: None,
            ..state
        };
        self.resize(lambda);
        self.asked = false;
        Ok(())
    }

    fn tell_initial_fitness(&mut self, fitness_of_mean: f64) {
        if self.state.generation == 0
            && self.state.prev_fitness.is_empty()
            && !fitness_of_mean.is_nan()
        {
            self.state.prev_fitness = vec![fitness_of_mean; self.state.lambda];
        }
    }
}

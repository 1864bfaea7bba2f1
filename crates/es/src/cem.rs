//! The diagonal cross-entropy method of CEM-RL (Pourchot & Sigaud 2019,
//! "CEM-RL: Combining evolutionary and gradient-based methods for policy
//! search", ICLR; the `sepCEM` class of its code, after de Boer et al.'s CEM
//! with Szita & Lőrincz's additive noise): a Gaussian `N(μ, diag(c))` whose
//! mean and variances are re-estimated from the best half of each
//! generation, plus a decaying noise floor.
//!
//! Generation t samples `x_k = μ + √c ⊙ ε_k`; with antithetic sampling (the
//! paper's runs, an even λ) `ε_{k + λ/2} = −ε_k`. With the `p = ⌊λ·elite_frac⌋`
//! best (weights `w_i ∝ ln((p + 1)/i)`, Σw = 1):
//! - `ε_t = τ ε_{t−1} + (1 − τ) ε_end` (the damping, applied first);
//! - `z_i = x_{i:λ} − μ`, `μ ← Σ w_i x_{i:λ}`;
//! - `c ← (1/p) Σ w_i z_i² + ε_t`, coordinate-wise: the code's
//!   `1 / parents * weights @ (z * z)` (with weights that sum to 1, a
//!   weighted variance divided once more by p; kept as the paper's runs had it).
//!
//! Defaults are the paper's (Table 3) and its code's: λ = 10, elite fraction
//! 0.5, initial variance 1e-3 (`sigma_init`; here σ0² with σ0 the standard
//! deviation every strategy of the registry takes, so σ0 = √1e-3 ≈ 0.0316
//! reproduces it), damping 1e-3 → 1e-5 at τ = 0.95, antithetic sampling.
//! σ as reported (`es/sigma`) is √(mean c).
//!
//! Normals come from this crate's per-candidate streams `(seed, ES, t, k)`;
//! the update is checked to 1e-12 against a NumPy transcription of `sepCEM`
//! (`scripts/reference/cem/cem_numpy.py`, `tests/cem_reference.rs`), given
//! the same populations.

use rpsa_core::Metrics;
use rpsa_core::rng::streams;
use serde::{Deserialize, Serialize};

use crate::EsError;
use crate::error::bad;
use crate::error::check_vectors;
use crate::lambda::Resizable;
use crate::ranking::argsort;
use crate::sampler::NormalStream;
use crate::strategy::{Population, Strategy, check_inject, check_tell, generation_metrics};

/// Parameters of the diagonal CEM; the defaults are CEM-RL's (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CemConfig {
    /// Seed of every draw (generation t, candidate k: stream `(seed, ES, t, k)`).
    pub seed: u64,
    /// Population size λ ≥ 2.
    pub lambda: usize,
    /// Share of the population that re-estimates the distribution, in (0, 1].
    pub elite_frac: f64,
    /// Initial noise floor ε_0 added to the variances.
    pub damp: f64,
    /// The floor ε_end the damping decays to.
    pub damp_limit: f64,
    /// Decay factor τ of the damping per generation.
    pub damp_tau: f64,
    /// Mirrored pairs `ε, −ε` (needs an even λ).
    pub antithetic: bool,
}

impl Default for CemConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            lambda: 10,
            elite_frac: 0.5,
            damp: 1e-3,
            damp_limit: 1e-5,
            damp_tau: 0.95,
            antithetic: true,
        }
    }
}

/// Everything the CEM changes from generation to generation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CemState {
    pub generation: u64,
    pub mean: Vec<f64>,
    /// The diagonal of the covariance, c.
    pub var: Vec<f64>,
    /// The current noise floor ε_t.
    pub damp: f64,
    pub lambda: usize,
    /// Fitness of the generation last told, sorted ascending.
    pub ranked: Vec<f64>,
}

/// The diagonal CEM over `R^n`, minimising (module docs).
#[derive(Debug, Clone)]
pub struct Cem {
    cfg: CemConfig,
    dim: usize,
    state: CemState,
    weights: Vec<f64>,
    pop: Population,
    asked: bool,
    idx: Vec<usize>,
}

/// CEM-RL's weights `w_i ∝ ln((p + 1)/i)`, i = 1..=p, normalised to sum 1.
fn weights(parents: usize) -> Vec<f64> {
    let p = parents as f64;
    let w: Vec<f64> = (1..=parents).map(|i| ((p + 1.0) / i as f64).ln()).collect();
    let s: f64 = w.iter().sum();
    w.into_iter().map(|x| x / s).collect()
}

impl Cem {
    /// Starts at `m0` with every variance `sigma0²`.
    pub fn new(cfg: CemConfig, m0: Vec<f64>, sigma0: f64) -> Result<Self, EsError> {
        let dim = crate::strategy::check_start(&m0, sigma0)?;
        Self::check(&cfg, cfg.lambda)?;
        let state = CemState {
            generation: 0,
            mean: m0,
            var: vec![sigma0 * sigma0; dim],
            damp: cfg.damp,
            lambda: cfg.lambda,
            ranked: Vec::new(),
        };
        Ok(Self {
            weights: weights(Self::parents(&cfg, cfg.lambda)),
            cfg,
            dim,
            state,
            pop: Population::new(dim),
            asked: false,
            idx: Vec::new(),
        })
    }

    fn parents(cfg: &CemConfig, lambda: usize) -> usize {
        ((lambda as f64 * cfg.elite_frac).floor() as usize).max(1)
    }

    fn check(cfg: &CemConfig, lambda: usize) -> Result<(), EsError> {
        if !(2..=1 << 20).contains(&lambda) {
            return Err(bad(
                "lambda",
                lambda.to_string(),
                "allowed: 2 <= lambda <= 2^20",
            ));
        }
        if cfg.antithetic && !lambda.is_multiple_of(2) {
            return Err(bad(
                "lambda",
                lambda.to_string(),
                "allowed: an even lambda with antithetic = true",
            ));
        }
        if !(cfg.elite_frac > 0.0 && cfg.elite_frac <= 1.0) {
            return Err(bad(
                "elite_frac",
                cfg.elite_frac.to_string(),
                "allowed: elite_frac in (0, 1]",
            ));
        }
        for (field, v) in [("damp", cfg.damp), ("damp_limit", cfg.damp_limit)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(field, v.to_string(), "allowed: finite and >= 0"));
            }
        }
        if !(0.0..=1.0).contains(&cfg.damp_tau) {
            return Err(bad(
                "damp_tau",
                cfg.damp_tau.to_string(),
                "allowed: damp_tau in [0, 1]",
            ));
        }
        Ok(())
    }

    pub fn config(&self) -> &CemConfig {
        &self.cfg
    }

    /// The diagonal of the covariance.
    pub fn variances(&self) -> &[f64] {
        &self.state.var
    }

    /// The current noise floor ε_t.
    pub fn damp(&self) -> f64 {
        self.state.damp
    }
}

impl Strategy for Cem {
    type State = CemState;

    crate::strategy::state_accessors!();

    fn finite_state(&self) -> Vec<(&'static str, &[f64])> {
        vec![("mean", &self.state.mean), ("var", &self.state.var)]
    }

    fn ask(&mut self) -> &Population {
        if !self.asked {
            let (lambda, n) = (self.state.lambda, self.dim);
            self.pop.resize(lambda);
            let t = self.state.generation;
            let drawn = if self.cfg.antithetic {
                lambda / 2
            } else {
                lambda
            };
            let mut eps = vec![0.0; n];
            for k in 0..drawn {
                NormalStream::new(self.cfg.seed, &[streams::ES, t, k as u64]).fill(&mut eps);
                let st = &self.state;
                for (x, ((&e, &m), &v)) in self
                    .pop
                    .get_mut(k)
                    .iter_mut()
                    .zip(eps.iter().zip(&st.mean).zip(&st.var))
                {
                    *x = m + e * v.sqrt();
                }
                if self.cfg.antithetic {
                    for (x, ((&e, &m), &v)) in self
                        .pop
                        .get_mut(k + drawn)
                        .iter_mut()
                        .zip(eps.iter().zip(&st.mean).zip(&st.var))
                    {
                        *x = m + (-e) * v.sqrt();
                    }
                }
            }
            self.asked = true;
        }
        &self.pop
    }

    /// Takes `x` as candidate `index` as it is (factor 1): CEM-RL's trained
    /// actors return to the distribution unclipped.
    fn inject(&mut self, index: usize, x: &[f64]) -> Result<f64, EsError> {
        let st = &self.state;
        check_inject(self.asked, st.generation, index, st.lambda, x, self.dim)?;
        self.pop.get_mut(index).copy_from_slice(x);
        Ok(1.0)
    }

    fn tell(&mut self, fitness: &[f64]) -> Result<Metrics, EsError> {
        let lambda = self.state.lambda;
        check_tell(self.asked, self.state.generation, fitness, lambda)?;
        let n = self.dim;
        argsort(fitness, &mut self.idx);
        let tau = self.cfg.damp_tau;
        self.state.damp = self.state.damp * tau + (1.0 - tau) * self.cfg.damp_limit;
        let p = self.weights.len();
        let mut mean = vec![0.0; n];
        let mut var = vec![0.0; n];
        for (k, &w) in self.weights.iter().enumerate() {
            let x = self.pop.get(self.idx[k]);
            for j in 0..n {
                mean[j] += w * x[j];
                let z = x[j] - self.state.mean[j];
                var[j] += w * (z * z);
            }
        }
        let damp = self.state.damp;
        for v in &mut var {
            *v = 1.0 / p as f64 * *v + damp;
        }
        self.state.mean = mean;
        self.state.var = var;
        self.state.ranked.clear();
        self.state
            .ranked
            .extend(self.idx.iter().map(|&i| fitness[i]));
        let t = self.state.generation;
        self.state.generation += 1;
        self.asked = false;
        let mut m = generation_metrics(t, p, &self.state.ranked, self.sigma());
        m.set("es/damp", damp);
        Ok(m)
    }

    fn mean(&self) -> &[f64] {
        &self.state.mean
    }

    /// √(mean c): the typical standard deviation of a coordinate.
    fn sigma(&self) -> f64 {
        (self.state.var.iter().sum::<f64>() / self.dim as f64).sqrt()
    }

    fn state(&self) -> CemState {
        self.state.clone()
    }

    fn set_state(&mut self, state: CemState) -> Result<(), EsError> {
        check_vectors(&[
            ("state.mean", &state.mean, self.dim),
            ("state.var", &state.var, self.dim),
        ])?;
        if state.var.iter().any(|&v| v < 0.0) || !(state.damp.is_finite() && state.damp >= 0.0) {
            return Err(EsError::IncompatibleState(
                "variances and damp must be finite and >= 0".into(),
            ));
        }
        Self::check(&self.cfg, state.lambda)?;
        self.weights = weights(Self::parents(&self.cfg, state.lambda));
        self.state = state;
        self.asked = false;
        Ok(())
    }
}

impl Resizable for Cem {
    fn set_lambda(&mut self, lambda: usize) -> Result<(), EsError> {
        Self::check(&self.cfg, lambda)?;
        if lambda != self.state.lambda {
            self.state.lambda = lambda;
            self.weights = weights(Self::parents(&self.cfg, lambda));
            self.asked = false;
        }
        Ok(())
    }

    fn ranked_fitness(&self) -> &[f64] {
        &self.state.ranked
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::functions::sphere;

    #[test]
    fn antithetic_pairs_mirror_around_the_mean() {
        let mut es = Cem::new(CemConfig::default(), vec![0.5; 6], 0.1).unwrap();
        let m = es.mean().to_vec();
        let pop = es.ask().clone();
        for k in 0..5 {
            for ((a, b), mj) in pop.get(k).iter().zip(pop.get(k + 5)).zip(&m) {
                let (a, b) = (a - mj, b - mj);
                assert!((a + b).abs() < 1e-15, "{a} {b}");
            }
        }
        assert_eq!(es.sigma(), 0.1f64.mul_add(0.1, 0.0).sqrt());
    }

    #[test]
    fn minimises_a_sphere_and_resumes_bit_exactly() {
        let cfg = CemConfig {
            lambda: 20,
            damp: 1e-2,
            damp_limit: 1e-8,
            ..CemConfig::default()
        };
        let mut es = Cem::new(cfg.clone(), vec![3.0; 10], 1.0).unwrap();
        let f0 = sphere(es.mean());
        for _ in 0..20 {
            let f: Vec<f64> = es.ask().iter().map(sphere).collect();
            es.tell(&f).unwrap();
        }
        let mut back = Cem::new(cfg, vec![0.0; 10], 1.0).unwrap();
        back.set_state(es.state()).unwrap();
        for _ in 0..60 {
            let f: Vec<f64> = es.ask().iter().map(sphere).collect();
            let g: Vec<f64> = back.ask().iter().map(sphere).collect();
            assert_eq!(f, g);
            es.tell(&f).unwrap();
            back.tell(&g).unwrap();
        }
        // The extra 1/p shrinks the variances fast: progress, then a crawl
        // at the noise floor (why CEM-RL needs its gradient steps).
        assert!(sphere(es.mean()) < 0.5 * f0, "{}", sphere(es.mean()));
        // ε_t = ε_end + (ε_0 − ε_end) τ^t after t = 80 tells.
        let want = 1e-8 + (1e-2 - 1e-8) * 0.95f64.powi(80);
        assert!((es.damp() - want).abs() < 1e-15, "{} vs {want}", es.damp());
    }

    #[test]
    fn bad_settings_are_named() {
        let odd = CemConfig {
            lambda: 7,
            ..CemConfig::default()
        };
        let e = Cem::new(odd, vec![0.0; 3], 0.1).unwrap_err().to_string();
        assert!(e.contains("lambda") && e.contains("even"), "{e}");
        let e = Cem::new(
            CemConfig {
                elite_frac: 0.0,
                ..CemConfig::default()
            },
            vec![0.0; 3],
            0.1,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("elite_frac"), "{e}");
        let mut es = Cem::new(CemConfig::default(), vec![0.0; 3], 0.1).unwrap();
        assert!(es.tell(&[0.0; 10]).is_err(), "tell before ask");
        es.ask();
        assert!(es.inject(10, &[0.0; 3]).is_err());
        assert_eq!(es.inject(2, &[9.0; 3]).unwrap(), 1.0);
        assert_eq!(es.ask().get(2), &[9.0; 3]);
    }
}

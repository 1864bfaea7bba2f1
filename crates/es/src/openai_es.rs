//! OpenAI-ES (Salimans, Ho, Chen, Sidor & Sutskever, "Evolution Strategies
//! as a Scalable Alternative to Reinforcement Learning", 2017: Algorithm 1
//! with the mirrored sampling, rank-based fitness shaping and weight decay
//! the paper describes, as its public code `es_distributed/es.py` and
//! `optimizers.py` applies them): a fixed isotropic Gaussian around θ whose mean
//! follows an Adam step on a search-gradient estimate.
//!
//! Generation t draws `ε_k ~ N(0, I)` for k < λ/2 and asks the mirrored
//! pairs `x_k = θ + σ ε_k`, `x_{k+λ/2} = θ − σ ε_k` (λ even). With the
//! returns R_i = −f_i (this strategy minimises f; [`crate::Maximize`] hands
//! it −returns, so R is the caller's return), centred ranks
//! `u_i = rank(R_i)/(λ − 1) − ½ ∈ [−½, ½]` (rank 0 the lowest return),
//! - `g = (1/λ) Σ_k (u_k − u_{k+λ/2}) ε_k` (the code's
//!   `batched_weighted_sum(proc_returns[:, 0] − proc_returns[:, 1], ε) /
//!   returns.size`: Algorithm 1's `1/(nσ) Σ F_i ε_i` with the 1/σ left to
//!   the learning rate);
//! - the loss gradient `−g + l2coeff · θ` (L2 weight decay) goes to Adam
//!   as `optimizers.py` writes it, with step count s = t + 1:
//!   `a = lr √(1 − β2^s)/(1 − β1^s)`, `m ← β1 m + (1 − β1) ∇`,
//!   `v ← β2 v + (1 − β2) ∇²`, `θ ← θ − a m/(√v + ε)` (ε outside the bias
//!   correction, unlike Kingma & Ba's `m̂/(√v̂ + ε)`).
//!
//! Defaults are the public code's (`configurations/*.json`): σ = 0.02
//! (`noise_stdev`; here the σ0 every strategy of the registry takes, kept
//! fixed), lr = 0.01 (`stepsize`), β1 = 0.9, β2 = 0.999, ε = 1e-8, l2coeff =
//! 0.005. The paper's population is thousands of episodes per generation
//! (10,000 on Humanoid), a cluster's size; the default λ here is that of the
//! other kinds, 4 + ⌊3 ln n⌋, rounded up to even.
//!
//! Departures from the code, each for this crate:
//! - f64 throughout (the code keeps ranks, noise, θ, m and v in float32);
//! - tied returns are ranked by their index (the code's `argsort` leaves the
//!   order of ties to NumPy's quicksort);
//! - normals come from this crate's per-candidate streams `(seed, ES, t, k)`,
//!   not from a shared noise table;
//! - an injected solution x (the hybrid's actor) enters with its own
//!   `ε = (x − θ)/σ`, shortened to norm `√n + 2n/(n + 2)` unless
//!   `clip_injection` is off, and its own centred rank: its mirror keeps
//!   `−ε_k`, and the pair contributes `u_k ε_k + u_{k+λ/2} ε_{k+λ/2}`
//!   (equal to the pair's term when nothing was injected);
//! - under RPSA ([`crate::Resizable`]) an odd λ from eq. (20) is rounded up to
//!   the next even number (the registry asks for even bounds, so it stays
//!   inside them).
//!
//! Checked to 1e-12 against a NumPy transcription of the code's update
//! (`scripts/reference/openai_es/openai_es_numpy.py`, `tests/openai_es_reference.rs`)
//! given the same normals.

use rpsa_core::Metrics;
use rpsa_core::rng::streams;
use serde::{Deserialize, Serialize};

use crate::EsError;
use crate::error::{bad, check_vectors};
use crate::lambda::Resizable;
use crate::parallel::{Rows, sampling_threads};
use crate::r1es::default_lambda;
use crate::ranking::argsort;
use crate::sampler::NormalStream;
use crate::strategy::{Population, Strategy, check_inject, check_tell, generation_metrics};

/// Largest λ accepted.
const MAX_LAMBDA: usize = 1 << 24;

/// Parameters of OpenAI-ES; the defaults are the public code's (module docs).
/// Unknown keys are an error. σ is the σ0 of [`OpenAiEs::new`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OpenAiEsConfig {
    /// Seed of every draw (generation t, pair k: stream `(seed, ES, t, k)`).
    pub seed: u64,
    /// Population size λ, even, ≥ 2; `None`: 4 + ⌊3 ln n⌋ rounded up to even.
    pub lambda: Option<usize>,
    /// Adam's step size (the code's `stepsize`). Default 0.01.
    pub lr: f64,
    /// Adam's β1. Default 0.9.
    pub beta1: f64,
    /// Adam's β2. Default 0.999.
    pub beta2: f64,
    /// Adam's ε. Default 1e-8.
    pub epsilon: f64,
    /// L2 weight-decay coefficient (the code's `l2coeff`). Default 0.005.
    pub l2coeff: f64,
    /// Shorten an injected solution's ε to norm `√n + 2n/(n + 2)`.
    pub clip_injection: bool,
}

impl Default for OpenAiEsConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            lambda: None,
            lr: 0.01,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
            l2coeff: 0.005,
            clip_injection: true,
        }
    }
}

/// Everything OpenAI-ES changes from generation to generation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenAiEsState {
    pub generation: u64,
    /// θ, the mean.
    pub mean: Vec<f64>,
    /// The fixed noise standard deviation σ.
    pub sigma: f64,
    /// Adam's first moment m.
    pub adam_m: Vec<f64>,
    /// Adam's second moment v.
    pub adam_v: Vec<f64>,
    pub lambda: usize,
    /// Fitness of the generation last told, sorted ascending.
    pub ranked: Vec<f64>,
}

/// OpenAI-ES over `R^n`, minimising (module docs).
#[derive(Debug, Clone)]
pub struct OpenAiEs {
    cfg: OpenAiEsConfig,
    dim: usize,
    state: OpenAiEsState,
    pop: Population,
    /// ε of each candidate asked (λ × n): ε_k, then −ε_k; an injected row's own.
    eps: Vec<f64>,
    injected: Vec<bool>,
    asked: bool,
    idx: Vec<usize>,
    threads: Option<usize>,
}

/// The centred ranks `rank(R_i)/(λ − 1) − ½` of the returns `R = −f`, from
/// the indices that sort f ascending (`order[0]`: the highest return).
pub fn centred_ranks(order: &[usize]) -> Vec<f64> {
    let lambda = order.len();
    let mut u = vec![0.0; lambda];
    let denom = (lambda.max(2) - 1) as f64;
    for (j, &i) in order.iter().enumerate() {
        u[i] = (lambda - 1 - j) as f64 / denom - 0.5;
    }
    u
}

impl OpenAiEs {
    /// Starts at θ = `m0` with the fixed noise standard deviation `sigma`.
    pub fn new(cfg: OpenAiEsConfig, m0: Vec<f64>, sigma: f64) -> Result<Self, EsError> {
        let dim = crate::strategy::check_start(&m0, sigma)?;
        let lambda = cfg
            .lambda
            .unwrap_or_else(|| default_lambda(dim).next_multiple_of(2));
        Self::check(&cfg, lambda)?;
        let state = OpenAiEsState {
            generation: 0,
            mean: m0,
            sigma,
            adam_m: vec![0.0; dim],
            adam_v: vec![0.0; dim],
            lambda,
            ranked: Vec::new(),
        };
        Ok(Self {
            cfg,
            dim,
            state,
            pop: Population::new(dim),
            eps: Vec::new(),
            injected: Vec::new(),
            asked: false,
            idx: Vec::new(),
            threads: None,
        })
    }

    fn check_lambda(lambda: usize) -> Result<(), EsError> {
        if !(2..=MAX_LAMBDA).contains(&lambda) || !lambda.is_multiple_of(2) {
            return Err(bad(
                "lambda",
                lambda.to_string(),
                "allowed: an even lambda, 2 <= lambda <= 2^24 (mirrored pairs)",
            ));
        }
        Ok(())
    }

    fn check(cfg: &OpenAiEsConfig, lambda: usize) -> Result<(), EsError> {
        Self::check_lambda(lambda)?;
        if !(cfg.lr > 0.0 && cfg.lr.is_finite()) {
            return Err(bad("lr", cfg.lr.to_string(), "allowed: finite lr > 0"));
        }
        for (field, v) in [("beta1", cfg.beta1), ("beta2", cfg.beta2)] {
            if !(0.0..1.0).contains(&v) {
                return Err(bad(field, v.to_string(), "allowed: 0 <= beta < 1"));
            }
        }
        if !(cfg.epsilon > 0.0 && cfg.epsilon.is_finite()) {
            return Err(bad(
                "epsilon",
                cfg.epsilon.to_string(),
                "allowed: finite epsilon > 0",
            ));
        }
        if !(cfg.l2coeff >= 0.0 && cfg.l2coeff.is_finite()) {
            return Err(bad(
                "l2coeff",
                cfg.l2coeff.to_string(),
                "allowed: finite l2coeff >= 0",
            ));
        }
        Ok(())
    }

    pub fn config(&self) -> &OpenAiEsConfig {
        &self.cfg
    }

    /// ε of each candidate of the population asked (λ × n, row-major):
    /// `x_i = θ + σ ε_i`.
    pub fn noise(&self) -> &[f64] {
        &self.eps
    }

    /// Adam's moments (m, v).
    pub fn moments(&self) -> (&[f64], &[f64]) {
        (&self.state.adam_m, &self.state.adam_v)
    }
}

impl Strategy for OpenAiEs {
    type State = OpenAiEsState;

    crate::strategy::state_accessors!();

    fn ask(&mut self) -> &Population {
        if !self.asked {
            let (lambda, n) = (self.state.lambda, self.dim);
            let half = lambda / 2;
            self.pop.resize(lambda);
            self.eps.resize(lambda * n, 0.0);
            self.injected.clear();
            self.injected.resize(lambda, false);
            let (t, seed) = (self.state.generation, self.cfg.seed);
            let (theta, sigma) = (&self.state.mean[..], self.state.sigma);
            let (eps_plus, eps_minus) = self.eps.split_at_mut(half * n);
            let (x_plus, x_minus) = self.pop.as_flat_mut().split_at_mut(half * n);
            let bufs = [
                eps_plus,
                &mut eps_minus[..half * n],
                x_plus,
                &mut x_minus[..half * n],
            ];
            let threads = sampling_threads(self.threads, lambda, n);
            Rows::new(half, bufs).per_candidate(threads, |k, [plus, minus, xp, xm]| {
                NormalStream::new(seed, &[streams::ES, t, k as u64]).fill(plus);
                for (e, &p) in minus.iter_mut().zip(plus.iter()) {
                    *e = -p;
                }
                for (x, (&e, &m)) in xp.iter_mut().zip(plus.iter().zip(theta)) {
                    *x = m + sigma * e;
                }
                for (x, (&e, &m)) in xm.iter_mut().zip(minus.iter().zip(theta)) {
                    *x = m + sigma * e;
                }
            });
            self.asked = true;
        }
        &self.pop
    }

    fn inject(&mut self, index: usize, x: &[f64]) -> Result<f64, EsError> {
        let st = &self.state;
        check_inject(self.asked, st.generation, index, st.lambda, x, self.dim)?;
        let (n, sigma) = (self.dim, st.sigma);
        let mut e: Vec<f64> = x
            .iter()
            .zip(&st.mean)
            .map(|(xi, mi)| (xi - mi) / sigma)
            .collect();
        let nf = n as f64;
        let c_y = nf.sqrt() + 2.0 * nf / (nf + 2.0);
        let norm = e.iter().map(|v| v * v).sum::<f64>().sqrt();
        let factor = if self.cfg.clip_injection && norm > c_y {
            c_y / norm
        } else {
            1.0
        };
        if factor < 1.0 {
            e.iter_mut().for_each(|v| *v *= factor);
            for ((o, &ei), &mi) in self.pop.get_mut(index).iter_mut().zip(&e).zip(&st.mean) {
                *o = mi + sigma * ei;
            }
        } else {
            self.pop.get_mut(index).copy_from_slice(x);
        }
        self.eps[index * n..(index + 1) * n].copy_from_slice(&e);
        self.injected[index] = true;
        Ok(factor)
    }

    fn tell(&mut self, fitness: &[f64]) -> Result<Metrics, EsError> {
        let lambda = self.state.lambda;
        check_tell(self.asked, self.state.generation, fitness, lambda)?;
        let (n, half) = (self.dim, lambda / 2);
        argsort(fitness, &mut self.idx);
        let u = centred_ranks(&self.idx);
        // g = (1/λ) Σ_k (u_k − u_{k+λ/2}) ε_k.
        let mut g = vec![0.0; n];
        for k in 0..half {
            let plus = &self.eps[k * n..(k + 1) * n];
            if self.injected[k] || self.injected[k + half] {
                let minus = &self.eps[(k + half) * n..(k + half + 1) * n];
                for ((gj, &p), &q) in g.iter_mut().zip(plus).zip(minus) {
                    *gj += u[k] * p + u[k + half] * q;
                }
            } else {
                let w = u[k] - u[k + half];
                for (gj, &p) in g.iter_mut().zip(plus) {
                    *gj += w * p;
                }
            }
        }
        let c = &self.cfg;
        let s = (self.state.generation + 1) as f64;
        let a = c.lr * (1.0 - c.beta2.powf(s)).sqrt() / (1.0 - c.beta1.powf(s));
        let (mut g_sq, mut step_sq, mut theta_sq) = (0.0, 0.0, 0.0);
        let st = &mut self.state;
        let moments = st.adam_m.iter_mut().zip(st.adam_v.iter_mut());
        for ((gj, theta), (m, v)) in g.iter_mut().zip(st.mean.iter_mut()).zip(moments) {
            *gj /= lambda as f64;
            g_sq += *gj * *gj;
            let grad = -*gj + c.l2coeff * *theta;
            *m = c.beta1 * *m + (1.0 - c.beta1) * grad;
            *v = c.beta2 * *v + (1.0 - c.beta2) * (grad * grad);
            let step = -a * *m / (v.sqrt() + c.epsilon);
            theta_sq += *theta * *theta;
            step_sq += step * step;
            *theta += step;
        }
        st.ranked.clear();
        st.ranked.extend(self.idx.iter().map(|&i| fitness[i]));
        let t = st.generation;
        st.generation += 1;
        self.asked = false;
        let mut m = generation_metrics(t, lambda, &self.state.ranked, self.state.sigma);
        m.set("es/grad_norm", g_sq.sqrt())
            .set("es/update_ratio", (step_sq / theta_sq).sqrt());
        Ok(m)
    }

    fn set_threads(&mut self, threads: Option<usize>) {
        self.threads = threads.map(|t| t.max(1));
    }
    fn mean(&self) -> &[f64] {
        &self.state.mean
    }

    /// The fixed noise standard deviation.
    fn sigma(&self) -> f64 {
        self.state.sigma
    }

    fn state(&self) -> OpenAiEsState {
        self.state.clone()
    }

    fn set_state(&mut self, state: OpenAiEsState) -> Result<(), EsError> {
        check_vectors(&[
            ("state.mean", &state.mean, self.dim),
            ("state.adam_m", &state.adam_m, self.dim),
            ("state.adam_v", &state.adam_v, self.dim),
        ])?;
        if !(state.sigma > 0.0 && state.sigma.is_finite()) || state.adam_v.iter().any(|&v| v < 0.0)
        {
            return Err(EsError::IncompatibleState(format!(
                "sigma = {} must be finite and > 0, adam_v >= 0",
                state.sigma
            )));
        }
        Self::check_lambda(state.lambda)?;
        self.state = state;
        self.asked = false;
        Ok(())
    }
}

impl Resizable for OpenAiEs {
    /// λ rounded up to even (mirrored pairs).
    fn set_lambda(&mut self, lambda: usize) -> Result<(), EsError> {
        let lambda = lambda.next_multiple_of(2);
        Self::check_lambda(lambda)?;
        if lambda != self.state.lambda {
            self.state.lambda = lambda;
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
    fn centred_ranks_span_minus_half_to_half() {
        // f = [3, 1, 2, 0]: returns −f rank 0 (f = 3) .. 3 (f = 0).
        let f = [3.0, 1.0, 2.0, 0.0];
        let mut idx = Vec::new();
        argsort(&f, &mut idx);
        let u = centred_ranks(&idx);
        for (a, b) in u.iter().zip([-0.5, 1.0 / 6.0, -1.0 / 6.0, 0.5]) {
            assert!((a - b).abs() < 1e-15, "{u:?}");
        }
    }

    #[test]
    fn mirrored_pairs_and_a_sphere() {
        let cfg = OpenAiEsConfig {
            lambda: Some(20),
            lr: 0.05,
            l2coeff: 0.0,
            seed: 4,
            ..OpenAiEsConfig::default()
        };
        let mut es = OpenAiEs::new(cfg.clone(), vec![1.0; 10], 0.1).unwrap();
        let pop = es.ask().clone();
        for k in 0..10 {
            for (a, b) in pop.get(k).iter().zip(pop.get(k + 10)) {
                assert!((a + b - 2.0).abs() < 1e-15);
            }
        }
        let f0 = sphere(es.mean());
        for _ in 0..30 {
            let f: Vec<f64> = es.ask().iter().map(sphere).collect();
            es.tell(&f).unwrap();
        }
        let mut back = OpenAiEs::new(cfg, vec![0.0; 10], 0.1).unwrap();
        back.set_state(es.state()).unwrap();
        for _ in 0..100 {
            let f: Vec<f64> = es.ask().iter().map(sphere).collect();
            let g: Vec<f64> = back.ask().iter().map(sphere).collect();
            assert_eq!(f, g);
            es.tell(&f).unwrap();
            back.tell(&g).unwrap();
        }
        assert!(sphere(es.mean()) < 0.05 * f0, "{}", sphere(es.mean()));
        assert_eq!(es.state(), back.state());
        assert_eq!(es.sigma(), 0.1);
    }

    #[test]
    fn odd_lambda_is_refused_and_rounded_up_under_rpsa() {
        let e = OpenAiEs::new(
            OpenAiEsConfig {
                lambda: Some(7),
                ..OpenAiEsConfig::default()
            },
            vec![0.0; 3],
            0.1,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("lambda") && e.contains("even"), "{e}");
        let mut es = OpenAiEs::new(OpenAiEsConfig::default(), vec![0.0; 3], 0.1).unwrap();
        assert_eq!(es.lambda(), 8, "4 + ⌊3 ln 3⌋ = 7, rounded up");
        es.set_lambda(11).unwrap();
        assert_eq!(es.lambda(), 12);
        assert_eq!(es.ask().len(), 12);
        for (field, cfg) in [
            (
                "lr",
                OpenAiEsConfig {
                    lr: 0.0,
                    ..OpenAiEsConfig::default()
                },
            ),
            (
                "beta2",
                OpenAiEsConfig {
                    beta2: 1.0,
                    ..OpenAiEsConfig::default()
                },
            ),
            (
                "epsilon",
                OpenAiEsConfig {
                    epsilon: -1.0,
                    ..OpenAiEsConfig::default()
                },
            ),
            (
                "l2coeff",
                OpenAiEsConfig {
                    l2coeff: f64::NAN,
                    ..OpenAiEsConfig::default()
                },
            ),
        ] {
            let e = OpenAiEs::new(cfg, vec![0.0; 3], 0.1)
                .unwrap_err()
                .to_string();
            assert!(e.contains(field), "{e}");
        }
    }

    #[test]
    fn an_injection_enters_with_its_own_noise() {
        let cfg = OpenAiEsConfig {
            lambda: Some(4),
            ..OpenAiEsConfig::default()
        };
        let mut es = OpenAiEs::new(cfg, vec![0.0; 4], 0.5).unwrap();
        es.ask();
        assert_eq!(es.inject(1, &[0.5, 0.0, -0.5, 0.25]).unwrap(), 1.0);
        assert_eq!(&es.noise()[4..8], &[1.0, 0.0, -1.0, 0.5]);
        assert_eq!(es.ask().get(1), &[0.5, 0.0, -0.5, 0.25]);
        // Far away: shortened to ‖ε‖ = √4 + 8/6.
        let f = es.inject(2, &[100.0; 4]).unwrap();
        let norm: f64 = es.noise()[8..12].iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(
            f < 1.0 && (norm - (2.0 + 8.0 / 6.0)).abs() < 1e-12,
            "{f} {norm}"
        );
        // The update uses u_i ε_i for the broken pairs: by hand.
        let eps = es.noise().to_vec();
        let fit = [3.0, 0.0, 1.0, 2.0];
        es.tell(&fit).unwrap();
        let u = [-0.5, 0.5, 1.0 / 6.0, -1.0 / 6.0];
        let s = 1.0f64;
        let a = 0.01 * (1.0 - 0.999f64.powf(s)).sqrt() / (1.0 - 0.9f64.powf(s));
        for j in 0..4 {
            let g =
                (u[0] * eps[j] + u[2] * eps[8 + j] + u[1] * eps[4 + j] + u[3] * eps[12 + j]) / 4.0;
            let grad = -g;
            let m = 0.1 * grad;
            let v = 0.001 * grad * grad;
            let want = -a * m / (v.sqrt() + 1e-8);
            assert!(
                (es.mean()[j] - want).abs() < 1e-15,
                "{j}: {} vs {want}",
                es.mean()[j]
            );
        }
    }
}

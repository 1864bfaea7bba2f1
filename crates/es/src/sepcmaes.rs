//! sep-CMA-ES (Ros & Hansen, "A simple modification in CMA-ES achieving
//! linear time and space complexity", PPSN 2008): CMA-ES with a diagonal
//! covariance `C = diag(c)`, so that sampling, the update and the memory are
//! O(n) per candidate.
//!
//! With `d = √c` (coordinate-wise), generation t samples
//! `x_k = m + σ d ⊙ z_k`, `z_k ~ N(0, I)`, and with the μ best
//! (weights w, μ_eff = 1/Σw²):
//! - `m ← Σ w_k x_{k:λ}`, `z_w = Σ w_k z_{k:λ}`;
//! - CSA path `s ← (1 − c_s) s + √(μ_eff c_s (2 − c_s)) z_w`;
//! - `h_σ = [‖s‖ / √(1 − (1 − c_s)^{2(t+1)}) < (1.4 + 2/(n+1)) E‖N(0,I)‖]`;
//! - CMA path `p ← (1 − c_c) p + h_σ √(c_c (2 − c_c) μ_eff) d ⊙ z_w`;
//! - `c ← (1 − c_cov) c + (c_cov/μ_eff) p² + c_cov (1 − 1/μ_eff) Σ w_k (d ⊙ z_{k:λ})²`
//!   (the diagonal of CMA-ES's rank-one and rank-μ updates, Ros & Hansen eq. 2 with
//!   the covariance learning rate multiplied by (n + 2)/3, their §3);
//! - `σ ← σ exp((c_s/d_σ)(‖s‖/E‖N(0,I)‖ − 1))`.
//!
//! Defaults are PyPop7 0.0.82's `es/sepcmaes.py`: λ = 4 + ⌊3 ln n⌋,
//! μ = ⌊λ/2⌋, w_i ∝ ln((λ+1)/2) − ln i, c_c = 4/(n + 4),
//! c_s = (μ_eff + 2)/(n + μ_eff + 3), d_σ = 1 + c_s + 2√max(0, (μ_eff − 1)/(n + 1) − 1),
//! c_cov as below, E‖N(0,I)‖ ≈ √n (1 − 1/(4n) + 1/(21n²)); a coordinate with
//! c ≤ 0 samples with d = 1 there, as PyPop7 does.
//!
//! Departures from PyPop7, each for the ask/tell setting of this crate:
//! - no restarts (PyPop7 restarts with a doubled λ on stagnation or σ below
//!   1e-12): a caller that wants them stops and starts again, and RPSA
//!   ([`crate::Rpsa`]) is the population-size control here;
//! - when λ changes between generations (RPSA), μ, the weights, μ_eff, c_s,
//!   d_σ and c_cov are recomputed from the new λ, as PyPop7 recomputes them
//!   on a restart;
//! - normals come from this crate's per-candidate streams, so the bits differ
//!   from NumPy's; the agreement is statistical (`scripts/reference/pypop7_es/`).

use rpsa_core::Metrics;
use rpsa_core::rng::streams;
use serde::{Deserialize, Serialize};

use crate::EsError;
use crate::error::bad;
use crate::error::check_vectors;
use crate::lambda::Resizable;
use crate::parallel::{Rows, per_range, sampling_threads};
use crate::r1es::default_lambda;
use crate::ranking::{WeightScheme, argsort, recombination_weights};
use crate::sampler::NormalStream;
use crate::strategy::{Population, Strategy, check_inject, check_tell, generation_metrics};

/// Parameters of sep-CMA-ES; `None`: PyPop7's default (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SepCmaesConfig {
    /// Seed of every draw (generation t, candidate k: stream `(seed, ES, t, k)`).
    pub seed: u64,
    /// Population size λ ≥ 4.
    pub lambda: Option<usize>,
    /// Learning rate of the CMA path.
    pub c_c: Option<f64>,
    /// Learning rate of the CSA path.
    pub c_s: Option<f64>,
    /// Learning rate of the diagonal covariance.
    pub c_cov: Option<f64>,
    /// Step-size damping.
    pub d_sigma: Option<f64>,
    /// Shorten an injected solution's step `(x − m)/(σ d)` to norm
    /// `√n + 2n/(n + 2)` (Hansen 2011); `false`: take it as it is.
    pub clip_injection: bool,
}

impl Default for SepCmaesConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            lambda: None,
            c_c: None,
            c_s: None,
            c_cov: None,
            d_sigma: None,
            clip_injection: true,
        }
    }
}

/// Everything sep-CMA-ES changes from generation to generation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SepCmaesState {
    pub generation: u64,
    pub mean: Vec<f64>,
    pub sigma: f64,
    /// CSA evolution path s.
    pub path_sigma: Vec<f64>,
    /// CMA evolution path p.
    pub path_c: Vec<f64>,
    /// Diagonal of the covariance, c.
    pub diag: Vec<f64>,
    pub lambda: usize,
    /// Fitness of the generation last told, sorted ascending.
    pub ranked: Vec<f64>,
}

/// Rates that depend on λ (through μ_eff) and n.
#[derive(Debug, Clone, Copy)]
struct Rates {
    c_c: f64,
    c_s: f64,
    c_cov: f64,
    d_sigma: f64,
    mu_eff: f64,
}

/// sep-CMA-ES over `R^n`, minimising (module docs).
#[derive(Debug, Clone)]
pub struct SepCmaes {
    cfg: SepCmaesConfig,
    dim: usize,
    e_chi: f64,
    state: SepCmaesState,
    weights: Vec<f64>,
    rates: Rates,
    /// d = √c (1 where c ≤ 0), kept in step with `state.diag`.
    d: Vec<f64>,
    pop: Population,
    /// The standard normals z_k of the population asked (λ × n).
    z: Vec<f64>,
    asked: bool,
    idx: Vec<usize>,
    threads: Option<usize>,
    /// Buffers of `tell` kept between generations (z_w, the new mean, the
    /// weighted (d z)²), so that it allocates nothing.
    work: [Vec<f64>; 3],
}

/// Coordinates per piece of `ask` and per block of `tell` (in L1).
const CHUNK: usize = 512;

/// The dimension from which `tell` runs on the sampling threads. At
/// n = 1e4 starting the threads cost more than they saved (λ = 10, two
/// threads, `examples/speed`: 0.37-0.40 ms a generation with `tell` on both,
/// 0.30-0.32 ms with it on one); at 1e5 `tell` on both took a generation
/// from 5.3-6.2 to 3.7-4.2 ms.
const TELL_PARALLEL_MIN_DIM: usize = 1 << 15;

impl SepCmaes {
    pub fn new(cfg: SepCmaesConfig, m0: Vec<f64>, sigma0: f64) -> Result<Self, EsError> {
        let dim = crate::strategy::check_start(&m0, sigma0)?;
        let lambda = cfg.lambda.unwrap_or_else(|| default_lambda(dim));
        if lambda < 4 {
            return Err(bad("lambda", lambda.to_string(), "allowed: lambda >= 4"));
        }
        for (field, v, ok) in [
            ("c_c", cfg.c_c, cfg.c_c.is_none_or(|v| v > 0.0 && v <= 1.0)),
            ("c_s", cfg.c_s, cfg.c_s.is_none_or(|v| v > 0.0 && v < 1.0)),
            (
                "c_cov",
                cfg.c_cov,
                cfg.c_cov.is_none_or(|v| v > 0.0 && v <= 1.0),
            ),
            (
                "d_sigma",
                cfg.d_sigma,
                cfg.d_sigma.is_none_or(|v| v > 0.0 && v.is_finite()),
            ),
        ] {
            if !ok {
                return Err(bad(
                    field,
                    format!("{v:?}"),
                    "allowed: c_c, c_cov in (0, 1], c_s in (0, 1), d_sigma > 0",
                ));
            }
        }
        let n = dim as f64;
        let e_chi = n.sqrt() * (1.0 - 1.0 / (4.0 * n) + 1.0 / (21.0 * n * n));
        let (weights, rates) = Self::rates_for(&cfg, dim, lambda);
        let state = SepCmaesState {
            generation: 0,
            mean: m0,
            sigma: sigma0,
            path_sigma: vec![0.0; dim],
            path_c: vec![0.0; dim],
            diag: vec![1.0; dim],
            lambda,
            ranked: Vec::new(),
        };
        Ok(Self {
            cfg,
            dim,
            e_chi,
            state,
            weights,
            rates,
            d: vec![1.0; dim],
            pop: Population::new(dim),
            z: Vec::new(),
            asked: false,
            idx: Vec::new(),
            threads: None,
            work: Default::default(),
        })
    }

    /// The weights and the λ-dependent rates (PyPop7's defaults where the
    /// config leaves them out).
    fn rates_for(cfg: &SepCmaesConfig, dim: usize, lambda: usize) -> (Vec<f64>, Rates) {
        let n = dim as f64;
        let (w, mu_eff) = recombination_weights(lambda, WeightScheme::Pypop7);
        let c_s = cfg.c_s.unwrap_or((mu_eff + 2.0) / (n + mu_eff + 3.0));
        let c_cov = cfg.c_cov.unwrap_or_else(|| {
            let rank_one = (1.0 / mu_eff) * (2.0 / (n + 2f64.sqrt()).powi(2));
            let rank_mu = (1.0 - 1.0 / mu_eff)
                * (1.0f64).min((2.0 * mu_eff - 1.0) / ((n + 2.0).powi(2) + mu_eff));
            (rank_one + rank_mu) * (n + 2.0) / 3.0
        });
        let d_sigma = cfg
            .d_sigma
            .unwrap_or(1.0 + c_s + 2.0 * ((mu_eff - 1.0) / (n + 1.0) - 1.0).max(0.0).sqrt());
        let rates = Rates {
            c_c: cfg.c_c.unwrap_or(4.0 / (n + 4.0)),
            c_s,
            c_cov,
            d_sigma,
            mu_eff,
        };
        (w, rates)
    }

    pub fn config(&self) -> &SepCmaesConfig {
        &self.cfg
    }

    fn refresh_d(&mut self) {
        for (d, &c) in self.d.iter_mut().zip(&self.state.diag) {
            *d = if c > 0.0 { c.sqrt() } else { 1.0 };
        }
    }
}

impl Strategy for SepCmaes {
    type State = SepCmaesState;

    crate::strategy::state_accessors!();

    fn ask(&mut self) -> &Population {
        if !self.asked {
            let (lambda, n) = (self.state.lambda, self.dim);
            self.pop.resize(lambda);
            self.z.resize(lambda * n, 0.0);
            let (t, sigma, seed) = (self.state.generation, self.state.sigma, self.cfg.seed);
            let (d, mean) = (&self.d[..], &self.state.mean[..]);
            let threads = sampling_threads(self.threads, lambda, n);
            let bufs = [&mut self.z[..], self.pop.as_flat_mut()];
            Rows::new(lambda, bufs).per_candidate(threads, |k, [z, x]| {
                let mut stream = NormalStream::new(seed, &[streams::ES, t, k as u64]);
                // In L1-sized pieces: the normals, then x while they are hot.
                for (((z, x), d), m) in z
                    .chunks_mut(CHUNK)
                    .zip(x.chunks_mut(CHUNK))
                    .zip(d.chunks(CHUNK))
                    .zip(mean.chunks(CHUNK))
                {
                    stream.fill(z);
                    for ((xi, (&zi, &di)), &mi) in x.iter_mut().zip(z.iter().zip(d)).zip(m) {
                        *xi = mi + sigma * di * zi;
                    }
                }
            });
            self.asked = true;
        }
        &self.pop
    }

    fn inject(&mut self, index: usize, x: &[f64]) -> Result<f64, EsError> {
        let st = &self.state;
        check_inject(self.asked, st.generation, index, st.lambda, x, self.dim)?;
        let (n, sigma) = (self.dim, self.state.sigma);
        let z = &mut self.z[index * n..(index + 1) * n];
        for (((zi, &xi), &mi), &di) in z.iter_mut().zip(x).zip(&self.state.mean).zip(&self.d) {
            *zi = (xi - mi) / (sigma * di);
        }
        let nf = n as f64;
        let c_y = nf.sqrt() + 2.0 * nf / (nf + 2.0);
        let norm = z.iter().map(|v| v * v).sum::<f64>().sqrt();
        let factor = if self.cfg.clip_injection && norm > c_y {
            c_y / norm
        } else {
            1.0
        };
        let row = self.pop.get_mut(index);
        for (((o, zi), &mi), &di) in row
            .iter_mut()
            .zip(z.iter_mut())
            .zip(&self.state.mean)
            .zip(&self.d)
        {
            *zi *= factor;
            *o = mi + sigma * di * *zi;
        }
        Ok(factor)
    }

    fn tell(&mut self, fitness: &[f64]) -> Result<Metrics, EsError> {
        let lambda = self.state.lambda;
        check_tell(self.asked, self.state.generation, fitness, lambda)?;
        let n = self.dim;
        let r = self.rates;
        argsort(fitness, &mut self.idx);
        let [mut z_w, mut mean, mut dz_w] = std::mem::take(&mut self.work);
        for v in [&mut z_w, &mut mean, &mut dz_w] {
            v.resize(n, 0.0); // every coordinate is written below
        }
        // The update's work is about μ/λ of sampling's: it goes on threads
        // only where each thread's share outweighs starting it.
        let threads = if n >= TELL_PARALLEL_MIN_DIM {
            sampling_threads(self.threads, lambda, n)
        } else {
            1
        };
        let s_2 = (r.mu_eff * r.c_s * (2.0 - r.c_s)).sqrt();
        let (weights, idx, zs, pop, d) = (&self.weights, &self.idx, &self.z, &self.pop, &self.d);
        // Coordinate blocks across the parents (the sums of the block stay
        // in L1), contiguous runs of blocks on threads: each coordinate adds
        // its parents in rank order, and the CSA path's squared norm is
        // summed per block (four partial sums) and then over blocks in order,
        // so the bits do not depend on the thread count.
        let bufs = [
            &mut z_w[..],
            &mut mean[..],
            &mut dz_w[..],
            &mut self.state.path_sigma[..],
        ];
        let block_sq = per_range(threads, n, CHUNK, bufs, |lo, [zw, mw, dw, ps]| {
            let mut sums = Vec::with_capacity(zw.len().div_ceil(CHUNK));
            for (b, (((zw, mw), dw), ps)) in zw
                .chunks_mut(CHUNK)
                .zip(mw.chunks_mut(CHUNK))
                .zip(dw.chunks_mut(CHUNK))
                .zip(ps.chunks_mut(CHUNK))
                .enumerate()
            {
                let j = lo + b * CHUNK;
                let d = &d[j..j + zw.len()];
                for (k, &w) in weights.iter().enumerate() {
                    let i = idx[k];
                    let z = &zs[i * n + j..i * n + j + zw.len()];
                    let x = &pop.get(i)[j..j + zw.len()];
                    let terms = zw.iter_mut().zip(mw.iter_mut()).zip(dw.iter_mut());
                    for (((zw, mw), dw), ((&zj, &xj), &dj)) in terms.zip(z.iter().zip(x).zip(d)) {
                        let dz = dj * zj;
                        let (a, b, c) = (w * zj, w * xj, w * dz * dz);
                        if k == 0 {
                            (*zw, *mw, *dw) = (a, b, c);
                        } else {
                            (*zw, *mw, *dw) = (*zw + a, *mw + b, *dw + c);
                        }
                    }
                }
                let mut acc = [0.0; 4];
                for (q, (s, &zw)) in ps.iter_mut().zip(&*zw).enumerate() {
                    *s = (1.0 - r.c_s) * *s + s_2 * zw;
                    acc[q % 4] += *s * *s;
                }
                sums.push((acc[0] + acc[1]) + (acc[2] + acc[3]));
            }
            sums
        });
        let s_sq = block_sq.iter().flatten().fold(0.0, |a, &b| a + b);
        let s_norm = s_sq.sqrt();
        let t = self.state.generation;
        let bias = (1.0 - (1.0 - r.c_s).powf(2.0 * (t as f64 + 1.0))).sqrt();
        let h_sigma = s_norm / bias < (1.4 + 2.0 / (n as f64 + 1.0)) * self.e_chi;
        let h = if h_sigma {
            (r.c_c * (2.0 - r.c_c)).sqrt() * r.mu_eff.sqrt()
        } else {
            0.0
        };
        // The paths, the diagonal and its square roots (`refresh_d`) in one pass.
        let st = &mut self.state;
        let (z_w_all, dz_w_all) = (&z_w, &dz_w);
        let bufs = [&mut st.path_c[..], &mut st.diag[..], &mut self.d[..]];
        per_range(threads, n, CHUNK, bufs, |lo, [p, c, d]| {
            let (zw, dzw) = (&z_w_all[lo..lo + p.len()], &dz_w_all[lo..lo + p.len()]);
            for (((p, c), d), (&zw, &dzw)) in p
                .iter_mut()
                .zip(c.iter_mut())
                .zip(d.iter_mut())
                .zip(zw.iter().zip(dzw))
            {
                *p = (1.0 - r.c_c) * *p + h * *d * zw;
                *c = (1.0 - r.c_cov) * *c
                    + (1.0 / r.mu_eff) * r.c_cov * *p * *p
                    + r.c_cov * (1.0 - 1.0 / r.mu_eff) * dzw;
                *d = if *c > 0.0 { c.sqrt() } else { 1.0 };
            }
        });
        self.state.sigma *= ((r.c_s / r.d_sigma) * (s_norm / self.e_chi - 1.0)).exp();
        let old_mean = std::mem::replace(&mut self.state.mean, mean);
        self.work = [z_w, old_mean, dz_w];
        self.state.ranked.clear();
        self.state
            .ranked
            .extend(self.idx.iter().map(|&i| fitness[i]));
        self.state.generation += 1;
        self.asked = false;
        let mut m = generation_metrics(t, self.weights.len(), &self.state.ranked, self.state.sigma);
        m.set("es/path_norm", s_norm);
        Ok(m)
    }

    fn set_threads(&mut self, threads: Option<usize>) {
        self.threads = threads.map(|t| t.max(1));
    }
    fn mean(&self) -> &[f64] {
        &self.state.mean
    }
    fn sigma(&self) -> f64 {
        self.state.sigma
    }
    fn state(&self) -> SepCmaesState {
        self.state.clone()
    }

    fn set_state(&mut self, state: SepCmaesState) -> Result<(), EsError> {
        check_vectors(&[
            ("state.mean", &state.mean, self.dim),
            ("state.path_sigma", &state.path_sigma, self.dim),
            ("state.path_c", &state.path_c, self.dim),
            ("state.diag", &state.diag, self.dim),
        ])?;
        if !(state.sigma > 0.0 && state.sigma.is_finite()) || state.lambda < 4 {
            return Err(EsError::IncompatibleState(format!(
                "sigma = {} must be finite and > 0, lambda = {} >= 4",
                state.sigma, state.lambda
            )));
        }
        let lambda = state.lambda;
        self.state = state;
        let (w, rates) = Self::rates_for(&self.cfg, self.dim, lambda);
        self.weights = w;
        self.rates = rates;
        self.refresh_d();
        self.asked = false;
        Ok(())
    }
}

impl Resizable for SepCmaes {
    fn set_lambda(&mut self, lambda: usize) -> Result<(), EsError> {
        if lambda < 4 {
            return Err(bad("lambda", lambda.to_string(), "allowed: lambda >= 4"));
        }
        if lambda != self.state.lambda {
            self.state.lambda = lambda;
            let (w, rates) = Self::rates_for(&self.cfg, self.dim, lambda);
            self.weights = w;
            self.rates = rates;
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

    /// From `TELL_PARALLEL_MIN_DIM` on, `tell` runs on the sampling threads:
    /// every state is the same bits for one, two and three threads.
    #[test]
    fn the_threaded_update_does_not_depend_on_the_thread_count() {
        let n = TELL_PARALLEL_MIN_DIM + 3 * CHUNK + 17;
        let run = |threads: usize| {
            let cfg = SepCmaesConfig {
                seed: 3,
                lambda: Some(8),
                ..Default::default()
            };
            let mut es = SepCmaes::new(cfg, vec![1.0; n], 0.5).unwrap();
            es.set_threads(Some(threads));
            let mut states = Vec::new();
            for _ in 0..4 {
                let f: Vec<f64> = es.ask().iter().map(sphere).collect();
                es.tell(&f).unwrap();
                states.push(serde_json::to_string(&es.state()).unwrap());
            }
            states
        };
        let one = run(1);
        assert_ne!(one[0], one[3], "the state moves");
        for threads in [2, 3] {
            assert!(run(threads) == one, "{threads} threads");
        }
    }
}

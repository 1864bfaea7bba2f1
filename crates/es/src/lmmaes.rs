//! LM-MA-ES (Loshchilov, Glasmachers & Beyer, "Large scale black-box
//! optimization by limited-memory matrix adaptation", IEEE TEVC 23(2), 2019):
//! the matrix-adaptation ES with the transformation matrix replaced by m
//! evolution paths, so that sampling is O(m n) per candidate and the memory
//! O(m n), never an n × n matrix.
//!
//! Generation t samples `z_k ~ N(0, I)` and the search direction
//! `d_k = A_{min(t,m)−1} ⋯ A_0 z_k`, `A_j = (1 − c_d,j) I + c_d,j M_j M_jᵀ`
//! (Algorithm 1, lines 5-7 of the paper), `x_k = m + σ d_k`; with the μ
//! best (weights w, μ_eff):
//! - `m ← m + σ Σ w_k d_{k:λ}` (line 10);
//! - `s ← (1 − c_s) s + √(μ_eff c_s (2 − c_s)) z_w`, `z_w = Σ w_k z_{k:λ}` (line 11);
//! - `M_j ← (1 − c_c,j) M_j + √(μ_eff c_c,j (2 − c_c,j)) z_w`, j < m (line 13);
//! - `σ ← σ exp((c_s/2)(‖s‖²/n − 1))` (line 14).
//!
//! Defaults are PyPop7 0.0.82's `es/lmmaes.py`: λ = 4 + ⌊3 ln n⌋, μ = ⌊λ/2⌋,
//! w_i ∝ ln((λ+1)/2) − ln i, m = 4 + ⌊3 ln n⌋ paths, c_s = 2λ/n,
//! c_c,j = λ/(n 4^j), c_d,j = 1/(n 1.5^j); where a rate makes `1 − c` or
//! `μ_eff c (2 − c)` negative (small n, large λ) PyPop7 uses 0.5 and 0.5²
//! instead, and so does this file.
//!
//! Departures from PyPop7, each for the ask/tell setting of this crate:
//! - no restarts (see [`crate::sepcmaes`]);
//! - when λ changes between generations (RPSA), μ, the weights, μ_eff, c_s
//!   and c_c,j are recomputed from the new λ (PyPop7 does so on a restart);
//! - an injected solution x enters through its z: `d = (x − m)/σ` is mapped
//!   back through the inverse of each A_j (Sherman-Morrison, O(n) each), and
//!   the step is shortened to ‖z‖ ≤ √n + 2n/(n + 2) unless `clip_injection`
//!   is off;
//! - normals come from this crate's per-candidate streams, so the bits differ
//!   from NumPy's; the agreement is statistical (`scripts/reference/pypop7/`).

use rpsa_core::Metrics;
use rpsa_core::rng::streams;
use serde::{Deserialize, Serialize};

use crate::EsError;
use crate::error::bad;
use crate::error::check_vectors;
use crate::functions::{dot, sum8};
use crate::lambda::Resizable;
use crate::parallel::{Rows, sampling_threads};
use crate::r1es::default_lambda;
use crate::ranking::{WeightScheme, argsort, recombination_weights};
use crate::sampler::NormalStream;
use crate::strategy::{Population, Strategy, check_inject, check_tell, generation_metrics};

/// Parameters of LM-MA-ES; `None`: PyPop7's default (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LmmaesConfig {
    /// Seed of every draw (generation t, candidate k: stream `(seed, ES, t, k)`).
    pub seed: u64,
    /// Population size λ ≥ 4.
    pub lambda: Option<usize>,
    /// Number of evolution paths m ≥ 1.
    pub paths: Option<usize>,
    /// Learning rate of the step-size path.
    pub c_s: Option<f64>,
    /// Shorten an injected solution's z to norm `√n + 2n/(n + 2)`.
    pub clip_injection: bool,
}

impl Default for LmmaesConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            lambda: None,
            paths: None,
            c_s: None,
            clip_injection: true,
        }
    }
}

/// Everything LM-MA-ES changes from generation to generation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LmmaesState {
    pub generation: u64,
    pub mean: Vec<f64>,
    pub sigma: f64,
    /// Step-size path s.
    pub path_sigma: Vec<f64>,
    /// The m paths M_j, row-major (m × n).
    pub paths: Vec<f64>,
    pub lambda: usize,
    /// Fitness of the generation last told, sorted ascending.
    pub ranked: Vec<f64>,
}

/// Rates that depend on λ.
#[derive(Debug, Clone)]
struct Rates {
    s_1: f64,
    s_2: f64,
    /// (1 − c_c,j, √(μ_eff c_c,j (2 − c_c,j))) per path.
    paths: Vec<(f64, f64)>,
    c_s: f64,
}

/// LM-MA-ES over `R^n`, minimising (module docs).
#[derive(Debug, Clone)]
pub struct Lmmaes {
    cfg: LmmaesConfig,
    dim: usize,
    m: usize,
    c_d: Vec<f64>,
    state: LmmaesState,
    weights: Vec<f64>,
    rates: Rates,
    pop: Population,
    z: Vec<f64>,
    d: Vec<f64>,
    asked: bool,
    idx: Vec<usize>,
    threads: Option<usize>,
}

/// PyPop7's guard: `1 − c` when it is ≥ 0, else 0.5; `√(μ_eff c (2 − c))`
/// when the radicand is ≥ 0, else 0.5.
fn decay_and_gain(c: f64, mu_eff: f64) -> (f64, f64) {
    let one = if 1.0 - c < 0.0 { 0.5 } else { 1.0 - c };
    let rad = mu_eff * c * (2.0 - c);
    (one, if rad < 0.0 { 0.5 } else { rad.sqrt() })
}

impl Lmmaes {
    pub fn new(cfg: LmmaesConfig, m0: Vec<f64>, sigma0: f64) -> Result<Self, EsError> {
        let dim = crate::strategy::check_start(&m0, sigma0)?;
        let lambda = cfg.lambda.unwrap_or_else(|| default_lambda(dim));
        if lambda < 4 {
            return Err(bad("lambda", lambda.to_string(), "allowed: lambda >= 4"));
        }
        let m = cfg.paths.unwrap_or_else(|| default_lambda(dim));
        if m == 0 || m > dim.max(1) * 4 + 64 {
            return Err(bad(
                "paths",
                m.to_string(),
                "allowed: 1 <= paths <= 4n + 64",
            ));
        }
        if cfg.c_s.is_some_and(|c| !(c > 0.0 && c.is_finite())) {
            return Err(bad(
                "c_s",
                format!("{:?}", cfg.c_s),
                "allowed: finite c_s > 0",
            ));
        }
        let n = dim as f64;
        let c_d = (0..m).map(|j| 1.0 / (n * 1.5f64.powi(j as i32))).collect();
        let (weights, rates) = Self::rates_for(&cfg, dim, m, lambda);
        let state = LmmaesState {
            generation: 0,
            mean: m0,
            sigma: sigma0,
            path_sigma: vec![0.0; dim],
            paths: vec![0.0; m * dim],
            lambda,
            ranked: Vec::new(),
        };
        Ok(Self {
            cfg,
            dim,
            m,
            c_d,
            state,
            weights,
            rates,
            pop: Population::new(dim),
            z: Vec::new(),
            d: Vec::new(),
            asked: false,
            idx: Vec::new(),
            threads: None,
        })
    }

    fn rates_for(cfg: &LmmaesConfig, dim: usize, m: usize, lambda: usize) -> (Vec<f64>, Rates) {
        let n = dim as f64;
        let l = lambda as f64;
        let (w, mu_eff) = recombination_weights(lambda, WeightScheme::Pypop7);
        let c_s = cfg.c_s.unwrap_or(2.0 * l / n);
        let (s_1, s_2) = decay_and_gain(c_s, mu_eff);
        let paths = (0..m)
            .map(|j| decay_and_gain(l / (n * 4f64.powi(j as i32)), mu_eff))
            .collect();
        (
            w,
            Rates {
                s_1,
                s_2,
                paths,
                c_s,
            },
        )
    }

    pub fn config(&self) -> &LmmaesConfig {
        &self.cfg
    }

    /// Paths applied when sampling generation t: min(t, m).
    fn active(&self) -> usize {
        (self.state.generation.min(self.m as u64)) as usize
    }

    /// d ← A_j d for j = 0..k (in place).
    ///
    /// One pass over d per path: the update by path j also sums the dot
    /// product with path j + 1 (in [`dot`]'s order, so the same bits as a
    /// separate pass).
    fn transform(paths: &[f64], c_d: &[f64], n: usize, k: usize, d: &mut [f64]) {
        if k == 0 {
            return;
        }
        let mut g = dot(&paths[..n], d);
        for j in 0..k {
            let mj = &paths[j * n..(j + 1) * n];
            let next = (j + 1 < k).then(|| &paths[(j + 1) * n..(j + 2) * n]);
            g = update_and_dot(d, mj, c_d[j], g, next);
        }
    }
}

/// The dimension from which [`Lmmaes::transform_group`] goes path by path:
/// a direction of 2¹⁵ f64 is 256 kB, half the L2 of the machines measured.
/// Measured on a 2-vCPU AMD EPYC (512 kB L2), one sampling thread, λ = 10,
/// `examples/speed` of both layouts alternated: at n = 1e5 path by path
/// took 32.6-35.3 ms a generation against 40.9-48.9 ms; at n = 1e4 it took
/// 2.24-2.34 ms against 1.98-2.03 ms.
const PATH_MAJOR_DIM: usize = 1 << 15;

impl Lmmaes {
    /// [`transform`](Self::transform) of each candidate of a group (`ds`,
    /// rows of n). Directions longer than [`PATH_MAJOR_DIM`] go path by path
    /// across the group: a path is then read from memory once for the group,
    /// where one candidate after another reads all m paths (30 MB at
    /// n = 1e5) each time; shorter ones stay in L2 for all the paths and go
    /// candidate by candidate. Each candidate's arithmetic is `transform`'s,
    /// in its order: the same bits either way.
    fn transform_group(paths: &[f64], c_d: &[f64], n: usize, k: usize, ds: &mut [f64]) {
        if k == 0 || n == 0 {
            return;
        }
        if n < PATH_MAJOR_DIM {
            for d in ds.chunks_exact_mut(n) {
                Self::transform(paths, c_d, n, k, d);
            }
            return;
        }
        let mut g: Vec<f64> = ds.chunks_exact(n).map(|d| dot(&paths[..n], d)).collect();
        for j in 0..k {
            let mj = &paths[j * n..(j + 1) * n];
            let next = (j + 1 < k).then(|| &paths[(j + 1) * n..(j + 2) * n]);
            for (d, gi) in ds.chunks_exact_mut(n).zip(g.iter_mut()) {
                *gi = update_and_dot(d, mj, c_d[j], *gi, next);
            }
        }
    }
}

/// `d ← (1 − c) d + c m g`, and then `dot(next, d)` of the new d (0 without
/// `next`), summed as [`dot`] sums: eight partial sums by index mod 8, the
/// tail after the last full eight, then [`sum8`].
#[inline(always)]
fn update_and_dot(d: &mut [f64], m: &[f64], c: f64, g: f64, next: Option<&[f64]>) -> f64 {
    let update = |di: &mut f64, mi: f64| *di = (1.0 - c) * *di + c * mi * g;
    let Some(next) = next else {
        d.iter_mut().zip(m).for_each(|(di, &mi)| update(di, mi));
        return 0.0;
    };
    let mut acc = [0.0f64; 8];
    let mut dc = d.chunks_exact_mut(8);
    let mut mc = m.chunks_exact(8);
    let mut nc = next.chunks_exact(8);
    for ((dch, mch), nch) in (&mut dc).zip(&mut mc).zip(&mut nc) {
        for (((a, di), &mi), &ni) in acc.iter_mut().zip(dch.iter_mut()).zip(mch).zip(nch) {
            update(di, mi);
            *a += ni * *di;
        }
    }
    let tails = dc
        .into_remainder()
        .iter_mut()
        .zip(mc.remainder())
        .zip(nc.remainder());
    for (a, ((di, &mi), &ni)) in acc.iter_mut().zip(tails) {
        update(di, mi);
        *a += ni * *di;
    }
    sum8(&acc)
}

impl Strategy for Lmmaes {
    type State = LmmaesState;

    crate::strategy::state_accessors!();

    fn ask(&mut self) -> &Population {
        if !self.asked {
            let (lambda, n, k) = (self.state.lambda, self.dim, self.active());
            self.pop.resize(lambda);
            self.z.resize(lambda * n, 0.0);
            self.d.resize(lambda * n, 0.0);
            let (t, sigma, seed) = (self.state.generation, self.state.sigma, self.cfg.seed);
            let (paths, c_d, mean) = (&self.state.paths[..], &self.c_d[..], &self.state.mean[..]);
            let threads = sampling_threads(self.threads, lambda, n);
            let bufs = [&mut self.z[..], &mut self.d[..], self.pop.as_flat_mut()];
            Rows::new(lambda, bufs).per_group(threads, |first, [z, d, x]| {
                for (i, (z, d)) in (first..).zip(z.chunks_exact_mut(n).zip(d.chunks_exact_mut(n))) {
                    NormalStream::new(seed, &[streams::ES, t, i as u64]).fill(z);
                    d.copy_from_slice(z);
                }
                Self::transform_group(paths, c_d, n, k, d);
                for (x, d) in x.chunks_exact_mut(n).zip(d.chunks_exact(n)) {
                    for ((x, &di), &mi) in x.iter_mut().zip(d).zip(mean) {
                        *x = mi + sigma * di;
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
        let (n, k, sigma) = (self.dim, self.active(), self.state.sigma);
        // z = A_0⁻¹ ⋯ A_{k−1}⁻¹ d, with
        // A_j⁻¹ = (I − c M Mᵀ/((1 − c) + c ‖M‖²))/(1 − c) (Sherman-Morrison).
        let mut z: Vec<f64> = x
            .iter()
            .zip(&self.state.mean)
            .map(|(xi, mi)| (xi - mi) / sigma)
            .collect();
        for j in (0..k).rev() {
            let mj = &self.state.paths[j * n..(j + 1) * n];
            let c = self.c_d[j];
            let mm = dot(mj, mj);
            let dot = dot(mj, &z);
            let g = c * dot / ((1.0 - c) + c * mm);
            for (zi, &mi) in z.iter_mut().zip(mj) {
                *zi = (*zi - g * mi) / (1.0 - c);
            }
        }
        let nf = n as f64;
        let c_y = nf.sqrt() + 2.0 * nf / (nf + 2.0);
        let norm = z.iter().map(|v| v * v).sum::<f64>().sqrt();
        let factor = if self.cfg.clip_injection && norm > c_y {
            c_y / norm
        } else {
            1.0
        };
        z.iter_mut().for_each(|v| *v *= factor);
        let mut d = z.clone();
        Self::transform(&self.state.paths, &self.c_d, n, k, &mut d);
        for ((o, &di), &mi) in self
            .pop
            .get_mut(index)
            .iter_mut()
            .zip(&d)
            .zip(&self.state.mean)
        {
            *o = mi + sigma * di;
        }
        self.z[index * n..(index + 1) * n].copy_from_slice(&z);
        self.d[index * n..(index + 1) * n].copy_from_slice(&d);
        Ok(factor)
    }

    fn tell(&mut self, fitness: &[f64]) -> Result<Metrics, EsError> {
        let lambda = self.state.lambda;
        check_tell(self.asked, self.state.generation, fitness, lambda)?;
        let n = self.dim;
        argsort(fitness, &mut self.idx);
        let mut z_w = vec![0.0; n];
        let mut d_w = vec![0.0; n];
        for (k, &w) in self.weights.iter().enumerate() {
            let i = self.idx[k];
            let (z, d) = (&self.z[i * n..(i + 1) * n], &self.d[i * n..(i + 1) * n]);
            for j in 0..n {
                z_w[j] += w * z[j];
                d_w[j] += w * d[j];
            }
        }
        let sigma = self.state.sigma;
        for (m, dw) in self.state.mean.iter_mut().zip(&d_w) {
            *m += sigma * dw;
        }
        let r = &self.rates;
        let mut s_sq = 0.0;
        for (s, zw) in self.state.path_sigma.iter_mut().zip(&z_w) {
            *s = r.s_1 * *s + r.s_2 * zw;
            s_sq += *s * *s;
        }
        for (j, &(one, gain)) in r.paths.iter().enumerate() {
            for (mj, zw) in self.state.paths[j * n..(j + 1) * n].iter_mut().zip(&z_w) {
                *mj = one * *mj + gain * zw;
            }
        }
        self.state.sigma = sigma * ((r.c_s / 2.0) * (s_sq / n as f64 - 1.0)).exp();
        let t = self.state.generation;
        self.state.ranked.clear();
        self.state
            .ranked
            .extend(self.idx.iter().map(|&i| fitness[i]));
        self.state.generation += 1;
        self.asked = false;
        let mut m = generation_metrics(t, self.weights.len(), &self.state.ranked, self.state.sigma);
        m.set("es/path_norm", s_sq.sqrt());
        Ok(m)
    }

    fn mean(&self) -> &[f64] {
        &self.state.mean
    }
    fn sigma(&self) -> f64 {
        self.state.sigma
    }
    fn state(&self) -> LmmaesState {
        self.state.clone()
    }
    fn set_threads(&mut self, threads: Option<usize>) {
        self.threads = threads.map(|t| t.max(1));
    }

    fn set_state(&mut self, state: LmmaesState) -> Result<(), EsError> {
        check_vectors(&[
            ("state.mean", &state.mean, self.dim),
            ("state.path_sigma", &state.path_sigma, self.dim),
            ("state.paths", &state.paths, self.m * self.dim),
        ])?;
        if !(state.sigma > 0.0 && state.sigma.is_finite()) || state.lambda < 4 {
            return Err(EsError::IncompatibleState(format!(
                "sigma = {} must be finite and > 0, lambda = {} >= 4",
                state.sigma, state.lambda
            )));
        }
        let lambda = state.lambda;
        self.state = state;
        let (w, rates) = Self::rates_for(&self.cfg, self.dim, self.m, lambda);
        self.weights = w;
        self.rates = rates;
        self.asked = false;
        Ok(())
    }
}

impl Resizable for Lmmaes {
    fn set_lambda(&mut self, lambda: usize) -> Result<(), EsError> {
        if lambda < 4 {
            return Err(bad("lambda", lambda.to_string(), "allowed: lambda >= 4"));
        }
        if lambda != self.state.lambda {
            self.state.lambda = lambda;
            let (w, rates) = Self::rates_for(&self.cfg, self.dim, self.m, lambda);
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

    #[test]
    fn path_by_path_gives_the_bits_of_one_candidate_at_a_time() {
        // Both layouts of transform_group against transform, on either side
        // of the switch, three candidates (an odd group) and five paths.
        for n in [PATH_MAJOR_DIM - 5, PATH_MAJOR_DIM + 3] {
            let (k, count) = (5, 3);
            let mut s = NormalStream::new(1, &[n as u64]);
            let mut paths = vec![0.0; k * n];
            s.fill(&mut paths);
            let c_d: Vec<f64> = (0..k).map(|j| 0.1 / (j + 1) as f64).collect();
            let mut ds = vec![0.0; count * n];
            s.fill(&mut ds);
            let start = ds.clone();
            let mut one_by_one = ds.clone();
            for d in one_by_one.chunks_exact_mut(n) {
                Lmmaes::transform(&paths, &c_d, n, k, d);
            }
            Lmmaes::transform_group(&paths, &c_d, n, k, &mut ds);
            assert!(
                ds.iter()
                    .zip(&one_by_one)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "n = {n}"
            );
            assert_ne!(ds, start, "the paths moved the directions");
        }
    }
}

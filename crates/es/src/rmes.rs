//! Rm-ES (Li & Zhang, "A simple yet efficient evolution strategy for
//! large-scale black-box optimization", IEEE TEVC 22(5), 2018,
//! Algorithms 2 and 3): R1-ES with the one evolution path of its covariance
//! replaced by m paths p̂_1..p̂_m recorded at generations spaced about T
//! apart, so that sampling and memory are O(m n), never an n × n matrix.
//!
//! Generation t samples, for each candidate (Algorithm 3, line 4),
//! `x = m + σ (a^m z + b Σ_{i=1..m} a^{m−i} r_i p̂_i)`, `a = √(1 − c_cov)`,
//! `b = √c_cov`, `z ~ N(0, I)`, `r_i ~ N(0, 1)`: a normal with covariance
//! `a^{2m} I + c_cov Σ_i a^{2(m−i)} p̂_i p̂_iᵀ` (p̂_m the newest path). The
//! mean, the path p, the cumulative rank rate s and σ are then updated as in
//! R1-ES (eqs. 11-15 of the paper, [`crate::r1es`]: this type holds an
//! [`R1es`] and tells it each population), and the stored paths as in
//! Algorithm 2: with the gaps `t̂_{i+1} − t̂_i` between the generations at
//! which they were recorded, if the smallest gap exceeds T (or fewer than m
//! generations have passed) the oldest path is dropped, otherwise the later
//! path of the closest pair; the others move down one place and p̂_m ← p,
//! t̂_m ← t.
//!
//! Defaults are PyPop7 0.0.82's `es/rmes.py` (over its `es/r1es.py`):
//! m = 2 paths, T = n, λ = 4 + ⌊3 ln n⌋, μ = ⌊λ/2⌋, w_i ∝ ln((λ+1)/2) − ln i
//! (PyPop7's `ES._compute_weights`, [`WeightScheme::Pypop7`]; R1-ES alone
//! defaults to Li & Zhang's ln(μ+1), the same for odd λ), c_cov =
//! 1/(3√n + 5), c = 2/(n + 7), c_s = 0.3, q* = 0.3, d_σ = 1. The generation
//! index t of Algorithm 2 is PyPop7's: the number of generations sampled so
//! far, counted from 1 at the first update (so "fewer than m generations"
//! holds only at the first update when m = 2, and p̂_1 stays zero until the
//! gap to it exceeds T, as in PyPop7).
//!
//! Departures from PyPop7, each for the ask/tell setting of this crate:
//! - no restarts (PyPop7 restarts on stagnation, doubling λ and d_σ; see
//!   [`crate::sepcmaes`] on restarts here);
//! - m = 1 is allowed (PyPop7's `np.min` of an empty gap list fails): the one
//!   path is p itself, one generation late, and the sampling is R1-ES's;
//! - when λ changes between generations (RPSA), μ, the weights and μ_eff are
//!   recomputed (R1-ES's [`crate::Resizable`]); c_cov, c and T depend on n only;
//! - an injected solution's step `y = (x − m)/σ` is shortened to Mahalanobis
//!   norm `√n + 2n/(n + 2)` under the covariance above (Hansen 2011, as R1-ES
//!   does; the m × m system of the Woodbury identity, O(m² n)) unless
//!   `clip_injection` is off;
//! - normals come from this crate's per-candidate streams `(seed, ES, t, k)`
//!   (r_1..r_m first, then z_1..z_n), so the bits differ from NumPy's; the
//!   agreement with PyPop7 is statistical (`scripts/reference/pypop7/run_es.py
//!   --class rmes`, `tests/conformance.rs`).

use rpsa_core::Metrics;
use rpsa_core::rng::streams;
use serde::{Deserialize, Serialize};

use crate::EsError;
use crate::error::{bad, check_finite};
use crate::lambda::Resizable;
use crate::parallel::{Rows, sampling_threads};
use crate::r1es::{R1es, R1esConfig, R1esState};
use crate::ranking::WeightScheme;
use crate::sampler::NormalStream;
use crate::strategy::{Population, Strategy, check_inject};

/// Coordinates of the low-rank sum computed at a time in `ask` (16 kB).
const LOW_RANK_BLOCK: usize = 2048;

/// Parameters of Rm-ES; `None`: PyPop7's default (module docs). Unknown keys
/// are an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RmesConfig {
    /// Seed of every draw (generation t, candidate k: stream `(seed, ES, t, k)`).
    pub seed: u64,
    /// Population size λ ≥ 2; `None`: 4 + ⌊3 ln n⌋.
    pub lambda: Option<usize>,
    /// Number of evolution paths m ≥ 1 (Algorithm 2). Default 2.
    pub paths: usize,
    /// Generation gap T ≥ 1 (Algorithm 2); `None`: n.
    pub generation_gap: Option<u64>,
    /// Learning rate of the low-rank covariance; `None`: 1/(3√n + 5).
    pub c_cov: Option<f64>,
    /// Learning rate of the evolution path (eq. 12); `None`: 2/(n + 7).
    pub c: Option<f64>,
    /// Learning rate of the cumulative rank rate (eq. 14). Default 0.3.
    pub c_s: f64,
    /// Target rank difference q* (eq. 14). Default 0.3.
    pub q_star: f64,
    /// Step-size damping d_σ (eq. 15). Default 1.
    pub d_sigma: f64,
    /// Anchor of the log-linear weights. Default PyPop7's ln((λ+1)/2).
    pub weights: WeightScheme,
    /// Shorten an injected solution's step to Mahalanobis norm `√n + 2n/(n + 2)`.
    pub clip_injection: bool,
}

impl Default for RmesConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            lambda: None,
            paths: 2,
            generation_gap: None,
            c_cov: None,
            c: None,
            c_s: 0.3,
            q_star: 0.3,
            d_sigma: 1.0,
            weights: WeightScheme::Pypop7,
            clip_injection: true,
        }
    }
}

/// Everything Rm-ES changes from generation to generation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RmesState {
    /// What R1-ES keeps: generation, mean, σ, the path p, s, λ, the ranked
    /// fitness of the generation last told.
    pub r1es: R1esState,
    /// The stored paths p̂_1..p̂_m, oldest first, row-major (m × n).
    pub paths: Vec<f64>,
    /// t̂_i: the generation at which each stored path was recorded.
    pub recorded: Vec<u64>,
}

/// Rm-ES over `R^n`, minimising (module docs).
#[derive(Debug, Clone)]
pub struct Rmes {
    cfg: RmesConfig,
    dim: usize,
    m: usize,
    gap: u64,
    /// a = √(1 − c_cov), b = √c_cov.
    a: f64,
    b: f64,
    inner: R1es,
    paths: Vec<f64>,
    recorded: Vec<u64>,
    pop: Population,
    asked: bool,
    threads: Option<usize>,
}

impl Rmes {
    pub fn new(cfg: RmesConfig, m0: Vec<f64>, sigma0: f64) -> Result<Self, EsError> {
        let dim = crate::strategy::check_start(&m0, sigma0)?;
        let m = cfg.paths;
        if m == 0 || m > 4 * dim + 64 {
            return Err(bad(
                "paths",
                m.to_string(),
                "allowed: 1 <= paths <= 4n + 64",
            ));
        }
        let gap = cfg.generation_gap.unwrap_or(dim as u64);
        if gap == 0 {
            return Err(bad(
                "generation_gap",
                gap.to_string(),
                "allowed: generation_gap >= 1",
            ));
        }
        // R1-ES checks λ, c_cov, c, c_s, q_star and d_sigma (the same keys).
        let inner = R1es::new(
            R1esConfig {
                seed: cfg.seed,
                lambda: cfg.lambda,
                c_cov: cfg.c_cov,
                c: cfg.c,
                c_s: cfg.c_s,
                q_star: cfg.q_star,
                d_sigma: cfg.d_sigma,
                weights: cfg.weights,
                clip_injection: cfg.clip_injection,
            },
            m0,
            sigma0,
        )?;
        let c_cov = inner.c_cov();
        Ok(Self {
            dim,
            m,
            gap,
            a: (1.0 - c_cov).sqrt(),
            b: c_cov.sqrt(),
            inner,
            paths: vec![0.0; m * dim],
            recorded: vec![0; m],
            pop: Population::new(dim),
            asked: false,
            threads: None,
            cfg,
        })
    }

    pub fn config(&self) -> &RmesConfig {
        &self.cfg
    }

    /// The R1-ES this strategy updates its mean, p, s and σ with.
    pub fn r1es(&self) -> &R1es {
        &self.inner
    }

    /// The stored paths p̂_1..p̂_m, oldest first (m × n, row-major).
    pub fn paths(&self) -> &[f64] {
        &self.paths
    }

    /// t̂_1..t̂_m.
    pub fn recorded(&self) -> &[u64] {
        &self.recorded
    }

    /// Algorithm 2 after the update of generation `t` (PyPop7's count, from
    /// 1): drops one stored path and appends p.
    fn update_paths(&mut self, t: u64) {
        let (m, n) = (self.m, self.dim);
        // The later path of the closest pair (the first such pair on ties, as
        // NumPy's argmin), or the oldest when every gap exceeds T.
        let mut drop = 0;
        if m >= 2 {
            let (mut best, mut at) = (u64::MAX, 0);
            for i in 0..m - 1 {
                let d = self.recorded[i + 1] - self.recorded[i];
                if d < best {
                    best = d;
                    at = i;
                }
            }
            drop = if best > self.gap || t < m as u64 {
                0
            } else {
                at + 1
            };
        }
        self.paths.copy_within((drop + 1) * n.., drop * n);
        self.recorded.copy_within(drop + 1.., drop);
        self.paths[(m - 1) * n..].copy_from_slice(&self.inner.state_ref().path);
        self.recorded[m - 1] = t;
    }

    /// The covariance's scales: `a^{2m}` of the identity and
    /// `c_cov a^{2(m−i)}` of p̂_i p̂_iᵀ, i = 1..m.
    fn scales(&self) -> (f64, Vec<f64>) {
        let a2 = self.a * self.a;
        let alpha = a2.powi(self.m as i32);
        let beta = (1..=self.m)
            .map(|i| self.b * self.b * a2.powi((self.m - i) as i32))
            .collect();
        (alpha, beta)
    }

    /// Squared Mahalanobis norm `yᵀ C⁻¹ y` of the sampling covariance
    /// `C = α I + P B Pᵀ` (module docs) by the Woodbury identity:
    /// `(yᵀy − uᵀ (α B⁻¹ + PᵀP)⁻¹ u)/α`, `u = Pᵀ y`; the m × m system is
    /// positive definite and solved by Cholesky.
    fn mahalanobis_sq(&self, y: &[f64]) -> f64 {
        let (m, n) = (self.m, self.dim);
        let (alpha, beta) = self.scales();
        let row = |i: usize| &self.paths[i * n..(i + 1) * n];
        let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
        let mut k = vec![0.0; m * m];
        let mut u = vec![0.0; m];
        for i in 0..m {
            u[i] = dot(row(i), y);
            for j in 0..=i {
                let v = dot(row(i), row(j)) + if i == j { alpha / beta[i] } else { 0.0 };
                k[i * m + j] = v;
                k[j * m + i] = v;
            }
        }
        // K = L Lᵀ in place (lower triangle), then ‖L⁻¹ u‖² = uᵀ K⁻¹ u.
        for j in 0..m {
            let mut d = k[j * m + j];
            for l in 0..j {
                d -= k[j * m + l] * k[j * m + l];
            }
            let d = d.max(f64::MIN_POSITIVE).sqrt();
            k[j * m + j] = d;
            for i in j + 1..m {
                let mut v = k[i * m + j];
                for l in 0..j {
                    v -= k[i * m + l] * k[j * m + l];
                }
                k[i * m + j] = v / d;
            }
        }
        let mut w = u;
        for i in 0..m {
            for l in 0..i {
                w[i] -= k[i * m + l] * w[l];
            }
            w[i] /= k[i * m + i];
        }
        ((dot(y, y) - dot(&w, &w)) / alpha).max(0.0)
    }
}

impl Strategy for Rmes {
    type State = RmesState;

    fn dim(&self) -> usize {
        self.dim
    }
    fn lambda(&self) -> usize {
        self.inner.lambda()
    }
    fn generation(&self) -> u64 {
        self.inner.generation()
    }

    /// Algorithm 3, line 4, for each candidate k of generation t from its
    /// stream `(seed, ES, t, k)`: r_1..r_m, then z.
    fn ask(&mut self) -> &Population {
        if !self.asked {
            let (lambda, n, m) = (self.inner.lambda(), self.dim, self.m);
            self.pop.resize(lambda);
            let t = self.inner.generation();
            let st = self.inner.state_ref();
            let sigma = st.sigma;
            let (a, b, seed) = (self.a, self.b, self.cfg.seed);
            let a_m = a.powi(m as i32);
            let (paths, mean) = (&self.paths[..], &st.mean[..]);
            let threads = sampling_threads(self.threads, lambda, n);
            Rows::new(lambda, [self.pop.as_flat_mut()]).per_group(threads, |first, [rows]| {
                // Σ_i σ b a^{m−i} r_i p̂_i of one candidate, summed in the
                // order of i for each coordinate, a block of coordinates at a
                // time: the block's sum stays in L1 while the m paths pass,
                // and the block of the candidate is made from it at once
                // (the stream continues across blocks, `NormalStream`).
                let mut low_rank = vec![0.0; LOW_RANK_BLOCK.min(n)];
                let mut scales = vec![0.0; m];
                for (k, row) in (first..).zip(rows.chunks_exact_mut(n)) {
                    let mut stream = NormalStream::new(seed, &[streams::ES, t, k as u64]);
                    for (i, s) in (1..=m).zip(scales.iter_mut()) {
                        let r = stream.next_normal();
                        *s = sigma * b * a.powi((m - i) as i32) * r;
                    }
                    for (block, out) in row.chunks_mut(LOW_RANK_BLOCK).enumerate() {
                        let (lo, len) = (block * LOW_RANK_BLOCK, out.len());
                        let low = &mut low_rank[..len];
                        low.iter_mut().for_each(|v| *v = 0.0);
                        for (i, &scale) in scales.iter().enumerate() {
                            let p = &paths[i * n + lo..i * n + lo + len];
                            for (v, &pj) in low.iter_mut().zip(p) {
                                *v += scale * pj;
                            }
                        }
                        stream.fill_affine(out, &mean[lo..lo + len], low, sigma * a_m, 1.0);
                    }
                }
            });
            self.asked = true;
        }
        &self.pop
    }

    fn inject(&mut self, index: usize, x: &[f64]) -> Result<f64, EsError> {
        let (lambda, t) = (self.inner.lambda(), self.inner.generation());
        check_inject(self.asked, t, index, lambda, x, self.dim)?;
        let st = self.inner.state_ref();
        let sigma = st.sigma;
        let y: Vec<f64> = x
            .iter()
            .zip(&st.mean)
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
        let mean = &self.inner.state_ref().mean;
        for ((o, yi), mi) in self.pop.get_mut(index).iter_mut().zip(&y).zip(mean) {
            *o = mi + sigma * factor * yi;
        }
        Ok(factor)
    }

    /// R1-ES's update (eqs. 11-15) from the population asked, then
    /// Algorithm 2.
    fn tell(&mut self, fitness: &[f64]) -> Result<Metrics, EsError> {
        if !self.asked {
            return Err(EsError::NotAsked {
                call: "tell",
                generation: self.inner.generation(),
            });
        }
        let pop = std::mem::take(&mut self.pop);
        let told = self.inner.tell_population(pop.as_flat(), fitness);
        self.pop = pop;
        let mut metrics = told?;
        // PyPop7 counts generations from 1 at the first update.
        self.update_paths(self.inner.generation());
        self.asked = false;
        let gap = if self.m >= 2 {
            (0..self.m - 1)
                .map(|i| self.recorded[i + 1] - self.recorded[i])
                .min()
                .unwrap_or(0) as f64
        } else {
            f64::NAN
        };
        metrics.set("es/paths_min_gap", gap);
        Ok(metrics)
    }

    fn set_threads(&mut self, threads: Option<usize>) {
        self.threads = threads.map(|t| t.max(1));
    }
    fn mean(&self) -> &[f64] {
        self.inner.mean()
    }
    fn sigma(&self) -> f64 {
        self.inner.sigma()
    }

    fn state(&self) -> RmesState {
        RmesState {
            r1es: self.inner.state(),
            paths: self.paths.clone(),
            recorded: self.recorded.clone(),
        }
    }

    fn set_state(&mut self, state: RmesState) -> Result<(), EsError> {
        if state.paths.len() != self.m * self.dim {
            return Err(EsError::Dimension {
                what: "state.paths",
                expected: self.m * self.dim,
                got: state.paths.len(),
            });
        }
        check_finite("state.paths", &state.paths)?;
        if state.recorded.len() != self.m || state.recorded.windows(2).any(|w| w[0] > w[1]) {
            return Err(EsError::IncompatibleState(format!(
                "recorded = {:?}: {} generations, non-decreasing",
                state.recorded, self.m
            )));
        }
        self.inner.set_state(state.r1es)?;
        self.paths = state.paths;
        self.recorded = state.recorded;
        self.asked = false;
        Ok(())
    }

    fn tell_initial_fitness(&mut self, fitness_of_mean: f64) {
        self.inner.tell_initial_fitness(fitness_of_mean)
    }
}

impl Resizable for Rmes {
    fn set_lambda(&mut self, lambda: usize) -> Result<(), EsError> {
        if lambda != self.inner.lambda() {
            self.inner.set_lambda(lambda)?;
            self.asked = false;
        }
        Ok(())
    }

    fn ranked_fitness(&self) -> &[f64] {
        self.inner.ranked_fitness()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::functions::sphere;

    fn es(dim: usize, paths: usize, gap: Option<u64>) -> Rmes {
        let cfg = RmesConfig {
            seed: 3,
            paths,
            generation_gap: gap,
            ..RmesConfig::default()
        };
        Rmes::new(cfg, vec![2.0; dim], 0.5).unwrap()
    }

    fn step(es: &mut Rmes) {
        let f: Vec<f64> = es.ask().iter().map(sphere).collect();
        es.tell(&f).unwrap();
    }

    #[test]
    fn algorithm_2_keeps_paths_about_t_apart() {
        // m = 3, T = 4: the first update (t = 1 < m) shifts all; then the
        // later path of the closest pair goes until the closest gap exceeds T.
        let mut s = es(6, 3, Some(4));
        let mut seen = Vec::new();
        for _ in 0..14 {
            step(&mut s);
            seen.push(s.recorded().to_vec());
        }
        assert_eq!(seen[0], [0, 0, 1]);
        assert_eq!(seen[1], [0, 1, 2]);
        // [0, 1, 2]: gaps 1, 1 → the first closest pair (0, 1): drop 1.
        assert_eq!(seen[2], [0, 2, 3]);
        // [0, 2, 3]: gaps 2, 1 → the closest pair is (2, 3): drop 3.
        assert_eq!(seen[3], [0, 2, 4]);
        assert_eq!(seen[4], [0, 4, 5]);
        // [0, 4, 8]: gaps 4, 4 (not above T) → drop 4.
        assert_eq!(seen[8], [0, 8, 9]);
        // [0, 8, 13]: gaps 8, 5, both above T → drop the oldest.
        assert_eq!(seen[12], [0, 8, 13]);
        assert_eq!(seen[13], [8, 13, 14]);
        // The newest stored path is p itself.
        assert_eq!(&s.paths()[2 * 6..], &s.r1es().state_ref().path[..]);
    }

    #[test]
    fn the_population_has_the_rank_m_covariance() {
        // Paths set by hand: the sample covariance of many candidates is
        // a^{2m} I + c_cov Σ a^{2(m−i)} p̂_i p̂_iᵀ.
        let n = 3;
        let cfg = RmesConfig {
            lambda: Some(20_000),
            c_cov: Some(0.3),
            ..RmesConfig::default()
        };
        let mut s = Rmes::new(cfg, vec![0.0; n], 1.0).unwrap();
        let mut st = s.state();
        st.paths = vec![2.0, 0.0, 0.0, 0.0, 1.0, 1.0];
        st.recorded = vec![1, 2];
        s.set_state(st).unwrap();
        let pop = s.ask().clone();
        let mut c = [[0.0; 3]; 3];
        for x in pop.iter() {
            for i in 0..n {
                for j in 0..n {
                    c[i][j] += x[i] * x[j] / pop.len() as f64;
                }
            }
        }
        let a2: f64 = 0.7;
        let p = [[2.0, 0.0, 0.0], [0.0, 1.0, 1.0]];
        for i in 0..n {
            for j in 0..n {
                let want = if i == j { a2 * a2 } else { 0.0 }
                    + 0.3 * (a2 * p[0][i] * p[0][j] + p[1][i] * p[1][j]);
                assert!(
                    (c[i][j] - want).abs() < 0.05,
                    "C[{i}][{j}] = {} vs {want}",
                    c[i][j]
                );
            }
        }
        // The Mahalanobis norm by Woodbury against the 3 × 3 inverse.
        let y = [0.3, -1.2, 0.7];
        let full = |i: usize, j: usize| {
            (if i == j { a2 * a2 } else { 0.0 })
                + 0.3 * (a2 * p[0][i] * p[0][j] + p[1][i] * p[1][j])
        };
        let m3 = [
            [full(0, 0), full(0, 1), full(0, 2)],
            [full(1, 0), full(1, 1), full(1, 2)],
            [full(2, 0), full(2, 1), full(2, 2)],
        ];
        // Solve m3 x = y by Cramer's rule.
        let det = |m: [[f64; 3]; 3]| {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let d = det(m3);
        let mut want = 0.0;
        for k in 0..3 {
            let mut mk = m3;
            for r in 0..3 {
                mk[r][k] = y[r];
            }
            want += y[k] * det(mk) / d;
        }
        let got = s.mahalanobis_sq(&y);
        assert!((got - want).abs() < 1e-12 * want, "{got} vs {want}");
    }

    #[test]
    fn one_path_samples_as_r1es_with_p() {
        // m = 1: x = m + σ(√(1−c_cov) z + √c_cov r p̂_1), R1-ES's form.
        let mut s = es(5, 1, None);
        for _ in 0..3 {
            step(&mut s);
        }
        assert_eq!(s.paths(), &s.r1es().state_ref().path[..]);
        assert_eq!(s.recorded(), [3]);
    }

    #[test]
    fn minimises_a_sphere_and_resumes_bit_exactly() {
        let mut s = es(20, 2, None);
        s.tell_initial_fitness(sphere(s.mean()));
        for _ in 0..50 {
            step(&mut s);
        }
        let mut back = es(20, 2, None);
        back.set_state(s.state()).unwrap();
        for _ in 0..150 {
            let f: Vec<f64> = s.ask().iter().map(sphere).collect();
            let g: Vec<f64> = back.ask().iter().map(sphere).collect();
            assert_eq!(f, g);
            s.tell(&f).unwrap();
            back.tell(&g).unwrap();
        }
        assert!(sphere(s.mean()) < 1e-6, "{}", sphere(s.mean()));
        assert_eq!(s.state(), back.state());
    }

    #[test]
    fn bad_settings_are_named() {
        for (cfg, field) in [
            (
                RmesConfig {
                    paths: 0,
                    ..RmesConfig::default()
                },
                "paths",
            ),
            (
                RmesConfig {
                    generation_gap: Some(0),
                    ..RmesConfig::default()
                },
                "generation_gap",
            ),
            (
                RmesConfig {
                    c_cov: Some(1.5),
                    ..RmesConfig::default()
                },
                "c_cov",
            ),
            (
                RmesConfig {
                    lambda: Some(1),
                    ..RmesConfig::default()
                },
                "lambda",
            ),
        ] {
            let e = Rmes::new(cfg, vec![0.0; 4], 1.0).unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        }
        let mut s = es(4, 2, None);
        assert!(s.tell(&[0.0; 10]).is_err(), "tell before ask");
        let lambda = s.lambda();
        s.ask();
        assert!(s.inject(lambda, &[0.0; 4]).is_err());
        // A far solution is clipped, a near one enters as it is.
        assert!(s.inject(0, &[1e3; 4]).unwrap() < 1.0);
        assert_eq!(s.inject(1, &[2.1; 4]).unwrap(), 1.0);
        assert_eq!(s.ask().get(1), &[2.1; 4]);
    }
}

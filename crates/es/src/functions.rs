//! Test functions (as `pypop7.benchmarks.base_functions`, 0.0.82) and seeded
//! noise models.

use std::fmt;
use std::str::FromStr;

use rand::Rng as _;
use rand_distr::StandardNormal;
use rpsa_core::rng::{derive_rng, streams};
use serde::{Deserialize, Serialize};

use crate::EsError;

/// `Σ x_i²`, as [`dot`]`(x, x)`.
pub fn sphere(x: &[f64]) -> f64 {
    dot(x, x)
}

/// `Σ x_i y_i` over the shorter of the two, in eight interleaved partial sums
/// (which the compiler vectorises; a plain sum is one dependent add per
/// element) added pairwise at the end; as accurate as the plain sum or better.
pub fn dot(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &y[..n]);
    let mut acc = [0.0f64; 8];
    let mut xs = x.chunks_exact(8);
    let mut ys = y.chunks_exact(8);
    for (cx, cy) in (&mut xs).zip(&mut ys) {
        for ((a, u), v) in acc.iter_mut().zip(cx).zip(cy) {
            *a += u * v;
        }
    }
    for ((a, u), v) in acc.iter_mut().zip(xs.remainder()).zip(ys.remainder()) {
        *a += u * v;
    }
    sum8(&acc)
}

/// The pairwise sum of [`dot`]'s eight partial sums.
#[inline(always)]
pub(crate) fn sum8(acc: &[f64; 8]) -> f64 {
    ((acc[0] + acc[4]) + (acc[2] + acc[6])) + ((acc[1] + acc[5]) + (acc[3] + acc[7]))
}

/// `x_1² + 10⁶ Σ_{i≥2} x_i²`.
pub fn cigar(x: &[f64]) -> f64 {
    match x.split_first() {
        Some((first, rest)) => first * first + 1e6 * sphere(rest),
        None => 0.0,
    }
}

/// `10⁶ x_1² + Σ_{i≥2} x_i²`.
pub fn discus(x: &[f64]) -> f64 {
    match x.split_first() {
        Some((first, rest)) => 1e6 * first * first + sphere(rest),
        None => 0.0,
    }
}

/// `Σ 10^{6 (i−1)/(n−1)} x_i²` (coefficient 1 when n = 1).
pub fn ellipsoid(x: &[f64]) -> f64 {
    let n = x.len();
    x.iter()
        .enumerate()
        .map(|(i, v)| ellipsoid_coefficient(i, n) * v * v)
        .sum()
}

fn ellipsoid_coefficient(i: usize, n: usize) -> f64 {
    if n <= 1 {
        1.0
    } else {
        10f64.powf(6.0 * i as f64 / (n - 1) as f64)
    }
}

/// `100 Σ (x_{i+1} − x_i²)² + Σ (x_i − 1)²` over i = 1..n−1.
pub fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (w[0] - 1.0).powi(2))
        .sum()
}

/// The test functions by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TestFunction {
    Sphere,
    Ellipsoid,
    Rosenbrock,
    Cigar,
    Discus,
}

impl TestFunction {
    pub const ALL: [TestFunction; 5] = [
        Self::Sphere,
        Self::Ellipsoid,
        Self::Rosenbrock,
        Self::Cigar,
        Self::Discus,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::Sphere => "sphere",
            Self::Ellipsoid => "ellipsoid",
            Self::Rosenbrock => "rosenbrock",
            Self::Cigar => "cigar",
            Self::Discus => "discus",
        }
    }

    /// Evaluates at `x` (the ellipsoid recomputes its coefficients: use
    /// [`Problem`] in loops).
    pub fn eval(self, x: &[f64]) -> f64 {
        match self {
            Self::Sphere => sphere(x),
            Self::Ellipsoid => ellipsoid(x),
            Self::Rosenbrock => rosenbrock(x),
            Self::Cigar => cigar(x),
            Self::Discus => discus(x),
        }
    }

    /// The value at the optimum (0 for all five).
    pub fn optimum(self) -> f64 {
        0.0
    }
}

impl fmt::Display for TestFunction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TestFunction {
    type Err = EsError;
    fn from_str(s: &str) -> Result<Self, EsError> {
        Self::ALL
            .into_iter()
            .find(|f| f.name() == s.to_ascii_lowercase())
            .ok_or_else(|| EsError::Parse {
                what: "test function",
                input: s.into(),
                expected: "one of sphere, ellipsoid, rosenbrock, cigar, discus",
            })
    }
}

/// A test function at a fixed dimension, with precomputed coefficients.
#[derive(Debug, Clone)]
pub struct Problem {
    pub function: TestFunction,
    coefficients: Vec<f64>,
}

impl Problem {
    pub fn new(function: TestFunction, dim: usize) -> Self {
        let coefficients = match function {
            TestFunction::Ellipsoid => (0..dim).map(|i| ellipsoid_coefficient(i, dim)).collect(),
            _ => Vec::new(),
        };
        Self {
            function,
            coefficients,
        }
    }

    /// The noise-free value at `x`.
    pub fn eval(&self, x: &[f64]) -> f64 {
        match self.function {
            TestFunction::Ellipsoid if self.coefficients.len() == x.len() => x
                .iter()
                .zip(&self.coefficients)
                .map(|(v, c)| c * v * v)
                .sum(),
            f => f.eval(x),
        }
    }
}

/// A noise model on top of a function value.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "strength")]
pub enum Noise {
    /// f.
    #[default]
    None,
    /// f + s·N(0, 1).
    Additive(f64),
    /// f·(1 + s·N(0, 1)).
    Multiplicative(f64),
}

impl Noise {
    /// Applies the noise to `f` with the standard normal draw `xi`.
    pub fn apply(self, f: f64, xi: f64) -> f64 {
        match self {
            Noise::None => f,
            Noise::Additive(s) => f + s * xi,
            Noise::Multiplicative(s) => f * (1.0 + s * xi),
        }
    }
}

impl fmt::Display for Noise {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Noise::None => f.write_str("none"),
            Noise::Additive(s) => write!(f, "additive:{s}"),
            Noise::Multiplicative(s) => write!(f, "multiplicative:{s}"),
        }
    }
}

impl FromStr for Noise {
    type Err = EsError;
    /// `none`, `additive:S` or `multiplicative:S` with S ≥ 0.
    fn from_str(s: &str) -> Result<Self, EsError> {
        let err = || EsError::Parse {
            what: "noise",
            input: s.into(),
            expected: "none, additive:S or multiplicative:S with a number S >= 0",
        };
        if s == "none" {
            return Ok(Noise::None);
        }
        let (kind, strength) = s.split_once(':').ok_or_else(err)?;
        let strength: f64 = strength.parse().map_err(|_| err())?;
        if !(strength >= 0.0 && strength.is_finite()) {
            return Err(err());
        }
        match kind {
            "additive" | "add" => Ok(Noise::Additive(strength)),
            "multiplicative" | "mul" => Ok(Noise::Multiplicative(strength)),
            _ => Err(err()),
        }
    }
}

/// A problem with seeded noise: the k-th evaluation draws its noise from the
/// stream `(seed, FITNESS_NOISE, k)`.
#[derive(Debug, Clone)]
pub struct NoisyProblem {
    pub problem: Problem,
    pub noise: Noise,
    seed: u64,
    count: u64,
}

impl NoisyProblem {
    pub fn new(problem: Problem, noise: Noise, seed: u64) -> Self {
        Self {
            problem,
            noise,
            seed,
            count: 0,
        }
    }

    /// A noisy evaluation (counts towards the noise stream).
    pub fn eval(&mut self, x: &[f64]) -> f64 {
        let f = self.problem.eval(x);
        let k = self.count;
        self.count += 1;
        if self.noise == Noise::None {
            return f;
        }
        let xi: f64 = derive_rng(self.seed, &[streams::FITNESS_NOISE, k]).sample(StandardNormal);
        self.noise.apply(f, xi)
    }

    /// The noise-free value.
    pub fn true_value(&self, x: &[f64]) -> f64 {
        self.problem.eval(x)
    }

    /// Evaluations so far.
    pub fn evaluations(&self) -> u64 {
        self.count
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn values_match_pypop7_definitions() {
        // Values computed with pypop7.benchmarks.base_functions 0.0.82.
        let x = [1.0, 2.0, 3.0, 4.0];
        assert_relative_eq!(sphere(&x), 30.0);
        assert_relative_eq!(cigar(&x), 1.0 + 1e6 * 29.0);
        assert_relative_eq!(discus(&x), 1e6 + 29.0);
        assert_relative_eq!(rosenbrock(&x), 100.0 + 101.0 + 2504.0);
        let e = 1.0 + 100.0 * 4.0 + 10_000.0 * 9.0 + 1e6 * 16.0;
        assert_relative_eq!(ellipsoid(&x), e, max_relative = 1e-12);
        assert_relative_eq!(
            Problem::new(TestFunction::Ellipsoid, 4).eval(&x),
            e,
            max_relative = 1e-12
        );
        assert_relative_eq!(rosenbrock(&[1.0; 7]), 0.0);
    }

    #[test]
    fn parse_roundtrip() {
        for f in TestFunction::ALL {
            assert_eq!(f.name().parse::<TestFunction>().unwrap(), f);
        }
        assert!("spheer".parse::<TestFunction>().is_err());
        assert_eq!(
            "additive:0.1".parse::<Noise>().unwrap(),
            Noise::Additive(0.1)
        );
        assert_eq!(
            "multiplicative:2".parse::<Noise>().unwrap(),
            Noise::Multiplicative(2.0)
        );
        assert!("additive:-1".parse::<Noise>().is_err());
        assert!("gaussian:1".parse::<Noise>().is_err());
    }

    #[test]
    fn noise_is_seeded_and_has_the_right_scale() {
        let p = Problem::new(TestFunction::Sphere, 3);
        let mut a = NoisyProblem::new(p.clone(), Noise::Additive(2.0), 5);
        let mut b = NoisyProblem::new(p, Noise::Additive(2.0), 5);
        let x = [0.0; 3];
        let va: Vec<f64> = (0..2000).map(|_| a.eval(&x)).collect();
        let vb: Vec<f64> = (0..2000).map(|_| b.eval(&x)).collect();
        assert_eq!(va, vb);
        let var = va.iter().map(|v| v * v).sum::<f64>() / va.len() as f64;
        assert!((var.sqrt() - 2.0).abs() < 0.15, "std {}", var.sqrt());
    }
}

//! RPSA: population-size control from the rank change of consecutive
//! generations (eqs. 16-20 of the paper).
//!
//! ## Ranking generations of different sizes (eqs. 16-18)
//! All `λ_{t-1} + λ_t` fitness values of the previous generation `F_t` and the
//! current one `F_{t+1}` are merged and ranked `1..=N` (mid-ranks for ties, so
//! two generations of equal values give exactly `r = 0`). `A_t` and `A_{t+1}`
//! are the average ranks over *all* members of each generation (eqs. 16, 17),
//! and `r = 2 (A_{t+1} − A_t) / (λ_{t-1} + λ_t)` (eq. 18). With this
//! normalisation `r ∈ [−1, 1]` for any two sizes: −1 when every current value
//! beats every previous one, +1 in the opposite case. So eq. 18 needs no change
//! for unequal sizes; see [`rank_difference`].
//!
//! ## The sign (eq. 19)
//! `r < 0` means the current generation is better. Under a dominating noise the
//! two generations cannot be told apart, `r ≈ 0`. Read literally, eq. 19
//! (`ψ ← (1 − c_λ) ψ + c_λ (r − r*)`) then drives ψ negative and λ down, and
//! it does the same on steady noiseless progress (`r < 0`): λ would shrink in
//! both regimes, the opposite of section 3.2's purpose. With
//! [`SignConvention::NoiseGrows`] (the default) eq. 19 is applied to the
//! normalised *improvement* `−r`:
//! `ψ ← (1 − c_λ) ψ + c_λ (r* − (−r))`, so λ grows while the measured
//! improvement stays below the tolerated level `r*` (noise dominates) and
//! shrinks while it is above (clear progress). [`SignConvention::Literal`]
//! keeps the printed formula for comparison.
//!
//! ## Rounding (eq. 20)
//! Eq. 20 is applied to a real-valued `λ̃` kept in the state, clamped to
//! `[λ_min, λ_max]`; the population size used is `round(λ̃)`. Rounding λ itself
//! each generation would swallow every change smaller than ½.

use serde::{Deserialize, Serialize};

use crate::EsError;
use crate::ranking::merged_rank_sums;

/// How eq. (19) reads the sign of the rank difference (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SignConvention {
    /// `ψ ← (1 − c_λ) ψ + c_λ (r* + r)`: λ grows when consecutive generations
    /// are hard to tell apart (noise), shrinks on clear progress. Default.
    #[default]
    NoiseGrows,
    /// `ψ ← (1 − c_λ) ψ + c_λ (r − r*)` as printed in eq. (19).
    Literal,
}

/// Parameters of RPSA. Unknown keys are an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RpsaConfig {
    /// Smoothing rate c_λ ∈ (0, 1] of eq. (19). Default 1: ψ follows the
    /// latest rank difference, so λ grows before σ has collapsed under the
    /// noise (the paper gives no value; see the crate README for the sweep,
    /// `cargo run --release -p rpsa-es --example noise -- sweep`).
    pub c_lambda: f64,
    /// Tolerated rank difference r* ∈ (0, 0.5) of eq. (19). Default 0.1 (the
    /// paper gives no value). Noiseless R1-ES on the sphere shows an average
    /// r ≈ −0.2 (n = 10 and 100), so r* below 0.2 keeps λ near λ_min there.
    pub r_star: f64,
    /// Damping d_λ ≥ 1 of eq. (20). Default 1, as in the paper.
    pub d_lambda: f64,
    /// Smallest population size; `None`: the initial λ.
    pub lambda_min: Option<usize>,
    /// Largest population size; `None`: 10 × the initial λ (a larger cap
    /// changed no final f in the sweep, only spent more evaluations).
    pub lambda_max: Option<usize>,
    /// Sign convention of eq. (19).
    pub sign: SignConvention,
}

impl Default for RpsaConfig {
    fn default() -> Self {
        Self {
            c_lambda: 1.0,
            r_star: 0.1,
            d_lambda: 1.0,
            lambda_min: None,
            lambda_max: None,
            sign: SignConvention::NoiseGrows,
        }
    }
}

/// Resolved bounds (after defaults), validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LambdaBounds {
    pub min: usize,
    pub max: usize,
}

impl RpsaConfig {
    /// Validates the fields and resolves the λ bounds for an initial λ.
    pub fn validate(&self, lambda0: usize) -> Result<LambdaBounds, EsError> {
        let bad = |field, value: String, allowed| {
            Err(EsError::InvalidConfig {
                field,
                value,
                allowed,
            })
        };
        if !(self.c_lambda > 0.0 && self.c_lambda <= 1.0) {
            return bad(
                "rpsa.c_lambda",
                self.c_lambda.to_string(),
                "allowed: 0 < c_lambda <= 1",
            );
        }
        if !(self.r_star > 0.0 && self.r_star < 1.0) {
            return bad(
                "rpsa.r_star",
                self.r_star.to_string(),
                "allowed: 0 < r_star < 1 (the paper: < 0.5)",
            );
        }
        if !(self.d_lambda >= 1.0 && self.d_lambda.is_finite()) {
            return bad(
                "rpsa.d_lambda",
                self.d_lambda.to_string(),
                "allowed: finite d_lambda >= 1",
            );
        }
        let min = self.lambda_min.unwrap_or(lambda0);
        let max = self.lambda_max.unwrap_or(lambda0.saturating_mul(10));
        if min < 2 {
            return bad(
                "rpsa.lambda_min",
                min.to_string(),
                "allowed: lambda_min >= 2",
            );
        }
        if max < min {
            return bad(
                "rpsa.lambda_max",
                max.to_string(),
                "allowed: lambda_max >= lambda_min",
            );
        }
        if lambda0 < min || lambda0 > max {
            return bad(
                "lambda",
                lambda0.to_string(),
                "allowed: lambda_min <= initial lambda <= lambda_max",
            );
        }
        Ok(LambdaBounds { min, max })
    }
}

/// What RPSA carries from generation to generation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RpsaState {
    /// Smoothed rank difference ψ of eq. (19), ψ_0 = 0.
    pub psi: f64,
    /// Real-valued population size λ̃ of eq. (20); λ = round(λ̃).
    pub lambda_real: f64,
}

impl RpsaState {
    pub fn new(lambda0: usize) -> Self {
        Self {
            psi: 0.0,
            lambda_real: lambda0 as f64,
        }
    }
}

/// Eqs. (16)-(18): the normalised average-rank difference `r ∈ [−1, 1]` of the
/// current generation `cur` against the previous one `prev`, ranked together
/// (mid-ranks). Negative when `cur` is better. Either may be in any order.
pub fn rank_difference(prev: &[f64], cur: &[f64]) -> f64 {
    if prev.is_empty() || cur.is_empty() {
        return 0.0;
    }
    let (sum_prev, sum_cur) = merged_rank_sums(prev, cur);
    let a_prev = sum_prev / prev.len() as f64; // eq. (16)
    let a_cur = sum_cur / cur.len() as f64; // eq. (17)
    2.0 / (prev.len() + cur.len()) as f64 * (a_cur - a_prev) // eq. (18)
}

/// One RPSA step: updates ψ (eq. 19) and λ̃ (eq. 20) from the rank
/// difference `r`, and returns the new integer λ.
pub fn update(cfg: &RpsaConfig, bounds: LambdaBounds, state: &mut RpsaState, r: f64) -> usize {
    let drive = match cfg.sign {
        SignConvention::NoiseGrows => cfg.r_star + r,
        SignConvention::Literal => r - cfg.r_star,
    };
    state.psi = (1.0 - cfg.c_lambda) * state.psi + cfg.c_lambda * drive; // eq. (19)
    let next = state.lambda_real * (state.psi / cfg.d_lambda).exp(); // eq. (20)
    state.lambda_real = next.clamp(bounds.min as f64, bounds.max as f64);
    (state.lambda_real.round() as usize).clamp(bounds.min, bounds.max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn rank_difference_extremes_for_unequal_sizes() {
        let prev = [5.0, 6.0, 7.0];
        let better = [0.0, 1.0, 2.0, 3.0, 4.0, 0.5, 0.7];
        assert_relative_eq!(rank_difference(&prev, &better), -1.0, epsilon = 1e-12);
        assert_relative_eq!(rank_difference(&better, &prev), 1.0, epsilon = 1e-12);
        // Identical distributions give 0.
        assert_relative_eq!(
            rank_difference(&[1.0, 2.0], &[1.0, 2.0, 1.0, 2.0]),
            0.0,
            epsilon = 1e-12
        );
    }

    #[test]
    fn sign_conventions_disagree_on_noise() {
        let bounds = LambdaBounds { min: 10, max: 1000 };
        let mut grow = RpsaState::new(10);
        let mut lit = RpsaState::new(10);
        let cfg_g = RpsaConfig::default();
        let cfg_l = RpsaConfig {
            sign: SignConvention::Literal,
            lambda_min: Some(2),
            ..RpsaConfig::default()
        };
        let bounds_l = LambdaBounds { min: 2, max: 1000 };
        for _ in 0..30 {
            update(&cfg_g, bounds, &mut grow, 0.0);
            update(&cfg_l, bounds_l, &mut lit, 0.0);
        }
        assert!(
            grow.lambda_real > 20.0,
            "NoiseGrows: λ̃ = {}",
            grow.lambda_real
        );
        assert!(lit.lambda_real < 10.0, "Literal: λ̃ = {}", lit.lambda_real);
        // Clear progress shrinks λ under NoiseGrows, down to the bound.
        for _ in 0..200 {
            update(&cfg_g, bounds, &mut grow, -0.5);
        }
        assert_relative_eq!(grow.lambda_real, 10.0);
    }

    #[test]
    fn validate_names_the_field() {
        let e = RpsaConfig {
            r_star: 0.0,
            ..Default::default()
        }
        .validate(10)
        .unwrap_err();
        assert!(e.to_string().contains("rpsa.r_star"), "{e}");
        let e = RpsaConfig {
            lambda_min: Some(20),
            lambda_max: Some(10),
            ..Default::default()
        }
        .validate(10)
        .unwrap_err();
        assert!(e.to_string().contains("lambda_max"), "{e}");
    }
}

//! Initial means: a constant, or uniform in a box drawn from the seed.

use std::fmt;
use std::str::FromStr;

use rand::Rng as _;
use rpsa_core::rng::{derive_rng, streams};
use serde::{Deserialize, Serialize};

use crate::EsError;

/// How the initial mean m0 is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialMean {
    /// The same value in every coordinate.
    Constant(f64),
    /// Uniform in `[lo, hi)` per coordinate, drawn from the stream
    /// `(seed, ES_INIT)` (as PyPop7 draws its mean inside the bounds).
    Uniform { lo: f64, hi: f64 },
}

impl InitialMean {
    pub fn sample(self, dim: usize, seed: u64) -> Vec<f64> {
        match self {
            InitialMean::Constant(v) => vec![v; dim],
            InitialMean::Uniform { lo, hi } => {
                let mut rng = derive_rng(seed, &[streams::ES_INIT]);
                (0..dim).map(|_| rng.random_range(lo..hi)).collect()
            }
        }
    }
}

impl fmt::Display for InitialMean {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InitialMean::Constant(v) => write!(f, "{v}"),
            InitialMean::Uniform { lo, hi } => write!(f, "uniform:{lo}:{hi}"),
        }
    }
}

impl FromStr for InitialMean {
    type Err = EsError;
    /// A number (`3.0`) or `uniform:LO:HI` with LO < HI.
    fn from_str(s: &str) -> Result<Self, EsError> {
        let err = || EsError::Parse {
            what: "initial mean",
            input: s.into(),
            expected: "a finite number, or uniform:LO:HI with finite LO < HI",
        };
        if let Some(rest) = s.strip_prefix("uniform:") {
            let (lo, hi) = rest.split_once(':').ok_or_else(err)?;
            let lo: f64 = lo.parse().map_err(|_| err())?;
            let hi: f64 = hi.parse().map_err(|_| err())?;
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(err());
            }
            return Ok(InitialMean::Uniform { lo, hi });
        }
        let v: f64 = s.parse().map_err(|_| err())?;
        if !v.is_finite() {
            return Err(err());
        }
        Ok(InitialMean::Constant(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_samples() {
        assert_eq!(
            "2.5".parse::<InitialMean>().unwrap(),
            InitialMean::Constant(2.5)
        );
        let u: InitialMean = "uniform:-10:10".parse().unwrap();
        let a = u.sample(1000, 3);
        assert_eq!(a, u.sample(1000, 3));
        assert_ne!(a, u.sample(1000, 4));
        assert!(a.iter().all(|v| (-10.0..10.0).contains(v)));
        assert!("uniform:1:0".parse::<InitialMean>().is_err());
        assert!("nan".parse::<InitialMean>().is_err());
        assert!("x".parse::<InitialMean>().is_err());
    }
}

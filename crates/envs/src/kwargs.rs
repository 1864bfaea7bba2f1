//! Keyword arguments of environment constructors (Gymnasium's `gym.make(id, **kwargs)`).

use serde_json::{Map, Value};

use crate::EnvError;

/// A set of keyword arguments, as JSON values by name.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Kwargs(pub Map<String, Value>);

impl Kwargs {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn from_json(value: &Value) -> Result<Self, EnvError> {
        match value {
            Value::Object(m) => Ok(Self(m.clone())),
            Value::Null => Ok(Self::default()),
            _ => Err(EnvError::BadKwarg {
                env: "?".into(),
                key: "kwargs".into(),
                message: "must be a JSON object".into(),
            }),
        }
    }

    /// Sets `key` to `value` (builder style).
    pub fn with(mut self, key: &str, value: impl Into<Value>) -> Self {
        self.0.insert(key.to_string(), value.into());
        self
    }

    /// Errors on any key not in `accepted`, listing the accepted ones.
    pub fn check_known(&self, env: &str, accepted: &[&str]) -> Result<(), EnvError> {
        for key in self.0.keys() {
            if !accepted.contains(&key.as_str()) {
                return Err(EnvError::UnknownKwarg {
                    env: env.into(),
                    key: key.clone(),
                    accepted: accepted.join(", "),
                });
            }
        }
        Ok(())
    }

    pub fn f64_or(&self, env: &str, key: &str, default: f64) -> Result<f64, EnvError> {
        match self.0.get(key) {
            None => Ok(default),
            Some(v) => v
                .as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| EnvError::BadKwarg {
                    env: env.into(),
                    key: key.into(),
                    message: format!("expected a finite number, got {v}"),
                }),
        }
    }

    pub fn bool_or(&self, env: &str, key: &str, default: bool) -> Result<bool, EnvError> {
        match self.0.get(key) {
            None => Ok(default),
            Some(v) => v.as_bool().ok_or_else(|| EnvError::BadKwarg {
                env: env.into(),
                key: key.into(),
                message: format!("expected true or false, got {v}"),
            }),
        }
    }

    /// A positive integer (e.g. `frame_skip`).
    pub fn usize_or(&self, env: &str, key: &str, default: usize) -> Result<usize, EnvError> {
        match self.0.get(key) {
            None => Ok(default),
            Some(v) => v
                .as_u64()
                .filter(|&n| n >= 1)
                .map(|n| n as usize)
                .ok_or_else(|| EnvError::BadKwarg {
                    env: env.into(),
                    key: key.into(),
                    message: format!("expected a positive integer, got {v}"),
                }),
        }
    }

    /// A string, if `key` is present (an error if it is present and not a string).
    pub fn str_opt(&self, env: &str, key: &str) -> Result<Option<&str>, EnvError> {
        match self.0.get(key) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s)),
            Some(v) => Err(EnvError::BadKwarg {
                env: env.into(),
                key: key.into(),
                message: format!("expected a string, got {v}"),
            }),
        }
    }

    /// The raw JSON value of `key`.
    pub fn get(&self, key: &str) -> Option<&Value> {
        self.0.get(key)
    }

    /// A pair `[lo, hi]` with lo ≤ hi. JSON has no infinity: `null` (or the
    /// strings `"-inf"`, `"inf"`) stands for −∞ as `lo` and +∞ as `hi`.
    pub fn range_or(
        &self,
        env: &str,
        key: &str,
        default: (f64, f64),
    ) -> Result<(f64, f64), EnvError> {
        match self.0.get(key) {
            None => Ok(default),
            Some(v) => {
                let bad = || EnvError::BadKwarg {
                    env: env.into(),
                    key: key.into(),
                    message: format!("expected [low, high] with low <= high, got {v}"),
                };
                let arr = v.as_array().ok_or_else(bad)?;
                if arr.len() != 2 {
                    return Err(bad());
                }
                let num = |v: &Value, inf: f64| match v {
                    Value::Null => Some(inf),
                    Value::String(s) => match s.as_str() {
                        "inf" | "+inf" | "Infinity" => Some(f64::INFINITY),
                        "-inf" | "-Infinity" => Some(f64::NEG_INFINITY),
                        _ => None,
                    },
                    v => v.as_f64(),
                };
                let lo = num(&arr[0], f64::NEG_INFINITY).ok_or_else(bad)?;
                let hi = num(&arr[1], f64::INFINITY).ok_or_else(bad)?;
                if lo > hi || lo.is_nan() || hi.is_nan() {
                    return Err(bad());
                }
                Ok((lo, hi))
            }
        }
    }
}

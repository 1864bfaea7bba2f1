//! Serde for `f64` values that may be infinite or NaN (a fitness of `inf`,
//! σ that overflowed), for `#[serde(with = "...")]`.
//!
//! JSON has no such numbers: serde_json writes them as `null` and then
//! cannot read that back as an `f64`. Here a finite value is written as
//! serde's own `f64` is (the same bytes), a non-finite one as the string
//! `"inf"`, `"-inf"` or `"NaN"`; reading takes a number or one of those
//! strings (`"infinity"` and any case too, as `f64::from_str` does).
//!
//! The module itself is for `f64`, [`vec`] for `Vec<f64>`, [`option`] for
//! `Option<f64>` (`None` stays `null`).

use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize, Serializer};

/// An `f64` with this module's encoding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl Serialize for Num {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let x = self.0;
        if x.is_finite() {
            s.serialize_f64(x)
        } else if x.is_nan() {
            s.serialize_str("NaN")
        } else if x > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }
}

struct NumVisitor;

impl Visitor<'_> for NumVisitor {
    type Value = Num;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a number, or \"inf\", \"-inf\" or \"NaN\"")
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Num, E> {
        Ok(Num(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Num, E> {
        Ok(Num(v as f64))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Num, E> {
        Ok(Num(v as f64))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Num, E> {
        match v.parse::<f64>() {
            Ok(x) if !x.is_finite() => Ok(Num(x)),
            _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
        }
    }
}

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(NumVisitor)
    }
}

pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    Num(*x).serialize(s)
}

pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Num::deserialize(d).map(|n| n.0)
}

/// `Vec<f64>` whose entries may be non-finite.
pub mod vec {
    use super::Num;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|&x| Num(x)))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Vec::<Num>::deserialize(d).map(|v| v.into_iter().map(|n| n.0).collect())
    }
}

/// `Option<f64>` whose value may be non-finite (`None` is `null`).
pub mod option {
    use super::Num;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        v.map(Num).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        Option::<Num>::deserialize(d).map(|v| v.map(|n| n.0))
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct S {
        #[serde(with = "super")]
        x: f64,
        #[serde(with = "super::vec")]
        v: Vec<f64>,
        #[serde(with = "super::option", default)]
        o: Option<f64>,
    }

    #[derive(Serialize)]
    struct Plain {
        x: f64,
        v: Vec<f64>,
        o: Option<f64>,
    }

    #[test]
    fn finite_values_are_the_bytes_of_plain_f64() {
        let s = S {
            x: 0.1 + 0.2,
            v: vec![1e-300, -2.5, 3.0, 1.0 / 3.0],
            o: Some(-7e22),
        };
        let p = Plain {
            x: s.x,
            v: s.v.clone(),
            o: s.o,
        };
        let text = serde_json::to_string(&s).unwrap();
        assert_eq!(text, serde_json::to_string(&p).unwrap());
        assert_eq!(serde_json::from_str::<S>(&text).unwrap(), s);
    }

    #[test]
    fn non_finite_values_round_trip() {
        let s = S {
            x: f64::INFINITY,
            v: vec![f64::NEG_INFINITY, f64::NAN, 2.0],
            o: Some(f64::INFINITY),
        };
        let text = serde_json::to_string(&s).unwrap();
        assert_eq!(text, r#"{"x":"inf","v":["-inf","NaN",2.0],"o":"inf"}"#);
        let back: S = serde_json::from_str(&text).unwrap();
        assert_eq!(back.x, f64::INFINITY);
        assert_eq!(back.v[0], f64::NEG_INFINITY);
        assert!(back.v[1].is_nan() && back.v[2] == 2.0);
        assert_eq!(back.o, Some(f64::INFINITY));
        // Through a serde_json::Value as well (how states are nested).
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let again: S = serde_json::from_value(v).unwrap();
        assert_eq!(again.x, f64::INFINITY);
        let none: S = serde_json::from_str(r#"{"x":1,"v":[],"o":null}"#).unwrap();
        assert_eq!((none.x, none.o), (1.0, None));
    }

    #[test]
    fn other_strings_and_null_are_refused() {
        for bad in [r#""1.5""#, r#""fast""#, "null"] {
            let text = format!(r#"{{"x":{bad},"v":[]}}"#);
            let e = serde_json::from_str::<S>(&text).unwrap_err().to_string();
            assert!(e.contains("inf"), "{bad}: {e}");
        }
    }
}

//! Metric records: ordered key-value pairs with namespaced keys
//! (`charts/`, `losses/`, `es/`, `time/`), routed by observers to the
//! terminal, JSONL/CSV files and plots.

use serde::{Deserialize, Serialize};

/// One record of metrics, in insertion order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    pub entries: Vec<(String, f64)>,
}

impl Metrics {
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets `key` to `value`, replacing an earlier value of the same key.
    pub fn set(&mut self, key: impl Into<String>, value: f64) -> &mut Self {
        let key = key.into();
        if let Some(e) = self.entries.iter_mut().find(|(k, _)| *k == key) {
            e.1 = value;
        } else {
            self.entries.push((key, value));
        }
        self
    }

    pub fn get(&self, key: &str) -> Option<f64> {
        self.entries.iter().find(|(k, _)| k == key).map(|(_, v)| *v)
    }

    /// Appends every entry of `other` (replacing equal keys).
    pub fn extend(&mut self, other: &Metrics) {
        for (k, v) in &other.entries {
            self.set(k.clone(), *v);
        }
    }

    /// A JSON object with the keys in order; non-finite values become null.
    pub fn to_json(&self) -> serde_json::Value {
        let mut map = serde_json::Map::new();
        for (k, v) in &self.entries {
            let value = serde_json::Number::from_f64(*v)
                .map(serde_json::Value::Number)
                .unwrap_or(serde_json::Value::Null);
            map.insert(k.clone(), value);
        }
        serde_json::Value::Object(map)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_replaces_and_keeps_order() {
        let mut m = Metrics::new();
        m.set("a/x", 1.0).set("b/y", 2.0).set("a/x", 3.0);
        assert_eq!(m.entries, vec![("a/x".into(), 3.0), ("b/y".into(), 2.0)]);
        assert_eq!(m.to_json().to_string(), r#"{"a/x":3.0,"b/y":2.0}"#);
    }
}

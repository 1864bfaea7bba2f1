//! Python values to JSON and TOML (config dicts, keyword arguments), and
//! NumPy arrays to and from `f64` vectors.

use numpy::{PyArray1, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::errors::value_err;

/// A Python value as JSON (`what` names it in errors). Infinite floats become
/// the strings "inf" / "-inf" (what the environments' range arguments take).
pub fn to_json(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<serde_json::Value> {
    use serde_json::Value;
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Value::Bool(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::from(i));
        }
        return Ok(Value::from(obj.extract::<u64>().map_err(|_| {
            value_err(format!("{what}: integer {obj} does not fit 64 bits"))
        })?));
    }
    if obj.is_instance_of::<PyFloat>() {
        let x: f64 = obj.extract()?;
        return Ok(match serde_json::Number::from_f64(x) {
            Some(n) => Value::Number(n),
            None if x == f64::INFINITY => Value::String("inf".into()),
            None if x == f64::NEG_INFINITY => Value::String("-inf".into()),
            None => return Err(value_err(format!("{what} is NaN"))),
        });
    }
    if let Ok(s) = obj.downcast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_string()));
    }
    if let Ok(d) = obj.downcast::<PyDict>() {
        let mut map = serde_json::Map::new();
        for (k, v) in d.iter() {
            let key: String = k
                .extract()
                .map_err(|_| value_err(format!("{what}: key {k} is not a string")))?;
            let value = to_json(&v, &format!("{what}[{key:?}]"))?;
            map.insert(key, value);
        }
        return Ok(Value::Object(map));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (i, v) in obj.try_iter()?.enumerate() {
            out.push(to_json(&v?, &format!("{what}[{i}]"))?);
        }
        return Ok(Value::Array(out));
    }
    // NumPy scalars and arrays.
    if obj.hasattr("tolist")? {
        return to_json(&obj.call_method0("tolist")?, what);
    }
    Err(value_err(format!(
        "{what}: cannot use a {} here (expected bool, int, float, str, list or dict)",
        obj.get_type().name()?
    )))
}

/// A Python value as TOML (config dicts): like [`to_json`], but infinite
/// floats stay floats, and `None` is refused (TOML has no null).
pub fn to_toml(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<toml::Value> {
    use toml::Value;
    if obj.is_none() {
        return Err(value_err(format!(
            "{what} = None: TOML has no null; leave the key out to keep the preset's value"
        )));
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        return Ok(Value::Integer(obj.extract::<i64>().map_err(|_| {
            value_err(format!("{what}: integer {obj} does not fit 64 bits"))
        })?));
    }
    if obj.is_instance_of::<PyFloat>() {
        let x: f64 = obj.extract()?;
        if x.is_nan() {
            return Err(value_err(format!("{what} is NaN")));
        }
        return Ok(Value::Float(x));
    }
    if let Ok(s) = obj.downcast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_string()));
    }
    if let Ok(d) = obj.downcast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, v) in d.iter() {
            let key: String = k
                .extract()
                .map_err(|_| value_err(format!("{what}: key {k} is not a string")))?;
            let value = to_toml(&v, &join(what, &key))?;
            insert_dotted(&mut table, &key, value, what)?;
        }
        return Ok(Value::Table(table));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (i, v) in obj.try_iter()?.enumerate() {
            out.push(to_toml(&v?, &format!("{what}[{i}]"))?);
        }
        return Ok(Value::Array(out));
    }
    // NumPy scalars and arrays.
    if obj.hasattr("tolist")? {
        return to_toml(&obj.call_method0("tolist")?, what);
    }
    Err(value_err(format!(
        "{what}: cannot use a {} in a config (expected bool, int, float, str, list or dict)",
        obj.get_type().name()?
    )))
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// Inserts `value` at the dotted `key` ("sac.batch_size") of `table`,
/// merging with tables already there.
fn insert_dotted(
    table: &mut toml::Table,
    key: &str,
    value: toml::Value,
    what: &str,
) -> PyResult<()> {
    let mut parts = key.split('.').peekable();
    let mut t = table;
    while let Some(part) = parts.next() {
        if part.is_empty() {
            return Err(value_err(format!("{}: empty key part", join(what, key))));
        }
        if parts.peek().is_none() {
            match (t.get_mut(part), value) {
                (Some(toml::Value::Table(old)), toml::Value::Table(new)) => {
                    for (k, v) in new {
                        old.insert(k, v);
                    }
                }
                (_, value) => {
                    t.insert(part.to_string(), value);
                }
            }
            return Ok(());
        }
        let entry = t
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = match entry {
            toml::Value::Table(inner) => inner,
            _ => {
                return Err(value_err(format!(
                    "{}: {part} is not a table",
                    join(what, key)
                )));
            }
        };
    }
    Ok(())
}

/// A 1-D float64 vector from any array-like (NumPy array of any dtype, list,
/// tuple), flattened; `what` names it in errors.
pub fn to_vec(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, f64>>() {
        if let Ok(s) = a.as_slice() {
            return Ok(s.to_vec());
        }
        return Ok(a.as_array().iter().copied().collect());
    }
    let np = obj.py().import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj, np.getattr("float64")?))
        .map_err(|e| value_err(format!("{what}: not an array of numbers ({e})")))?;
    let flat = arr.call_method0("ravel")?;
    let a: PyReadonlyArray1<'_, f64> = flat.extract()?;
    Ok(a.as_array().iter().copied().collect())
}

/// A float64 NumPy vector holding `v`.
pub fn to_array<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// The shape of an array-like's NumPy view (`np.shape(obj)`).
pub fn shape_of(obj: &Bound<'_, PyAny>) -> PyResult<Vec<usize>> {
    if let Ok(a) = obj.downcast::<numpy::PyUntypedArray>() {
        return Ok(a.shape().to_vec());
    }
    let np = obj.py().import("numpy")?;
    np.call_method1("shape", (obj,))?.extract()
}

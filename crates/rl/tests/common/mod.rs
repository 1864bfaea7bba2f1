//! What the PyTorch reference tests share: the JSON a reference script
//! wrote, PyTorch's layouts turned into ours, and the tolerance check.

#![allow(dead_code)]

use rpsa_agents::Batch;
use serde_json::Value;

/// An f32 tolerance: `|x − ref| ≤ RTOL·|ref| + ATOL·scale`, `scale` the
/// largest magnitude of the compared vector (or 1 for a loss).
pub const RTOL: f64 = 1e-4;
pub const ATOL: f64 = 1e-5;

pub struct Reference {
    pub json: Value,
}

impl Reference {
    /// `tests/data/<file>`.
    pub fn load(file: &str) -> Self {
        let path = format!("{}/tests/data/{file}", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        Self {
            json: serde_json::from_str(&text).unwrap(),
        }
    }

    pub fn usize(&self, k: &str) -> usize {
        self.json[k].as_u64().unwrap_or_else(|| panic!("`{k}`")) as usize
    }

    pub fn f64(&self, k: &str) -> f64 {
        self.json[k].as_f64().unwrap_or_else(|| panic!("`{k}`"))
    }

    pub fn hidden(&self) -> Vec<usize> {
        self.json["hidden"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect()
    }
}

pub fn floats(v: &Value) -> Vec<f32> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

/// A PyTorch tensor `{shape, data}`.
pub fn tensor(t: &Value) -> (Vec<usize>, Vec<f32>) {
    let shape = t["shape"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    (shape, floats(&t["data"]))
}

/// `[out, in]` (PyTorch's Linear weight) to `[in, out]` (`y = x·W`).
pub fn transpose(w: &[f32], out: usize, inp: usize) -> Vec<f32> {
    assert_eq!(w.len(), out * inp);
    let mut t = vec![0.0; w.len()];
    for o in 0..out {
        for i in 0..inp {
            t[i * out + o] = w[o * inp + i];
        }
    }
    t
}

/// `src[name]`: a parameter `{shape, data}` (`param`) or a gradient array.
pub fn data(src: &Value, name: &str, param: bool) -> Vec<f32> {
    if param {
        tensor(&src[name]).1
    } else {
        floats(&src[name])
    }
}

/// `data` in our layout, given its PyTorch shape: Linear weights transposed.
pub fn ours(shape: &[usize], data: Vec<f32>) -> Vec<f32> {
    match shape {
        [out, inp] => transpose(&data, *out, *inp),
        _ => data,
    }
}

/// The twin critics' flat vector (`[2, in, out]` weights, `[2, 1, out]`
/// biases per layer) from SB3's `qf{k}.{2l}.weight|bias`.
pub fn critic_flat(r: &Reference, shapes: &str, src: &Value, param: bool) -> Vec<f32> {
    let mut flat = Vec::new();
    for l in 0..r.hidden().len() + 1 {
        for part in ["weight", "bias"] {
            for k in 0..2 {
                let name = format!("qf{k}.{}.{part}", 2 * l);
                let (shape, _) = tensor(&r.json[shapes][&name]);
                flat.extend(ours(&shape, data(src, &name, param)));
            }
        }
    }
    flat
}

/// Action bounds that are not `[-1, 1]`, so that the mapping of stored
/// (environment-scale) actions to the critics' `[-1, 1]` is in the check.
pub const LOW: [f64; 2] = [-2.0, -0.5];
pub const HIGH: [f64; 2] = [2.0, 1.5];

/// Failures of `got` against `want` (empty: all agree), and the largest
/// error relative to the tolerance.
pub fn compare(what: &str, got: &[f32], want: &[f32], out: &mut Vec<String>) -> f64 {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    let scale = want
        .iter()
        .fold(0.0f64, |m, &x| m.max(x.abs() as f64))
        .max(1e-3);
    let mut worst = 0.0f64;
    for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
        let tol = RTOL * (w as f64).abs() + ATOL * scale;
        let err = (g as f64 - w as f64).abs();
        worst = worst.max(err / tol);
        if err.is_nan() || err > tol {
            out.push(format!(
                "{what}[{i}]: engine {g}, PyTorch {w} (tolerance {tol:.2e})"
            ));
        }
    }
    worst
}

/// The reference's batch (`obs`, `actions`, `rewards`, `next_obs`, `dones`),
/// its actions (in `[-1, 1]` there) mapped to the environment scale of
/// `LOW`..`HIGH`, as a replay buffer stores them.
pub fn batch(r: &Reference) -> Batch {
    let j = &r.json;
    let a = r.usize("act_dim");
    let actions = floats(&j["actions"])
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let (lo, hi) = (LOW[i % a], HIGH[i % a]);
            (lo + 0.5 * (x as f64 + 1.0) * (hi - lo)) as f32
        })
        .collect();
    Batch {
        size: r.usize("batch"),
        obs: floats(&j["obs"]),
        actions,
        rewards: floats(&j["rewards"]),
        next_obs: floats(&j["next_obs"]),
        terminated: floats(&j["dones"]),
    }
}

/// [`compare`] of each scalar `(what, got, key)` against `src[key]`; the
/// largest error relative to the tolerance.
pub fn compare_scalars(src: &Value, scalars: &[(&str, f32, &str)], out: &mut Vec<String>) -> f64 {
    let mut worst = 0.0f64;
    for &(what, got, key) in scalars {
        let want = src[key].as_f64().unwrap_or_else(|| panic!("`{key}`")) as f32;
        worst = worst.max(compare(what, &[got], &[want], out));
    }
    worst
}

/// Fails listing the disagreements of `what` when there are any; otherwise
/// prints the largest error relative to the tolerance.
pub fn assert_agrees(what: &str, bad: &[String], worst: f64) {
    assert!(
        bad.is_empty(),
        "{what}: {} disagreements:\n{}",
        bad.len(),
        bad.join("\n")
    );
    eprintln!("{what}: largest error {worst:.3} of the tolerance");
}

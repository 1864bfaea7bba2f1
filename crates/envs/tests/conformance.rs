//! Conformance with Gymnasium 1.4.0 + mujoco 3.17.0 (+ numpy 2.4.6).
//!
//! Replays every reference trajectory in `tests/data/` (written by
//! `scripts/reference/gymnasium/gen_reference.py`) through `make` +
//! `reset_to_state` and compares step by step:
//! - MuJoCo tasks: obs, reward and every info entry within 1e-9 relative or
//!   1e-12 absolute (|ours − theirs| ≤ 1e-12 + 1e-9·|theirs|);
//! - classic control: obs (float32 in Gymnasium) to float32 precision, reward
//!   and info to 1e-12;
//! - terminated and truncated identical, the same number of steps, and the
//!   same info keys in Gymnasium's order.
//!
//! `cargo test -p rpsa-envs --test conformance -- --nocapture` prints the
//! largest errors per environment.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rpsa_envs::{InfoValue, ReplayInput, ReplayOptions, replay};
use serde_json::Value;

#[derive(Default, Clone, Copy)]
struct Err {
    max_abs: f64,
    max_rel: f64,
    steps: usize,
    files: usize,
}

struct Tol {
    abs: f64,
    rel: f64,
}

const MUJOCO_TOL: Tol = Tol {
    abs: 1e-12,
    rel: 1e-9,
};
const F32_TOL: Tol = Tol {
    abs: 1e-12,
    rel: 1.2e-7,
};
const CLASSIC_TOL: Tol = Tol {
    abs: 1e-12,
    rel: 1e-12,
};

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

fn floats(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().map(|x| x.as_f64().expect("number")).collect(),
        x => vec![x.as_f64().expect("number")],
    }
}

fn compare(
    what: &str,
    ours: &[f64],
    theirs: &[f64],
    tol: &Tol,
    err: &mut Err,
) -> Result<(), String> {
    if ours.len() != theirs.len() {
        return Err(format!(
            "{what}: length {} != Gymnasium's {}",
            ours.len(),
            theirs.len()
        ));
    }
    for (i, (a, b)) in ours.iter().zip(theirs).enumerate() {
        let d = (a - b).abs();
        if d.is_nan() || d > tol.abs + tol.rel * b.abs() {
            return Err(format!(
                "{what}[{i}]: ours {a:e} vs Gymnasium {b:e} (diff {d:e})"
            ));
        }
        err.max_abs = err.max_abs.max(d);
        if b.abs() > 1e-12 {
            err.max_rel = err.max_rel.max(d / b.abs());
        }
    }
    Ok(())
}

fn check_file(path: &Path, err: &mut Err) -> Result<String, String> {
    let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
    let input = ReplayInput::from_json(&text).map_err(|e| e.to_string())?;
    let full: Value = serde_json::from_str(&text).map_err(|e| e.to_string())?;
    let expected = &full["expected"];
    let classic = input.state.is_some();
    let (obs_tol, val_tol) = if classic {
        (&F32_TOL, &CLASSIC_TOL)
    } else {
        (&MUJOCO_TOL, &MUJOCO_TOL)
    };

    let got = replay(&input, &ReplayOptions::default()).map_err(|e| e.to_string())?;
    compare(
        "reset obs",
        &got.reset_obs,
        &floats(&expected["reset_obs"]),
        obs_tol,
        err,
    )?;
    let reset_info = expected["reset_info"].as_object().ok_or("reset_info")?;
    let keys: Vec<&str> = got.reset_info.items.iter().map(|(k, _)| *k).collect();
    let want: Vec<&str> = reset_info.keys().map(String::as_str).collect();
    if keys != want {
        return Err(format!("reset info keys {keys:?} != Gymnasium's {want:?}"));
    }
    for (k, v) in reset_info {
        let ours = match got.reset_info.get_value(k) {
            Some(InfoValue::Scalar(x)) => vec![*x],
            Some(InfoValue::Vector(x)) => x.clone(),
            None => unreachable!(),
        };
        compare(&format!("reset info {k}"), &ours, &floats(v), val_tol, err)?;
    }

    let steps = expected["steps"].as_array().ok_or("steps")?;
    if got.steps.len() != steps.len() {
        return Err(format!(
            "{} steps replayed, Gymnasium took {}",
            got.steps.len(),
            steps.len()
        ));
    }
    for (ours, theirs) in got.steps.iter().zip(steps) {
        let t = ours.t;
        compare(
            &format!("t={t} obs"),
            &ours.obs,
            &floats(&theirs["obs"]),
            obs_tol,
            err,
        )?;
        compare(
            &format!("t={t} reward"),
            &[ours.reward],
            &[theirs["reward"].as_f64().unwrap()],
            val_tol,
            err,
        )?;
        let (term, trunc) = (
            theirs["terminated"].as_bool().unwrap(),
            theirs["truncated"].as_bool().unwrap(),
        );
        if ours.terminated != term || ours.truncated != trunc {
            return Err(format!(
                "t={t}: (terminated, truncated) = ({}, {}), Gymnasium ({term}, {trunc})",
                ours.terminated, ours.truncated
            ));
        }
        let info = theirs["info"].as_object().ok_or("info")?;
        let keys: Vec<&str> = ours.info.items.iter().map(|(k, _)| *k).collect();
        let want: Vec<&str> = info.keys().map(String::as_str).collect();
        if keys != want {
            return Err(format!("t={t}: info keys {keys:?} != Gymnasium's {want:?}"));
        }
        for (k, v) in info {
            let o = match ours.info.get_value(k) {
                Some(InfoValue::Scalar(x)) => vec![*x],
                Some(InfoValue::Vector(x)) => x.clone(),
                None => unreachable!(),
            };
            compare(&format!("t={t} info {k}"), &o, &floats(v), val_tol, err)?;
        }
    }
    err.steps += steps.len();
    err.files += 1;
    let last = got.steps.last();
    Ok(format!(
        "{} steps, ends terminated={} truncated={}",
        steps.len(),
        last.is_some_and(|s| s.terminated),
        last.is_some_and(|s| s.truncated)
    ))
}

#[test]
fn replays_match_gymnasium() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(data_dir())
        .expect("tests/data")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    assert!(
        !files.is_empty(),
        "no reference data in {}",
        data_dir().display()
    );
    let mut per_env: BTreeMap<String, Err> = BTreeMap::new();
    let mut failures = Vec::new();
    for path in &files {
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        let env = name.split('_').next().unwrap().to_string();
        if cfg!(not(feature = "mujoco")) && env.ends_with("-v5") {
            continue;
        }
        let e = per_env.entry(env).or_default();
        match check_file(path, e) {
            Ok(summary) => eprintln!("ok   {name}: {summary}"),
            Err(msg) => {
                eprintln!("FAIL {name}: {msg}");
                failures.push(format!("{name}: {msg}"));
            }
        }
    }
    eprintln!(
        "\n{:<28} {:>5} {:>6} {:>10} {:>10}",
        "env", "files", "steps", "max abs", "max rel"
    );
    for (env, e) in &per_env {
        eprintln!(
            "{env:<28} {:>5} {:>6} {:>10.2e} {:>10.2e}",
            e.files, e.steps, e.max_abs, e.max_rel
        );
    }
    assert!(
        failures.is_empty(),
        "{} of {} replays differ from Gymnasium:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}

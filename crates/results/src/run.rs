//! Reading the run directories that `rpsa train` writes.
//!
//! Only the files' formats are relied on: `config.toml` (the resolved
//! TrainConfig: `algo`, `env`, `seed`, `steps`), `eval.jsonl` (one object per
//! evaluation: `step`, `grid_step`, `eval/return`, `eval/return_std`, ...),
//! `metrics.jsonl` (one object per generation, with `step`) and
//! `timing.jsonl` (`step`, `time/wall_s`). A last line without its newline is
//! a line being written by a live run (or one a killed run or a full disk
//! cut) and is skipped, [`cut_last_line`] telling which, for the warning of
//! `rpsa report` and `rpsa plot`; any other bad line is an error that names
//! the file and the line.

use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use crate::error::{Result, ResultsError};

use rpsa_core::{Algo, RunDir};

// The run directory's file names, from the one place that defines them.
pub const CONFIG_FILE: &str = RunDir::CONFIG;
pub const EVAL_FILE: &str = RunDir::EVAL;
pub const METRICS_FILE: &str = RunDir::METRICS;
pub const TIMING_FILE: &str = RunDir::TIMING;
pub const CHECKPOINT_FILE: &str = RunDir::CHECKPOINT;

/// Which policy's evaluations a figure or table shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Policy {
    /// `eval/return`: the policy the algorithm reports (for a hybrid, the
    /// one chosen on its held-out selection episodes).
    #[default]
    Reported,
    /// `eval/es_mean`: the ES mean (runs without one are left out).
    EsMean,
    /// `eval/sac`: the SAC actor (runs without one are left out).
    Sac,
    /// `eval/td3`: the TD3 actor (runs without one are left out).
    Td3,
}

impl Policy {
    pub const NAMES: [&'static str; 4] = ["reported", "es_mean", "sac", "td3"];

    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "reported" | "return" => Ok(Self::Reported),
            "es_mean" => Ok(Self::EsMean),
            "sac" => Ok(Self::Sac),
            "td3" => Ok(Self::Td3),
            _ => Err(ResultsError::Empty(format!(
                "--policy {s:?}: allowed: {}",
                Self::NAMES.join(", ")
            ))),
        }
    }

    /// The `eval.jsonl` keys of the mean and the standard deviation.
    pub fn keys(self) -> (&'static str, &'static str) {
        match self {
            Self::Reported => ("eval/return", "eval/return_std"),
            Self::EsMean => ("eval/es_mean", "eval/es_mean_std"),
            Self::Sac => ("eval/sac", "eval/sac_std"),
            Self::Td3 => ("eval/td3", "eval/td3_std"),
        }
    }

    /// What a figure or table says it shows.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Reported => {
                "the reported policy (hybrids: chosen on held-out selection episodes)"
            }
            Self::EsMean => "the ES mean",
            Self::Sac => "the SAC actor",
            Self::Td3 => "the TD3 actor",
        }
    }
}

/// One evaluation of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalPoint {
    /// Environment steps when the evaluation ran.
    pub step: u64,
    /// The point of the evaluation grid it stands for (a multiple of
    /// `eval.every_steps`, or the final step count).
    pub grid_step: u64,
    /// Mean return of the deterministic evaluation episodes.
    pub ret: f64,
    /// Their standard deviation.
    pub ret_std: f64,
}

/// What `plot` and `report` need of one run directory.
#[derive(Debug, Clone, PartialEq)]
pub struct RunData {
    pub dir: PathBuf,
    pub algo: String,
    pub env: String,
    pub seed: u64,
    /// The run's step budget (`steps` of its config).
    pub steps: u64,
    /// Evaluations in file order (increasing steps).
    pub evals: Vec<EvalPoint>,
}

impl RunData {
    /// Loads `dir/config.toml` and `dir/eval.jsonl` (the reported policy).
    pub fn load(dir: &Path) -> Result<Self> {
        Self::load_policy(dir, Policy::Reported)
            .map(|r| r.expect("every record has eval/return or is an error"))
    }

    /// Loads the per-generation values of `key` from `metrics.jsonl` (e.g.
    /// `es/lambda`, `es/sigma`) as the points of a curve over steps; `None`
    /// if no record has the key (λ of SAC alone).
    pub fn load_metric(dir: &Path, key: &str) -> Result<Option<Self>> {
        let cfg = RunConfig::load(dir)?;
        let path = dir.join(METRICS_FILE);
        let mut evals: Vec<EvalPoint> = Vec::new();
        for (line, obj) in read_jsonl(&path)? {
            let (Some(step), Some(v)) = (
                obj.get("step").and_then(Value::as_f64),
                obj.get(key).and_then(Value::as_f64),
            ) else {
                continue;
            };
            if step < 0.0 {
                return Err(ResultsError::data(
                    &path,
                    format!("line {line}: negative step"),
                ));
            }
            let step = step as u64;
            if evals.last().is_some_and(|e| e.grid_step >= step) {
                return Err(ResultsError::data(
                    &path,
                    format!("line {line}: step {step} does not increase"),
                ));
            }
            evals.push(EvalPoint {
                step,
                grid_step: step,
                ret: v,
                ret_std: 0.0,
            });
        }
        if evals.is_empty() {
            return Ok(None);
        }
        Ok(Some(Self {
            dir: dir.to_path_buf(),
            algo: cfg.algo,
            env: cfg.env,
            seed: cfg.seed,
            steps: cfg.steps,
            evals,
        }))
    }

    /// Loads the evaluations of `policy`; `None` if the run has none of it
    /// (an ES mean in a SAC-alone run).
    pub fn load_policy(dir: &Path, policy: Policy) -> Result<Option<Self>> {
        let (mean_key, std_key) = policy.keys();
        let cfg = RunConfig::load(dir)?;
        let path = dir.join(EVAL_FILE);
        let mut evals = Vec::new();
        for (line, obj) in read_jsonl(&path)? {
            let num = |key: &str| -> Result<f64> {
                obj.get(key).and_then(Value::as_f64).ok_or_else(|| {
                    ResultsError::data(
                        &path,
                        format!("line {line}: missing or non-numeric {key:?}"),
                    )
                })
            };
            let step = num("step")?;
            // `grid_step` is absent from hand-written or older files: fall back to `step`.
            let grid_step = obj.get("grid_step").and_then(Value::as_f64).unwrap_or(step);
            if policy != Policy::Reported && !obj.contains_key(mean_key) {
                return Ok(None);
            }
            let ret = num(mean_key)?;
            let ret_std = obj.get(std_key).and_then(Value::as_f64).unwrap_or(0.0);
            if step < 0.0 || grid_step < 0.0 {
                return Err(ResultsError::data(
                    &path,
                    format!("line {line}: negative step"),
                ));
            }
            evals.push(EvalPoint {
                step: step as u64,
                grid_step: grid_step as u64,
                ret,
                ret_std,
            });
        }
        if let Some(w) = evals.windows(2).find(|w| w[1].grid_step <= w[0].grid_step) {
            return Err(ResultsError::data(
                &path,
                format!(
                    "grid_step does not increase ({} then {})",
                    w[0].grid_step, w[1].grid_step
                ),
            ));
        }
        Ok(Some(Self {
            dir: dir.to_path_buf(),
            algo: cfg.algo,
            env: cfg.env,
            seed: cfg.seed,
            steps: cfg.steps,
            evals,
        }))
    }

    /// The run as if its budget were `steps` (at or below its own):
    /// the evaluations of grid points up to `steps`, then the one made in the
    /// generation that crossed `steps`, standing for grid point `steps`. At
    /// its own budget this drops what the last generation evaluated past it
    /// (a hybrid's generation of λ episodes can run 15,000 steps beyond), so
    /// that every run of a report ends at the same grid point. (A
    /// generation of an ES run can cross several grid points; the trainer
    /// evaluates once and labels it with the last one, e.g. 35000 for a
    /// generation from 29000 to 36000.) A cut run counts as finished once it
    /// has that evaluation. Nothing in training depends on the budget, so
    /// this is what a run with a budget of `steps` would have logged up to
    /// grid point `steps`.
    pub fn cut_at(&mut self, steps: u64) {
        if steps > self.steps {
            return;
        }
        let keep = self
            .evals
            .iter()
            .take_while(|e| e.grid_step <= steps)
            .count();
        let crossed = keep == 0 || self.evals[keep - 1].step < steps;
        let mut evals: Vec<EvalPoint> = self.evals[..keep].to_vec();
        if crossed && let Some(e) = self.evals.get(keep) {
            evals.push(EvalPoint {
                grid_step: steps,
                ..e.clone()
            });
        }
        self.evals = evals;
        self.steps = steps;
    }

    /// Has the run reached its budget (a final evaluation at `step >= steps`)?
    pub fn finished(&self) -> bool {
        self.evals.last().is_some_and(|e| e.step >= self.steps)
    }
}

/// The keys of a run's `config.toml` that identify it.
#[derive(Debug, Clone, PartialEq)]
pub struct RunConfig {
    pub algo: String,
    pub env: String,
    pub seed: u64,
    pub steps: u64,
}

impl RunConfig {
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(CONFIG_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| ResultsError::io(&path, e))?;
        let table: toml::Table =
            toml::from_str(&text).map_err(|e| ResultsError::data(&path, e.to_string()))?;
        let s = |key: &str| -> Result<String> {
            table
                .get(key)
                .and_then(|v| v.as_str())
                .map(str::to_string)
                .ok_or_else(|| ResultsError::data(&path, format!("missing string key {key:?}")))
        };
        let u = |key: &str| -> Result<u64> {
            table
                .get(key)
                .and_then(|v| v.as_integer())
                .and_then(|i| u64::try_from(i).ok())
                .ok_or_else(|| {
                    ResultsError::data(&path, format!("missing or negative integer key {key:?}"))
                })
        };
        // A learner other than its preset's (`[learner] kind`, absent from
        // configs that predate it) is part of the run's name.
        let mut algo = s("algo")?;
        let kind = table
            .get("learner")
            .and_then(|l| l.get("kind"))
            .and_then(|k| k.as_str());
        if let (Ok(a), Some(kind)) = (Algo::parse(&algo), kind) {
            algo = a.label(kind);
        }
        Ok(Self {
            algo,
            env: s("env")?,
            seed: u("seed")?,
            steps: u("steps")?,
        })
    }
}

/// Parses a JSONL file into (1-based line number, object) pairs. A final line
/// without its newline (being written) is skipped.
pub fn read_jsonl(path: &Path) -> Result<Vec<(usize, Map<String, Value>)>> {
    let text = std::fs::read_to_string(path).map_err(|e| ResultsError::io(path, e))?;
    parse_jsonl(path, &text)
}

fn parse_jsonl(path: &Path, text: &str) -> Result<Vec<(usize, Map<String, Value>)>> {
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    let mut out = Vec::new();
    for (i, line) in complete.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<Value>(line) {
            Ok(Value::Object(m)) => out.push((i + 1, m)),
            Ok(_) => {
                return Err(ResultsError::data(
                    path,
                    format!("line {}: not a JSON object", i + 1),
                ));
            }
            Err(e) => return Err(ResultsError::data(path, format!("line {}: {e}", i + 1))),
        }
    }
    Ok(out)
}

/// The number of a JSONL file's last line when it is cut (text after the
/// last newline: a line a live run is writing, or one a full disk or a
/// killed process left); `None` when the file ends in a newline or is
/// missing. Readers skip that line ([`read_jsonl`]).
pub fn cut_last_line(path: &Path) -> Result<Option<usize>> {
    if !path.exists() {
        return Ok(None);
    }
    let bytes = std::fs::read(path).map_err(|e| ResultsError::io(path, e))?;
    Ok(cut_line_of(&bytes))
}

fn cut_line_of(bytes: &[u8]) -> Option<usize> {
    let start = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let tail = &bytes[start..];
    if tail.iter().all(u8::is_ascii_whitespace) {
        return None;
    }
    Some(bytes[..start].iter().filter(|&&b| b == b'\n').count() + 1)
}

/// The `key` of the last complete line of a JSONL file; `None` if the file is
/// missing or has no complete line.
pub fn last_value(path: &Path, key: &str) -> Result<Option<f64>> {
    if !path.exists() {
        return Ok(None);
    }
    let rows = read_jsonl(path)?;
    Ok(rows
        .last()
        .and_then(|(_, m)| m.get(key))
        .and_then(Value::as_f64))
}

/// Every run directory (one holding `config.toml` and `eval.jsonl`) at or
/// below each root, sorted by path. A root that does not exist is an error.
pub fn discover_runs(roots: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut found = Vec::new();
    for root in roots {
        if !root.exists() {
            return Err(ResultsError::io(
                root,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such directory"),
            ));
        }
        walk(root, &mut found, 0)?;
    }
    found.sort();
    found.dedup();
    Ok(found)
}

fn walk(dir: &Path, found: &mut Vec<PathBuf>, depth: usize) -> Result<()> {
    if depth > 12 || !dir.is_dir() {
        return Ok(());
    }
    if dir.join(CONFIG_FILE).is_file() && dir.join(EVAL_FILE).is_file() {
        found.push(dir.to_path_buf());
        return Ok(());
    }
    let entries = std::fs::read_dir(dir).map_err(|e| ResultsError::io(dir, e))?;
    let mut subdirs: Vec<PathBuf> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    subdirs.sort();
    for sub in subdirs {
        walk(&sub, found, depth + 1)?;
    }
    Ok(())
}

/// Loads every run below `roots`. Unfinished runs are dropped (and listed in
/// the second return value) unless `include_partial`.
pub fn load_runs(roots: &[PathBuf], include_partial: bool) -> Result<(Vec<RunData>, Vec<RunData>)> {
    load_runs_at(roots, include_partial, None)
}

/// [`load_runs`], every run first cut at `at` steps ([`RunData::cut_at`]).
pub fn load_runs_at(
    roots: &[PathBuf],
    include_partial: bool,
    at: Option<u64>,
) -> Result<(Vec<RunData>, Vec<RunData>)> {
    load_runs_of(roots, include_partial, at, Policy::Reported)
}

/// [`load_runs_at`] for the per-generation values of a `metrics.jsonl` key
/// ([`RunData::load_metric`]); runs without it are left out.
pub fn load_runs_metric(
    roots: &[PathBuf],
    include_partial: bool,
    at: Option<u64>,
    key: &str,
) -> Result<(Vec<RunData>, Vec<RunData>)> {
    let (kept, dropped) = load_each(discover_runs(roots)?, include_partial, at, |d| {
        RunData::load_metric(d, key)
    })?;
    if kept.is_empty() && dropped.is_empty() {
        return Err(ResultsError::Empty(format!(
            "no run logs {key:?} in metrics.jsonl"
        )));
    }
    Ok((kept, dropped))
}

/// [`load_runs_at`] for the evaluations of `policy`; runs without that
/// policy (an ES mean in SAC alone, a SAC actor in R1-ES alone) are left out.
pub fn load_runs_of(
    roots: &[PathBuf],
    include_partial: bool,
    at: Option<u64>,
    policy: Policy,
) -> Result<(Vec<RunData>, Vec<RunData>)> {
    let dirs = discover_runs(roots)?;
    if dirs.is_empty() {
        let list: Vec<String> = roots.iter().map(|r| r.display().to_string()).collect();
        return Err(ResultsError::Empty(format!(
            "no run directories (with {CONFIG_FILE} and {EVAL_FILE}) under {}",
            list.join(", ")
        )));
    }
    load_each(dirs, include_partial, at, |d| {
        RunData::load_policy(d, policy)
    })
}

/// Parses a reference row, `LABEL=DIR`: the runs under DIR are shown and
/// tested as the algorithm LABEL (e.g. `sac-sb3=results/paper_grid/sac_sb3_runs`,
/// SAC with another preset beside the grid's own SAC). A label must be
/// letters, digits, `-`, `_` or `.`, and not one of the algorithms' names
/// (its runs would merge with the grid's).
pub fn parse_reference(s: &str) -> Result<(String, PathBuf)> {
    let bad = |why: &str| {
        ResultsError::Config(format!(
            "--reference {s:?}: {why} (expected LABEL=DIR, e.g. sac-sb3=results/paper_grid/sac_sb3_runs)"
        ))
    };
    let (label, dir) = s.split_once('=').ok_or_else(|| bad("no '='"))?;
    if label.is_empty() || dir.is_empty() {
        return Err(bad("empty label or directory"));
    }
    if !label
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
    {
        return Err(bad(
            "the label may hold only letters, digits, '-', '_' and '.'",
        ));
    }
    if rpsa_core::Algo::NAMES.contains(&label) {
        return Err(bad(
            "the label is an algorithm's name; its runs would merge with the grid's",
        ));
    }
    Ok((label.to_string(), PathBuf::from(dir)))
}

/// [`load_runs_of`] for the grid's `roots` and for each reference row
/// (`(label, root)`, see [`parse_reference`]), whose runs take the label as
/// their algorithm. Returns (kept, dropped), both relabelled.
pub fn load_runs_with_references(
    roots: &[PathBuf],
    references: &[(String, PathBuf)],
    include_partial: bool,
    at: Option<u64>,
    policy: Policy,
) -> Result<(Vec<RunData>, Vec<RunData>)> {
    let (mut kept, mut dropped) = load_runs_of(roots, include_partial, at, policy)?;
    for (label, root) in references {
        let (k, d) = load_runs_of(std::slice::from_ref(root), include_partial, at, policy)?;
        let relabel = |mut r: RunData| {
            r.algo = label.clone();
            r
        };
        kept.extend(k.into_iter().map(relabel));
        dropped.extend(d.into_iter().map(relabel));
    }
    Ok((kept, dropped))
}

/// Keeps the runs of the algorithms in `algos` (all when it is empty). A name
/// without any run is an error that lists the algorithms there are.
pub fn keep_algos(runs: &mut Vec<RunData>, algos: &[String]) -> Result<()> {
    keep_by(runs, algos, "--algos", |r| &r.algo)
}

/// Keeps the runs of the tasks in `envs` (all when it is empty). A name
/// without any run is an error that lists the tasks there are.
pub fn keep_envs(runs: &mut Vec<RunData>, envs: &[String]) -> Result<()> {
    keep_by(runs, envs, "--envs", |r| &r.env)
}

fn keep_by(
    runs: &mut Vec<RunData>,
    names: &[String],
    flag: &str,
    key: fn(&RunData) -> &String,
) -> Result<()> {
    if names.is_empty() {
        return Ok(());
    }
    let mut present: Vec<&str> = runs.iter().map(|r| key(r).as_str()).collect();
    present.sort_unstable();
    present.dedup();
    if let Some(a) = names.iter().find(|a| !present.contains(&a.as_str())) {
        return Err(ResultsError::Config(format!(
            "{flag}: no run of {a:?}; the runs have: {}",
            present.join(", ")
        )));
    }
    runs.retain(|r| names.contains(key(r)));
    Ok(())
}

/// Loads each of `dirs` with `load` (a run it gives `None` for is left out),
/// cuts it at `at`, and splits kept from dropped (no points, or unfinished
/// unless `include_partial`).
fn load_each(
    dirs: Vec<PathBuf>,
    include_partial: bool,
    at: Option<u64>,
    load: impl Fn(&Path) -> Result<Option<RunData>>,
) -> Result<(Vec<RunData>, Vec<RunData>)> {
    let (mut kept, mut dropped) = (Vec::new(), Vec::new());
    for d in dirs {
        let Some(mut run) = load(&d)? else {
            continue;
        };
        if let Some(a) = at {
            run.cut_at(a);
        }
        if run.evals.is_empty() || (!include_partial && !run.finished()) {
            dropped.push(run);
        } else {
            kept.push(run);
        }
    }
    Ok((kept, dropped))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_last_line_is_skipped_but_bad_lines_are_errors() {
        let p = Path::new("x.jsonl");
        let rows = parse_jsonl(p, "{\"step\": 1}\n{\"step\": 2}\n{\"ste").unwrap();
        assert_eq!(rows.len(), 2);
        let e = parse_jsonl(p, "{\"step\": 1}\nnot json\n{}\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.jsonl") && e.contains("line 2"), "{e}");
        assert!(parse_jsonl(p, "[1]\n").is_err());
    }

    #[test]
    fn a_cut_last_line_is_found_by_its_number() {
        assert_eq!(cut_line_of(b"{}\n{}\n{\"st"), Some(3));
        assert_eq!(cut_line_of(b"{\"st"), Some(1));
        assert_eq!(cut_line_of(b"{}\n{}\n"), None);
        assert_eq!(cut_line_of(b"{}\n  "), None);
        assert_eq!(cut_line_of(b""), None);
    }

    #[test]
    fn a_learner_other_than_the_presets_is_part_of_the_name() {
        let dir = tempfile::tempdir().unwrap();
        let head = "env = \"Pendulum-v1\"\nseed = 1\nsteps = 10\n";
        for (text, want) in [
            (
                "algo = \"cem-rl\"\n[learner]\nkind = \"sac\"\n",
                "cem-rl+sac",
            ),
            ("algo = \"cem-rl\"\n[learner]\nkind = \"td3\"\n", "cem-rl"),
            ("algo = \"rpsa-rl\"\n", "rpsa-rl"),
            ("algo = \"r1es\"\n[learner]\nkind = \"none\"\n", "r1es"),
        ] {
            std::fs::write(dir.path().join(CONFIG_FILE), format!("{head}{text}")).unwrap();
            assert_eq!(RunConfig::load(dir.path()).unwrap().algo, want, "{text}");
        }
    }

    #[test]
    fn keep_algos_filters_and_names_a_missing_one() {
        let run = |algo: &str| RunData {
            dir: PathBuf::from(algo),
            algo: algo.into(),
            env: "Hopper-v5".into(),
            seed: 0,
            steps: 1,
            evals: vec![],
        };
        let all = vec![run("sac"), run("rpsa-rl"), run("r1es-rl")];
        let mut r = all.clone();
        keep_algos(&mut r, &[]).unwrap();
        assert_eq!(r, all);
        keep_algos(&mut r, &["rpsa-rl".into(), "r1es-rl".into()]).unwrap();
        let kept: Vec<&str> = r.iter().map(|x| x.algo.as_str()).collect();
        assert_eq!(kept, ["rpsa-rl", "r1es-rl"]);
        let mut r = all.clone();
        let e = keep_algos(&mut r, &["r1es".into()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("\"r1es\"") && e.contains("r1es-rl, rpsa-rl, sac"),
            "{e}"
        );
        assert_eq!(r, all);
        let mut r = all.clone();
        r[0].env = "Walker2d-v5".into();
        keep_envs(&mut r, &["Walker2d-v5".into()]).unwrap();
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].algo, "sac");
        let e = keep_envs(&mut r, &["Ant-v5".into()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--envs") && e.contains("\"Ant-v5\"") && e.contains("Walker2d-v5"),
            "{e}"
        );
    }

    #[test]
    fn cut_keeps_the_grid_points_up_to_the_new_budget() {
        let pt = |step, grid_step| EvalPoint {
            step,
            grid_step,
            ret: step as f64,
            ret_std: 0.0,
        };
        let full = RunData {
            dir: PathBuf::from("r"),
            algo: "sac".into(),
            env: "Hopper-v5".into(),
            seed: 0,
            steps: 300,
            evals: vec![pt(0, 0), pt(104, 100), pt(201, 200), pt(303, 303)],
        };
        let mut r = full.clone();
        r.cut_at(200);
        assert_eq!((r.steps, r.evals.len()), (200, 3));
        assert!(r.finished());
        // A generation that crossed 250 was evaluated at 303 as grid point
        // 300: that evaluation stands for 250.
        let mut r = full.clone();
        r.cut_at(250);
        assert_eq!(r.evals.len(), 4);
        assert_eq!((r.evals[3].step, r.evals[3].grid_step), (303, 250));
        assert!(r.finished());
        // A run paused at 201 has not reached a cut at 250.
        let mut r = full.clone();
        r.evals.truncate(3);
        r.cut_at(250);
        assert_eq!(r.evals.len(), 3);
        assert!(!r.finished());
        // A cut past the budget changes nothing.
        let mut r = full.clone();
        r.cut_at(400);
        assert_eq!(r, full);
        // A cut at the budget keeps the runs' common last grid point: a
        // last generation that evaluated at 300, 400 and 500 ends at 300.
        let mut over = full.clone();
        over.evals = vec![
            pt(0, 0),
            pt(150, 100),
            pt(300, 300),
            pt(400, 400),
            pt(500, 500),
        ];
        over.cut_at(300);
        assert_eq!(
            over.evals.last().map(|e| (e.step, e.grid_step)),
            Some((300, 300))
        );
        assert_eq!(over.evals.len(), 3);
        assert!(over.finished());
        // The generation that crossed the budget evaluated once, at 303: it
        // stands for 300.
        let mut r = full.clone();
        r.cut_at(300);
        assert_eq!(r.evals.len(), 4);
        assert_eq!((r.evals[3].step, r.evals[3].grid_step), (303, 300));
    }
}

//! The experiment file and the plan of its runs (see the crate docs).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rpsa_core::Algo;
use serde::Deserialize;

use crate::error::{GridError, Result};

/// An experiment file (see the crate docs).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentSpec {
    /// Name of the experiment (for messages).
    pub name: String,
    /// Root of the run directories (relative paths: to the current directory).
    pub out: PathBuf,
    /// Algorithms (by [`Algo::name`]).
    pub algos: Vec<Algo>,
    /// Gymnasium IDs.
    pub envs: Vec<String>,
    pub seeds: Vec<u64>,
    /// Environment steps of every run.
    pub steps: u64,
    /// Runs at once (default: available cores).
    #[serde(default)]
    pub parallel: Option<usize>,
    /// Train every run only to its first checkpoint at or after this many
    /// steps in this sitting (breadth-first grids; see the crate docs).
    #[serde(default)]
    pub until: Option<u64>,
    /// `--set key=value` of every run.
    #[serde(default)]
    pub overrides: toml::Table,
    /// Extra overrides per environment ID.
    #[serde(default)]
    pub env_overrides: BTreeMap<String, toml::Table>,
    /// Extra overrides per algorithm.
    #[serde(default)]
    pub algo_overrides: BTreeMap<String, toml::Table>,
}

/// One run of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct RunPlan {
    pub env: String,
    pub algo: Algo,
    pub seed: u64,
    pub steps: u64,
    /// Pause at the first checkpoint at or after this many steps (below `steps`).
    pub until: Option<u64>,
    pub dir: PathBuf,
    /// `key=value` overrides, in order: global, per env, per algo.
    pub sets: Vec<String>,
}

impl RunPlan {
    /// Arguments of `rpsa train` for this run.
    pub fn train_args(&self) -> Vec<String> {
        let mut a: Vec<String> = vec![
            "train".into(),
            "--algo".into(),
            self.algo.name().into(),
            "--env".into(),
            self.env.clone(),
            "--steps".into(),
            self.steps.to_string(),
            "--seed".into(),
            self.seed.to_string(),
            "--out".into(),
            self.dir.display().to_string(),
            "--threads".into(),
            "1".into(),
            "--quiet".into(),
        ];
        a.extend(self.pause_args());
        for s in &self.sets {
            a.push("--set".into());
            a.push(s.clone());
        }
        a
    }

    /// Arguments of `rpsa resume` for this run.
    pub fn resume_args(&self) -> Vec<String> {
        let mut a: Vec<String> = vec![
            "resume".into(),
            self.dir.display().to_string(),
            "--quiet".into(),
        ];
        a.extend(self.pause_args());
        a
    }

    /// The steps this sitting trains the run to: `until` when it is below the budget.
    pub fn target(&self) -> u64 {
        self.until.map_or(self.steps, |u| u.min(self.steps))
    }

    fn pause_args(&self) -> Vec<String> {
        match self.until {
            Some(u) if u < self.steps => vec!["--pause-at".into(), u.to_string()],
            _ => Vec::new(),
        }
    }

    pub fn label(&self) -> String {
        format!("{} {} seed{}", self.env, self.algo, self.seed)
    }
}

/// Flattens a table of overrides into `key=value` strings (nested tables
/// become dotted keys; values in TOML syntax, which `--set` parses).
fn flatten(prefix: &str, table: &toml::Table, out: &mut Vec<String>) {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            // An empty table is a value of its own (`"es.r1es.rpsa" = {}`
            // turns RPSA on with its defaults).
            toml::Value::Table(t) if t.is_empty() => out.push(format!("{key}={{}}")),
            toml::Value::Table(t) => flatten(&key, t, out),
            v => out.push(format!("{key}={v}")),
        }
    }
}

impl ExperimentSpec {
    /// Reads and checks an experiment file; errors name the file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| GridError::io(path, e))?;
        Self::parse(&text).map_err(|e| match e {
            GridError::Spec(msg) => GridError::data(path, msg),
            e => e,
        })
    }

    pub fn parse(text: &str) -> Result<Self> {
        let spec: ExperimentSpec =
            toml::from_str(text).map_err(|e| GridError::Spec(e.to_string()))?;
        spec.validate()?;
        Ok(spec)
    }

    fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(GridError::Spec(m));
        if self.algos.is_empty() || self.envs.is_empty() || self.seeds.is_empty() {
            return bad("algos, envs and seeds must each list at least one value".into());
        }
        // Unknown algorithms are refused when the file is read (`Algo`'s serde).
        let algos: Vec<String> = self.algos.iter().map(|a| a.name().to_string()).collect();
        for (what, list) in [("algos", &algos), ("envs", &self.envs)] {
            let mut l = list.clone();
            l.sort();
            if let Some(w) = l.windows(2).find(|w| w[0] == w[1]) {
                return bad(format!("{what}: {:?} is listed twice", w[0]));
            }
        }
        let mut s = self.seeds.clone();
        s.sort_unstable();
        if let Some(w) = s.windows(2).find(|w| w[0] == w[1]) {
            return bad(format!("seeds: {} is listed twice", w[0]));
        }
        if self.steps == 0 {
            return bad("steps = 0; allowed: >= 1".into());
        }
        if self.parallel == Some(0) {
            return bad("parallel = 0; allowed: >= 1".into());
        }
        if self.until == Some(0) {
            return bad("until = 0; allowed: >= 1".into());
        }
        if let Some(e) = self.env_overrides.keys().find(|e| !self.envs.contains(e)) {
            return bad(format!("env_overrides: {e:?} is not in envs"));
        }
        if let Some(a) = self.algo_overrides.keys().find(|a| !algos.contains(a)) {
            return bad(format!("algo_overrides: {a:?} is not in algos"));
        }
        let mut keys = Vec::new();
        flatten("", &self.overrides, &mut keys);
        for k in ["algo", "env", "steps", "seed", "threads"] {
            let all = std::iter::once(&self.overrides)
                .chain(self.env_overrides.values())
                .chain(self.algo_overrides.values());
            if all.into_iter().any(|t| t.contains_key(k)) {
                return bad(format!("overrides may not set {k:?}: the grid sets it"));
            }
        }
        Ok(())
    }

    /// Runs at once.
    pub fn parallel(&self) -> usize {
        self.parallel.unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        })
    }

    /// Every run of the grid, environment-major then algorithm then seed.
    pub fn plan(&self) -> Vec<RunPlan> {
        let mut out = Vec::new();
        for env in &self.envs {
            for &algo in &self.algos {
                for &seed in &self.seeds {
                    let mut sets = Vec::new();
                    flatten("", &self.overrides, &mut sets);
                    if let Some(t) = self.env_overrides.get(env) {
                        flatten("", t, &mut sets);
                    }
                    if let Some(t) = self.algo_overrides.get(algo.name()) {
                        flatten("", t, &mut sets);
                    }
                    out.push(RunPlan {
                        env: env.clone(),
                        algo,
                        seed,
                        steps: self.steps,
                        until: self.until,
                        dir: self
                            .out
                            .join(env)
                            .join(algo.name())
                            .join(format!("seed{seed}")),
                        sets,
                    });
                }
            }
        }
        out
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A small grid, shared with the status tests.
    pub(crate) const SPEC: &str = r#"
name = "t"
out = "o"
algos = ["r1es", "sac"]
envs = ["Pendulum-v1"]
seeds = [0, 1]
steps = 600
parallel = 2
[overrides]
"sac.hidden" = [16, 16]
eval = { every_steps = 200 }
[algo_overrides.sac]
"sac.batch_size" = 32
"#;

    #[test]
    fn plan_flattens_overrides_and_names_dirs() {
        let spec = ExperimentSpec::parse(SPEC).unwrap();
        let plan = spec.plan();
        assert_eq!(plan.len(), 4);
        assert_eq!(plan[0].dir, Path::new("o/Pendulum-v1/r1es/seed0"));
        // Within a table keys are sorted; per-algo overrides come last (and win).
        assert_eq!(
            plan[0].sets,
            vec!["eval.every_steps=200", "sac.hidden=[16, 16]"]
        );
        assert_eq!(
            plan[3].sets,
            vec![
                "eval.every_steps=200",
                "sac.hidden=[16, 16]",
                "sac.batch_size=32"
            ]
        );
        let a = plan[3].train_args();
        assert!(a.windows(2).any(|w| w == ["--threads", "1"]));
        assert!(a.windows(2).any(|w| w == ["--set", "sac.batch_size=32"]));
    }

    #[test]
    fn an_empty_table_is_passed_as_one() {
        let spec = ExperimentSpec::parse(&format!(
            "{SPEC}\n[algo_overrides.r1es]\n\"es.r1es.rpsa\" = {{}}\n\"es.r1es.rpsa.c_lambda\" = 0.1\n"
        ))
        .unwrap();
        assert_eq!(
            spec.plan()[0].sets[2..],
            ["es.r1es.rpsa={}", "es.r1es.rpsa.c_lambda=0.1"]
        );
    }

    #[test]
    fn bad_specs_are_named() {
        let e = ExperimentSpec::parse(&SPEC.replace("\"r1es\", \"sac\"", "\"ppo\""))
            .unwrap_err()
            .to_string();
        assert!(e.contains("ppo") && e.contains("allowed"), "{e}");
        let e = ExperimentSpec::parse(&format!("bogus = 1\n{SPEC}"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("bogus"), "{e}");
        let e = ExperimentSpec::parse(&SPEC.replace("[0, 1]", "[1, 1]"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("twice"), "{e}");
        let e = ExperimentSpec::parse(&SPEC.replace("\"sac.hidden\"", "steps"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("steps"), "{e}");
    }

    #[test]
    fn until_pauses_runs_below_the_budget() {
        let spec = ExperimentSpec::parse(&format!("until = 400\n{SPEC}")).unwrap();
        let p = &spec.plan()[0];
        assert_eq!((p.until, p.target()), (Some(400), 400));
        let a = p.train_args().join(" ");
        assert!(
            a.contains("--steps 600") && a.contains("--pause-at 400"),
            "{a}"
        );
        assert!(
            p.resume_args()
                .join(" ")
                .ends_with("--quiet --pause-at 400")
        );
        // An `until` at or past the budget is the budget: no pause.
        let spec = ExperimentSpec::parse(&format!("until = 600\n{SPEC}")).unwrap();
        let p = &spec.plan()[0];
        assert_eq!(p.target(), 600);
        assert!(!p.train_args().join(" ").contains("--pause-at"));
        let e = ExperimentSpec::parse(&format!("until = 0\n{SPEC}"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("until = 0"), "{e}");
    }
}

//! Experiment grids: algorithms × environments × seeds (× overrides), run
//! resumably as child processes of the `rpsa` binary.
//!
//! An experiment file:
//! ```toml
//! name = "pendulum_demo"
//! out = "results/pendulum_demo/runs"     # relative to the current directory
//! algos = ["rpsa-rl", "r1es-rl", "r1es", "sac"]
//! envs = ["Pendulum-v1"]
//! seeds = [0, 1, 2]
//! steps = 6000
//! parallel = 2                           # runs at once (default: the cores)
//! [overrides]                            # `--set` of every run; nested tables are dotted keys
//! "sac.hidden" = [64, 64]
//! [env_overrides."Hopper-v5"]            # only for that environment
//! "eval.every_steps" = 5000
//! [algo_overrides."r1es"]                # only for that algorithm
//! "es.sigma0" = 0.1
//! ```
//! Run directory of each run: `OUT/<env>/<algo>/seed<k>`. Each run gets
//! `threads = 1`: the grid uses the cores by running runs side by side.
//!
//! State of a run (`classify`): *done* when its last evaluation and its last
//! metrics line are at `step >= steps` and its checkpoint exists; *running*
//! when its lock file names a live process; *partial* when it has a
//! checkpoint (it is resumed with `rpsa resume`); *left* otherwise (files of a
//! run killed before its first checkpoint are removed and it starts again).
//!
//! Grids too large for one sitting can be run breadth-first: with `until = N`
//! (the file's key, or `rpsa experiment --until N`) each run trains to its
//! first checkpoint at or after N steps and stops there (`rpsa train
//! --pause-at N`); such a run is *paused* and counts as finished for that
//! sitting. A later sitting with a larger `until`, or none, resumes it from
//! that checkpoint, bit for bit as if it had never stopped. `rpsa plot` and
//! `rpsa report` with `--steps N` cut every run at N for a common budget.
//! `run_grid` takes a run's lock exclusively and classifies it again just
//! before starting it, so several processes can share one grid.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde::Deserialize;

use crate::error::{Result, ResultsError};
use crate::run::{
    self, CHECKPOINT_FILE, CONFIG_FILE, EVAL_FILE, METRICS_FILE, RunConfig, TIMING_FILE,
};

/// Lock file an experiment writes into a run directory while a child trains it.
pub const LOCK_FILE: &str = "experiment.lock";
/// The child's stdout and stderr (appended across sittings).
pub const LOG_FILE: &str = "train.log";

/// An experiment file (see the module docs).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentSpec {
    /// Name of the experiment (for messages).
    pub name: String,
    /// Root of the run directories (relative paths: to the current directory).
    pub out: PathBuf,
    /// Algorithms: rpsa-rl, r1es-rl, r1es, sac.
    pub algos: Vec<String>,
    /// Gymnasium IDs.
    pub envs: Vec<String>,
    pub seeds: Vec<u64>,
    /// Environment steps of every run.
    pub steps: u64,
    /// Runs at once (default: available cores).
    #[serde(default)]
    pub parallel: Option<usize>,
    /// Train every run only to its first checkpoint at or after this many
    /// steps in this sitting (breadth-first grids; see the module docs).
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
    pub algo: String,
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
            self.algo.clone(),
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
            toml::Value::Table(t) => flatten(&key, t, out),
            v => out.push(format!("{key}={v}")),
        }
    }
}

const ALGOS: &[&str] = &["rpsa-rl", "r1es-rl", "r1es", "sac"];

impl ExperimentSpec {
    /// Reads and checks an experiment file; errors name the file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| ResultsError::io(path, e))?;
        Self::parse(&text).map_err(|e| match e {
            ResultsError::Config(msg) => ResultsError::data(path, msg),
            e => e,
        })
    }

    pub fn parse(text: &str) -> Result<Self> {
        let spec: ExperimentSpec =
            toml::from_str(text).map_err(|e| ResultsError::Config(e.to_string()))?;
        spec.validate()?;
        Ok(spec)
    }

    fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(ResultsError::Config(m));
        if self.algos.is_empty() || self.envs.is_empty() || self.seeds.is_empty() {
            return bad("algos, envs and seeds must each list at least one value".into());
        }
        if let Some(a) = self.algos.iter().find(|a| !ALGOS.contains(&a.as_str())) {
            return bad(format!(
                "algos: unknown algorithm {a:?}; allowed: {}",
                ALGOS.join(", ")
            ));
        }
        for (what, list) in [("algos", &self.algos), ("envs", &self.envs)] {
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
        if let Some(a) = self.algo_overrides.keys().find(|a| !self.algos.contains(a)) {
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
            for algo in &self.algos {
                for &seed in &self.seeds {
                    let mut sets = Vec::new();
                    flatten("", &self.overrides, &mut sets);
                    if let Some(t) = self.env_overrides.get(env) {
                        flatten("", t, &mut sets);
                    }
                    if let Some(t) = self.algo_overrides.get(algo) {
                        flatten("", t, &mut sets);
                    }
                    out.push(RunPlan {
                        env: env.clone(),
                        algo: algo.clone(),
                        seed,
                        steps: self.steps,
                        until: self.until,
                        dir: self.out.join(env).join(algo).join(format!("seed{seed}")),
                        sets,
                    });
                }
            }
        }
        out
    }
}

/// The states of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum RunState {
    Done,
    /// Stopped at a checkpoint at or after the sitting's `until`.
    Paused,
    Running,
    Partial,
    Left,
}

impl RunState {
    pub fn name(self) -> &'static str {
        match self {
            RunState::Done => "done",
            RunState::Paused => "paused",
            RunState::Running => "running",
            RunState::Partial => "partial",
            RunState::Left => "left",
        }
    }
}

/// A run's state and progress.
#[derive(Debug, Clone, PartialEq)]
pub struct RunStatus {
    pub plan: RunPlan,
    pub state: RunState,
    /// Steps of the last metrics line (0 when none).
    pub steps_done: u64,
    /// Environment steps per wall-clock second, from `timing.jsonl`.
    pub steps_per_s: Option<f64>,
    /// Wall seconds spent so far, from `timing.jsonl`.
    pub wall_s: Option<f64>,
}

/// Is process `pid` alive? (Linux: `/proc/<pid>`; elsewhere assume it is.)
fn alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        // A zombie (exited, not yet reaped) counts as dead.
        match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
            Ok(s) => !s
                .rsplit(')')
                .next()
                .is_some_and(|rest| rest.trim_start().starts_with('Z')),
            Err(_) => false,
        }
    } else {
        true
    }
}

/// The pid in a run's lock file, if the file exists and names a live process.
pub fn live_lock(dir: &Path) -> Option<u32> {
    let text = std::fs::read_to_string(dir.join(LOCK_FILE)).ok()?;
    let pid: u32 = text.split_whitespace().next()?.parse().ok()?;
    alive(pid).then_some(pid)
}

/// A lock file without a readable pid this young is another process's lock
/// being written, not a stale one.
const LOCK_GRACE: Duration = Duration::from_secs(10);

/// Takes a run's lock for this process: `false` when another live process
/// holds it. The lock file is created exclusively (`create_new`), so of two
/// processes that try at once one wins; a dead process's lock is replaced.
fn take_lock(dir: &Path) -> Result<bool> {
    use std::io::Write as _;
    std::fs::create_dir_all(dir).map_err(|e| ResultsError::io(dir, e))?;
    let lock = dir.join(LOCK_FILE);
    for _ in 0..2 {
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&lock)
        {
            Ok(mut f) => {
                writeln!(f, "{}", std::process::id()).map_err(|e| ResultsError::io(&lock, e))?;
                return Ok(true);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let pid = std::fs::read_to_string(&lock)
                    .ok()
                    .and_then(|t| t.split_whitespace().next()?.parse::<u32>().ok());
                let taken = match pid {
                    Some(pid) => alive(pid),
                    None => std::fs::metadata(&lock)
                        .and_then(|m| m.modified())
                        .ok()
                        .and_then(|t| t.elapsed().ok())
                        .is_some_and(|age| age < LOCK_GRACE),
                };
                if taken {
                    return Ok(false);
                }
                // A dead process's lock.
                let _ = std::fs::remove_file(&lock);
            }
            Err(e) => return Err(ResultsError::io(&lock, e)),
        }
    }
    Ok(false)
}

/// Classifies one run from its files (see the module docs).
pub fn classify(plan: &RunPlan) -> Result<RunStatus> {
    classify_with(plan, false)
}

/// [`classify`]; with `own_lock`, the caller holds the run's lock, so it is
/// never *running* (elsewhere).
fn classify_with(plan: &RunPlan, own_lock: bool) -> Result<RunStatus> {
    let dir = &plan.dir;
    if dir.join(CONFIG_FILE).exists() {
        let cfg = RunConfig::load(dir)?;
        if (cfg.algo.as_str(), cfg.env.as_str(), cfg.seed, cfg.steps)
            != (plan.algo.as_str(), plan.env.as_str(), plan.seed, plan.steps)
        {
            return Err(ResultsError::data(
                dir.join(CONFIG_FILE),
                format!(
                    "this run is {} {} seed {} with steps = {}, the experiment wants {} {} seed {} with steps = {}; \
                     move the directory away or change the experiment",
                    cfg.env,
                    cfg.algo,
                    cfg.seed,
                    cfg.steps,
                    plan.env,
                    plan.algo,
                    plan.seed,
                    plan.steps
                ),
            ));
        }
    }
    let last_step = |file: &str| -> Result<Option<u64>> {
        Ok(run::last_value(&dir.join(file), "step")?.map(|s| s as u64))
    };
    let metrics_step = last_step(METRICS_FILE)?;
    let eval_step = last_step(EVAL_FILE)?;
    let wall_s = run::last_value(&dir.join(TIMING_FILE), "time/wall_s")?;
    let timing_step = last_step(TIMING_FILE)?;
    let steps_per_s = match (timing_step, wall_s) {
        (Some(s), Some(w)) if w > 0.0 && s > 0 => Some(s as f64 / w),
        _ => None,
    };
    let checkpoint = dir.join(CHECKPOINT_FILE).exists();
    let state = if checkpoint
        && metrics_step.is_some_and(|s| s >= plan.steps)
        && eval_step.is_some_and(|s| s >= plan.steps)
    {
        RunState::Done
    } else if !own_lock && live_lock(dir).is_some() {
        RunState::Running
    } else if checkpoint
        && plan.target() < plan.steps
        && metrics_step.is_some_and(|s| s >= plan.target())
    {
        RunState::Paused
    } else if checkpoint {
        RunState::Partial
    } else {
        RunState::Left
    };
    Ok(RunStatus {
        plan: plan.clone(),
        state,
        steps_done: metrics_step.unwrap_or(0),
        steps_per_s,
        wall_s,
    })
}

/// The status of every run of the grid.
pub fn status(spec: &ExperimentSpec) -> Result<Vec<RunStatus>> {
    spec.plan().iter().map(classify).collect()
}

/// Estimated wall seconds to finish the grid with `parallel` runs at once:
/// each run's remaining steps (to its `target`) at its own rate, or at the
/// mean rate of runs of the same (env, algo), else of the same algo (an ES
/// run without gradient steps is 100× faster than one with them), else of
/// the same env, else of all runs; `None` when no run has a rate yet.
pub fn eta_s(statuses: &[RunStatus], parallel: usize) -> Option<f64> {
    let rate_of = |pred: &dyn Fn(&RunStatus) -> bool| -> Option<f64> {
        let r: Vec<f64> = statuses
            .iter()
            .filter(|s| pred(s))
            .filter_map(|s| s.steps_per_s)
            .collect();
        (!r.is_empty()).then(|| r.iter().sum::<f64>() / r.len() as f64)
    };
    let mut total = 0.0;
    for s in statuses
        .iter()
        .filter(|s| !matches!(s.state, RunState::Done | RunState::Paused))
    {
        let rate = s
            .steps_per_s
            .or_else(|| rate_of(&|o| o.plan.env == s.plan.env && o.plan.algo == s.plan.algo))
            .or_else(|| rate_of(&|o| o.plan.algo == s.plan.algo))
            .or_else(|| rate_of(&|o| o.plan.env == s.plan.env))
            .or_else(|| rate_of(&|_| true))?;
        total += s.plan.target().saturating_sub(s.steps_done) as f64 / rate;
    }
    Some(total / parallel.max(1) as f64)
}

pub fn fmt_duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

/// The `--status` table.
pub fn status_table(spec: &ExperimentSpec, statuses: &[RunStatus], parallel: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<28} {:<8} {:<6} {:<8} {:>21} {:>9} {:>9}",
        "env", "algo", "seed", "state", "steps", "steps/s", "wall"
    );
    for st in statuses {
        let _ = writeln!(
            s,
            "{:<28} {:<8} {:<6} {:<8} {:>21} {:>9} {:>9}",
            st.plan.env,
            st.plan.algo,
            st.plan.seed,
            st.state.name(),
            format!("{}/{}", st.steps_done.min(st.plan.steps), st.plan.target()),
            st.steps_per_s
                .map(|r| format!("{r:.0}"))
                .unwrap_or_else(|| "-".into()),
            st.wall_s.map(fmt_duration).unwrap_or_else(|| "-".into()),
        );
    }
    let count = |k: RunState| statuses.iter().filter(|s| s.state == k).count();
    let _ = write!(
        s,
        "{}: {} runs: {} done, {} paused at until = {}, {} running, {} partial, {} left",
        spec.name,
        statuses.len(),
        count(RunState::Done),
        count(RunState::Paused),
        spec.until.map_or("-".to_string(), |u| u.to_string()),
        count(RunState::Running),
        count(RunState::Partial),
        count(RunState::Left)
    );
    match eta_s(statuses, parallel) {
        _ if count(RunState::Done) == statuses.len() => s.push_str("; finished\n"),
        _ if count(RunState::Done) + count(RunState::Paused) == statuses.len() => {
            s.push_str("; every run is done or paused: continue with a larger --until\n")
        }
        Some(e) => {
            let _ = writeln!(
                s,
                "; estimated {} more at {parallel} runs at once",
                fmt_duration(e)
            );
        }
        None => s.push_str("; no rate measured yet for an estimate\n"),
    }
    s
}

/// Files of a run that never reached a checkpoint (removed before it starts again).
const STALE_FILES: &[&str] = &[
    CONFIG_FILE,
    "meta.json",
    METRICS_FILE,
    "metrics.csv",
    EVAL_FILE,
    "eval.csv",
    TIMING_FILE,
];

/// What `run_grid` did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GridOutcome {
    pub skipped_done: usize,
    /// Runs already at the sitting's `until`.
    pub skipped_paused: usize,
    pub skipped_running: usize,
    pub started: usize,
    pub resumed: usize,
    pub finished: usize,
    /// (run, its log file) of each child that failed.
    pub failed: Vec<(String, PathBuf)>,
}

struct Active {
    plan: RunPlan,
    child: Child,
}

/// Runs every run of the grid that is not done with `exe` (the `rpsa`
/// binary), `parallel` at once; `progress` gets one line per event.
pub fn run_grid(
    spec: &ExperimentSpec,
    exe: &Path,
    parallel: usize,
    mut progress: impl FnMut(&str),
) -> Result<GridOutcome> {
    let mut outcome = GridOutcome::default();
    let mut queue: Vec<(RunPlan, bool)> = Vec::new();
    for st in status(spec)? {
        match st.state {
            RunState::Done => outcome.skipped_done += 1,
            RunState::Paused => outcome.skipped_paused += 1,
            RunState::Running => {
                outcome.skipped_running += 1;
                progress(&format!(
                    "skip {} (running in another process)",
                    st.plan.label()
                ));
            }
            RunState::Partial => queue.push((st.plan, true)),
            RunState::Left => queue.push((st.plan, false)),
        }
    }
    progress(&format!(
        "{}: {} runs: {} done, {} paused at until, {} running elsewhere, {} to resume, {} to start; {} at once",
        spec.name,
        spec.plan().len(),
        outcome.skipped_done,
        outcome.skipped_paused,
        outcome.skipped_running,
        queue.iter().filter(|q| q.1).count(),
        queue.iter().filter(|q| !q.1).count(),
        parallel
    ));
    queue.reverse(); // pop from the front of the plan
    let total = queue.len();
    let mut active: Vec<Active> = Vec::new();
    let t0 = Instant::now();
    let mut spawn_err: Option<ResultsError> = None;
    loop {
        while active.len() < parallel.max(1) && spawn_err.is_none() {
            let Some((plan, _)) = queue.pop() else {
                break;
            };
            // The queue was classified when this process started; another
            // process may have taken, resumed or finished the run since. Take
            // its lock, then look at its files again.
            let taken = match take_lock(&plan.dir) {
                Ok(t) => t,
                Err(e) => {
                    spawn_err = Some(e);
                    break;
                }
            };
            if !taken {
                outcome.skipped_running += 1;
                progress(&format!("skip {} (taken by another process)", plan.label()));
                continue;
            }
            let resume = match classify_with(&plan, true) {
                Ok(st) if matches!(st.state, RunState::Done | RunState::Paused) => {
                    let _ = std::fs::remove_file(plan.dir.join(LOCK_FILE));
                    let (count, what) = if st.state == RunState::Done {
                        (&mut outcome.skipped_done, "finished")
                    } else {
                        (&mut outcome.skipped_paused, "paused")
                    };
                    *count += 1;
                    progress(&format!(
                        "skip {} ({what} by another process)",
                        plan.label()
                    ));
                    continue;
                }
                Ok(st) => st.state == RunState::Partial,
                Err(e) => {
                    let _ = std::fs::remove_file(plan.dir.join(LOCK_FILE));
                    spawn_err = Some(e);
                    break;
                }
            };
            match spawn(&plan, resume, exe) {
                Ok(child) => {
                    if resume {
                        outcome.resumed += 1;
                    } else {
                        outcome.started += 1;
                    }
                    progress(&format!(
                        "[{}/{total}] {} {} (pid {}, log {})",
                        outcome.started + outcome.resumed,
                        if resume { "resume" } else { "start" },
                        plan.label(),
                        child.id(),
                        plan.dir.join(LOG_FILE).display()
                    ));
                    active.push(Active { plan, child });
                }
                Err(e) => {
                    let _ = std::fs::remove_file(plan.dir.join(LOCK_FILE));
                    spawn_err = Some(e);
                }
            }
        }
        if active.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(200));
        let mut i = 0;
        while i < active.len() {
            match active[i].child.try_wait() {
                Ok(None) => i += 1,
                Ok(Some(code)) => {
                    let a = active.swap_remove(i);
                    let _ = std::fs::remove_file(a.plan.dir.join(LOCK_FILE));
                    if code.success() {
                        outcome.finished += 1;
                        progress(&format!(
                            "done {} ({} elapsed)",
                            a.plan.label(),
                            fmt_duration(t0.elapsed().as_secs_f64())
                        ));
                    } else {
                        progress(&format!(
                            "FAILED {} ({code}); see {}",
                            a.plan.label(),
                            a.plan.dir.join(LOG_FILE).display()
                        ));
                        outcome
                            .failed
                            .push((a.plan.label(), a.plan.dir.join(LOG_FILE)));
                    }
                }
                Err(e) => {
                    let a = active.swap_remove(i);
                    outcome.failed.push((
                        format!("{}: {e}", a.plan.label()),
                        a.plan.dir.join(LOG_FILE),
                    ));
                }
            }
        }
    }
    match spawn_err {
        Some(e) => Err(e),
        None => Ok(outcome),
    }
}

/// Starts (or resumes) one run; the caller holds its lock, which then names the child.
fn spawn(plan: &RunPlan, resume: bool, exe: &Path) -> Result<Child> {
    let dir = &plan.dir;
    if !resume {
        for f in STALE_FILES {
            let p = dir.join(f);
            if p.exists() {
                std::fs::remove_file(&p).map_err(|e| ResultsError::io(&p, e))?;
            }
        }
    }
    let log_path = dir.join(LOG_FILE);
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| ResultsError::io(&log_path, e))?;
    let log2 = log
        .try_clone()
        .map_err(|e| ResultsError::io(&log_path, e))?;
    let args = if resume {
        plan.resume_args()
    } else {
        plan.train_args()
    };
    {
        use std::io::Write as _;
        let mut l = &log;
        let _ = writeln!(l, "$ rpsa {}", args.join(" "));
    }
    let child = Command::new(exe)
        .args(&args)
        .stdin(Stdio::null())
        .stdout(Stdio::from(log))
        .stderr(Stdio::from(log2))
        .spawn()
        .map_err(|e| ResultsError::io(exe, e))?;
    let lock = dir.join(LOCK_FILE);
    std::fs::write(&lock, format!("{}\n", child.id())).map_err(|e| ResultsError::io(&lock, e))?;
    Ok(child)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC: &str = r#"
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
    fn eta_uses_own_then_group_rates() {
        let spec = ExperimentSpec::parse(&SPEC.replace(
            "envs = [\"Pendulum-v1\"]",
            "envs = [\"Pendulum-v1\", \"Hopper-v5\"]",
        ))
        .unwrap();
        let plan = spec.plan(); // Pendulum r1es 0 1, sac 0 1, Hopper r1es 0 1, sac 0 1
        let st = |i: usize, state, done, rate| RunStatus {
            plan: plan[i].clone(),
            state,
            steps_done: done,
            steps_per_s: rate,
            wall_s: None,
        };
        let s = [
            st(0, RunState::Done, 600, Some(100.0)),
            st(1, RunState::Partial, 300, Some(50.0)),
            st(2, RunState::Done, 600, Some(2.0)),
            st(3, RunState::Done, 600, Some(4.0)),
            st(4, RunState::Left, 0, None),
            st(5, RunState::Left, 0, None),
            st(6, RunState::Left, 0, None),
        ];
        // 300/50, then Hopper's r1es at r1es's mean rate 75 (not the env's
        // or the grid's) and Hopper's sac at sac's 3, over 2 at once.
        let want = (6.0 + 2.0 * 600.0 / 75.0 + 600.0 / 3.0) / 2.0;
        assert!((eta_s(&s, 2).unwrap() - want).abs() < 1e-9);
        assert_eq!(fmt_duration(3725.0), "1h02m");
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

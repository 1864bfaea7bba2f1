//! The state of each run of a grid, read from its files; the estimated
//! time left and the `--status` table.

use std::fmt::Write as _;

use rpsa_results::run::{
    self, CHECKPOINT_FILE, CONFIG_FILE, EVAL_FILE, METRICS_FILE, RunConfig, TIMING_FILE,
};

use crate::error::{GridError, Result};
use crate::spec::{ExperimentSpec, RunPlan};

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

/// Classifies one run from its files (see the crate docs).
pub fn classify(plan: &RunPlan) -> Result<RunStatus> {
    classify_with(plan, false)
}

/// [`classify`]; with `own_lock`, the caller holds the run's lock, so it is
/// never *running* (elsewhere).
pub(crate) fn classify_with(plan: &RunPlan, own_lock: bool) -> Result<RunStatus> {
    let dir = &plan.dir;
    if dir.join(CONFIG_FILE).exists() {
        let cfg = RunConfig::load(dir)?;
        if (cfg.algo.as_str(), cfg.env.as_str(), cfg.seed, cfg.steps)
            != (plan.algo.name(), plan.env.as_str(), plan.seed, plan.steps)
        {
            return Err(GridError::data(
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
    // Logs (metrics and evaluations) at or past step `t`.
    let logged = |t: u64| metrics_step.is_some_and(|s| s >= t) && eval_step.is_some_and(|s| s >= t);
    let state = if checkpoint && logged(plan.steps) {
        RunState::Done
    } else if !own_lock && crate::lock::live_lock(dir).is_some() {
        RunState::Running
    } else if logged(plan.steps) {
        // Finished, and its checkpoint is gone (not copied along with the
        // logs, say): nothing left to train, and its logs must not be lost.
        RunState::Done
    } else if checkpoint
        && plan.target() < plan.steps
        && metrics_step.is_some_and(|s| s >= plan.target())
    {
        RunState::Paused
    } else if !checkpoint && plan.target() < plan.steps && logged(plan.target()) {
        // Its logs reach this sitting's `until` but it has no checkpoint:
        // nothing to do in this sitting. A later one with a larger `until`
        // starts it again from 0 (it cannot be resumed).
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::tests::SPEC;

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
}

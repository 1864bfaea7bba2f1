//! Starting and resuming the runs of a grid, `parallel` at once, as child
//! processes of the `rpsa` binary.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use rpsa_core::RunDir;

use crate::error::{GridError, Result};
use crate::lock;
use crate::spec::{ExperimentSpec, RunPlan};
use crate::status::{RunState, classify_with, fmt_duration, status};

/// The child's stdout and stderr (appended across sittings).
pub const LOG_FILE: &str = "train.log";

/// Files of a run that never reached a checkpoint (removed before it starts
/// again): every file a run writes ([`RunDir::FILES`]; it has no checkpoint).
const STALE_FILES: [&str; 8] = RunDir::FILES;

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
    let mut spawn_err: Option<GridError> = None;
    loop {
        while active.len() < parallel.max(1) && spawn_err.is_none() {
            let Some((plan, _)) = queue.pop() else {
                break;
            };
            // The queue was classified when this process started; another
            // process may have taken, resumed or finished the run since. Take
            // its lock, then look at its files again.
            let lock = match lock::claim(&plan.dir) {
                Ok(Some(l)) => l,
                Ok(None) => {
                    outcome.skipped_running += 1;
                    progress(&format!("skip {} (taken by another process)", plan.label()));
                    continue;
                }
                Err(e) => {
                    spawn_err = Some(e);
                    break;
                }
            };
            let resume = match classify_with(&plan, true) {
                Ok(st) if matches!(st.state, RunState::Done | RunState::Paused) => {
                    drop(lock);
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
                    drop(lock);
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
                    // The child takes the lock over; until it does, and
                    // after it exits until `release`, the file names us.
                    lock.hand_off();
                    active.push(Active { plan, child });
                }
                Err(e) => {
                    drop(lock);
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
                    if let Err(e) = lock::release(&a.plan.dir, a.child.id()) {
                        progress(&format!("{}: {e}", a.plan.label()));
                    }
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
                    let _ = lock::release(&a.plan.dir, a.child.id());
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

/// Starts (or resumes) one run; the caller holds its lock and hands it to the child.
fn spawn(plan: &RunPlan, resume: bool, exe: &Path) -> Result<Child> {
    let dir = &plan.dir;
    if !resume {
        for f in STALE_FILES {
            let p = dir.join(f);
            if p.exists() {
                std::fs::remove_file(&p).map_err(|e| GridError::io(&p, e))?;
            }
        }
    }
    let log_path = dir.join(LOG_FILE);
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| GridError::io(&log_path, e))?;
    let log2 = log.try_clone().map_err(|e| GridError::io(&log_path, e))?;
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
        .env(lock::HANDOFF_ENV, std::process::id().to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::from(log))
        .stderr(Stdio::from(log2))
        .spawn()
        .map_err(|e| GridError::io(exe, e))?;
    Ok(child)
}

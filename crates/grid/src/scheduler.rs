//! Starting and resuming the runs of a grid, `parallel` at once, as child
//! processes of the `rpsa` binary.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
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
    /// Runs that stopped on a signal after their checkpoint.
    pub stopped: usize,
    /// (run, its log file) of each child that failed.
    pub failed: Vec<(String, PathBuf)>,
    /// Whether a stop was requested (no run was started after it).
    pub stop_requested: bool,
}

/// Exit status of a run that stopped on a signal after its checkpoint
/// (`rpsa train`/`resume`; `EX_TEMPFAIL`).
pub const STOPPED_EXIT: i32 = 75;

/// Set in the environment of the runs a grid starts, so that an `rpsa` built
/// with MPI does not join the grid's own MPI job.
pub const NO_MPI_ENV: &str = "RPSA_NO_MPI";

/// Other processes that train a grid's runs, one at a time each: the other
/// ranks of an MPI job (the binary implements it). Each starts the command
/// as a child process of its own, on a filesystem that this process shares.
pub trait Remote {
    /// How many runs the others can take at once.
    fn slots(&self) -> usize;
    /// Starts `rpsa ARGS` on free slot `slot`, its output appended to `log`,
    /// with the run's lock handed over from this process (`handoff`: our pid).
    fn start(&mut self, slot: usize, args: &[String], log: &Path, handoff: u32) -> Result<()>;
    /// The runs that have ended since the last call: (slot, child pid, exit
    /// code; `None` if it was killed by a signal).
    fn poll(&mut self) -> Result<Vec<(usize, u32, Option<i32>)>>;
    /// Passes a stop request on to every run in progress.
    fn stop(&mut self) -> Result<()>;
}

/// No other processes: every run is a child of this one.
pub struct NoRemote;

impl Remote for NoRemote {
    fn slots(&self) -> usize {
        0
    }
    fn start(&mut self, _: usize, _: &[String], _: &Path, _: u32) -> Result<()> {
        Ok(())
    }
    fn poll(&mut self) -> Result<Vec<(usize, u32, Option<i32>)>> {
        Ok(Vec::new())
    }
    fn stop(&mut self) -> Result<()> {
        Ok(())
    }
}

enum Handle {
    Local(Child),
    Remote(usize),
}

struct Active {
    plan: RunPlan,
    handle: Handle,
}

/// Runs every run of the grid that is not done with `exe` (the `rpsa`
/// binary), `parallel` at once; `progress` gets one line per event.
pub fn run_grid(
    spec: &ExperimentSpec,
    exe: &Path,
    parallel: usize,
    progress: impl FnMut(&str),
) -> Result<GridOutcome> {
    run_grid_on(spec, exe, parallel, &mut NoRemote, None, progress)
}

/// [`run_grid`] with `parallel` runs as children of this process and one on
/// each of `remote`'s slots, handed out as they become free. When `stop` is
/// set, no run is started any more, the runs in progress are asked to stop
/// (SIGUSR1: they write a checkpoint and exit with [`STOPPED_EXIT`]), and
/// this returns once they all have.
pub fn run_grid_on(
    spec: &ExperimentSpec,
    exe: &Path,
    parallel: usize,
    remote: &mut dyn Remote,
    stop: Option<&AtomicBool>,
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
            RunState::Left => {
                if st.steps_done > 0 {
                    progress(&format!(
                        "{}: its logs reach step {} but it has no checkpoint to resume from: \
                         starting it again from 0",
                        st.plan.label(),
                        st.steps_done
                    ));
                }
                queue.push((st.plan, false))
            }
        }
    }
    let slots = remote.slots();
    progress(&format!(
        "{}: {} runs: {} done, {} paused at until, {} running elsewhere, {} to resume, {} to start; {} at once{}",
        spec.name,
        spec.plan().len(),
        outcome.skipped_done,
        outcome.skipped_paused,
        outcome.skipped_running,
        queue.iter().filter(|q| q.1).count(),
        queue.iter().filter(|q| !q.1).count(),
        parallel + slots,
        if slots > 0 {
            format!(" ({parallel} here, {slots} on other ranks)")
        } else {
            String::new()
        }
    ));
    queue.reverse(); // pop from the front of the plan
    let total = queue.len();
    let mut active: Vec<Active> = Vec::new();
    let mut free_slots: Vec<usize> = (0..slots).rev().collect();
    let t0 = Instant::now();
    let mut spawn_err: Option<GridError> = None;
    let me = std::process::id();
    loop {
        let stopping = stop.is_some_and(|f| f.load(Ordering::SeqCst));
        if stopping && !outcome.stop_requested {
            outcome.stop_requested = true;
            progress(&format!(
                "stop requested: starting no more runs; asking the {} in progress to checkpoint and stop",
                active.len()
            ));
            for a in &active {
                if let Handle::Local(child) = &a.handle {
                    ask_to_stop(child.id());
                }
            }
            if let Err(e) = remote.stop() {
                progress(&format!("passing the stop on to the other ranks: {e}"));
            }
        }
        let local_busy = |active: &[Active]| {
            active
                .iter()
                .filter(|a| matches!(a.handle, Handle::Local(_)))
                .count()
        };
        while !stopping
            && spawn_err.is_none()
            && (local_busy(&active) < parallel || !free_slots.is_empty())
        {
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
            let started = prepare(&plan, resume).and_then(|(args, log)| {
                if local_busy(&active) < parallel {
                    let child = spawn_child(exe, &args, &log, me)?;
                    let where_ = format!("pid {}", child.id());
                    Ok((Handle::Local(child), where_))
                } else {
                    let slot = free_slots.pop().expect("a free slot");
                    match remote.start(slot, &args, &log, me) {
                        Ok(()) => Ok((Handle::Remote(slot), format!("rank slot {slot}"))),
                        Err(e) => {
                            free_slots.push(slot);
                            Err(e)
                        }
                    }
                }
            });
            match started {
                Ok((handle, where_)) => {
                    if resume {
                        outcome.resumed += 1;
                    } else {
                        outcome.started += 1;
                    }
                    progress(&format!(
                        "[{}/{total}] {} {} ({where_}, log {})",
                        outcome.started + outcome.resumed,
                        if resume { "resume" } else { "start" },
                        plan.label(),
                        plan.dir.join(LOG_FILE).display()
                    ));
                    // The child takes the lock over; until it does, and
                    // after it exits until `release`, the file names us.
                    lock.hand_off();
                    active.push(Active { plan, handle });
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
        let mut ended: Vec<(usize, u32, Option<i32>)> = Vec::new();
        let mut i = 0;
        while i < active.len() {
            let Handle::Local(child) = &mut active[i].handle else {
                i += 1;
                continue;
            };
            match child.try_wait() {
                Ok(None) => i += 1,
                Ok(Some(code)) => {
                    let pid = child.id();
                    let a = active.swap_remove(i);
                    finish(&a.plan, pid, code.code(), &mut outcome, t0, &mut progress);
                }
                Err(e) => {
                    let pid = child.id();
                    let a = active.swap_remove(i);
                    let _ = lock::release(&a.plan.dir, pid);
                    outcome.failed.push((
                        format!("{}: {e}", a.plan.label()),
                        a.plan.dir.join(LOG_FILE),
                    ));
                }
            }
        }
        match remote.poll() {
            Ok(e) => ended.extend(e),
            Err(e) => {
                // The other ranks are gone: nothing more can be learnt of their runs.
                return Err(e);
            }
        }
        for (slot, pid, code) in ended {
            if let Some(i) = active
                .iter()
                .position(|a| matches!(a.handle, Handle::Remote(s) if s == slot))
            {
                let a = active.swap_remove(i);
                free_slots.push(slot);
                finish(&a.plan, pid, code, &mut outcome, t0, &mut progress);
            }
        }
    }
    match spawn_err {
        Some(e) => Err(e),
        None => Ok(outcome),
    }
}

/// Books the end of a run whose child `pid` exited with `code`.
fn finish(
    plan: &RunPlan,
    pid: u32,
    code: Option<i32>,
    outcome: &mut GridOutcome,
    t0: Instant,
    progress: &mut impl FnMut(&str),
) {
    if let Err(e) = lock::release(&plan.dir, pid) {
        progress(&format!("{}: {e}", plan.label()));
    }
    match code {
        Some(0) => {
            outcome.finished += 1;
            progress(&format!(
                "done {} ({} elapsed)",
                plan.label(),
                fmt_duration(t0.elapsed().as_secs_f64())
            ));
        }
        Some(STOPPED_EXIT) => {
            outcome.stopped += 1;
            progress(&format!(
                "stopped {} at its checkpoint ({} elapsed)",
                plan.label(),
                fmt_duration(t0.elapsed().as_secs_f64())
            ));
        }
        _ => {
            let how = code.map_or("killed by a signal".to_string(), |c| {
                format!("exit status {c}")
            });
            progress(&format!(
                "FAILED {} ({how}); see {}",
                plan.label(),
                plan.dir.join(LOG_FILE).display()
            ));
            outcome.failed.push((plan.label(), plan.dir.join(LOG_FILE)));
        }
    }
}

/// Asks a run's process to checkpoint and stop (SIGUSR1).
pub fn ask_to_stop(pid: u32) {
    if let Some(p) = rustix::process::Pid::from_raw(pid as i32) {
        let _ = rustix::process::kill_process(p, rustix::process::Signal::USR1);
    }
}

/// Readies a run to start (or resume): removes a fresh run's stale files;
/// returns its `rpsa` command line and log file.
fn prepare(plan: &RunPlan, resume: bool) -> Result<(Vec<String>, PathBuf)> {
    let dir = &plan.dir;
    if !resume {
        for f in STALE_FILES {
            let p = dir.join(f);
            if p.exists() {
                std::fs::remove_file(&p).map_err(|e| GridError::io(&p, e))?;
            }
        }
    }
    let args = if resume {
        plan.resume_args()
    } else {
        plan.train_args()
    };
    Ok((args, dir.join(LOG_FILE)))
}

/// The signals a run starts with blocked ([`spawn_child`]): the ones that ask
/// it to stop.
pub const CHILD_BLOCKED_SIGNALS: [i32; 3] = [libc::SIGTERM, libc::SIGINT, libc::SIGUSR1];

/// Blocks (`block`) or unblocks [`CHILD_BLOCKED_SIGNALS`] in the calling
/// thread. Async-signal-safe (sigemptyset, sigaddset, pthread_sigmask), so
/// it may run between fork and exec. A run unblocks them once its handlers
/// are in place.
pub fn mask_stop_signals(block: bool) -> std::io::Result<()> {
    let how = if block {
        libc::SIG_BLOCK
    } else {
        libc::SIG_UNBLOCK
    };
    // SAFETY: sigemptyset, sigaddset and pthread_sigmask on a local set.
    let rc = unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for sig in CHILD_BLOCKED_SIGNALS {
            libc::sigaddset(&mut set, sig);
        }
        libc::pthread_sigmask(how, &set, std::ptr::null_mut())
    };
    if rc != 0 {
        return Err(std::io::Error::from_raw_os_error(rc));
    }
    Ok(())
}

/// Starts `exe ARGS` as a child process in a process group of its own, its
/// output appended to `log`, with a run's lock handed over from process
/// `handoff` (see [`rpsa_core::lock`]) and MPI off ([`NO_MPI_ENV`]), and the
/// stop signals blocked until it unblocks them ([`CHILD_BLOCKED_SIGNALS`]).
pub fn spawn_child(exe: &Path, args: &[String], log: &Path, handoff: u32) -> Result<Child> {
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .map_err(|e| GridError::io(log, e))?;
    let file2 = file.try_clone().map_err(|e| GridError::io(log, e))?;
    {
        use std::io::Write as _;
        let mut l = &file;
        let _ = writeln!(l, "$ rpsa {}", args.join(" "));
    }
    use std::os::unix::process::CommandExt as _;
    let mut cmd = Command::new(exe);
    // The child starts with the stop signals blocked, and unblocks them once
    // its handlers are in place (rpsa's `signals::install`): a stop asked for
    // while it is still loading is held until then, not its death by the
    // default action of SIGUSR1.
    // SAFETY: the closure runs in the forked child before exec and only calls
    // mask_stop_signals, which is async-signal-safe.
    unsafe {
        cmd.pre_exec(|| mask_stop_signals(true));
    }
    cmd.args(args)
        // A process group of its own: a signal meant for the grid's group
        // (Ctrl-C, or mpirun passing one on) reaches the run only through
        // the grid, once.
        .process_group(0)
        .env(lock::HANDOFF_ENV, handoff.to_string())
        .env(NO_MPI_ENV, "1")
        .stdin(Stdio::null())
        .stdout(Stdio::from(file))
        .stderr(Stdio::from(file2))
        .spawn()
        .map_err(|e| GridError::io(exe, e))
}

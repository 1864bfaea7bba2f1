//! Stopping at a safe point on a signal, as batch systems expect.
//!
//! SIGTERM, SIGINT (Ctrl-C) and SIGUSR1 (what Slurm's `--signal=USR1@SECONDS`
//! sends before a job's time limit) ask `rpsa train`, `resume` and
//! `experiment` to stop: the trainer finishes the generation in progress,
//! writes a checkpoint and exits with [`STOPPED_EXIT`]; the grid runner
//! passes the signal on to its runs, waits for their checkpoints and exits
//! with the same code. Running the same command again continues
//! bit-exactly. A second signal more than [`REPEAT_WINDOW`] after the first
//! stops at once (the last checkpoint stays intact); one within the window
//! is the same request delivered twice (to the process group and by a
//! parent passing it on) and changes nothing.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use signal_hook::consts::{SIGINT, SIGTERM, SIGUSR1};
use signal_hook::iterator::Signals;

/// Exit status of a run or grid stopped by a signal after its checkpoint
/// (`EX_TEMPFAIL`: run the same command again to continue).
pub const STOPPED_EXIT: u8 = 75;

/// A second signal within this long of the first is the same request.
pub const REPEAT_WINDOW: Duration = Duration::from_secs(2);

/// The signals that ask for a stop.
pub const STOP_SIGNALS: [i32; 3] = [SIGTERM, SIGINT, SIGUSR1];

/// The error a command returns when it stopped on a signal (main turns it
/// into [`STOPPED_EXIT`]).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Stopped(pub String);

/// Installs the handlers (once per process; later calls return the same
/// flag); the flag is set on the first stop signal.
pub fn install() -> Result<Arc<AtomicBool>> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    if let Some(f) = FLAG.get() {
        return Ok(f.clone());
    }
    let flag = install_new()?;
    Ok(FLAG.get_or_init(|| flag).clone())
}

/// A run started by a grid runner starts with the stop signals blocked
/// (`rpsa_grid::spawn_child`), so that one sent while it was loading waits
/// for the handlers; they are in place now: unblock them (a pending one is
/// delivered now). Elsewhere this changes nothing.
fn unblock_stop_signals() -> Result<()> {
    debug_assert_eq!(STOP_SIGNALS, rpsa_grid::CHILD_BLOCKED_SIGNALS);
    rpsa_grid::mask_stop_signals(false).context("unblocking the stop signals")
}

fn install_new() -> Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    let mut signals = Signals::new(STOP_SIGNALS).context("installing signal handlers")?;
    let f = flag.clone();
    std::thread::Builder::new()
        .name("rpsa-signals".into())
        .spawn(move || {
            let mut first: Option<Instant> = None;
            for sig in signals.forever() {
                match first {
                    None => {
                        first = Some(Instant::now());
                        f.store(true, Ordering::SeqCst);
                        eprintln!(
                            "rpsa: {} received: stopping after the generation in progress, with a \
                             checkpoint (a second signal after {} s stops at once)",
                            name(sig),
                            REPEAT_WINDOW.as_secs()
                        );
                    }
                    Some(t) if t.elapsed() > REPEAT_WINDOW => {
                        eprintln!(
                            "rpsa: second {}: stopping now; the last checkpoint is intact",
                            name(sig)
                        );
                        std::process::exit(128 + sig);
                    }
                    Some(_) => {}
                }
            }
        })
        .context("starting the signal thread")?;
    unblock_stop_signals()?;
    Ok(flag)
}

/// The signal's name, e.g. "SIGUSR1".
pub fn name(sig: i32) -> &'static str {
    match sig {
        SIGTERM => "SIGTERM",
        SIGINT => "SIGINT",
        SIGUSR1 => "SIGUSR1",
        _ => "signal",
    }
}

//! `rpsa experiment FILE.toml [--status]`: run a grid of training runs
//! (algorithms × environments × seeds) resumably, as child processes.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use rpsa_erl::dist::Transport;
use rpsa_grid::{self as experiment, ExperimentSpec};
use serde::{Deserialize, Serialize};

use crate::ranks::Ranks;
use crate::signals;

#[derive(Args)]
pub struct ExperimentArgs {
    /// Experiment file (TOML: name, out, algos, envs, seeds, steps, parallel, [overrides], ...)
    pub file: PathBuf,
    /// Show what is done, running, partial and left, with an estimated time; start nothing
    #[arg(long)]
    pub status: bool,
    /// Runs at once (overrides the file's `parallel`; default: the cores)
    #[arg(long)]
    pub parallel: Option<usize>,
    /// Root of the run directories (overrides the file's `out`)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the `rpsa train` command of every run; start nothing
    #[arg(long)]
    pub dry_run: bool,
    /// Breadth-first: train each run only to its first checkpoint at or after
    /// STEPS in this sitting (overrides the file's `until`); a later sitting
    /// with a larger value, or none, continues from there
    #[arg(long, value_name = "STEPS")]
    pub until: Option<u64>,
}

pub fn run(args: &ExperimentArgs, ranks: &Ranks) -> Result<()> {
    let mut transport = ranks.transport();
    let result = run_on(args, &mut transport);
    if let Some(mut t) = transport {
        // No grid (an error before it started, or --status): let the others go.
        let _ = t.send_all(&encode(&GridMsg::Shutdown)?);
    }
    result
}

fn run_on(args: &ExperimentArgs, transport: &mut Option<Box<dyn Transport>>) -> Result<()> {
    let mut spec = ExperimentSpec::load(&args.file)?;
    if let Some(out) = &args.out {
        spec.out = out.clone();
    }
    if let Some(u) = args.until {
        if u == 0 {
            bail!("--until 0; allowed: >= 1");
        }
        spec.until = Some(u);
    }
    let parallel = args.parallel.unwrap_or_else(|| spec.parallel());
    if parallel == 0 {
        bail!("--parallel 0; allowed: >= 1");
    }
    if args.status {
        let statuses = experiment::status(&spec)?;
        print!("{}", experiment::status_table(&spec, &statuses, parallel));
        return Ok(());
    }
    if args.dry_run {
        for p in spec.plan() {
            let words: Vec<String> = p.train_args().iter().map(|a| shell_quote(a)).collect();
            println!("rpsa {}", words.join(" "));
        }
        return Ok(());
    }
    let exe = std::env::current_exe().context("locating the rpsa executable")?;
    let stop = signals::install()?;
    let outcome = match transport.take() {
        Some(t) => {
            // In an MPI job each rank trains one run at a time, this one too
            // (unless --parallel says otherwise).
            let mut remote = RanksRemote::new(t);
            experiment::run_grid_on(
                &spec,
                &exe,
                args.parallel.unwrap_or(1),
                &mut remote,
                Some(&stop),
                |line| println!("{line}"),
            )?
        }
        None => experiment::run_grid_on(
            &spec,
            &exe,
            parallel,
            &mut experiment::NoRemote,
            Some(&stop),
            |line| println!("{line}"),
        )?,
    };
    println!(
        "{}: {} already done, {} already paused at until, {} started, {} resumed, {} finished or paused now, {} failed",
        spec.name,
        outcome.skipped_done,
        outcome.skipped_paused,
        outcome.started,
        outcome.resumed,
        outcome.finished,
        outcome.failed.len()
    );
    if outcome.stop_requested && outcome.failed.is_empty() {
        return Err(signals::Stopped(format!(
            "{}: stopped on a signal; {} run(s) stopped at a checkpoint; run the same command again \
             to continue (exit status {})",
            spec.name,
            outcome.stopped,
            signals::STOPPED_EXIT
        ))
        .into());
    }
    if !outcome.failed.is_empty() {
        let list: Vec<String> = outcome
            .failed
            .iter()
            .map(|(r, log)| format!("  {r}: see {}", log.display()))
            .collect();
        bail!(
            "{} run(s) failed:\n{}",
            outcome.failed.len(),
            list.join("\n")
        );
    }
    Ok(())
}

/// A word as a POSIX shell would need it (single quotes when it holds
/// anything but letters, digits and `-_./=:,+@%`).
fn shell_quote(word: &str) -> String {
    let plain = !word.is_empty()
        && word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c));
    if plain {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', "'\\''"))
    }
}

/// What rank 0 of `mpirun ... rpsa experiment` and the other ranks say.
#[derive(Debug, Serialize, Deserialize)]
enum GridMsg {
    /// 0 → rank: start `rpsa ARGS` as your child, output appended to `log`,
    /// the run's lock handed over from rank 0's process `handoff`.
    Start {
        args: Vec<String>,
        log: PathBuf,
        handoff: u32,
    },
    /// 0 → rank: ask your run to checkpoint and stop.
    Stop,
    /// 0 → rank: the grid is over.
    Shutdown,
    /// rank → 0: your run's child `pid` exited with `code` (None: killed).
    Ended { pid: u32, code: Option<i32> },
}

fn encode(m: &GridMsg) -> Result<Vec<u8>> {
    bincode::serialize(m).context("encoding a grid message")
}

fn decode(from: usize, bytes: &[u8]) -> Result<GridMsg> {
    bincode::deserialize(bytes)
        .with_context(|| format!("an unreadable grid message from rank {from}"))
}

trait SendAll {
    fn send_all(&mut self, bytes: &[u8]) -> Result<()>;
}

impl SendAll for Box<dyn Transport> {
    fn send_all(&mut self, bytes: &[u8]) -> Result<()> {
        for r in 1..self.size() {
            self.send(r, bytes)?;
        }
        Ok(())
    }
}

/// The other ranks of an MPI job as the grid's [`experiment::Remote`]: slot
/// k is rank k + 1.
struct RanksRemote {
    t: Box<dyn Transport>,
}

impl RanksRemote {
    fn new(t: Box<dyn Transport>) -> Self {
        Self { t }
    }
}

impl Drop for RanksRemote {
    fn drop(&mut self) {
        if let Ok(m) = encode(&GridMsg::Shutdown) {
            let _ = self.t.send_all(&m);
        }
    }
}

fn grid_err(e: impl std::fmt::Display) -> rpsa_grid::GridError {
    rpsa_grid::GridError::Spec(format!("MPI ranks: {e}"))
}

impl experiment::Remote for RanksRemote {
    fn slots(&self) -> usize {
        self.t.size() - 1
    }

    fn start(
        &mut self,
        slot: usize,
        args: &[String],
        log: &std::path::Path,
        handoff: u32,
    ) -> rpsa_grid::Result<()> {
        let m = encode(&GridMsg::Start {
            args: args.to_vec(),
            log: log.to_path_buf(),
            handoff,
        })
        .map_err(grid_err)?;
        self.t.send(slot + 1, &m).map_err(grid_err)
    }

    fn poll(&mut self) -> rpsa_grid::Result<Vec<(usize, u32, Option<i32>)>> {
        let mut out = Vec::new();
        while let Some((from, bytes)) = self.t.try_recv().map_err(grid_err)? {
            match decode(from, &bytes).map_err(grid_err)? {
                GridMsg::Ended { pid, code } => out.push((from - 1, pid, code)),
                other => return Err(grid_err(format!("rank {from} sent {other:?}"))),
            }
        }
        Ok(out)
    }

    fn stop(&mut self) -> rpsa_grid::Result<()> {
        let m = encode(&GridMsg::Stop).map_err(grid_err)?;
        self.t.send_all(&m).map_err(grid_err)
    }
}

/// A rank other than 0 of `mpirun ... rpsa experiment`: trains the runs rank
/// 0 hands it, one at a time, each as a child process, until the grid is over.
pub fn serve(_args: &ExperimentArgs, ranks: &Ranks) -> Result<()> {
    let me = ranks.rank();
    let mut t = ranks
        .transport()
        .context("rank > 0 without a transport to rank 0")?;
    let exe = std::env::current_exe().context("locating the rpsa executable")?;
    // A signal here (mpirun passes SIGUSR1 on to every rank) is passed on to
    // the run, as rank 0's Stop will be: the run takes both as one request.
    let stop = signals::install()?;
    let mut forwarded = false;
    let mut child: Option<std::process::Child> = None;
    loop {
        if stop.load(std::sync::atomic::Ordering::SeqCst) && !forwarded {
            forwarded = true;
            if let Some(c) = &child {
                experiment::ask_to_stop(c.id());
            }
        }
        if let Some(c) = child.as_mut()
            && let Some(code) = c.try_wait().context("waiting for a run")?
        {
            let pid = c.id();
            child = None;
            t.send(
                0,
                &encode(&GridMsg::Ended {
                    pid,
                    code: code.code(),
                })?,
            )?;
        }
        let Some((from, bytes)) = t.try_recv()? else {
            std::thread::sleep(std::time::Duration::from_millis(50));
            continue;
        };
        match decode(from, &bytes)? {
            GridMsg::Start { args, log, handoff } => {
                if child.is_some() {
                    bail!("rank {me}: asked to start a second run while one is running");
                }
                let c = experiment::spawn_child(&exe, &args, &log, handoff)?;
                if forwarded {
                    experiment::ask_to_stop(c.id());
                }
                child = Some(c);
            }
            GridMsg::Stop => {
                // Once: this rank may have passed its own signal on already,
                // and a run takes a second signal late as "stop at once".
                if !forwarded {
                    forwarded = true;
                    if let Some(c) = &child {
                        experiment::ask_to_stop(c.id());
                    }
                }
            }
            GridMsg::Shutdown => return Ok(()),
            other => bail!("rank {me}: rank {from} sent {other:?}"),
        }
    }
}

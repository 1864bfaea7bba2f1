//! `rpsa experiment FILE.toml [--status]`: run a grid of training runs
//! (algorithms × environments × seeds) resumably, as child processes.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use rpsa_grid::{self as experiment, ExperimentSpec};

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

pub fn run(args: &ExperimentArgs) -> Result<()> {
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
    let outcome = experiment::run_grid(&spec, &exe, parallel, |line| println!("{line}"))?;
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

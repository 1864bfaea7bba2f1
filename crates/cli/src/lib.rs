//! The command line of rpsa-rl, as a library: `rpsa`'s `main` (src/bin.rs)
//! and the Python package's `rpsa` console script both call [`main_with_args`].

use std::ffi::OsString;

use anyhow::Result;
use clap::{Parser, Subcommand};

mod bench_env;
mod demo;
mod env_cmd;
mod es;
mod experiment;
mod export_cmd;
mod plot;
mod ranks;
mod report;
mod selection;
mod signals;
mod train_cmd;

#[derive(Parser)]
#[command(
    name = "rpsa",
    version,
    about = "Evolutionary reinforcement learning: RPSA-RL, R1-ES, SAC"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Environments: list them, replay a trajectory.
    Env(env_cmd::EnvArgs),
    /// Benchmarks (`rpsa bench env`: env steps/s against raw MuJoCo; `rpsa bench sac`: one gradient step).
    Bench(bench_env::BenchArgs),
    /// Load a MuJoCo task, step it with random actions and print what happened.
    Demo(demo::DemoArgs),
    /// Run R1-ES (optionally with RPSA) on a test function and print progress and a JSON summary.
    Es(es::EsArgs),
    /// Train an agent: rpsa-rl, r1es-rl, r1es, sac, td3 or rpsa-td3 (writes a resumable run directory).
    Train(train_cmd::TrainArgs),
    /// Continue a run from its checkpoint (`--steps N`: extend it, finished or not, to N steps).
    Resume(train_cmd::ResumeArgs),
    /// Evaluate a run's saved policy: mean ± std return of deterministic episodes.
    Eval(train_cmd::EvalArgs),
    /// Write a run's policy to a file: safetensors (PyTorch's tensor layout) or ONNX.
    Export(export_cmd::ExportArgs),
    /// Run a grid of training runs (algorithms × environments × seeds) resumably; --status shows progress.
    Experiment(experiment::ExperimentArgs),
    /// Draw Figure 2: evaluation return against environment steps, mean and band over seeds (PNG and SVG).
    Plot(plot::PlotArgs),
    /// Final and area-under-curve return per algorithm and task, with Welch's t-test against SAC (Markdown and CSV).
    Report(report::ReportArgs),
}

/// Runs `rpsa` with `args` (the program name first, as `std::env::args_os`
/// gives them) and returns its exit status: 0 on success, 1 on an error
/// (printed to stderr), 2 on a usage error, or the stop signal's status.
pub fn main_with_args<I, T>(args: I) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            // --help and --version print to stdout and succeed; anything
            // else is a usage error on stderr.
            let _ = e.print();
            return e.exit_code().clamp(0, 255) as u8;
        }
    };
    if matches!(
        cli.command,
        Command::Train(_) | Command::Resume(_) | Command::Experiment(_)
    ) {
        // Before anything else, so that a stop signal that arrives while a
        // run is being set up stops it at a safe point instead of killing it.
        if let Err(e) = signals::install() {
            eprintln!("Error: {e:?}");
            return 2;
        }
    }
    let ranks = match ranks::Ranks::init() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("Error: {e:?}");
            return 2;
        }
    };
    let result = run(cli, &ranks);
    let code = match &result {
        Ok(()) => 0,
        Err(e) if e.downcast_ref::<signals::Stopped>().is_some() => {
            eprintln!("{e}");
            signals::STOPPED_EXIT
        }
        Err(e) => {
            eprintln!("Error: {e:?}");
            if ranks.rank() > 0 {
                // Rank 0 would wait for this rank for ever.
                ranks.abort(1);
            }
            1
        }
    };
    // MPI_Finalize, when MPI was started: `ranks` is dropped here, after
    // every run and transport it lent.
    code
}

fn run(cli: Cli, ranks: &ranks::Ranks) -> Result<()> {
    if ranks.rank() > 0 {
        // The other ranks of an MPI job: they serve rank 0.
        return match cli.command {
            Command::Train(_) | Command::Resume(_) => train_cmd::serve(ranks),
            Command::Experiment(args) => experiment::serve(&args, ranks),
            _ => Ok(()),
        };
    }
    match cli.command {
        Command::Env(args) => env_cmd::run(&args),
        Command::Bench(args) => bench_env::run(&args),
        Command::Demo(args) => demo::run(&args),
        Command::Es(args) => es::run(&args),
        Command::Train(args) => train_cmd::train(&args, ranks),
        Command::Resume(args) => train_cmd::resume(&args, ranks),
        Command::Eval(args) => train_cmd::eval(&args),
        Command::Export(args) => export_cmd::run(&args),
        Command::Experiment(args) => experiment::run(&args, ranks),
        Command::Plot(args) => plot::run(&args),
        Command::Report(args) => report::run(&args),
    }
}

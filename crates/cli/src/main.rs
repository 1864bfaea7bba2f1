//! `rpsa`: the command line of rpsa-rl.

use anyhow::Result;
use clap::{Parser, Subcommand};

mod demo;
mod es;

#[derive(Parser)]
#[command(name = "rpsa", version, about = "Evolutionary reinforcement learning: RPSA-RL, R1-ES, SAC")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Load a MuJoCo task, step it with random actions and print what happened.
    Demo(demo::DemoArgs),
    /// Run R1-ES (optionally with RPSA) on a test function and print progress and a JSON summary.
    Es(es::EsArgs),
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Demo(args) => demo::run(&args),
        Command::Es(args) => es::run(&args),
    }
}

//! `rpsa env`: list the environments, replay a trajectory against Gymnasium's.

use std::io::{BufWriter, Write};
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use rpsa_envs::{Env, Kwargs, ReplayInput, ReplayOptions, make, registry, replay};

#[derive(Args)]
pub struct EnvArgs {
    #[command(subcommand)]
    command: EnvCommand,
}

#[derive(Subcommand)]
enum EnvCommand {
    /// Print every environment ID with its observation and action dims and time limit.
    List,
    /// Replay a trajectory: restore its initial state, apply its actions and
    /// print one JSON line per step (`{"t", "obs", "reward", "terminated",
    /// "truncated", "info"}`, floats that read back exactly).
    Replay(ReplayArgs),
}

#[derive(Args)]
struct ReplayArgs {
    /// JSON: {"env": ID, "kwargs": {...}, "qpos": [...], "qvel": [...], "actions": [[...], ...]};
    /// classic control has "state" instead of qpos/qvel.
    file: PathBuf,
    /// Keep stepping after a terminated or truncated step.
    #[arg(long)]
    ignore_termination: bool,
    /// Override the registered time limit, as gym.make(id, max_episode_steps=N) does.
    #[arg(long, value_name = "N")]
    max_episode_steps: Option<usize>,
}

pub fn run(args: &EnvArgs) -> Result<()> {
    match &args.command {
        EnvCommand::List => list(),
        EnvCommand::Replay(a) => replay_file(a),
    }
}

fn list() -> Result<()> {
    let mut out = BufWriter::new(std::io::stdout().lock());
    writeln!(
        out,
        "{:<28} {:>7} {:>10} {:>17}",
        "id", "obs dim", "action dim", "max episode steps"
    )?;
    for reg in registry() {
        let env =
            make(reg.id, &Kwargs::default(), None).with_context(|| format!("making {}", reg.id))?;
        writeln!(
            out,
            "{:<28} {:>7} {:>10} {:>17}",
            reg.id,
            env.observation_space().dim(),
            env.action_space().dim(),
            reg.max_episode_steps
        )?;
    }
    out.flush()?;
    Ok(())
}

fn replay_file(a: &ReplayArgs) -> Result<()> {
    let text = std::fs::read_to_string(&a.file)
        .with_context(|| format!("reading {}", a.file.display()))?;
    let input =
        ReplayInput::from_json(&text).with_context(|| format!("parsing {}", a.file.display()))?;
    let opts = ReplayOptions {
        ignore_termination: a.ignore_termination,
        max_episode_steps: a.max_episode_steps,
    };
    let r = replay(&input, &opts)?;
    let mut out = BufWriter::new(std::io::stdout().lock());
    for step in &r.steps {
        serde_json::to_writer(&mut out, step)?;
        out.write_all(b"\n")?;
    }
    out.flush()?;
    Ok(())
}

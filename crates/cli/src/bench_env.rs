//! `rpsa bench env`: environment steps/s against raw MuJoCo and across threads.

use anyhow::{Result, bail};
use clap::{Args, Subcommand};

#[derive(Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    what: BenchCommand,
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Env steps/s of the MuJoCo tasks against raw `mj_step` calls/s ÷ frame_skip
    /// (same actions and resets), and the rollout pool's scaling over threads.
    Env(BenchEnvArgs),
}

#[derive(Args)]
struct BenchEnvArgs {
    /// Task IDs (repeatable; default: Hopper-v5, HalfCheetah-v5, Ant-v5, Humanoid-v5).
    #[arg(long = "env", value_name = "ID")]
    envs: Vec<String>,
    /// Env steps per measurement.
    #[arg(long, default_value_t = 20_000)]
    steps: usize,
    /// Passes over the actions for the single-thread figures (env and raw loops alternate in
    /// blocks of 500 steps; rates are total steps over total time).
    #[arg(long, default_value_t = 5)]
    repeats: usize,
    /// Thread counts for the scaling, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = vec![1, 2])]
    threads: Vec<usize>,
    /// Print one JSON object per task instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: &BenchArgs) -> Result<()> {
    match &args.what {
        BenchCommand::Env(a) => bench_env(a),
    }
}

fn bench_env(a: &BenchEnvArgs) -> Result<()> {
    if a.steps == 0 || a.threads.contains(&0) {
        bail!("--steps and every --threads entry must be at least 1");
    }
    let default = ["Hopper-v5", "HalfCheetah-v5", "Ant-v5", "Humanoid-v5"];
    let ids: Vec<&str> = if a.envs.is_empty() {
        default.to_vec()
    } else {
        a.envs.iter().map(String::as_str).collect()
    };
    if !a.json {
        let mut head = format!(
            "{:<26} {:>3} {:>12} {:>12} {:>12} {:>7}",
            "env", "fs", "env steps/s", "mj_step/s", "mj_step/fs", "ratio"
        );
        for t in &a.threads {
            head.push_str(&format!(" {:>11}", format!("{t} thr/s")));
        }
        if a.threads.len() > 1 {
            head.push_str(&format!(" {:>8}", "scaling"));
        }
        println!("{head}");
    }
    for id in ids {
        let b = rpsa_envs::bench::bench_env(id, a.steps, a.repeats, &a.threads)?;
        if a.json {
            println!("{}", serde_json::to_string(&b)?);
            continue;
        }
        let mut line = format!(
            "{:<26} {:>3} {:>12.0} {:>12.0} {:>12.0} {:>7.3}",
            b.id, b.frame_skip, b.env_steps_per_s, b.mj_steps_per_s, b.raw_env_steps_per_s, b.ratio
        );
        for (_, r) in &b.threads {
            line.push_str(&format!(" {r:>11.0}"));
        }
        if let (Some(first), Some(last)) = (b.threads.first(), b.threads.last())
            && b.threads.len() > 1
        {
            line.push_str(&format!(" {:>8.2}", last.1 / first.1));
        }
        println!("{line}");
    }
    Ok(())
}

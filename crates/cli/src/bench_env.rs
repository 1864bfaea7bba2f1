//! `rpsa bench env`: environment steps/s against raw MuJoCo and across threads.
//! `rpsa bench sac`: one SAC gradient step per engine and thread count, its
//! GFLOP/s against the single-core GEMM rate at the hidden layers' shape.

use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use rpsa_agents::{SacConfig, SacEngine};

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
    /// Time of one SAC gradient step (the SB3 preset unless overridden) for
    /// each engine and thread count, on a synthetic buffer; achieved GFLOP/s
    /// against the single-thread `gemm` rate of `[batch, h] · [h, h]`.
    Sac(BenchSacArgs),
}

#[derive(Args)]
struct BenchSacArgs {
    /// Observation size (Hopper-v5: 11).
    #[arg(long, default_value_t = 11)]
    obs: usize,
    /// Action size (Hopper-v5: 3).
    #[arg(long, default_value_t = 3)]
    act: usize,
    /// Hidden widths, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = vec![256, 256])]
    hidden: Vec<usize>,
    /// Transitions per gradient step.
    #[arg(long, default_value_t = 256)]
    batch: usize,
    /// Engines to time, comma-separated (fused, burn; burn needs a build with `--features burn`).
    /// Default: every engine of this build.
    #[arg(long, value_delimiter = ',', default_values_t = SacEngine::built().into_iter().map(|e| e.name().to_string()).collect::<Vec<_>>())]
    engines: Vec<String>,
    /// Thread counts of the gradient pool, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = vec![1, 2])]
    threads: Vec<usize>,
    /// Untimed updates first (Adam's moments reach their steady state).
    #[arg(long, default_value_t = 1000)]
    warmup: usize,
    /// Timed updates per round.
    #[arg(long, default_value_t = 200)]
    updates: usize,
    /// Rounds; the cases alternate within each.
    #[arg(long, default_value_t = 3)]
    rounds: usize,
    /// Seed of the synthetic buffer and of the learners.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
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
        BenchCommand::Sac(a) => bench_sac(a),
    }
}

fn bench_sac(a: &BenchSacArgs) -> Result<()> {
    if a.updates == 0 || a.rounds == 0 || a.threads.contains(&0) {
        bail!("--updates, --rounds and every --threads entry must be at least 1");
    }
    let config = SacConfig {
        hidden: a.hidden.clone(),
        batch_size: a.batch,
        ..SacConfig::sb3()
    };
    config.validate()?;
    let mut cases = Vec::new();
    for e in &a.engines {
        // The config's own names (serde), so the two cannot drift apart.
        let engine: SacEngine = serde_json::from_value(serde_json::Value::String(e.clone()))
            .map_err(|err| anyhow::anyhow!("--engines: {err}"))?;
        for &t in &a.threads {
            cases.push((engine, t));
        }
    }
    let timings = rpsa_agents::bench::time_updates(
        &config, a.obs, a.act, &cases, a.warmup, a.updates, a.rounds, a.seed,
    )?;
    let h = a.hidden.iter().copied().max().unwrap_or(1);
    let gemm = rpsa_agents::bench::gemm_gflops(a.batch, h, h, 200);
    let flops = rpsa_agents::bench::update_flops(a.obs, a.act, &a.hidden, a.batch);
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "obs": a.obs, "act": a.act, "hidden": a.hidden, "batch": a.batch,
                "gflop_per_update": flops / 1e9,
                "gemm_gflops_1_thread": gemm,
                "timings": timings,
            })
        );
        return Ok(());
    }
    println!(
        "one update: {:.3} GFLOP; single-thread gemm [{}, {h}]·[{h}, {h}]: {gemm:.1} GFLOP/s",
        flops / 1e9,
        a.batch
    );
    println!(
        "{:<7} {:>7} {:>10} {:>10} {:>9} {:>9}",
        "engine", "threads", "ms/update", "updates/s", "GFLOP/s", "of gemm"
    );
    for t in &timings {
        println!(
            "{:<7} {:>7} {:>10.3} {:>10.1} {:>9.1} {:>8.0}%",
            serde_json::to_value(t.engine)?.as_str().unwrap_or("?"),
            t.threads,
            t.ms_per_update,
            1e3 / t.ms_per_update,
            t.gflops,
            100.0 * t.gflops / gemm
        );
    }
    Ok(())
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

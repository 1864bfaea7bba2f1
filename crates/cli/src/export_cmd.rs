//! `rpsa export`: a run's policy out of the program, as safetensors or ONNX.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use rpsa_agents::export;
use rpsa_erl::Trainer;

#[derive(Args)]
pub struct ExportArgs {
    /// Run directory written by `rpsa train`
    pub dir: PathBuf,
    /// The policy: `reported` (the one the run's last evaluation chose),
    /// `es_mean` (the ES mean), or the learner's actor by its name (sac, td3)
    #[arg(long, default_value = "reported", value_parser = ["reported", "es_mean", "sac", "td3"])]
    pub policy: String,
    /// File format: safetensors (the tensors in PyTorch's layout, with the
    /// policy's description in the metadata) or onnx (a model from `obs` to
    /// `action`, float32)
    #[arg(long, default_value = "safetensors", value_parser = export::FORMATS)]
    pub format: String,
    /// Where to write it [default: DIR/policy_<name>.<format>]
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: &ExportArgs) -> Result<()> {
    let trainer =
        Trainer::resume(&args.dir).with_context(|| format!("loading {}", args.dir.display()))?;
    let wanted = (args.policy != "reported").then_some(args.policy.as_str());
    let (name, policy) = trainer.policy(wanted)?;
    let cfg = trainer.config();
    let extra = trainer.policy_description(&name);
    let bytes = export::encode(&policy, &args.format, &extra)?;
    // The format's name is its file extension.
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.dir.join(format!("policy_{name}.{}", args.format)));
    rpsa_core::fsio::atomic_write(&out, &bytes)
        .with_context(|| format!("writing {}", out.display()))?;
    let l = policy.layout();
    println!(
        "wrote {} ({} policy of {} {} at {} steps: obs {} -> {:?} -> action {}, {} bytes)",
        out.display(),
        name,
        cfg.algo.name(),
        cfg.env,
        trainer.total_steps(),
        l.obs_dim,
        l.hidden,
        l.act_dim,
        bytes.len()
    );
    Ok(())
}

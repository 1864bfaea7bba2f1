//! `rpsa plot DIR...`: Figure 2 (evaluation return against environment steps,
//! mean and band over seeds per algorithm, one panel per task).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use rpsa_results::{
    Band, Policy, build_curves, keep_algos, keep_envs, load_runs_metric, load_runs_with_references,
    parse_reference, plot,
};

#[derive(Args)]
pub struct PlotArgs {
    /// Directories holding run directories (searched recursively)
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder (default: the first DIR)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Band around the mean: `std` (± 1 sample std over seeds) or `ci95` (bootstrap 95% CI of the mean)
    #[arg(long, default_value = "std")]
    pub band: String,
    /// Also use runs that have not reached their step budget
    #[arg(long)]
    pub include_partial: bool,
    /// Cut every run at STEPS environment steps (its evaluations up to STEPS;
    /// it counts as finished once it reached STEPS): a common budget for
    /// runs of a breadth-first grid (`rpsa experiment --until`)
    #[arg(long, value_name = "STEPS")]
    pub steps: Option<u64>,
    /// Which policy's test returns: `reported` (eval/return: for a hybrid the
    /// policy chosen on held-out selection episodes), `es_mean` or `sac`
    /// (runs without that policy are left out)
    #[arg(long, default_value = "reported")]
    pub policy: String,
    /// Plot a per-generation key of metrics.jsonl instead of the evaluation
    /// return, e.g. `es/lambda` or `es/sigma` (RPSA's population size and the
    /// step size, mean and band over seeds per algorithm); written to
    /// OUT/metric_<key>/
    #[arg(long, value_name = "KEY")]
    pub metric: Option<String>,
    /// A reference row, LABEL=DIR (repeatable): the runs under DIR drawn as
    /// the algorithm LABEL beside the grid's (e.g.
    /// `sac-sb3=results/paper_grid/sac_sb3_runs`)
    #[arg(long, value_name = "LABEL=DIR")]
    pub reference: Vec<String>,
    /// Only these algorithms (comma-separated, e.g. `rpsa-rl,r1es-rl`;
    /// reference labels count as algorithms); default: all
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    pub algos: Vec<String>,
    /// Only these tasks (comma-separated, e.g. `Hopper-v5,Walker2d-v5`); default: all
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    pub envs: Vec<String>,
}

pub fn run(args: &PlotArgs) -> Result<()> {
    let band = Band::parse(&args.band)?;
    let policy = Policy::parse(&args.policy)?;
    let references = args
        .reference
        .iter()
        .map(|s| parse_reference(s))
        .collect::<Result<Vec<_>, _>>()?;
    let (mut runs, dropped) = match &args.metric {
        Some(_) if !references.is_empty() => {
            anyhow::bail!("--reference draws evaluation returns; it does not go with --metric")
        }
        Some(key) => {
            eprintln!("showing {key} from metrics.jsonl");
            load_runs_metric(&args.dirs, args.include_partial, args.steps, key)?
        }
        None => {
            eprintln!("showing {}", policy.describe());
            load_runs_with_references(
                &args.dirs,
                &references,
                args.include_partial,
                args.steps,
                policy,
            )?
        }
    };
    let mut dropped = dropped;
    if !args.envs.is_empty() {
        dropped.retain(|d| args.envs.contains(&d.env));
    }
    for d in &dropped {
        eprintln!(
            "skipping unfinished run {} (use --include-partial to plot it)",
            d.dir.display()
        );
    }
    keep_algos(&mut runs, &args.algos)?;
    keep_envs(&mut runs, &args.envs)?;
    let envs = build_curves(&runs, band)?;
    let mut out = args.out.clone().unwrap_or_else(|| args.dirs[0].clone());
    if policy != Policy::Reported {
        // Not the reported policy: its own folder, so that it never stands
        // in for the reported figures.
        out = out.join(format!("policy_{}", args.policy));
    }
    let written = match &args.metric {
        Some(key) => {
            let stem: String = key
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                .collect();
            plot::figure_of(&envs, band, &out.join(format!("metric_{stem}")), key)?
        }
        None => plot::figure2(&envs, band, &out)?,
    };
    for p in written {
        println!("wrote {}", p.display());
    }
    Ok(())
}

//! `rpsa report DIR...`: final and area-under-curve return per algorithm and
//! task (mean ± std and bootstrap 95% CI over seeds), the tests of the
//! paper's two claims with a verdict per task, and further comparisons;
//! Markdown and CSV.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use rpsa_results::{
    Band, Policy, build_curves, keep_algos, keep_envs, load_runs_with_references, parse_reference,
    report::Report,
};

#[derive(Args)]
pub struct ReportArgs {
    /// Directories holding run directories (searched recursively)
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder for report.md, report.csv and tests.csv (default: the first DIR)
    #[arg(long)]
    pub out: Option<PathBuf>,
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
    /// A reference row, LABEL=DIR (repeatable): the runs under DIR shown as
    /// the algorithm LABEL beside the grid's, and RPSA-RL and SAC tested
    /// against it (e.g. `sac-sb3=results/paper_grid/sac_sb3_runs`)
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

pub fn run(args: &ReportArgs) -> Result<()> {
    let policy = Policy::parse(&args.policy)?;
    let references = args
        .reference
        .iter()
        .map(|s| parse_reference(s))
        .collect::<Result<Vec<_>, _>>()?;
    eprintln!("showing {}", policy.describe());
    let (mut runs, dropped) = load_runs_with_references(
        &args.dirs,
        &references,
        args.include_partial,
        args.steps,
        policy,
    )?;
    let mut dropped = dropped;
    if !args.envs.is_empty() {
        dropped.retain(|d| args.envs.contains(&d.env));
    }
    for d in &dropped {
        eprintln!(
            "skipping unfinished run {} (use --include-partial to include it)",
            d.dir.display()
        );
    }
    keep_algos(&mut runs, &args.algos)?;
    keep_envs(&mut runs, &args.envs)?;
    let envs = build_curves(&runs, Band::Std)?;
    let rep = Report::new(&envs, &args.dirs, &references);
    let mut out = args.out.clone().unwrap_or_else(|| args.dirs[0].clone());
    if policy != Policy::Reported {
        // Not the reported policy: its own folder, so that it never stands
        // in for the reported figures.
        out = out.join(format!("policy_{}", args.policy));
    }
    println!("Test returns of {}.\n", policy.describe());
    print!("{}", rep.markdown());
    for p in rep.write(&out)? {
        println!("wrote {}", p.display());
    }
    Ok(())
}

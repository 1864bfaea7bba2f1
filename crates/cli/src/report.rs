//! `rpsa report DIR...`: final and area-under-curve return per algorithm and
//! task, mean ± std over seeds, Welch's t-test against SAC; Markdown and CSV.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use rpsa_results::{Band, Policy, build_curves, load_runs_of, report};

#[derive(Args)]
pub struct ReportArgs {
    /// Directories holding run directories (searched recursively)
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder for report.md and report.csv (default: the first DIR)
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
}

pub fn run(args: &ReportArgs) -> Result<()> {
    let policy = Policy::parse(&args.policy)?;
    eprintln!("showing {}", policy.describe());
    let (runs, dropped) = load_runs_of(&args.dirs, args.include_partial, args.steps, policy)?;
    for d in &dropped {
        eprintln!(
            "skipping unfinished run {} (use --include-partial to include it)",
            d.dir.display()
        );
    }
    let envs = build_curves(&runs, Band::Std)?;
    let rows = report::rows(&envs);
    let mut out = args.out.clone().unwrap_or_else(|| args.dirs[0].clone());
    if policy != Policy::Reported {
        // Not the reported policy: its own folder, so that it never stands
        // in for the reported figures.
        out = out.join(format!("policy_{}", args.policy));
    }
    println!("Test returns of {}.\n", policy.describe());
    print!("{}", report::markdown(&rows, &args.dirs));
    for p in report::write(&rows, &args.dirs, &out)? {
        println!("wrote {}", p.display());
    }
    Ok(())
}

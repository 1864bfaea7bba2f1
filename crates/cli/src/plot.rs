//! `rpsa plot DIR...`: Figure 2 (evaluation return against environment steps,
//! mean and band over seeds per algorithm, one panel per task).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use rpsa_results::{Band, build_curves, load_runs_at, plot};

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
}

pub fn run(args: &PlotArgs) -> Result<()> {
    let band = Band::parse(&args.band)?;
    let (runs, dropped) = load_runs_at(&args.dirs, args.include_partial, args.steps)?;
    for d in &dropped {
        eprintln!(
            "skipping unfinished run {} (use --include-partial to plot it)",
            d.dir.display()
        );
    }
    let envs = build_curves(&runs, band)?;
    let out = args.out.clone().unwrap_or_else(|| args.dirs[0].clone());
    for p in plot::figure2(&envs, band, &out)? {
        println!("wrote {}", p.display());
    }
    Ok(())
}

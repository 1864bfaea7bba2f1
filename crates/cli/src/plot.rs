//! `rpsa plot DIR...`: Figure 2 (evaluation return against environment steps,
//! mean and band over seeds per algorithm, one panel per task).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use rpsa_results::{Band, build_curves, load_runs, plot};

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
}

pub fn run(args: &PlotArgs) -> Result<()> {
    let band = Band::parse(&args.band)?;
    let (runs, dropped) = load_runs(&args.dirs, args.include_partial)?;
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

//! `rpsa report DIR...`: final and area-under-curve return per algorithm and
//! task, mean ± std over seeds, Welch's t-test against SAC; Markdown and CSV.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use rpsa_results::{Band, build_curves, load_runs, report};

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
}

pub fn run(args: &ReportArgs) -> Result<()> {
    let (runs, dropped) = load_runs(&args.dirs, args.include_partial)?;
    for d in &dropped {
        eprintln!(
            "skipping unfinished run {} (use --include-partial to include it)",
            d.dir.display()
        );
    }
    let envs = build_curves(&runs, Band::Std)?;
    let rows = report::rows(&envs);
    let out = args.out.clone().unwrap_or_else(|| args.dirs[0].clone());
    print!("{}", report::markdown(&rows, &args.dirs));
    for p in report::write(&rows, &args.dirs, &out)? {
        println!("wrote {}", p.display());
    }
    Ok(())
}

//! `rpsa plot DIR...`: Figure 2 (evaluation return against environment steps,
//! mean and band over seeds per algorithm, one panel per task).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use rpsa_results::{Band, build_curves, plot};

use crate::selection::{RunSelection, Shown};

#[derive(Args)]
pub struct PlotArgs {
    #[command(flatten)]
    pub select: RunSelection,
    /// Output folder (default: the first DIR)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Band around the mean: `std` (± 1 sample std over seeds) or `ci95` (bootstrap 95% CI of the mean)
    #[arg(long, default_value = "std")]
    pub band: String,
    /// Plot a per-generation key of metrics.jsonl instead of the evaluation
    /// return, e.g. `es/lambda` or `es/sigma` (RPSA's population size and the
    /// step size, mean and band over seeds per algorithm); written to
    /// OUT/metric_<key>/
    #[arg(long, value_name = "KEY")]
    pub metric: Option<String>,
}

pub fn run(args: &PlotArgs) -> Result<()> {
    let band = Band::parse(&args.band)?;
    let shown = match &args.metric {
        Some(key) => Shown::Metric(key),
        None => Shown::Returns,
    };
    let selected = args.select.load(shown, "plot it")?;
    let envs = build_curves(&selected.runs, band)?;
    let out = args.select.out_dir(args.out.as_deref(), selected.policy);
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

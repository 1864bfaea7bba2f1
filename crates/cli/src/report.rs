//! `rpsa report DIR...`: final and area-under-curve return per algorithm and
//! task (mean ± std and bootstrap 95% CI over seeds), the tests of the
//! paper's two claims with a verdict per task, and further comparisons;
//! with `--policy es_mean`, RPSA's primary test (the paired ES-mean
//! difference, RPSA-RL − R1-ES-RL, same seed); Markdown and CSV.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use rpsa_results::{Band, build_curves_from, provenance, report::Report};

use crate::selection::{RunSelection, Shown};

#[derive(Args)]
pub struct ReportArgs {
    #[command(flatten)]
    pub select: RunSelection,
    /// Output folder for report.md, report.csv, tests.csv and aggregates.csv, and with
    /// `--policy es_mean` paired.csv and paired_aggregates.csv (default: the first DIR)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Start the AUC range of every task at STEPS (where its runs' first
    /// evaluations are earlier): the mean return over a later part of
    /// training, e.g. after a learner's random-action steps; it must be below
    /// the budget
    #[arg(long, value_name = "STEPS")]
    pub auc_from: Option<u64>,
}

pub fn run(args: &ReportArgs) -> Result<()> {
    let selected = args.select.load(Shown::Returns, "include it")?;
    let envs = build_curves_from(&selected.runs, Band::Std, args.auc_from)?;
    let rep = Report::new(&envs, &args.select.dirs, &selected.references)
        .with_machines(provenance::machines(&selected.runs)?)
        .with_primary_test(selected.policy)?;
    let out = args.select.out_dir(args.out.as_deref(), selected.policy);
    println!("Test returns of {}.\n", selected.policy.describe());
    print!("{}", rep.markdown());
    for p in rep.write(&out)? {
        println!("wrote {}", p.display());
    }
    Ok(())
}

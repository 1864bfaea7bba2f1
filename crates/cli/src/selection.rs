//! Which runs `rpsa plot` and `rpsa report` read: the arguments the two
//! commands share, and the one way they load, filter and place their output.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;
use rpsa_results::{
    Policy, RunData, keep_algos, keep_envs, load_runs_metric, load_runs_with_references,
    parse_reference,
    run::{EVAL_FILE, METRICS_FILE, cut_last_line},
};

#[derive(Args)]
pub struct RunSelection {
    /// Directories holding run directories (searched recursively)
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Also use runs that have not reached their step budget
    #[arg(long)]
    pub include_partial: bool,
    /// Cut every run at STEPS environment steps (its evaluations up to STEPS;
    /// it counts as finished once it reached STEPS): a common budget for
    /// runs of a breadth-first grid (`rpsa experiment --until`)
    #[arg(long, value_name = "STEPS")]
    pub steps: Option<u64>,
    /// Which policy's test returns: `reported` (eval/return: for a hybrid the
    /// policy chosen on held-out selection episodes), `es_mean`, `sac` or `td3`
    /// (runs without that policy are left out)
    #[arg(long, default_value = "reported")]
    pub policy: String,
    /// A reference row, LABEL=DIR (repeatable): the runs under DIR shown as
    /// the algorithm LABEL beside the grid's (e.g.
    /// `sac-sb3=results/paper_grid/sac_sb3_runs`); `rpsa report` also tests
    /// RPSA-RL, SAC, TD3, RPSA-TD3 and CEM-RL against it, where they have runs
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

/// What a [`RunSelection`] loads: either the evaluation returns of one
/// policy, or a per-generation key of `metrics.jsonl`.
pub enum Shown<'a> {
    Returns,
    Metric(&'a str),
}

/// The loaded runs, with what the command needs to label and place them.
pub struct Selected {
    pub runs: Vec<RunData>,
    pub policy: Policy,
    pub references: Vec<(String, PathBuf)>,
}

impl RunSelection {
    /// Loads the runs under `dirs` (and the reference rows), keeps the asked
    /// algorithms and tasks, and says on stderr what is shown and which
    /// unfinished runs of the selection were skipped (`verb`: "plot it",
    /// "include it").
    pub fn load(&self, shown: Shown<'_>, verb: &str) -> Result<Selected> {
        let policy = Policy::parse(&self.policy)?;
        let references = self
            .reference
            .iter()
            .map(|s| parse_reference(s))
            .collect::<Result<Vec<_>, _>>()?;
        let (mut runs, mut dropped) = match shown {
            Shown::Metric(_) if !references.is_empty() => {
                anyhow::bail!("--reference draws evaluation returns; it does not go with --metric")
            }
            Shown::Metric(key) => {
                eprintln!("showing {key} from metrics.jsonl");
                load_runs_metric(&self.dirs, self.include_partial, self.steps, key)?
            }
            Shown::Returns => {
                eprintln!("showing {}", policy.describe());
                load_runs_with_references(
                    &self.dirs,
                    &references,
                    self.include_partial,
                    self.steps,
                    policy,
                )?
            }
        };
        // Only the unfinished runs the selection would have shown are worth
        // a line.
        dropped.retain(|d| {
            (self.envs.is_empty() || self.envs.contains(&d.env))
                && (self.algos.is_empty() || self.algos.contains(&d.algo))
        });
        for d in &dropped {
            // Say why: --include-partial brings back an unfinished run, not
            // one with no evaluation to show.
            if d.evals.is_empty() {
                let upto = self
                    .steps
                    .map(|s| format!(" at or before step {s}"))
                    .unwrap_or_default();
                eprintln!(
                    "skipping run {}: it has no evaluation{upto} in its eval.jsonl",
                    d.dir.display()
                );
            } else {
                eprintln!(
                    "skipping unfinished run {} (use --include-partial to {verb})",
                    d.dir.display()
                );
            }
        }
        keep_algos(&mut runs, &self.algos)?;
        keep_envs(&mut runs, &self.envs)?;
        // A cut last line (a live run writing it, a full disk, a killed
        // process) is left out; say whose and what its group keeps.
        let file = match shown {
            Shown::Metric(_) => METRICS_FILE,
            Shown::Returns => EVAL_FILE,
        };
        for r in runs.iter().chain(&dropped) {
            let path = r.dir.join(file);
            if let Some(line) = cut_last_line(&path)? {
                let seeds = runs
                    .iter()
                    .filter(|k| k.env == r.env && k.algo == r.algo)
                    .count();
                eprintln!(
                    "warning: {} ends in a cut line {line} (no newline): it is left out and the \
                     complete lines before it are used; {} on {} keeps {seeds} seed(s)",
                    path.display(),
                    r.algo,
                    r.env
                );
            }
        }
        if runs.is_empty() {
            // No table or figure is written empty.
            anyhow::bail!(
                "no run to {verb} under {} ({} skipped, see above)",
                self.dirs
                    .iter()
                    .map(|d| d.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
                dropped.len()
            );
        }
        Ok(Selected {
            runs,
            policy,
            references,
        })
    }

    /// The output folder: `out`, else the first of `dirs`; for a policy other
    /// than the reported one its own `policy_<name>/` below, so that it never
    /// stands in for the reported figures and tables.
    pub fn out_dir(&self, out: Option<&Path>, policy: Policy) -> PathBuf {
        let base = out.map_or_else(|| self.dirs[0].clone(), Path::to_path_buf);
        if policy == Policy::Reported {
            base
        } else {
            base.join(format!("policy_{}", self.policy))
        }
    }
}

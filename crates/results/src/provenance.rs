//! Where a grid's runs were computed. A run's `meta.json` names the machine
//! it was made on (`machine`: instruction set and CPU) and each move to a
//! machine of another instruction set (`isa_changes`). A SAC-using run is the
//! same bits on every machine of one instruction set but not across AVX2 and
//! AVX-512, so a report says which machines its tasks' runs came from.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::run::RunData;
use rpsa_core::RunDir;

use crate::{ENV_ORDER, Result, order_key};

/// What the runs of one task were computed on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TaskMachines {
    pub env: String,
    /// `(label, runs)`: `isa (cpu)`, or `not recorded` for runs whose
    /// `meta.json` predates the record; most runs first.
    pub counts: Vec<(String, usize)>,
    /// The runs that moved between instruction sets part-way.
    pub moved: Vec<PathBuf>,
}

const NOT_RECORDED: &str = "not recorded";

/// The machine label of one run and whether it moved; a missing `meta.json`
/// is "not recorded", one that is not JSON an error naming it.
fn machine_of(dir: &Path) -> Result<(String, bool)> {
    let Some(meta) = RunDir::new(dir).read_meta()? else {
        return Ok((NOT_RECORDED.into(), false));
    };
    let label = match (
        meta.pointer("/machine/isa").and_then(Value::as_str),
        meta.pointer("/machine/cpu").and_then(Value::as_str),
    ) {
        (Some(isa), Some(cpu)) => format!("{isa} ({cpu})"),
        (Some(isa), None) => isa.to_string(),
        _ => NOT_RECORDED.into(),
    };
    let moved = meta
        .get("isa_changes")
        .and_then(Value::as_array)
        .is_some_and(|a| !a.is_empty());
    Ok((label, moved))
}

/// The machines behind `runs`, per task (in the paper's task order).
pub fn machines(runs: &[RunData]) -> Result<Vec<TaskMachines>> {
    let mut tasks: Vec<TaskMachines> = Vec::new();
    for r in runs {
        let (label, moved) = machine_of(&r.dir)?;
        let i = match tasks.iter().position(|t| t.env == r.env) {
            Some(i) => i,
            None => {
                tasks.push(TaskMachines {
                    env: r.env.clone(),
                    counts: Vec::new(),
                    moved: Vec::new(),
                });
                tasks.len() - 1
            }
        };
        let t = &mut tasks[i];
        match t.counts.iter_mut().find(|(l, _)| *l == label) {
            Some((_, n)) => *n += 1,
            None => t.counts.push((label, 1)),
        }
        if moved {
            t.moved.push(r.dir.clone());
        }
    }
    for t in &mut tasks {
        t.counts
            .sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
        t.moved.sort();
    }
    tasks.sort_by_key(|t| order_key(ENV_ORDER, &t.env));
    Ok(tasks)
}

/// The Markdown section of a report.
pub fn markdown(tasks: &[TaskMachines]) -> String {
    let mut s = String::from(
        "## Machines\n\n| task | runs by machine (instruction set, CPU) | moved part-way |\n|---|---|---|\n",
    );
    for t in tasks {
        let counts: Vec<String> = t.counts.iter().map(|(l, n)| format!("{l}: {n}")).collect();
        let moved = if t.moved.is_empty() {
            "none".to_string()
        } else {
            t.moved
                .iter()
                .map(|p| format!("`{}`", p.display()))
                .collect::<Vec<_>>()
                .join(", ")
        };
        s.push_str(&format!(
            "| {} | {} | {moved} |\n",
            t.env,
            counts.join("; ")
        ));
    }
    s.push_str(
        "\nFrom each run's `meta.json`. A SAC-using run is the same bits on every machine of one \
         instruction set, not across AVX2 and AVX-512; *not recorded*: a run made before \
         `meta.json` named its machine.\n",
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_in(dir: &Path, env: &str, meta: Option<&str>) -> RunData {
        std::fs::create_dir_all(dir).unwrap();
        if let Some(m) = meta {
            std::fs::write(dir.join("meta.json"), m).unwrap();
        }
        RunData {
            dir: dir.to_path_buf(),
            algo: "sac".into(),
            env: env.into(),
            seed: 0,
            steps: 1,
            evals: Vec::new(),
        }
    }

    #[test]
    fn counts_machines_per_task_and_lists_the_runs_that_moved() {
        let tmp = tempfile::tempdir().unwrap();
        let epyc = r#"{"machine": {"isa": "avx2", "cpu": "AMD EPYC"}}"#;
        let moved = r#"{"machine": {"isa": "avx512", "cpu": "Xeon"},
            "isa_changes": [{"step": 10, "from": "avx512", "to": "avx2"}]}"#;
        let runs = vec![
            run_in(&tmp.path().join("a"), "Walker2d-v5", Some(epyc)),
            run_in(&tmp.path().join("b"), "Hopper-v5", Some(epyc)),
            run_in(&tmp.path().join("c"), "Hopper-v5", Some(r#"{"seed": 1}"#)),
            run_in(&tmp.path().join("d"), "Hopper-v5", None),
            run_in(&tmp.path().join("e"), "Hopper-v5", Some(moved)),
            run_in(&tmp.path().join("f"), "Hopper-v5", Some(epyc)),
        ];
        let m = machines(&runs).unwrap();
        assert_eq!(m.len(), 2);
        assert_eq!(m[0].env, "Hopper-v5", "the paper's task order");
        assert_eq!(
            m[0].counts,
            vec![
                ("avx2 (AMD EPYC)".to_string(), 2),
                ("not recorded".to_string(), 2),
                ("avx512 (Xeon)".to_string(), 1)
            ]
        );
        assert_eq!(m[0].moved, vec![tmp.path().join("e")]);
        assert_eq!(m[1].counts, vec![("avx2 (AMD EPYC)".to_string(), 1)]);
        let md = markdown(&m);
        assert!(
            md.contains("| Hopper-v5 | avx2 (AMD EPYC): 2; not recorded: 2; avx512 (Xeon): 1 |"),
            "{md}"
        );
        assert!(
            md.contains("| Walker2d-v5 | avx2 (AMD EPYC): 1 | none |"),
            "{md}"
        );
    }

    #[test]
    fn a_meta_that_is_not_json_is_an_error_naming_it() {
        let tmp = tempfile::tempdir().unwrap();
        let runs = vec![run_in(&tmp.path().join("x"), "Hopper-v5", Some("{ nope"))];
        let e = machines(&runs).unwrap_err().to_string();
        assert!(e.contains("meta.json") && e.contains("not JSON"), "{e}");
    }
}

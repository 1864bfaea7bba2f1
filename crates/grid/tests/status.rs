//! Classifying the runs of a grid from hand-written run directories.

use std::path::Path;

use rpsa_grid::{ExperimentSpec, LOCK_FILE, RunState};

/// A run directory of `sac` on Pendulum-v1 whose metrics, evaluations and
/// timing lines are at `steps_seen` (timing: 50 steps per second).
fn write_run(dir: &Path, seed: u64, steps: u64, steps_seen: &[u64], checkpoint: bool) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(
        dir.join("config.toml"),
        format!("algo = \"sac\"\nenv = \"Pendulum-v1\"\nsteps = {steps}\nseed = {seed}\n"),
    )
    .unwrap();
    let lines =
        |f: &dyn Fn(u64) -> String| -> String { steps_seen.iter().map(|&s| f(s) + "\n").collect() };
    let eval = lines(&|s| format!("{{\"step\":{s},\"grid_step\":{s},\"eval/return\":1.0}}"));
    let metrics = lines(&|s| format!("{{\"step\":{s}}}"));
    let timing = lines(&|s| format!("{{\"step\":{s},\"time/wall_s\":{}}}", s as f64 / 50.0));
    std::fs::write(dir.join("eval.jsonl"), eval).unwrap();
    std::fs::write(dir.join("metrics.jsonl"), metrics).unwrap();
    std::fs::write(dir.join("timing.jsonl"), timing).unwrap();
    if checkpoint {
        std::fs::write(dir.join("checkpoint.bin"), b"x").unwrap();
    }
}

#[test]
fn experiment_status_classifies_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("grid");
    let spec = ExperimentSpec::parse(&format!(
        "name = \"s\"\nout = {:?}\nalgos = [\"sac\"]\nenvs = [\"Pendulum-v1\"]\nseeds = [0, 1, 2, 3, 4]\nsteps = 300\n",
        out.display().to_string()
    ))
    .unwrap();
    let plan = spec.plan();
    let full = [0, 150, 303];
    // seed0: done. seed1: partial (checkpoint, not at the end). seed2: running (live lock: this process).
    // seed3: stale lock of a dead pid and no checkpoint: left. seed4: nothing: left.
    write_run(&plan[0].dir, 0, 300, &full, true);
    write_run(&plan[1].dir, 1, 300, &full[..2], true);
    write_run(&plan[2].dir, 2, 300, &full[..2], true);
    std::fs::write(
        plan[2].dir.join(LOCK_FILE),
        format!("{}\n", std::process::id()),
    )
    .unwrap();
    write_run(&plan[3].dir, 3, 300, &full[..1], false);
    std::fs::write(plan[3].dir.join(LOCK_FILE), "4294967\n").unwrap();
    let st = rpsa_grid::status(&spec).unwrap();
    let states: Vec<RunState> = st.iter().map(|s| s.state).collect();
    assert_eq!(
        states,
        [
            RunState::Done,
            RunState::Partial,
            RunState::Running,
            RunState::Left,
            RunState::Left
        ]
    );
    assert_eq!(st[1].steps_done, 150);
    assert!((st[1].steps_per_s.unwrap() - 50.0).abs() < 1e-9);
    let table = rpsa_grid::status_table(&spec, &st, 2);
    assert!(
        table.contains("1 done, 0 paused at until = -, 1 running, 1 partial, 2 left")
            && table.contains("estimated"),
        "{table}"
    );
    // A run directory made with another budget is an error that names its config.
    write_run(&plan[4].dir, 4, 999, &full, true);
    let e = rpsa_grid::status(&spec).unwrap_err().to_string();
    assert!(e.contains("config.toml") && e.contains("999"), "{e}");
}

#[test]
fn a_missing_experiment_file_is_named() {
    let e = ExperimentSpec::load(Path::new("/nonexistent/x.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/x.toml"), "{e}");
}

/// A run whose logs reach the budget (or this sitting's `until`) without its
/// checkpoint, say copied to another machine without the multi-GB
/// checkpoints, is not trained again (its logs would be removed); one whose
/// logs stop short of the target is started again from 0.
#[test]
fn logs_without_a_checkpoint_are_kept_when_they_reach_the_target() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("grid");
    let spec_text = |until: &str| {
        format!(
            "name = \"s\"\nout = {:?}\nalgos = [\"sac\"]\nenvs = [\"Pendulum-v1\"]\nseeds = [0, 1, 2]\nsteps = 300\n{until}",
            out.display().to_string()
        )
    };
    let spec = ExperimentSpec::parse(&spec_text("")).unwrap();
    let plan = spec.plan();
    // seed0: finished, no checkpoint. seed1: logs to 200, no checkpoint.
    // seed2: logs to 100 with a checkpoint at 100.
    write_run(&plan[0].dir, 0, 300, &[0, 150, 300], false);
    write_run(&plan[1].dir, 1, 300, &[0, 100, 200], false);
    write_run(&plan[2].dir, 2, 300, &[0, 100], true);
    let states = |spec: &ExperimentSpec| -> Vec<RunState> {
        rpsa_grid::status(spec)
            .unwrap()
            .iter()
            .map(|s| s.state)
            .collect()
    };
    assert_eq!(
        states(&spec),
        [RunState::Done, RunState::Left, RunState::Partial]
    );
    let at_200 = ExperimentSpec::parse(&spec_text("until = 200\n")).unwrap();
    assert_eq!(
        states(&at_200),
        [RunState::Done, RunState::Paused, RunState::Partial]
    );
    let at_250 = ExperimentSpec::parse(&spec_text("until = 250\n")).unwrap();
    assert_eq!(
        states(&at_250),
        [RunState::Done, RunState::Left, RunState::Partial]
    );
    // Metrics at the target but the evaluation short of it is not finished.
    std::fs::write(
        plan[0].dir.join("eval.jsonl"),
        "{\"step\":150,\"grid_step\":150,\"eval/return\":1.0}\n",
    )
    .unwrap();
    assert_eq!(states(&spec)[0], RunState::Left);
}

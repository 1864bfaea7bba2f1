//! `run_grid` with a stand-in for the `rpsa` binary (a shell script that logs
//! its arguments): which runs are started, resumed, skipped, cleaned, failed.

#![cfg(unix)]

use std::os::unix::fs::PermissionsExt;
use std::path::Path;

use rpsa_grid::{ExperimentSpec, LOCK_FILE, LOG_FILE, RunState};

fn write(p: &Path, text: &str) {
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, text).unwrap();
}

fn run_files(dir: &Path, seed: u64, last_step: u64, checkpoint: bool) {
    write(
        &dir.join("config.toml"),
        &format!("algo = \"sac\"\nenv = \"Pendulum-v1\"\nsteps = 300\nseed = {seed}\n"),
    );
    write(
        &dir.join("metrics.jsonl"),
        &format!("{{\"step\": {last_step}}}\n"),
    );
    write(
        &dir.join("eval.jsonl"),
        &format!("{{\"step\": {last_step}, \"grid_step\": {last_step}, \"eval/return\": 1.0}}\n"),
    );
    if checkpoint {
        write(&dir.join("checkpoint.bin"), "x");
    }
}

/// A stand-in for the `rpsa` binary in `tmp`: appends its arguments to the
/// returned calls file, then runs `body` (shell).
fn stand_in(tmp: &Path, body: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let calls = tmp.join("calls.txt");
    let exe = tmp.join("fake-rpsa");
    write(
        &exe,
        &format!("#!/bin/sh\necho \"$@\" >> {}\n{body}\n", calls.display()),
    );
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    (exe, calls)
}

#[test]
fn starts_resumes_skips_and_reports_failures() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("grid");
    // The stand-in: logs its arguments; `train` with seed 3 fails.
    let (exe, calls) = stand_in(
        tmp.path(),
        "case \"$*\" in *\"--seed 3\"*) exit 7;; esac\nexit 0",
    );
    let spec = ExperimentSpec::parse(&format!(
        "name = \"g\"\nout = {:?}\nalgos = [\"sac\"]\nenvs = [\"Pendulum-v1\"]\nseeds = [0, 1, 2, 3]\nsteps = 300\nparallel = 2\n\
         [overrides]\n\"eval.episodes\" = 2\n",
        out.display().to_string()
    ))
    .unwrap();
    let plan = spec.plan();
    run_files(&plan[0].dir, 0, 303, true); // done
    run_files(&plan[1].dir, 1, 150, true); // partial: resume
    run_files(&plan[2].dir, 2, 100, false); // killed before its first checkpoint: files removed, started again
    let mut lines = Vec::new();
    let o = rpsa_grid::run_grid(&spec, &exe, 2, |l| lines.push(l.to_string())).unwrap();
    assert_eq!(
        (o.skipped_done, o.resumed, o.started, o.finished),
        (1, 1, 2, 2),
        "{lines:?}"
    );
    assert_eq!(o.failed.len(), 1);
    assert!(o.failed[0].0.contains("seed3") && o.failed[0].1.ends_with(LOG_FILE));
    let calls = std::fs::read_to_string(&calls).unwrap();
    assert!(
        calls
            .lines()
            .any(|l| l == format!("resume {} --quiet", plan[1].dir.display())),
        "{calls}"
    );
    let start2 = calls.lines().find(|l| l.contains("--seed 2")).unwrap();
    assert!(
        start2.starts_with("train --algo sac --env Pendulum-v1 --steps 300 --seed 2"),
        "{start2}"
    );
    assert!(
        start2.contains("--threads 1") && start2.contains("--set eval.episodes=2"),
        "{start2}"
    );
    assert!(!calls.contains("--seed 0"), "{calls}");
    // Stale files of seed 2 were removed before it started; no lock file is left behind.
    assert!(!plan[2].dir.join("metrics.jsonl").exists());
    for p in &plan {
        assert!(!p.dir.join(LOCK_FILE).exists());
    }
    // The log of each child starts with its command line.
    let log = std::fs::read_to_string(plan[1].dir.join(LOG_FILE)).unwrap();
    assert!(log.starts_with("$ rpsa resume"), "{log}");
    let st = rpsa_grid::status(&spec).unwrap();
    assert_eq!(st[0].state, RunState::Done);
    assert_eq!(st[1].state, RunState::Partial); // the stand-in trained nothing
}

/// A run this process classified as *left* when it started, but that another
/// process took while this one was busy (its lock names a live process), is
/// skipped, and its files are left alone. (Before, the stale queue started it
/// again, removing the files of a run in progress.)
#[test]
fn a_run_taken_meanwhile_by_another_process_is_not_touched() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("grid");
    let calls = tmp.path().join("calls.txt");
    let spec = ExperimentSpec::parse(&format!(
        "name = \"g\"\nout = {:?}\nalgos = [\"sac\"]\nenvs = [\"Pendulum-v1\"]\nseeds = [0, 1]\nsteps = 300\nparallel = 1\n",
        out.display().to_string()
    ))
    .unwrap();
    let plan = spec.plan();
    let other = &plan[1].dir;
    // The stand-in, while it "trains" seed 0, plays the other process: it
    // takes seed 1 (lock naming the test process, which is alive) and writes
    // that run's files.
    let exe = tmp.path().join("fake-rpsa");
    write(
        &exe,
        &format!(
            "#!/bin/sh\necho \"$@\" >> {calls}\ncase \"$*\" in *\"--seed 0\"*) mkdir -p {o} && echo {pid} > {o}/{lock} && echo '{{\"step\": 50}}' > {o}/metrics.jsonl;; esac\nexit 0\n",
            calls = calls.display(),
            o = other.display(),
            pid = std::process::id(),
            lock = LOCK_FILE,
        ),
    );
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    let mut lines = Vec::new();
    let o = rpsa_grid::run_grid(&spec, &exe, 1, |l| lines.push(l.to_string())).unwrap();
    assert_eq!((o.started, o.skipped_running), (1, 1), "{lines:?}");
    assert!(
        lines.iter().any(|l| l.contains("taken by another process")),
        "{lines:?}"
    );
    let calls = std::fs::read_to_string(&calls).unwrap();
    assert!(!calls.contains("--seed 1"), "{calls}");
    assert!(other.join("metrics.jsonl").exists());
    assert_eq!(
        std::fs::read_to_string(other.join(LOCK_FILE))
            .unwrap()
            .split_whitespace()
            .next(),
        Some(std::process::id().to_string().as_str())
    );
}

/// A lock left by a dead process does not block the run.
#[test]
fn a_dead_process_lock_is_replaced() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("grid");
    let calls = tmp.path().join("calls.txt");
    let spec = ExperimentSpec::parse(&format!(
        "name = \"g\"\nout = {:?}\nalgos = [\"sac\"]\nenvs = [\"Pendulum-v1\"]\nseeds = [0]\nsteps = 300\nparallel = 1\n",
        out.display().to_string()
    ))
    .unwrap();
    let plan = spec.plan();
    // pid_max on Linux is at most 2^22: this pid does not exist.
    write(&plan[0].dir.join(LOCK_FILE), "4194305\n");
    let exe = tmp.path().join("fake-rpsa");
    write(
        &exe,
        &format!("#!/bin/sh\necho \"$@\" >> {}\nexit 0\n", calls.display()),
    );
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    let o = rpsa_grid::run_grid(&spec, &exe, 1, |_| {}).unwrap();
    assert_eq!((o.started, o.finished), (1, 1));
    assert!(
        std::fs::read_to_string(&calls)
            .unwrap()
            .contains("--seed 0")
    );
    assert!(!plan[0].dir.join(LOCK_FILE).exists());
}

/// `until`: a run whose checkpoint is at or past it is *paused* and skipped;
/// a run below it resumes, and a new run starts, both with `--pause-at`.
#[test]
fn until_trains_breadth_first() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("grid");
    let (exe, calls) = stand_in(tmp.path(), "exit 0");
    let spec = ExperimentSpec::parse(&format!(
        "name = \"g\"\nout = {:?}\nalgos = [\"sac\"]\nenvs = [\"Pendulum-v1\"]\nseeds = [0, 1, 2, 3]\nsteps = 300\nuntil = 150\nparallel = 2\n",
        out.display().to_string()
    ))
    .unwrap();
    let plan = spec.plan();
    run_files(&plan[0].dir, 0, 303, true); // done
    run_files(&plan[1].dir, 1, 160, true); // paused at 160 >= 150
    run_files(&plan[2].dir, 2, 100, true); // partial below until: resume to 150
    let st = rpsa_grid::status(&spec).unwrap();
    let states: Vec<RunState> = st.iter().map(|s| s.state).collect();
    assert_eq!(
        states,
        [
            RunState::Done,
            RunState::Paused,
            RunState::Partial,
            RunState::Left
        ]
    );
    let table = rpsa_grid::status_table(&spec, &st, 2);
    assert!(
        table.contains("1 done, 1 paused at until = 150") && table.contains("160/150"),
        "{table}"
    );
    let mut lines = Vec::new();
    let o = rpsa_grid::run_grid(&spec, &exe, 2, |l| lines.push(l.to_string())).unwrap();
    assert_eq!(
        (o.skipped_done, o.skipped_paused, o.resumed, o.started),
        (1, 1, 1, 1),
        "{lines:?}"
    );
    let calls = std::fs::read_to_string(&calls).unwrap();
    assert!(
        calls
            .lines()
            .any(|l| l == format!("resume {} --quiet --pause-at 150", plan[2].dir.display())),
        "{calls}"
    );
    let start3 = calls.lines().find(|l| l.contains("--seed 3")).unwrap();
    assert!(
        start3.contains("--steps 300") && start3.contains("--pause-at 150"),
        "{start3}"
    );
    assert!(
        !calls.contains("--seed 1") && !calls.contains("--seed 0"),
        "{calls}"
    );
}

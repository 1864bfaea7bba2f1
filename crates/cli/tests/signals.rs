//! A real signal (SIGUSR1, as Slurm's `--signal` sends; SIGTERM) stops
//! `rpsa train` and `rpsa experiment` at a safe point with a checkpoint and
//! exit status 75; running the same job again continues bit-exactly.

mod common;

use std::path::Path;
use std::process::Command;

use common::*;

const STOPPED: i32 = 75;

fn train_cmd(out: &Path) -> Command {
    let mut c = Command::new(BIN);
    c.args([
        "train",
        "--algo",
        "rpsa-rl",
        "--env",
        "Pendulum-v1",
        "--quiet",
    ])
    .args(["--steps", "6000", "--seed", "5", "--threads", "2"]);
    for s in SMALL {
        c.args(["--set", s]);
    }
    c.arg("--out").arg(out);
    c
}

#[test]
fn sigusr1_stops_train_with_a_checkpoint_and_resume_continues_bit_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full");
    ok(train_cmd(&full).output().unwrap(), "uninterrupted");
    for sig in ["-USR1", "-TERM"] {
        let cut = tmp.path().join(format!("cut{sig}"));
        let child = spawn_piped(&mut train_cmd(&cut));
        wait_for("two generations", || lines(&cut.join("metrics.jsonl")) >= 2);
        signal(child.id(), sig);
        let (code, _, stderr) = finish(child);
        assert_eq!(code, Some(STOPPED), "{sig}: {stderr}");
        assert!(stderr.contains("stopped on a signal"), "{sig}: {stderr}");
        assert!(cut.join("checkpoint.bin").exists());
        let (partial, whole) = (
            lines(&cut.join("metrics.jsonl")),
            lines(&full.join("metrics.jsonl")),
        );
        assert!(
            partial < whole,
            "{sig}: the run was not cut ({partial} of {whole})"
        );
        let resumed = Command::new(BIN)
            .args(["resume", "--quiet"])
            .arg(&cut)
            .output();
        ok(resumed.unwrap(), "resume");
        same_files(&full, &cut, &format!("{sig}, then resume"));
    }
}

#[test]
fn a_signal_stops_a_grid_at_its_runs_checkpoints_and_the_same_command_continues() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = grid_file(tmp.path(), "whole", 2, 6000, 2);
    ok(
        Command::new(BIN)
            .arg("experiment")
            .arg(&whole)
            .output()
            .unwrap(),
        "whole grid",
    );
    let cut = grid_file(tmp.path(), "cut", 2, 6000, 2);
    let child = spawn_piped(Command::new(BIN).arg("experiment").arg(&cut));
    let first = tmp.path().join("cut/Pendulum-v1/r1es/seed0");
    wait_for("a generation", || lines(&first.join("metrics.jsonl")) >= 1);
    signal(child.id(), "-USR1");
    let (code, stdout, stderr) = finish(child);
    let text = format!("{stdout}{stderr}");
    assert_eq!(code, Some(STOPPED), "{text}");
    assert!(text.contains("stop requested"), "{text}");
    assert!(!text.contains("FAILED"), "{text}");
    ok(
        Command::new(BIN)
            .arg("experiment")
            .arg(&cut)
            .output()
            .unwrap(),
        "again",
    );
    for (a, b) in grid_runs(&tmp.path().join("whole"), 2)
        .iter()
        .zip(grid_runs(&tmp.path().join("cut"), 2))
    {
        same_files(a, &b, &b.display().to_string());
    }
}

/// A stop asked for the moment a grid starts a run, before the run has its
/// handlers in place, stops it with a checkpoint (it starts with the stop
/// signals blocked and unblocks them once it can act on them) instead of
/// killing it by SIGUSR1's default action.
#[test]
fn a_stop_sent_as_the_grid_starts_a_run_waits_for_its_handlers() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let log = tmp.path().join("train.log");
    // The arguments of the other tests' run, started the way the grid starts one.
    let args: Vec<String> = train_cmd(&out)
        .get_args()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    let mut child =
        rpsa_grid::spawn_child(Path::new(BIN), &args, &log, std::process::id()).unwrap();
    rpsa_grid::ask_to_stop(child.id());
    let code = wait_exit(&mut child);
    let text = std::fs::read_to_string(&log).unwrap();
    assert_eq!(code, Some(STOPPED), "{text}");
    assert!(out.join("checkpoint.bin").exists(), "{text}");
}

//! `rpsa train` and `rpsa resume` lock their run directory: a second resume
//! of a run in progress stops with an error naming the holder; a lock left
//! by a dead process is taken over.

#![cfg(target_os = "linux")]

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_rpsa");
const LOCK: &str = "run.lock";
/// pid_max on Linux is at most 2^22: this pid does not exist.
const DEAD_PID: &str = "4194305";

/// A long SAC run on Pendulum paused at its first checkpoint (400 steps).
fn paused_run(dir: &Path) {
    let mut c = Command::new(BIN);
    c.args([
        "train",
        "--algo",
        "sac",
        "--env",
        "Pendulum-v1",
        "--steps",
        "10000000",
        "--quiet",
        "--pause-at",
        "400",
    ]);
    for s in [
        "sac.hidden=[8, 8]",
        "sac.batch_size=16",
        "sac.learning_starts=100",
        "checkpoint_every_steps=200",
        "eval.every_steps=5000000",
        "eval.episodes=1",
        "threads=1",
    ] {
        c.args(["--set", s]);
    }
    let o = c.arg("--out").arg(dir).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!dir.join(LOCK).exists(), "train left its lock behind");
}

fn resume(dir: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.arg("resume").arg(dir).arg("--quiet").args(extra);
    c
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_second_resume_of_a_run_in_progress_fails_naming_the_holder() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    paused_run(&dir);
    let mut first = resume(&dir, &[]).spawn().unwrap();
    let pid = first.id().to_string();
    let start = Instant::now();
    let lock_names_first = || {
        std::fs::read_to_string(dir.join(LOCK))
            .is_ok_and(|t| t.split_whitespace().next() == Some(pid.as_str()))
    };
    while !lock_names_first() && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(lock_names_first(), "the first resume never took the lock");
    let second = resume(&dir, &[]).output().unwrap();
    let still_running = first.try_wait().unwrap().is_none();
    first.kill().unwrap();
    first.wait().unwrap();
    assert!(
        still_running,
        "the first resume ended before the second tried"
    );
    assert!(!second.status.success(), "the second resume ran too");
    let e = stderr(&second);
    assert!(
        e.contains(&format!("in use by process {pid}")) && e.contains(&dir.display().to_string()),
        "{e}"
    );
}

#[test]
fn a_dead_process_lock_is_taken_over_and_a_live_one_refuses_train() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    paused_run(&dir);
    std::fs::write(dir.join(LOCK), format!("{DEAD_PID}\n")).unwrap();
    let o = resume(&dir, &["--pause-at", "600"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!dir.join(LOCK).exists(), "resume left its lock behind");

    // `rpsa train` into a directory a live process (init, pid 1) holds.
    let other = tmp.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join(LOCK), "1\n").unwrap();
    let o = Command::new(BIN)
        .args([
            "train", "--algo", "r1es", "--steps", "100", "--quiet", "--out",
        ])
        .arg(&other)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("in use by process 1"), "{}", stderr(&o));
    assert!(
        !other.join("config.toml").exists(),
        "train wrote into a locked run"
    );
}

/// A lock holding garbage (older than the grace period) or naming a live
/// process that is not an rpsa one (a `sleep`) is taken over by `rpsa
/// resume`, which says so on stderr and goes on.
#[test]
fn a_garbage_lock_or_one_naming_another_program_is_taken_over_and_said() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    paused_run(&dir);
    let garbage = dir.join(LOCK);
    std::fs::write(&garbage, "\u{0}\u{1}not a lock\n").unwrap();
    let old = std::time::SystemTime::now() - Duration::from_secs(3600);
    std::fs::File::options()
        .write(true)
        .open(&garbage)
        .unwrap()
        .set_modified(old)
        .unwrap();
    let o = resume(&dir, &["--pause-at", "600"]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("took over") && stderr(&o).contains("named no process"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.join(LOCK).exists(), "resume left its lock behind");

    let mut sleep = Command::new("sleep").arg("60").spawn().unwrap();
    std::fs::write(dir.join(LOCK), format!("{}\n", sleep.id())).unwrap();
    let o = resume(&dir, &["--pause-at", "800"]).output().unwrap();
    let _ = sleep.kill();
    let _ = sleep.wait();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("took over") && stderr(&o).contains(&format!("process {}", sleep.id())),
        "{}",
        stderr(&o)
    );
}

//! A real signal (SIGUSR1, as Slurm's `--signal` sends; SIGTERM) stops
//! `rpsa train` and `rpsa experiment` at a safe point with a checkpoint and
//! exit status 75; running the same job again continues bit-exactly.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_rpsa");
const STOPPED: i32 = 75;

fn train_cmd(out: &Path) -> Command {
    let mut c = Command::new(BIN);
    c.args([
        "train",
        "--algo",
        "rpsa-rl",
        "--env",
        "Pendulum-v1",
        "--steps",
        "6000",
        "--seed",
        "5",
        "--quiet",
    ]);
    for s in [
        "sac.hidden=[16, 16]",
        "sac.batch_size=32",
        "sac.learning_starts=200",
        "sac.buffer_size=20000",
        "eval.every_steps=1000",
        "eval.episodes=2",
        "checkpoint_every_steps=1000",
        "es.r1es.lambda=4",
        "threads=2",
    ] {
        c.args(["--set", s]);
    }
    c.arg("--out").arg(out);
    c
}

fn read(dir: &Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.join(f).display()))
}

fn signal(pid: u32, sig: &str) {
    let st = Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .unwrap();
    assert!(st.success(), "kill {sig} {pid}");
}

/// Waits until `dir/metrics.jsonl` has at least `lines` lines.
fn wait_for_lines(child: &mut Child, dir: &Path, lines: usize) {
    let start = Instant::now();
    loop {
        let n = std::fs::read_to_string(dir.join("metrics.jsonl"))
            .map(|s| s.lines().count())
            .unwrap_or(0);
        if n >= lines {
            return;
        }
        if let Some(st) = child.try_wait().unwrap() {
            panic!("the run ended ({st}) before {lines} generations");
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no progress");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn wait(child: &mut Child) -> Option<i32> {
    let start = Instant::now();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return st.code();
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no exit");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn sigusr1_stops_train_with_a_checkpoint_and_resume_continues_bit_exactly() {
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full");
    let st = train_cmd(&full).output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    for sig in ["-USR1", "-TERM"] {
        let cut = tmp.path().join(format!("cut{sig}"));
        let mut child = train_cmd(&cut)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        wait_for_lines(&mut child, &cut, 2);
        signal(child.id(), sig);
        let code = wait(&mut child);
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(code, Some(STOPPED), "{sig}: {stderr}");
        assert!(stderr.contains("stopped on a signal"), "{sig}: {stderr}");
        assert!(cut.join("checkpoint.bin").exists());
        let partial = read(&cut, "metrics.jsonl").lines().count();
        let whole = read(&full, "metrics.jsonl").lines().count();
        assert!(
            partial < whole,
            "{sig}: the run was not cut ({partial} of {whole})"
        );
        let st = Command::new(BIN)
            .args(["resume", "--quiet"])
            .arg(&cut)
            .output()
            .unwrap();
        assert!(
            st.status.success(),
            "{}",
            String::from_utf8_lossy(&st.stderr)
        );
        for f in ["metrics.jsonl", "eval.jsonl"] {
            assert!(
                read(&full, f) == read(&cut, f),
                "{sig}: {f} differs after the stop"
            );
        }
    }
}

fn grid_file(dir: &Path, name: &str) -> std::path::PathBuf {
    let f = dir.join(format!("{name}.toml"));
    let text = format!(
        r#"name = "{name}"
out = "{}"
algos = ["r1es", "rpsa-rl"]
envs = ["Pendulum-v1"]
seeds = [0, 1]
steps = 6000
parallel = 2

[overrides]
"sac.hidden" = [16, 16]
"sac.batch_size" = 32
"sac.learning_starts" = 200
"sac.buffer_size" = 20000
"eval.every_steps" = 1000
"eval.episodes" = 2
"checkpoint_every_steps" = 1000
"es.r1es.lambda" = 4
"#,
        dir.join(name).display()
    );
    std::fs::write(&f, text).unwrap();
    f
}

#[test]
fn a_signal_stops_a_grid_at_its_runs_checkpoints_and_the_same_command_continues() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = grid_file(tmp.path(), "whole");
    let st = Command::new(BIN)
        .arg("experiment")
        .arg(&whole)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let cut = grid_file(tmp.path(), "cut");
    let mut child = Command::new(BIN)
        .arg("experiment")
        .arg(&cut)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let first = tmp.path().join("cut/Pendulum-v1/r1es/seed0");
    wait_for_lines(&mut child, &first, 1);
    signal(child.id(), "-USR1");
    let code = wait(&mut child);
    let out = child.wait_with_output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(code, Some(STOPPED), "{text}");
    assert!(text.contains("stop requested"), "{text}");
    assert!(!text.contains("FAILED"), "{text}");
    let st = Command::new(BIN)
        .arg("experiment")
        .arg(&cut)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    for algo in ["r1es", "rpsa-rl"] {
        for seed in [0, 1] {
            let rel = format!("Pendulum-v1/{algo}/seed{seed}");
            let (a, b) = (
                tmp.path().join("whole").join(&rel),
                tmp.path().join("cut").join(&rel),
            );
            for f in ["metrics.jsonl", "eval.jsonl"] {
                assert!(
                    read(&a, f) == read(&b, f),
                    "{rel}/{f} differs after the stop"
                );
            }
        }
    }
}

//! What the CLI's process-level tests share: the binary, small settings
//! that make a run take seconds, file comparisons and waiting.
#![allow(dead_code)] // each test file uses a part

use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Duration, Instant};

pub const BIN: &str = env!("CARGO_BIN_EXE_rpsa");

/// `--set` values that make a Pendulum-v1 run of a few thousand steps take
/// seconds, with a checkpoint and an evaluation every 1000 steps.
pub const SMALL: [&str; 8] = [
    "sac.hidden=[16, 16]",
    "sac.batch_size=32",
    "sac.learning_starts=200",
    "sac.buffer_size=20000",
    "eval.every_steps=1000",
    "eval.episodes=2",
    "checkpoint_every_steps=1000",
    "es.r1es.lambda=4",
];

pub fn read(dir: &Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.join(f).display()))
}

/// Lines of a file (0 when it does not exist yet).
pub fn lines(p: &Path) -> usize {
    std::fs::read_to_string(p)
        .map(|s| s.lines().count())
        .unwrap_or(0)
}

/// Asserts that two run directories logged the same metrics and evaluations.
pub fn same_files(a: &Path, b: &Path, what: &str) {
    for f in ["metrics.jsonl", "eval.jsonl"] {
        assert!(read(a, f) == read(b, f), "{what}: {f} differs");
    }
}

/// Asserts that a command succeeded, showing its output if not.
pub fn ok(out: Output, what: &str) -> Output {
    assert!(
        out.status.success(),
        "{what}: {}\n{}{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Polls `f` until it holds (at most 3 minutes).
pub fn wait_for(what: &str, mut f: impl FnMut() -> bool) {
    let start = Instant::now();
    while !f() {
        assert!(
            start.elapsed() < Duration::from_secs(180),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits for a child to exit; its exit code (`None`: killed by a signal).
pub fn wait_exit(child: &mut std::process::Child) -> Option<i32> {
    let mut code = None;
    wait_for("the process to exit", || match child.try_wait().unwrap() {
        Some(st) => {
            code = Some(st.code());
            true
        }
        None => false,
    });
    code.unwrap()
}

/// Starts `c` with its stdout and stderr captured.
pub fn spawn_piped(c: &mut std::process::Command) -> std::process::Child {
    c.stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits for a child started by [`spawn_piped`]: its exit code (`None`:
/// killed by a signal), stdout and stderr.
pub fn finish(mut child: std::process::Child) -> (Option<i32>, String, String) {
    let code = wait_exit(&mut child);
    let out = child.wait_with_output().unwrap();
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (code, text(&out.stdout), text(&out.stderr))
}

/// Sends `sig` (e.g. "-USR1") to `pid` with kill(1).
pub fn signal(pid: u32, sig: &str) {
    let st = std::process::Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .unwrap();
    assert!(st.success(), "kill {sig} {pid}");
}

/// Writes `dir/NAME.toml`: a grid of r1es and rpsa-rl on Pendulum-v1 with
/// [`SMALL`]'s settings, `seeds` seeds of `steps` steps, `parallel` at once,
/// its runs under `dir/NAME`.
pub fn grid_file(dir: &Path, name: &str, seeds: usize, steps: u64, parallel: usize) -> PathBuf {
    let f = dir.join(format!("{name}.toml"));
    let seeds: Vec<String> = (0..seeds).map(|s| s.to_string()).collect();
    let overrides: Vec<String> = SMALL
        .iter()
        .map(|kv| {
            let (k, v) = kv.split_once('=').unwrap();
            format!("\"{k}\" = {v}")
        })
        .collect();
    let text = format!(
        "name = \"{name}\"\nout = \"{}\"\nalgos = [\"r1es\", \"rpsa-rl\"]\nenvs = [\"Pendulum-v1\"]\n\
         seeds = [{}]\nsteps = {steps}\nparallel = {parallel}\n\n[overrides]\n{}\n",
        dir.join(name).display(),
        seeds.join(", "),
        overrides.join("\n")
    );
    std::fs::write(&f, text).unwrap();
    f
}

/// The run directories of a [`grid_file`] grid under `root`.
pub fn grid_runs(root: &Path, seeds: usize) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for algo in ["r1es", "rpsa-rl"] {
        for seed in 0..seeds {
            out.push(root.join(format!("Pendulum-v1/{algo}/seed{seed}")));
        }
    }
    out
}

//! Golden runs: short runs of the four algorithms on Pendulum-v1 and Hopper-v5,
//! recorded by `scripts/golden/record.sh` with the `rpsa` binary, replayed here
//! through the library from their `config.toml`: `metrics.jsonl` and
//! `eval.jsonl` must match byte for byte. A refactor that changes a single bit
//! of a run fails here; a change of behaviour on purpose re-records them (and
//! says why in its commit).

use std::path::{Path, PathBuf};

use rpsa_erl::{TrainConfig, Trainer};

fn golden_dirs() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap_or_else(|e| panic!("{}: {e}", root.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("config.toml").is_file())
        .collect();
    dirs.sort();
    dirs
}

fn replay(golden: &Path, threads: usize) {
    let text = std::fs::read_to_string(golden.join("config.toml")).unwrap();
    let mut cfg = TrainConfig::from_toml(&text).unwrap();
    cfg.threads = threads;
    cfg.grad_threads = threads;
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let mut t = Trainer::create(cfg, &out).unwrap();
    t.run(|_| {}).unwrap();
    for file in ["metrics.jsonl", "eval.jsonl"] {
        let want = std::fs::read_to_string(golden.join(file)).unwrap();
        let got = std::fs::read_to_string(out.join(file)).unwrap();
        if want != got {
            let line = want
                .lines()
                .zip(got.lines())
                .position(|(a, b)| a != b)
                .unwrap_or(want.lines().count().min(got.lines().count()));
            panic!(
                "{} {file} differs from the golden run at line {} (threads {threads}):\n  golden: {}\n  now:    {}",
                golden.display(),
                line + 1,
                want.lines().nth(line).unwrap_or("<none>"),
                got.lines().nth(line).unwrap_or("<none>")
            );
        }
    }
}

#[test]
fn golden_runs_replay_byte_for_byte() {
    let dirs = golden_dirs();
    assert_eq!(dirs.len(), 8, "four algorithms x two tasks: {dirs:?}");
    for d in &dirs {
        replay(d, 2);
    }
}

#[test]
fn golden_runs_replay_on_one_thread() {
    // The recorded runs used 2 threads; the bits must not depend on it.
    for d in golden_dirs().iter().filter(|d| {
        let n = d.file_name().unwrap().to_string_lossy().to_string();
        n.starts_with("Hopper-v5_rpsa") || n.starts_with("Pendulum-v1_sac")
    }) {
        replay(d, 1);
    }
}

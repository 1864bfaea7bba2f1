//! Golden runs: short runs of the four algorithms on Pendulum-v1 and Hopper-v5,
//! recorded by `scripts/golden/record.sh` with the `rpsa` binary, replayed here
//! through the library from their `config.toml`: `metrics.jsonl` and
//! `eval.jsonl` must match byte for byte. A refactor that changes a single bit
//! of a run fails here; a change of behaviour on purpose re-records them (and
//! says why in its commit).
//!
//! They are recorded per instruction set (`tests/golden/<isa>/`, the name of
//! [`Isa::detect`]): the SAC engine's matmuls are gemm's, whose AVX-512
//! kernels round differently from its AVX2 ones, so a SAC-using run is one
//! set of bits on AVX-512 CPUs and another on AVX2-only ones. Everything
//! else is the same bits on every instruction set, which
//! `es_runs_are_the_same_bits_on_every_isa` checks on the recorded runs.

use std::path::{Path, PathBuf};

use rpsa_core::Isa;
use rpsa_erl::{TrainConfig, Trainer};

fn golden_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn runs_in(root: &Path) -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(root)
        .unwrap_or_else(|e| panic!("{}: {e}", root.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("config.toml").is_file())
        .collect();
    dirs.sort();
    dirs
}

/// The golden runs of this CPU's instruction set.
fn golden_dirs() -> Vec<PathBuf> {
    let root = golden_root().join(Isa::detect().name());
    assert!(
        root.is_dir(),
        "no golden runs for this CPU's instruction set ({}): record them with \
         scripts/golden/record.sh on it (into {})",
        Isa::detect(),
        root.display()
    );
    runs_in(&root)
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

/// Where no gemm call is made (R1-ES alone: the policy's forward pass is our
/// own kernel), the runs recorded on different instruction sets are the same
/// bytes; every instruction set has the same eight runs, with the same configs.
#[test]
fn es_runs_are_the_same_bits_on_every_isa() {
    let isas: Vec<PathBuf> = Isa::ALL
        .iter()
        .map(|i| golden_root().join(i.name()))
        .filter(|p| p.is_dir())
        .collect();
    assert!(!isas.is_empty());
    let names = |root: &Path| -> Vec<String> {
        runs_in(root)
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect()
    };
    let first = &isas[0];
    for other in &isas[1..] {
        assert_eq!(
            names(first),
            names(other),
            "{} vs {}",
            first.display(),
            other.display()
        );
        for name in names(first) {
            let files: &[&str] = if name.ends_with("_r1es") {
                &["config.toml", "metrics.jsonl", "eval.jsonl"]
            } else {
                &["config.toml"]
            };
            for f in files {
                let a = std::fs::read(first.join(&name).join(f)).unwrap();
                let b = std::fs::read(other.join(&name).join(f)).unwrap();
                assert!(
                    a == b,
                    "{name}/{f} differs between {} and {}",
                    first.display(),
                    other.display()
                );
            }
        }
    }
}

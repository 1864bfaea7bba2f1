//! `rpsa` under `mpirun` (feature `mpi`; run by `.ci/run` with Open MPI):
//! the run directory's metrics and evaluations do not depend on the process
//! layout (no MPI, np = 1, 2, 3), a run resumes across layouts, a signal
//! stops a run across ranks at a checkpoint, and a grid across ranks whose
//! rank is killed resumes every run with nothing lost.
#![cfg(feature = "mpi")]

mod common;

use std::path::Path;
use std::process::Command;

use common::*;

fn mpirun(np: usize) -> Command {
    let mut c = Command::new("mpirun");
    c.args([
        "-np",
        &np.to_string(),
        "--oversubscribe",
        "--allow-run-as-root",
    ]);
    c.arg(BIN);
    c
}

/// `rpsa ARGS` on its own (`np = 0`) or under `mpirun -np np`.
fn rpsa(np: usize) -> Command {
    if np == 0 {
        Command::new(BIN)
    } else {
        mpirun(np)
    }
}

fn remote_episodes(dir: &Path) -> f64 {
    let last = read(dir, "timing.jsonl")
        .lines()
        .last()
        .unwrap()
        .to_string();
    let v: serde_json::Value = serde_json::from_str(&last).unwrap();
    v["dist/remote_episodes"].as_f64().unwrap_or(0.0)
}

fn hybrid(np: usize, out: &Path, steps: u64) -> Command {
    let mut c = rpsa(np);
    c.args([
        "train",
        "--algo",
        "rpsa-rl",
        "--env",
        "Pendulum-v1",
        "--seed",
        "2",
        "--quiet",
    ])
    .args(["--steps", &steps.to_string(), "--threads", "1"]);
    for s in SMALL.iter().chain(&["eval.episodes=3", "es.r1es.lambda=6"]) {
        c.args(["--set", s]);
    }
    c.arg("--out").arg(out);
    c
}

#[test]
fn r1es_on_halfcheetah_is_the_same_bytes_without_mpi_and_at_np_1_2_3() {
    // The bar, as its commands.
    let tmp = tempfile::tempdir().unwrap();
    let mut dirs = Vec::new();
    for np in [0, 1, 2, 3] {
        let out = tmp.path().join(format!("np{np}"));
        let mut c = rpsa(np);
        c.args([
            "train",
            "--algo",
            "r1es",
            "--env",
            "HalfCheetah-v5",
            "--steps",
            "30000",
        ])
        .args(["--seed", "3", "--quiet", "--out"])
        .arg(&out);
        ok(c.output().unwrap(), &format!("np {np}"));
        if np >= 2 {
            assert!(
                remote_episodes(&out) > 0.0,
                "np {np}: the other ranks played nothing"
            );
        }
        dirs.push(out);
    }
    for d in &dirs[1..] {
        same_files(&dirs[0], d, &format!("{}", d.display()));
    }
}

#[test]
fn rpsa_rl_on_pendulum_is_the_same_bytes_at_np_2_and_3() {
    let tmp = tempfile::tempdir().unwrap();
    let plain = tmp.path().join("plain");
    ok(hybrid(0, &plain, 4000).output().unwrap(), "no MPI");
    for np in [2, 3] {
        let out = tmp.path().join(format!("np{np}"));
        ok(
            hybrid(np, &out, 4000).output().unwrap(),
            &format!("np {np}"),
        );
        assert!(
            remote_episodes(&out) > 0.0,
            "np {np}: the other ranks played nothing"
        );
        same_files(&plain, &out, &format!("rpsa-rl np {np}"));
    }
}

#[test]
fn a_run_resumes_across_layouts() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    ok(hybrid(0, &whole, 5000).output().unwrap(), "whole");
    for (first, second) in [(3, 0), (0, 2)] {
        let out = tmp.path().join(format!("{first}-{second}"));
        let mut c = hybrid(first, &out, 5000);
        c.args(["--pause-at", "2000"]);
        ok(c.output().unwrap(), "first part");
        let n = read(&out, "metrics.jsonl").lines().count();
        assert!(n < read(&whole, "metrics.jsonl").lines().count());
        let mut c = rpsa(second);
        c.args(["resume", "--quiet"]).arg(&out);
        ok(c.output().unwrap(), "resume");
        same_files(&whole, &out, &format!("np {first} then np {second}"));
    }
}

#[test]
fn sigusr1_to_mpirun_stops_the_run_at_a_checkpoint_and_it_resumes_without_mpi() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    ok(hybrid(0, &whole, 8000).output().unwrap(), "whole");
    let cut = tmp.path().join("cut");
    let child = spawn_piped(&mut hybrid(2, &cut, 8000));
    wait_for("two generations", || lines(&cut.join("metrics.jsonl")) >= 2);
    // mpirun passes SIGUSR1 on to every rank, as srun passes --signal's.
    signal(child.id(), "-USR1");
    let (code, _, text) = finish(child);
    assert_eq!(code, Some(75), "{text}");
    assert!(lines(&cut.join("metrics.jsonl")) < lines(&whole.join("metrics.jsonl")));
    ok(
        Command::new(BIN)
            .args(["resume", "--quiet"])
            .arg(&cut)
            .output()
            .unwrap(),
        "resume",
    );
    same_files(&whole, &cut, "stopped under MPI, resumed without");
}

/// The pid of the process of `rank` among mpirun's children.
fn rank_pid(mpirun_pid: u32, rank: usize) -> Option<u32> {
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        let ppid = stat
            .rsplit(')')
            .next()
            .and_then(|r| r.split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if ppid != Some(mpirun_pid) {
            continue;
        }
        let env = std::fs::read(format!("/proc/{pid}/environ")).unwrap_or_default();
        let want = format!("OMPI_COMM_WORLD_RANK={rank}");
        if env.split(|&b| b == 0).any(|v| v == want.as_bytes()) {
            return Some(pid);
        }
    }
    None
}

#[test]
fn a_grid_across_ranks_survives_a_killed_rank_and_the_same_command_resumes_it() {
    let tmp = tempfile::tempdir().unwrap();
    let plain = grid_file(tmp.path(), "plain", 3, 8000, 1);
    ok(
        Command::new(BIN)
            .arg("experiment")
            .arg(&plain)
            .output()
            .unwrap(),
        "plain grid",
    );
    let spec = grid_file(tmp.path(), "ranks", 3, 8000, 1);
    let root = tmp.path().join("ranks");
    let mut job = spawn_piped(mpirun(3).arg("experiment").arg(&spec));
    // Three runs in progress (one per rank), each past its first checkpoint.
    wait_for("three runs with a checkpoint", || {
        grid_runs(&root, 3)
            .iter()
            .filter(|d| d.join("checkpoint.bin").exists())
            .count()
            >= 3
    });
    let victim = rank_pid(job.id(), 1).expect("rank 1's process");
    signal(victim, "-KILL");
    let code = wait_exit(&mut job);
    assert_ne!(code, Some(0), "the job went on without rank 1");
    // The runs of the dead job stop at their next checkpoint (their runner is
    // gone) and release their locks. A run that mpirun killed with the job
    // (one just starting on rank 1) leaves a lock naming a dead process, which
    // the next command takes over: wait until no live process holds a run.
    wait_for("the orphaned runs to stop", || {
        grid_runs(&root, 3).iter().all(|d| !lock_held(d))
    });
    let out = ok(
        mpirun(3).arg("experiment").arg(&spec).output().unwrap(),
        "the same command again",
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("resume"), "nothing was resumed:\n{text}");
    for (a, b) in grid_runs(&tmp.path().join("plain"), 3)
        .iter()
        .zip(grid_runs(&root, 3))
    {
        same_files(a, &b, &format!("{}", b.display()));
    }
}

#[test]
fn sigusr1_to_mpirun_stops_a_grid_across_ranks_and_the_same_command_continues() {
    let tmp = tempfile::tempdir().unwrap();
    let plain = grid_file(tmp.path(), "plain", 2, 12000, 1);
    ok(
        Command::new(BIN)
            .arg("experiment")
            .arg(&plain)
            .output()
            .unwrap(),
        "plain grid",
    );
    let spec = grid_file(tmp.path(), "ranks", 2, 12000, 1);
    let root = tmp.path().join("ranks");
    let job = spawn_piped(mpirun(3).arg("experiment").arg(&spec));
    // An rpsa-rl run in progress (the r1es runs are over in a second).
    let hybrid = root.join("Pendulum-v1/rpsa-rl/seed0");
    wait_for("a hybrid run with a checkpoint", || {
        hybrid.join("checkpoint.bin").exists()
    });
    signal(job.id(), "-USR1");
    let (code, stdout, stderr) = finish(job);
    let text = format!("{stdout}{stderr}");
    assert_eq!(code, Some(75), "{text}");
    assert!(text.contains("stop requested"), "{text}");
    assert!(!text.contains("FAILED"), "{text}");
    ok(
        mpirun(3).arg("experiment").arg(&spec).output().unwrap(),
        "the same command again",
    );
    for (a, b) in grid_runs(&tmp.path().join("plain"), 2)
        .iter()
        .zip(grid_runs(&root, 2))
    {
        same_files(a, &b, &b.display().to_string());
    }
}

#[test]
fn lmmaes_under_rpsa_on_hopper_is_the_same_bytes_without_mpi_and_at_np_2() {
    // `rpsa train --algo rpsa-rl --set es.kind=lmmaes --env Hopper-v5`, with
    // and without mpirun: the replicas build LM-MA-ES through the registry.
    let tmp = tempfile::tempdir().unwrap();
    let mut dirs = Vec::new();
    for np in [0, 2] {
        let out = tmp.path().join(format!("np{np}"));
        let mut c = rpsa(np);
        c.args([
            "train",
            "--algo",
            "rpsa-rl",
            "--env",
            "Hopper-v5",
            "--steps",
            "2500",
            "--seed",
            "5",
            "--threads",
            "1",
            "--quiet",
        ]);
        for s in SMALL
            .iter()
            .chain(&["es.kind=lmmaes", "es.lmmaes={lambda = 6}"])
        {
            c.args(["--set", s]);
        }
        c.arg("--out").arg(&out);
        ok(c.output().unwrap(), &format!("np {np}"));
        dirs.push(out);
    }
    assert!(read(&dirs[0], "config.toml").contains("kind = \"lmmaes\""));
    same_files(&dirs[0], &dirs[1], "lmmaes at np 2");
}

/// Whether a live process holds the run directory's lock (the lock file holds
/// its pid, then its start time; a zombie counts as dead, as the lock's own
/// check has it).
fn lock_held(dir: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join("run.lock")) else {
        return false;
    };
    let Some(pid) = text
        .split_whitespace()
        .next()
        .and_then(|w| w.parse::<u32>().ok())
    else {
        return true; // being written
    };
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat
            .rsplit_once(") ")
            .is_some_and(|(_, rest)| rest.starts_with('Z')),
        Err(_) => false,
    }
}

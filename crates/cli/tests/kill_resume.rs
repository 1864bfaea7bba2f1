//! A `rpsa train` process killed with SIGKILL mid-way and resumed with
//! `rpsa resume` ends with exactly the metrics of an uninterrupted run.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::{BIN, SMALL, ok, read, same_files};

fn train_cmd(out: &Path) -> Command {
    train_cmd_of("rpsa-rl", "8000", out)
}

/// `rpsa train` of `algo` on Pendulum-v1 for `steps`, seed 3, with the small settings.
fn train_cmd_of(algo: &str, steps: &str, out: &Path) -> Command {
    train_cmd_on(algo, "Pendulum-v1", steps, &[], out)
}

/// `rpsa train` of `algo` on `env` for `steps`, seed 3, with the small
/// settings and then `sets` (`--set` values).
fn train_cmd_on(algo: &str, env: &str, steps: &str, sets: &[&str], out: &Path) -> Command {
    let mut c = Command::new(BIN);
    c.args([
        "train", "--algo", algo, "--env", env, "--steps", steps, "--seed", "3", "--quiet",
    ]);
    for s in SMALL.iter().chain(&["threads=2"]).chain(sets) {
        c.args(["--set", s]);
    }
    c.arg("--out").arg(out);
    c
}

/// Trains `cmd(dir)` straight into `full`, then again into `cut`, killed
/// with SIGKILL once its first checkpoint is on disk and resumed with `rpsa
/// resume`: the logs of the two are the same bytes.
fn killed_at_a_checkpoint_resumes_to_the_same_bytes(
    full: &Path,
    cut: &Path,
    cmd: impl Fn(&Path) -> Command,
) {
    ok(cmd(full).output().unwrap(), "the straight run");
    let mut child = cmd(cut).spawn().unwrap();
    let ck = cut.join("checkpoint.bin");
    let start = Instant::now();
    while !ck.exists() && start.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(ck.exists(), "no checkpoint appeared");
    let still_running = child.try_wait().unwrap().is_none();
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    assert!(
        still_running,
        "the run finished before it could be killed; make it longer"
    );
    ok(
        Command::new(BIN)
            .arg("resume")
            .arg(cut)
            .arg("--quiet")
            .output()
            .unwrap(),
        "resume",
    );
    for f in ["metrics.jsonl", "eval.jsonl", "metrics.csv", "eval.csv"] {
        assert_eq!(read(full, f), read(cut, f), "{f} differs");
    }
}

#[test]
fn sigkill_then_resume_matches_uninterrupted_run() {
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full");
    let cut = tmp.path().join("cut");
    killed_at_a_checkpoint_resumes_to_the_same_bytes(&full, &cut, train_cmd);

    // --pause-at: stop at the first checkpoint at or after 3000 steps, then
    // 6000, then run to the end: the same files as the uninterrupted run.
    let paused = tmp.path().join("paused");
    let st = train_cmd(&paused)
        .args(["--pause-at", "3000"])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&st.stdout);
    assert!(
        st.status.success() && out.contains("paused at the checkpoint of step"),
        "{out}"
    );
    let step = |d: &Path| -> f64 {
        let t = read(d, "metrics.jsonl");
        serde_json::from_str::<serde_json::Value>(t.lines().last().unwrap()).unwrap()["step"]
            .as_f64()
            .unwrap()
    };
    let s1 = step(&paused);
    assert!((3000.0..8000.0).contains(&s1), "{s1}");
    for pause in [Some("6000"), None] {
        let mut c = Command::new(BIN);
        c.arg("resume").arg(&paused).arg("--quiet");
        if let Some(p) = pause {
            c.args(["--pause-at", p]);
        }
        let st = c.output().unwrap();
        assert!(
            st.status.success(),
            "{}",
            String::from_utf8_lossy(&st.stderr)
        );
    }
    for f in ["metrics.jsonl", "eval.jsonl", "metrics.csv", "eval.csv"] {
        assert_eq!(read(&full, f), read(&paused, f), "{f} differs after pauses");
    }

    // rpsa eval on the finished run prints mean ± std.
    let st = Command::new(BIN)
        .arg("eval")
        .arg(&cut)
        .args(["--episodes", "3"])
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let out = String::from_utf8_lossy(&st.stdout);
    assert!(
        out.contains("±") && out.contains("over 3 episodes"),
        "{out}"
    );
}

/// `rpsa train --algo rpsa-rl --set es.kind=lmmaes --env Hopper-v5`: RPSA
/// over LM-MA-ES with SAC, killed with SIGKILL after its first checkpoint,
/// resumes to the bytes of the run trained straight (the same run under
/// `mpirun -np 2` is `mpi.rs`'s).
#[test]
fn lmmaes_under_rpsa_on_hopper_resumes_to_the_same_bytes_after_sigkill() {
    let tmp = tempfile::tempdir().unwrap();
    let sets = ["es.kind=lmmaes", "es.lmmaes={lambda = 6}"];
    let cmd = |out: &Path| train_cmd_on("rpsa-rl", "Hopper-v5", "3000", &sets, out);
    let (full, cut) = (tmp.path().join("full"), tmp.path().join("cut"));
    killed_at_a_checkpoint_resumes_to_the_same_bytes(&full, &cut, cmd);
    assert!(read(&full, "config.toml").contains("kind = \"lmmaes\""));
}

/// The one event file of a run's `tensorboard/`.
fn event_file(dir: &Path) -> Option<PathBuf> {
    let files: Vec<PathBuf> = std::fs::read_dir(dir.join("tensorboard"))
        .ok()?
        .map(|e| e.unwrap().path())
        .collect();
    assert!(files.len() <= 1, "{files:?}");
    files.into_iter().next()
}

/// The scalars of a run's event file, tag -> [(step, value)], but the
/// wall-clock `time/` ones.
fn scalars(dir: &Path) -> BTreeMap<String, Vec<(i64, f32)>> {
    let mut out = BTreeMap::<String, Vec<(i64, f32)>>::new();
    let path = event_file(dir).expect("an event file");
    for e in rpsa_core::tensorboard::read_events(&path).unwrap() {
        for (tag, v) in e.scalars {
            if !tag.starts_with("time/") {
                out.entry(tag).or_default().push((e.step, v));
            }
        }
    }
    out
}

#[test]
fn sigkill_with_tensorboard_then_resume_shows_each_record_once() {
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full");
    let cut = tmp.path().join("cut");
    let tb = ["--set", "log.tensorboard=true"];
    ok(
        train_cmd(&full).args(tb).output().unwrap(),
        "rpsa train (full)",
    );
    let mut child = train_cmd(&cut).args(tb).spawn().unwrap();
    // A checkpoint, then events past it (the file grows each generation).
    let ck = cut.join("checkpoint.bin");
    let start = Instant::now();
    while !ck.exists() && start.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(ck.exists(), "no checkpoint appeared");
    let len = |p: &Path| std::fs::metadata(p).map_or(0, |m| m.len());
    let file = event_file(&cut).expect("an event file");
    let at_checkpoint = len(&file);
    while len(&file) <= at_checkpoint && start.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(2));
    }
    let still_running = child.try_wait().unwrap().is_none();
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    assert!(still_running, "the run finished before it could be killed");
    assert!(len(&file) > at_checkpoint, "no event after the checkpoint");
    let counters = rpsa_core::Checkpoint::read(&ck, rpsa_erl::trainer::CHECKPOINT_KIND)
        .unwrap()
        .get("counters")
        .map(|b| serde_json::from_slice::<serde_json::Value>(b).unwrap())
        .unwrap();
    let mark = counters["tensorboard"]["bytes"].as_u64().unwrap();
    let killed_len = len(&file);
    assert!(mark <= killed_len, "{mark} > {killed_len}");
    ok(
        Command::new(BIN)
            .arg("resume")
            .arg(&cut)
            .arg("--quiet")
            .output()
            .unwrap(),
        "rpsa resume",
    );
    // Records past the checkpoint: its bytes were copied into a new file.
    let now = event_file(&cut).unwrap();
    assert_eq!(now != file, mark < killed_len, "{now:?} {file:?}");
    assert_eq!(now == file, file.exists());
    let want = scalars(&full);
    assert_eq!(scalars(&cut), want);
    let grid: Vec<i64> = want["eval/return"].iter().map(|p| p.0).collect();
    assert_eq!(grid, (0..=8).map(|k| k * 1000).collect::<Vec<i64>>());
    same_files(&full, &cut, "after a kill with tensorboard on");
}

#[test]
fn config_errors_name_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    let st = Command::new(BIN)
        .args([
            "train",
            "--env",
            "Pendulum-v1",
            "--steps",
            "100",
            "--set",
            "sac.batchsize=3",
            "--out",
        ])
        .arg(tmp.path().join("x"))
        .output()
        .unwrap();
    assert!(!st.status.success());
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(
        err.contains("batchsize") && err.contains("batch_size"),
        "{err}"
    );
    let st = Command::new(BIN)
        .args(["train", "--env", "Nope-v9", "--steps", "100", "--out"])
        .arg(tmp.path().join("y"))
        .output()
        .unwrap();
    assert!(!st.status.success());
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(
        err.contains("Nope-v9") && err.contains("Hopper-v5"),
        "{err}"
    );
}

#[test]
fn resume_on_another_instruction_set_says_so_and_records_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    ok(
        train_cmd_of("sac", "3000", &dir)
            .args(["--pause-at", "1000"])
            .output()
            .unwrap(),
        "rpsa train",
    );
    // As if a machine of another kind had written the checkpoint.
    let here = rpsa_core::Machine::this().isa.clone();
    let other = if here == "avx512" { "avx2" } else { "avx512" };
    let path = dir.join("checkpoint.bin");
    let mut ck = rpsa_core::Checkpoint::read(&path, rpsa_erl::trainer::CHECKPOINT_KIND).unwrap();
    let machine = ck
        .sections
        .iter_mut()
        .find(|(n, _)| n == "machine")
        .unwrap();
    machine.1 = format!(r#"{{"isa":"{other}","cpu":"elsewhere"}}"#).into_bytes();
    ck.write(&path).unwrap();
    let st = ok(
        Command::new(BIN)
            .args(["resume", "--quiet"])
            .arg(&dir)
            .output()
            .unwrap(),
        "rpsa resume",
    );
    let err = String::from_utf8_lossy(&st.stderr);
    let meta: serde_json::Value = serde_json::from_str(&read(&dir, "meta.json")).unwrap();
    assert_eq!(meta["machine"]["isa"], here.as_str());
    let changes = meta["isa_changes"]
        .as_array()
        .expect("the move is recorded");
    assert_eq!(changes.len(), 1, "{changes:?}");
    let step = changes[0]["step"].as_u64().unwrap();
    assert!((1000..1200).contains(&step), "{step}");
    assert_eq!(
        (changes[0]["from"].as_str(), changes[0]["to"].as_str()),
        (Some(other), Some(here.as_str()))
    );
    assert!(
        err.contains(&format!(
            "written on a machine with {other}, this one has {here}"
        )) && err.contains(&format!("from step {step} on")),
        "{err}"
    );
}

/// Every file of a run directory and its bytes (the lock aside).
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            !p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("run.lock")
        })
        .map(|p| (p.display().to_string(), std::fs::read(&p).unwrap()))
        .collect();
    v.sort();
    v
}

/// A log that lost records before the checkpoint (emptied, deleted, cut
/// inside a record) cannot be repaired: `rpsa resume --steps` refuses,
/// naming the file, and leaves config.toml and every log as they were (it
/// padded the log with NUL bytes and rewrote the budget).
#[test]
fn resume_refuses_a_log_that_lost_records_and_changes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    ok(
        train_cmd_of("r1es", "2000", &dir).output().unwrap(),
        "train",
    );
    let metrics = std::fs::read(dir.join("metrics.jsonl")).unwrap();
    for (what, damage) in [
        ("emptied", b"".to_vec()),
        ("cut", metrics[..metrics.len() / 2].to_vec()),
    ] {
        std::fs::write(dir.join("metrics.jsonl"), &damage).unwrap();
        let before = snapshot(&dir);
        let out = Command::new(BIN)
            .args([
                "resume",
                dir.to_str().unwrap(),
                "--steps",
                "6000",
                "--quiet",
            ])
            .output()
            .unwrap();
        assert!(!out.status.success(), "{what}: {out:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("metrics.jsonl") && err.contains("nothing was changed"),
            "{what}: {err}"
        );
        assert_eq!(
            snapshot(&dir),
            before,
            "{what}: the command changed the run"
        );
    }
    // Lines after the checkpoint are what resume cuts: the run continues.
    let mut longer = metrics.clone();
    longer.extend_from_slice(b"{\"step\":99999.0,\"half");
    std::fs::write(dir.join("metrics.jsonl"), &longer).unwrap();
    ok(
        Command::new(BIN)
            .args([
                "resume",
                dir.to_str().unwrap(),
                "--steps",
                "3000",
                "--quiet",
            ])
            .output()
            .unwrap(),
        "resume",
    );
    let now = read(&dir, "metrics.jsonl");
    assert!(now.starts_with(std::str::from_utf8(&metrics).unwrap()));
    assert!(!now.contains("half"), "{now}");
}

/// A copy of run directory `from` (its files; the lock aside) at `to`.
fn copy_run(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_owned();
        if p.is_file() && !name.to_string_lossy().starts_with("run.lock") {
            std::fs::copy(&p, to.join(name)).unwrap();
        }
    }
}

/// `bytes` with its last line cut in half (its line break gone).
fn cut_last_line(bytes: &[u8]) -> Vec<u8> {
    let body = &bytes[..bytes.len() - 1];
    let start = body.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    bytes[..start + (body.len() - start) / 2].to_vec()
}

/// Every log of a run, each deleted, emptied, truncated or with its last line
/// cut: `rpsa resume --steps` either repairs the run, ending with the bytes of
/// a run trained straight, or refuses naming the log, with every byte of the
/// directory unchanged. Records before the checkpoint cannot be repaired, so
/// each damage to a run that stopped at its checkpoint is refused; records
/// after it (a run killed between checkpoints) are cut back, even when the
/// last of them is half written.
#[test]
fn each_damaged_log_is_repaired_to_a_straight_run_or_refused_with_nothing_changed() {
    let tmp = tempfile::tempdir().unwrap();
    let t = tmp.path();
    let (base, straight) = (t.join("base"), t.join("straight"));
    ok(
        train_cmd_of("r1es", "2000", &base).output().unwrap(),
        "train",
    );
    ok(
        train_cmd_of("r1es", "4000", &straight).output().unwrap(),
        "train",
    );
    let resume = |dir: &Path| {
        Command::new(BIN)
            .args([
                "resume",
                dir.to_str().unwrap(),
                "--steps",
                "4000",
                "--quiet",
            ])
            .output()
            .unwrap()
    };
    // Deterministic logs, compared with the straight run's; timing.jsonl holds wall times.
    let same = ["metrics.jsonl", "eval.jsonl", "metrics.csv", "eval.csv"];
    let logs = same.iter().chain(&["timing.jsonl"]);
    let mut cases = 0;
    for log in logs {
        let pristine = std::fs::read(base.join(log)).unwrap();
        assert!(pristine.ends_with(b"\n") && pristine.len() > 2, "{log}");
        let damages: [(&str, Option<Vec<u8>>); 4] = [
            ("deleted", None),
            ("emptied", Some(Vec::new())),
            ("truncated", Some(pristine[..pristine.len() / 2].to_vec())),
            ("last line cut", Some(cut_last_line(&pristine))),
        ];
        for (what, damage) in damages {
            let dir = t.join(format!("{log}-{what}").replace(' ', "-"));
            copy_run(&base, &dir);
            match &damage {
                None => std::fs::remove_file(dir.join(log)).unwrap(),
                Some(b) => std::fs::write(dir.join(log), b).unwrap(),
            }
            let before = snapshot(&dir);
            let out = resume(&dir);
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(!out.status.success(), "{log} {what}: resumed");
            assert!(err.contains(log), "{log} {what}: {err}");
            assert_eq!(snapshot(&dir), before, "{log} {what}: the run changed");
            cases += 1;
        }
        // Records past the checkpoint, the last of them half written.
        let dir = t.join(format!("{log}-past"));
        copy_run(&base, &dir);
        let mut past = pristine.clone();
        if same.contains(log) {
            let full = std::fs::read(straight.join(log)).unwrap();
            assert!(full.starts_with(&pristine), "{log}: not a prefix");
            let next = full[pristine.len()..]
                .iter()
                .position(|&b| b == b'\n')
                .expect("a record after the checkpoint");
            past.extend_from_slice(&full[pristine.len()..pristine.len() + next + 1]);
            past.extend_from_slice(&full[pristine.len() + next + 1..][..3]);
        } else {
            past.extend_from_slice(b"{\"step\":2800.0,\"time/wall_s\":1.5}\n{\"step\":32");
        }
        std::fs::write(dir.join(log), &past).unwrap();
        ok(resume(&dir), &format!("{log} past the checkpoint"));
        for f in same {
            assert!(
                read(&dir, f) == read(&straight, f),
                "{log} past the checkpoint: {f} differs from the straight run's"
            );
        }
        let timing = read(&dir, "timing.jsonl");
        assert!(
            timing
                .lines()
                .all(|l| l.starts_with('{') && l.ends_with('}')),
            "{log} past the checkpoint: timing.jsonl kept a cut record"
        );
        cases += 1;
    }
    assert_eq!(cases, 25);
}

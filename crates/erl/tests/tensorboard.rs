//! `[log] tensorboard = true`: the event file holds every record of the
//! run's logs at its step; a run paused at a checkpoint, or killed after one
//! and resumed, ends with the event file of an uninterrupted run (up to the
//! wall-clock times); a run without it writes none and the same logs.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rpsa_core::tensorboard::{FILE_VERSION, read_events};
use rpsa_erl::{Algo, TrainConfig, Trainer};

fn small(steps: u64, tensorboard: bool) -> TrainConfig {
    let extra = [
        "eval.select_episodes=1".to_string(),
        "checkpoint_every_steps=1000".into(),
        "threads=2".into(),
        "grad_threads=2".into(),
        format!("log.tensorboard={tensorboard}"),
    ];
    common::pendulum(
        Algo::RpsaRl,
        steps,
        3,
        &common::small_sets(Algo::RpsaRl, &extra),
    )
}

/// tag -> [(step, value)] in file order.
type Series = BTreeMap<String, Vec<(i64, f32)>>;

fn event_file(dir: &Path) -> PathBuf {
    let files: Vec<PathBuf> = std::fs::read_dir(dir.join("tensorboard"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1, "one event file: {files:?}");
    files.into_iter().next().unwrap()
}

fn series(dir: &Path) -> Series {
    let events = read_events(&event_file(dir)).unwrap();
    assert_eq!(events[0].file_version.as_deref(), Some(FILE_VERSION));
    let mut out = Series::new();
    for e in &events[1..] {
        assert!(e.file_version.is_none());
        for (tag, v) in &e.scalars {
            out.entry(tag.clone()).or_default().push((e.step, *v));
        }
    }
    out
}

/// What the event file should hold: every record of the three logs, the
/// key `step` as the step, the other finite values as 32-bit floats.
fn from_logs(dir: &Path) -> Series {
    let mut out = Series::new();
    for log in ["eval.jsonl", "metrics.jsonl", "timing.jsonl"] {
        let text = std::fs::read_to_string(dir.join(log)).unwrap();
        for line in text.lines() {
            let v: serde_json::Value = serde_json::from_str(line).unwrap();
            let obj = v.as_object().unwrap();
            let step = obj["step"].as_f64().unwrap() as i64;
            for (k, x) in obj {
                if let (false, Some(x)) = (k == "step", x.as_f64()) {
                    out.entry(k.clone()).or_default().push((step, x as f32));
                }
            }
        }
    }
    // Within a tag, file order is log order (each tag lives in one log).
    out
}

fn without_time(mut s: Series) -> Series {
    s.retain(|k, _| !k.starts_with("time/"));
    s
}

fn read(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap()
}

#[test]
fn the_event_file_holds_the_logs_and_survives_pause_and_kill() {
    let steps = 3000;
    let full = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(small(steps, true), full.path()).unwrap();
    t.run(|_| {}).unwrap();
    drop(t);
    let want = series(full.path());
    assert_eq!(want, from_logs(full.path()));
    for tag in [
        "eval/return",
        "charts/best_return",
        "es/sigma",
        "losses/critic",
        "time/wall_s",
        "generation",
    ] {
        assert!(want.contains_key(tag), "no {tag}: {:?}", want.keys());
    }
    let evals = &want["eval/return"];
    let grid: Vec<i64> = evals.iter().map(|p| p.0).collect();
    assert_eq!(grid, vec![0, 1000, 2000, 3000]);
    assert!(!want.contains_key("step"));

    // Without it: no folder, and the same logs.
    let off = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(small(steps, false), off.path()).unwrap();
    t.run(|_| {}).unwrap();
    drop(t);
    assert!(!off.path().join("tensorboard").exists());
    for f in ["metrics.jsonl", "eval.jsonl", "metrics.csv", "eval.csv"] {
        assert_eq!(read(full.path(), f), read(off.path(), f), "{f}");
    }
    let cfg_off = String::from_utf8(read(off.path(), "config.toml")).unwrap();
    assert!(!cfg_off.contains("[log]"), "{cfg_off}");
    let cfg_on = String::from_utf8(read(full.path(), "config.toml")).unwrap();
    assert!(cfg_on.contains("[log]\ntensorboard = true"), "{cfg_on}");

    // Paused at a checkpoint and resumed: the file goes on.
    let paused = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(small(steps, true), paused.path()).unwrap();
    t.stop_after_checkpoint_at = Some(1000);
    t.run(|_| {}).unwrap();
    drop(t);
    let first = event_file(paused.path());
    let mut t = Trainer::resume(paused.path()).unwrap();
    t.run(|_| {}).unwrap();
    drop(t);
    assert_eq!(event_file(paused.path()), first);
    let got = series(paused.path());
    assert_eq!(got, from_logs(paused.path()));
    assert_eq!(without_time(got), without_time(want.clone()));

    // Killed after the checkpoint at 1000 with later records written: the
    // checkpoint of then, with the files of later.
    let killed = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(small(steps, true), killed.path()).unwrap();
    t.stop_after_checkpoint_at = Some(1000);
    t.run(|_| {}).unwrap();
    drop(t);
    let ck = read(killed.path(), "checkpoint.bin");
    let mut t = Trainer::resume(killed.path()).unwrap();
    t.stop_after_checkpoint_at = Some(2000);
    t.run(|_| {}).unwrap();
    drop(t);
    let long = event_file(killed.path());
    let long_events = read_events(&long).unwrap().len();
    std::fs::write(killed.path().join("checkpoint.bin"), ck).unwrap();
    let mut t = Trainer::resume(killed.path()).unwrap();
    t.run(|_| {}).unwrap();
    drop(t);
    let cut = event_file(killed.path());
    assert_ne!(cut, long, "the records past the checkpoint stay in no file");
    let got = series(killed.path());
    assert_eq!(got, from_logs(killed.path()));
    assert_eq!(without_time(got), without_time(want.clone()));
    assert!(long_events < read_events(&cut).unwrap().len());
    let evals: Vec<i64> = series(killed.path())["eval/return"]
        .iter()
        .map(|p| p.0)
        .collect();
    assert_eq!(evals, grid, "each evaluation once");
}

#[test]
fn a_changed_event_file_stops_the_resume_untouched() {
    let tmp = tempfile::tempdir().unwrap();
    let mut t = Trainer::create(small(2000, true), tmp.path()).unwrap();
    t.stop_after_checkpoint_at = Some(1000);
    t.run(|_| {}).unwrap();
    drop(t);
    let path = event_file(tmp.path());
    let mut bytes = std::fs::read(&path).unwrap();
    bytes.truncate(bytes.len() - 1);
    std::fs::write(&path, &bytes).unwrap();
    let metrics = read(tmp.path(), "metrics.jsonl");
    let e = Trainer::resume(tmp.path()).err().unwrap().to_string();
    assert!(
        e.contains("no event file holds") && e.contains("tensorboard"),
        "{e}"
    );
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
    assert_eq!(read(tmp.path(), "metrics.jsonl"), metrics);
    // Turned off in config.toml, the run goes on without it.
    let cfg = String::from_utf8(read(tmp.path(), "config.toml")).unwrap();
    let off = cfg.replace("tensorboard = true", "tensorboard = false");
    std::fs::write(tmp.path().join("config.toml"), off).unwrap();
    let mut t = Trainer::resume(tmp.path()).unwrap();
    t.run(|_| {}).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
}

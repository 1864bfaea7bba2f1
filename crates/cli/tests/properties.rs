//! Properties of every reader of user input and of files a run writes: train
//! configs (TOML), `--set key=value` overrides, experiment (grid) specs,
//! checkpoints and their sections, and the JSONL logs. Each gets generated
//! inputs, valid and corrupted (truncated, bit-flipped, random bytes, random
//! keys and values, huge numbers, NaN and infinities, unicode, line breaks),
//! and must return `Ok` or an error with a message; a panic fails the
//! property (proptest reports it with the input), an abort fails the test
//! binary.
//!
//! `RPSA_PROPTEST_CASES` sets the cases per property (default 256, what
//! `cargo test` runs); the checkpoint resume property runs a fiftieth of
//! them (at least 4), as each case builds a trainer.
//! `scripts/proptest_long.sh` runs them with more than 10^6 in all; each
//! property prints the cases it ran.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use rpsa_core::{Checkpoint, LogOffsets, RunDir};
use rpsa_erl::{Algo, TrainConfig, Trainer};
use rpsa_grid::ExperimentSpec;

/// Cases per property.
fn cases() -> u32 {
    std::env::var("RPSA_PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(256)
}

/// Runs `test` on `cases` inputs of `strategy`, failing on the first panic
/// or failed check; prints the cases it ran under `name`.
fn check<S: Strategy>(
    name: &str,
    cases: u32,
    strategy: S,
    test: impl Fn(S::Value) -> Result<(), TestCaseError>,
) {
    let mut runner = TestRunner::new(Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 256,
        ..Config::default()
    });
    let ran = AtomicU64::new(0);
    let result = runner.run(&strategy, |v| {
        ran.fetch_add(1, Ordering::Relaxed);
        test(v)
    });
    if let Err(e) = result {
        panic!("property {name}: {e}");
    }
    let ran = ran.load(Ordering::Relaxed);
    eprintln!("property {name}: {ran} cases, 0 panics");
    assert!(
        ran >= u64::from(cases),
        "{name}: {ran} of {cases} cases ran"
    );
}

/// An error's message: non-empty, and naming `what` when given.
fn named(msg: String, what: Option<&str>) -> Result<(), TestCaseError> {
    prop_assert!(!msg.trim().is_empty(), "an error without a message");
    if let Some(w) = what {
        prop_assert!(msg.contains(w), "{msg:?} does not name {w:?}");
    }
    Ok(())
}

/// How a valid input is damaged.
#[derive(Debug, Clone)]
enum Damage {
    None,
    /// Cut at this fraction of the length.
    Truncate(f64),
    /// Flip these bits (positions as fractions of the length).
    Flip(Vec<(f64, u8)>),
    /// Overwrite from this fraction with these bytes.
    Overwrite(f64, Vec<u8>),
    /// Insert these bytes at this fraction.
    Insert(f64, Vec<u8>),
    /// Replace everything with these bytes.
    Replace(Vec<u8>),
}

fn damage() -> impl Strategy<Value = Damage> {
    let frac = 0.0..=1.0f64;
    let bytes = prop::collection::vec(any::<u8>(), 0..64);
    prop_oneof![
        1 => Just(Damage::None),
        2 => frac.clone().prop_map(Damage::Truncate),
        3 => prop::collection::vec((frac.clone(), 0u8..8), 1..8).prop_map(Damage::Flip),
        2 => (frac.clone(), bytes.clone()).prop_map(|(f, b)| Damage::Overwrite(f, b)),
        2 => (frac, prop_oneof![bytes.clone(), weird_value().prop_map(String::into_bytes)])
            .prop_map(|(f, b)| Damage::Insert(f, b)),
        1 => prop::collection::vec(any::<u8>(), 0..512).prop_map(Damage::Replace),
    ]
}

fn at(frac: f64, len: usize) -> usize {
    ((frac * len as f64) as usize).min(len)
}

fn apply(d: &Damage, data: &[u8]) -> Vec<u8> {
    let mut v = data.to_vec();
    match d {
        Damage::None => {}
        Damage::Truncate(f) => v.truncate(at(*f, v.len())),
        Damage::Flip(bits) => {
            for &(f, bit) in bits {
                if !v.is_empty() {
                    let i = at(f, v.len() - 1);
                    v[i] ^= 1 << bit;
                }
            }
        }
        Damage::Overwrite(f, bytes) => {
            let i = at(*f, v.len());
            for (j, &b) in bytes.iter().enumerate() {
                match v.get_mut(i + j) {
                    Some(x) => *x = b,
                    None => v.push(b),
                }
            }
        }
        Damage::Insert(f, bytes) => {
            let i = at(*f, v.len());
            v.splice(i..i, bytes.iter().copied());
        }
        Damage::Replace(bytes) => v = bytes.clone(),
    }
    v
}

/// Text after `damage`, invalid UTF-8 replaced (the readers take `&str`).
fn apply_text(d: &Damage, text: &str) -> String {
    String::from_utf8_lossy(&apply(d, text.as_bytes())).into_owned()
}

/// Values a user or a damaged file may give: huge and tiny numbers, NaN,
/// infinities, negatives, wrong types, unicode, line breaks, TOML syntax.
fn weird_value() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "0",
            "-1",
            "1",
            "2",
            "nan",
            "inf",
            "-inf",
            "+inf",
            "1e400",
            "-1e400",
            "1e-400",
            "1e308",
            "18446744073709551615",
            "18446744073709551616",
            "9223372036854775808",
            "-9223372036854775809",
            "100000000000",
            "4294967296",
            "1.5",
            "true",
            "\"\"",
            "\"sac\"",
            "[]",
            "[0]",
            "[65536, 65536]",
            "[100000000000]",
            "{}",
            "{ kind = 1 }",
            "\"\u{1F600}\"",
            "\"é\"",
            "\"a\nb\"",
            "'''x'''",
            "\"\\u0000\"",
            "[[1]]",
            "=",
            "\"Pendulum-v1\"",
            "\"r1es\"",
            "\"rpsa-rl\"",
            "1979-05-27",
            "0x10",
            "0o7",
            "0b1",
        ])
        .prop_map(str::to_string),
        any::<i64>().prop_map(|i| i.to_string()),
        any::<u64>().prop_map(|i| i.to_string()),
        any::<f64>().prop_map(|f| format!("{f:?}")),
        "\\PC{0,12}",
        ".{0,12}",
    ]
}

/// The dotted keys of a TOML value (`sac.batch_size`, `es.r1es.lambda`).
fn dotted_keys(prefix: &str, v: &toml::Value, out: &mut Vec<String>) {
    if let toml::Value::Table(t) = v {
        for (k, v) in t {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            out.push(key.clone());
            dotted_keys(&key, v, out);
        }
    }
}

/// Every algorithm's Pendulum-v1 preset, as TOML text.
fn preset_texts() -> &'static [String] {
    static T: OnceLock<Vec<String>> = OnceLock::new();
    T.get_or_init(|| {
        Algo::ALL
            .iter()
            .map(|&a| {
                TrainConfig::preset(a, "Pendulum-v1", 1000, 0)
                    .to_toml()
                    .expect("a preset serialises")
            })
            .collect()
    })
}

/// The dotted keys the presets have.
fn real_keys() -> &'static [String] {
    static K: OnceLock<Vec<String>> = OnceLock::new();
    K.get_or_init(|| {
        let mut out = Vec::new();
        for text in preset_texts() {
            let v: toml::Value = toml::from_str(text).expect("a preset parses");
            dotted_keys("", &v, &mut out);
        }
        out.sort();
        out.dedup();
        out
    })
}

fn key() -> impl Strategy<Value = String> {
    let n = real_keys().len();
    prop_oneof![
        3 => (0..n).prop_map(|i| real_keys()[i].clone()),
        1 => "[a-z_]{1,8}(\\.[a-z_0-9]{1,8}){0,3}",
        1 => "\\PC{0,10}",
        1 => (0..n, "[a-z]{1,4}").prop_map(|(i, s)| format!("{}.{s}", real_keys()[i])),
    ]
}

/// A `--set` string: mostly `key=value`, sometimes without `=` or with
/// spaces and line breaks.
fn set_string() -> impl Strategy<Value = String> {
    prop_oneof![
        6 => (key(), weird_value()).prop_map(|(k, v)| format!("{k}={v}")),
        1 => (key(), weird_value()).prop_map(|(k, v)| format!(" {k} = {v} ")),
        1 => key(),
        1 => (key(), weird_value()).prop_map(|(k, v)| format!("{k}=\n{v}")),
        1 => "\\PC{0,20}",
    ]
}

#[test]
fn train_config_toml_is_parsed_or_refused_by_name() {
    let n = preset_texts().len();
    let line = (key(), weird_value()).prop_map(|(k, v)| format!("{k} = {v}"));
    let strategy = (0..n, damage(), prop::option::of(line), 0.0..=1.0f64);
    check("train_config_toml", cases(), strategy, |(i, d, line, f)| {
        let mut text = apply_text(&d, &preset_texts()[i]);
        if let Some(l) = line {
            let lines: Vec<&str> = text.lines().collect();
            let at = at(f, lines.len());
            let mut out: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            out.insert(at, l);
            text = out.join("\n");
        }
        match TrainConfig::from_toml(&text) {
            Ok(cfg) => prop_assert!(cfg.validate().is_ok()),
            Err(e) => named(e.to_string(), None)?,
        }
        match TrainConfig::resolve(
            TrainConfig::preset(Algo::Sac, "Pendulum-v1", 1000, 0),
            Some(&text),
            &[],
        ) {
            Ok(cfg) => prop_assert!(cfg.validate().is_ok()),
            Err(e) => named(e.to_string(), None)?,
        }
        Ok(())
    });
}

#[test]
fn set_overrides_are_applied_or_refused_by_name() {
    let strategy = (
        prop::sample::select(Algo::ALL.to_vec()),
        prop::collection::vec(set_string(), 1..4),
    );
    check("set_overrides", cases(), strategy, |(algo, sets)| {
        let base = TrainConfig::preset(algo, "Pendulum-v1", 1000, 0);
        match TrainConfig::resolve(base, None, &sets) {
            Ok(cfg) => {
                prop_assert!(cfg.validate().is_ok());
                // What a run directory keeps reads back as the same config.
                let text = cfg
                    .to_toml()
                    .map_err(|e| TestCaseError::fail(e.to_string()))?;
                let back = TrainConfig::from_toml(&text);
                prop_assert!(back.is_ok(), "{text}: {:?}", back.err());
            }
            Err(e) => {
                let msg = e.to_string();
                named(msg.clone(), None)?;
                // A single bad `key=value` is named by its key (or its text).
                if let [one] = sets.as_slice()
                    && let Some((k, _)) = one.split_once('=')
                {
                    let k = k.trim();
                    // The field, or the table that holds it (a tagged table
                    // such as `es.lambda` names itself).
                    let (parent, last) = k.rsplit_once('.').unwrap_or(("", k));
                    prop_assert!(
                        k.is_empty()
                            || !k.is_ascii()
                            || msg.contains(last)
                            || (!parent.is_empty() && msg.contains(parent))
                            || msg.contains(one.as_str())
                            || msg.contains("--set"),
                        "{msg:?} does not name {k:?}"
                    );
                }
            }
        }
        Ok(())
    });
}

/// The committed experiment files.
fn spec_texts() -> &'static [String] {
    static T: OnceLock<Vec<String>> = OnceLock::new();
    T.get_or_init(|| {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/experiments");
        let mut out: Vec<String> = std::fs::read_dir(&dir)
            .expect("configs/experiments")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .map(|p| std::fs::read_to_string(p).expect("an experiment file"))
            .collect();
        out.sort();
        assert!(!out.is_empty(), "no experiment file in {}", dir.display());
        out
    })
}

#[test]
fn grid_specs_are_parsed_or_refused_by_name() {
    let n = spec_texts().len();
    let line = (
        prop_oneof![
            prop::sample::select(vec![
                "algos",
                "envs",
                "seeds",
                "steps",
                "until",
                "out",
                "parallel",
                "overrides",
                "[overrides]",
                "[env_overrides]",
                "[algo_overrides]",
                "[env_overrides.Hopper-v5]",
            ])
            .prop_map(str::to_string),
            key(),
        ],
        weird_value(),
    )
        .prop_map(|(k, v)| format!("{k} = {v}"));
    let strategy = (0..n, damage(), prop::option::of(line), 0.0..=1.0f64);
    check("grid_spec", cases(), strategy, |(i, d, line, f)| {
        let mut text = apply_text(&d, &spec_texts()[i]);
        if let Some(l) = line {
            let pos = at(f, text.len());
            let pos = (0..=pos)
                .rev()
                .find(|&p| text.is_char_boundary(p))
                .unwrap_or(0);
            text.insert_str(pos, &format!("\n{l}\n"));
        }
        match ExperimentSpec::parse(&text) {
            Ok(spec) => {
                let plan = spec.plan();
                prop_assert!(!plan.is_empty());
                prop_assert_eq!(
                    plan.len(),
                    spec.envs.len() * spec.algos.len() * spec.seeds.len()
                );
            }
            Err(e) => named(e.to_string(), None)?,
        }
        Ok(())
    });
}

/// A real run: SAC with small networks and buffer, trained through the
/// library for a few hundred Pendulum-v1 steps past its first gradient
/// step; its directory holds a checkpoint.
struct RealRun {
    _tmp: tempfile::TempDir,
    dir: PathBuf,
    checkpoint: Vec<u8>,
    decoded: Checkpoint,
    logs: Vec<(PathBuf, Vec<u8>)>,
}

fn real_run() -> &'static RealRun {
    static R: OnceLock<RealRun> = OnceLock::new();
    R.get_or_init(|| {
        let tmp = tempfile::tempdir().expect("a temporary directory");
        let dir = tmp.path().join("run");
        let sets: Vec<String> = [
            "sac.hidden=[8, 8]",
            "sac.batch_size=16",
            "sac.learning_starts=100",
            "sac.buffer_size=400",
            "es.r1es.lambda=4",
            "eval.every_steps=200",
            "eval.episodes=1",
            "checkpoint_every_steps=200",
            "threads=1",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let cfg = TrainConfig::resolve(
            TrainConfig::preset(Algo::Sac, "Pendulum-v1", 400, 3),
            None,
            &sets,
        )
        .expect("the small config");
        let mut t = Trainer::create(cfg, &dir).expect("a trainer");
        t.run(|_| {}).expect("the run");
        drop(t);
        let rd = RunDir::new(&dir);
        let checkpoint = std::fs::read(rd.checkpoint()).expect("a checkpoint");
        let decoded = Checkpoint::from_bytes(&rd.checkpoint(), &checkpoint).expect("it decodes");
        let logs = [rd.metrics(), rd.eval(), rd.timing()]
            .into_iter()
            .map(|p| {
                let b = std::fs::read(&p).expect("a log");
                (p, b)
            })
            .collect();
        RealRun {
            _tmp: tmp,
            dir,
            checkpoint,
            decoded,
            logs,
        }
    })
}

#[test]
fn checkpoint_bytes_are_decoded_or_refused_by_name() {
    let run = real_run();
    let path = run.dir.join(RunDir::CHECKPOINT);
    check("checkpoint_bytes", cases(), damage(), |d| {
        let bytes = apply(&d, &run.checkpoint);
        match Checkpoint::from_bytes(&path, &bytes) {
            Ok(ck) => prop_assert_eq!(ck.to_bytes(), bytes),
            Err(e) => named(e.to_string(), Some(RunDir::CHECKPOINT))?,
        }
        Ok(())
    });
}

/// A section of the real checkpoint damaged, the container intact (its
/// digest recomputed): what the learner's and the buffer's decoders get.
#[test]
fn checkpoint_sections_are_decoded_or_refused() {
    let run = real_run();
    let names: Vec<String> = ["sac", "buffer"]
        .iter()
        .map(|s| s.to_string())
        .filter(|n| run.decoded.get(n).is_some())
        .collect();
    assert_eq!(names.len(), 2, "sections: {:?}", run.decoded.sections);
    let strategy = (prop::sample::select(names), damage());
    check("checkpoint_sections", cases(), strategy, |(name, d)| {
        let bytes = apply(&d, run.decoded.get(&name).unwrap_or_default());
        let msg = match name.as_str() {
            "sac" => rpsa_agents::learner::load("sac", &bytes)
                .err()
                .map(|e| e.to_string()),
            _ => rpsa_agents::ReplayBuffer::from_bytes(&bytes)
                .err()
                .map(|e| e.to_string()),
        };
        if let Some(m) = msg {
            named(m, None)?;
        }
        Ok(())
    });
}

/// A copy of the real run whose checkpoint has one damaged section (its
/// digest recomputed) resumes or is refused with a message naming the
/// checkpoint; nothing panics.
#[test]
fn a_run_with_a_damaged_checkpoint_section_resumes_or_is_refused() {
    let run = real_run();
    let names: Vec<String> = run
        .decoded
        .sections
        .iter()
        .map(|(n, _)| n.clone())
        .collect();
    let tmp = tempfile::tempdir().expect("a temporary directory");
    let files: Vec<(String, Vec<u8>)> = std::fs::read_dir(&run.dir)
        .expect("the run")
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file() && e.file_name() != RunDir::CHECKPOINT)
        .map(|e| {
            let b = std::fs::read(e.path()).expect("a run file");
            (e.file_name().to_string_lossy().into_owned(), b)
        })
        .collect();
    let counter = AtomicU64::new(0);
    let n = (cases() / 50).max(4);
    let strategy = (prop::sample::select(names), damage());
    check("checkpoint_resume", n, strategy, |(name, d)| {
        let dir = tmp
            .path()
            .join(format!("r{}", counter.fetch_add(1, Ordering::Relaxed)));
        std::fs::create_dir(&dir).map_err(|e| TestCaseError::fail(e.to_string()))?;
        for (f, b) in &files {
            std::fs::write(dir.join(f), b).map_err(|e| TestCaseError::fail(e.to_string()))?;
        }
        let mut ck = run.decoded.clone();
        for (n, b) in ck.sections.iter_mut() {
            if *n == name {
                *b = apply(&d, b);
            }
        }
        std::fs::write(dir.join(RunDir::CHECKPOINT), ck.to_bytes())
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        match Trainer::resume(&dir) {
            Ok(t) => drop(t),
            Err(e) => named(e.to_string(), None)?,
        }
        std::fs::remove_dir_all(&dir).map_err(|e| TestCaseError::fail(e.to_string()))?;
        Ok(())
    });
}

/// A JSONL line: a real record, or a damaged one.
fn jsonl_text() -> impl Strategy<Value = (usize, Vec<(Damage, usize)>)> {
    let n = 3usize;
    (0..n, prop::collection::vec((damage(), 0usize..64), 0..3))
}

/// A real log with up to three of its lines damaged.
fn damaged_log(i: usize, damages: &[(Damage, usize)]) -> Vec<u8> {
    let (_, text) = &real_run().logs[i];
    let mut lines: Vec<Vec<u8>> = text.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
    for (d, at) in damages {
        let k = at % lines.len();
        lines[k] = apply(d, &lines[k]);
    }
    lines.join(&b'\n')
}

#[test]
fn jsonl_logs_are_read_or_refused_naming_file_and_line() {
    let tmp = tempfile::tempdir().expect("a temporary directory");
    let path = tmp.path().join(RunDir::EVAL);
    check("jsonl_logs", cases(), jsonl_text(), |(i, damages)| {
        let bytes = damaged_log(i, &damages);
        std::fs::write(&path, &bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
        match rpsa_results::run::read_jsonl(&path) {
            Ok(rows) => {
                let complete = bytes.iter().filter(|&&b| b == b'\n').count();
                prop_assert!(rows.len() <= complete);
            }
            Err(e) => {
                let msg = e.to_string();
                named(msg.clone(), Some(RunDir::EVAL))?;
                prop_assert!(msg.contains("line ") || msg.contains("UTF-8"), "{msg}");
            }
        }
        let cut = rpsa_results::run::cut_last_line(&path);
        prop_assert!(cut.is_ok());
        prop_assert_eq!(
            cut.unwrap_or_default().is_some(),
            !bytes.ends_with(b"\n")
                && !bytes
                    .iter()
                    .rev()
                    .take_while(|&&b| b != b'\n')
                    .all(u8::is_ascii_whitespace)
        );
        Ok(())
    });
}

/// `RunDir::check_logs` over damaged logs and any recorded lengths: `Ok`,
/// or an error naming the log.
#[test]
fn run_logs_are_checked_or_refused_naming_the_log() {
    let tmp = tempfile::tempdir().expect("a temporary directory");
    let rd = RunDir::new(tmp.path());
    let offsets = (
        prop::collection::vec(prop_oneof![0u64..4096, any::<u64>()], 5),
        prop::collection::vec((0..3usize, damage(), 0usize..64), 0..3),
    );
    check("run_logs", cases(), offsets, |(o, damages)| {
        for (i, (path, _)) in real_run().logs.iter().enumerate() {
            let ds: Vec<(Damage, usize)> = damages
                .iter()
                .filter(|(j, _, _)| *j == i)
                .map(|(_, d, at)| (d.clone(), *at))
                .collect();
            let name = path.file_name().unwrap_or_default();
            std::fs::write(rd.file(&name.to_string_lossy()), damaged_log(i, &ds))
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
        }
        let offsets = LogOffsets {
            metrics_bytes: o[0],
            metrics_csv_bytes: 0,
            eval_bytes: o[2],
            eval_csv_bytes: 0,
            timing_bytes: o[4],
            tensorboard: None,
        };
        if let Err(e) = rd.check_logs(&offsets) {
            let msg = e.to_string();
            named(msg.clone(), None)?;
            prop_assert!(msg.contains(".jsonl"), "{msg:?} names no log");
        }
        Ok(())
    });
}

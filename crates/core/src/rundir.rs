//! The run directory: the one place that knows its files.
//!
//! `rpsa train` writes one directory per run; `rpsa resume`, the results
//! readers (plots, reports) and the grid runner read it. Its contract:
//!
//! | file | written by | content |
//! |---|---|---|
//! | `config.toml` | create | the resolved `TrainConfig` |
//! | `meta.json` | create; the first checkpoint after a move to another instruction set | program, version, algo, env, seed, machine (instruction set, CPU); `isa_changes`: each such move (step, from, to) |
//! | `checkpoint.bin` | each checkpoint (atomic) | everything to continue bit-exactly, including the byte lengths of the logs below |
//! | `metrics.jsonl` / `metrics.csv` | each generation | one record per generation |
//! | `eval.jsonl` / `eval.csv` | each evaluation | one record per evaluation |
//! | `timing.jsonl` | each generation | wall-clock seconds per phase |
//! | `tensorboard/events.out.tfevents.*` | with `[log] tensorboard`: each record of the three logs above | the records as TensorBoard scalars ([`crate::tensorboard`]) |
//!
//! The logs are appended to; a checkpoint records their lengths
//! ([`LogOffsets`]) and a resumed run cuts them back to those lengths, so a
//! run killed between checkpoints loses nothing that its checkpoint does not
//! also hold. The event file is kept the same way, by its length and
//! SHA-256 ([`EventMark`]); its records past the checkpoint are left behind
//! in a new file ([`EventWriter::open`]).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::fsio::FsError;
use crate::observers::{CsvWriter, JsonlWriter};
use crate::tensorboard::{EventMark, EventWriter};
use crate::{Metrics, atomic_write};

/// A run directory (a path; nothing is opened until asked).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    root: PathBuf,
}

impl RunDir {
    pub const CONFIG: &'static str = "config.toml";
    pub const META: &'static str = "meta.json";
    pub const CHECKPOINT: &'static str = "checkpoint.bin";
    pub const METRICS: &'static str = "metrics.jsonl";
    pub const METRICS_CSV: &'static str = "metrics.csv";
    pub const EVAL: &'static str = "eval.jsonl";
    pub const EVAL_CSV: &'static str = "eval.csv";
    pub const TIMING: &'static str = "timing.jsonl";
    /// The folder of the TensorBoard event file (`[log] tensorboard`).
    pub const TENSORBOARD: &'static str = "tensorboard";
    /// Every file a run writes (what a grid removes of a run killed before
    /// its first checkpoint).
    pub const FILES: [&'static str; 8] = [
        Self::CONFIG,
        Self::META,
        Self::CHECKPOINT,
        Self::METRICS,
        Self::METRICS_CSV,
        Self::EVAL,
        Self::EVAL_CSV,
        Self::TIMING,
    ];

    pub fn new(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    pub fn path(&self) -> &Path {
        &self.root
    }

    pub fn file(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }
    pub fn config(&self) -> PathBuf {
        self.file(Self::CONFIG)
    }
    pub fn meta(&self) -> PathBuf {
        self.file(Self::META)
    }
    pub fn checkpoint(&self) -> PathBuf {
        self.file(Self::CHECKPOINT)
    }
    pub fn metrics(&self) -> PathBuf {
        self.file(Self::METRICS)
    }
    pub fn eval(&self) -> PathBuf {
        self.file(Self::EVAL)
    }
    pub fn timing(&self) -> PathBuf {
        self.file(Self::TIMING)
    }
    pub fn tensorboard(&self) -> PathBuf {
        self.file(Self::TENSORBOARD)
    }

    /// Whether a run has been started here (a checkpoint or metrics exist).
    pub fn holds_run(&self) -> bool {
        self.checkpoint().exists() || self.metrics().exists()
    }

    /// Removes the run's own files ([`Self::FILES`] and the TensorBoard event
    /// files of `tensorboard/`), so that a new run can start here; anything
    /// else in the directory stays. The caller holds the run's lock.
    pub fn remove_run(&self) -> Result<(), FsError> {
        let remove = |path: PathBuf| match std::fs::remove_file(&path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(source) => Err(FsError::Write { path, source }),
        };
        for name in Self::FILES {
            remove(self.file(name))?;
        }
        if let Ok(entries) = std::fs::read_dir(self.tensorboard()) {
            for entry in entries.flatten() {
                if crate::tensorboard::is_event_file(&entry.file_name().to_string_lossy()) {
                    remove(entry.path())?;
                }
            }
        }
        Ok(())
    }

    /// Creates the directory (and its parents).
    pub fn create(&self) -> Result<(), FsError> {
        std::fs::create_dir_all(&self.root).map_err(|source| FsError::Write {
            path: self.root.clone(),
            source,
        })
    }

    /// Writes `config.toml` atomically.
    pub fn write_config(&self, toml_text: &str) -> Result<(), FsError> {
        atomic_write(&self.config(), toml_text.as_bytes())
    }

    /// Reads `meta.json`; `None` when there is none (a directory made by
    /// hand or by another program), an error naming it when it is not JSON.
    pub fn read_meta(&self) -> Result<Option<serde_json::Value>, FsError> {
        let path = self.meta();
        match std::fs::read(&path) {
            Ok(bytes) => serde_json::from_slice(&bytes)
                .map(Some)
                .map_err(|e| FsError::NotJson {
                    path,
                    reason: e.to_string(),
                }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(source) => Err(FsError::Read { path, source }),
        }
    }

    /// Writes `meta.json` atomically.
    pub fn write_meta(&self, meta: &serde_json::Value) -> Result<(), FsError> {
        let text = serde_json::to_string_pretty(meta).unwrap_or_else(|_| "{}".into());
        atomic_write(&self.meta(), text.as_bytes())
    }

    /// Checks, before anything is written, that every log holds the records
    /// its checkpoint recorded: at least `offsets` bytes, ending at a line
    /// break, each JSONL line up to there a JSON object. What lies beyond
    /// (lines written after the checkpoint, a cut last line) is what
    /// [`open_logs`](Self::open_logs) cuts off. A log that is shorter, cut
    /// inside a record or unreadable before its offset cannot be repaired:
    /// the error names the file and the line, and no file is touched.
    pub fn check_logs(&self, offsets: &LogOffsets) -> Result<(), FsError> {
        let logs = [
            (self.metrics(), offsets.metrics_bytes, true),
            (
                self.file(Self::METRICS_CSV),
                offsets.metrics_csv_bytes,
                false,
            ),
            (self.eval(), offsets.eval_bytes, true),
            (self.file(Self::EVAL_CSV), offsets.eval_csv_bytes, false),
            (self.timing(), offsets.timing_bytes, true),
        ];
        for (path, keep, jsonl) in logs {
            if keep == 0 {
                continue;
            }
            let bad = |reason: String| FsError::Log {
                path: path.clone(),
                reason,
            };
            let bytes = match std::fs::read(&path) {
                Ok(b) => b,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                    return Err(bad(format!(
                        "missing; the checkpoint recorded {keep} bytes of it, so the run cannot \
                         continue from that checkpoint"
                    )));
                }
                Err(source) => return Err(FsError::Read { path, source }),
            };
            let keep = keep as usize;
            if bytes.len() < keep {
                return Err(bad(format!(
                    "holds {} bytes where the checkpoint recorded {keep}: records written before \
                     the checkpoint are gone, so the run cannot continue from it",
                    bytes.len()
                )));
            }
            if bytes[keep - 1] != b'\n' {
                return Err(bad(format!(
                    "the checkpoint's length ({keep} bytes) ends inside a record"
                )));
            }
            if jsonl {
                // The records up to the checkpoint, its last line break left out.
                for (i, line) in bytes[..keep - 1].split(|&b| b == b'\n').enumerate() {
                    let ok = serde_json::from_slice::<serde_json::Value>(line)
                        .is_ok_and(|v| v.is_object());
                    if !ok {
                        return Err(bad(format!(
                            "line {} (before the checkpoint) is not a JSON record",
                            i + 1
                        )));
                    }
                }
            }
        }
        if let Some(mark) = &offsets.tensorboard {
            EventWriter::check(&self.tensorboard(), mark)?;
        }
        Ok(())
    }

    /// Opens the logs for appending, cut back to `offsets` (zero: new
    /// files), after [`check_logs`](Self::check_logs): a log that cannot be
    /// cut back to its checkpoint is an error and nothing is touched.
    /// `tensorboard`: also write every record to the event file of
    /// `tensorboard/` (continued from `offsets.tensorboard`; begun afresh
    /// when the checkpoint has none).
    pub fn open_logs(
        &self,
        offsets: &LogOffsets,
        metrics_columns: &[&str],
        eval_columns: &[&str],
        tensorboard: bool,
    ) -> Result<RunLogs, FsError> {
        if tensorboard {
            self.check_logs(offsets)?;
        } else {
            // An event file the run no longer writes is left as it is.
            self.check_logs(&LogOffsets {
                tensorboard: None,
                ..offsets.clone()
            })?;
        }
        let cols = |c: &[&str]| c.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        Ok(RunLogs {
            metrics: JsonlWriter::open(&self.metrics(), offsets.metrics_bytes)?,
            metrics_csv: CsvWriter::open(
                &self.file(Self::METRICS_CSV),
                cols(metrics_columns),
                offsets.metrics_csv_bytes,
            )?,
            eval: JsonlWriter::open(&self.eval(), offsets.eval_bytes)?,
            eval_csv: CsvWriter::open(
                &self.file(Self::EVAL_CSV),
                cols(eval_columns),
                offsets.eval_csv_bytes,
            )?,
            timing: JsonlWriter::open(&self.timing(), offsets.timing_bytes)?,
            tensorboard: match tensorboard {
                true => Some(self.open_event_file(offsets)?),
                false => None,
            },
        })
    }

    /// The event file, continued from the checkpoint's mark; without one
    /// (a new run, or one that turns the file on at a resume) a new file
    /// that begins with the records the logs hold up to the checkpoint.
    fn open_event_file(&self, offsets: &LogOffsets) -> Result<EventWriter, FsError> {
        if let Some(mark) = &offsets.tensorboard {
            return EventWriter::open(&self.tensorboard(), Some(mark));
        }
        let mut w = EventWriter::open(&self.tensorboard(), None)?;
        for (path, keep) in [
            (self.eval(), offsets.eval_bytes),
            (self.metrics(), offsets.metrics_bytes),
            (self.timing(), offsets.timing_bytes),
        ] {
            if keep == 0 {
                continue;
            }
            let bytes = crate::fsio::read(&path)?;
            // check_logs has seen these lines: JSON objects, the last one
            // ending at `keep`.
            for line in bytes[..keep as usize - 1].split(|&b| b == b'\n') {
                let v: serde_json::Value =
                    serde_json::from_slice(line).map_err(|e| FsError::NotJson {
                        path: path.clone(),
                        reason: e.to_string(),
                    })?;
                let mut m = Metrics::new();
                for (k, x) in v.as_object().into_iter().flatten() {
                    // null: a value that was not finite.
                    m.set(k.clone(), x.as_f64().unwrap_or(f64::NAN));
                }
                w.write(m.get("step").unwrap_or(0.0) as i64, &m)?;
            }
        }
        Ok(w)
    }
}

/// Byte lengths of a run's logs at a checkpoint. The field names are those
/// of the checkpoints written before this type existed (it is flattened
/// into the trainer's counters).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LogOffsets {
    pub metrics_bytes: u64,
    pub metrics_csv_bytes: u64,
    pub eval_bytes: u64,
    pub eval_csv_bytes: u64,
    pub timing_bytes: u64,
    /// The event file's, for a run that writes one (left out otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tensorboard: Option<EventMark>,
}

/// The open logs of a run.
pub struct RunLogs {
    metrics: JsonlWriter,
    metrics_csv: CsvWriter,
    eval: JsonlWriter,
    eval_csv: CsvWriter,
    timing: JsonlWriter,
    /// Every record above, as TensorBoard scalars at its `step`.
    tensorboard: Option<EventWriter>,
}

impl RunLogs {
    /// One generation's record, to `metrics.jsonl` and `metrics.csv`.
    pub fn write_metrics(&mut self, m: &Metrics) -> Result<(), FsError> {
        self.metrics.write(m)?;
        self.metrics_csv.write(m)?;
        self.observe(m)
    }

    /// One evaluation's record, to `eval.jsonl` and `eval.csv`.
    pub fn write_eval(&mut self, m: &Metrics) -> Result<(), FsError> {
        self.eval.write(m)?;
        self.eval_csv.write(m)?;
        self.observe(m)
    }

    /// One generation's timings, to `timing.jsonl`.
    pub fn write_timing(&mut self, m: &Metrics) -> Result<(), FsError> {
        self.timing.write(m)?;
        self.observe(m)
    }

    /// Hands a record to the event file (if any), at its `step`.
    fn observe(&mut self, m: &Metrics) -> Result<(), FsError> {
        match self.tensorboard.as_mut() {
            Some(tb) => tb.write(m.get("step").unwrap_or(0.0) as i64, m),
            None => Ok(()),
        }
    }

    /// Makes what was written visible to readers (TensorBoard watching the
    /// event file) without the fsyncs of [`sync`](Self::sync).
    pub fn flush(&mut self) -> Result<(), FsError> {
        match self.tensorboard.as_mut() {
            Some(tb) => tb.flush(),
            None => Ok(()),
        }
    }

    /// Flushes and fsyncs every log; their lengths.
    pub fn sync(&mut self) -> Result<LogOffsets, FsError> {
        Ok(LogOffsets {
            metrics_bytes: self.metrics.sync()?,
            metrics_csv_bytes: self.metrics_csv.sync()?,
            eval_bytes: self.eval.sync()?,
            eval_csv_bytes: self.eval_csv.sync()?,
            timing_bytes: self.timing.sync()?,
            tensorboard: match self.tensorboard.as_mut() {
                Some(tb) => Some(tb.sync()?),
                None => None,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logs_that_lost_records_before_the_checkpoint_are_refused_untouched() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = RunDir::new(tmp.path().join("run"));
        dir.create().unwrap();
        let mut logs = dir
            .open_logs(&LogOffsets::default(), &["a"], &["b"], false)
            .unwrap();
        let mut m = Metrics::new();
        m.set("a", 1.0);
        for _ in 0..3 {
            logs.write_metrics(&m).unwrap();
            logs.write_eval(&m).unwrap();
            logs.write_timing(&m).unwrap();
        }
        let off = logs.sync().unwrap();
        drop(logs);
        let snapshot = |d: &RunDir| -> Vec<(String, Vec<u8>)> {
            let mut v: Vec<_> = std::fs::read_dir(d.path())
                .unwrap()
                .map(|e| {
                    let p = e.unwrap().path();
                    (p.display().to_string(), std::fs::read(&p).unwrap())
                })
                .collect();
            v.sort();
            v
        };
        let whole = std::fs::read(dir.metrics()).unwrap();
        type Damage = Box<dyn Fn(&Path)>;
        let cases: [(&str, Damage, &str); 4] = [
            (
                "emptied",
                Box::new(|p| std::fs::write(p, b"").unwrap()),
                "holds 0 bytes",
            ),
            (
                "deleted",
                Box::new(|p| std::fs::remove_file(p).unwrap()),
                "missing",
            ),
            (
                "cut in its last record",
                Box::new(|p| {
                    let b = std::fs::read(p).unwrap();
                    std::fs::write(p, &b[..b.len() - 3]).unwrap()
                }),
                "holds",
            ),
            (
                "garbled",
                Box::new(|p| {
                    let mut b = std::fs::read(p).unwrap();
                    b[0] = b'#';
                    std::fs::write(p, &b).unwrap()
                }),
                "line 1",
            ),
        ];
        for (what, damage, says) in cases {
            std::fs::write(dir.metrics(), &whole).unwrap();
            damage(&dir.metrics());
            let before = snapshot(&dir);
            let e = match dir.open_logs(&off, &["a"], &["b"], false) {
                Err(e) => e.to_string(),
                Ok(_) => panic!("{what}: accepted"),
            };
            assert!(
                e.contains("metrics.jsonl")
                    && e.contains(says)
                    && e.contains("nothing was changed"),
                "{what}: {e}"
            );
            assert_eq!(snapshot(&dir), before, "{what}: a file changed");
        }
        // Lines after the checkpoint (a crash before the next one) are cut.
        std::fs::write(dir.metrics(), &whole).unwrap();
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(dir.metrics())
            .unwrap();
        std::io::Write::write_all(&mut f, b"{\"a\":2}\n{\"a\":").unwrap();
        drop(f);
        drop(dir.open_logs(&off, &["a"], &["b"], false).unwrap());
        assert_eq!(std::fs::read(dir.metrics()).unwrap(), whole);
    }

    #[test]
    fn offsets_without_an_event_file_serialise_as_before() {
        let off = LogOffsets {
            metrics_bytes: 1,
            metrics_csv_bytes: 2,
            eval_bytes: 3,
            eval_csv_bytes: 4,
            timing_bytes: 5,
            tensorboard: None,
        };
        let text = serde_json::to_string(&off).unwrap();
        assert_eq!(
            text,
            r#"{"metrics_bytes":1,"metrics_csv_bytes":2,"eval_bytes":3,"eval_csv_bytes":4,"timing_bytes":5}"#
        );
        assert_eq!(serde_json::from_str::<LogOffsets>(&text).unwrap(), off);
        let on = LogOffsets {
            tensorboard: Some(EventMark {
                bytes: 9,
                sha256: "ab".into(),
            }),
            ..off
        };
        let text = serde_json::to_string(&on).unwrap();
        assert!(
            text.ends_with(r#""tensorboard":{"bytes":9,"sha256":"ab"}}"#),
            "{text}"
        );
        assert_eq!(serde_json::from_str::<LogOffsets>(&text).unwrap(), on);
    }

    #[test]
    fn records_logged_before_the_event_file_was_turned_on_go_into_it() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = RunDir::new(tmp.path().join("run"));
        dir.create().unwrap();
        let mut logs = dir
            .open_logs(&LogOffsets::default(), &["step"], &["step"], false)
            .unwrap();
        let mut m = Metrics::new();
        m.set("step", 10.0)
            .set("charts/x", 1.5)
            .set("losses/y", f64::NAN);
        logs.write_metrics(&m).unwrap();
        let mut e = Metrics::new();
        e.set("step", 0.0).set("eval/return", -3.0);
        logs.write_eval(&e).unwrap();
        let at = logs.sync().unwrap();
        // Written after the checkpoint: cut, and in no event.
        m.set("step", 20.0);
        logs.write_metrics(&m).unwrap();
        logs.sync().unwrap();
        drop(logs);
        assert!(!dir.tensorboard().exists());
        let mut logs = dir.open_logs(&at, &["step"], &["step"], true).unwrap();
        m.set("step", 30.0).set("charts/x", 2.5);
        logs.write_metrics(&m).unwrap();
        let mark = logs.sync().unwrap().tensorboard.unwrap();
        drop(logs);
        let files: Vec<_> = std::fs::read_dir(dir.tensorboard())
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        assert_eq!(files.len(), 1);
        assert_eq!(std::fs::metadata(&files[0]).unwrap().len(), mark.bytes);
        let events = crate::tensorboard::read_events(&files[0]).unwrap();
        let got: Vec<(i64, Vec<(String, f32)>)> = events[1..]
            .iter()
            .map(|e| (e.step, e.scalars.clone()))
            .collect();
        assert_eq!(
            got,
            vec![
                (0, vec![("eval/return".to_string(), -3.0)]),
                (10, vec![("charts/x".to_string(), 1.5)]),
                (30, vec![("charts/x".to_string(), 2.5)]),
            ]
        );
    }

    #[test]
    fn logs_are_cut_back_to_the_checkpointed_offsets() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = RunDir::new(tmp.path().join("run"));
        dir.create().unwrap();
        assert!(!dir.holds_run());
        let mut logs = dir
            .open_logs(&LogOffsets::default(), &["step"], &["step"], false)
            .unwrap();
        let mut m = Metrics::new();
        m.set("step", 1.0);
        logs.write_metrics(&m).unwrap();
        logs.write_eval(&m).unwrap();
        let at = logs.sync().unwrap();
        m.set("step", 2.0);
        logs.write_metrics(&m).unwrap();
        logs.write_eval(&m).unwrap();
        logs.sync().unwrap();
        drop(logs);
        assert!(dir.holds_run());
        let logs = dir.open_logs(&at, &["step"], &["step"], false).unwrap();
        drop(logs);
        let text = std::fs::read_to_string(dir.metrics()).unwrap();
        assert_eq!(text.lines().count(), 1, "{text}");
        assert!(text.contains("\"step\":1"), "{text}");
        let csv = std::fs::read_to_string(dir.file(RunDir::EVAL_CSV)).unwrap();
        assert_eq!(csv.lines().count(), 2, "header and one row: {csv}");
    }
}

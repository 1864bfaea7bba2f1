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
//!
//! The logs are appended to; a checkpoint records their lengths
//! ([`LogOffsets`]) and a resumed run cuts them back to those lengths, so a
//! run killed between checkpoints loses nothing that its checkpoint does not
//! also hold.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::fsio::FsError;
use crate::observers::{CsvWriter, JsonlWriter};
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

    /// Whether a run has been started here (a checkpoint or metrics exist).
    pub fn holds_run(&self) -> bool {
        self.checkpoint().exists() || self.metrics().exists()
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

    /// Opens the logs for appending, cut back to `offsets` (zero: new files).
    pub fn open_logs(
        &self,
        offsets: &LogOffsets,
        metrics_columns: &[&str],
        eval_columns: &[&str],
    ) -> Result<RunLogs, FsError> {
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
        })
    }
}

/// Byte lengths of a run's logs at a checkpoint. The field names are those
/// of the checkpoints written before this type existed (it is flattened
/// into the trainer's counters).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LogOffsets {
    pub metrics_bytes: u64,
    pub metrics_csv_bytes: u64,
    pub eval_bytes: u64,
    pub eval_csv_bytes: u64,
    pub timing_bytes: u64,
}

/// The open logs of a run.
pub struct RunLogs {
    metrics: JsonlWriter,
    metrics_csv: CsvWriter,
    eval: JsonlWriter,
    eval_csv: CsvWriter,
    timing: JsonlWriter,
}

impl RunLogs {
    /// One generation's record, to `metrics.jsonl` and `metrics.csv`.
    pub fn write_metrics(&mut self, m: &Metrics) -> Result<(), FsError> {
        self.metrics.write(m)?;
        self.metrics_csv.write(m)
    }

    /// One evaluation's record, to `eval.jsonl` and `eval.csv`.
    pub fn write_eval(&mut self, m: &Metrics) -> Result<(), FsError> {
        self.eval.write(m)?;
        self.eval_csv.write(m)
    }

    /// One generation's timings, to `timing.jsonl`.
    pub fn write_timing(&mut self, m: &Metrics) -> Result<(), FsError> {
        self.timing.write(m)
    }

    /// Flushes and fsyncs every log; their lengths.
    pub fn sync(&mut self) -> Result<LogOffsets, FsError> {
        Ok(LogOffsets {
            metrics_bytes: self.metrics.sync()?,
            metrics_csv_bytes: self.metrics_csv.sync()?,
            eval_bytes: self.eval.sync()?,
            eval_csv_bytes: self.eval_csv.sync()?,
            timing_bytes: self.timing.sync()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logs_are_cut_back_to_the_checkpointed_offsets() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = RunDir::new(tmp.path().join("run"));
        dir.create().unwrap();
        assert!(!dir.holds_run());
        let mut logs = dir
            .open_logs(&LogOffsets::default(), &["step"], &["step"])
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
        let logs = dir.open_logs(&at, &["step"], &["step"]).unwrap();
        drop(logs);
        let text = std::fs::read_to_string(dir.metrics()).unwrap();
        assert_eq!(text.lines().count(), 1, "{text}");
        assert!(text.contains("\"step\":1"), "{text}");
        let csv = std::fs::read_to_string(dir.file(RunDir::EVAL_CSV)).unwrap();
        assert_eq!(csv.lines().count(), 2, "header and one row: {csv}");
    }
}

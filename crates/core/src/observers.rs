//! Metric sinks: JSON Lines and CSV files that can be cut back to a known
//! length when a run resumes from a checkpoint, so a resumed run's files end
//! exactly like an uninterrupted run's.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::fsio::FsError;
use crate::metrics::Metrics;

/// Appends one JSON object per line.
pub struct JsonlWriter {
    path: PathBuf,
    out: BufWriter<File>,
    bytes: u64,
}

fn werr(path: &Path) -> impl Fn(std::io::Error) -> FsError + '_ {
    move |source| FsError::Write {
        path: path.to_path_buf(),
        source,
    }
}

/// Opens `path` for appending after cutting it to `keep_bytes` (0: start afresh).
fn open_at(path: &Path, keep_bytes: u64) -> Result<File, FsError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(werr(path))?;
    }
    let f = OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .read(true)
        .open(path)
        .map_err(werr(path))?;
    f.set_len(keep_bytes).map_err(werr(path))?;
    let mut f = f;
    use std::io::Seek;
    f.seek(std::io::SeekFrom::End(0)).map_err(werr(path))?;
    Ok(f)
}

impl JsonlWriter {
    /// Opens `path`, keeping its first `keep_bytes` bytes.
    pub fn open(path: &Path, keep_bytes: u64) -> Result<Self, FsError> {
        let f = open_at(path, keep_bytes)?;
        Ok(Self {
            path: path.to_path_buf(),
            out: BufWriter::new(f),
            bytes: keep_bytes,
        })
    }

    pub fn write_value(&mut self, v: &serde_json::Value) -> Result<(), FsError> {
        let mut line = v.to_string();
        line.push('\n');
        self.out
            .write_all(line.as_bytes())
            .map_err(werr(&self.path))?;
        self.bytes += line.len() as u64;
        Ok(())
    }

    pub fn write(&mut self, m: &Metrics) -> Result<(), FsError> {
        self.write_value(&m.to_json())
    }

    /// Flushes and fsyncs; returns the file length (to store in a checkpoint).
    pub fn sync(&mut self) -> Result<u64, FsError> {
        self.out.flush().map_err(werr(&self.path))?;
        self.out.get_ref().sync_data().map_err(werr(&self.path))?;
        Ok(self.bytes)
    }

    pub fn len_bytes(&self) -> u64 {
        self.bytes
    }
}

/// A CSV file with a fixed header (the keys of the first record); later
/// records give their values for those keys (empty where absent).
pub struct CsvWriter {
    path: PathBuf,
    out: BufWriter<File>,
    header: Vec<String>,
    bytes: u64,
}

impl CsvWriter {
    /// Opens `path` keeping `keep_bytes`; `header` is the column list.
    pub fn open(path: &Path, header: Vec<String>, keep_bytes: u64) -> Result<Self, FsError> {
        let f = open_at(path, keep_bytes)?;
        let mut w = Self {
            path: path.to_path_buf(),
            out: BufWriter::new(f),
            header,
            bytes: keep_bytes,
        };
        if keep_bytes == 0 {
            let line = format!("{}\n", w.header.join(","));
            w.out.write_all(line.as_bytes()).map_err(werr(&w.path))?;
            w.bytes += line.len() as u64;
        }
        Ok(w)
    }

    pub fn write(&mut self, m: &Metrics) -> Result<(), FsError> {
        let cells: Vec<String> = self
            .header
            .iter()
            .map(|k| m.get(k).map(|v| format!("{v}")).unwrap_or_default())
            .collect();
        let line = format!("{}\n", cells.join(","));
        self.out
            .write_all(line.as_bytes())
            .map_err(werr(&self.path))?;
        self.bytes += line.len() as u64;
        Ok(())
    }

    pub fn sync(&mut self) -> Result<u64, FsError> {
        self.out.flush().map_err(werr(&self.path))?;
        self.out.get_ref().sync_data().map_err(werr(&self.path))?;
        Ok(self.bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resume_cuts_back_to_checkpointed_length() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.jsonl");
        let mut w = JsonlWriter::open(&p, 0).unwrap();
        let mut m = Metrics::new();
        m.set("a", 1.0);
        w.write(&m).unwrap();
        let keep = w.sync().unwrap();
        m.set("a", 2.0);
        w.write(&m).unwrap();
        w.sync().unwrap();
        drop(w);
        // Resume from the state after the first record.
        let mut w = JsonlWriter::open(&p, keep).unwrap();
        m.set("a", 3.0);
        w.write(&m).unwrap();
        w.sync().unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "{\"a\":1.0}\n{\"a\":3.0}\n"
        );
    }

    #[test]
    fn csv_has_header_and_blank_missing_cells() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.csv");
        let mut w = CsvWriter::open(&p, vec!["x".into(), "y".into()], 0).unwrap();
        let mut m = Metrics::new();
        m.set("y", 0.5);
        w.write(&m).unwrap();
        w.sync().unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "x,y\n,0.5\n");
    }
}

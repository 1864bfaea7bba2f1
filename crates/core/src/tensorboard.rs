//! TensorBoard event files: a run's records as scalar summaries, readable by
//! TensorBoard (and anything that reads Stable-Baselines3's logs).
//!
//! An event file is a sequence of TFRecords (a little-endian u64 length, the
//! masked CRC-32C of those 8 bytes, the data, the masked CRC-32C of the
//! data), each holding one `tensorflow.Event` protobuf message. The first
//! says `file_version: "brain.Event:2"`; each later one is one record of a
//! run's logs: `step` is the record's `step` key (environment steps), and
//! its summary holds one `simple_value` (a 32-bit float, as TensorBoard's
//! scalar summaries and SB3's logger store them) per other key, tagged with
//! the key (`eval/return`, `charts/best_return`, `time/wall_s`...). A value
//! that is not finite (what the JSONL logs write as `null`) is left out of
//! the summary, so the chart has no point there rather than a NaN.
//!
//! The messages are `prost` derives of the few fields written (no protobuf
//! code generator), and the CRC is the `crc32c` crate's; [`read_events`]
//! decodes the same subset, skipping fields it does not know.
//!
//! [`EventWriter`] keeps the file of a run directory that can be resumed:
//! [`EventWriter::sync`] gives the file's length and the SHA-256 of its
//! bytes ([`EventMark`], stored in the checkpoint), and a resumed run
//! continues from exactly those bytes (see [`EventWriter::open`]).

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::Metrics;
use crate::fsio::{FsError, atomic_write};

/// The first event of every file.
pub const FILE_VERSION: &str = "brain.Event:2";

// ---------------------------------------------------------------- CRC-32C

/// CRC-32C (Castagnoli) of `data`.
pub fn crc32c(data: &[u8]) -> u32 {
    ::crc32c::crc32c(data)
}

/// The masked CRC-32C of TFRecord framing.
pub fn masked_crc32c(data: &[u8]) -> u32 {
    crc32c(data).rotate_right(15).wrapping_add(0xa282_ead8)
}

/// `data` framed as one TFRecord.
pub fn frame(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc32c(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc32c(data).to_le_bytes());
    out
}

/// The TFRecords of `bytes` as (start offset, data), each CRC checked; an
/// error says where the framing breaks. A record cut short at the end is an
/// error too (`partial_tail` says whether it is one, rather than garbage).
fn unframe(bytes: &[u8]) -> Result<Vec<(usize, &[u8])>, FrameError> {
    let mut out = Vec::new();
    let mut at = 0usize;
    while at < bytes.len() {
        let rest = &bytes[at..];
        if rest.len() < 12 {
            return Err(FrameError { at, cut: true });
        }
        let (len_bytes, crc) = (&rest[..8], &rest[8..12]);
        if masked_crc32c(len_bytes).to_le_bytes() != crc {
            return Err(FrameError { at, cut: false });
        }
        let len = u64::from_le_bytes(len_bytes.try_into().expect("8 bytes"));
        let need = 12u64.saturating_add(len).saturating_add(4);
        if (rest.len() as u64) < need {
            return Err(FrameError { at, cut: true });
        }
        let len = len as usize;
        let data = &rest[12..12 + len];
        if masked_crc32c(data).to_le_bytes() != rest[12 + len..16 + len] {
            return Err(FrameError { at, cut: false });
        }
        out.push((at, data));
        at += 16 + len;
    }
    Ok(out)
}

#[derive(Debug)]
struct FrameError {
    /// Offset of the record that does not hold.
    at: usize,
    /// The bytes end inside it (rather than holding a wrong CRC).
    cut: bool,
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.cut {
            write!(f, "the record at byte {} is cut short", self.at)
        } else {
            write!(f, "the record at byte {} fails its CRC-32C", self.at)
        }
    }
}

// ------------------------------------------------------------ protobuf

/// The fields of TensorFlow's `tensorflow.Event` (event.proto) and
/// `tensorflow.Summary` (summary.proto) that this module writes, with their
/// field numbers. Those are proto3 fields without presence (or members of a
/// oneof); they are declared `optional` here so that a zero `wall_time`,
/// `step` or `simple_value`, or an empty tag, is still written, as this
/// module always has: the bytes are the same whatever the values.
mod proto {
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Event {
        #[prost(double, optional, tag = "1")]
        pub wall_time: Option<f64>,
        #[prost(int64, optional, tag = "2")]
        pub step: Option<i64>,
        /// In the oneof `what`.
        #[prost(string, optional, tag = "3")]
        pub file_version: Option<String>,
        /// In the oneof `what`.
        #[prost(message, optional, tag = "5")]
        pub summary: Option<Summary>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Summary {
        #[prost(message, repeated, tag = "1")]
        pub value: Vec<Value>,
    }

    /// `Summary.Value`.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Value {
        #[prost(string, optional, tag = "1")]
        pub tag: Option<String>,
        /// In the oneof `value`.
        #[prost(float, optional, tag = "2")]
        pub simple_value: Option<f32>,
    }
}

/// One decoded `Event` (the fields this module writes).
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub wall_time: f64,
    pub step: i64,
    pub file_version: Option<String>,
    /// The summary's `(tag, simple_value)` pairs, in order.
    pub scalars: Vec<(String, f32)>,
}

impl Event {
    /// The `Event` message: `wall_time` (1, double), `step` (2, int64),
    /// `file_version` (3, string) or `summary` (5: `Summary.value` (1),
    /// each `tag` (1, string) and `simple_value` (2, float)).
    pub fn encode(&self) -> Vec<u8> {
        let summary =
            (!self.scalars.is_empty() || self.file_version.is_none()).then(|| proto::Summary {
                value: self
                    .scalars
                    .iter()
                    .map(|(tag, x)| proto::Value {
                        tag: Some(tag.clone()),
                        simple_value: Some(*x),
                    })
                    .collect(),
            });
        let e = proto::Event {
            wall_time: Some(self.wall_time),
            step: Some(self.step),
            file_version: self.file_version.clone(),
            summary,
        };
        prost::Message::encode_to_vec(&e)
    }

    /// Decodes an `Event`, skipping the fields [`Event::encode`] does not
    /// write (and summary values without a `simple_value`).
    pub fn decode(bytes: &[u8]) -> Result<Self, String> {
        let e = <proto::Event as prost::Message>::decode(bytes).map_err(|e| e.to_string())?;
        Ok(Event {
            wall_time: e.wall_time.unwrap_or(0.0),
            step: e.step.unwrap_or(0),
            file_version: e.file_version,
            scalars: e
                .summary
                .into_iter()
                .flat_map(|s| s.value)
                .filter_map(|v| Some((v.tag.unwrap_or_default(), v.simple_value?)))
                .collect(),
        })
    }
}

/// The events of an event file, each record's CRCs checked.
pub fn read_events(path: &Path) -> Result<Vec<Event>, FsError> {
    let bytes = crate::fsio::read(path)?;
    let bad = |reason: String| FsError::Log {
        path: path.to_path_buf(),
        reason,
    };
    let records = unframe(&bytes).map_err(|e| bad(e.to_string()))?;
    records
        .into_iter()
        .map(|(at, data)| {
            Event::decode(data).map_err(|e| bad(format!("the event at byte {at}: {e}")))
        })
        .collect()
}

/// The event of one record: `step`, and every other key with a finite value.
pub fn record_event(wall_time: f64, step: i64, m: &Metrics) -> Event {
    Event {
        wall_time,
        step,
        file_version: None,
        scalars: m
            .entries
            .iter()
            .filter(|(k, v)| k != "step" && v.is_finite())
            .map(|(k, v)| (k.clone(), *v as f32))
            .collect(),
    }
}

fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

// -------------------------------------------------------------- the file

/// Where a run's event file stood at a checkpoint: its length and the
/// SHA-256 of those bytes (hex).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct EventMark {
    pub bytes: u64,
    pub sha256: String,
}

/// Whether `name` is an event file's (TensorBoard's own test: "tfevents"
/// in the name).
pub fn is_event_file(name: &str) -> bool {
    name.contains("tfevents")
}

/// The event files in `dir` (none when it does not exist), by name.
fn event_files(dir: &Path) -> Result<Vec<PathBuf>, FsError> {
    let rd = match std::fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => {
            return Err(FsError::Read {
                path: dir.to_path_buf(),
                source,
            });
        }
    };
    let mut out = Vec::new();
    for entry in rd {
        let entry = entry.map_err(|source| FsError::Read {
            path: dir.to_path_buf(),
            source,
        })?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if is_event_file(&name) && entry.file_type().is_ok_and(|t| t.is_file()) {
            out.push(entry.path());
        }
    }
    out.sort();
    Ok(out)
}

/// The file in `dir` whose first `mark.bytes` bytes are the checkpoint's
/// (whole records, the same SHA-256), preferring one of exactly that length;
/// with its bytes. An error when none is.
fn find_base(dir: &Path, mark: &EventMark) -> Result<(PathBuf, Vec<u8>), FsError> {
    let keep = mark.bytes as usize;
    let mut found: Option<(PathBuf, Vec<u8>)> = None;
    let mut seen = Vec::new();
    for path in event_files(dir)? {
        let bytes = crate::fsio::read(&path)?;
        let why = if bytes.len() < keep {
            format!("{} bytes", bytes.len())
        } else if hex(&Sha256::digest(&bytes[..keep])) != mark.sha256 {
            "other bytes".to_string()
        } else if let Err(e) = unframe(&bytes[..keep]) {
            e.to_string()
        } else {
            let exact = bytes.len() == keep;
            if exact || found.is_none() {
                found = Some((path, bytes));
            }
            if exact {
                break;
            }
            continue;
        };
        seen.push(format!("{} ({why})", path.display()));
    }
    found.ok_or_else(|| FsError::Log {
        path: dir.to_path_buf(),
        reason: format!(
            "no event file holds the {keep} bytes the checkpoint recorded (SHA-256 {}){}, so \
             the run cannot continue from that checkpoint with TensorBoard logs; turn `[log] \
             tensorboard` off in config.toml to continue without them",
            mark.sha256,
            if seen.is_empty() {
                String::new()
            } else {
                format!("; found {}", seen.join(", "))
            }
        ),
    })
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// A fresh file name in `dir`, after TensorFlow's
/// `events.out.tfevents.<seconds>.<host>.<pid>.<n>`.
fn fresh_name(dir: &Path) -> PathBuf {
    let secs = now() as u64;
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|h| {
            h.trim()
                .chars()
                .filter(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '.' | '_'))
                .collect::<String>()
        })
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "localhost".into());
    let pid = std::process::id();
    (0u64..)
        .map(|n| dir.join(format!("events.out.tfevents.{secs}.{host}.{pid}.{n}")))
        .find(|p| !p.exists())
        .expect("a free name")
}

fn remove_others(dir: &Path, keep: &Path) -> Result<(), FsError> {
    for p in event_files(dir)? {
        if p != keep {
            std::fs::remove_file(&p).map_err(|source| FsError::Write { path: p, source })?;
        }
    }
    Ok(())
}

/// The event file of a run, appended to record by record.
pub struct EventWriter {
    path: PathBuf,
    out: BufWriter<File>,
    bytes: u64,
    hash: Sha256,
}

impl EventWriter {
    /// Checks, touching nothing, that [`open`](Self::open) can continue
    /// from `mark`: some event file in `dir` begins with its bytes.
    pub fn check(dir: &Path, mark: &EventMark) -> Result<(), FsError> {
        find_base(dir, mark).map(|_| ())
    }

    /// Opens the event file of the run whose folder is `dir`.
    ///
    /// - `mark` `None` (a new run): every event file in `dir` is removed (a
    ///   run that never reached a checkpoint), and a new one begins with the
    ///   file-version event.
    /// - `Some`: the file that begins with the checkpoint's bytes continues.
    ///   If it holds more (records after the checkpoint of a run that was
    ///   killed), those bytes go: its first `mark.bytes` are written to a
    ///   new file (atomically) and the old one is removed, so that a
    ///   TensorBoard reading the old file meanwhile never sees it change
    ///   under it. Other event files in `dir` are removed.
    pub fn open(dir: &Path, mark: Option<&EventMark>) -> Result<Self, FsError> {
        let werr = |path: &Path| {
            let path = path.to_path_buf();
            move |source| FsError::Write {
                path: path.clone(),
                source,
            }
        };
        std::fs::create_dir_all(dir).map_err(werr(dir))?;
        let (path, kept) = match mark {
            None => {
                for p in event_files(dir)? {
                    std::fs::remove_file(&p).map_err(werr(&p))?;
                }
                (fresh_name(dir), Vec::new())
            }
            Some(mark) => {
                let (path, mut bytes) = find_base(dir, mark)?;
                bytes.truncate(mark.bytes as usize);
                let path = if std::fs::metadata(&path).map_err(werr(&path))?.len() == mark.bytes {
                    path
                } else {
                    let fresh = fresh_name(dir);
                    atomic_write(&fresh, &bytes)?;
                    fresh
                };
                remove_others(dir, &path)?;
                (path, bytes)
            }
        };
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(werr(&path))?;
        let mut w = Self {
            path,
            out: BufWriter::new(file),
            bytes: kept.len() as u64,
            hash: Sha256::new(),
        };
        w.hash.update(&kept);
        if mark.is_none() {
            let version = Event {
                wall_time: now(),
                step: 0,
                file_version: Some(FILE_VERSION.into()),
                scalars: Vec::new(),
            };
            w.append(&version)?;
        }
        Ok(w)
    }

    fn append(&mut self, e: &Event) -> Result<(), FsError> {
        let rec = frame(&e.encode());
        self.out.write_all(&rec).map_err(|source| FsError::Write {
            path: self.path.clone(),
            source,
        })?;
        self.hash.update(&rec);
        self.bytes += rec.len() as u64;
        Ok(())
    }

    /// Appends one record at `step`, stamped with the time now.
    pub fn write(&mut self, step: i64, m: &Metrics) -> Result<(), FsError> {
        self.append(&record_event(now(), step, m))
    }

    /// Flushes and fsyncs; where the file stands (to store in a checkpoint).
    pub fn sync(&mut self) -> Result<EventMark, FsError> {
        let err = |source| FsError::Write {
            path: self.path.clone(),
            source,
        };
        self.out.flush().map_err(err)?;
        self.out.get_ref().sync_data().map_err(err)?;
        Ok(EventMark {
            bytes: self.bytes,
            sha256: hex(&self.hash.clone().finalize()),
        })
    }

    /// Flushes what was written, so that a reader sees it (no fsync).
    pub fn flush(&mut self) -> Result<(), FsError> {
        self.out.flush().map_err(|source| FsError::Write {
            path: self.path.clone(),
            source,
        })
    }

    /// The file written to.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_the_published_check_values() {
        // The CRC catalogue's check value, and RFC 3720 (iSCSI) B.4.
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
        assert_eq!(crc32c(&[0xffu8; 32]), 0x62A8_AB43);
        let ascending: Vec<u8> = (0..32).collect();
        assert_eq!(crc32c(&ascending), 0x46DD_794E);
        let descending: Vec<u8> = (0..32).rev().collect();
        assert_eq!(crc32c(&descending), 0x113F_DB5C);
        assert_eq!(crc32c(b""), 0);
    }

    #[test]
    fn masked_crcs_are_tensorboards() {
        // The values of TensorBoard's own `masked_crc32c`
        // (tensorboard.compat.tensorflow_stub.pywrap_tensorflow, 2.21.0).
        assert_eq!(crc32c(b"abc"), 0x364b_3fb7);
        assert_eq!(masked_crc32c(b"abc"), 0x21f1_576e);
        assert_eq!(masked_crc32c(&5u64.to_le_bytes()), 0x3e04_b2ea);
        assert_eq!(masked_crc32c(b"hello"), 0x191c_1fbb);
        let f = frame(b"hello");
        assert_eq!(&f[8..12], &0x3e04_b2eau32.to_le_bytes());
        assert_eq!(&f[17..], &0x191c_1fbbu32.to_le_bytes());
    }

    #[test]
    fn framing_roundtrips_and_catches_damage() {
        let mut bytes = frame(b"hello");
        bytes.extend(frame(b""));
        bytes.extend(frame(&[7u8; 300]));
        assert_eq!(bytes.len(), 16 * 3 + 5 + 300);
        assert_eq!(&bytes[..8], &5u64.to_le_bytes());
        let recs = unframe(&bytes).unwrap();
        let data: Vec<&[u8]> = recs.iter().map(|r| r.1).collect();
        assert_eq!(data, vec![&b"hello"[..], &b""[..], &[7u8; 300][..]]);
        assert_eq!(recs[1].0, 21);
        let mut garbled = bytes.clone();
        garbled[14] ^= 1;
        let e = unframe(&garbled).unwrap_err();
        assert!(!e.cut && e.at == 0, "{e}");
        let e = unframe(&bytes[..bytes.len() - 1]).unwrap_err();
        assert!(e.cut && e.at == 37, "{e}");
    }

    #[test]
    fn events_encode_as_protobuf_and_decode_back() {
        // Hand-encoded: wall_time 1.5 (field 1, fixed64), step 300 (field 2,
        // varint ac 02), summary (field 5) with one value: tag "a/b", 0.25f.
        let e = Event {
            wall_time: 1.5,
            step: 300,
            file_version: None,
            scalars: vec![("a/b".into(), 0.25)],
        };
        let mut want = vec![0x09];
        want.extend(1.5f64.to_le_bytes());
        want.extend([
            0x10, 0xac, 0x02, 0x2a, 12, 0x0a, 10, 0x0a, 3, b'a', b'/', b'b', 0x15,
        ]);
        want.extend(0.25f32.to_le_bytes());
        assert_eq!(e.encode(), want);
        assert_eq!(Event::decode(&want).unwrap(), e);
        let v = Event {
            wall_time: 2.0,
            step: 0,
            file_version: Some(FILE_VERSION.into()),
            scalars: vec![],
        };
        let bytes = v.encode();
        assert_eq!(&bytes[9..13], &[0x10, 0, 0x1a, 13]);
        assert_eq!(Event::decode(&bytes).unwrap(), v);
        assert!(Event::decode(&bytes[..bytes.len() - 1]).is_err());
    }

    #[test]
    fn events_encode_to_the_bytes_of_the_hand_written_encoder() {
        // The encoding of TensorFlow's `Event` message (event.proto:
        // wall_time 1, step 2, file_version 3, summary 5; summary.proto:
        // Summary.value 1, Value.tag 1, Value.simple_value 2) for these
        // fields, as written by this module's hand-written encoder before it
        // was replaced by `prost` (the files TensorBoard's reader was tested
        // on): every field always written, zeros and empty tags included.
        let cases: [(Event, &[u8]); 4] = [
            (
                Event {
                    wall_time: 1_766_500_000.25,
                    step: 0,
                    file_version: Some(FILE_VERSION.into()),
                    scalars: vec![],
                },
                &[
                    0x09, 0x00, 0x00, 0x10, 0xa8, 0xa9, 0x52, 0xda, 0x41, 0x10, 0x00, 0x1a, 0x0d,
                    0x62, 0x72, 0x61, 0x69, 0x6e, 0x2e, 0x45, 0x76, 0x65, 0x6e, 0x74, 0x3a, 0x32,
                ],
            ),
            (
                Event {
                    wall_time: 1_766_500_012.125,
                    step: 300,
                    file_version: None,
                    scalars: vec![
                        ("eval/return".into(), -120.5),
                        ("charts/best_return".into(), 3.0),
                        ("time/wall_s".into(), 0.0),
                    ],
                },
                &[
                    0x09, 0x00, 0x00, 0x08, 0xab, 0xa9, 0x52, 0xda, 0x41, 0x10, 0xac, 0x02, 0x2a,
                    0x43, 0x0a, 0x12, 0x0a, 0x0b, 0x65, 0x76, 0x61, 0x6c, 0x2f, 0x72, 0x65, 0x74,
                    0x75, 0x72, 0x6e, 0x15, 0x00, 0x00, 0xf1, 0xc2, 0x0a, 0x19, 0x0a, 0x12, 0x63,
                    0x68, 0x61, 0x72, 0x74, 0x73, 0x2f, 0x62, 0x65, 0x73, 0x74, 0x5f, 0x72, 0x65,
                    0x74, 0x75, 0x72, 0x6e, 0x15, 0x00, 0x00, 0x40, 0x40, 0x0a, 0x12, 0x0a, 0x0b,
                    0x74, 0x69, 0x6d, 0x65, 0x2f, 0x77, 0x61, 0x6c, 0x6c, 0x5f, 0x73, 0x15, 0x00,
                    0x00, 0x00, 0x00,
                ],
            ),
            (
                Event {
                    wall_time: 0.0,
                    step: -1,
                    file_version: None,
                    scalars: vec![],
                },
                &[
                    0x09, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x10, 0xff, 0xff, 0xff,
                    0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01, 0x2a, 0x00,
                ],
            ),
            (
                Event {
                    wall_time: -0.0,
                    step: 1 << 40,
                    file_version: None,
                    scalars: vec![("".into(), 0.0), ("α/β".into(), f32::MIN_POSITIVE)],
                },
                &[
                    0x09, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x10, 0x80, 0x80, 0x80,
                    0x80, 0x80, 0x20, 0x2a, 0x17, 0x0a, 0x07, 0x0a, 0x00, 0x15, 0x00, 0x00, 0x00,
                    0x00, 0x0a, 0x0c, 0x0a, 0x05, 0xce, 0xb1, 0x2f, 0xce, 0xb2, 0x15, 0x00, 0x00,
                    0x80, 0x00,
                ],
            ),
        ];
        for (e, want) in &cases {
            assert_eq!(e.encode(), *want, "{e:?}");
            let back = Event::decode(want).unwrap();
            assert_eq!(back, *e);
            assert_eq!(back.wall_time.to_bits(), e.wall_time.to_bits());
        }
    }

    #[test]
    fn records_skip_step_and_non_finite_values() {
        let mut m = Metrics::new();
        m.set("step", 40.0)
            .set("eval/return", -120.5)
            .set("losses/actor", f64::NAN)
            .set("es/sigma", f64::INFINITY)
            .set("generation", 3.0);
        let e = record_event(9.0, 40, &m);
        assert_eq!(
            e.scalars,
            vec![
                ("eval/return".into(), -120.5f32),
                ("generation".into(), 3.0)
            ]
        );
    }

    fn record(x: f64) -> Metrics {
        let mut m = Metrics::new();
        m.set("step", x).set("charts/x", x);
        m
    }

    fn steps(path: &Path) -> Vec<i64> {
        read_events(path).unwrap()[1..]
            .iter()
            .map(|e| e.step)
            .collect()
    }

    #[test]
    fn a_resumed_file_continues_from_the_checkpoint_bytes() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("tb");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("events.out.tfevents.stale"), b"old run").unwrap();
        let mut w = EventWriter::open(&dir, None).unwrap();
        assert_eq!(event_files(&dir).unwrap(), vec![w.path().to_path_buf()]);
        w.write(1, &record(1.0)).unwrap();
        let mark = w.sync().unwrap();
        let first = w.path().to_path_buf();
        // Stopped at the checkpoint: the same file goes on.
        drop(w);
        let mut w = EventWriter::open(&dir, Some(&mark)).unwrap();
        assert_eq!(w.path(), first);
        w.write(2, &record(2.0)).unwrap();
        let mark2 = w.sync().unwrap();
        // Killed after a record past the checkpoint (and a cut one).
        w.write(3, &record(3.0)).unwrap();
        w.flush().unwrap();
        drop(w);
        let mut f = OpenOptions::new().append(true).open(&first).unwrap();
        f.write_all(&frame(b"cut")[..7]).unwrap();
        drop(f);
        let before = std::fs::read(&first).unwrap();
        EventWriter::check(&dir, &mark2).unwrap();
        assert_eq!(std::fs::read(&first).unwrap(), before, "check touched it");
        let mut w = EventWriter::open(&dir, Some(&mark2)).unwrap();
        assert_ne!(w.path(), first, "cut into a new file");
        assert!(!first.exists());
        w.write(4, &record(4.0)).unwrap();
        let mark3 = w.sync().unwrap();
        assert_eq!(steps(w.path()), vec![1, 2, 4]);
        let events = read_events(w.path()).unwrap();
        assert_eq!(events[0].file_version.as_deref(), Some(FILE_VERSION));
        assert_eq!(events[3].scalars, vec![("charts/x".into(), 4.0)]);
        assert_eq!(
            mark3.sha256,
            hex(&Sha256::digest(std::fs::read(w.path()).unwrap()))
        );
        assert_eq!(mark3.bytes, std::fs::metadata(w.path()).unwrap().len());
    }

    #[test]
    fn a_file_that_lost_checkpointed_bytes_is_refused_untouched() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("tb");
        let mut w = EventWriter::open(&dir, None).unwrap();
        w.write(1, &record(1.0)).unwrap();
        w.write(2, &record(2.0)).unwrap();
        let mark = w.sync().unwrap();
        let path = w.path().to_path_buf();
        drop(w);
        let whole = std::fs::read(&path).unwrap();
        let mut changed = whole.clone();
        let n = changed.len();
        changed[n - 6] ^= 0x40;
        for (what, bytes) in [
            ("shorter", whole[..whole.len() - 1].to_vec()),
            ("changed", changed),
        ] {
            std::fs::write(&path, &bytes).unwrap();
            let e = EventWriter::open(&dir, Some(&mark))
                .err()
                .unwrap()
                .to_string();
            assert!(
                e.contains("no event file holds") && e.contains(&path.display().to_string()),
                "{what}: {e}"
            );
            assert_eq!(std::fs::read(&path).unwrap(), bytes, "{what}");
        }
        std::fs::remove_file(&path).unwrap();
        let e = EventWriter::check(&dir, &mark).unwrap_err().to_string();
        assert!(e.contains("no event file holds"), "{e}");
    }

    #[test]
    fn two_copies_of_the_checkpoint_bytes_leave_one() {
        // A resume killed between writing the cut copy and removing the
        // longer file leaves both; the next one keeps the exact copy.
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("tb");
        let mut w = EventWriter::open(&dir, None).unwrap();
        w.write(1, &record(1.0)).unwrap();
        let mark = w.sync().unwrap();
        w.write(2, &record(2.0)).unwrap();
        w.sync().unwrap();
        let long = w.path().to_path_buf();
        drop(w);
        let copy = dir.join("events.out.tfevents.9999999999.copy");
        std::fs::write(&copy, &std::fs::read(&long).unwrap()[..mark.bytes as usize]).unwrap();
        let w = EventWriter::open(&dir, Some(&mark)).unwrap();
        assert_eq!(w.path(), copy);
        assert_eq!(event_files(&dir).unwrap(), vec![copy.clone()]);
        assert_eq!(steps(&copy), vec![1]);
    }
}

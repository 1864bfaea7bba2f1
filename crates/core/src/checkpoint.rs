//! A checkpoint container: named binary sections behind a magic header, a
//! format version, a kind tag and a SHA-256 of the payload, written
//! atomically. A truncated, corrupted or foreign file is refused with a
//! message that says which.
//!
//! Layout (little endian):
//! ```text
//! b"RPSACKPT"  u32 format_version  u32 kind_len  kind (utf-8)
//! u32 n_sections  { u32 name_len  name  u64 len  bytes }*
//! [32 bytes] SHA-256 of everything before it
//! ```

use std::path::Path;

use sha2::{Digest, Sha256};

use crate::fsio::{self, FsError};

const MAGIC: &[u8; 8] = b"RPSACKPT";
/// Bumped whenever the container layout changes.
pub const FORMAT_VERSION: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error(transparent)]
    Fs(#[from] FsError),
    #[error("{path}: not an rpsa-rl checkpoint (bad magic bytes)")]
    Foreign { path: String },
    #[error("{path}: checkpoint format version {found}, this build reads version {expected}")]
    Version {
        path: String,
        found: u32,
        expected: u32,
    },
    #[error("{path}: checkpoint is truncated or corrupt (checksum mismatch)")]
    Corrupt { path: String },
    #[error("{path}: checkpoint holds a {found:?}, expected a {expected:?}")]
    Kind {
        path: String,
        found: String,
        expected: String,
    },
    #[error("{path}: checkpoint has no section {name:?}")]
    MissingSection { path: String, name: String },
}

/// A set of named byte sections with a kind tag (e.g. `"rpsa-train-v1"`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Checkpoint {
    pub kind: String,
    pub sections: Vec<(String, Vec<u8>)>,
}

impl Checkpoint {
    pub fn new(kind: impl Into<String>) -> Self {
        Self {
            kind: kind.into(),
            sections: Vec::new(),
        }
    }

    pub fn add(&mut self, name: impl Into<String>, bytes: Vec<u8>) -> &mut Self {
        self.sections.push((name.into(), bytes));
        self
    }

    pub fn get(&self, name: &str) -> Option<&[u8]> {
        self.sections
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, b)| b.as_slice())
    }

    /// The section `name`, or an error naming the file and the section.
    pub fn require(&self, path: &Path, name: &str) -> Result<&[u8], CheckpointError> {
        self.get(name)
            .ok_or_else(|| CheckpointError::MissingSection {
                path: path.display().to_string(),
                name: name.into(),
            })
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(
            64 + self
                .sections
                .iter()
                .map(|(n, b)| n.len() + b.len() + 12)
                .sum::<usize>(),
        );
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(self.kind.len() as u32).to_le_bytes());
        out.extend_from_slice(self.kind.as_bytes());
        out.extend_from_slice(&(self.sections.len() as u32).to_le_bytes());
        for (name, bytes) in &self.sections {
            out.extend_from_slice(&(name.len() as u32).to_le_bytes());
            out.extend_from_slice(name.as_bytes());
            out.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
            out.extend_from_slice(bytes);
        }
        let digest = Sha256::digest(&out);
        out.extend_from_slice(&digest);
        out
    }

    pub fn from_bytes(path: &Path, data: &[u8]) -> Result<Self, CheckpointError> {
        let p = || path.display().to_string();
        if data.len() < MAGIC.len() || &data[..MAGIC.len()] != MAGIC {
            return Err(CheckpointError::Foreign { path: p() });
        }
        if data.len() < MAGIC.len() + 4 + 32 {
            return Err(CheckpointError::Corrupt { path: p() });
        }
        let version = u32::from_le_bytes(data[8..12].try_into().expect("4 bytes"));
        if version != FORMAT_VERSION {
            return Err(CheckpointError::Version {
                path: p(),
                found: version,
                expected: FORMAT_VERSION,
            });
        }
        let (body, digest) = data.split_at(data.len() - 32);
        if Sha256::digest(body).as_slice() != digest {
            return Err(CheckpointError::Corrupt { path: p() });
        }
        let mut r = Reader {
            data: body,
            pos: 12,
        };
        let corrupt = || CheckpointError::Corrupt { path: p() };
        let kind_len = r.u32().ok_or_else(corrupt)? as usize;
        let kind = String::from_utf8(r.take(kind_len).ok_or_else(corrupt)?.to_vec())
            .map_err(|_| corrupt())?;
        let n = r.u32().ok_or_else(corrupt)? as usize;
        let mut sections = Vec::with_capacity(n.min(1024));
        for _ in 0..n {
            let name_len = r.u32().ok_or_else(corrupt)? as usize;
            let name = String::from_utf8(r.take(name_len).ok_or_else(corrupt)?.to_vec())
                .map_err(|_| corrupt())?;
            let len = r.u64().ok_or_else(corrupt)? as usize;
            let bytes = r.take(len).ok_or_else(corrupt)?.to_vec();
            sections.push((name, bytes));
        }
        if r.pos != body.len() {
            return Err(corrupt());
        }
        Ok(Self { kind, sections })
    }

    /// Writes atomically (temp file, fsync, rename).
    pub fn write(&self, path: &Path) -> Result<(), CheckpointError> {
        Ok(fsio::atomic_write(path, &self.to_bytes())?)
    }

    /// Reads and verifies; `expected_kind` guards against loading another kind of checkpoint.
    pub fn read(path: &Path, expected_kind: &str) -> Result<Self, CheckpointError> {
        let data = fsio::read(path)?;
        let ck = Self::from_bytes(path, &data)?;
        if ck.kind != expected_kind {
            return Err(CheckpointError::Kind {
                path: path.display().to_string(),
                found: ck.kind,
                expected: expected_kind.into(),
            });
        }
        Ok(ck)
    }
}

struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.pos.checked_add(n)?;
        let s = self.data.get(self.pos..end)?;
        self.pos = end;
        Some(s)
    }
    fn u32(&mut self) -> Option<u32> {
        self.take(4)
            .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))
    }
    fn u64(&mut self) -> Option<u64> {
        self.take(8)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        let mut c = Checkpoint::new("test-v1");
        c.add("a", vec![1, 2, 3])
            .add("empty", vec![])
            .add("big", vec![7; 10_000]);
        c
    }

    #[test]
    fn roundtrip_through_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("ck.bin");
        sample().write(&p).unwrap();
        let back = Checkpoint::read(&p, "test-v1").unwrap();
        assert_eq!(back, sample());
        assert_eq!(back.get("a"), Some(&[1u8, 2, 3][..]));
    }

    #[test]
    fn refuses_corrupt_truncated_foreign_and_wrong_kind() {
        let p = Path::new("x.bin");
        let bytes = sample().to_bytes();
        // Every single-byte flip after the magic is detected.
        for i in (8..bytes.len()).step_by(997) {
            let mut b = bytes.clone();
            b[i] ^= 0x40;
            assert!(
                Checkpoint::from_bytes(p, &b).is_err(),
                "flip at {i} not detected"
            );
        }
        for cut in [0, 5, 12, 40, bytes.len() - 1] {
            assert!(
                Checkpoint::from_bytes(p, &bytes[..cut]).is_err(),
                "cut at {cut} not detected"
            );
        }
        let e = Checkpoint::from_bytes(p, b"{\"json\": true}")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not an rpsa-rl checkpoint"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("ck.bin");
        sample().write(&f).unwrap();
        let e = Checkpoint::read(&f, "other-v1").unwrap_err().to_string();
        assert!(e.contains("other-v1"), "{e}");
    }
}

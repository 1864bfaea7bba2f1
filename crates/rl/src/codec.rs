//! A small little-endian binary format for checkpoints: length-prefixed
//! sections, every read checked, so a truncated or foreign file is an error
//! and never a panic.

use crate::RlError;
use crate::params::{AdamState, ParamSet};

pub(crate) struct Writer {
    pub buf: Vec<u8>,
}

impl Writer {
    pub fn new(magic: &[u8; 8]) -> Self {
        Self {
            buf: magic.to_vec(),
        }
    }
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn bytes(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.buf.extend_from_slice(b);
    }
    pub fn str(&mut self, s: &str) {
        self.bytes(s.as_bytes());
    }
    pub fn f32s(&mut self, v: &[f32]) {
        self.u64(v.len() as u64);
        self.buf.reserve(v.len() * 4);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }
    /// Each network's values, then each optimiser's step count and moments.
    pub fn networks(&mut self, nets: &[&ParamSet], opts: &[&AdamState]) {
        for p in nets {
            self.f32s(&p.data);
        }
        for s in opts {
            self.u64(s.t);
            self.f32s(&s.m);
            self.f32s(&s.v);
        }
    }
}

pub(crate) struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    what: &'static str,
}

impl<'a> Reader<'a> {
    pub fn new(data: &'a [u8], magic: &[u8; 8], what: &'static str) -> Result<Self, RlError> {
        if data.len() < 8 || &data[..8] != magic {
            return Err(RlError::Checkpoint {
                what,
                reason: format!("missing magic {:?}", String::from_utf8_lossy(magic)),
            });
        }
        Ok(Self { data, pos: 8, what })
    }
    pub fn err(&self, reason: impl Into<String>) -> RlError {
        RlError::Checkpoint {
            what: self.what,
            reason: reason.into(),
        }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], RlError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.data.len())
            .ok_or_else(|| self.err(format!("truncated at byte {}", self.pos)))?;
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    pub fn u64(&mut self) -> Result<u64, RlError> {
        let b = self.take(8)?;
        Ok(u64::from_le_bytes(
            b.try_into().map_err(|_| self.err("bad u64"))?,
        ))
    }
    pub fn usize(&mut self) -> Result<usize, RlError> {
        let v = self.u64()?;
        usize::try_from(v).map_err(|_| self.err(format!("length {v} too large")))
    }
    fn len(&mut self, elem: usize) -> Result<usize, RlError> {
        let n = self.usize()?;
        if n.saturating_mul(elem) > self.data.len() - self.pos {
            return Err(self.err(format!("section of {n} elements exceeds the file")));
        }
        Ok(n)
    }
    pub fn bytes(&mut self) -> Result<&'a [u8], RlError> {
        let n = self.len(1)?;
        self.take(n)
    }
    pub fn str(&mut self) -> Result<String, RlError> {
        let b = self.bytes()?;
        String::from_utf8(b.to_vec()).map_err(|_| self.err("invalid UTF-8"))
    }
    pub fn f32s(&mut self) -> Result<Vec<f32>, RlError> {
        let n = self.len(4)?;
        let b = self.take(n * 4)?;
        Ok(b.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
    pub fn f64s(&mut self) -> Result<Vec<f64>, RlError> {
        let n = self.len(8)?;
        let b = self.take(n * 8)?;
        Ok(b.chunks_exact(8)
            .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect())
    }
    pub fn f32s_exact(&mut self, n: usize, name: &str) -> Result<Vec<f32>, RlError> {
        let v = self.f32s()?;
        if v.len() != n {
            return Err(self.err(format!("{name}: expected {n} values, got {}", v.len())));
        }
        Ok(v)
    }
    pub fn finish(&self) -> Result<(), RlError> {
        if self.pos != self.data.len() {
            return Err(self.err(format!("{} trailing bytes", self.data.len() - self.pos)));
        }
        Ok(())
    }
    /// Reads what [`Writer::networks`] wrote into `nets` (by name) and
    /// `opts`, each of the length it has; then checks that the file ends
    /// there and that every network is finite.
    pub fn networks(
        &mut self,
        nets: &mut [(&str, &mut ParamSet)],
        opts: &mut [&mut AdamState],
    ) -> Result<(), RlError> {
        for (name, p) in nets.iter_mut() {
            p.data = self.f32s_exact(p.data.len(), name)?;
        }
        for s in opts.iter_mut() {
            s.t = self.u64()?;
            s.m = self.f32s_exact(s.m.len(), "adam first moment")?;
            s.v = self.f32s_exact(s.v.len(), "adam second moment")?;
        }
        self.finish()?;
        for (net, p) in nets.iter() {
            if let Some(k) = p.first_non_finite(&p.data) {
                return Err(self.err(format!("{net} parameter `{}` is not finite", p.names[k])));
            }
        }
        Ok(())
    }
}

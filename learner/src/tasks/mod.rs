//! Small continuous-control tasks that exercise the learner end to end: they are cheap enough to
//! train in a test, and hard enough that a broken update (wrong sign, wrong bootstrap, stale
//! ratios) fails to learn them.
//!
//! Both implement exact state save/restore, so resume tests can demand bitwise equality.
mod pendulum;
mod point_mass;

pub use pendulum::Pendulum;
pub use point_mass::PointMass;

use rand_chacha::ChaCha8Rng;

use crate::error::{Error, Result};
use crate::rng::RngState;

/// Little-endian state blob writer (floats as bits, so restores are exact).
#[derive(Default)]
pub(crate) struct StateWriter(pub Vec<u8>);

impl StateWriter {
    pub fn u64(&mut self, x: u64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    pub fn f32s(&mut self, v: &[f32]) {
        self.u64(v.len() as u64);
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
    }
    pub fn u32s(&mut self, v: &[u32]) {
        self.u64(v.len() as u64);
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
    }
    pub fn rng(&mut self, r: &ChaCha8Rng) {
        let s = serde_json::to_vec(&RngState::capture(r)).expect("rng state serialises");
        self.u64(s.len() as u64);
        self.0.extend_from_slice(&s);
    }
}

pub(crate) struct StateReader<'a> {
    buf: &'a [u8],
    what: &'static str,
}

impl<'a> StateReader<'a> {
    pub fn new(buf: &'a [u8], what: &'static str) -> Self {
        StateReader { buf, what }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        if self.buf.len() < n {
            return Err(Error::Env(format!("{} state blob is truncated", self.what)));
        }
        let (a, b) = self.buf.split_at(n);
        self.buf = b;
        Ok(a)
    }
    pub fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    pub fn f32s(&mut self, expect: usize) -> Result<Vec<f32>> {
        let n = self.u64()? as usize;
        if n != expect {
            return Err(Error::Env(format!(
                "{} state has {n} values, expected {expect}",
                self.what
            )));
        }
        Ok(self
            .take(4 * n)?
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect())
    }
    pub fn u32s(&mut self, expect: usize) -> Result<Vec<u32>> {
        let n = self.u64()? as usize;
        if n != expect {
            return Err(Error::Env(format!(
                "{} state has {n} values, expected {expect}",
                self.what
            )));
        }
        Ok(self
            .take(4 * n)?
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .collect())
    }
    pub fn rng(&mut self) -> Result<ChaCha8Rng> {
        let n = self.u64()? as usize;
        let s: RngState = serde_json::from_slice(self.take(n)?)
            .map_err(|e| Error::Env(format!("{} rng state: {e}", self.what)))?;
        s.restore()
            .ok_or_else(|| Error::Env(format!("{} rng state is invalid", self.what)))
    }
    pub fn finish(self) -> Result<()> {
        if !self.buf.is_empty() {
            return Err(Error::Env(format!(
                "{} state blob has {} trailing bytes",
                self.what,
                self.buf.len()
            )));
        }
        Ok(())
    }
}

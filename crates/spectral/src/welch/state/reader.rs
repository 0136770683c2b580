//! Reading the state format's little-endian values, every read checked against the end.

use super::invalid;
use crate::SpectralError;

/// Little-endian values from a byte slice, every read checked against its end.
pub(super) struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `bytes`.
    pub(super) fn new(bytes: &'a [u8]) -> Self {
        Reader { bytes, at: 0 }
    }

    pub(super) fn left(&self) -> usize {
        self.bytes.len() - self.at
    }

    pub(super) fn take(&mut self, n: usize, what: &str) -> Result<&[u8], SpectralError> {
        if n > self.left() {
            return Err(invalid(format!(
                "truncated: {what} needs {n} bytes at offset {}, {} are left",
                self.at,
                self.left()
            )));
        }
        let taken = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(taken)
    }

    pub(super) fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], SpectralError> {
        Ok(self.take(N, what)?.try_into().expect("N bytes"))
    }

    pub(super) fn u8(&mut self, what: &str) -> Result<u8, SpectralError> {
        Ok(self.array::<1>(what)?[0])
    }

    pub(super) fn u32(&mut self, what: &str) -> Result<u32, SpectralError> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }

    pub(super) fn u64(&mut self, what: &str) -> Result<u64, SpectralError> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }

    pub(super) fn f64(&mut self, what: &str) -> Result<f64, SpectralError> {
        Ok(f64::from_le_bytes(self.array(what)?))
    }

    /// `count` values, once the bytes for them are known to be there.
    pub(super) fn f64s(&mut self, count: u64, what: &str) -> Result<Vec<f64>, SpectralError> {
        let bytes = count
            .checked_mul(8)
            .filter(|&bytes| bytes <= self.left() as u64)
            .ok_or_else(|| {
                invalid(format!(
                    "{what}: {count} values at offset {} run past the end ({} bytes left)",
                    self.at,
                    self.left()
                ))
            })?;
        let raw = self.take(bytes as usize, what)?;
        Ok(raw
            .chunks_exact(8)
            .map(|chunk| f64::from_le_bytes(chunk.try_into().expect("8 bytes")))
            .collect())
    }
}

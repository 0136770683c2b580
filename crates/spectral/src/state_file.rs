//! A Welch state with the names of its channels and the records it holds: what
//! `spectral accumulate` writes and `spectral merge`, `spectral coherence` and
//! `spectral spectra` read.
//!
//! Layout, version 1, little-endian, nothing after:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic `"MISOSTAT"` ([`STATE_FILE_MAGIC`]) |
//! | 8 | 4 | format version (u32, [`STATE_FILE_VERSION`]) |
//! | 12 | 4 | channel count `p` (u32) |
//! | 16 | … | `p` channel names: length (u32) then UTF-8 bytes each |
//! | … | 4 | record count `r` (u32) |
//! | … | … | `r` record names (the files accumulated, in merge order), as the names |
//! | … | 8 | length of the Welch state (u64) |
//! | … | … | the Welch state ([`WelchState::to_bytes`]) |
//!
//! Every length is checked against the bytes present before anything is allocated for it.

use crate::{SpectralError, WelchState};

/// The first 8 bytes of a state file.
pub const STATE_FILE_MAGIC: [u8; 8] = *b"MISOSTAT";

/// The layout version written and read.
pub const STATE_FILE_VERSION: u32 = 1;

/// A Welch state with channel names and the records merged into it.
#[derive(Debug, Clone)]
pub struct StateFile {
    /// The channels' names, in the state's channel order.
    pub names: Vec<String>,
    /// The records accumulated into the state, in merge order (file names).
    pub records: Vec<String>,
    /// The Welch sums.
    pub state: WelchState,
}

impl StateFile {
    /// Whether `bytes` start like a state file.
    pub fn is_state_file(bytes: &[u8]) -> bool {
        bytes.starts_with(&STATE_FILE_MAGIC)
    }

    /// The layout above.
    pub fn to_bytes(&self) -> Vec<u8> {
        let state = self.state.to_bytes();
        let mut out = Vec::with_capacity(32 + state.len());
        out.extend_from_slice(&STATE_FILE_MAGIC);
        out.extend_from_slice(&STATE_FILE_VERSION.to_le_bytes());
        for list in [&self.names, &self.records] {
            out.extend_from_slice(&(list.len() as u32).to_le_bytes());
            for name in list {
                out.extend_from_slice(&(name.len() as u32).to_le_bytes());
                out.extend_from_slice(name.as_bytes());
            }
        }
        out.extend_from_slice(&(state.len() as u64).to_le_bytes());
        out.extend_from_slice(&state);
        out
    }

    /// Read the layout above; the names must be as many as the state's channels.
    pub fn from_bytes(bytes: &[u8]) -> Result<StateFile, SpectralError> {
        let mut reader = Reader { bytes, at: 0 };
        if reader.take(8, "the magic")? != STATE_FILE_MAGIC {
            return Err(invalid(
                "not a miso state file (no MISOSTAT signature)".into(),
            ));
        }
        let version = reader.u32("the version")?;
        if version != STATE_FILE_VERSION {
            return Err(SpectralError::StateVersion {
                found: version,
                supported: STATE_FILE_VERSION,
            });
        }
        let names = reader.strings("channel names")?;
        let records = reader.strings("record names")?;
        let length = reader.u64("the state's length")?;
        let state = reader.take(length, "the Welch state")?;
        if reader.at != bytes.len() {
            return Err(invalid(format!(
                "{} bytes after the state",
                bytes.len() - reader.at
            )));
        }
        let state = WelchState::from_bytes(state)?;
        if state.channels() != names.len() {
            return Err(invalid(format!(
                "{} channel names for a state of {} channels",
                names.len(),
                state.channels()
            )));
        }
        Ok(StateFile {
            names,
            records,
            state,
        })
    }
}

fn invalid(message: String) -> SpectralError {
    SpectralError::InvalidState(message)
}

/// A cursor over the bytes that checks every length before it is used.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, length: u64, what: &str) -> Result<&'a [u8], SpectralError> {
        let left = (self.bytes.len() - self.at) as u64;
        if length > left {
            return Err(invalid(format!(
                "{what} at byte {} needs {length} bytes, {left} are left",
                self.at
            )));
        }
        let slice = &self.bytes[self.at..self.at + length as usize];
        self.at += length as usize;
        Ok(slice)
    }

    fn u32(&mut self, what: &str) -> Result<u32, SpectralError> {
        let raw = self.take(4, what)?;
        Ok(u32::from_le_bytes(raw.try_into().expect("4 bytes")))
    }

    fn u64(&mut self, what: &str) -> Result<u64, SpectralError> {
        let raw = self.take(8, what)?;
        Ok(u64::from_le_bytes(raw.try_into().expect("8 bytes")))
    }

    fn strings(&mut self, what: &str) -> Result<Vec<String>, SpectralError> {
        let count = self.u32(what)?;
        // Each name takes at least its 4-byte length: a count the bytes cannot hold is
        // refused before anything is reserved for it.
        let left = (self.bytes.len() - self.at) as u64;
        if u64::from(count) * 4 > left {
            return Err(invalid(format!(
                "{count} {what} at byte {} cannot fit in the {left} bytes left",
                self.at
            )));
        }
        let mut strings = Vec::with_capacity(count as usize);
        for _ in 0..count {
            let length = self.u32(what)?;
            let at = self.at;
            let raw = self.take(u64::from(length), what)?;
            let text = std::str::from_utf8(raw)
                .map_err(|_| invalid(format!("{what} at byte {at} is not UTF-8")))?;
            strings.push(text.to_string());
        }
        Ok(strings)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::WelchConfig;

    fn sample() -> StateFile {
        let welch = WelchConfig::new(100.0, 16).build().unwrap();
        let mut accumulator = welch.accumulator(2).unwrap();
        let a: Vec<f64> = (0..100).map(|k| (k as f64 * 0.3).sin()).collect();
        let b: Vec<f64> = (0..100).map(|k| (k as f64 * 0.7).cos()).collect();
        accumulator.push_channels(&[&a, &b]).unwrap();
        StateFile {
            names: vec!["x".into(), "y é".into()],
            records: vec!["a.csv".into()],
            state: accumulator.state(),
        }
    }

    #[test]
    fn round_trips_and_refuses_damage() {
        let file = sample();
        let bytes = file.to_bytes();
        assert!(StateFile::is_state_file(&bytes));
        let back = StateFile::from_bytes(&bytes).unwrap();
        assert_eq!(back.names, file.names);
        assert_eq!(back.records, file.records);
        assert_eq!(back.state.to_bytes(), file.state.to_bytes());
        // Every cut, a trailing byte, and a name count the bytes cannot hold: errors.
        for cut in 0..bytes.len() {
            assert!(StateFile::from_bytes(&bytes[..cut]).is_err(), "cut {cut}");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(StateFile::from_bytes(&longer).is_err());
        let mut huge = bytes.clone();
        huge[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        let message = StateFile::from_bytes(&huge).unwrap_err().to_string();
        assert!(message.contains("cannot fit"), "{message}");
        let mut wrong = bytes;
        wrong[8] = 9;
        assert!(matches!(
            StateFile::from_bytes(&wrong),
            Err(SpectralError::StateVersion { found: 9, .. })
        ));
    }
}

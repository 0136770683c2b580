//! Helpers the binary readers share: their input (a file or bytes, anything `Read + Seek`),
//! little-endian fields at a byte offset and the calendar behind their time stamps.

use crate::error::{ReadError, Result};
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// What a seeking reader reads from: a file, bytes in memory (`std::io::Cursor`), anything
/// that reads and seeks.
pub trait ReadSeek: Read + Seek + Send {}

impl<T: Read + Seek + Send + ?Sized> ReadSeek for T {}

impl std::fmt::Debug for dyn ReadSeek {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ReadSeek")
    }
}

/// A reader's input.
pub(crate) type Input = Box<dyn ReadSeek>;

/// The file at `path` as an [`Input`].
pub(crate) fn open_file(path: &Path) -> Result<Input> {
    let file = std::fs::File::open(path).map_err(|e| ReadError::io(path, None, e))?;
    Ok(Box::new(file))
}

/// The length of `input` in bytes; `input` is left at its start. `name` names it in errors.
pub(crate) fn input_len(name: &Path, input: &mut dyn ReadSeek) -> Result<u64> {
    let len = input
        .seek(SeekFrom::End(0))
        .map_err(|e| ReadError::io(name, None, e))?;
    input
        .seek(SeekFrom::Start(0))
        .map_err(|e| ReadError::io(name, None, e))?;
    Ok(len)
}

/// Little-endian value of up to 8 bytes from `bytes[at..]` (missing bytes read as zero; the
/// callers check lengths before).
pub(crate) fn le_u64(bytes: &[u8], at: usize) -> u64 {
    let mut v = 0u64;
    for k in (0..8).rev() {
        let b = at
            .checked_add(k)
            .and_then(|i| bytes.get(i))
            .copied()
            .unwrap_or(0);
        v = (v << 8) | u64::from(b);
    }
    v
}

/// The little-endian `u32` at `bytes[at..]` (missing bytes read as zero).
pub(crate) fn le_u32(bytes: &[u8], at: usize) -> u32 {
    le_u64(bytes, at) as u32
}

/// The little-endian `u16` at `bytes[at..]` (missing bytes read as zero).
pub(crate) fn le_u16(bytes: &[u8], at: usize) -> u16 {
    le_u64(bytes, at) as u16
}

/// The proleptic Gregorian date `(year, month, day)` of day `z` counted from 1970-01-01
/// (eras of 400 years from 0000-03-01).
pub(crate) fn civil_from_days(z: i64) -> (i64, i64, i64) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_from_days() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(19_860), (2024, 5, 17));
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }

    #[test]
    fn fields_at_offsets() {
        let bytes = [0x01, 0x02, 0x03, 0x04, 0x05];
        assert_eq!(le_u16(&bytes, 1), 0x0302);
        assert_eq!(le_u32(&bytes, 0), 0x0403_0201);
        assert_eq!(le_u64(&bytes, 3), 0x0504);
        assert_eq!(le_u64(&bytes, usize::MAX), 0);
    }
}

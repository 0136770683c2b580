//! A segment's metadata: objects, their raw-data indexes and properties, and the layout
//! of its raw data.

use super::*;

/// A raw-data index: data type code and values per chunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Index {
    pub(super) code: u32,
    pub(super) count: u64,
}

/// A TDMS object (the file, a group or a channel) as the segments so far describe it.
#[derive(Debug)]
pub(super) struct Object {
    pub(super) path: String,
    pub(super) kind: Kind,
    pub(super) properties: Vec<(String, Value)>,
    /// The index it had last (what `0x00000000` repeats).
    pub(super) last_index: Option<Index>,
    pub(super) data_type: Option<DataType>,
    /// Values in whole chunks over the file.
    pub(super) total: u64,
}

impl Object {
    pub(super) fn property(&self, name: &str) -> Option<&Value> {
        self.properties
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v)
    }

    pub(super) fn label(&self) -> String {
        match &self.kind {
            Kind::Root => "/".into(),
            Kind::Group(g) => g.clone(),
            Kind::Channel(g, c) => format!("{g}/{c}"),
        }
    }
}

/// One channel's part of a chunk.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Entry {
    /// Index into the objects.
    pub(super) object: usize,
    pub(super) data_type: DataType,
    /// Values per chunk.
    pub(super) count: u64,
    /// Byte offset within a chunk (contiguous data) or within a row (interleaved data).
    pub(super) offset: u64,
}

/// How a segment's chunks are laid out.
#[derive(Debug, PartialEq)]
pub(super) struct Layout {
    pub(super) entries: Vec<Entry>,
    pub(super) chunk_bytes: u64,
    /// Bytes per row of interleaved data, `None` for contiguous data.
    pub(super) row_bytes: Option<u64>,
    pub(super) big_endian: bool,
}

/// A segment's raw data.
#[derive(Debug)]
pub(super) struct Segment {
    /// Byte offset of the first chunk.
    pub(super) data: u64,
    /// Whole chunks.
    pub(super) chunks: u64,
    pub(super) layout: Arc<Layout>,
}

/// Where the file ends inside a segment.
pub(super) struct Cut {
    /// Byte offset of the first incomplete part.
    pub(super) byte: u64,
    /// The object of the first channel of that segment, where known.
    pub(super) object: Option<usize>,
    /// What is incomplete.
    pub(super) what: &'static str,
}

/// Bounded reads from a segment's metadata.
pub(super) struct Meta<'a> {
    pub(super) path: &'a Path,
    pub(super) bytes: &'a [u8],
    pub(super) at: usize,
    /// File offset of `bytes[0]`.
    pub(super) base: u64,
    pub(super) big_endian: bool,
}

impl Meta<'_> {
    pub(super) fn offset(&self) -> u64 {
        self.base + self.at as u64
    }

    pub(super) fn take(&mut self, n: usize, what: &str) -> Result<&[u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(ReadError::corrupt(
                self.path,
                self.offset(),
                format!(
                    "{what} ({n} bytes) runs past the end of the segment's metadata (byte {})",
                    self.base + self.bytes.len() as u64
                ),
            ));
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    pub(super) fn array<const W: usize>(&mut self, what: &str) -> Result<[u8; W]> {
        let mut a = [0u8; W];
        a.copy_from_slice(self.take(W, what)?);
        if self.big_endian {
            a.reverse();
        }
        Ok(a)
    }

    pub(super) fn u8(&mut self, what: &str) -> Result<u8> {
        Ok(self.array::<1>(what)?[0])
    }

    pub(super) fn u32(&mut self, what: &str) -> Result<u32> {
        self.array(what).map(u32::from_le_bytes)
    }

    pub(super) fn u64(&mut self, what: &str) -> Result<u64> {
        self.array(what).map(u64::from_le_bytes)
    }

    pub(super) fn string(&mut self, what: &str) -> Result<String> {
        let n = self.u32(what)?;
        let n = usize::try_from(n).unwrap_or(usize::MAX);
        Ok(String::from_utf8_lossy(self.take(n, what)?).into_owned())
    }

    pub(super) fn value(&mut self, code: u32, name: &str) -> Result<Value> {
        let at = self.offset();
        Ok(match code {
            0 => Value::Void,
            1 => Value::Int(i64::from(self.u8(name)? as i8)),
            2 => Value::Int(i64::from(i16::from_le_bytes(self.array(name)?))),
            3 => Value::Int(i64::from(i32::from_le_bytes(self.array(name)?))),
            4 => Value::Int(i64::from_le_bytes(self.array(name)?)),
            5 => Value::Uint(u64::from(self.u8(name)?)),
            6 => Value::Uint(u64::from(u16::from_le_bytes(self.array(name)?))),
            7 => Value::Uint(u64::from(self.u32(name)?)),
            8 => Value::Uint(self.u64(name)?),
            9 | 0x19 => Value::Float(f64::from(f32::from_le_bytes(self.array(name)?))),
            10 | 0x1A => Value::Float(f64::from_le_bytes(self.array(name)?)),
            0x20 => Value::Text(self.string(name)?),
            0x21 => Value::Bool(self.u8(name)? != 0),
            0x44 => {
                let (first, second) = (self.u64(name)?, self.u64(name)?);
                // Little-endian files store the fraction first, big-endian ones the seconds.
                if self.big_endian {
                    Value::Time(first as i64, second)
                } else {
                    Value::Time(second as i64, first)
                }
            }
            0x08_000C => {
                let re = f32::from_le_bytes(self.array(name)?);
                let im = f32::from_le_bytes(self.array(name)?);
                Value::Complex(f64::from(re), f64::from(im))
            }
            0x10_000D => {
                let re = f64::from_le_bytes(self.array(name)?);
                let im = f64::from_le_bytes(self.array(name)?);
                Value::Complex(re, im)
            }
            _ => {
                return Err(ReadError::new(
                    self.path,
                    Position::byte(at),
                    ErrorKind::Unsupported(format!(
                        "property '{name}' has data type {}",
                        type_code_name(code)
                    )),
                ))
            }
        })
    }
}

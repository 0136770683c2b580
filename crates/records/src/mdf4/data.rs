//! Records to samples: the layout of a channel in a record, the streams of records from the
//! data fragments, and the scan of a group's time master.

use super::*;

/// How a numeric channel's value lies in a record.
#[derive(Debug, Clone, Copy)]
pub(super) struct Layout {
    /// Offset of the first byte in the record (after the record ID).
    pub(super) offset: usize,
    /// Bytes spanned.
    pub(super) width: usize,
    /// Bit offset inside the first byte (little-endian only).
    pub(super) shift: u32,
    /// Bits of the value.
    pub(super) bits: u32,
    pub(super) big_endian: bool,
    pub(super) kind: Kind,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Kind {
    Unsigned,
    Signed,
    Float,
}

impl Layout {
    /// The layout of a channel of `cn_data_type` `data_type`, or why it is not decoded.
    pub(super) fn new(
        data_type: u8,
        bit_offset: u8,
        byte_offset: u32,
        bit_count: u32,
        record_id: usize,
    ) -> std::result::Result<Layout, String> {
        let (kind, big_endian) = match data_type {
            0 => (Kind::Unsigned, false),
            1 => (Kind::Unsigned, true),
            2 => (Kind::Signed, false),
            3 => (Kind::Signed, true),
            4 => (Kind::Float, false),
            5 => (Kind::Float, true),
            6..=9 => return Err("a string channel".into()),
            10 => return Err("a byte-array channel".into()),
            11 | 12 => return Err("a MIME channel".into()),
            13 | 14 => return Err("a CANopen date/time channel".into()),
            15 | 16 => return Err("a complex-number channel".into()),
            t => return Err(format!("a channel of data type {t}")),
        };
        let shift = u32::from(bit_offset);
        if shift > 7 {
            return Err(format!("bit offset {bit_offset} (beyond a byte)"));
        }
        if bit_count == 0 || bit_count > 64 {
            return Err(format!("a {bit_count}-bit value"));
        }
        match kind {
            Kind::Float if shift != 0 || !(bit_count == 32 || bit_count == 64) => {
                return Err(format!(
                    "a {bit_count}-bit float at bit offset {bit_offset} (only 32 and 64 bits, byte-aligned)"
                ));
            }
            _ if big_endian && (shift != 0 || !bit_count.is_multiple_of(8)) => {
                return Err(format!(
                    "a big-endian {bit_count}-bit integer at bit offset {bit_offset} (big-endian values must be byte-aligned)"
                ));
            }
            _ => {}
        }
        Ok(Layout {
            offset: record_id + byte_offset as usize,
            width: (shift + bit_count).div_ceil(8) as usize,
            shift,
            bits: bit_count,
            big_endian,
            kind,
        })
    }

    /// The raw value from `record` (which holds the whole record).
    pub(super) fn decode(&self, record: &[u8]) -> f64 {
        let bytes = &record[self.offset..self.offset + self.width];
        if self.kind == Kind::Float {
            if self.bits == 64 {
                let mut a = [0u8; 8];
                a.copy_from_slice(bytes);
                return if self.big_endian {
                    f64::from_be_bytes(a)
                } else {
                    f64::from_le_bytes(a)
                };
            }
            let mut a = [0u8; 4];
            a.copy_from_slice(bytes);
            let v = if self.big_endian {
                f32::from_be_bytes(a)
            } else {
                f32::from_le_bytes(a)
            };
            return f64::from(v);
        }
        let mut v: u128 = 0;
        if self.big_endian {
            for &b in bytes {
                v = (v << 8) | u128::from(b);
            }
        } else {
            for &b in bytes.iter().rev() {
                v = (v << 8) | u128::from(b);
            }
        }
        let raw = ((v >> self.shift) & ((1u128 << self.bits) - 1)) as u64;
        match self.kind {
            Kind::Signed => {
                let up = 64 - self.bits;
                (((raw << up) as i64) >> up) as f64
            }
            _ => raw as f64,
        }
    }

    /// The stored type as `info` shows it.
    pub(super) fn type_name(&self, scaled: bool) -> String {
        let base = match self.kind {
            Kind::Unsigned => 'u',
            Kind::Signed => 'i',
            Kind::Float => 'f',
        };
        let mut name = format!("{base}{}", self.bits);
        if self.big_endian && self.bits > 8 {
            name.push_str(" BE");
        }
        if scaled {
            name.push_str(" (scaled)");
        }
        name
    }
}

/// One data block of a group's record stream.
#[derive(Debug, Clone, Copy)]
pub(super) struct Fragment {
    /// The block's address.
    pub(super) at: u64,
    /// Where its data begins (DT: after the header; DZ: the compressed bytes).
    pub(super) data_at: u64,
    /// Bytes of records it holds (DT: as far as the file goes; DZ: the original length).
    pub(super) len: u64,
    /// For a DZ block: the compressed length and the transposition's row length (0: none).
    pub(super) zip: Option<(u64, usize)>,
}

/// A group's records, whole records at a time, across its data blocks.
#[derive(Debug, Clone)]
pub(super) struct Stream {
    pub(super) fragments: Vec<Fragment>,
    /// The fragment to read next, and how far into it (DT).
    pub(super) next: usize,
    pub(super) pos: u64,
    /// Records of the current chunk, then the start of a record that straddles blocks.
    pub(super) buf: Vec<u8>,
    /// Inflated bytes of a DZ block before transposition.
    pub(super) zbuf: Vec<u8>,
    /// Bytes of `buf` handed out by the last [`Stream::next`].
    pub(super) consumed: usize,
    /// Records still to hand out.
    pub(super) left: u64,
    /// Records handed out so far.
    pub(super) done: u64,
    pub(super) record_size: usize,
    /// File offset of the chunk's first record, and whether it is exact (DT) or the DZ block.
    pub(super) chunk_at: u64,
    pub(super) chunk_exact: bool,
}

impl Stream {
    pub(super) fn new(fragments: Vec<Fragment>, record_size: usize, records: u64) -> Self {
        Stream {
            fragments,
            next: 0,
            pos: 0,
            buf: Vec::new(),
            zbuf: Vec::new(),
            consumed: 0,
            left: records,
            done: 0,
            record_size,
            chunk_at: 0,
            chunk_exact: true,
        }
    }

    /// The records of the last chunk.
    pub(super) fn chunk(&self) -> &[u8] {
        &self.buf[..self.consumed]
    }

    /// File offset of byte `offset` of record `i` of the chunk (the DZ block for DZ data).
    pub(super) fn byte_of(&self, i: usize, offset: usize) -> u64 {
        if self.chunk_exact {
            self.chunk_at + (i * self.record_size + offset) as u64
        } else {
            self.chunk_at
        }
    }

    /// Loads the next chunk of whole records; returns how many (0 at the end).
    pub(super) fn next(&mut self, src: &mut Source) -> Result<usize> {
        self.buf.drain(..self.consumed);
        self.consumed = 0;
        let rs = self.record_size;
        loop {
            if self.left == 0 || rs == 0 {
                return Ok(0);
            }
            let have = (self.buf.len() / rs) as u64;
            if have > 0 {
                let n = have.min(self.left) as usize;
                self.consumed = n * rs;
                self.left -= n as u64;
                self.done += n as u64;
                return Ok(n);
            }
            let Some(f) = self.fragments.get(self.next).copied() else {
                // The record counts were checked against the blocks at open.
                let at = self.fragments.last().map_or(0, |f| f.at);
                return Err(src.corrupt(at, "the data blocks end inside a record"));
            };
            let carry = self.buf.len() as u64;
            match f.zip {
                None => {
                    let chunk = (CHUNK_BYTES / rs).max(1) * rs;
                    let want = (f.len - self.pos).min(chunk as u64);
                    let start = f.data_at + self.pos;
                    self.chunk_at = start.saturating_sub(carry);
                    self.chunk_exact = true;
                    let old = self.buf.len();
                    self.buf.resize(old + want as usize, 0);
                    src.read_at(start, &mut self.buf[old..])?;
                    self.pos += want;
                    if self.pos >= f.len {
                        self.next += 1;
                        self.pos = 0;
                    }
                }
                Some((zip_len, columns)) => {
                    self.chunk_at = f.at;
                    self.chunk_exact = false;
                    inflate(src, &f, zip_len, &mut self.zbuf)?;
                    if columns > 0 {
                        untranspose(&self.zbuf, columns, &mut self.buf);
                    } else {
                        self.buf.extend_from_slice(&self.zbuf);
                    }
                    self.next += 1;
                }
            }
        }
    }
}

/// Inflates the DZ block `f` into `out` (which ends up with exactly `f.len` bytes).
pub(super) fn inflate(
    src: &mut Source,
    f: &Fragment,
    zip_len: u64,
    out: &mut Vec<u8>,
) -> Result<()> {
    out.clear();
    if out.try_reserve(f.len as usize).is_err() {
        return Err(src.corrupt(
            f.at,
            format!(
                "the DZ block's original length {} cannot be allocated",
                f.len
            ),
        ));
    }
    src.seek(f.data_at)?;
    let compressed = (&mut src.file).take(zip_len);
    let mut decoder = ZlibDecoder::new(compressed).take(f.len + 1);
    if let Err(e) = decoder.read_to_end(out) {
        return Err(src.corrupt(
            f.at,
            format!("the DZ block's deflate stream is broken ({e})"),
        ));
    }
    if out.len() as u64 != f.len {
        return Err(src.corrupt(
            f.at,
            format!(
                "the DZ block inflates to {}{} bytes, but its header says {}",
                out.len().min(f.len as usize),
                if out.len() as u64 > f.len {
                    " or more"
                } else {
                    ""
                },
                f.len
            ),
        ));
    }
    Ok(())
}

/// Appends to `out` the bytes of `z` with its transposition undone: the first whole
/// `columns`-byte rows are stored column by column, the remainder as is.
pub(super) fn untranspose(z: &[u8], columns: usize, out: &mut Vec<u8>) {
    let lines = z.len() / columns;
    let whole = lines * columns;
    let start = out.len();
    out.resize(start + z.len(), 0);
    let dst = &mut out[start..];
    for (j, column) in z[..whole].chunks_exact(lines.max(1)).enumerate() {
        for (i, &b) in column.iter().enumerate() {
            dst[i * columns + j] = b;
        }
    }
    dst[whole..].copy_from_slice(&z[whole..]);
}

/// The time channel's steps over the whole group: the rate, or why there is none.
pub(super) fn scan_time(
    src: &mut Source,
    mut stream: Stream,
    layout: &Layout,
    conversion: &Conversion,
    group: &str,
    name: &str,
) -> Result<Option<(f64, f64)>> {
    /// A step: its first sample, time, length and the byte of its record.
    #[derive(Clone, Copy)]
    struct Step {
        k: u64,
        t: f64,
        dt: f64,
        byte: u64,
    }
    let mut first = 0.0;
    let mut prev = 0.0;
    let mut n: u64 = 0;
    let mut lo: Option<Step> = None;
    let mut hi: Option<Step> = None;
    loop {
        let count = stream.next(src)?;
        if count == 0 {
            break;
        }
        for (i, record) in stream.chunk().chunks_exact(stream.record_size).enumerate() {
            let t = conversion.apply(layout.decode(record));
            if !t.is_finite() {
                return Err(ReadError::new(
                    &src.path,
                    Position::Binary {
                        byte: stream.byte_of(i, layout.offset),
                        channel: None,
                        sample: Some(n),
                    },
                    ErrorKind::NonUniform(format!(
                        "channel group '{group}': the time channel '{name}' holds {t} at sample {n}"
                    )),
                ));
            }
            if n == 0 {
                first = t;
            } else {
                let step = Step {
                    k: n - 1,
                    t: prev,
                    dt: t - prev,
                    byte: stream.byte_of(i, layout.offset),
                };
                if lo.is_none_or(|s| step.dt < s.dt) {
                    lo = Some(step);
                }
                if hi.is_none_or(|s| step.dt > s.dt) {
                    hi = Some(step);
                }
            }
            prev = t;
            n += 1;
        }
    }
    let (Some(lo), Some(hi)) = (lo, hi) else {
        return Ok(None);
    };
    let span = prev - first;
    let mean = span / (n - 1) as f64;
    if mean.is_nan() || mean <= 0.0 || mean.is_infinite() {
        return Err(src.error(
            lo.byte,
            ErrorKind::NonUniform(format!(
                "channel group '{group}': the time channel '{name}' does not increase (t[0] = {first} s, t[{}] = {prev} s)",
                n - 1
            )),
        ));
    }
    let worst = if hi.dt - mean >= mean - lo.dt { hi } else { lo };
    let off = (worst.dt - mean).abs() / mean;
    if off > UNIFORM_TOLERANCE {
        return Err(ReadError::new(
            &src.path,
            Position::Binary {
                byte: worst.byte,
                channel: None,
                sample: Some(worst.k),
            },
            ErrorKind::NonUniform(format!(
                "channel group '{group}': the time channel '{name}' is not uniformly sampled: the step from sample {} (t = {} s) to {} is {} s, {:.3} % off the mean step {} s (tolerance {} %), so no sample rate can be told",
                worst.k,
                short(worst.t),
                worst.k + 1,
                short(worst.dt),
                off * 100.0,
                short(mean),
                UNIFORM_TOLERANCE * 100.0
            )),
        ));
    }
    Ok(Some((
        significant((n - 1) as f64 / span, RATE_DIGITS),
        first,
    )))
}

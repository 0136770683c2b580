//! ASAM MDF 4.x (`.mf4`) recordings.
//!
//! # What is read
//!
//! - The 64-byte ID block: `"MDF     "` and a version `4.x` (the format is named
//!   `MDF 4.xx` from it). MDF 2/3 files, unfinalised files (`"UnFinMF "` or non-zero
//!   `id_unfin_flags`) are refused as [`ErrorKind::Unsupported`]; anything else as
//!   [`ErrorKind::BadMagic`].
//! - The HD block at byte 64: its start time (`start_time`, ISO 8601, with the time-zone offset
//!   where the file gives one), its comment (`comment`: the `<TX>` of the MD block) and the
//!   `<e name="…">` properties of that comment (author, project, …) go to
//!   [`FileInfo::metadata`], with the program of the ID block (`program`) and the tool of the
//!   first FH block (`tool`).
//! - The chains DG → CG → CN. Every DG must hold one channel group (a *sorted* file;
//!   `dg_rec_id_size` may be non-zero, the record ID is then skipped). A data group holding
//!   several channel groups (an unsorted file) is refused as unsupported. A channel group is
//!   named by its acquisition name (`cg_tx_acq_name`), else `group<k>` with `k` counting the
//!   channel groups of the file from 1. VLSD channel groups are skipped.
//! - Names from `cn_tx_name`, units from `cn_md_unit` (else the conversion's `cc_md_unit`);
//!   TX blocks give their text, MD blocks the text of their XML's `<TX>` element (or the whole
//!   text when there is none).
//! - The master channel of each group (`cn_type` 2, or 3 for a virtual master whose time is
//!   the conversion of the record index): with `cn_sync_type` 1 (time) it gives the group's
//!   sample rate, `(n − 1) / (t[n−1] − t[0])`, once every step lies within 0.1 % of the mean
//!   step (rounded to 12 significant digits, which drops the rounding noise of the stored
//!   time stamps); otherwise [`ErrorKind::NonUniform`] names the group and the worst step. The master
//!   is read in a first pass over the group's data at [`open`] (streaming, constant memory); a
//!   virtual master needs an identity or linear conversion. A master of another axis (angle,
//!   distance, index) or with another conversion gives no rate (then [`ReadOptions::fs`]
//!   applies). The master is not listed as a data channel.
//! - Data channels (`cn_type` 0): unsigned and signed integers (`cn_data_type` 0–3) of any
//!   width up to 64 bits, little- or big-endian when byte-aligned, little-endian also at a bit
//!   offset inside the first byte; IEEE floats of 32 or 64 bits (4, 5), little- or
//!   big-endian. Conversions (CC), as ASAM MDF 4.1 defines them: identity (0, or none),
//!   linear (1: `a + b·x`), rational (2: `(p1 x² + p2 x + p3) / (p4 x² + p5 x + p6)`),
//!   value-to-value tables with interpolation (4: straight lines between the keys, the end
//!   values beyond the ends, rounded as `numpy.interp`) and without (5: the nearest key's
//!   value, the lower key's at a tie), and value-range-to-value tables (6: the first range
//!   `lower ≤ x ≤ upper` holding `x` for integer raw values, `lower ≤ x < upper` for float
//!   ones, else the default). Invalidation bytes are skipped (no sample is dropped for its
//!   invalidation bit).
//! - Data: the DG's data link to a DT block, a DZ block, a DL list (a chain of DL blocks of
//!   DT/DZ blocks) or an HL header list over such a DL chain. DZ blocks of zip type 0
//!   (deflate) and 1 (transposed deflate: the zip parameter is the row length in bytes; the
//!   whole rows are stored column by column, the remainder as is) are inflated one block at a
//!   time; DT blocks are read 1 MiB at a time. Records may straddle block boundaries.
//!
//! # What is skipped or refused
//!
//! Skipped, each with a `skipped channel` line in the metadata (the file is still read):
//! channels of other types (strings, byte arrays, MIME, CANopen dates, complex), VLSD, MLSD,
//! synchronisation and virtual data channels, arrays and structures (a composition link),
//! big-endian integers at a bit offset, floats of other widths, and channels with any other
//! conversion (value or range to text: a channel of states; algebraic; text to value; bit
//! fields), the reason naming the conversion. A skipped channel asked for by name is
//! refused as [`ErrorKind::Skipped`] with that reason.
//!
//! Refused: unsorted data groups, data stored in other blocks than DT/DZ/DL/HL (RD, LD, DV,
//! SR), zip types other than 0 and 1 (the LZ4/Zstandard of MDF 4.3).
//!
//! # Errors
//!
//! A link outside the file, a block of the wrong type, a length that cannot hold the block's
//! links, a loop in a chain, a DZ block that does not inflate to its stated length (the zlib
//! checksum is verified) are [`ErrorKind::Corrupt`] at their byte offset. A data block that the
//! end of the file cuts off (an interrupted recording) is [`ErrorKind::Truncated`] at `open`,
//! with the complete records before the cut; with [`ReadOptions::allow_truncated`] the group
//! stops there and [`Recording::warnings`] says so. NaN and infinite samples are
//! [`ErrorKind::NotFinite`] with the channel and sample.

use crate::binary::{civil_from_days, input_len, le_u64, open_file, Input};
use crate::error::{ChannelRef, ErrorKind, Position, ReadError, Result};
use crate::recording::{ChannelInfo, FileInfo, ReadOptions, Recording};
use flate2::read::ZlibDecoder;
use std::collections::HashSet;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Length of the ID block that starts every file.
const ID_LEN: u64 = 64;
/// Length of a block header (`##XX`, reserved, length, link count).
const HEADER_LEN: u64 = 24;
/// Length of a DZ block's header with its fixed fields.
const DZ_HEADER_LEN: u64 = 48;
/// Bytes of a DT block read at once (whole records; at least one record).
const CHUNK_BYTES: usize = 1 << 20;
/// Deflate cannot expand a stream by more than about 1032 : 1; a DZ block that states a
/// larger original length is corrupt (and nothing is allocated from it).
const MAX_INFLATE_RATIO: u64 = 1032;
/// Each time step must be within this fraction of the mean step.
const UNIFORM_TOLERANCE: f64 = 1e-3;
/// Significant digits of a rate from time stamps: 12 keep any real clock deviation (the steps
/// agree to 0.1 %) and drop the rounding noise of `k / fs` stored as f64 (1000 Hz, not
/// 999.9999999999999 Hz).
const RATE_DIGITS: i32 = 12;

/// Opens an MDF 4 file: reads its metadata, scans each channel group's master channel for
/// the sample rate, and returns a reader positioned at the first sample.
///
/// Fails with [`ErrorKind::BadMagic`] when the file is not MDF, [`ErrorKind::Unsupported`]
/// for MDF 3 or a layout this reader refuses, [`ErrorKind::Truncated`] for a file cut inside
/// a data block (unless `options.allow_truncated`), [`ErrorKind::NonUniform`] for a group
/// whose time stamps are not uniform, and [`ErrorKind::Corrupt`] for contradictory structure.
pub fn open(path: &Path, options: &ReadOptions) -> Result<Reader> {
    open_from(path, open_file(path)?, options)
}

/// [`open`] on `file`, named `path` in errors and in the info.
pub(crate) fn open_from(path: &Path, mut file: Input, options: &ReadOptions) -> Result<Reader> {
    let len = input_len(path, &mut file)?;
    let mut src = Source {
        path: path.to_path_buf(),
        file: BufReader::new(file),
        len,
    };
    let mut parser = Parser {
        options,
        metadata: Vec::new(),
        groups: Vec::new(),
        channels: Vec::new(),
        infos: Vec::new(),
        warnings: Vec::new(),
        skipped: 0,
        cg_count: 0,
        start: None,
    };
    let format = parser.id_block(&mut src)?;
    let dg_first = parser.header_block(&mut src)?;
    parser.data_groups(&mut src, dg_first)?;
    if parser.infos.is_empty() {
        let kind = if parser.skipped == 0 {
            ErrorKind::Empty
        } else {
            ErrorKind::Unsupported(format!(
                "none of the file's {} channels is numeric data this reader decodes (see the skipped channels)",
                parser.skipped
            ))
        };
        return Err(ReadError::file(path, kind));
    }
    Ok(Reader {
        info: FileInfo {
            path: path.to_path_buf(),
            format,
            channels: parser.infos,
            metadata: parser.metadata,
        },
        src,
        groups: parser.groups,
        channels: parser.channels,
        warnings: parser.warnings,
    })
}

/// An open MDF 4 file, read one data block (or 1 MiB of a DT block) at a time.
pub struct Reader {
    info: FileInfo,
    src: Source,
    groups: Vec<Group>,
    channels: Vec<Channel>,
    warnings: Vec<String>,
}

impl Recording for Reader {
    fn info(&self) -> &FileInfo {
        &self.info
    }

    fn next_block(&mut self, channels: &[usize], out: &mut [Vec<f64>]) -> Result<bool> {
        crate::recording::check_selection(
            &self.src.path,
            channels,
            out.len(),
            self.channels.len(),
        )?;
        let mut groups: Vec<usize> = Vec::new();
        for &c in channels {
            let g = self.channels[c].group;
            if !groups.contains(&g) {
                groups.push(g);
            }
        }
        let mut any = false;
        for g in groups {
            let group = &mut self.groups[g];
            let first = group.stream.done;
            let n = group.stream.next(&mut self.src)?;
            if n == 0 {
                continue;
            }
            any = true;
            let stream = &group.stream;
            let rs = stream.record_size;
            for (slot, &c) in channels.iter().enumerate() {
                let chan = &self.channels[c];
                if chan.group != g {
                    continue;
                }
                let column = &mut out[slot];
                column.reserve(n);
                for (i, record) in stream.chunk().chunks_exact(rs).enumerate() {
                    let value = chan.conversion.apply(chan.layout.decode(record));
                    if !value.is_finite() {
                        let byte = stream.byte_of(i, chan.layout.offset);
                        return Err(ReadError::new(
                            &self.src.path,
                            Position::Binary {
                                byte,
                                channel: Some(ChannelRef::new(c, chan.name.clone())),
                                sample: Some(first + i as u64),
                            },
                            ErrorKind::NotFinite { value },
                        ));
                    }
                    column.push(value);
                }
            }
        }
        Ok(any)
    }

    fn warnings(&self) -> Vec<String> {
        self.warnings.clone()
    }

    fn start_time_s(&self, channel: usize) -> Option<f64> {
        let group = self.channels.get(channel)?.group;
        self.groups[group].start
    }
}

/// The file, its length, and the reads every parser step needs.
struct Source {
    path: PathBuf,
    file: BufReader<Input>,
    len: u64,
}

impl Source {
    fn corrupt(&self, byte: u64, what: impl Into<String>) -> ReadError {
        ReadError::corrupt(&self.path, byte, what)
    }

    fn error(&self, byte: u64, kind: ErrorKind) -> ReadError {
        ReadError::new(&self.path, Position::byte(byte), kind)
    }

    fn seek(&mut self, at: u64) -> Result<()> {
        self.file
            .seek(SeekFrom::Start(at))
            .map(|_| ())
            .map_err(|e| ReadError::io(&self.path, Some(at), e))
    }

    /// Fills `buf` from byte `at`; the range must lie inside the file.
    fn read_at(&mut self, at: u64, buf: &mut [u8]) -> Result<()> {
        let inside = at
            .checked_add(buf.len() as u64)
            .is_some_and(|end| end <= self.len);
        if !inside {
            return Err(self.corrupt(
                at,
                format!(
                    "{} bytes from here pass the end of the file ({} bytes)",
                    buf.len(),
                    self.len
                ),
            ));
        }
        self.seek(at)?;
        self.file
            .read_exact(buf)
            .map_err(|e| ReadError::io(&self.path, Some(at), e))
    }

    /// Checks the link stored at byte `from`: `None` for a nil link, else the address of a
    /// block header that lies inside the file.
    fn link(&self, from: u64, link: u64, what: &str) -> Result<Option<u64>> {
        if link == 0 {
            return Ok(None);
        }
        let inside = link >= ID_LEN
            && link
                .checked_add(HEADER_LEN)
                .is_some_and(|end| end <= self.len);
        if !inside {
            return Err(self.corrupt(
                from,
                format!(
                    "the {what} link points to byte {link}, outside the file ({} bytes)",
                    self.len
                ),
            ));
        }
        Ok(Some(link))
    }

    /// The header at `at`: block type, block length, link count.
    fn header(&mut self, at: u64) -> Result<([u8; 4], u64, u64)> {
        let mut h = [0u8; HEADER_LEN as usize];
        self.read_at(at, &mut h)?;
        let id = [h[0], h[1], h[2], h[3]];
        let length = le_u64(&h, 8);
        let links = le_u64(&h, 16);
        if &id[..2] != b"##" {
            return Err(self.corrupt(
                at,
                format!("no block starts here (found {})", block_name(&id)),
            ));
        }
        if length < HEADER_LEN || links > (length - HEADER_LEN) / 8 {
            return Err(self.corrupt(
                at,
                format!(
                    "the {} block's length {length} cannot hold its header and {links} links",
                    block_name(&id)
                ),
            ));
        }
        Ok((id, length, links))
    }

    /// The metadata block at `at` (already checked by [`Source::link`]), which must be one of
    /// `ids` and lie wholly inside the file.
    fn block(&mut self, at: u64, ids: &[&[u8; 4]], what: &str) -> Result<Block> {
        let (id, length, links) = self.header(at)?;
        if !ids.iter().any(|i| **i == id) {
            let wanted: Vec<String> = ids.iter().map(|i| block_name(i)).collect();
            return Err(self.corrupt(
                at,
                format!(
                    "the {what} should be a {} block, but a {} block is here",
                    wanted.join(" or "),
                    block_name(&id)
                ),
            ));
        }
        if at.checked_add(length).is_none_or(|end| end > self.len) {
            return Err(self.corrupt(
                at,
                format!(
                    "the {} block of {length} bytes passes the end of the file ({} bytes)",
                    block_name(&id),
                    self.len
                ),
            ));
        }
        // Bounded by the file's length (checked just above).
        let mut raw = vec![0u8; (length - HEADER_LEN) as usize];
        self.read_at(at + HEADER_LEN, &mut raw)?;
        let split = (links * 8) as usize;
        let link_values = (0..links as usize).map(|i| le_u64(&raw, i * 8)).collect();
        Ok(Block {
            at,
            id,
            links: link_values,
            data: raw.split_off(split),
        })
    }

    /// The text of a TX or MD block (MD: its `<TX>` element); empty for a nil link.
    fn text(&mut self, from: u64, link: u64, what: &str) -> Result<String> {
        Ok(match self.raw_text(from, link, what)? {
            None => String::new(),
            Some((true, xml)) => md_text(&xml),
            Some((false, text)) => text.trim().to_string(),
        })
    }

    /// The raw text of a TX or MD block, and whether it is MD (XML).
    fn raw_text(&mut self, from: u64, link: u64, what: &str) -> Result<Option<(bool, String)>> {
        let Some(at) = self.link(from, link, what)? else {
            return Ok(None);
        };
        let block = self.block(at, &[b"##TX", b"##MD"], what)?;
        let end = block
            .data
            .iter()
            .position(|&c| c == 0)
            .unwrap_or(block.data.len());
        let text = String::from_utf8_lossy(&block.data[..end]).into_owned();
        Ok(Some((&block.id == b"##MD", text)))
    }
}

/// A metadata block: its address, type, links and data section.
struct Block {
    at: u64,
    id: [u8; 4],
    links: Vec<u64>,
    data: Vec<u8>,
}

impl Block {
    /// Link `i`, or nil when the block has fewer links.
    fn link(&self, i: usize) -> u64 {
        self.links.get(i).copied().unwrap_or(0)
    }

    /// Byte offset of link `i` in the file (for messages).
    fn link_at(&self, i: usize) -> u64 {
        self.at + HEADER_LEN + 8 * i as u64
    }

    /// Byte offset of the data section's byte `i`.
    fn data_at(&self, i: usize) -> u64 {
        self.at + HEADER_LEN + 8 * self.links.len() as u64 + i as u64
    }

    /// Fails unless the block has at least `links` links and `data` bytes of data.
    fn need(&self, src: &Source, links: usize, data: usize) -> Result<()> {
        if self.links.len() < links || self.data.len() < data {
            return Err(src.corrupt(
                self.at,
                format!(
                    "the {} block has {} links and {} data bytes; at least {links} and {data} are needed",
                    block_name(&self.id),
                    self.links.len(),
                    self.data.len()
                ),
            ));
        }
        Ok(())
    }

    fn u8(&self, i: usize) -> u8 {
        self.data.get(i).copied().unwrap_or(0)
    }

    fn u16(&self, i: usize) -> u16 {
        le_u64(&self.data, i) as u16
    }

    fn u32(&self, i: usize) -> u32 {
        le_u64(&self.data, i) as u32
    }

    fn u64(&self, i: usize) -> u64 {
        le_u64(&self.data, i)
    }

    fn f64(&self, i: usize) -> f64 {
        f64::from_bits(le_u64(&self.data, i))
    }
}

/// A block type for messages: `##DT`, or the bytes escaped when they are not text.
fn block_name(id: &[u8; 4]) -> String {
    id.iter()
        .flat_map(|&b| std::ascii::escape_default(b))
        .map(char::from)
        .collect()
}

/// A sample value conversion (CC block), as ASAM MDF 4.1 defines it.
#[derive(Debug, Clone, PartialEq)]
enum Conversion {
    /// Physical = raw.
    Identity,
    /// Physical = offset + factor · raw.
    Linear { offset: f64, factor: f64 },
    /// Physical = (p1 x² + p2 x + p3) / (p4 x² + p5 x + p6).
    Rational([f64; 6]),
    /// Value to value with interpolation (CC type 4): keys ascending; between two keys the
    /// straight line through their values, below the first key the first value, above the
    /// last key the last value.
    Interpolated { keys: Vec<f64>, values: Vec<f64> },
    /// Value to value without interpolation (CC type 5): the value of the nearest key (of the
    /// lower one when `x` lies half-way), the end values beyond the ends.
    Nearest { keys: Vec<f64>, values: Vec<f64> },
    /// Value range to value (CC type 6): the value of the first range `[lower, upper]` that
    /// holds `x` (upper bound included for integer raw values, excluded for float ones),
    /// else `default`.
    Ranges {
        lower: Vec<f64>,
        upper: Vec<f64>,
        values: Vec<f64>,
        default: f64,
        float_raw: bool,
    },
}

impl Conversion {
    fn apply(&self, x: f64) -> f64 {
        match self {
            Conversion::Identity => x,
            Conversion::Linear { offset, factor } => factor * x + offset,
            Conversion::Rational([p1, p2, p3, p4, p5, p6]) => {
                let x2 = x * x;
                (p1 * x2 + p2 * x + p3) / (p4 * x2 + p5 * x + p6)
            }
            Conversion::Interpolated { keys, values } => {
                let last = keys.len() - 1;
                if x <= keys[0] {
                    return values[0];
                }
                if x >= keys[last] {
                    return values[last];
                }
                // The first key above x: keys[i - 1] <= x < keys[i].
                let i = keys.partition_point(|&k| k <= x);
                let (k0, k1) = (keys[i - 1], keys[i]);
                let (v0, v1) = (values[i - 1], values[i]);
                // The slope first, as numpy.interp (and so asammdf) rounds it.
                (v1 - v0) / (k1 - k0) * (x - k0) + v0
            }
            Conversion::Nearest { keys, values } => {
                let last = keys.len() - 1;
                if x <= keys[0] {
                    return values[0];
                }
                if x >= keys[last] {
                    return values[last];
                }
                // keys[i - 1] < x <= keys[i].
                let i = keys.partition_point(|&k| k < x);
                if x - keys[i - 1] <= keys[i] - x {
                    values[i - 1]
                } else {
                    values[i]
                }
            }
            Conversion::Ranges {
                lower,
                upper,
                values,
                default,
                float_raw,
            } => lower
                .iter()
                .zip(upper)
                .position(|(&lo, &hi)| lo <= x && if *float_raw { x < hi } else { x <= hi })
                .map_or(*default, |i| values[i]),
        }
    }
}

/// How a numeric channel's value lies in a record.
#[derive(Debug, Clone, Copy)]
struct Layout {
    /// Offset of the first byte in the record (after the record ID).
    offset: usize,
    /// Bytes spanned.
    width: usize,
    /// Bit offset inside the first byte (little-endian only).
    shift: u32,
    /// Bits of the value.
    bits: u32,
    big_endian: bool,
    kind: Kind,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Unsigned,
    Signed,
    Float,
}

impl Layout {
    /// The layout of a channel of `cn_data_type` `data_type`, or why it is not decoded.
    fn new(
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
    fn decode(&self, record: &[u8]) -> f64 {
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
    fn type_name(&self, scaled: bool) -> String {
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
struct Fragment {
    /// The block's address.
    at: u64,
    /// Where its data begins (DT: after the header; DZ: the compressed bytes).
    data_at: u64,
    /// Bytes of records it holds (DT: as far as the file goes; DZ: the original length).
    len: u64,
    /// For a DZ block: the compressed length and the transposition's row length (0: none).
    zip: Option<(u64, usize)>,
}

/// A group's records, whole records at a time, across its data blocks.
#[derive(Debug, Clone)]
struct Stream {
    fragments: Vec<Fragment>,
    /// The fragment to read next, and how far into it (DT).
    next: usize,
    pos: u64,
    /// Records of the current chunk, then the start of a record that straddles blocks.
    buf: Vec<u8>,
    /// Inflated bytes of a DZ block before transposition.
    zbuf: Vec<u8>,
    /// Bytes of `buf` handed out by the last [`Stream::next`].
    consumed: usize,
    /// Records still to hand out.
    left: u64,
    /// Records handed out so far.
    done: u64,
    record_size: usize,
    /// File offset of the chunk's first record, and whether it is exact (DT) or the DZ block.
    chunk_at: u64,
    chunk_exact: bool,
}

impl Stream {
    fn new(fragments: Vec<Fragment>, record_size: usize, records: u64) -> Self {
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
    fn chunk(&self) -> &[u8] {
        &self.buf[..self.consumed]
    }

    /// File offset of byte `offset` of record `i` of the chunk (the DZ block for DZ data).
    fn byte_of(&self, i: usize, offset: usize) -> u64 {
        if self.chunk_exact {
            self.chunk_at + (i * self.record_size + offset) as u64
        } else {
            self.chunk_at
        }
    }

    /// Loads the next chunk of whole records; returns how many (0 at the end).
    fn next(&mut self, src: &mut Source) -> Result<usize> {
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
fn inflate(src: &mut Source, f: &Fragment, zip_len: u64, out: &mut Vec<u8>) -> Result<()> {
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
fn untranspose(z: &[u8], columns: usize, out: &mut Vec<u8>) {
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

/// A channel group that holds listed channels.
struct Group {
    stream: Stream,
    /// The group's first time stamp (s), from its time master.
    start: Option<f64>,
}

/// A listed channel.
struct Channel {
    group: usize,
    name: String,
    layout: Layout,
    conversion: Conversion,
}

/// A CN block as far as this reader needs it.
struct Cn {
    at: u64,
    name: String,
    unit: String,
    cn_type: u8,
    sync_type: u8,
    /// The layout, or why the channel is not decoded.
    layout: std::result::Result<Layout, String>,
    /// The conversion, or why it is not applied.
    conversion: std::result::Result<Conversion, String>,
}

/// The state of [`open`] while it walks the blocks.
struct Parser<'a> {
    options: &'a ReadOptions,
    metadata: Vec<(String, String)>,
    groups: Vec<Group>,
    channels: Vec<Channel>,
    infos: Vec<ChannelInfo>,
    warnings: Vec<String>,
    /// Channels not listed.
    skipped: usize,
    /// Channel groups seen (for `group<k>` names).
    cg_count: usize,
    /// The first time stamp of the group being parsed, where its master tells one.
    start: Option<f64>,
}

impl Parser<'_> {
    /// Checks the ID block; returns the format name.
    fn id_block(&mut self, src: &mut Source) -> Result<String> {
        if src.len == 0 {
            return Err(ReadError::file(&src.path, ErrorKind::Empty));
        }
        let got = src.len.min(ID_LEN) as usize;
        let mut id = [0u8; ID_LEN as usize];
        src.read_at(0, &mut id[..got])?;
        let magic = b"MDF     ";
        if id.starts_with(b"UnFinMF ") {
            return Err(src.error(
                0,
                ErrorKind::Unsupported(
                    "an unfinalised MDF file (\"UnFinMF \"): finalise it with the writing tool first"
                        .into(),
                ),
            ));
        }
        let n = got.min(magic.len());
        if got < magic.len() || id[..n] != magic[..n] {
            return Err(src.error(
                0,
                ErrorKind::BadMagic {
                    format: "MDF",
                    expected: "\"MDF     \"".into(),
                },
            ));
        }
        let version: String = String::from_utf8_lossy(&id[8..16])
            .trim_matches(|c: char| c == ' ' || c == '\0')
            .to_string();
        if !version.starts_with("4.") {
            let what = if version.starts_with('3') || version.starts_with('2') {
                format!("MDF {version}: only MDF 4.x is read (convert the file to MDF 4, e.g. with asammdf)")
            } else {
                format!("MDF version '{version}': only MDF 4.x is read")
            };
            return Err(src.error(8, ErrorKind::Unsupported(what)));
        }
        if got < ID_LEN as usize {
            return Err(src.corrupt(
                0,
                format!(
                    "the file ends at byte {}, inside the 64-byte ID block",
                    src.len
                ),
            ));
        }
        let unfinished = le_u64(&id, 60) as u16;
        if unfinished != 0 {
            return Err(src.error(
                60,
                ErrorKind::Unsupported(format!(
                    "an unfinalised MDF file (id_unfin_flags {unfinished:#06x}): finalise it with the writing tool first"
                )),
            ));
        }
        let program = String::from_utf8_lossy(&id[16..24])
            .trim_matches(|c: char| c == ' ' || c == '\0')
            .to_string();
        if !program.is_empty() {
            self.metadata.push(("program".into(), program));
        }
        Ok(format!("MDF {version}"))
    }

    /// Reads the HD block (and the first FH block) into the metadata; returns the first DG.
    fn header_block(&mut self, src: &mut Source) -> Result<u64> {
        if src.len < ID_LEN + HEADER_LEN {
            return Err(src.corrupt(
                ID_LEN,
                format!("the file ends at byte {}, before the HD block", src.len),
            ));
        }
        let hd = src.block(ID_LEN, &[b"##HD"], "header (HD)")?;
        hd.need(src, 6, 13)?;
        let start_ns = hd.u64(0);
        let tz = hd.u16(8) as i16;
        let dst = hd.u16(10) as i16;
        let flags = hd.u8(12);
        self.metadata.push((
            "start_time".into(),
            format_start_time(start_ns, flags, i64::from(tz) + i64::from(dst)),
        ));
        if let Some((is_md, text)) = src.raw_text(hd.link_at(5), hd.link(5), "header comment")? {
            let comment = if is_md {
                md_text(&text)
            } else {
                text.trim().to_string()
            };
            if !comment.is_empty() {
                self.metadata.push(("comment".into(), comment));
            }
            if is_md {
                self.metadata.extend(xml_properties(&text));
            }
        }
        if let Some(fh_at) = src.link(hd.link_at(1), hd.link(1), "file history (FH)")? {
            let fh = src.block(fh_at, &[b"##FH"], "file history (FH)")?;
            fh.need(src, 2, 0)?;
            if let Some((true, xml)) = src.raw_text(fh.link_at(1), fh.link(1), "FH comment")? {
                let tool: Vec<String> = ["tool_id", "tool_version"]
                    .iter()
                    .filter_map(|tag| xml_element(&xml, tag))
                    .map(|s| xml_unescape(s).trim().to_string())
                    .filter(|s| !s.is_empty())
                    .collect();
                if !tool.is_empty() {
                    self.metadata.push(("tool".into(), tool.join(" ")));
                }
            }
        }
        Ok(hd.link(0))
    }

    /// Walks the DG chain from `first`.
    fn data_groups(&mut self, src: &mut Source, first: u64) -> Result<()> {
        let mut seen = HashSet::new();
        let mut from = ID_LEN + HEADER_LEN;
        let mut link = first;
        while let Some(at) = src.link(from, link, "data group (DG)")? {
            if !seen.insert(at) {
                return Err(src.corrupt(from, "the DG chain loops back on itself"));
            }
            let dg = src.block(at, &[b"##DG"], "data group (DG)")?;
            dg.need(src, 4, 1)?;
            self.data_group(src, &dg)?;
            from = dg.link_at(0);
            link = dg.link(0);
        }
        Ok(())
    }

    fn data_group(&mut self, src: &mut Source, dg: &Block) -> Result<()> {
        let record_id = match dg.u8(0) {
            n @ (0 | 1 | 2 | 4 | 8) => usize::from(n),
            n => {
                return Err(src.corrupt(
                    dg.data_at(0),
                    format!("record ID size {n} (only 0, 1, 2, 4 or 8 bytes exist)"),
                ))
            }
        };
        let mut cgs = Vec::new();
        let mut seen = HashSet::new();
        let (mut from, mut link) = (dg.link_at(1), dg.link(1));
        while let Some(at) = src.link(from, link, "channel group (CG)")? {
            if !seen.insert(at) {
                return Err(src.corrupt(from, "the CG chain loops back on itself"));
            }
            let cg = src.block(at, &[b"##CG"], "channel group (CG)")?;
            cg.need(src, 6, 32)?;
            from = cg.link_at(0);
            link = cg.link(0);
            cgs.push(cg);
        }
        if cgs.len() > 1 {
            let what = format!(
                "this data group holds {} channel groups in one record stream (an unsorted file)",
                cgs.len()
            );
            return Err(if record_id == 0 {
                src.corrupt(dg.at, format!("{what} without record IDs"))
            } else {
                src.error(
                    dg.at,
                    ErrorKind::Unsupported(format!(
                        "{what}: sort the file first (e.g. asammdf's MDF(...).save)"
                    )),
                )
            });
        }
        let Some(cg) = cgs.pop() else {
            return Ok(());
        };
        self.cg_count += 1;
        let acq_name = src.text(cg.link_at(2), cg.link(2), "acquisition name")?;
        let group_name = if acq_name.is_empty() {
            format!("group{}", self.cg_count)
        } else {
            acq_name
        };
        let cycles = cg.u64(8);
        let cg_flags = cg.u16(16);
        let data_bytes = cg.u32(24) as usize;
        let inval_bytes = cg.u32(28) as usize;
        let record_size = record_id + data_bytes + inval_bytes;
        if cg_flags & 1 != 0 {
            self.metadata.push((
                "skipped channel group".into(),
                format!("{group_name}: a VLSD channel group (variable-length signal data)"),
            ));
            return Ok(());
        }

        let cns = self.channel_blocks(src, &cg, record_id, data_bytes)?;
        let mut master: Option<&Cn> = None;
        let mut listed: Vec<(&Cn, Layout, Conversion)> = Vec::new();
        for cn in &cns {
            let skip = |what: String| {
                (
                    "skipped channel".to_string(),
                    format!("{group_name}/{}: {what}", cn.name),
                )
            };
            match cn.cn_type {
                2 | 3 => {
                    if master.is_none() {
                        master = Some(cn);
                    } else {
                        self.metadata.push(skip("a second master channel".into()));
                    }
                    continue;
                }
                0 => {}
                1 => {
                    self.metadata
                        .push(skip("a variable-length (VLSD) channel".into()));
                    self.skipped += 1;
                    continue;
                }
                4 => {
                    self.metadata.push(skip("a synchronisation channel".into()));
                    self.skipped += 1;
                    continue;
                }
                5 => {
                    self.metadata
                        .push(skip("a maximum-length (MLSD) channel".into()));
                    self.skipped += 1;
                    continue;
                }
                6 => {
                    self.metadata.push(skip("a virtual data channel".into()));
                    self.skipped += 1;
                    continue;
                }
                t => {
                    self.metadata.push(skip(format!("channel type {t}")));
                    self.skipped += 1;
                    continue;
                }
            }
            match (&cn.layout, &cn.conversion) {
                (Ok(layout), Ok(conversion)) => listed.push((cn, *layout, conversion.clone())),
                (Err(why), _) | (_, Err(why)) => {
                    self.metadata.push(skip(why.clone()));
                    self.skipped += 1;
                }
            }
        }
        if listed.is_empty() {
            return Ok(());
        }

        let (fragments, cut) = data_blocks(src, dg)?;
        let stored: u64 = fragments.iter().map(|f| f.len).sum();
        let available = if record_size == 0 {
            if cycles > 0 {
                return Err(src.corrupt(cg.at, format!("{cycles} records of 0 bytes")));
            }
            0
        } else {
            stored / record_size as u64
        };
        let mut records = cycles;
        if available < cycles {
            match cut {
                Some(cut_at) if self.options.allow_truncated => {
                    self.warnings.push(format!(
                        "{}: the file ends inside the data block at byte {cut_at}: channel group '{group_name}' read to its last complete record, {available} of {cycles}",
                        crate::error::file_label(&src.path)
                    ));
                    records = available;
                }
                Some(cut_at) => {
                    return Err(src.error(
                        cut_at,
                        ErrorKind::Truncated {
                            complete_samples: available,
                        },
                    ))
                }
                None => {
                    return Err(src.corrupt(
                        dg.link_at(2),
                        format!(
                            "channel group '{group_name}' counts {cycles} records of {record_size} bytes, but its data blocks hold {stored} bytes ({available} records)"
                        ),
                    ))
                }
            }
        }
        let stream = Stream::new(fragments, record_size, records);

        self.start = None;
        let rate = match master {
            None => None,
            Some(m) => self.master_rate(src, m, &stream, &group_name)?,
        }
        .or(self.options.fs);

        let group = self.groups.len();
        for (cn, layout, conversion) in listed {
            self.infos.push(ChannelInfo {
                group: group_name.clone(),
                name: cn.name.clone(),
                unit: cn.unit.clone(),
                sample_rate_hz: rate,
                samples: Some(records),
                data_type: layout.type_name(conversion != Conversion::Identity),
            });
            self.channels.push(Channel {
                group,
                name: cn.name.clone(),
                layout,
                conversion,
            });
        }
        self.groups.push(Group {
            stream,
            start: self.start.take(),
        });
        Ok(())
    }

    /// The CN chain of `cg`.
    fn channel_blocks(
        &mut self,
        src: &mut Source,
        cg: &Block,
        record_id: usize,
        data_bytes: usize,
    ) -> Result<Vec<Cn>> {
        let mut out = Vec::new();
        let mut seen = HashSet::new();
        let (mut from, mut link) = (cg.link_at(1), cg.link(1));
        while let Some(at) = src.link(from, link, "channel (CN)")? {
            if !seen.insert(at) {
                return Err(src.corrupt(from, "the CN chain loops back on itself"));
            }
            let cn = src.block(at, &[b"##CN"], "channel (CN)")?;
            cn.need(src, 8, 24)?;
            let name = src.text(cn.link_at(2), cn.link(2), "channel name")?;
            let mut unit = src.text(cn.link_at(6), cn.link(6), "channel unit")?;
            let cn_type = cn.u8(0);
            let sync_type = cn.u8(1);
            let data_type = cn.u8(2);
            let bit_offset = cn.u8(3);
            let byte_offset = cn.u32(4);
            let bit_count = cn.u32(8);
            let (conversion, cc_unit) = conversion(src, &cn, data_type)?;
            if unit.is_empty() {
                unit = cc_unit;
            }
            let mut layout = if cn.link(1) != 0 {
                Err("an array or structure (composition) channel".to_string())
            } else {
                Layout::new(data_type, bit_offset, byte_offset, bit_count, record_id)
            };
            if cn_type == 3 {
                layout = Err("virtual".into());
            }
            if let Ok(l) = &layout {
                let end = byte_offset as u64 * 8 + u64::from(bit_offset) + u64::from(bit_count);
                if end > data_bytes as u64 * 8 {
                    return Err(src.corrupt(
                        cn.data_at(4),
                        format!(
                            "channel '{name}' lies at bytes {}..{} of a record with {data_bytes} data bytes",
                            l.offset - record_id,
                            l.offset - record_id + l.width
                        ),
                    ));
                }
            }
            out.push(Cn {
                at,
                name,
                unit,
                cn_type,
                sync_type,
                layout,
                conversion,
            });
            from = cn.link_at(0);
            link = cn.link(0);
        }
        Ok(out)
    }

    /// The sample rate from the group's master channel `m`: `None` where it tells none.
    fn master_rate(
        &mut self,
        src: &mut Source,
        m: &Cn,
        stream: &Stream,
        group: &str,
    ) -> Result<Option<f64>> {
        let note = |why: &str| {
            (
                "no sample rate".to_string(),
                format!("{group}: the master channel '{}' {why}", m.name),
            )
        };
        if m.sync_type != 1 {
            let axis = match m.sync_type {
                0 => "is of no axis (sync type 0)",
                2 => "is an angle",
                3 => "is a distance",
                4 => "is a record index",
                _ => "is of an unknown axis",
            };
            self.metadata.push(note(axis));
            return Ok(None);
        }
        let conversion = match &m.conversion {
            Ok(c) => c.clone(),
            Err(why) => {
                self.metadata
                    .push(note(&format!("has a conversion not applied: {why}")));
                return Ok(None);
            }
        };
        if m.cn_type == 3 {
            // t[k] = conversion(k): a linear conversion's factor is the step.
            let step = match conversion {
                Conversion::Identity => 1.0,
                Conversion::Linear { factor, .. } => factor,
                _ => {
                    self.metadata
                        .push(note("is virtual with a non-linear conversion"));
                    return Ok(None);
                }
            };
            if !(step > 0.0 && step.is_finite()) {
                return Err(src.error(
                    m.at,
                    ErrorKind::NonUniform(format!(
                        "channel group '{group}': the virtual time channel '{}' steps by {step} s",
                        m.name
                    )),
                ));
            }
            self.start = Some(conversion.apply(0.0));
            return Ok(Some(1.0 / step));
        }
        let layout = match &m.layout {
            Ok(l) => *l,
            Err(why) => {
                self.metadata.push(note(&format!("is {why}")));
                return Ok(None);
            }
        };
        let scanned = scan_time(src, stream.clone(), &layout, &conversion, group, &m.name)?;
        Ok(scanned.map(|(rate, first)| {
            self.start = Some(first);
            rate
        }))
    }
}

/// The time channel's steps over the whole group: the rate, or why there is none.
fn scan_time(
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

/// `x` to 10 significant digits, for messages (a step of 0.0015 s, not 0.0014999999999999458).
fn short(x: f64) -> f64 {
    significant(x, 10)
}

/// `x` rounded to `digits` significant decimal digits.
pub(crate) fn significant(x: f64, digits: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(digits - 1 - x.abs().log10().floor() as i32);
    let rounded = (x * scale).round() / scale;
    if rounded.is_finite() {
        rounded
    } else {
        x
    }
}

/// A value-to-value table's keys must ascend and every entry be finite.
fn check_table(src: &Source, cc: &Block, keys: &[f64], values: &[f64]) -> Result<()> {
    if let Some(bad) = keys.iter().chain(values).find(|v| !v.is_finite()) {
        return Err(src.corrupt(
            cc.data_at(24),
            format!("a value-to-value table holds {bad}"),
        ));
    }
    if let Some(i) = keys.windows(2).position(|w| w[1] <= w[0]) {
        return Err(src.corrupt(
            cc.data_at(24 + 16 * (i + 1)),
            format!(
                "a value-to-value table's keys must ascend, but key {} ({}) follows {}",
                i + 1,
                keys[i + 1],
                keys[i]
            ),
        ));
    }
    Ok(())
}

/// The CN's conversion (or why it is not applied) and the conversion's unit; `data_type`
/// is the channel's `cn_data_type` (range tables treat float and integer raw values apart).
fn conversion(
    src: &mut Source,
    cn: &Block,
    data_type: u8,
) -> Result<(std::result::Result<Conversion, String>, String)> {
    let Some(at) = src.link(cn.link_at(4), cn.link(4), "conversion (CC)")? else {
        return Ok((Ok(Conversion::Identity), String::new()));
    };
    let cc = src.block(at, &[b"##CC"], "conversion (CC)")?;
    cc.need(src, 4, 24)?;
    let unit = src.text(cc.link_at(1), cc.link(1), "conversion unit")?;
    let cc_type = cc.u8(0);
    let values = usize::from(cc.u16(6));
    if cc.data.len() < 24 + 8 * values {
        return Err(src.corrupt(
            cc.at,
            format!(
                "the CC block states {values} values but holds {} data bytes",
                cc.data.len()
            ),
        ));
    }
    let value = |i: usize| cc.f64(24 + 8 * i);
    let need = |n: usize| {
        if values < n {
            Err(src.corrupt(
                cc.data_at(6),
                format!(
                    "a conversion of type {cc_type} needs {n} values, the CC block has {values}"
                ),
            ))
        } else {
            Ok(())
        }
    };
    let conv = match cc_type {
        0 => Ok(Conversion::Identity),
        1 => {
            need(2)?;
            Ok(Conversion::Linear {
                offset: value(0),
                factor: value(1),
            })
        }
        2 => {
            need(6)?;
            Ok(Conversion::Rational([
                value(0),
                value(1),
                value(2),
                value(3),
                value(4),
                value(5),
            ]))
        }
        4 | 5 => {
            need(2)?;
            if values % 2 != 0 {
                return Err(src.corrupt(
                    cc.data_at(6),
                    format!("a value-to-value table (CC type {cc_type}) of {values} values (key, value pairs)"),
                ));
            }
            let keys: Vec<f64> = (0..values / 2).map(|i| value(2 * i)).collect();
            let results: Vec<f64> = (0..values / 2).map(|i| value(2 * i + 1)).collect();
            check_table(src, &cc, &keys, &results)?;
            Ok(if cc_type == 4 {
                Conversion::Interpolated {
                    keys,
                    values: results,
                }
            } else {
                Conversion::Nearest {
                    keys,
                    values: results,
                }
            })
        }
        6 => {
            need(1)?;
            if values % 3 != 1 {
                return Err(src.corrupt(
                    cc.data_at(6),
                    format!("a value-range-to-value table (CC type 6) of {values} values (3 per range and a default)"),
                ));
            }
            let ranges = values / 3;
            let lower: Vec<f64> = (0..ranges).map(|i| value(3 * i)).collect();
            let upper: Vec<f64> = (0..ranges).map(|i| value(3 * i + 1)).collect();
            let results: Vec<f64> = (0..ranges).map(|i| value(3 * i + 2)).collect();
            let all = lower.iter().chain(&upper).chain(&results);
            if let Some(bad) = all
                .chain([value(values - 1)].iter())
                .find(|v| !v.is_finite())
            {
                return Err(src.corrupt(
                    cc.data_at(24),
                    format!("a value-range-to-value table (CC type 6) holds {bad}"),
                ));
            }
            Ok(Conversion::Ranges {
                lower,
                upper,
                values: results,
                default: value(values - 1),
                float_raw: matches!(data_type, 4 | 5),
            })
        }
        t => {
            let what = match t {
                3 => "algebraic conversion (CC type 3): formulas are not evaluated",
                7 => "value-to-text conversion (CC type 7): a channel of states, not numbers",
                8 => "value-range-to-text conversion (CC type 8): a channel of states, not numbers",
                9 => "text-to-value conversion (CC type 9)",
                10 => "text-to-text conversion (CC type 10)",
                11 => "bit-field-to-text conversion (CC type 11): a channel of states, not numbers",
                _ => "unknown conversion type",
            };
            if t > 11 {
                Err(format!("{what} {t}"))
            } else {
                Err(what.to_string())
            }
        }
    };
    Ok((conv, unit))
}

/// The data blocks of `dg` in order, and the address of the block the end of the file cuts
/// (later blocks are not listed).
fn data_blocks(src: &mut Source, dg: &Block) -> Result<(Vec<Fragment>, Option<u64>)> {
    let mut list = Fragments {
        fragments: Vec::new(),
        cut: None,
    };
    let from = dg.link_at(2);
    let link = dg.link(2);
    if link == 0 {
        return Ok((list.fragments, None));
    }
    if link.checked_add(HEADER_LEN).is_none_or(|end| end > src.len) && link >= ID_LEN {
        // The data block never reached the file.
        return Ok((list.fragments, Some(link)));
    }
    let Some(at) = src.link(from, link, "data")? else {
        return Ok((list.fragments, None));
    };
    let (id, _, _) = src.header(at)?;
    match &id {
        b"##DT" | b"##DZ" => list.push(src, from, at)?,
        b"##DL" => list.walk_dl(src, at)?,
        b"##HL" => {
            let hl = src.block(at, &[b"##HL"], "header list (HL)")?;
            hl.need(src, 1, 3)?;
            if let Some(dl) = src.link(hl.link_at(0), hl.link(0), "data list (DL)")? {
                list.walk_dl(src, dl)?;
            }
        }
        _ => {
            return Err(src.error(
                at,
                ErrorKind::Unsupported(format!(
                    "data in a {} block (only DT, DZ, DL and HL are read)",
                    block_name(&id)
                )),
            ))
        }
    }
    Ok((list.fragments, list.cut))
}

/// The data blocks found so far, and the block the end of the file cuts.
struct Fragments {
    fragments: Vec<Fragment>,
    cut: Option<u64>,
}

impl Fragments {
    /// Walks a chain of DL blocks from `first`.
    fn walk_dl(&mut self, src: &mut Source, first: u64) -> Result<()> {
        let mut seen = HashSet::new();
        let mut at = first;
        loop {
            if !seen.insert(at) {
                return Err(src.corrupt(at, "the DL chain loops back on itself"));
            }
            let dl = src.block(at, &[b"##DL"], "data list (DL)")?;
            dl.need(src, 1, 8)?;
            let count = dl.u32(4) as usize;
            if count > dl.links.len() - 1 {
                return Err(src.corrupt(
                    dl.data_at(4),
                    format!(
                        "the DL block lists {count} data blocks but has {} links for them",
                        dl.links.len() - 1
                    ),
                ));
            }
            for i in 1..=count {
                if self.cut.is_some() {
                    return Ok(());
                }
                self.push(src, dl.link_at(i), dl.link(i))?;
            }
            match src.link(dl.link_at(0), dl.link(0), "next data list (DL)")? {
                Some(next) => at = next,
                None => return Ok(()),
            }
        }
    }

    /// Adds the DT or DZ block that the link at byte `from` points to.
    fn push(&mut self, src: &mut Source, from: u64, at: u64) -> Result<()> {
        if self.cut.is_some() {
            return Ok(());
        }
        if at < ID_LEN {
            return Err(src.corrupt(
                from,
                format!("the data block link points to byte {at}, inside the ID block"),
            ));
        }
        if at.checked_add(HEADER_LEN).is_none_or(|end| end > src.len) {
            // The block never reached the file: the recording stops before it.
            self.cut = Some(at);
            return Ok(());
        }
        let (id, length, links) = src.header(at)?;
        let data_at = at.saturating_add(HEADER_LEN + 8 * links);
        match &id {
            b"##DT" => {
                let len = length - HEADER_LEN - 8 * links;
                let avail = src.len.saturating_sub(data_at);
                if len > avail {
                    self.cut = Some(at);
                }
                self.fragments.push(Fragment {
                    at,
                    data_at,
                    len: len.min(avail),
                    zip: None,
                });
            }
            b"##DZ" => {
                if links != 0 || length < DZ_HEADER_LEN {
                    return Err(src.corrupt(
                        at,
                        format!("a DZ block of {length} bytes with {links} links"),
                    ));
                }
                if at + DZ_HEADER_LEN > src.len {
                    self.cut = Some(at);
                    return Ok(());
                }
                let mut h = [0u8; (DZ_HEADER_LEN - HEADER_LEN) as usize];
                src.read_at(at + HEADER_LEN, &mut h)?;
                let original = [h[0], h[1]];
                let zip_type = h[2];
                let param = le_u64(&h, 4) as u32;
                let org_len = le_u64(&h, 8);
                let zip_len = le_u64(&h, 16);
                if &original != b"DT" {
                    return Err(src.error(
                        at,
                        ErrorKind::Unsupported(format!(
                            "a DZ block of {} data in a data group's record stream",
                            String::from_utf8_lossy(&original)
                        )),
                    ));
                }
                let columns = match zip_type {
                    0 => 0,
                    1 if param == 0 => {
                        return Err(src.corrupt(at, "a transposed DZ block with a row length of 0"))
                    }
                    1 => param as usize,
                    t => {
                        return Err(src.error(
                            at,
                            ErrorKind::Unsupported(format!(
                                "DZ zip type {t} (only 0, deflate, and 1, transposed deflate)"
                            )),
                        ))
                    }
                };
                if zip_len > length - DZ_HEADER_LEN {
                    return Err(src.corrupt(
                        at,
                        format!("the DZ block of {length} bytes states {zip_len} compressed bytes"),
                    ));
                }
                if org_len > zip_len.saturating_mul(MAX_INFLATE_RATIO).saturating_add(64) {
                    return Err(src.corrupt(
                        at,
                        format!(
                            "the DZ block states {org_len} original bytes from {zip_len} compressed ones, more than deflate can give"
                        ),
                    ));
                }
                if (at + DZ_HEADER_LEN)
                    .checked_add(zip_len)
                    .is_none_or(|end| end > src.len)
                {
                    self.cut = Some(at);
                    return Ok(());
                }
                self.fragments.push(Fragment {
                    at,
                    data_at: at + DZ_HEADER_LEN,
                    len: org_len,
                    zip: Some((zip_len, columns)),
                });
            }
            _ => {
                return Err(src.corrupt(
                    from,
                    format!(
                        "a data link points to a {} block, not DT or DZ",
                        block_name(&id)
                    ),
                ))
            }
        }
        Ok(())
    }
}

/// `hd_start_time_ns` as ISO 8601: UTC (`Z`), with the file's offset where it gives one, or
/// marked as local time.
fn format_start_time(ns: u64, flags: u8, offset_min: i64) -> String {
    let local = flags & 1 != 0;
    let offsets = flags & 2 != 0 && !local;
    let shift = if offsets { offset_min * 60 } else { 0 };
    let secs = (ns / 1_000_000_000) as i64 + shift;
    let frac = ns % 1_000_000_000;
    let (y, m, d) = civil_from_days(secs.div_euclid(86_400));
    let sod = secs.rem_euclid(86_400);
    let mut s = format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}",
        sod / 3600,
        sod / 60 % 60,
        sod % 60
    );
    if frac != 0 {
        let digits = format!("{frac:09}");
        s.push('.');
        s.push_str(digits.trim_end_matches('0'));
    }
    if local {
        s.push_str(" (local time)");
    } else if offsets && offset_min != 0 {
        let sign = if offset_min < 0 { '-' } else { '+' };
        let a = offset_min.abs();
        s.push_str(&format!("{sign}{:02}:{:02}", a / 60, a % 60));
    } else {
        s.push('Z');
    }
    s
}

/// The text of an MD block: its `<TX>` element, or the whole text when it has none.
fn md_text(xml: &str) -> String {
    match xml_element(xml, "TX") {
        Some(tx) => xml_unescape(tx).trim().to_string(),
        None => xml.trim().to_string(),
    }
}

/// The content of the first `<tag …>…</tag>` (or `""` for `<tag/>`) in `xml`.
fn xml_element<'a>(xml: &'a str, tag: &str) -> Option<&'a str> {
    let open = format!("<{tag}");
    let mut rest = xml;
    while let Some(i) = rest.find(&open) {
        let after = &rest[i + open.len()..];
        match after.chars().next() {
            Some('>') => {
                let body = &after[1..];
                let close = format!("</{tag}>");
                return body.find(&close).map(|j| &body[..j]);
            }
            Some(c) if c == '/' || c.is_whitespace() => {
                let end = after.find('>')?;
                if after[..end].ends_with('/') {
                    return Some("");
                }
                let body = &after[end + 1..];
                let close = format!("</{tag}>");
                return body.find(&close).map(|j| &body[..j]);
            }
            _ => rest = after,
        }
    }
    None
}

/// The `<e name="key">value</e>` properties of an MD comment, in order.
fn xml_properties(xml: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut rest = xml;
    while let Some(i) = rest.find("<e ") {
        rest = &rest[i + 3..];
        let Some(end) = rest.find('>') else { break };
        let attrs = &rest[..end];
        let body = &rest[end + 1..];
        if attrs.ends_with('/') {
            rest = body;
            continue;
        }
        let Some(close) = body.find("</e>") else {
            break;
        };
        if let Some(name) = xml_attribute(attrs, "name") {
            let value = xml_unescape(&body[..close]).trim().to_string();
            if !value.is_empty() {
                out.push((name, value));
            }
        }
        rest = &body[close..];
    }
    out
}

/// The value of attribute `name` in an element's attribute text.
fn xml_attribute(attrs: &str, name: &str) -> Option<String> {
    let mut rest = attrs;
    while let Some(i) = rest.find(name) {
        let before_ok = i == 0 || rest[..i].ends_with(char::is_whitespace);
        let after = rest[i + name.len()..].trim_start();
        if before_ok {
            if let Some(v) = after.strip_prefix('=') {
                let v = v.trim_start();
                let quote = v.chars().next()?;
                if quote == '"' || quote == '\'' {
                    let v = &v[1..];
                    let end = v.find(quote)?;
                    return Some(xml_unescape(&v[..end]));
                }
            }
        }
        rest = &rest[i + name.len()..];
    }
    None
}

/// `&lt;` `&gt;` `&amp;` `&quot;` `&apos;` and numeric character references, decoded.
fn xml_unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(i) = rest.find('&') {
        out.push_str(&rest[..i]);
        rest = &rest[i..];
        let Some(end) = rest.find(';').filter(|&e| e <= 12) else {
            out.push('&');
            rest = &rest[1..];
            continue;
        };
        let entity = &rest[1..end];
        let decoded = match entity {
            "lt" => Some('<'),
            "gt" => Some('>'),
            "amp" => Some('&'),
            "quot" => Some('"'),
            "apos" => Some('\''),
            _ => entity
                .strip_prefix("#x")
                .or_else(|| entity.strip_prefix("#X"))
                .and_then(|h| u32::from_str_radix(h, 16).ok())
                .or_else(|| entity.strip_prefix('#').and_then(|d| d.parse().ok()))
                .and_then(char::from_u32),
        };
        match decoded {
            Some(c) => {
                out.push(c);
                rest = &rest[end + 1..];
            }
            None => {
                out.push('&');
                rest = &rest[1..];
            }
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn start_time_forms() {
        let ns = 1_715_938_215_000_000_000; // 2024-05-17T09:30:15Z
        assert_eq!(format_start_time(ns, 0, 0), "2024-05-17T09:30:15Z");
        assert_eq!(format_start_time(ns, 2, 0), "2024-05-17T09:30:15Z");
        assert_eq!(format_start_time(ns, 2, 120), "2024-05-17T11:30:15+02:00");
        assert_eq!(
            format_start_time(ns + 250_000_000, 1, 0),
            "2024-05-17T09:30:15.25 (local time)"
        );
    }

    #[test]
    fn md_text_and_properties() {
        let xml = "<HDcomment>\n<TX>a &lt;b&gt; &amp; c&#x21;</TX>\n<common_properties>\n\
                   <e name=\"author\">rig</e><e name=\"empty\"/><e type=\"x\" name='project'>miso</e>\n\
                   </common_properties></HDcomment>";
        assert_eq!(md_text(xml), "a <b> & c!");
        assert_eq!(
            xml_properties(xml),
            vec![
                ("author".to_string(), "rig".to_string()),
                ("project".to_string(), "miso".to_string())
            ]
        );
        assert_eq!(md_text("<CNunit><TX/></CNunit>"), "");
        assert_eq!(md_text("plain"), "plain");
        assert_eq!(xml_element("<TXT>no</TXT><TX>yes</TX>", "TX"), Some("yes"));
        assert_eq!(xml_unescape("a & b &bogus; &#65;"), "a & b &bogus; A");
    }

    #[test]
    fn bit_packed_and_big_endian_integers() {
        // 12-bit unsigned at bit 4 of byte 1: bytes [.., 0xB0, 0x5A] hold 0x5AB.
        let l = Layout::new(0, 4, 1, 12, 0).unwrap();
        assert_eq!(l.decode(&[0xFF, 0xB0, 0x5A]), f64::from(0x5AB));
        // Signed 12-bit 0xFFF is -1.
        let s = Layout::new(2, 4, 1, 12, 0).unwrap();
        assert_eq!(s.decode(&[0x00, 0xF0, 0xFF]), -1.0);
        // Big-endian i16 after a 1-byte record ID.
        let b = Layout::new(3, 0, 0, 16, 1).unwrap();
        assert_eq!(b.decode(&[7, 0xFF, 0xFE]), -2.0);
        assert_eq!(b.type_name(true), "i16 BE (scaled)");
        // f32 big-endian.
        let f = Layout::new(5, 0, 0, 32, 0).unwrap();
        assert_eq!(f.decode(&1.5f32.to_be_bytes()), 1.5);
        // u64 full width.
        let u = Layout::new(0, 0, 0, 64, 0).unwrap();
        assert_eq!(u.decode(&u64::MAX.to_le_bytes()), u64::MAX as f64);
        assert!(Layout::new(1, 3, 0, 5, 0).is_err());
        assert!(Layout::new(4, 0, 0, 16, 0).is_err());
        assert!(Layout::new(7, 0, 0, 8, 0).is_err());
    }

    #[test]
    fn transposition_is_undone_with_the_remainder_as_is() {
        // Three rows of 2 bytes (ab, cd, ef) then a remainder byte z.
        let z = [b'a', b'c', b'e', b'b', b'd', b'f', b'z'];
        let mut out = vec![b'#'];
        untranspose(&z, 2, &mut out);
        assert_eq!(out, b"#abcdefz");
    }

    #[test]
    fn rates_lose_only_rounding_noise() {
        assert_eq!(significant(999.9999999999999, RATE_DIGITS), 1000.0);
        assert_eq!(significant(500.00000000000006, RATE_DIGITS), 500.0);
        assert_eq!(significant(1000.0000001, RATE_DIGITS), 1000.0000001);
        assert_eq!(short(0.0014999999999999458), 0.0015);
        assert_eq!(significant(0.0, 3), 0.0);
    }

    #[test]
    fn conversions() {
        let lin = Conversion::Linear {
            offset: -3.5,
            factor: 0.125,
        };
        assert_eq!(lin.apply(8.0), -2.5);
        let rat = Conversion::Rational([1.0, 0.0, 0.0, 0.0, 0.0, 2.0]);
        assert_eq!(rat.apply(3.0), 4.5);
        let ranges = |float_raw| Conversion::Ranges {
            lower: vec![0.0, 10.0],
            upper: vec![10.0, 20.0],
            values: vec![1.0, 2.0],
            default: -1.0,
            float_raw,
        };
        // Integer raw values include the upper bound (the first range wins), floats do not.
        assert_eq!(ranges(false).apply(10.0), 1.0);
        assert_eq!(ranges(true).apply(10.0), 2.0);
        assert_eq!(ranges(true).apply(20.0), -1.0);
        assert_eq!(ranges(false).apply(20.0), 2.0);
        assert_eq!(ranges(false).apply(-0.5), -1.0);
        let keys = vec![0.0, 10.0, 20.0];
        let values = vec![0.0, 100.0, 50.0];
        let table = Conversion::Interpolated {
            keys: keys.clone(),
            values: values.clone(),
        };
        assert_eq!(table.apply(2.5), 25.0);
        assert_eq!(table.apply(15.0), 75.0);
        assert_eq!(table.apply(-3.0), 0.0);
        assert_eq!(table.apply(30.0), 50.0);
        let nearest = Conversion::Nearest { keys, values };
        assert_eq!(nearest.apply(5.0), 0.0);
        assert_eq!(nearest.apply(5.5), 100.0);
        assert_eq!(nearest.apply(99.0), 50.0);
    }
}

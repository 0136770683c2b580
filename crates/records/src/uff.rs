//! Universal file format (UFF) dataset 58 ("function at nodal DOF"), ASCII and binary 58b.
//!
//! # Layout
//!
//! A universal file is a sequence of datasets. Each opens with a line `    -1`, then a line
//! holding the dataset number (`    58`, or `    58b` with the binary fields below), its
//! records, and a closing `    -1` line. Blank lines between datasets are allowed. Datasets
//! other than 58 (151 header, 164 units, 2411 nodes, …) are skipped, their binary `b` variants
//! by the byte count of their header line.
//!
//! Each dataset 58 is one channel. Records 1–11 are 80-column ASCII lines:
//!
//! - record 1, ID line 1: the channel's name (trimmed; `record<k>` where it is empty or
//!   `NONE`, k the 1-based number of the dataset 58 in the file);
//! - records 2–5, ID lines 2–5 of the file's first dataset 58: [`FileInfo::metadata`], as
//!   `ID line 2` … `ID line 5` (empty and `NONE` lines left out);
//! - record 6, field 1 (I5): the function type; only 1, a time response, is a channel;
//! - record 7 (3I10, 3E13.5): ordinate data type (2 real f32, 4 real f64, 5 and 6 complex),
//!   number of values, abscissa spacing (1 even, 0 uneven), abscissa minimum and increment.
//!   The sample rate is 1 / increment (the abscissa is taken to be in seconds), or the whole
//!   number of hertz whose increment, rounded to the digits written, is the one in the file
//!   (E13.5 keeps 6 digits: 48 kHz is written `2.08333E-05`, whose inverse is 48000.08).
//!   Where the increment is not a positive number, [`ReadOptions::fs`] gives the rate, or
//!   the file is refused ([`ErrorKind::NoRate`]);
//! - record 9, field 6 (columns 47–67): the ordinate's unit label (`NONE` is no unit).
//!
//! Record 12, the data, is text in ASCII dataset 58: numbers in fixed-width fields (E13.5,
//! 6 a line, for f32; E20.12, 4 a line, for f64). A line is read by whitespace; where that
//! fails (numbers that touch, such as `-1.00000E+00-2.00000E+00`), by the fixed field width
//! of its precision, then by splitting at a sign that follows a digit. Fortran's `D`
//! exponent is read as `E`. A cell that none of these reads is [`ErrorKind::NotANumber`],
//! at its line and channel ([`Position::Text`]).
//!
//! In 58b the dataset line reads `58b`, byte ordering (1 little, 2 big endian),
//! floating-point format (2 IEEE 754), the number of ASCII lines that follow (11) and the
//! number of data bytes. The data bytes follow the 11 header lines directly; the closing
//! `    -1` follows them (after an optional line end).
//!
//! # Refused or skipped
//!
//! - A dataset 58 that is not a real time response (another function type, such as an FRF
//!   or a spectrum; complex ordinates; an unknown ordinate type; 58b data not in IEEE 754)
//!   is skipped: it is not listed, and the record's warnings
//!   ([`RecordSource::warnings`](crate::RecordSource::warnings)) name it. A file in which no
//!   dataset 58 is left is refused ([`ErrorKind::Unsupported`]).
//! - A time response with uneven abscissa spacing is listed, without a sample rate, and
//!   refused with [`ErrorKind::NonUniform`] when a read selects it.
//! - A record whose data holds fewer (or more) values than record 7 declares, a 58b byte
//!   count that contradicts record 7, or data not followed by the closing `    -1` line:
//!   [`ErrorKind::Corrupt`] (a file that simply ends after the last values is complete).
//! - A file that ends inside a dataset: [`ErrorKind::Truncated`] at `open`. With
//!   [`ReadOptions::allow_truncated`], the datasets before the cut are read; if the cut is
//!   inside a channel's data, that channel keeps its complete samples (values on complete
//!   lines, whole binary values) and every channel is read up to that count, so that they
//!   stay of equal length. A final data line without its line end counts as cut.
//! - NaN or infinite samples: [`ErrorKind::NotFinite`], when `next_block` reaches them, at
//!   the byte offset, channel and sample index (text cells too).
//!
//! # Memory
//!
//! Opening reads the file once, line by line (seeking over binary data), to index the
//! records: where each channel's data starts, how many values it holds and how they are
//! stored; it checks that every text value reads as a number and that each record holds the
//! values record 7 declares. No sample is kept. Each block of the read then takes, for each selected
//! channel in turn, up to [`BLOCK_VALUES`] values (text: whole lines, so a block may hold up
//! to a line more) from that channel's own position in the file.

mod functions;
mod lines;
mod scan;
mod write;

use lines::*;
use scan::*;

pub use functions::{read_functions, FunctionDataset, Values};
pub use write::{write_function, Dof, Function, Ordinates};

use crate::binary::{input_len, open_file, Input};
use crate::error::{ChannelRef, ErrorKind, Position, ReadError, Result};
use crate::recording::{ChannelInfo, FileInfo, ReadOptions, Recording};
use std::io::{self, BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Values one block of the read takes of a channel (a text block ends at the
/// end of the line that reaches this count).
pub const BLOCK_VALUES: usize = 65536;

/// The longest line read; universal files have 80 columns.
const MAX_LINE: usize = 64 * 1024;

/// Skipped datasets 58 that get a warning of their own (the rest are counted).
const MAX_SKIP_NOTES: u64 = 10;

/// Function types of record 6, for the messages about skipped datasets.
const FUNCTION_TYPES: [&str; 28] = [
    "general or unknown",
    "time response",
    "auto spectrum",
    "cross spectrum",
    "frequency response function",
    "transmissibility",
    "coherence",
    "auto correlation",
    "cross correlation",
    "power spectral density",
    "energy spectral density",
    "probability density function",
    "spectrum",
    "cumulative frequency distribution",
    "peaks valley",
    "stress/cycles",
    "strain/cycles",
    "orbit",
    "mode indicator function",
    "force pattern",
    "partial power",
    "partial coherence",
    "eigenvalue",
    "eigenvector",
    "shock response spectrum",
    "finite impulse response filter",
    "multiple coherence",
    "order function",
];

/// How a channel's values are stored.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Storage {
    /// Text (ASCII dataset 58).
    Text,
    /// Binary 58b.
    Binary {
        /// Big-endian byte order.
        big_endian: bool,
    },
}

/// Precision of the ordinate values.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Precision {
    F32,
    F64,
}

impl Precision {
    /// Bytes of one binary value.
    fn size(self) -> u64 {
        match self {
            Precision::F32 => 4,
            Precision::F64 => 8,
        }
    }

    /// The fixed field width of one text value.
    fn width(self) -> usize {
        match self {
            Precision::F32 => 13,
            Precision::F64 => 20,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

/// Where a listed channel's data is and how it is stored.
#[derive(Debug, Clone)]
struct Record {
    storage: Storage,
    precision: Precision,
    /// Uneven abscissa: listed, refused when selected.
    uneven: bool,
    /// Byte offset of the first data line (text) or byte (binary).
    data_offset: u64,
    /// 1-based line number of the first data line, where lines are countable (no binary
    /// data precedes it).
    data_line: Option<u64>,
    /// Samples to deliver.
    samples: u64,
}

/// A channel's read position.
#[derive(Debug, Clone)]
struct Cursor {
    offset: u64,
    line: Option<u64>,
    done: u64,
}

/// A UFF dataset 58/58b file opened for reading: the index of its channels, and each
/// channel's read position.
#[derive(Debug)]
pub(crate) struct Reader {
    path: PathBuf,
    file: BufReader<Input>,
    info: FileInfo,
    records: Vec<Record>,
    cursors: Vec<Cursor>,
    warnings: Vec<String>,
    line: Vec<u8>,
    bytes: Vec<u8>,
    values: Vec<f64>,
    /// Refuse a non-finite sample (see [`ReadOptions::allow_non_finite`]).
    finite_only: bool,
}

/// Open a universal file, index its dataset 58 channels, and check its structure.
///
/// Fails with [`ErrorKind::BadMagic`] if the file does not start with a `    -1` line,
/// [`ErrorKind::Truncated`] if it ends inside a dataset (unless `options.allow_truncated`),
/// [`ErrorKind::Corrupt`] where records contradict themselves, [`ErrorKind::NotANumber`] at
/// a data cell that is no number, and [`ErrorKind::Unsupported`] if no dataset is a real time
/// response.
pub(crate) fn open(path: &Path, options: &ReadOptions) -> Result<Reader> {
    open_from(path, open_file(path)?, options)
}

/// [`open`] on `file`, named `path` in errors and in the info.
pub(crate) fn open_from(path: &Path, mut file: Input, options: &ReadOptions) -> Result<Reader> {
    let len = input_len(path, &mut file)?;
    let mut r = BufReader::with_capacity(64 * 1024, file);
    check_magic(path, &mut r)?;
    let mut scan = Scan {
        path,
        r,
        pos: 0,
        line: Some(1),
        len,
    };
    let mut index = Index {
        channels: Vec::new(),
        records: Vec::new(),
        metadata: None,
        warnings: Vec::new(),
        datasets_58: 0,
        skipped: 0,
        other_datasets: Vec::new(),
        binary_58: false,
        text_58: false,
    };
    let mut buf = Vec::with_capacity(128);
    let mut values = Vec::with_capacity(16);
    let mut cut = None;
    while let Some(open_line) = scan.nonblank(&mut buf)? {
        if !is_end_line(&buf) {
            return Err(scan.corrupt(
                open_line.start,
                format!(
                    "a dataset should open with a '    -1' line, not '{}'",
                    text(trim(&buf))
                ),
            ));
        }
        match dataset(&mut scan, &mut index, options, &mut buf, &mut values)? {
            Outcome::Done => {}
            Outcome::Cut(c) => {
                cut = Some(c);
                break;
            }
        }
    }
    if index.skipped > MAX_SKIP_NOTES {
        let more = index.skipped - MAX_SKIP_NOTES;
        index
            .warnings
            .push(format!("{more} more datasets 58 skipped likewise"));
    }
    if let Some(cut) = cut {
        truncated(path, len, &mut index, cut, options)?;
    }
    if index.channels.is_empty() {
        let what = if index.datasets_58 == 0 {
            if index.other_datasets.is_empty() {
                return Err(ReadError::file(path, ErrorKind::Empty));
            }
            format!(
                "no dataset 58 (function at nodal DOF) in the file, only datasets {}",
                index.other_datasets.join(", ")
            )
        } else {
            format!(
                "none of the file's {} datasets 58 is a real, time-response channel: {}",
                index.datasets_58,
                index.warnings.join("; ")
            )
        };
        return Err(ReadError::file(path, ErrorKind::Unsupported(what)));
    }
    let format = match (index.text_58, index.binary_58) {
        (true, true) => "UFF 58/58b",
        (false, true) => "UFF 58b",
        _ => "UFF 58",
    };
    let cursors = index
        .records
        .iter()
        .map(|r| Cursor {
            offset: r.data_offset,
            line: r.data_line,
            done: 0,
        })
        .collect();
    Ok(Reader {
        path: path.to_path_buf(),
        file: scan.r,
        info: FileInfo {
            path: path.to_path_buf(),
            format: format.to_string(),
            channels: index.channels,
            metadata: index.metadata.unwrap_or_default(),
        },
        records: index.records,
        cursors,
        warnings: index.warnings,
        line: Vec::with_capacity(128),
        bytes: Vec::new(),
        values: Vec::with_capacity(16),
        finite_only: !options.allow_non_finite,
    })
}

impl Reader {
    /// Append the next block of channel `c` to `out`; false if it is at its end.
    fn read_block(&mut self, c: usize, out: &mut Vec<f64>) -> Result<bool> {
        let record = &self.records[c];
        let cursor = &self.cursors[c];
        if cursor.done >= record.samples {
            return Ok(false);
        }
        let want = (record.samples - cursor.done).min(BLOCK_VALUES as u64) as usize;
        let offset = cursor.offset;
        self.file
            .seek(SeekFrom::Start(offset))
            .map_err(|e| ReadError::io(&self.path, Some(offset), e))?;
        let channel = ChannelRef::new(c, self.info.channels[c].name.clone());
        match record.storage {
            Storage::Binary { big_endian } => {
                self.read_binary_block(c, want, offset, big_endian, channel, out)?
            }
            Storage::Text => self.read_text_block(c, want, offset, channel, out)?,
        }
        Ok(true)
    }

    /// `want` values of binary channel `c` from byte `offset` into `out`.
    fn read_binary_block(
        &mut self,
        c: usize,
        want: usize,
        offset: u64,
        big_endian: bool,
        channel: ChannelRef,
        out: &mut Vec<f64>,
    ) -> Result<()> {
        let record = &self.records[c];
        let size = record.precision.size() as usize;
        self.bytes.resize(want * size, 0);
        self.file.read_exact(&mut self.bytes).map_err(|e| {
            if e.kind() == io::ErrorKind::UnexpectedEof {
                ReadError::corrupt(
                    &self.path,
                    offset,
                    "the file is shorter than when it was opened",
                )
            } else {
                ReadError::io(&self.path, Some(offset), e)
            }
        })?;
        out.reserve(want);
        for (k, chunk) in self.bytes.chunks_exact(size).enumerate() {
            let v = match (record.precision, big_endian) {
                (Precision::F32, false) => {
                    f32::from_le_bytes(chunk.try_into().unwrap_or_default()) as f64
                }
                (Precision::F32, true) => {
                    f32::from_be_bytes(chunk.try_into().unwrap_or_default()) as f64
                }
                (Precision::F64, false) => f64::from_le_bytes(chunk.try_into().unwrap_or_default()),
                (Precision::F64, true) => f64::from_be_bytes(chunk.try_into().unwrap_or_default()),
            };
            if self.finite_only && !v.is_finite() {
                return Err(ReadError::new(
                    &self.path,
                    Position::Binary {
                        byte: offset + (k * size) as u64,
                        channel: Some(channel),
                        sample: Some(self.cursors[c].done + k as u64),
                    },
                    ErrorKind::NotFinite { value: v },
                ));
            }
            out.push(v);
        }
        let cursor = &mut self.cursors[c];
        cursor.offset += (want * size) as u64;
        cursor.done += want as u64;
        Ok(())
    }

    /// Up to `want` values of text channel `c` from byte `offset` into `out`, line by line.
    fn read_text_block(
        &mut self,
        c: usize,
        want: usize,
        offset: u64,
        channel: ChannelRef,
        out: &mut Vec<f64>,
    ) -> Result<()> {
        let record = &self.records[c];
        let cursor = &self.cursors[c];
        let width = record.precision.width();
        let samples = record.samples;
        let mut pos = offset;
        let mut line_no = cursor.line;
        let mut done = cursor.done;
        let mut got = 0usize;
        while got < want {
            let start = pos;
            let raw = read_line(&mut self.file, &mut self.line)
                .map_err(|e| ReadError::io(&self.path, Some(start), e))?;
            let n = match raw {
                RawLine::Terminated(n) | RawLine::Unterminated(n) => n,
                RawLine::Eof | RawLine::TooLong => 0,
            };
            if n == 0 || is_end_line(&self.line) {
                return Err(ReadError::corrupt(
                    &self.path,
                    start,
                    format!(
                        "channel {} ({}): the data ends after {done} of {samples} values (the file changed since it was opened?)",
                        c + 1,
                        channel.name
                    ),
                ));
            }
            let position = |col: usize, sample: u64| match line_no {
                Some(line) => Position::Text {
                    line,
                    column: Some(channel.clone()),
                },
                None => Position::Binary {
                    byte: start + col as u64,
                    channel: Some(channel.clone()),
                    sample: Some(sample),
                },
            };
            self.values.clear();
            parse_line(&self.line, width, &mut self.values).map_err(|(col, cell)| {
                ReadError::new(
                    &self.path,
                    position(col, done),
                    ErrorKind::NotANumber { text: cell },
                )
            })?;
            let take = self.values.len().min((samples - done) as usize);
            let bad = match self.finite_only {
                true => self.values[..take].iter().position(|v| !v.is_finite()),
                false => None,
            };
            if let Some(k) = bad {
                // The cell's column, where whitespace parts the cells.
                let col = cells(&self.line).nth(k).map_or(0, |(col, _)| col);
                return Err(ReadError::new(
                    &self.path,
                    Position::Binary {
                        byte: start + col as u64,
                        channel: Some(channel),
                        sample: Some(done + k as u64),
                    },
                    ErrorKind::NotFinite {
                        value: self.values[k],
                    },
                ));
            }
            out.extend_from_slice(&self.values[..take]);
            got += take;
            done += take as u64;
            pos += n;
            line_no = line_no.map(|l| l + 1);
            if done >= samples {
                break;
            }
        }
        let cursor = &mut self.cursors[c];
        cursor.offset = pos;
        cursor.line = line_no;
        cursor.done = done;
        Ok(())
    }
}

impl Recording for Reader {
    fn info(&self) -> &FileInfo {
        &self.info
    }

    fn next_block(&mut self, channels: &[usize], out: &mut [Vec<f64>]) -> Result<bool> {
        crate::recording::check_selection(&self.path, channels, out.len(), self.records.len())?;
        let n = self.records.len();
        for &c in channels {
            if c >= n {
                return Err(ReadError::file(
                    &self.path,
                    ErrorKind::Channel(format!("no channel {} (the file has {n})", c + 1)),
                ));
            }
            if self.records[c].uneven {
                return Err(ReadError::new(
                    &self.path,
                    Position::Binary {
                        byte: self.records[c].data_offset,
                        channel: Some(ChannelRef::new(c, self.info.channels[c].name.clone())),
                        sample: None,
                    },
                    ErrorKind::NonUniform(format!(
                        "channel '{}' has uneven abscissa spacing (record 7): no sample rate",
                        self.info.channels[c].name
                    )),
                ));
            }
        }
        let mut any = false;
        let mut marks = Vec::with_capacity(channels.len());
        for (i, &c) in channels.iter().enumerate() {
            marks.push(out[i].len());
            // A channel selected twice gets the same block at each place.
            if let Some(j) = channels[..i].iter().position(|&d| d == c) {
                let (before, rest) = out.split_at_mut(i);
                rest[0].extend_from_slice(&before[j][marks[j]..]);
                continue;
            }
            any |= self.read_block(c, &mut out[i])?;
        }
        Ok(any)
    }

    fn warnings(&self) -> Vec<String> {
        self.warnings.clone()
    }
}

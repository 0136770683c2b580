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
//!   is skipped: it is not listed, and [`Recording::warnings`] names it. A file in which no
//!   dataset 58 is left is refused ([`ErrorKind::Unsupported`]).
//! - A time response with uneven abscissa spacing is listed, without a sample rate, and
//!   refused with [`ErrorKind::NonUniform`] when [`Recording::next_block`] selects it.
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
//! [`open`] reads the file once, line by line (seeking over binary data), to index the
//! records: where each channel's data starts, how many values it holds and how they are
//! stored; it checks that every text value reads as a number and that each record holds the
//! values record 7 declares. No sample is kept. [`Recording::next_block`] then reads, for each selected
//! channel in turn, up to [`BLOCK_VALUES`] values (text: whole lines, so a block may hold up
//! to a line more) from that channel's own position in the file.

mod functions;
mod write;

pub use functions::{read_functions, FunctionDataset, Values};
pub use write::{write_function, Dof, Function, Ordinates};

use crate::binary::{input_len, open_file, Input};
use crate::error::{ChannelRef, ErrorKind, Position, ReadError, Result};
use crate::recording::{ChannelInfo, FileInfo, ReadOptions, Recording};
use std::io::{self, BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Values one [`Recording::next_block`] call reads of a channel (a text block ends at the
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
}

/// How a line read ended.
enum RawLine {
    /// No byte was left.
    Eof,
    /// Ended by `\n` (stripped, with a `\r` before it), after this many bytes.
    Terminated(u64),
    /// The file ended first, after this many bytes.
    Unterminated(u64),
    /// Longer than [`MAX_LINE`].
    TooLong,
}

/// One line into `buf`, without its line end.
fn read_line<R: BufRead>(r: &mut R, buf: &mut Vec<u8>) -> io::Result<RawLine> {
    buf.clear();
    let mut consumed = 0u64;
    loop {
        let avail = match r.fill_buf() {
            Ok(avail) => avail,
            Err(err) if err.kind() == io::ErrorKind::Interrupted => continue,
            Err(err) => return Err(err),
        };
        if avail.is_empty() {
            if consumed == 0 {
                return Ok(RawLine::Eof);
            }
            if buf.last() == Some(&b'\r') {
                buf.pop();
            }
            return Ok(RawLine::Unterminated(consumed));
        }
        let (take, ends) = match avail.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (avail.len(), false),
        };
        if buf.len() + take > MAX_LINE + 2 {
            return Ok(RawLine::TooLong);
        }
        buf.extend_from_slice(&avail[..take]);
        r.consume(take);
        consumed += take as u64;
        if ends {
            buf.pop();
            if buf.last() == Some(&b'\r') {
                buf.pop();
            }
            return Ok(RawLine::Terminated(consumed));
        }
    }
}

/// `bytes` without leading and trailing ASCII whitespace.
fn trim(bytes: &[u8]) -> &[u8] {
    let start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(bytes.len());
    let end = bytes
        .iter()
        .rposition(|b| !b.is_ascii_whitespace())
        .map_or(start, |i| i + 1);
    &bytes[start..end.max(start)]
}

/// Columns `start..start + width` of a fixed-width line, trimmed (empty past its end).
fn field(line: &[u8], start: usize, width: usize) -> &[u8] {
    let s = start.min(line.len());
    let e = start.saturating_add(width).min(line.len());
    trim(&line[s..e])
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// A label as the file gives it: trimmed, `NONE` as nothing.
fn label(bytes: &[u8]) -> String {
    let t = trim(bytes);
    if t.eq_ignore_ascii_case(b"NONE") {
        String::new()
    } else {
        text(t)
    }
}

fn is_end_line(line: &[u8]) -> bool {
    trim(line) == b"-1"
}

/// A number as Fortran writes it (a `D` exponent read as `E`).
fn number(cell: &[u8]) -> Option<f64> {
    if cell.is_empty() || cell.len() > 64 {
        return None;
    }
    let mut buf = [0u8; 64];
    for (d, &s) in buf.iter_mut().zip(cell) {
        *d = if s == b'D' || s == b'd' { b'E' } else { s };
    }
    std::str::from_utf8(&buf[..cell.len()]).ok()?.parse().ok()
}

/// A number and the significant digits of its mantissa as written.
fn decimal(cell: &[u8]) -> Option<(f64, u32)> {
    let v = number(cell)?;
    let mantissa = cell
        .iter()
        .take_while(|b| !matches!(b, b'e' | b'E' | b'd' | b'D'))
        .filter(|b| b.is_ascii_digit())
        .skip_while(|&&b| b == b'0')
        .count();
    Some((v, mantissa.max(1) as u32))
}

/// The sample rate an abscissa increment written with `digits` significant digits stands
/// for: the whole number of hertz whose increment rounds to it, where there is one
/// (E13.5 keeps 6 digits: 48 kHz is written 2.08333E-05, whose inverse is 48000.08), else
/// 1 / increment.
fn sample_rate(increment: f64, digits: u32) -> f64 {
    let inverse = 1.0 / increment;
    let whole = inverse.round();
    if !(1.0..=1e12).contains(&whole) {
        return inverse;
    }
    let exponent = increment.log10().floor() as i32;
    let half_unit = 0.5 * 10f64.powi(exponent - digits as i32 + 1);
    if (1.0 / whole - increment).abs() <= half_unit * (1.0 + 1e-9) {
        whole
    } else {
        inverse
    }
}

fn integer(cell: &[u8]) -> Option<i64> {
    std::str::from_utf8(cell).ok()?.parse().ok()
}

/// Whitespace-separated cells of `line`, each with its byte column.
fn cells(line: &[u8]) -> impl Iterator<Item = (usize, &[u8])> {
    let mut i = 0;
    std::iter::from_fn(move || {
        while i < line.len() && line[i].is_ascii_whitespace() {
            i += 1;
        }
        if i == line.len() {
            return None;
        }
        let start = i;
        while i < line.len() && !line[i].is_ascii_whitespace() {
            i += 1;
        }
        Some((start, &line[start..i]))
    })
}

/// The values of one data line into `out` (appended); on failure the byte column and text
/// of the first cell that is no number.
fn parse_line(line: &[u8], width: usize, out: &mut Vec<f64>) -> Result<(), (usize, String)> {
    let mark = out.len();
    // By whitespace: what nearly every writer gives.
    let mut first_bad = None;
    for (col, cell) in cells(line) {
        match number(cell) {
            Some(v) => out.push(v),
            None => {
                first_bad = Some((col, text(cell)));
                break;
            }
        }
    }
    let Some(bad) = first_bad else {
        return Ok(());
    };
    // By fixed-width fields: numbers that fill their field touch their neighbour.
    out.truncate(mark);
    let mut ok = true;
    let mut start = 0;
    while start < line.len() {
        let cell = field(line, start, width);
        if !cell.is_empty() {
            match number(cell) {
                Some(v) => out.push(v),
                None => {
                    ok = false;
                    break;
                }
            }
        }
        start += width;
    }
    if ok {
        return Ok(());
    }
    // By a sign after a digit or a point, where each piece still reads as a real number
    // (it has a point or an exponent), so `0.1+100` is not taken as two numbers.
    out.truncate(mark);
    for (_, cell) in cells(line) {
        let mut piece = 0;
        for k in 1..=cell.len() {
            let split = k == cell.len()
                || ((cell[k] == b'-' || cell[k] == b'+')
                    && (cell[k - 1].is_ascii_digit() || cell[k - 1] == b'.'));
            if split {
                let part = &cell[piece..k];
                let real = part
                    .iter()
                    .any(|&b| matches!(b, b'.' | b'e' | b'E' | b'd' | b'D'));
                match number(part) {
                    Some(v) if real || part.len() == cell.len() => out.push(v),
                    _ => {
                        out.truncate(mark);
                        return Err(bad);
                    }
                }
                piece = k;
            }
        }
    }
    Ok(())
}

/// Where the file ends early.
struct Cut {
    /// The listed channel whose data the cut is in, with its complete samples (> 0).
    channel: Option<(usize, u64)>,
    /// What was being read, for the warning.
    what: String,
}

/// The fields of a `58b`-style dataset line.
struct BinaryHeader {
    byte_order: i64,
    fp_format: i64,
    ascii_lines: u64,
    bytes: u64,
}

/// The open-time pass over the file.
struct Scan<'a> {
    path: &'a Path,
    r: BufReader<Input>,
    /// Byte offset of the next unread byte.
    pos: u64,
    /// Number of the next line, while no binary data has been skipped.
    line: Option<u64>,
    len: u64,
}

/// One line read in the scan.
struct Line {
    start: u64,
    number: Option<u64>,
    terminated: bool,
}

impl Scan<'_> {
    fn io(&self, err: io::Error) -> ReadError {
        ReadError::io(self.path, Some(self.pos), err)
    }

    fn corrupt(&self, byte: u64, what: impl Into<String>) -> ReadError {
        ReadError::corrupt(self.path, byte, what)
    }

    /// The next line, or `None` at the end of the file.
    fn line(&mut self, buf: &mut Vec<u8>) -> Result<Option<Line>> {
        let start = self.pos;
        let number = self.line;
        let (consumed, terminated) = match read_line(&mut self.r, buf).map_err(|e| self.io(e))? {
            RawLine::Eof => return Ok(None),
            RawLine::Terminated(n) => (n, true),
            RawLine::Unterminated(n) => (n, false),
            RawLine::TooLong => {
                return Err(self.corrupt(
                    start,
                    format!(
                        "a line longer than {MAX_LINE} bytes (universal files have 80 columns)"
                    ),
                ))
            }
        };
        self.pos += consumed;
        self.line = self.line.map(|l| l + 1);
        Ok(Some(Line {
            start,
            number,
            terminated,
        }))
    }

    /// The next line that is not blank.
    fn nonblank(&mut self, buf: &mut Vec<u8>) -> Result<Option<Line>> {
        loop {
            match self.line(buf)? {
                Some(line) if trim(buf).is_empty() => {
                    if !line.terminated {
                        return Ok(None);
                    }
                }
                other => return Ok(other),
            }
        }
    }

    /// Skip `n` bytes of binary data; false (at the end of the file) if fewer are left.
    fn skip(&mut self, n: u64) -> Result<bool> {
        let Some(end) = self.pos.checked_add(n).filter(|&e| e <= self.len) else {
            return Ok(false);
        };
        self.r
            .seek(SeekFrom::Start(end))
            .map_err(|e| ReadError::io(self.path, Some(end), e))?;
        self.pos = end;
        self.line = None;
        Ok(true)
    }
}

/// What the scan of one dataset found.
enum Outcome {
    Done,
    Cut(Cut),
}

/// The parts of a dataset 58 header that matter here.
struct Header58 {
    name: String,
    unit: String,
    id_lines: [String; 4],
    function_type: i64,
    ordinate_type: i64,
    values: u64,
    even: bool,
    increment: f64,
    /// Significant digits the increment is written with.
    increment_digits: u32,
}

/// Everything `open` gathers.
struct Index {
    channels: Vec<ChannelInfo>,
    records: Vec<Record>,
    metadata: Option<Vec<(String, String)>>,
    warnings: Vec<String>,
    datasets_58: u64,
    /// Datasets 58 skipped (only the first [`MAX_SKIP_NOTES`] get a warning each).
    skipped: u64,
    other_datasets: Vec<String>,
    binary_58: bool,
    text_58: bool,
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
    })
}

/// The file must open with a `-1` line (after blank lines, if any).
fn check_magic(path: &Path, r: &mut BufReader<Input>) -> Result<()> {
    let head = r.fill_buf().map_err(|e| ReadError::io(path, Some(0), e))?;
    let head = &head[..head.len().min(4096)];
    let start = head.iter().position(|b| !b.is_ascii_whitespace());
    let bad = || {
        ReadError::new(
            path,
            Position::byte(0),
            ErrorKind::BadMagic {
                format: "universal file (UFF)",
                expected: "a '    -1' line".to_string(),
            },
        )
    };
    let Some(start) = start else {
        return Err(ReadError::file(path, ErrorKind::Empty));
    };
    let rest = &head[start..];
    if rest.starts_with(b"-1") && rest.get(2).is_none_or(|b| b.is_ascii_whitespace()) {
        Ok(())
    } else {
        Err(bad())
    }
}

/// Decide what a file that ends early gives: the error, or (allowed) the channels cut to
/// their complete samples and a warning.
fn truncated(
    path: &Path,
    len: u64,
    index: &mut Index,
    cut: Cut,
    options: &ReadOptions,
) -> Result<()> {
    let complete = match cut.channel {
        Some((_, complete)) => complete,
        None => index.records.iter().map(|r| r.samples).min().unwrap_or(0),
    };
    if !options.allow_truncated {
        let channel = cut
            .channel
            .map(|(i, _)| ChannelRef::new(i, index.channels[i].name.clone()));
        return Err(ReadError::new(
            path,
            Position::Binary {
                byte: len,
                channel,
                sample: None,
            },
            ErrorKind::Truncated {
                complete_samples: complete,
            },
        ));
    }
    match cut.channel {
        Some((i, complete)) => {
            for (record, channel) in index.records.iter_mut().zip(&mut index.channels) {
                record.samples = record.samples.min(complete);
                channel.samples = Some(record.samples);
            }
            index.warnings.push(format!(
                "the file ends at byte {len}, inside the data of channel {} ({}): every channel is read up to its {complete} complete samples",
                i + 1,
                index.channels[i].name
            ));
        }
        None => index.warnings.push(format!(
            "the file ends at byte {len}, inside {}: the datasets before it are read",
            cut.what
        )),
    }
    Ok(())
}

/// Parse a dataset number line: the number, and the binary fields where it reads `NNb`.
fn dataset_line(scan: &Scan, start: u64, line: &[u8]) -> Result<(u64, Option<BinaryHeader>)> {
    let t = trim(line);
    let digits = t.iter().take_while(|b| b.is_ascii_digit()).count();
    let bad =
        |what: &str| scan.corrupt(start, format!("dataset number line '{}': {what}", text(t)));
    let number = std::str::from_utf8(&t[..digits])
        .ok()
        .and_then(|s| s.parse::<u64>().ok())
        .ok_or_else(|| bad("no dataset number"))?;
    let rest = &t[digits..];
    if rest.first().is_some_and(|b| b.eq_ignore_ascii_case(&b'b')) {
        let mut f = cells(&rest[1..]).map(|(_, c)| integer(c));
        let mut next = || f.next().flatten();
        let (Some(byte_order), Some(fp_format), Some(ascii_lines), Some(bytes)) =
            (next(), next(), next(), next())
        else {
            return Err(bad(
                "a binary dataset line needs byte ordering, floating-point format, ASCII lines and bytes",
            ));
        };
        let (Ok(ascii_lines), Ok(bytes)) = (u64::try_from(ascii_lines), u64::try_from(bytes))
        else {
            return Err(bad("negative line or byte count"));
        };
        Ok((
            number,
            Some(BinaryHeader {
                byte_order,
                fp_format,
                ascii_lines,
                bytes,
            }),
        ))
    } else if trim(rest).is_empty() || rest[0].is_ascii_whitespace() {
        Ok((number, None))
    } else {
        Err(bad("not a dataset number"))
    }
}

/// Scan one dataset, its opening `-1` already read.
fn dataset(
    scan: &mut Scan,
    index: &mut Index,
    options: &ReadOptions,
    buf: &mut Vec<u8>,
    values: &mut Vec<f64>,
) -> Result<Outcome> {
    let dataset_start = scan.pos;
    let Some(id) = scan.line(buf)? else {
        return Ok(Outcome::Cut(Cut {
            channel: None,
            what: format!("the dataset opened at byte {dataset_start}"),
        }));
    };
    let (number, binary) = dataset_line(scan, id.start, buf)?;
    if number != 58 {
        let name = format!("{number}{}", if binary.is_some() { "b" } else { "" });
        if (index.other_datasets.len() as u64) < MAX_SKIP_NOTES
            && !index.other_datasets.contains(&name)
        {
            index.other_datasets.push(name.clone());
        }
        let what = format!("dataset {name} at byte {}", id.start);
        return skip_dataset(scan, buf, binary.as_ref(), 0, what);
    }
    index.datasets_58 += 1;
    let k = index.datasets_58;
    let what = format!("dataset 58 at byte {}", id.start);
    // Records 1-11.
    let mut records: Vec<Vec<u8>> = Vec::with_capacity(11);
    let mut starts = Vec::with_capacity(11);
    for _ in 0..11 {
        match scan.line(buf)? {
            Some(line) if line.terminated || binary.is_none() => {
                records.push(buf.clone());
                starts.push(line.start);
            }
            _ => {
                return Ok(Outcome::Cut(Cut {
                    channel: None,
                    what: format!("the header of {what}"),
                }))
            }
        }
    }
    let header = header_58(scan, k, &records, &starts)?;
    if index.metadata.is_none() {
        let meta = header
            .id_lines
            .iter()
            .enumerate()
            .filter(|(_, v)| !v.is_empty())
            .map(|(i, v)| (format!("ID line {}", i + 2), v.clone()))
            .collect();
        index.metadata = Some(meta);
    }
    // Is it a channel?
    let mut skip_reason = None;
    if header.function_type != 1 {
        let kind = usize::try_from(header.function_type)
            .ok()
            .and_then(|t| FUNCTION_TYPES.get(t))
            .unwrap_or(&"unknown");
        skip_reason = Some(format!(
            "function type {} ({kind}) is not a time response",
            header.function_type
        ));
    }
    let precision = match header.ordinate_type {
        2 => Some(Precision::F32),
        4 => Some(Precision::F64),
        5 | 6 => {
            skip_reason.get_or_insert_with(|| "complex ordinates are not a time signal".into());
            None
        }
        t => {
            skip_reason.get_or_insert_with(|| format!("unknown ordinate data type {t}"));
            None
        }
    };
    let mut storage = Storage::Text;
    if let Some(b) = &binary {
        if b.ascii_lines != 11 {
            return Err(scan.corrupt(
                id.start,
                format!(
                    "a 58b header line gives {} ASCII lines; dataset 58 has 11",
                    b.ascii_lines
                ),
            ));
        }
        match (b.byte_order, b.fp_format) {
            (1 | 2, 2) => {
                storage = Storage::Binary {
                    big_endian: b.byte_order == 2,
                }
            }
            (1 | 2, f) => {
                let name = match f {
                    1 => "DEC VMS",
                    3 => "IBM 5/370",
                    _ => "unknown",
                };
                skip_reason.get_or_insert_with(|| {
                    format!("floating-point format {f} ({name}) is not IEEE 754")
                });
            }
            (o, _) => {
                skip_reason.get_or_insert_with(|| format!("unknown byte ordering {o}"));
            }
        }
    }
    let name = if header.name.is_empty() {
        format!("record{k}")
    } else {
        header.name.clone()
    };
    let (Some(precision), None) = (precision, &skip_reason) else {
        index.skipped += 1;
        if index.skipped <= MAX_SKIP_NOTES {
            index.warnings.push(format!(
                "{what} ('{name}'): {}; skipped",
                skip_reason.unwrap_or_default()
            ));
        }
        return skip_dataset(scan, buf, binary.as_ref(), 11, what);
    };
    let rate = if !header.even {
        None
    } else if header.increment.is_finite() && header.increment > 0.0 {
        Some(sample_rate(header.increment, header.increment_digits))
    } else if let Some(fs) = options.fs {
        Some(fs)
    } else {
        return Err(ReadError::new(
            scan.path,
            Position::byte(starts[6]),
            ErrorKind::NoRate(format!(
                "channel '{name}': abscissa increment {} gives no sample rate; give one",
                header.increment
            )),
        ));
    };
    let index_of = index.channels.len();
    let data_type = match (storage, header.even) {
        (Storage::Text, true) => format!("{} (text)", precision.name()),
        (Storage::Text, false) => format!("{} (text, uneven abscissa)", precision.name()),
        (Storage::Binary { big_endian }, even) => format!(
            "{}{}{}",
            precision.name(),
            if big_endian { " (big-endian)" } else { "" },
            if even { "" } else { " (uneven abscissa)" }
        ),
    };
    let mut record = Record {
        storage,
        precision,
        uneven: !header.even,
        data_offset: scan.pos,
        data_line: scan.line,
        samples: header.values,
    };
    let channel = ChannelInfo {
        group: String::new(),
        name: name.clone(),
        unit: header.unit.clone(),
        sample_rate_hz: rate,
        samples: Some(header.values),
        data_type,
    };
    if record.uneven {
        // Listed, refused when selected: its values are not read here.
        let outcome = skip_dataset(scan, buf, binary.as_ref(), 11, what)?;
        if matches!(outcome, Outcome::Done) {
            push_channel(index, record, channel);
        }
        return Ok(outcome);
    }
    let outcome = match storage {
        Storage::Text => text_data(scan, buf, values, &record, &channel, index_of, &what)?,
        Storage::Binary { .. } => {
            let bytes = binary.as_ref().map_or(0, |b| b.bytes);
            binary_data(scan, buf, &record, &channel, index_of, bytes, starts[6])?
        }
    };
    match outcome {
        Ok(()) => {
            push_channel(index, record, channel);
            Ok(Outcome::Done)
        }
        Err(complete) => {
            if complete > 0 {
                record.samples = complete;
                push_channel(index, record, channel);
            }
            Ok(Outcome::Cut(Cut {
                channel: (complete > 0).then_some((index_of, complete)),
                what: format!("the data of {what} ('{name}')"),
            }))
        }
    }
}

fn push_channel(index: &mut Index, record: Record, channel: ChannelInfo) {
    match record.storage {
        Storage::Text => index.text_58 = true,
        Storage::Binary { .. } => index.binary_58 = true,
    }
    index.records.push(record);
    index.channels.push(channel);
}

/// Records 1, 2-5, 6, 7 and 9 of a dataset 58.
fn header_58(scan: &Scan, k: u64, records: &[Vec<u8>], starts: &[u64]) -> Result<Header58> {
    let bad = |i: usize, what: &str| {
        scan.corrupt(
            starts[i],
            format!(
                "record {} of dataset 58 number {k} ({what}): '{}'",
                i + 1,
                text(trim(&records[i]))
            ),
        )
    };
    let r6 = &records[5];
    let function_type = integer(field(r6, 0, 5))
        .or_else(|| cells(r6).next().and_then(|(_, c)| integer(c)))
        .ok_or_else(|| bad(5, "no function type"))?;
    let r7 = &records[6];
    let fixed = (
        integer(field(r7, 0, 10)),
        integer(field(r7, 10, 10)),
        integer(field(r7, 20, 10)),
        decimal(field(r7, 43, 13)),
    );
    let (ordinate_type, values, spacing, increment) = match fixed {
        (Some(a), Some(b), Some(c), Some(d)) => (a, b, c, d),
        _ => {
            let f: Vec<&[u8]> = cells(r7).map(|(_, c)| c).take(6).collect();
            match (
                f.first().and_then(|c| integer(c)),
                f.get(1).and_then(|c| integer(c)),
                f.get(2).and_then(|c| integer(c)),
                f.get(4).and_then(|c| decimal(c)),
            ) {
                (Some(a), Some(b), Some(c), Some(d)) => (a, b, c, d),
                _ => {
                    return Err(bad(
                        6,
                        "data form: type, count, spacing, minimum, increment",
                    ))
                }
            }
        }
    };
    let values = u64::try_from(values).map_err(|_| bad(6, "a negative number of values"))?;
    let even = match spacing {
        0 => false,
        1 => true,
        _ => {
            return Err(bad(
                6,
                "abscissa spacing is neither 0 (uneven) nor 1 (even)",
            ))
        }
    };
    Ok(Header58 {
        name: label(&records[0]),
        unit: label(field(&records[8], 46, 21)),
        id_lines: [1, 2, 3, 4].map(|i| label(&records[i])),
        function_type,
        ordinate_type,
        values,
        even,
        increment: increment.0,
        increment_digits: increment.1,
    })
}

/// Skip the rest of a dataset that is not read: its binary part by its byte count, text up
/// to the closing `-1`.
fn skip_dataset(
    scan: &mut Scan,
    buf: &mut Vec<u8>,
    binary: Option<&BinaryHeader>,
    lines_read: u64,
    what: String,
) -> Result<Outcome> {
    let cut = |what: String| {
        Ok(Outcome::Cut(Cut {
            channel: None,
            what,
        }))
    };
    if let Some(b) = binary {
        for _ in lines_read..b.ascii_lines {
            match scan.line(buf)? {
                Some(line) if line.terminated => {}
                _ => return cut(what),
            }
        }
        if !scan.skip(b.bytes)? {
            return cut(what);
        }
        return closing(scan, buf, &what);
    }
    loop {
        match scan.line(buf)? {
            None => return cut(what),
            Some(_) if is_end_line(buf) => return Ok(Outcome::Done),
            Some(_) => {}
        }
    }
}

/// The closing `-1` after binary data or after a text record's values. A file that ends
/// here instead is taken as complete.
fn closing(scan: &mut Scan, buf: &mut Vec<u8>, what: &str) -> Result<Outcome> {
    match scan.nonblank(buf)? {
        None => Ok(Outcome::Done),
        Some(_) if is_end_line(buf) => Ok(Outcome::Done),
        Some(line) => Err(scan.corrupt(
            line.start,
            format!(
                "{what}: its data should end with a '    -1' line, not '{}' (more values than record 7 declares?)",
                text(&trim(buf)[..trim(buf).len().min(40)])
            ),
        )),
    }
}

/// Scan a text record's values: their count must be the one record 7 declares. `Err(n)`:
/// the file ends after `n` complete samples.
fn text_data(
    scan: &mut Scan,
    buf: &mut Vec<u8>,
    values: &mut Vec<f64>,
    record: &Record,
    channel: &ChannelInfo,
    index_of: usize,
    what: &str,
) -> Result<Result<(), u64>> {
    let want = record.samples;
    let mut got = 0u64;
    let mut last_line = scan.pos;
    while got < want {
        let Some(line) = scan.line(buf)? else {
            return Ok(Err(got));
        };
        if !line.terminated {
            return Ok(Err(got));
        }
        if is_end_line(buf) {
            return Err(ReadError::new(
                scan.path,
                line_position(line.start, line.number, index_of, channel, got),
                ErrorKind::Corrupt(format!(
                    "{what}: record 7 declares {want} values, the data holds {got}"
                )),
            ));
        }
        values.clear();
        parse_line(buf, record.precision.width(), values).map_err(|(col, cell)| {
            not_a_number(scan.path, &line, col, index_of, channel, got, cell)
        })?;
        got += values.len() as u64;
        last_line = line.start;
    }
    if got > want {
        return Err(scan.corrupt(
            last_line,
            format!("{what}: record 7 declares {want} values, the data holds more"),
        ));
    }
    closing(scan, buf, what).map(|_| Ok(()))
}

/// Where a text line is: its line number and channel, or where lines cannot be counted
/// (binary data before it), its byte offset, channel and first sample.
fn line_position(
    start: u64,
    number: Option<u64>,
    index_of: usize,
    channel: &ChannelInfo,
    sample: u64,
) -> Position {
    let column = Some(ChannelRef::new(index_of, channel.name.clone()));
    match number {
        Some(line) => Position::Text { line, column },
        None => Position::Binary {
            byte: start,
            channel: column,
            sample: Some(sample),
        },
    }
}

fn not_a_number(
    path: &Path,
    line: &Line,
    col: usize,
    index_of: usize,
    channel: &ChannelInfo,
    sample: u64,
    cell: String,
) -> ReadError {
    ReadError::new(
        path,
        line_position(
            line.start + col as u64,
            line.number,
            index_of,
            channel,
            sample,
        ),
        ErrorKind::NotANumber { text: cell },
    )
}

/// Check a binary record's byte count and skip its data. `Err(n)`: the file ends after `n`
/// complete samples.
fn binary_data(
    scan: &mut Scan,
    buf: &mut Vec<u8>,
    record: &Record,
    channel: &ChannelInfo,
    index_of: usize,
    bytes: u64,
    record7: u64,
) -> Result<Result<(), u64>> {
    let size = record.precision.size();
    let need = record.samples.checked_mul(size);
    if need != Some(bytes) {
        return Err(ReadError::new(
            scan.path,
            Position::Binary {
                byte: record7,
                channel: Some(ChannelRef::new(index_of, channel.name.clone())),
                sample: None,
            },
            ErrorKind::Corrupt(format!(
                "record 7 declares {} {} values, the 58b header {bytes} data bytes ({} values)",
                record.samples,
                record.precision.name(),
                bytes / size
            )),
        ));
    }
    let start = scan.pos;
    if !scan.skip(bytes)? {
        return Ok(Err(scan.len.saturating_sub(start) / size));
    }
    closing(scan, buf, &format!("58b channel '{}'", channel.name)).map(|_| Ok(()))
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
                        (Precision::F64, false) => {
                            f64::from_le_bytes(chunk.try_into().unwrap_or_default())
                        }
                        (Precision::F64, true) => {
                            f64::from_be_bytes(chunk.try_into().unwrap_or_default())
                        }
                    };
                    if !v.is_finite() {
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
            }
            Storage::Text => {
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
                    if let Some(k) = self.values[..take].iter().position(|v| !v.is_finite()) {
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
            }
        }
        Ok(true)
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

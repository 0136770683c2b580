//! NI TDMS files (`.tdms`), read segment by segment in constant memory.
//!
//! # Layout read
//!
//! A TDMS file is a sequence of segments. Each starts with a 28-byte lead-in: the tag `TDSm`,
//! the table-of-contents flags (always little-endian), then the version (4712 or 4713), the
//! offset of the next segment and the offset of the raw data, both counted from the end of
//! the lead-in (these three, and everything else in the segment, big-endian where the flag
//! `kTocBigEndian` says so). Flags read:
//!
//! - `kTocMetaData`: the segment carries metadata; without it the segment repeats the previous
//!   segment's objects and raw-data layout exactly.
//! - `kTocNewObjList`: the metadata starts a new object list; without it the previous list is
//!   carried over, objects named again are updated in place and new ones are appended.
//! - `kTocRawData`: the segment holds raw data.
//! - `kTocInterleavedData`: each chunk is rows of one value per channel; otherwise each chunk
//!   holds each channel's values one channel after the other.
//! - `kTocBigEndian`: numbers of the segment are big-endian.
//!
//! The metadata lists objects by path (`/` the file, `/'group'` a group, `/'group'/'channel'`
//! a channel, `''` quoting a quote), each with a raw-data index (`0xFFFFFFFF`: no data in this
//! segment; `0x00000000`: the same index as the object had before; otherwise data type,
//! dimension 1 and values per chunk) and properties, all of which are read (a later segment
//! updates them). The raw data of a segment is one or more chunks of the size the indexes
//! add up to.
//!
//! Channels are the channel objects that hold samples, in the order the file first names
//! them; a channel's group is its TDMS group. Its unit is the property `unit_string`, its
//! sample rate `1 / wf_increment` (a channel without `wf_increment` has the rate of
//! [`ReadOptions::fs`], or none). Data types read: i8, i16, i32, i64, u8, u16, u32, u64, f32
//! and f64 (with or without unit), returned as `f64`. Where the properties say the data is
//! unscaled (`NI_Scaling_Status` = `unscaled` or absent, `NI_Number_Of_Scales` or
//! `NI_Scale[n]_Scale_Type`, from the channel, else its group, else the file), the scale
//! chain that ends in the last scale is applied, following each `NI_Scale[n]_Linear_Input_Source`:
//! every scale must be `Linear` (`raw * NI_Scale[n]_Linear_Slope + NI_Scale[n]_Linear_Y_Intercept`).
//!
//! [`FileInfo::metadata`] holds the file's properties (`name`, `author`, `datetime`,
//! `description`, …) under their own names, each group's as `group/property`, and each
//! channel's `wf_start_time` as `group/channel/wf_start_time`. Time stamps are written as
//! ISO 8601 UTC.
//!
//! # Refused
//!
//! - A file that does not start with `TDSm` (e.g. a `.tdms_index` file): `BadMagic`.
//! - DAQmx raw data (the flag `kTocDAQmxRawData`, a DAQmx raw-data index or the data type
//!   `0xFFFFFFFF`): `Unsupported`. NI does not document that layout; export the recording
//!   from NI software as plain TDMS.
//! - Channels of other data types (strings, booleans, time stamps, extended or complex
//!   floats): `Unsupported`, naming the channel. So are scale types other than `Linear`.
//! - A segment whose next-segment offset is `0xFFFFFFFFFFFFFFFF` (its writer was
//!   interrupted) or whose lead-in, metadata or data run past the end of the file:
//!   `Truncated`, with the complete samples (of whole chunks) of the first channel of that
//!   segment. With [`ReadOptions::allow_truncated`] the reader instead stops after the last
//!   whole chunk and says so in [`Recording::warnings`].
//! - Lengths that contradict each other (a raw-data offset past the segment's end, raw data
//!   that is not a whole number of chunks, an index reused before it was given, metadata
//!   longer than its segment): `Corrupt`, naming the byte offset.
//! - NaN or infinite samples (after scaling): `NotFinite`, naming channel and sample.

use crate::binary::{civil_from_days, input_len, open_file, Input};
use crate::error::{ChannelRef, ErrorKind, Position, ReadError, Result};
use crate::recording::{ChannelInfo, FileInfo, ReadOptions, Recording};
use std::collections::HashMap;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

const LEAD_IN: u64 = 28;
const TOC_META_DATA: u32 = 1 << 1;
const TOC_NEW_OBJ_LIST: u32 = 1 << 2;
const TOC_RAW_DATA: u32 = 1 << 3;
const TOC_INTERLEAVED: u32 = 1 << 5;
const TOC_BIG_ENDIAN: u32 = 1 << 6;
const TOC_DAQMX: u32 = 1 << 7;
const NO_DATA: u32 = 0xFFFF_FFFF;
const SAME_AS_BEFORE: u32 = 0;
const DAQMX_TYPE: u32 = 0xFFFF_FFFF;
/// Raw-data index headers of DAQmx data (as read little-endian, and as NI's document
/// spells them).
const DAQMX_INDEXES: [u32; 5] = [
    0x0000_1269,
    0x0000_126A,
    0x0000_1369,
    0x6912_0000,
    0x6913_0000,
];
/// Bytes read at once: a channel's run of a chunk, or rows of an interleaved chunk.
const BLOCK_BYTES: usize = 1 << 20;
const DAQMX_MESSAGE: &str = "DAQmx raw data (NI does not document its layout; export the \
                             recording from NI software as plain TDMS)";

/// A sample type this reader decodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DataType {
    I8,
    I16,
    I32,
    I64,
    U8,
    U16,
    U32,
    U64,
    F32,
    F64,
}

impl DataType {
    fn from_code(code: u32) -> Option<DataType> {
        Some(match code {
            1 => DataType::I8,
            2 => DataType::I16,
            3 => DataType::I32,
            4 => DataType::I64,
            5 => DataType::U8,
            6 => DataType::U16,
            7 => DataType::U32,
            8 => DataType::U64,
            9 | 0x19 => DataType::F32,
            10 | 0x1A => DataType::F64,
            _ => return None,
        })
    }

    fn width(self) -> usize {
        match self {
            DataType::I8 | DataType::U8 => 1,
            DataType::I16 | DataType::U16 => 2,
            DataType::I32 | DataType::U32 | DataType::F32 => 4,
            DataType::I64 | DataType::U64 | DataType::F64 => 8,
        }
    }

    fn name(self) -> &'static str {
        match self {
            DataType::I8 => "i8",
            DataType::I16 => "i16",
            DataType::I32 => "i32",
            DataType::I64 => "i64",
            DataType::U8 => "u8",
            DataType::U16 => "u16",
            DataType::U32 => "u32",
            DataType::U64 => "u64",
            DataType::F32 => "f32",
            DataType::F64 => "f64",
        }
    }
}

/// The name of a TDMS data type code, for messages.
fn type_code_name(code: u32) -> String {
    match code {
        0 => "void".into(),
        0x0B | 0x1B => "extended float".into(),
        0x20 => "string".into(),
        0x21 => "boolean".into(),
        0x44 => "time stamp".into(),
        0x4F => "fixed point".into(),
        0x08_000C => "complex f32".into(),
        0x10_000D => "complex f64".into(),
        DAQMX_TYPE => "DAQmx raw".into(),
        _ => match DataType::from_code(code) {
            Some(t) => t.name().into(),
            None => format!("unknown (0x{code:X})"),
        },
    }
}

/// A property value.
#[derive(Debug, Clone, PartialEq)]
enum Value {
    Void,
    Int(i64),
    Uint(u64),
    Float(f64),
    Text(String),
    Bool(bool),
    /// Seconds since 1904-01-01 00:00 UTC and 2^-64 fractions of a second.
    Time(i64, u64),
    Complex(f64, f64),
}

impl Value {
    fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::Int(v) => Some(v as f64),
            Value::Uint(v) => Some(v as f64),
            Value::Float(v) => Some(v),
            _ => None,
        }
    }

    fn as_u64(&self) -> Option<u64> {
        match *self {
            Value::Int(v) => u64::try_from(v).ok(),
            Value::Uint(v) => Some(v),
            Value::Float(v) if v >= 0.0 && v.fract() == 0.0 && v < 1.8e19 => Some(v as u64),
            _ => None,
        }
    }

    fn as_str(&self) -> Option<&str> {
        match self {
            Value::Text(s) => Some(s),
            _ => None,
        }
    }

    fn render(&self) -> String {
        match self {
            Value::Void => String::new(),
            Value::Int(v) => v.to_string(),
            Value::Uint(v) => v.to_string(),
            Value::Float(v) => v.to_string(),
            Value::Text(s) => s.clone(),
            Value::Bool(b) => b.to_string(),
            Value::Time(secs, frac) => render_time(*secs, *frac),
            Value::Complex(re, im) => format!("{re}{im:+}i"),
        }
    }
}

/// A TDMS time stamp as ISO 8601 UTC, to the microsecond.
fn render_time(secs: i64, frac: u64) -> String {
    // 1904-01-01 is 2 082 844 800 s before 1970-01-01.
    let micros = ((u128::from(frac) * 1_000_000 + (1u128 << 63)) >> 64) as u64;
    let (secs, micros) = if micros >= 1_000_000 {
        (secs.checked_add(1), 0)
    } else {
        (Some(secs), micros)
    };
    let Some(unix) = secs.and_then(|s| s.checked_sub(2_082_844_800)) else {
        return format!("{secs:?} s since 1904", secs = secs.unwrap_or(i64::MAX));
    };
    let sod = unix.rem_euclid(86_400);
    let (year, month, day) = civil_from_days(unix.div_euclid(86_400));
    let (h, m, s) = (sod / 3600, sod / 60 % 60, sod % 60);
    if micros == 0 {
        format!("{year:04}-{month:02}-{day:02}T{h:02}:{m:02}:{s:02}Z")
    } else {
        format!("{year:04}-{month:02}-{day:02}T{h:02}:{m:02}:{s:02}.{micros:06}Z")
    }
}

/// What a path names.
#[derive(Debug, Clone, PartialEq)]
enum Kind {
    Root,
    Group(String),
    Channel(String, String),
}

/// Parse `/`, `/'group'` or `/'group'/'channel'` (a quote inside a name is doubled).
fn parse_path(path: &str) -> Option<Kind> {
    if path == "/" {
        return Some(Kind::Root);
    }
    let mut parts = Vec::new();
    let mut chars = path.chars().peekable();
    while let Some(c) = chars.next() {
        if c != '/' || chars.next() != Some('\'') {
            return None;
        }
        let mut name = String::new();
        loop {
            match chars.next()? {
                '\'' if chars.peek() == Some(&'\'') => {
                    chars.next();
                    name.push('\'');
                }
                '\'' => break,
                c => name.push(c),
            }
        }
        parts.push(name);
    }
    let mut parts = parts.into_iter();
    match (parts.next(), parts.next(), parts.next()) {
        (Some(g), None, None) => Some(Kind::Group(g)),
        (Some(g), Some(c), None) => Some(Kind::Channel(g, c)),
        _ => None,
    }
}

/// A raw-data index: data type code and values per chunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Index {
    code: u32,
    count: u64,
}

/// A TDMS object (the file, a group or a channel) as the segments so far describe it.
#[derive(Debug)]
struct Object {
    path: String,
    kind: Kind,
    properties: Vec<(String, Value)>,
    /// The index it had last (what `0x00000000` repeats).
    last_index: Option<Index>,
    data_type: Option<DataType>,
    /// Values in whole chunks over the file.
    total: u64,
}

impl Object {
    fn property(&self, name: &str) -> Option<&Value> {
        self.properties
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v)
    }

    fn label(&self) -> String {
        match &self.kind {
            Kind::Root => "/".into(),
            Kind::Group(g) => g.clone(),
            Kind::Channel(g, c) => format!("{g}/{c}"),
        }
    }
}

/// One channel's part of a chunk.
#[derive(Debug, Clone, PartialEq)]
struct Entry {
    /// Index into the objects.
    object: usize,
    data_type: DataType,
    /// Values per chunk.
    count: u64,
    /// Byte offset within a chunk (contiguous data) or within a row (interleaved data).
    offset: u64,
}

/// How a segment's chunks are laid out.
#[derive(Debug, PartialEq)]
struct Layout {
    entries: Vec<Entry>,
    chunk_bytes: u64,
    /// Bytes per row of interleaved data, `None` for contiguous data.
    row_bytes: Option<u64>,
    big_endian: bool,
}

/// A segment's raw data.
#[derive(Debug)]
struct Segment {
    /// Byte offset of the first chunk.
    data: u64,
    /// Whole chunks.
    chunks: u64,
    layout: Arc<Layout>,
}

/// Where the file ends inside a segment.
struct Cut {
    /// Byte offset of the first incomplete part.
    byte: u64,
    /// The object of the first channel of that segment, where known.
    object: Option<usize>,
    /// What is incomplete.
    what: &'static str,
}

/// Bounded reads from a segment's metadata.
struct Meta<'a> {
    path: &'a Path,
    bytes: &'a [u8],
    at: usize,
    /// File offset of `bytes[0]`.
    base: u64,
    big_endian: bool,
}

impl Meta<'_> {
    fn offset(&self) -> u64 {
        self.base + self.at as u64
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&[u8]> {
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

    fn array<const W: usize>(&mut self, what: &str) -> Result<[u8; W]> {
        let mut a = [0u8; W];
        a.copy_from_slice(self.take(W, what)?);
        if self.big_endian {
            a.reverse();
        }
        Ok(a)
    }

    fn u8(&mut self, what: &str) -> Result<u8> {
        Ok(self.array::<1>(what)?[0])
    }

    fn u32(&mut self, what: &str) -> Result<u32> {
        self.array(what).map(u32::from_le_bytes)
    }

    fn u64(&mut self, what: &str) -> Result<u64> {
        self.array(what).map(u64::from_le_bytes)
    }

    fn string(&mut self, what: &str) -> Result<String> {
        let n = self.u32(what)?;
        let n = usize::try_from(n).unwrap_or(usize::MAX);
        Ok(String::from_utf8_lossy(self.take(n, what)?).into_owned())
    }

    fn value(&mut self, code: u32, name: &str) -> Result<Value> {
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

/// A TDMS file opened for reading: channels and metadata known, samples read chunk by chunk.
pub struct Reader {
    path: PathBuf,
    info: FileInfo,
    file: BufReader<Input>,
    /// Where `file` is.
    pos: u64,
    segments: Vec<Segment>,
    /// Object index to channel index (`usize::MAX`: not a channel with samples).
    object_channel: Vec<usize>,
    /// Per channel: the linear scales, in the order they apply.
    scales: Vec<Vec<(f64, f64)>>,
    /// Where the next block starts: segment, chunk, and block within the chunk.
    segment: usize,
    chunk: u64,
    block: u64,
    /// Per channel: samples passed so far.
    passed: Vec<u64>,
    buf: Vec<u8>,
    /// Per channel: the first output slot that wants it (`usize::MAX`: none).
    slot: Vec<usize>,
    warnings: Vec<String>,
    /// Per channel: its first sample's time (s), relative to the first channel's
    /// `wf_start_time`, from `wf_start_time` and `wf_start_offset` where it has them.
    starts: Vec<Option<f64>>,
}

/// Open a TDMS file: read every segment's lead-in and metadata (seeking over the raw data),
/// so channels, units, rates, sample counts and properties are known before any sample is.
pub fn open(path: &Path, options: &ReadOptions) -> Result<Reader> {
    open_from(path, open_file(path)?, options)
}

/// [`open`] on `file`, named `path` in errors and in the info.
pub(crate) fn open_from(path: &Path, mut file: Input, options: &ReadOptions) -> Result<Reader> {
    let len = input_len(path, &mut file)?;
    if len == 0 {
        return Err(ReadError::file(path, ErrorKind::Empty));
    }
    let mut file = BufReader::with_capacity(1 << 18, file);
    let mut walk = Walk {
        path,
        len,
        objects: Vec::new(),
        by_path: HashMap::new(),
        list: Vec::new(),
        segments: Vec::new(),
        previous: None,
    };
    let cut = walk.run(&mut file)?;
    let Walk {
        objects, segments, ..
    } = walk;

    // Channels: channel objects with samples, in the order the file first names them.
    let mut object_channel = vec![usize::MAX; objects.len()];
    let mut channels = Vec::new();
    let mut scales = Vec::new();
    for (k, object) in objects.iter().enumerate() {
        let (Kind::Channel(group, name), Some(data_type)) = (&object.kind, object.data_type) else {
            continue;
        };
        if object.total == 0 {
            continue;
        }
        let scale = scaling(path, &objects, object)?;
        let unit = object
            .property("unit_string")
            .and_then(Value::as_str)
            .unwrap_or("")
            .to_string();
        let rate = object
            .property("wf_increment")
            .and_then(Value::as_f64)
            .filter(|dt| dt.is_finite() && *dt > 0.0)
            .map(|dt| 1.0 / dt)
            .or(options.fs);
        object_channel[k] = channels.len();
        channels.push(ChannelInfo {
            group: group.clone(),
            name: name.clone(),
            unit,
            sample_rate_hz: rate,
            samples: Some(object.total),
            data_type: if scale.is_empty() {
                data_type.name().to_string()
            } else {
                format!("{} (scaled)", data_type.name())
            },
        });
        scales.push(scale);
    }

    let mut warnings = Vec::new();
    if let Some(cut) = cut {
        let channel = cut
            .object
            .filter(|&o| object_channel[o] != usize::MAX)
            .or_else(|| object_channel.iter().position(|&c| c != usize::MAX));
        let complete = channel.map_or(0, |o| objects[o].total);
        if !options.allow_truncated {
            return Err(ReadError::new(
                path,
                Position::Binary {
                    byte: cut.byte,
                    channel: channel
                        .map(|o| ChannelRef::new(object_channel[o], objects[o].label())),
                    sample: Some(complete),
                },
                ErrorKind::Truncated {
                    complete_samples: complete,
                },
            ));
        }
        warnings.push(format!(
            "{}: the file ends inside a segment's {} at byte {} (an interrupted recording?): \
             read the {complete} complete samples per channel before it",
            crate::error::file_label(path),
            cut.what,
            cut.byte
        ));
    }
    if channels.is_empty() {
        return Err(ReadError::file(path, ErrorKind::Empty));
    }

    let mut metadata = Vec::new();
    for object in &objects {
        match &object.kind {
            Kind::Root => {
                for (name, value) in &object.properties {
                    metadata.push((name.clone(), value.render()));
                }
            }
            Kind::Group(g) => {
                for (name, value) in &object.properties {
                    metadata.push((format!("{g}/{name}"), value.render()));
                }
            }
            Kind::Channel(..) => {}
        }
    }
    for (k, object) in objects.iter().enumerate() {
        if object_channel[k] == usize::MAX {
            continue;
        }
        if let Some(start) = object.property("wf_start_time") {
            metadata.push((format!("{}/wf_start_time", object.label()), start.render()));
        }
    }

    // Start times: wf_start_time (relative to the first channel's, to keep the fractions
    // exact) plus wf_start_offset.
    let stamp = |object: &Object| match object.property("wf_start_time") {
        Some(&Value::Time(seconds, fraction)) => Some((seconds, fraction)),
        _ => None,
    };
    let listed: Vec<&Object> = objects
        .iter()
        .enumerate()
        .filter(|&(k, _)| object_channel[k] != usize::MAX)
        .map(|(_, object)| object)
        .collect();
    let reference = listed
        .iter()
        .find_map(|object| stamp(object))
        .map_or(0, |(s, _)| s);
    let starts = listed
        .iter()
        .map(|object| {
            let time = stamp(object);
            let offset = object
                .property("wf_start_offset")
                .and_then(Value::as_f64)
                .filter(|v| v.is_finite());
            if time.is_none() && offset.is_none() {
                return None;
            }
            let from_time = time.map_or(0.0, |(seconds, fraction)| {
                (seconds - reference) as f64 + fraction as f64 / 18_446_744_073_709_551_616.0
            });
            Some(from_time + offset.unwrap_or(0.0))
        })
        .collect();

    let n = channels.len();
    Ok(Reader {
        path: path.to_path_buf(),
        info: FileInfo {
            path: path.to_path_buf(),
            format: "TDMS".to_string(),
            channels,
            metadata,
        },
        file,
        pos: u64::MAX,
        segments,
        object_channel,
        scales,
        segment: 0,
        chunk: 0,
        block: 0,
        passed: vec![0; n],
        buf: Vec::new(),
        slot: vec![usize::MAX; n],
        warnings,
        starts,
    })
}

/// A property of the channel, else of its group, else of the file.
fn scaling(path: &Path, objects: &[Object], channel: &Object) -> Result<Vec<(f64, f64)>> {
    let Kind::Channel(group, _) = &channel.kind else {
        return Ok(Vec::new());
    };
    let levels = std::iter::once(channel)
        .chain(
            objects
                .iter()
                .find(|o| o.kind == Kind::Group(group.clone())),
        )
        .chain(objects.iter().find(|o| o.kind == Kind::Root));
    let label = channel.label();
    let unsupported = |what: String| {
        ReadError::file(
            path,
            ErrorKind::Unsupported(format!("channel '{label}': {what}")),
        )
    };
    for props in levels {
        let count = match props.property("NI_Number_Of_Scales") {
            Some(v) => v
                .as_u64()
                .ok_or_else(|| unsupported(format!("NI_Number_Of_Scales is {}", v.render())))?,
            None => props
                .properties
                .iter()
                .filter_map(|(name, _)| {
                    name.strip_prefix("NI_Scale[")?
                        .strip_suffix("]_Scale_Type")?
                        .parse::<u64>()
                        .ok()
                })
                .max()
                .map_or(0, |k| k + 1),
        };
        if count == 0 {
            continue;
        }
        match props.property("NI_Scaling_Status").and_then(Value::as_str) {
            Some("scaled") => return Ok(Vec::new()),
            None | Some("unscaled") => {}
            Some(other) => return Err(unsupported(format!("NI_Scaling_Status is '{other}'"))),
        }
        // From the last scale back to the raw data.
        let mut chain = Vec::new();
        let mut k = count - 1;
        loop {
            let kind = props
                .property(&format!("NI_Scale[{k}]_Scale_Type"))
                .map(Value::render);
            if kind.as_deref() != Some("Linear") {
                return Err(unsupported(format!(
                    "scale NI_Scale[{k}] is of type '{}'; only Linear scales are applied",
                    kind.unwrap_or_default()
                )));
            }
            let number = |what: &str| {
                let name = format!("NI_Scale[{k}]_Linear_{what}");
                props
                    .property(&name)
                    .and_then(Value::as_f64)
                    .ok_or_else(|| unsupported(format!("{name} is missing or not a number")))
            };
            chain.push((number("Slope")?, number("Y_Intercept")?));
            let source = props
                .property(&format!("NI_Scale[{k}]_Linear_Input_Source"))
                .map_or(Some(u64::from(NO_DATA)), Value::as_u64);
            match source {
                Some(s) if s == u64::from(NO_DATA) => break,
                Some(s) if s < k => k = s,
                _ => {
                    return Err(unsupported(format!(
                        "NI_Scale[{k}]_Linear_Input_Source names no earlier scale"
                    )))
                }
            }
        }
        chain.reverse();
        return Ok(chain);
    }
    Ok(Vec::new())
}

/// The state of the walk over the segments at `open`.
struct Walk<'a> {
    path: &'a Path,
    len: u64,
    objects: Vec<Object>,
    by_path: HashMap<String, usize>,
    /// The object list: objects and their index in the current segment (`None`: no data).
    list: Vec<(usize, Option<Index>)>,
    segments: Vec<Segment>,
    previous: Option<Arc<Layout>>,
}

impl Walk<'_> {
    fn read_at(&self, file: &mut BufReader<Input>, at: u64, buf: &mut [u8]) -> Result<()> {
        file.seek(SeekFrom::Start(at))
            .and_then(|_| file.read_exact(buf))
            .map_err(|e| ReadError::io(self.path, Some(at), e))
    }

    /// Walk every segment; `Some(cut)` where the file ends inside one.
    fn run(&mut self, file: &mut BufReader<Input>) -> Result<Option<Cut>> {
        let path = self.path;
        let mut pos = 0u64;
        let mut first = true;
        while pos < self.len {
            let remaining = self.len - pos;
            let mut lead = [0u8; LEAD_IN as usize];
            let have = remaining.min(LEAD_IN) as usize;
            self.read_at(file, pos, &mut lead[..have])?;
            if lead[..have.min(4)] != b"TDSm"[..have.min(4)] {
                if first {
                    return Err(ReadError::new(
                        path,
                        Position::byte(0),
                        ErrorKind::BadMagic {
                            format: "TDMS",
                            expected: "\"TDSm\"".into(),
                        },
                    ));
                }
                return Err(ReadError::corrupt(
                    path,
                    pos,
                    "the next segment does not start with \"TDSm\"",
                ));
            }
            if have < LEAD_IN as usize {
                return Ok(Some(self.cut(pos, "lead-in")));
            }
            let toc = u32::from_le_bytes([lead[4], lead[5], lead[6], lead[7]]);
            let big = toc & TOC_BIG_ENDIAN != 0;
            let word = |a: usize, b: usize| {
                let mut v = 0u64;
                for k in a..b {
                    let byte = if big { lead[k] } else { lead[a + b - 1 - k] };
                    v = v << 8 | u64::from(byte);
                }
                v
            };
            let (version, next, raw) = (word(8, 12), word(12, 20), word(20, 28));
            if toc & TOC_DAQMX != 0 {
                return Err(ReadError::new(
                    path,
                    Position::byte(pos + 4),
                    ErrorKind::Unsupported(DAQMX_MESSAGE.into()),
                ));
            }
            if version != 4712 && version != 4713 {
                return Err(ReadError::new(
                    path,
                    Position::byte(pos + 8),
                    ErrorKind::Unsupported(format!(
                        "TDMS version {version} (this reader knows 4712 and 4713)"
                    )),
                ));
            }
            let meta_start = pos + LEAD_IN;
            let interrupted = next == u64::MAX;
            if !interrupted && raw > next {
                return Err(ReadError::corrupt(
                    path,
                    pos + 20,
                    format!(
                        "the raw data offset ({raw}) points past the segment's end \
                         (next segment offset {next})"
                    ),
                ));
            }
            let declared_end = meta_start.checked_add(next).filter(|_| !interrupted);
            let incomplete = declared_end.is_none_or(|end| end > self.len);
            let end = if incomplete {
                self.len
            } else {
                meta_start + next
            };
            let data = match meta_start.checked_add(raw) {
                Some(d) if d <= end => d,
                _ => return Ok(Some(self.cut(meta_start, "metadata"))),
            };

            if toc & TOC_META_DATA != 0 {
                let mut bytes = vec![0u8; (data - meta_start) as usize];
                self.read_at(file, meta_start, &mut bytes)?;
                self.metadata(&bytes, meta_start, toc)?;
            } else if first {
                return Err(ReadError::corrupt(
                    path,
                    pos + 4,
                    "the first segment has no metadata (kTocMetaData is not set)",
                ));
            }

            let layout = self.layout(pos, toc)?;
            let bytes = end - data;
            let chunks = match bytes.checked_div(layout.chunk_bytes) {
                _ if toc & TOC_RAW_DATA == 0 => 0,
                None if bytes != 0 && !incomplete => {
                    return Err(ReadError::corrupt(
                        path,
                        data,
                        format!("{bytes} bytes of raw data, but the segment's channels hold none"),
                    ));
                }
                None => 0,
                Some(chunks) if !incomplete && chunks * layout.chunk_bytes != bytes => {
                    return Err(ReadError::corrupt(
                        path,
                        data,
                        format!(
                            "{bytes} bytes of raw data are not a whole number of {}-byte chunks",
                            layout.chunk_bytes
                        ),
                    ));
                }
                Some(chunks) => chunks,
            };
            for entry in &layout.entries {
                let object = &mut self.objects[entry.object];
                object.total = entry
                    .count
                    .checked_mul(chunks)
                    .and_then(|n| n.checked_add(object.total))
                    .ok_or_else(|| ReadError::corrupt(path, pos, "sample count overflows"))?;
            }
            let layout = match &self.previous {
                Some(p) if **p == layout => Arc::clone(p),
                _ => Arc::new(layout),
            };
            self.previous = Some(Arc::clone(&layout));
            if chunks > 0 {
                self.segments.push(Segment {
                    data,
                    chunks,
                    layout: Arc::clone(&layout),
                });
            }
            if incomplete {
                return Ok(Some(Cut {
                    byte: data + chunks * layout.chunk_bytes,
                    object: layout.entries.first().map(|e| e.object),
                    what: "raw data",
                }));
            }
            pos = end;
            first = false;
        }
        Ok(None)
    }

    fn cut(&self, byte: u64, what: &'static str) -> Cut {
        Cut {
            byte,
            object: None,
            what,
        }
    }

    /// Read one segment's metadata into the objects and the object list.
    fn metadata(&mut self, bytes: &[u8], base: u64, toc: u32) -> Result<()> {
        let path = self.path;
        let mut m = Meta {
            path,
            bytes,
            at: 0,
            base,
            big_endian: toc & TOC_BIG_ENDIAN != 0,
        };
        if toc & TOC_NEW_OBJ_LIST != 0 {
            self.list.clear();
        }
        let mut in_list: HashMap<usize, usize> = self
            .list
            .iter()
            .enumerate()
            .map(|(k, &(o, _))| (o, k))
            .collect();
        let count = m.u32("the object count")?;
        for _ in 0..count {
            let at = m.offset();
            let name = m.string("an object path")?;
            let object = match self.by_path.get(&name) {
                Some(&k) => k,
                None => {
                    let kind = parse_path(&name).ok_or_else(|| {
                        ReadError::corrupt(path, at, format!("'{name}' is not a TDMS object path"))
                    })?;
                    self.objects.push(Object {
                        path: name.clone(),
                        kind,
                        properties: Vec::new(),
                        last_index: None,
                        data_type: None,
                        total: 0,
                    });
                    self.by_path.insert(name, self.objects.len() - 1);
                    self.objects.len() - 1
                }
            };
            let at = m.offset();
            let header = m.u32("a raw data index")?;
            let index = match header {
                NO_DATA => None,
                SAME_AS_BEFORE => Some(self.objects[object].last_index.ok_or_else(|| {
                    ReadError::corrupt(
                        path,
                        at,
                        format!(
                            "'{}' repeats its previous raw data index, but has none",
                            self.objects[object].path
                        ),
                    )
                })?),
                h if DAQMX_INDEXES.contains(&h) => {
                    return Err(ReadError::new(
                        path,
                        Position::byte(at),
                        ErrorKind::Unsupported(DAQMX_MESSAGE.into()),
                    ))
                }
                _ => {
                    let code = m.u32("a data type")?;
                    if code == DAQMX_TYPE {
                        return Err(ReadError::new(
                            path,
                            Position::byte(at + 4),
                            ErrorKind::Unsupported(DAQMX_MESSAGE.into()),
                        ));
                    }
                    let dimension = m.u32("an array dimension")?;
                    if dimension != 1 {
                        return Err(ReadError::corrupt(
                            path,
                            at + 8,
                            format!("array dimension {dimension} (TDMS 2.0 knows only 1)"),
                        ));
                    }
                    let count = m.u64("a value count")?;
                    if code == 0x20 {
                        m.u64("a string data size")?;
                    }
                    Some(Index { code, count })
                }
            };
            if let Some(index) = index {
                self.objects[object].last_index = Some(index);
            }
            match in_list.get(&object) {
                Some(&k) => self.list[k].1 = index,
                None => {
                    in_list.insert(object, self.list.len());
                    self.list.push((object, index));
                }
            }
            let properties = m.u32("a property count")?;
            for _ in 0..properties {
                let name = m.string("a property name")?;
                let code = m.u32("a property type")?;
                let value = m.value(code, &name)?;
                let props = &mut self.objects[object].properties;
                match props.iter_mut().find(|(n, _)| *n == name) {
                    Some(slot) => slot.1 = value,
                    None => props.push((name, value)),
                }
            }
        }
        Ok(())
    }

    /// The raw-data layout of the current object list.
    fn layout(&mut self, pos: u64, toc: u32) -> Result<Layout> {
        let path = self.path;
        let interleaved = toc & TOC_INTERLEAVED != 0;
        let mut entries = Vec::new();
        let mut offset = 0u64;
        let overflow = || ReadError::corrupt(path, pos, "the chunk size overflows");
        for &(k, index) in &self.list {
            let Some(index) = index.filter(|i| i.count > 0) else {
                continue;
            };
            let object = &mut self.objects[k];
            if !matches!(object.kind, Kind::Channel(..)) {
                return Err(ReadError::corrupt(
                    path,
                    pos,
                    format!("object '{}' holds raw data, but is no channel", object.path),
                ));
            }
            let Some(data_type) = DataType::from_code(index.code) else {
                return Err(ReadError::new(
                    path,
                    Position::byte(pos),
                    ErrorKind::Unsupported(format!(
                        "channel '{}' holds {} data (this reader reads i8, i16, i32, i64, \
                         u8, u16, u32, u64, f32 and f64)",
                        object.label(),
                        type_code_name(index.code)
                    )),
                ));
            };
            match object.data_type {
                None => object.data_type = Some(data_type),
                Some(t) if t == data_type => {}
                Some(t) => {
                    return Err(ReadError::corrupt(
                        path,
                        pos,
                        format!(
                            "channel '{}' changes its data type from {} to {}",
                            object.label(),
                            t.name(),
                            data_type.name()
                        ),
                    ))
                }
            }
            let width = data_type.width() as u64;
            entries.push(Entry {
                object: k,
                data_type,
                count: index.count,
                offset,
            });
            offset = if interleaved {
                offset + width
            } else {
                index
                    .count
                    .checked_mul(width)
                    .and_then(|b| b.checked_add(offset))
                    .ok_or_else(overflow)?
            };
        }
        let (chunk_bytes, row_bytes) = if interleaved && !entries.is_empty() {
            let rows = entries[0].count;
            if let Some(e) = entries.iter().find(|e| e.count != rows) {
                return Err(ReadError::corrupt(
                    path,
                    pos,
                    format!(
                        "interleaved channels of unequal length: '{}' has {} values a chunk, \
                         '{}' {rows}",
                        self.objects[e.object].label(),
                        e.count,
                        self.objects[entries[0].object].label()
                    ),
                ));
            }
            (rows.checked_mul(offset).ok_or_else(overflow)?, Some(offset))
        } else {
            (offset, None)
        };
        Ok(Layout {
            entries,
            chunk_bytes,
            row_bytes,
            big_endian: toc & TOC_BIG_ENDIAN != 0,
        })
    }
}

/// Append `bytes` (rows of `stride` bytes, the value at `offset` in each) as `f64`.
fn decode(
    data_type: DataType,
    big_endian: bool,
    bytes: &[u8],
    stride: usize,
    offset: usize,
    out: &mut Vec<f64>,
) {
    macro_rules! run {
        ($t:ty, $w:expr) => {{
            let values = bytes.chunks_exact(stride).map(|row| {
                let mut a = [0u8; $w];
                a.copy_from_slice(&row[offset..offset + $w]);
                a
            });
            if big_endian {
                out.extend(values.map(|a| <$t>::from_be_bytes(a) as f64));
            } else {
                out.extend(values.map(|a| <$t>::from_le_bytes(a) as f64));
            }
        }};
    }
    match data_type {
        DataType::I8 => run!(i8, 1),
        DataType::I16 => run!(i16, 2),
        DataType::I32 => run!(i32, 4),
        DataType::I64 => run!(i64, 8),
        DataType::U8 => run!(u8, 1),
        DataType::U16 => run!(u16, 2),
        DataType::U32 => run!(u32, 4),
        DataType::U64 => run!(u64, 8),
        DataType::F32 => run!(f32, 4),
        DataType::F64 => run!(f64, 8),
    }
}

impl Reader {
    fn read(&mut self, at: u64, n: usize) -> Result<()> {
        if at != self.pos {
            let moved = match i64::try_from(i128::from(at) - i128::from(self.pos)) {
                Ok(delta) if self.pos != u64::MAX => self.file.seek_relative(delta),
                _ => self.file.seek(SeekFrom::Start(at)).map(|_| ()),
            };
            moved.map_err(|e| ReadError::io(&self.path, Some(at), e))?;
            self.pos = at;
        }
        self.buf.resize(n, 0);
        if let Err(e) = self.file.read_exact(&mut self.buf) {
            self.pos = u64::MAX;
            return Err(ReadError::io(&self.path, Some(at), e));
        }
        self.pos = at + n as u64;
        Ok(())
    }

    /// Scale the values appended from `start` on and check that they are finite; `byte` and
    /// `step` place value `i` at `byte + i * step`.
    fn finish(
        &self,
        channel: usize,
        values: &mut [f64],
        first_sample: u64,
        byte: u64,
        step: u64,
    ) -> Result<()> {
        for &(slope, intercept) in &self.scales[channel] {
            for v in values.iter_mut() {
                *v = *v * slope + intercept;
            }
        }
        // One pass without a branch per value (it vectorises); the position only when needed.
        if values.iter().fold(true, |finite, v| finite & v.is_finite()) {
            return Ok(());
        }
        for (i, v) in values.iter().enumerate() {
            if !v.is_finite() {
                let info = &self.info.channels[channel];
                return Err(ReadError::new(
                    &self.path,
                    Position::Binary {
                        byte: byte + i as u64 * step,
                        channel: Some(ChannelRef::new(channel, info.qualified_name())),
                        sample: Some(first_sample + i as u64),
                    },
                    ErrorKind::NotFinite { value: *v },
                ));
            }
        }
        Ok(())
    }
}

impl Recording for Reader {
    fn info(&self) -> &FileInfo {
        &self.info
    }

    fn start_time_s(&self, channel: usize) -> Option<f64> {
        self.starts.get(channel).copied().flatten()
    }

    fn next_block(&mut self, channels: &[usize], out: &mut [Vec<f64>]) -> Result<bool> {
        let n = self.info.channels.len();
        crate::recording::check_selection(&self.path, channels, out.len(), n)?;
        self.slot.iter_mut().for_each(|s| *s = usize::MAX);
        for (k, &c) in channels.iter().enumerate().rev() {
            self.slot[c] = k;
        }
        let before: Vec<usize> = out.iter().map(Vec::len).collect();

        while let Some(segment) = self.segments.get(self.segment) {
            if self.chunk >= segment.chunks {
                self.segment += 1;
                self.chunk = 0;
                self.block = 0;
                continue;
            }
            let layout = Arc::clone(&segment.layout);
            let chunk_start = segment.data + self.chunk * layout.chunk_bytes;
            let mut appended = false;
            let blocks;
            match layout.row_bytes {
                Some(row) => {
                    let rows = layout.entries.first().map_or(0, |e| e.count);
                    let per_block = (BLOCK_BYTES as u64 / row).max(1);
                    blocks = rows.div_ceil(per_block);
                    let lo = self.block * per_block;
                    let hi = (lo + per_block).min(rows);
                    let wanted = layout
                        .entries
                        .iter()
                        .any(|e| self.slot[self.object_channel[e.object]] != usize::MAX);
                    if wanted && hi > lo {
                        let byte = chunk_start + lo * row;
                        self.read(byte, ((hi - lo) * row) as usize)?;
                        for e in &layout.entries {
                            let c = self.object_channel[e.object];
                            let slot = self.slot[c];
                            if slot == usize::MAX {
                                continue;
                            }
                            let start = out[slot].len();
                            decode(
                                e.data_type,
                                layout.big_endian,
                                &self.buf,
                                row as usize,
                                e.offset as usize,
                                &mut out[slot],
                            );
                            self.finish(
                                c,
                                &mut out[slot][start..],
                                self.passed[c] + lo,
                                byte + e.offset,
                                row,
                            )?;
                            appended = true;
                        }
                    }
                    for e in &layout.entries {
                        self.passed[self.object_channel[e.object]] += hi - lo;
                    }
                }
                None => {
                    let max = layout.entries.iter().map(|e| e.count).max().unwrap_or(0);
                    let per_block = (BLOCK_BYTES / 8) as u64;
                    blocks = max.div_ceil(per_block);
                    for e in &layout.entries {
                        let c = self.object_channel[e.object];
                        let lo = (self.block * per_block).min(e.count);
                        let hi = (lo + per_block).min(e.count);
                        let slot = self.slot[c];
                        if slot != usize::MAX && hi > lo {
                            let width = e.data_type.width() as u64;
                            let byte = chunk_start + e.offset + lo * width;
                            self.read(byte, ((hi - lo) * width) as usize)?;
                            let start = out[slot].len();
                            decode(
                                e.data_type,
                                layout.big_endian,
                                &self.buf,
                                width as usize,
                                0,
                                &mut out[slot],
                            );
                            self.finish(
                                c,
                                &mut out[slot][start..],
                                self.passed[c] + lo,
                                byte,
                                width,
                            )?;
                            appended = true;
                        }
                        self.passed[c] += hi - lo;
                    }
                }
            }
            self.block += 1;
            if self.block >= blocks {
                self.chunk += 1;
                self.block = 0;
            }
            if appended {
                // A channel asked for twice gets the same samples twice.
                for (k, &c) in channels.iter().enumerate() {
                    let first = self.slot[c];
                    if first < k {
                        let (a, b) = out.split_at_mut(k);
                        b[0].extend_from_slice(&a[first][before[first]..]);
                    }
                }
                return Ok(true);
            }
        }
        Ok(false)
    }

    fn warnings(&self) -> Vec<String> {
        self.warnings.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_with_quotes() {
        assert_eq!(parse_path("/"), Some(Kind::Root));
        assert_eq!(parse_path("/'a''b'"), Some(Kind::Group("a'b".into())));
        assert_eq!(
            parse_path("/'g'/'c/d'"),
            Some(Kind::Channel("g".into(), "c/d".into()))
        );
        for bad in ["", "g", "/g", "/'g", "/'g'x", "/'a'/'b'/'c'", "/'g'/"] {
            assert_eq!(parse_path(bad), None, "{bad}");
        }
    }

    #[test]
    fn time_stamps_in_utc() {
        assert_eq!(render_time(0, 0), "1904-01-01T00:00:00Z");
        assert_eq!(
            render_time(2_082_844_800, 1 << 63),
            "1970-01-01T00:00:00.500000Z"
        );
        // 2000-02-29T23:59:59, a leap day.
        assert_eq!(render_time(3_034_713_599, 0), "2000-02-29T23:59:59Z");
        assert_eq!(render_time(-86_400, 0), "1903-12-31T00:00:00Z");
        // A fraction that rounds up to the next second.
        assert_eq!(render_time(0, u64::MAX), "1904-01-01T00:00:01Z");
    }
}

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

mod meta;
mod values;
mod walk;

use meta::*;
use values::*;
use walk::*;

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
/// Bytes read at once: a channel's run of a chunk, or rows of an interleaved chunk. A
/// batch's frames of a channel of doubles: the first batch is handed on after one block
/// of each channel, and a batch takes a block's samples whole (none left to move up).
const BLOCK_BYTES: usize = crate::source::BATCH_FRAMES * 8;
const DAQMX_MESSAGE: &str = "DAQmx raw data (NI does not document its layout; export the \
                             recording from NI software as plain TDMS)";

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
    /// Refuse a non-finite sample (see [`ReadOptions::allow_non_finite`]).
    finite_only: bool,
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

    let Listed {
        object_channel,
        channels,
        scales,
    } = listed_channels(path, &objects, options)?;
    let warnings = match cut {
        Some(cut) => vec![cut_warning(path, &cut, &objects, &object_channel, options)?],
        None => Vec::new(),
    };
    if channels.is_empty() {
        return Err(ReadError::file(path, ErrorKind::Empty));
    }
    let metadata = file_metadata(&objects, &object_channel);
    let starts = start_times(&objects, &object_channel);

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
        finite_only: !options.allow_non_finite,
    })
}

/// The channels a TDMS file lists: channel objects with samples, in the order the file first
/// names them, with the channel index of each object (`usize::MAX`: not a channel) and each
/// channel's scaling.
struct Listed {
    object_channel: Vec<usize>,
    channels: Vec<ChannelInfo>,
    scales: Vec<Vec<(f64, f64)>>,
}

fn listed_channels(path: &Path, objects: &[Object], options: &ReadOptions) -> Result<Listed> {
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
        let scale = scaling(path, objects, object)?;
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
    Ok(Listed {
        object_channel,
        channels,
        scales,
    })
}

/// A file that ends inside a segment: the warning that the complete samples before the cut
/// are read, or, unless truncated files are allowed, the error at the cut.
fn cut_warning(
    path: &Path,
    cut: &Cut,
    objects: &[Object],
    object_channel: &[usize],
    options: &ReadOptions,
) -> Result<String> {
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
                channel: channel.map(|o| ChannelRef::new(object_channel[o], objects[o].label())),
                sample: Some(complete),
            },
            ErrorKind::Truncated {
                complete_samples: complete,
            },
        ));
    }
    Ok(format!(
        "{}: the file ends inside a segment's {} at byte {} (an interrupted recording?): \
         read the {complete} complete samples per channel before it",
        crate::error::file_label(path),
        cut.what,
        cut.byte
    ))
}

/// The file's and the groups' properties (`group/name`), then each listed channel's
/// `wf_start_time`, rendered as text.
fn file_metadata(objects: &[Object], object_channel: &[usize]) -> Vec<(String, String)> {
    let mut metadata = Vec::new();
    for object in objects {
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
    metadata
}

/// Each listed channel's start time in seconds: `wf_start_time` (relative to the first
/// channel's, to keep the fractions exact) plus `wf_start_offset`; `None` without either.
fn start_times(objects: &[Object], object_channel: &[usize]) -> Vec<Option<f64>> {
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
    listed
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
        .collect()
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
        if !self.finite_only || values.iter().fold(true, |finite, v| finite & v.is_finite()) {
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

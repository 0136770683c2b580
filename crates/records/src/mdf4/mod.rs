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

mod blocks;
mod conversion;
mod data;
#[cfg(test)]
mod tests;
mod text;

use blocks::*;
use conversion::*;
use data::*;
use text::*;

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
        finite_only: !options.allow_non_finite,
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
    /// Refuse a non-finite sample (see [`ReadOptions::allow_non_finite`]).
    finite_only: bool,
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
                    if self.finite_only && !value.is_finite() {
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

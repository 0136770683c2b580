//! Every input format behind one trait, [`RecordSource`]: CSV ([`CsvStream`]), WAV, raw
//! little-endian `f32`/`f64` interleaved samples and the rig formats implement it;
//! `crate::open` opens a path as the right one.
//!
//! A [`RecordSource`] hands out the record in batches of [`Piece`]s, column by column, so
//! any format streams into the same Welch accumulator in constant memory. [`OpenOptions`]
//! choose and describe the format.
//!
//! Positions in messages: CSV errors name `file:line:column` (1-based, as an editor shows
//! them); binary errors name the file, the frame or sample (0-based, the sample index as
//! numpy counts it), the byte offset where known, and the channel (1-based, with its name).

use crate::batch::{Held, Piece, RecordInfo, Source};
use crate::csv::{CsvOptions, CsvStream};
use crate::error::{ErrorKind, ReadError, ReadOption, Result};
use crate::recording::{ChannelInfo, FileInfo, ReadOptions};
use std::path::Path;

/// Frames handed out per batch by the binary readers.
pub(crate) const BATCH_FRAMES: usize = 1 << 16;

/// The formats read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Text with a header row of column names.
    Csv,
    /// RIFF WAVE: 8/16/24/32-bit integer or 32/64-bit float samples, rate from the header.
    Wav,
    /// Raw little-endian 32-bit floats, channels interleaved.
    F32,
    /// Raw little-endian 64-bit floats, channels interleaved.
    F64,
    /// NI TDMS.
    Tdms,
    /// ASAM MDF 4.
    Mdf4,
    /// Universal file format, dataset 58 (ASCII) and 58b (binary).
    Uff,
    /// MATLAB .mat, v5 and v7.3.
    Mat,
}

impl Format {
    /// Every format, in the order `--format` lists them.
    pub const ALL: [Format; 8] = [
        Format::Csv,
        Format::Wav,
        Format::F32,
        Format::F64,
        Format::Tdms,
        Format::Mdf4,
        Format::Uff,
        Format::Mat,
    ];

    /// The name used by `--format`.
    pub fn name(self) -> &'static str {
        match self {
            Format::Csv => "csv",
            Format::Wav => "wav",
            Format::F32 => "f32",
            Format::F64 => "f64",
            Format::Tdms => "tdms",
            Format::Mdf4 => "mdf4",
            Format::Uff => "uff",
            Format::Mat => "mat",
        }
    }

    /// Whether the format is one of the rig formats (TDMS, MDF 4, UFF 58, MATLAB): channels
    /// with their own metadata, read block by block, rather than rows.
    pub fn is_rig(self) -> bool {
        matches!(
            self,
            Format::Tdms | Format::Mdf4 | Format::Uff | Format::Mat
        )
    }

    /// The format a file's extension says, if it says one (`None`: read as CSV).
    ///
    /// Raw extensions (`.f32`, `.f64`, `.raw`, `.bin`) are refused: they need the format
    /// and the channel count told.
    pub fn from_extension(path: &Path) -> Result<Option<Format>> {
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        Ok(match extension.as_deref() {
            Some("wav" | "wave") => Some(Format::Wav),
            Some("tdms") => Some(Format::Tdms),
            Some("mf4" | "mdf" | "mdf4") => Some(Format::Mdf4),
            Some("uff" | "unv" | "58") => Some(Format::Uff),
            Some("mat") => Some(Format::Mat),
            Some(ext @ ("f32" | "f64" | "raw" | "bin")) => {
                return Err(ReadError::file(
                    path,
                    ErrorKind::RawExtension {
                        ext: ext.to_string(),
                    },
                ))
            }
            _ => None,
        })
    }
}

/// How a file is read: the format, its layout, and what to do with rates and truncation.
/// Every field left at its default means "as the file says".
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OpenOptions {
    /// The format; `None` tells it from the extension (anything unknown, and `-`, is CSV).
    pub format: Option<Format>,
    /// Interleaved channels of a raw file (required for raw; checked for WAV).
    pub channels: Option<usize>,
    /// Channel names that replace the file's (WAV and raw: instead of `ch1…chN`).
    pub names: Option<Vec<String>>,
    /// CSV field delimiter (`None`: told from the header line).
    pub delimiter: Option<u8>,
    /// CSV lines skipped before the header.
    pub skip_rows: Option<usize>,
    /// CSV header lines (the first names the columns).
    pub header_rows: Option<usize>,
    /// CSV comment character.
    pub comment: Option<u8>,
    /// CSV decimal mark (`None`: told from the first data line).
    pub decimal: Option<u8>,
    /// Sampling rate where the file has none, and what the rig readers need to know.
    pub read: ReadOptions,
    /// Bring every channel used to this rate (Hz), for files whose channels differ in rate.
    pub resample: Option<f64>,
    /// What to do with channels whose first samples were taken at different times (MDF 4
    /// channel groups, TDMS channels with their own `wf_start_time` / `wf_start_offset`).
    pub start_times: StartTimes,
    /// Read a large CSV file (8 MiB or more) through a memory mapping instead of `read`,
    /// which copies every page: its rows parsed where the page cache holds them. A mapped
    /// file that another process truncates while it is read raises `SIGBUS`: a program that
    /// sets this should install [`crate::exit_on_sigbus`]. Off by default.
    pub memory_map: bool,
}

/// Channels used together whose start times (as the file tells them) differ by more than a
/// tenth of a sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum StartTimes {
    /// Bring each such channel onto the time grid of the first channel used (in file order)
    /// by band-limited interpolation (the [`crate::resample`] filter), dropping the rows at
    /// either end where the filter reaches past a channel's first or last sample; with a
    /// warning. As asammdf's `resample` and `to_dataframe` put channel groups on one time
    /// base.
    #[default]
    Align,
    /// Refuse them ([`ErrorKind::Misaligned`], with the offset).
    Refuse,
}

impl OpenOptions {
    /// The format of `path`: [`format`](Self::format), or told from the extension.
    pub fn format_of(&self, path: &Path) -> Result<Format> {
        match self.format {
            Some(format) => Ok(format),
            None => Ok(Format::from_extension(path)?.unwrap_or(Format::Csv)),
        }
    }

    /// The CSV layout these options describe.
    pub fn csv(&self) -> CsvOptions {
        CsvOptions {
            delimiter: self.delimiter,
            skip_rows: self.skip_rows.unwrap_or(0),
            header_rows: self.header_rows.unwrap_or(1),
            comment: self.comment,
            decimal: self.decimal,
            memory_map: self.memory_map,
        }
    }

    /// Refuse options that do not apply to `format`, so that a mistake is not ignored.
    pub(crate) fn check_applicable(&self, path: &Path, format: Format) -> Result<()> {
        let refuse = |kind: ErrorKind| Err(ReadError::file(path, kind));
        let not_applicable = |option| {
            refuse(ErrorKind::NotApplicable {
                option,
                format: format.name(),
            })
        };
        if format != Format::Csv {
            for (given, option) in [
                (self.delimiter.is_some(), ReadOption::Delimiter),
                (self.skip_rows.is_some(), ReadOption::SkipRows),
                (self.header_rows.is_some(), ReadOption::HeaderRows),
                (self.comment.is_some(), ReadOption::Comment),
                (self.decimal.is_some(), ReadOption::Decimal),
            ] {
                if given {
                    return not_applicable(option);
                }
            }
        }
        if !matches!(format, Format::Wav | Format::F32 | Format::F64) && self.channels.is_some() {
            return not_applicable(ReadOption::Channels);
        }
        if self.header_rows == Some(0) {
            return refuse(ErrorKind::TooSmall {
                option: ReadOption::HeaderRows,
                min: 1,
            });
        }
        if let Some(rate) = self.resample {
            if !(rate.is_finite() && rate > 0.0) {
                return refuse(ErrorKind::NotPositive {
                    option: ReadOption::Resample,
                    value: rate,
                });
            }
        }
        if let Some(names) = &self.names {
            check_names(path, names)?;
        }
        Ok(())
    }

    /// The channel names of a binary record with `channels` channels: [`names`](Self::names),
    /// or `ch1…chN`.
    pub(crate) fn channel_names(&self, source: &Source, channels: usize) -> Result<Vec<String>> {
        match &self.names {
            Some(names) if names.len() != channels => Err(source.error(ErrorKind::NameCount {
                given: names.len() as u32,
                found: channels as u32,
                columns: Vec::new(),
            })),
            Some(names) => Ok(names.clone()),
            None => Ok((1..=channels).map(|c| format!("ch{c}")).collect()),
        }
    }
}

/// The names given: non-empty and all different.
pub(crate) fn check_names(path: &Path, names: &[String]) -> Result<()> {
    let refuse = |kind: ErrorKind| Err(ReadError::file(path, kind));
    for (index, name) in names.iter().enumerate() {
        if name.trim().is_empty() {
            return refuse(ErrorKind::EmptyName { index });
        }
        if names[..index].contains(name) {
            return refuse(ErrorKind::NameTwice { name: name.clone() });
        }
    }
    Ok(())
}

/// How many samples a channel holds and at what rate, where a format lets its channels
/// differ (a MATLAB file's variables, MDF 4 channel groups, TDMS channels, UFF datasets).
/// `None` where the file does not tell.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ChannelShape {
    /// The channel's samples.
    pub samples: Option<u64>,
    /// Its sampling rate, Hz.
    pub rate_hz: Option<f64>,
}

impl ChannelShape {
    /// Whether the file tells neither the length nor the rate (a derived channel of no
    /// channel, say): such a channel goes with any other.
    pub fn is_unknown(&self) -> bool {
        self.samples.is_none() && self.rate_hz.is_none()
    }

    /// Whether `self` and `other` are one length and one rate (rates to 1e-9 relative).
    ///
    /// ```
    /// use miso_records::ChannelShape;
    /// let a = ChannelShape { samples: Some(120_000), rate_hz: Some(1000.0) };
    /// let b = ChannelShape { samples: Some(10_000), rate_hz: Some(1000.0) };
    /// assert!(a.agrees(&a) && !a.agrees(&b));
    /// ```
    pub fn agrees(&self, other: &ChannelShape) -> bool {
        let rates = match (self.rate_hz, other.rate_hz) {
            (Some(a), Some(b)) => (a - b).abs() <= 1e-9 * a.abs().max(b.abs()),
            (None, None) => true,
            _ => false,
        };
        self.samples == other.samples && rates
    }
}

/// A record read in batches, whatever its format.
pub trait RecordSource: Send {
    /// Source, channel names and the rows (frames) read so far.
    fn info(&self) -> RecordInfo;

    /// The column `key` names: a name as [`info`](Self::info) lists it, or a 1-based index.
    fn column(&self, key: &str) -> Result<usize> {
        self.info().column(key)
    }

    /// Tell the source which columns will be used (indices into `info().names`), before
    /// the first batch. Sources that can skip channels read only these; the rig formats
    /// check here that the channels used share one rate (or are resampled to one). By
    /// default every column is read.
    fn select(&mut self, _columns: &[usize]) -> Result<()> {
        Ok(())
    }

    /// The next batch of rows, column by column; `None` at the end. Fails, naming the
    /// position, at the first bad value; fails at the end when there were no rows at all.
    /// Columns not [selected](Self::select) may be left empty.
    fn next_batch(&mut self) -> Result<Option<&[Piece]>>;

    /// The next batch as pieces of its own, to hand to another thread; `spare` is the storage
    /// of an earlier batch, to reuse. By default a copy of [`next_batch`](Self::next_batch)
    /// into `spare`.
    fn next_owned_batch(&mut self, mut spare: Vec<Piece>) -> Result<Option<Vec<Piece>>> {
        let Some(pieces) = self.next_batch()? else {
            return Ok(None);
        };
        spare.resize_with(pieces.len(), Piece::default);
        for (copy, piece) in spare.iter_mut().zip(pieces) {
            copy.copy_from(piece);
        }
        Ok(Some(spare))
    }

    /// Every sample, whole, where the source holds them in memory already and nothing has
    /// been read yet (a table of columns, the frames of an array), counted as read: a
    /// consumer on the same thread can then use them in place, without batches, a reading
    /// thread or a copy. `None` (the default) for a source that reads, or whose columns are
    /// empty: those go by batches.
    fn take_held(&mut self) -> Option<Held<'_>> {
        None
    }

    /// The column that gives the sampling times (a CSV's `time_s`, `time` or `t`), if any.
    fn time_column(&self) -> Option<usize> {
        None
    }

    /// The sampling rate the file itself states (a WAV header, a TDMS increment), if any,
    /// with what states it ("the WAV header").
    fn stated_rate(&self) -> Option<(f64, String)> {
        None
    }

    /// Why the rate is unknown when the file has no time column, no stated rate and no
    /// `--fs` was given.
    fn missing_rate(&self) -> ReadError;

    /// Things the user should know that did not stop the read (a truncated final block
    /// that was dropped). Complete once the last batch is out.
    fn warnings(&self) -> Vec<String> {
        Vec::new()
    }

    /// Each column's unit as the file states it (empty where it states none), in the order
    /// of `info().names`; empty where the format has no units.
    fn units(&self) -> Vec<String> {
        Vec::new()
    }

    /// What the reader made of the file's layout (a CSV's index column skipped, a units
    /// row, the rate from a `#` line), as (what, how) pairs for `spectral info`.
    fn notes(&self) -> Vec<(String, String)> {
        Vec::new()
    }

    /// Each column's own length and rate, in the order of `info().names`, where the format
    /// lets its channels differ (the rig formats); empty where every column has the
    /// record's rows and rate (CSV, WAV, raw, a table), and where the channels used are
    /// all brought to one rate (resampling).
    fn shapes(&self) -> Vec<ChannelShape> {
        Vec::new()
    }

    /// What the opened file says of itself before its samples are read: each data channel
    /// (the time column apart) with its unit, rate and length where known, and the file's
    /// metadata. The rig formats give their whole [`FileInfo`] (group, stored type, the
    /// file's own metadata) as read at the open, so that nothing needs the file opened a
    /// second time; by default it is made of [`info`](Self::info), [`units`](Self::units),
    /// [`shapes`](Self::shapes), [`stated_rate`](Self::stated_rate) and
    /// [`notes`](Self::notes), with an empty format name.
    ///
    /// ```
    /// use miso_records::{open, OpenOptions, RecordSource};
    /// let path = std::env::temp_dir().join("file_info_example.csv");
    /// std::fs::write(&path, "time_s,x_m\n0,1\n0.01,2\n0.02,3\n").unwrap();
    /// let record = open(&path, &OpenOptions::default()).unwrap();
    /// let info = record.file_info();
    /// assert_eq!(info.format, "CSV");
    /// assert_eq!(info.channels.len(), 1); // the time column apart
    /// assert_eq!(info.channels[0].name, "x_m");
    /// ```
    fn file_info(&self) -> FileInfo {
        listed_info(
            &self.info(),
            self.time_column(),
            &self.units(),
            &self.shapes(),
            self.stated_rate().map(|(rate, _)| rate),
            self.notes(),
        )
    }

    /// Replace the channel names (before the first batch) with `names`, one for each of
    /// `info().names`, non-empty and all different: what [`OpenOptions::names`] does at the
    /// open, for a caller that learns from the opened record whether the names fit it.
    /// Refused ([`ErrorKind::Unsupported`]) by sources whose names are not the file's own
    /// (derived channels).
    fn rename(&mut self, _names: &[String]) -> Result<()> {
        Err(self.info().source.error(ErrorKind::Unsupported(
            "renaming the channels of this record".to_string(),
        )))
    }
}

/// A [`FileInfo`] made of what a [`RecordSource`] tells: every column but the time column,
/// with `units` and `shapes` where given (in column order), else the record's `rate`.
pub(crate) fn listed_info(
    info: &RecordInfo,
    time: Option<usize>,
    units: &[String],
    shapes: &[ChannelShape],
    rate: Option<f64>,
    metadata: Vec<(String, String)>,
) -> FileInfo {
    let channels = info
        .names
        .iter()
        .enumerate()
        .filter(|&(c, _)| Some(c) != time)
        .map(|(c, name)| {
            let shape = shapes.get(c).copied().unwrap_or_default();
            ChannelInfo {
                group: String::new(),
                name: name.clone(),
                unit: units.get(c).cloned().unwrap_or_default(),
                sample_rate_hz: shape.rate_hz.or(rate),
                samples: shape.samples,
                data_type: String::new(),
            }
        })
        .collect();
    FileInfo {
        path: info.source.path().to_path_buf(),
        format: String::new(),
        channels,
        metadata,
    }
}

/// Replace `current` with `names` (as [`RecordSource::rename`] says), `columns` listed in
/// the error when the counts differ.
pub(crate) fn rename_in(
    source: &Source,
    current: &mut Vec<String>,
    names: &[String],
    columns: Vec<String>,
) -> Result<()> {
    check_names(source.path(), names)?;
    if names.len() != current.len() {
        return Err(source.error(ErrorKind::NameCount {
            given: names.len() as u32,
            found: current.len() as u32,
            columns,
        }));
    }
    *current = names.to_vec();
    Ok(())
}

impl RecordSource for CsvStream {
    fn info(&self) -> RecordInfo {
        CsvStream::info(self)
    }

    fn next_batch(&mut self) -> Result<Option<&[Piece]>> {
        CsvStream::next_batch(self)
    }

    fn next_owned_batch(&mut self, spare: Vec<Piece>) -> Result<Option<Vec<Piece>>> {
        CsvStream::next_owned_batch(self, spare)
    }

    fn time_column(&self) -> Option<usize> {
        CsvStream::time_column(self)
    }

    fn stated_rate(&self) -> Option<(f64, String)> {
        CsvStream::stated_rate(self)
    }

    fn units(&self) -> Vec<String> {
        CsvStream::units(self).to_vec()
    }

    fn notes(&self) -> Vec<(String, String)> {
        CsvStream::notes(self).to_vec()
    }

    fn rename(&mut self, names: &[String]) -> Result<()> {
        check_names(CsvStream::info(self).source.path(), names)?;
        CsvStream::rename(self, names)
    }

    fn file_info(&self) -> FileInfo {
        let mut info = listed_info(
            &CsvStream::info(self),
            CsvStream::time_column(self),
            CsvStream::units(self),
            &[],
            CsvStream::stated_rate(self).map(|(rate, _)| rate),
            CsvStream::notes(self).to_vec(),
        );
        info.format = "CSV".to_string();
        for channel in &mut info.channels {
            channel.data_type = "text".to_string();
        }
        info
    }

    fn missing_rate(&self) -> ReadError {
        CsvStream::info(self).source.error(ErrorKind::NoRate(
            "no time column (time_s, time or t) to tell the sampling rate".to_string(),
        ))
    }
}

/// Read into `buffer` until it is full or the input ends; the bytes read.
pub(crate) fn read_full(
    reader: &mut dyn std::io::Read,
    buffer: &mut [u8],
) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < buffer.len() {
        match reader.read(&mut buffer[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(err) if err.kind() == std::io::ErrorKind::Interrupted => {}
            Err(err) => return Err(err),
        }
    }
    Ok(filled)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_by_extension() {
        let options = OpenOptions::default();
        assert_eq!(options.format_of(Path::new("a.WAV")).unwrap(), Format::Wav);
        assert_eq!(options.format_of(Path::new("a.txt")).unwrap(), Format::Csv);
        assert_eq!(options.format_of(Path::new("-")).unwrap(), Format::Csv);
        assert_eq!(
            options.format_of(Path::new("r.tdms")).unwrap(),
            Format::Tdms
        );
        assert_eq!(options.format_of(Path::new("r.MF4")).unwrap(), Format::Mdf4);
        assert_eq!(options.format_of(Path::new("r.unv")).unwrap(), Format::Uff);
        assert_eq!(options.format_of(Path::new("r.mat")).unwrap(), Format::Mat);
        let err = options.format_of(Path::new("rig.f32")).unwrap_err();
        assert!(
            matches!(&err.kind, ErrorKind::RawExtension { ext } if ext == "f32"),
            "{err}"
        );
        assert_eq!(err.kind.option(), Some(ReadOption::Format));
        assert_eq!(
            err.to_string(),
            "rig.f32: a .f32 file is raw samples: give the format option, channels = N and fs = HZ"
        );
    }
}

//! Every input format behind one trait: CSV ([`crate::input::CsvStream`]), WAV
//! ([`wav::WavStream`], read with `hound`) and raw little-endian `f32`/`f64` interleaved
//! samples ([`raw::RawStream`]).
//!
//! A [`RecordSource`] hands out the record in batches of [`Piece`]s, column by column, so
//! `spectral coherence` and `spectral spectra` stream any format into the same Welch
//! accumulator in constant memory. [`InputOptions`] are the command-line flags that choose
//! and describe the format, shared by both subcommands.
//!
//! Positions in messages: CSV errors name `file:line:column` (1-based, as an editor shows
//! them); WAV and raw errors name the file, the frame (0-based, the sample index as numpy
//! counts it) and the channel (1-based, as `--inputs 2` counts it, with its name).

pub mod raw;
pub mod wav;

use crate::input::{CsvOptions, CsvStream, Piece, RecordInfo, Source};
use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use std::path::Path;

/// Frames handed out per batch by the binary readers.
const BATCH_FRAMES: usize = 1 << 16;

/// `--format` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// Text with a header row of column names.
    Csv,
    /// RIFF WAVE: 8/16/24/32-bit integer or 32-bit float samples, rate from the header.
    Wav,
    /// Raw little-endian 32-bit floats, channels interleaved (needs --channels and --fs).
    F32,
    /// Raw little-endian 64-bit floats, channels interleaved (needs --channels and --fs).
    F64,
}

impl Format {
    /// The name used by `--format`.
    pub fn name(self) -> &'static str {
        match self {
            Format::Csv => "csv",
            Format::Wav => "wav",
            Format::F32 => "f32",
            Format::F64 => "f64",
        }
    }
}

/// How the input file is read: the flags shared by `spectral coherence` and `spectral
/// spectra`. (The sampling rate of a raw file is the Welch options' `--fs`.)
#[derive(Args, Debug, Clone, Default)]
pub struct InputOptions {
    /// Input format [default: by extension: .wav is WAV; .f32, .f64, .raw and .bin need
    /// --format; anything else (and -) is CSV].
    #[arg(long, help_heading = "Input format", value_enum, value_name = "FORMAT")]
    pub format: Option<Format>,

    /// Interleaved channels of a raw f32/f64 file (required for raw; checked for WAV).
    #[arg(long, help_heading = "Input format", value_name = "N")]
    pub channels: Option<usize>,

    /// Channel names, comma-separated, for WAV and raw [default: ch1,ch2,...]; for CSV they
    /// replace the header's names.
    #[arg(
        long,
        help_heading = "Input format",
        value_delimiter = ',',
        value_name = "A,B,..."
    )]
    pub names: Option<Vec<String>>,

    /// CSV field delimiter: ',', ';', '|', ':' or tab (also '\t') [default: a comma, or ';'
    /// or tab if the header line has one of them and no comma].
    #[arg(long, help_heading = "Input format", value_name = "D", value_parser = parse_delimiter)]
    pub delimiter: Option<u8>,

    /// CSV lines skipped before the header (a title, metadata, a units line).
    #[arg(long, help_heading = "Input format", value_name = "N")]
    pub skip_rows: Option<usize>,

    /// CSV header lines: the first names the columns, the others (units) are skipped
    /// [default: 1].
    #[arg(long, help_heading = "Input format", value_name = "N")]
    pub header_rows: Option<usize>,

    /// Skip CSV lines that start with this character (e.g. '#').
    #[arg(long, help_heading = "Input format", value_name = "CHAR", value_parser = parse_comment)]
    pub comment: Option<u8>,
}

/// `--delimiter`: one of a few unambiguous separators.
fn parse_delimiter(text: &str) -> std::result::Result<u8, String> {
    match text {
        "," | "comma" => Ok(b','),
        ";" | "semicolon" => Ok(b';'),
        "|" => Ok(b'|'),
        ":" => Ok(b':'),
        "\t" | "\\t" | "tab" => Ok(b'\t'),
        _ => Err(format!(
            "'{text}' is not a delimiter: use ',', ';', '|', ':' or tab"
        )),
    }
}

/// `--comment`: one printable ASCII character that cannot start a number.
fn parse_comment(text: &str) -> std::result::Result<u8, String> {
    match text.as_bytes() {
        [c] if c.is_ascii_graphic() && !c.is_ascii_alphanumeric() && !b"+-.\"".contains(c) => {
            Ok(*c)
        }
        _ => Err(format!(
            "'{text}' is not a comment character: use one symbol such as '#' or '%'"
        )),
    }
}

impl InputOptions {
    /// The format of `path`: `--format`, or told from the extension.
    pub fn format_of(&self, path: &Path) -> Result<Format> {
        if let Some(format) = self.format {
            return Ok(format);
        }
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match extension.as_deref() {
            Some("wav" | "wave") => Ok(Format::Wav),
            Some(ext @ ("f32" | "f64" | "raw" | "bin")) => bail!(
                "{}: a .{ext} file is raw samples: give --format f32|f64, --channels N and --fs HZ",
                Source::new(path)
            ),
            _ => Ok(Format::Csv),
        }
    }

    /// The CSV layout these options describe.
    pub fn csv(&self) -> CsvOptions {
        CsvOptions {
            delimiter: self.delimiter,
            skip_rows: self.skip_rows.unwrap_or(0),
            header_rows: self.header_rows.unwrap_or(1),
            comment: self.comment,
        }
    }

    /// Refuse options that do not apply to `format`, so that a mistake is not ignored.
    fn check_applicable(&self, format: Format) -> Result<()> {
        if format != Format::Csv {
            for (given, flag) in [
                (self.delimiter.is_some(), "--delimiter"),
                (self.skip_rows.is_some(), "--skip-rows"),
                (self.header_rows.is_some(), "--header-rows"),
                (self.comment.is_some(), "--comment"),
            ] {
                if given {
                    bail!(
                        "{flag} applies to CSV input only, not to {} input",
                        format.name()
                    );
                }
            }
        }
        if format == Format::Csv && self.channels.is_some() {
            bail!(
                "--channels applies to WAV and raw input only (a CSV's header gives its columns)"
            );
        }
        if self.header_rows == Some(0) {
            bail!("--header-rows must be at least 1 (the line of column names)");
        }
        if let Some(names) = &self.names {
            check_names(names)?;
        }
        Ok(())
    }

    /// The channel names of a binary record with `channels` channels: `--names`, or
    /// `ch1…chN`.
    fn channel_names(&self, source: &Source, channels: usize) -> Result<Vec<String>> {
        match &self.names {
            Some(names) if names.len() != channels => bail!(
                "{source}: --names gives {} names but the file has {channels} channels",
                names.len()
            ),
            Some(names) => Ok(names.clone()),
            None => Ok((1..=channels).map(|c| format!("ch{c}")).collect()),
        }
    }
}

/// `--names`: non-empty and all different.
fn check_names(names: &[String]) -> Result<()> {
    for (index, name) in names.iter().enumerate() {
        if name.trim().is_empty() {
            bail!("--names: name {} is empty", index + 1);
        }
        if names[..index].contains(name) {
            bail!("--names: '{name}' is given twice");
        }
    }
    Ok(())
}

/// A record read in batches, whatever its format.
pub trait RecordSource: Send {
    /// Source, channel names and the rows (frames) read so far.
    fn info(&self) -> RecordInfo;

    /// The next batch of rows, column by column; `None` at the end. Fails, naming the
    /// position, at the first bad value; fails at the end when there were no rows at all.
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

    /// The column that gives the sampling times (a CSV's `time_s`, `time` or `t`), if any.
    fn time_column(&self) -> Option<usize> {
        None
    }

    /// The sampling rate the file itself states (a WAV header), if any.
    fn stated_rate(&self) -> Option<f64> {
        None
    }

    /// Why the rate is unknown when the file has no time column, no stated rate and no
    /// `--fs` was given.
    fn missing_rate(&self) -> String;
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
        CsvStream::info(self).time_column()
    }

    fn missing_rate(&self) -> String {
        format!(
            "{}: no time column (time_s, time or t) to tell the sampling rate: give --fs HZ",
            CsvStream::info(self).source
        )
    }
}

/// Open `path` (or stdin for `-`) as `options` say and read its header.
///
/// `fs` is `--fs`: a raw file needs it, so its absence is refused here, before any work.
pub fn open(path: &Path, options: &InputOptions, fs: Option<f64>) -> Result<Box<dyn RecordSource>> {
    let format = options.format_of(path)?;
    options.check_applicable(format)?;
    let source = Source::new(path);
    Ok(match format {
        Format::Csv => {
            let mut stream = CsvStream::open_with(path, options.csv())?;
            if let Some(names) = &options.names {
                stream.rename(names)?;
            }
            Box::new(stream)
        }
        Format::Wav => Box::new(wav::WavStream::open(path, options)?),
        Format::F32 | Format::F64 => {
            let Some(channels) = options.channels else {
                bail!(
                    "{source}: raw {} samples need --channels N (how many channels are interleaved)",
                    format.name()
                );
            };
            if channels == 0 {
                bail!("--channels must be at least 1");
            }
            if fs.is_none() {
                bail!("{source}: raw samples carry no sampling rate: give --fs HZ");
            }
            let width = if format == Format::F32 { 4 } else { 8 };
            let names = options.channel_names(&source, channels)?;
            Box::new(raw::RawStream::open(path, width, names)?)
        }
    })
}

/// A channel as messages name it: `channel 2 (ch2)`.
fn channel_label(names: &[String], channel: usize) -> String {
    format!("channel {} ({})", channel + 1, names[channel])
}

/// The message for a non-finite sample of a binary record.
fn not_finite(source: &Source, position: &str, value: f64) -> anyhow::Error {
    anyhow::anyhow!("{source}: {position}: value {value} is not finite (NaN and Inf are not data)")
}

/// Read into `buffer` until it is full or the input ends; the bytes read.
fn read_full(reader: &mut dyn std::io::Read, buffer: &mut [u8]) -> std::io::Result<usize> {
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
    fn delimiters_and_comments_parse() {
        assert_eq!(parse_delimiter("tab"), Ok(b'\t'));
        assert_eq!(parse_delimiter("\\t"), Ok(b'\t'));
        assert_eq!(parse_delimiter("\t"), Ok(b'\t'));
        assert_eq!(parse_delimiter(";"), Ok(b';'));
        assert!(parse_delimiter(".").is_err());
        assert_eq!(parse_comment("#"), Ok(b'#'));
        assert!(parse_comment("-").is_err());
        assert!(parse_comment("ab").is_err());
    }

    #[test]
    fn format_by_extension() {
        let options = InputOptions::default();
        assert_eq!(options.format_of(Path::new("a.WAV")).unwrap(), Format::Wav);
        assert_eq!(options.format_of(Path::new("a.txt")).unwrap(), Format::Csv);
        assert_eq!(options.format_of(Path::new("-")).unwrap(), Format::Csv);
        let message = options
            .format_of(Path::new("rig.f32"))
            .unwrap_err()
            .to_string();
        assert!(message.contains("--format f32|f64"), "{message}");
    }
}

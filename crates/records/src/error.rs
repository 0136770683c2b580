//! Typed, positioned read errors.
//!
//! Every failure of a reader is a [`ReadError`]: the file, a [`Position`] inside it (line and
//! column for text; byte offset, channel and sample index for binary formats) and an
//! [`ErrorKind`] that carries the numbers. Its `Display` is the one-line message
//! `file: position: what`; options a user should give or change are typed ([`ReadOption`]),
//! never spelled as a front end's syntax: [`ReadError::message`] words them through an
//! [`OptionWords`] (the command line's `give --fs HZ`, Python's `pass fs=…`).

use std::fmt;
use std::path::{Path, PathBuf};

/// A channel (or column) as messages name it: its 0-based index and its name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelRef {
    /// 0-based index among the file's channels (messages print it 1-based).
    pub index: usize,
    /// The channel's name.
    pub name: String,
}

impl ChannelRef {
    /// Channel `index` (0-based) named `name`.
    pub fn new(index: usize, name: impl Into<String>) -> Self {
        ChannelRef {
            index,
            name: name.into(),
        }
    }
}

/// Where in a file an error was found.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Position {
    /// The file as a whole (cannot open, empty, an option that does not fit it).
    #[default]
    File,
    /// Text: 1-based line, and the column where one applies.
    Text {
        /// 1-based line, as an editor shows it.
        line: u64,
        /// The column, if the problem is in one cell.
        column: Option<ChannelRef>,
    },
    /// Binary: byte offset from the start of the file, and the channel and 0-based sample
    /// index where they apply.
    Binary {
        /// Byte offset from the start of the file.
        byte: u64,
        /// The channel, if the problem is in one channel.
        channel: Option<ChannelRef>,
        /// 0-based sample index within the channel (as numpy counts), if known.
        sample: Option<u64>,
    },
}

impl Position {
    /// A byte offset with nothing else known.
    pub fn byte(byte: u64) -> Self {
        Position::Binary {
            byte,
            channel: None,
            sample: None,
        }
    }
}

impl fmt::Display for Position {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Position::File => Ok(()),
            Position::Text { line, column } => match column {
                // `file:line:column (column 'name')`; a column without a name (a header
                // cell) is just `file:line:column`.
                Some(c) if c.name.is_empty() => write!(f, "{line}:{}", c.index + 1),
                Some(c) => write!(f, "{line}:{} (column '{}')", c.index + 1, c.name),
                None => write!(f, "{line}"),
            },
            Position::Binary {
                byte,
                channel,
                sample,
            } => {
                match sample {
                    Some(s) => write!(f, "sample {s} (byte {byte})")?,
                    None => write!(f, "byte {byte}")?,
                }
                if let Some(c) = channel {
                    write!(f, ", channel {} ({})", c.index + 1, c.name)?;
                }
                Ok(())
            }
        }
    }
}

/// Two channels chosen together that start at different times (by more than a tenth of a
/// sample), so that combining them sample by sample would shift one against the other.
#[derive(Debug, Clone, PartialEq)]
pub struct Misalignment {
    /// The first channel chosen (the time reference).
    pub reference: String,
    /// The channel that starts at another time.
    pub channel: String,
    /// `start(channel) − start(reference)`, seconds.
    pub offset_s: f64,
    /// The offset in samples of the common rate.
    pub offset_samples: f64,
}

/// What went wrong.
#[derive(Debug)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The operating system refused a read (or an open).
    Io(std::io::Error),
    /// The file holds no data at all.
    Empty,
    /// The first bytes are not this format's signature.
    BadMagic {
        /// The format expected, e.g. "TDMS".
        format: &'static str,
        /// What the signature should be, as text.
        expected: String,
    },
    /// The file ends inside a block: an interrupted recording.
    Truncated {
        /// Complete samples per channel before the cut (what `allow_truncated` analyses).
        complete_samples: u64,
    },
    /// A structure of the file contradicts itself (a length past the end, an unknown block).
    Corrupt(String),
    /// Valid for the format, but not something this reader handles (and never guesses at).
    Unsupported(String),
    /// Columns in memory of different lengths.
    ColumnLength {
        /// The column.
        name: Box<str>,
        /// Its rows.
        rows: u64,
        /// The first column's rows.
        expected: u64,
    },
    /// A sample is NaN or infinite.
    NotFinite {
        /// The value read.
        value: f64,
    },
    /// A text cell is not a number.
    NotANumber {
        /// The cell as written.
        text: String,
    },
    /// A text row has the wrong number of fields.
    Ragged {
        /// Fields found.
        fields: usize,
        /// Fields the header names.
        expected: usize,
    },
    /// A channel's samples are not uniformly spaced in time, so no sample rate can be told.
    NonUniform(String),
    /// A time column whose step at this row differs from the mean step by more than the
    /// tolerance: sampling must be uniform, or the rate given (which ignores the column).
    TimeStep {
        /// The step ending at this row, s.
        step: f64,
        /// The mean step, s: of the rows before this one (`so_far`), or of the whole column.
        mean: f64,
        /// Whether `mean` is of the rows read so far rather than of the whole column.
        so_far: bool,
    },
    /// The file gives no sampling rate and none was given in the options: why the file has
    /// none (the remedy, giving [`ReadOption::Fs`], is the front end's to word).
    NoRate(String),
    /// A channel name that no channel has, or that several have.
    Channel(String),
    /// Channels chosen together whose first samples were taken at different times.
    Misaligned(Box<Misalignment>),
    /// A channel the file holds but the reader skips (a text-valued channel, a structure).
    Skipped {
        /// The channel as asked for.
        channel: Box<str>,
        /// Why it is skipped ("value-to-text conversion (CC type 7): …").
        reason: Box<str>,
    },
    /// An option that does not fit the file (a channel count, names, a format option).
    Option(String),
    /// Raw samples (format `format`) without [`ReadOption::Channels`]: how many channels are
    /// interleaved cannot be told from the file.
    NeedsChannels {
        /// The sample format, e.g. "f32".
        format: &'static str,
    },
    /// A file whose extension (`ext`, without the dot) is raw samples: the sample format,
    /// the channel count and the rate must all be given.
    RawExtension {
        /// The extension, e.g. "bin".
        ext: String,
    },
    /// A count option below its least value.
    TooSmall {
        /// The option.
        option: ReadOption,
        /// Its least value.
        min: u64,
    },
    /// More interleaved channels than a raw file may hold.
    TooManyChannels {
        /// The channel count given.
        channels: usize,
        /// The most allowed.
        max: usize,
    },
    /// A rate option that is not a positive number of Hz.
    NotPositive {
        /// The option.
        option: ReadOption,
        /// The value given.
        value: f64,
    },
    /// An option given for a format it does not apply to.
    NotApplicable {
        /// The option.
        option: ReadOption,
        /// The file's format, e.g. "TDMS".
        format: &'static str,
    },
    /// A channel count given that differs from the one the file states.
    ChannelCount {
        /// The count given.
        given: usize,
        /// The count the file states.
        stated: usize,
        /// What states it, e.g. "the WAV header".
        what: &'static str,
    },
    /// As many names must be given as the file has channels (or columns).
    NameCount {
        /// Names given.
        given: u32,
        /// The file's channels (or columns).
        found: u32,
        /// The file's own column names, for a text file (empty for a binary one).
        columns: Vec<String>,
    },
    /// A channel name given that is empty.
    EmptyName {
        /// Its 0-based index among the names given.
        index: usize,
    },
    /// A channel name given twice.
    NameTwice {
        /// The name.
        name: String,
    },
    /// The channels used have different sampling rates, and no common rate to resample to
    /// was given.
    MixedRates {
        /// Each channel used, with its rate in Hz.
        rates: Vec<(String, f64)>,
    },
    /// Raw data that is not a whole number of frames (`channels` × `width` bytes each): the
    /// channel count or the sample format is likely wrong.
    PartialFrame {
        /// Interleaved channels.
        channels: u32,
        /// Bytes per sample.
        width: u32,
        /// Whole frames before the partial one.
        frames: u64,
        /// Bytes of the partial frame.
        over: u64,
        /// Whether the file's size (`frames` whole frames and `over` bytes) was known before
        /// reading; else the data ended inside a frame while reading.
        known_size: bool,
    },
    /// A text file whose delimiter cannot be told from its header line (';' and tabs, no
    /// comma).
    AmbiguousDelimiter,
    /// A text file that ends within the lines to skip before the header.
    EndsInSkippedRows {
        /// Lines skipped before the end.
        skipped: usize,
        /// Lines to skip.
        skip_rows: usize,
    },
    /// The content is not what the format allows (a header without names, a row with no
    /// data), described.
    Invalid(String),
    /// A text file delimited by `;` or tab whose numbers have both commas and points: which
    /// one is the decimal mark is not told.
    AmbiguousDecimal,
}

/// A reading option, as the library calls it (the field of [`OpenOptions`](crate::OpenOptions)
/// or [`ReadOptions`](crate::ReadOptions)); each front end spells it its own way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ReadOption {
    /// The sampling rate, Hz.
    Fs,
    /// The format (for raw samples, the sample type).
    Format,
    /// The number of interleaved channels.
    Channels,
    /// The channels' names.
    Names,
    /// A text file's delimiter.
    Delimiter,
    /// Lines skipped before a text file's header.
    SkipRows,
    /// Header lines of a text file.
    HeaderRows,
    /// A text file's comment character.
    Comment,
    /// A text file's decimal mark.
    Decimal,
    /// The common rate to resample every channel to, Hz.
    Resample,
    /// What to do with channels that start at different times.
    StartTimes,
}

impl ReadOption {
    /// The option's field name: `fs`, `skip_rows`, ….
    pub fn name(self) -> &'static str {
        match self {
            ReadOption::Fs => "fs",
            ReadOption::Format => "format",
            ReadOption::Channels => "channels",
            ReadOption::Names => "names",
            ReadOption::Delimiter => "delimiter",
            ReadOption::SkipRows => "skip_rows",
            ReadOption::HeaderRows => "header_rows",
            ReadOption::Comment => "comment",
            ReadOption::Decimal => "decimal",
            ReadOption::Resample => "resample",
            ReadOption::StartTimes => "start_times",
        }
    }
}

impl fmt::Display for ReadOption {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How a front end names the reading options in [`ErrorKind`]'s messages: the library's own
/// [`Display`](fmt::Display) uses [`Neutral`] (the option's field name); the command line
/// and the Python package word them in their own syntax (`give --fs HZ`, `pass fs=…`).
pub trait OptionWords {
    /// The option named as the subject of a sentence (`--channels`, `channels`).
    fn option(&self, option: ReadOption) -> String;
    /// The option with its value (`--channels 3`, `channels=3`).
    fn with_value(&self, option: ReadOption, value: &dyn fmt::Display) -> String;
    /// What stands for the option's value in an imperative (`HZ`), if anything.
    fn placeholder(&self, option: ReadOption) -> Option<&'static str>;
    /// The verb of an imperative to give an option (`give`, `pass`).
    fn verb(&self) -> &'static str;
    /// An imperative to give the option (`give --fs HZ`, `pass fs=…`).
    fn give(&self, option: ReadOption) -> String {
        match self.placeholder(option) {
            Some(value) => format!("{} {}", self.verb(), self.with_value(option, &value)),
            None => format!("{} {}", self.verb(), self.option(option)),
        }
    }
}

/// The library's own words: options by their field names (`give the fs option`).
#[derive(Debug, Clone, Copy, Default)]
pub struct Neutral;

impl OptionWords for Neutral {
    fn option(&self, option: ReadOption) -> String {
        format!("the {} option", option.name())
    }
    fn with_value(&self, option: ReadOption, value: &dyn fmt::Display) -> String {
        format!("{} = {value}", option.name())
    }
    fn placeholder(&self, _: ReadOption) -> Option<&'static str> {
        None
    }
    fn verb(&self) -> &'static str {
        "give"
    }
}

impl ErrorKind {
    /// The message, with options named by `words`.
    pub fn message(&self, words: &dyn OptionWords) -> String {
        use ReadOption as O;
        match self {
            ErrorKind::Io(err) => err.to_string(),
            ErrorKind::Empty => "the file holds no data".to_string(),
            ErrorKind::ColumnLength {
                name,
                rows,
                expected,
            } => format!("column '{name}' has {rows} rows, the first column {expected}"),
            ErrorKind::BadMagic { format, expected } => {
                format!("no {format} signature ({expected}) at the start of the file")
            }
            ErrorKind::Truncated { complete_samples } => format!(
                "the file ends inside a block (an interrupted recording?): {complete_samples} complete samples per channel precede it"
            ),
            ErrorKind::Corrupt(what) => format!("corrupt: {what}"),
            ErrorKind::Unsupported(what) => format!("not supported: {what}"),
            ErrorKind::NotFinite { value } => {
                format!("value {value} is not finite (NaN and Inf are not data)")
            }
            ErrorKind::NotANumber { text } => format!("'{text}' is not a number"),
            ErrorKind::Misaligned(m) => misaligned(m, words),
            ErrorKind::Skipped { channel, reason } => {
                format!("channel '{channel}' is skipped: {reason}")
            }
            ErrorKind::Ragged { fields, expected } => {
                format!("{fields} fields, but the header has {expected}")
            }
            ErrorKind::TimeStep { step, mean, so_far } => time_step(*step, *mean, *so_far, words),
            ErrorKind::NoRate(why) => format!("{why}: {}", words.give(O::Fs)),
            ErrorKind::NeedsChannels { format } => format!(
                "raw {format} samples need {} (how many channels are interleaved)",
                words.with_value(O::Channels, &words.placeholder(O::Channels).unwrap_or("N"))
            ),
            ErrorKind::RawExtension { ext } => format!(
                "a .{ext} file is raw samples: {}, {} and {}",
                words.give(O::Format),
                words.with_value(O::Channels, &words.placeholder(O::Channels).unwrap_or("N")),
                words.with_value(O::Fs, &words.placeholder(O::Fs).unwrap_or("HZ"))
            ),
            ErrorKind::TooSmall { option, min } => format!(
                "{} must be at least {min}{}",
                words.option(*option),
                if *option == O::HeaderRows {
                    " (the line of column names)"
                } else {
                    ""
                }
            ),
            ErrorKind::TooManyChannels { channels, max } => format!(
                "{} is more than the {max} channels a raw file may interleave",
                words.with_value(O::Channels, channels)
            ),
            ErrorKind::NotPositive { option, value } => format!(
                "{} must be a positive number of Hz, got {value}",
                words.option(*option)
            ),
            ErrorKind::NotApplicable { option, format } => match option {
                O::Channels => format!(
                    "{} applies to WAV and raw input only (the file itself gives its channels)",
                    words.option(*option)
                ),
                _ => format!(
                    "{} applies to CSV input only, not to {format} input",
                    words.option(*option)
                ),
            },
            ErrorKind::ChannelCount {
                given,
                stated,
                what,
            } => format!(
                "{}, but {what} says {stated} channels",
                words.with_value(O::Channels, given)
            ),
            ErrorKind::NameCount {
                given,
                found,
                columns,
            } => name_count(*given, *found, columns, words),
            ErrorKind::EmptyName { index } => {
                format!("{}: name {} is empty", words.option(O::Names), index + 1)
            }
            ErrorKind::NameTwice { name } => {
                format!("{}: '{name}' is given twice", words.option(O::Names))
            }
            ErrorKind::MixedRates { rates } => mixed_rates(rates, words),
            ErrorKind::PartialFrame {
                channels,
                width,
                frames,
                over,
                known_size,
            } => partial_frame(*channels, *width, *frames, *over, *known_size, words),
            ErrorKind::AmbiguousDelimiter => format!(
                "the header line has both ';' and tabs and no comma, so the delimiter is ambiguous: {}",
                words.give(O::Delimiter)
            ),
            ErrorKind::EndsInSkippedRows { skipped, skip_rows } => format!(
                "the file ends after {skipped} of the lines skipped by {}, before any header row",
                words.with_value(O::SkipRows, skip_rows)
            ),
            ErrorKind::NonUniform(what)
            | ErrorKind::Channel(what)
            | ErrorKind::Option(what)
            | ErrorKind::Invalid(what) => what.clone(),
            ErrorKind::AmbiguousDecimal => {
                "numbers with both commas and points: the decimal mark is ambiguous".to_string()
            }
        }
    }

    /// The option a user should look at for this error, if one.
    pub fn option(&self) -> Option<ReadOption> {
        use ReadOption as O;
        match self {
            ErrorKind::TimeStep { .. } | ErrorKind::NoRate(_) => Some(O::Fs),
            ErrorKind::NeedsChannels { .. }
            | ErrorKind::TooManyChannels { .. }
            | ErrorKind::ChannelCount { .. }
            | ErrorKind::PartialFrame { .. } => Some(O::Channels),
            ErrorKind::RawExtension { .. } => Some(O::Format),
            ErrorKind::TooSmall { option, .. }
            | ErrorKind::NotPositive { option, .. }
            | ErrorKind::NotApplicable { option, .. } => Some(*option),
            ErrorKind::NameCount { .. }
            | ErrorKind::EmptyName { .. }
            | ErrorKind::NameTwice { .. } => Some(O::Names),
            ErrorKind::MixedRates { .. } => Some(O::Resample),
            ErrorKind::Misaligned(_) => Some(O::StartTimes),
            ErrorKind::AmbiguousDelimiter => Some(O::Delimiter),
            ErrorKind::EndsInSkippedRows { .. } => Some(O::SkipRows),
            _ => None,
        }
    }
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message(&Neutral))
    }
}

/// A read error: which file, where in it, and what.
#[derive(Debug)]
pub struct ReadError {
    /// The file (`-` is standard input).
    pub file: PathBuf,
    /// Where in the file.
    pub position: Position,
    /// What went wrong.
    pub kind: ErrorKind,
}

impl ReadError {
    /// An error of `kind` at `position` of `file`.
    pub fn new(file: &Path, position: Position, kind: ErrorKind) -> Self {
        ReadError {
            file: file.to_path_buf(),
            position,
            kind,
        }
    }

    /// An error about the file as a whole.
    pub fn file(file: &Path, kind: ErrorKind) -> Self {
        Self::new(file, Position::File, kind)
    }

    /// A structural problem at byte `byte`.
    pub fn corrupt(file: &Path, byte: u64, what: impl Into<String>) -> Self {
        Self::new(file, Position::byte(byte), ErrorKind::Corrupt(what.into()))
    }

    /// An I/O failure (`byte`: where the read was, if known).
    pub fn io(file: &Path, byte: Option<u64>, err: std::io::Error) -> Self {
        let position = byte.map(Position::byte).unwrap_or_default();
        Self::new(file, position, ErrorKind::Io(err))
    }

    /// The file as messages name it: its path, or `<stdin>` for `-`.
    pub fn file_label(&self) -> String {
        file_label(&self.file)
    }
}

/// A path as messages name it: the path, or `<stdin>` for `-`.
pub fn file_label(path: &Path) -> String {
    if path == Path::new("-") {
        "<stdin>".to_string()
    } else {
        path.display().to_string()
    }
}

impl ReadError {
    /// The one-line message `file: position: what`, with options named by `words`.
    pub fn message(&self, words: &dyn OptionWords) -> String {
        let file = self.file_label();
        let what = self.kind.message(words);
        match &self.position {
            Position::File => format!("{file}: {what}"),
            // Text positions join the file with a colon, as compilers and editors do.
            Position::Text { .. } => format!("{file}:{}: {what}", self.position),
            Position::Binary { .. } => format!("{file}: {}: {what}", self.position),
        }
    }
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message(&Neutral))
    }
}

/// The message already holds the I/O error's text, so no source is chained (a chain would
/// print it twice).
impl std::error::Error for ReadError {}

/// The result of a read.
pub type Result<T, E = ReadError> = std::result::Result<T, E>;

/// [`ErrorKind::Misaligned`] in words.
fn misaligned(m: &Misalignment, words: &dyn OptionWords) -> String {
    format!(
        "channel '{}' starts {} s ({:.3} samples) after '{}': channels whose start times differ by more than a tenth of a sample are not combined sample by sample ({} {} to align them by time)",
        m.channel,
        m.offset_s,
        m.offset_samples,
        m.reference,
        words.verb(),
        words.with_value(ReadOption::StartTimes, &"align")
    )
}

/// [`ErrorKind::TimeStep`] in words.
fn time_step(step: f64, mean: f64, so_far: bool, words: &dyn OptionWords) -> String {
    format!(
        "time step {step} s differs from the mean step{} {mean} s by {:.1} % (sampling must be uniform; resample, or {} {} to ignore the time column)",
        if so_far { " so far" } else { "" },
        100.0 * (step - mean).abs() / mean,
        words.verb(),
        words.option(ReadOption::Fs)
    )
}

/// [`ErrorKind::MixedRates`] in words.
fn mixed_rates(rates: &[(String, f64)], words: &dyn OptionWords) -> String {
    let listed: Vec<String> = rates
        .iter()
        .map(|(name, rate)| format!("{name} {rate} Hz"))
        .collect();
    format!(
        "the channels used have different sampling rates ({}): {} to bring them to one",
        listed.join(", "),
        words.give(ReadOption::Resample)
    )
}

/// [`ErrorKind::PartialFrame`] in words.
fn partial_frame(
    channels: u32,
    width: u32,
    frames: u64,
    over: u64,
    known_size: bool,
    words: &dyn OptionWords,
) -> String {
    let wrong = format!(
        "wrong {} or {}?",
        words.option(ReadOption::Channels),
        words.option(ReadOption::Format)
    );
    let frame = u64::from(channels) * u64::from(width);
    match known_size {
        true => format!(
            "{} bytes is not a whole number of frames of {channels} channels × {width} bytes ({frames} frames and {over} bytes over): {wrong}",
            frames * frame + over
        ),
        false => format!(
            "the data ends inside frame {frames} ({over} of its {frame} bytes): not a whole number of frames of {channels} channels × {width} bytes: {wrong}"
        ),
    }
}

/// [`ErrorKind::NameCount`] in words (the file's columns listed where known).
fn name_count(given: u32, found: u32, columns: &[String], words: &dyn OptionWords) -> String {
    if columns.is_empty() {
        format!(
            "{} gives {given} names but the file has {found} channels",
            words.option(ReadOption::Names)
        )
    } else {
        format!(
            "{} gives {given} names but the file has {found} columns ({})",
            words.option(ReadOption::Names),
            columns.join(", ")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_file_and_position() {
        let text = ReadError::new(
            Path::new("a.csv"),
            Position::Text {
                line: 7,
                column: Some(ChannelRef::new(2, "y")),
            },
            ErrorKind::NotANumber { text: "x1".into() },
        );
        assert_eq!(
            text.to_string(),
            "a.csv:7:3 (column 'y'): 'x1' is not a number"
        );
        let binary = ReadError::new(
            Path::new("r.tdms"),
            Position::Binary {
                byte: 4096,
                channel: Some(ChannelRef::new(0, "force")),
                sample: Some(12),
            },
            ErrorKind::NotFinite { value: f64::NAN },
        );
        assert_eq!(
            binary.to_string(),
            "r.tdms: sample 12 (byte 4096), channel 1 (force): value NaN is not finite (NaN and Inf are not data)"
        );
        let stdin = ReadError::file(Path::new("-"), ErrorKind::Empty);
        assert_eq!(stdin.to_string(), "<stdin>: the file holds no data");
    }
}

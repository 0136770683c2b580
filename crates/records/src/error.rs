//! Typed, positioned read errors.
//!
//! Every failure of a reader is a [`ReadError`]: the file, a [`Position`] inside it (line and
//! column for text; byte offset, channel and sample index for binary formats) and an
//! [`ErrorKind`] that carries the numbers. Its `Display` is the one-line message a user sees:
//! `file: position: what`.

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
    /// The file gives no sampling rate and none was given in the options.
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
    /// The content is not what the format allows (a header without names, a row with no
    /// data), described.
    Invalid(String),
    /// A text file delimited by `;` or tab whose numbers have both commas and points: which
    /// one is the decimal mark is not told.
    AmbiguousDecimal,
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ErrorKind::Io(err) => write!(f, "{err}"),
            ErrorKind::Empty => f.write_str("the file holds no data"),
            ErrorKind::BadMagic { format, expected } => {
                write!(f, "no {format} signature ({expected}) at the start of the file")
            }
            ErrorKind::Truncated { complete_samples } => write!(
                f,
                "the file ends inside a block (an interrupted recording?): {complete_samples} complete samples per channel precede it"
            ),
            ErrorKind::Corrupt(what) => write!(f, "corrupt: {what}"),
            ErrorKind::Unsupported(what) => write!(f, "not supported: {what}"),
            ErrorKind::NotFinite { value } => {
                write!(f, "value {value} is not finite (NaN and Inf are not data)")
            }
            ErrorKind::NotANumber { text } => write!(f, "'{text}' is not a number"),
            ErrorKind::Misaligned(m) => write!(
                f,
                "channel '{}' starts {} s ({:.3} samples) after '{}': channels whose start times differ by more than a tenth of a sample are not combined sample by sample",
                m.channel, m.offset_s, m.offset_samples, m.reference
            ),
            ErrorKind::Skipped { channel, reason } => {
                write!(f, "channel '{channel}' is skipped: {reason}")
            }
            ErrorKind::Ragged { fields, expected } => {
                write!(f, "{fields} fields, but the header has {expected}")
            }
            ErrorKind::NonUniform(what)
            | ErrorKind::NoRate(what)
            | ErrorKind::Channel(what)
            | ErrorKind::Option(what)
            | ErrorKind::Invalid(what) => f.write_str(what),
            ErrorKind::AmbiguousDecimal => f.write_str(
                "numbers with both commas and points: the decimal mark is ambiguous",
            ),
        }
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

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let file = self.file_label();
        match &self.position {
            Position::File => write!(f, "{file}: {}", self.kind),
            // Text positions join the file with a colon, as compilers and editors do.
            Position::Text { .. } => write!(f, "{file}:{}: {}", self.position, self.kind),
            Position::Binary { .. } => write!(f, "{file}: {}: {}", self.position, self.kind),
        }
    }
}

/// The message already holds the I/O error's text, so no source is chained (a chain would
/// print it twice).
impl std::error::Error for ReadError {}

/// The result of a read.
pub type Result<T, E = ReadError> = std::result::Result<T, E>;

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

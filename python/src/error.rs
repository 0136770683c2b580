//! Failures in the Python package's words, raised as the `miso` exception classes.
//!
//! The libraries' errors carry the facts (what, where, which option); here each becomes an
//! instance of the subclass of `miso.MisoError` for its kind, with the one-line message (the
//! command line's, with options named as keyword arguments: `pass fs=…`, not `give --fs HZ`)
//! and the position as attributes: `.path`, `.line`, `.column`, `.offset`, `.channel`,
//! `.sample` (`None` where unknown) and `.option` (the keyword to look at, if one).

use miso_pipeline::request::RequestError;
use miso_pipeline::PipelineError;
use miso_records::{ErrorKind, OptionWords, Position, ReadError, ReadOption};
use miso_spectral::SpectralError;
use pyo3::prelude::*;
use pyo3::{PyErr, Python};
use std::fmt::{self, Display};

/// The exception class a failure is raised as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    /// `miso.FormatError`: malformed, unsupported or not this format.
    Format,
    /// `miso.TruncatedError`: the file ends inside a block.
    Truncated,
    /// `miso.ChannelError`: an unknown, repeated or unusable channel.
    Channel,
    /// `miso.OptionError`: an option's value, or one missing.
    Option,
    /// `miso.DataError`: the samples themselves (not finite, too few).
    Data,
    /// `miso.FileError` (an `OSError`), or `miso.MissingFileError` (a
    /// `FileNotFoundError`) for a file that does not exist.
    File {
        /// The file does not exist.
        missing: bool,
    },
    /// `miso.InternalError`: a fault of miso itself (a caught panic).
    Internal,
}

/// What is known of a failure: the one-line message, its class and where it is.
#[derive(Debug, Clone)]
pub struct Failure {
    /// The message `file: position: what`.
    pub message: String,
    /// Which exception.
    pub class: Class,
    /// The file, if one.
    pub path: Option<String>,
    /// 1-based line of a text file.
    pub line: Option<u64>,
    /// 1-based column of a text file, or of the channel in a binary one.
    pub column: Option<u64>,
    /// Byte offset from the start of a binary file.
    pub offset: Option<u64>,
    /// The channel's (or column's) name.
    pub channel: Option<String>,
    /// 0-based sample index in the channel.
    pub sample: Option<u64>,
    /// The keyword argument to look at.
    pub option: Option<&'static str>,
}

/// A failure, boxed: a `Result` that may carry one stays the size of its value (the error
/// is made once per call, on the way out to Python; the success path moves the value
/// through every layer).
#[derive(Debug, Clone)]
pub struct Fail(Box<Failure>);

impl std::ops::Deref for Fail {
    type Target = Failure;
    fn deref(&self) -> &Failure {
        &self.0
    }
}

impl std::ops::DerefMut for Fail {
    fn deref_mut(&mut self) -> &mut Failure {
        &mut self.0
    }
}

pub type Res<T> = Result<T, Fail>;

impl Fail {
    /// A failure of `class` with `message` and nothing else known.
    pub fn new(class: Class, message: impl Into<String>) -> Self {
        Fail(Box::new(Failure {
            message: message.into(),
            class,
            path: None,
            line: None,
            column: None,
            offset: None,
            channel: None,
            sample: None,
            option: None,
        }))
    }

    /// This failure about `path`.
    pub fn at(mut self, path: impl Display) -> Self {
        self.path = Some(path.to_string());
        self
    }

    /// This failure about `path`, its message prefixed with `path: `.
    pub fn context_of(self, path: &str) -> Self {
        let message = format!("{path}: {}", self.message);
        self.at(path).reworded(message)
    }

    /// This failure with `option` as the keyword argument to look at.
    pub fn with_option(mut self, option: Option<&'static str>) -> Self {
        self.option = option;
        self
    }

    /// This failure about the channel (or column) `channel`.
    pub fn with_channel(mut self, channel: Option<String>) -> Self {
        self.channel = channel;
        self
    }

    /// This failure at the 1-based line `line` of a text.
    pub fn with_line(mut self, line: Option<u64>) -> Self {
        self.line = line;
        self
    }

    /// This failure at the 0-based sample `sample` of its channel.
    pub fn with_sample(mut self, sample: Option<u64>) -> Self {
        self.sample = sample;
        self
    }

    /// This failure with its message replaced by `message`.
    pub fn reworded(mut self, message: String) -> Self {
        self.message = message;
        self
    }
}

/// The reading options as keyword arguments: `fs=…`, `skip_rows=2`.
pub struct Keywords;

impl OptionWords for Keywords {
    fn option(&self, option: ReadOption) -> String {
        option.name().to_string()
    }
    fn with_value(&self, option: ReadOption, value: &dyn fmt::Display) -> String {
        format!("{}={value}", option.name())
    }
    fn placeholder(&self, option: ReadOption) -> Option<&'static str> {
        match option {
            ReadOption::Fs | ReadOption::Resample => Some("…"),
            ReadOption::Channels => Some("N"),
            ReadOption::Format => Some("'f32'|'f64'"),
            _ => None,
        }
    }
    fn verb(&self) -> &'static str {
        "pass"
    }
}

/// The class of a spectral error.
fn spectral_class(err: &SpectralError) -> Class {
    use SpectralError as S;
    match err {
        S::NotEnoughSamples { .. }
        | S::NonFinite { .. }
        | S::TooFewAverages { .. }
        | S::ChannelLength { .. }
        | S::PartialFrame { .. } => Class::Data,
        S::ChannelIndex { .. } | S::RepeatedChannel(_) | S::NoInputs | S::NoChannels => {
            Class::Channel
        }
        S::StateVersion { .. } | S::InvalidState(_) => Class::Format,
        _ => Class::Option,
    }
}

impl From<SpectralError> for Fail {
    fn from(err: SpectralError) -> Self {
        Fail::new(spectral_class(&err), err.to_string())
    }
}

/// The class of a reader's error.
fn read_class(kind: &ErrorKind) -> Class {
    use ErrorKind as K;
    match kind {
        K::Io(err) => Class::File {
            missing: err.kind() == std::io::ErrorKind::NotFound,
        },
        K::Truncated { .. } => Class::Truncated,
        K::NotFinite { .. } => Class::Data,
        K::Channel(_) => Class::Channel,
        K::Option(_)
        | K::NoRate(_)
        | K::TimeStep { .. }
        | K::NeedsChannels { .. }
        | K::RawExtension { .. }
        | K::TooSmall { .. }
        | K::TooManyChannels { .. }
        | K::NotPositive { .. }
        | K::NotApplicable { .. }
        | K::ChannelCount { .. }
        | K::NameCount { .. }
        | K::EmptyName { .. }
        | K::NameTwice { .. }
        | K::MixedRates { .. }
        | K::PartialFrame { .. }
        | K::AmbiguousDelimiter
        | K::EndsInSkippedRows { .. } => Class::Option,
        _ => Class::Format,
    }
}

impl From<ReadError> for Fail {
    fn from(err: ReadError) -> Self {
        let mut message = err.message(&Keywords);
        let class = read_class(&err.kind);
        if class == Class::Truncated {
            message.push_str(" (allow_truncated=True analyses them)");
        }
        let mut fail = Fail::new(class, message).at(err.file_label());
        fail.option = err.kind.option().map(ReadOption::name);
        match &err.position {
            Position::File => {}
            Position::Text { line, column } => {
                fail.line = Some(*line);
                if let Some(c) = column {
                    fail.column = Some(c.index as u64 + 1);
                    fail.channel = (!c.name.is_empty()).then(|| c.name.clone());
                }
            }
            Position::Binary {
                byte,
                channel,
                sample,
            } => {
                fail.offset = Some(*byte);
                fail.sample = *sample;
                if let Some(c) = channel {
                    fail.column = Some(c.index as u64 + 1);
                    fail.channel = Some(c.name.clone());
                }
            }
        }
        fail
    }
}

impl From<PipelineError> for Fail {
    fn from(err: PipelineError) -> Self {
        use PipelineError as P;
        match err {
            P::Read(read) => read.into(),
            P::Spectral { file, error } => {
                Fail::new(spectral_class(&error), format!("{file}: {error}")).at(file)
            }
            P::Chosen {
                file,
                default,
                lengths,
                error,
            } => {
                let inner = Fail::from(*error);
                let message = miso_pipeline::chosen_message(
                    &file,
                    default.as_deref(),
                    &lengths,
                    &inner.message,
                    "no inputs= given",
                );
                inner.reworded(message)
            }
            P::Plan(error) => Fail::new(
                Class::Option,
                format!("invalid spectral parameters: {error}"),
            ),
            P::InvalidRate(rate) => Fail::new(
                Class::Option,
                format!("fs must be a positive number of Hz, got {rate}"),
            )
            .with_option(Some("fs")),
            P::RateDisagrees {
                file,
                given,
                measured,
                what,
            } => Fail::new(
                Class::Option,
                format!("{file}: fs={given} Hz disagrees with {what} ({measured} Hz)"),
            )
            .at(file)
            .with_option(Some("fs")),
            P::ListedTwice { file, name } => Fail::new(
                Class::Channel,
                format!("{file}: column '{name}' is listed twice in columns="),
            )
            .at(file)
            .with_channel(Some(name.clone())),
            P::TimeColumn { ref file, ref name } | P::UsedTwice { ref file, ref name } => {
                Fail::new(Class::Channel, err.to_string())
                    .at(file)
                    .with_channel(Some(name.clone()))
            }
            P::NoDataColumn { ref file }
            | P::NoInputs { ref file }
            | P::NoColumns { ref file }
            | P::NoSuchPosition { ref file, .. } => {
                Fail::new(Class::Channel, err.to_string()).at(file)
            }
        }
    }
}

/// An analysis request's error in the package's words, as its subclass of `MisoError`.
pub fn request_error(err: RequestError) -> Fail {
    use RequestError as R;
    match err {
        R::Pipeline(error) => error.into(),
        R::Derive { source_name, error } => Fail::new(
                Class::Option,
                format!("{source_name}: derive: {}", error.message(&Keywords)),
            )
            .at(&source_name).with_option(Some("derive")),
        R::DerivedFromState { file } => Fail::new(
                Class::Option,
                format!("{file}: a state holds finished Welch sums: derived channels must be given when the files are accumulated"),
            )
            .at(&file).with_option(Some("derive")),
        R::CorruptState { ref file, .. } => Fail::new(Class::Format, err.to_string()).at(file),
        R::StateIo { ref file, ref error } => Fail::new(
            Class::File {
                missing: error.kind() == std::io::ErrorKind::NotFound,
            },
            err.to_string(),
        )
        .at(file),
        R::StateSettings { file, differs } => {
            let option = differs.first().map(|d| d.setting);
            let differs: Vec<String> = differs
                .iter()
                .map(|d| format!("{}={} (the state's is {})", d.setting, d.given, d.state))
                .collect();
            Fail::new(
                    Class::Option,
                    format!(
                        "{file}: the state's Welch sums were made with other settings: {}; leave these options out",
                        differs.join(", ")
                    ),
                )
                .at(&file).with_option(option)
        }
        R::ColumnLength {
            ref source_name,
            ref name,
            ..
        } => Fail::new(Class::Data, err.to_string()).at(source_name).with_channel(Some(name.clone())),
        R::NotFinite {
            ref source_name,
            ref name,
            row,
            ..
        } => Fail::new(Class::Data, err.to_string()).at(source_name).with_channel(Some(name.clone())).with_line(Some(row as u64)).with_sample(Some(row as u64)),
        R::Spectral { file, error } => {
            Fail::new(spectral_class(&error), format!("{file}: {error}")).at(file)
        }
        R::Level(error) => Fail::new(Class::Option, format!("level: {error}")).with_option(Some("level")),
        R::NamesCount {
            file,
            given,
            chosen,
        } => Fail::new(
                Class::Option,
                format!("{file}: names gives {given} names for {chosen} chosen channels: give one name per chosen channel, or per channel of the file"),
            )
            .at(&file).with_option(Some("names")),
        R::NamedTwice { ref file, ref name } => Fail::new(Class::Channel, format!("{file}: two chosen channels are named '{name}' (see names=, rename=)"))
            .at(file).with_channel(Some(name.clone())),
    }
}

/// The class object of `class`, from `miso._miso`.
fn class_object<'py>(py: Python<'py>, class: Class) -> PyResult<Bound<'py, PyAny>> {
    let name = match class {
        Class::Format => "FormatError",
        Class::Truncated => "TruncatedError",
        Class::Channel => "ChannelError",
        Class::Option => "OptionError",
        Class::Data => "DataError",
        Class::File { missing: false } => "FileError",
        Class::File { missing: true } => "MissingFileError",
        Class::Internal => "InternalError",
    };
    py.import("miso._miso")?.getattr(name)
}

impl From<Fail> for PyErr {
    fn from(fail: Fail) -> PyErr {
        Python::attach(|py| {
            let make = || -> PyResult<PyErr> {
                let message = fail.message.replace('\n', " ");
                let value = class_object(py, fail.class)?.call1((message,))?;
                value.setattr("path", &fail.path)?;
                value.setattr("line", fail.line)?;
                value.setattr("column", fail.column)?;
                value.setattr("offset", fail.offset)?;
                value.setattr("channel", &fail.channel)?;
                value.setattr("sample", fail.sample)?;
                value.setattr("option", fail.option)?;
                Ok(PyErr::from_value(value))
            };
            make().unwrap_or_else(|err| err)
        })
    }
}

/// A failure about an option's value, with this message.
pub fn fail(message: impl Into<String>) -> Fail {
    Fail::new(Class::Option, message)
}

/// `context: cause`, as anyhow's alternate form joins a context chain.
pub trait Context<T> {
    fn context(self, context: impl Display) -> Res<T>;
}

impl<T, E: Into<Fail>> Context<T> for Result<T, E> {
    fn context(self, context: impl Display) -> Res<T> {
        self.map_err(|err| {
            let fail = err.into();
            let message = format!("{context}: {}", fail.message);
            fail.reworded(message)
        })
    }
}

/// Run `work` with the interpreter detached, turning a panic into a failure.
pub fn detached<T: Send>(py: Python<'_>, work: impl FnOnce() -> Res<T> + Send) -> Res<T> {
    py.detach(|| guarded(work))
}

/// Run `work`, turning a panic into a failure.
pub fn guarded<T>(work: impl FnOnce() -> Res<T>) -> Res<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)) {
        Ok(result) => result,
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(Fail::new(
                Class::Internal,
                format!("internal error: {what}"),
            ))
        }
    }
}

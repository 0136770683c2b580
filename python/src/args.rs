//! The Welch and reading options, as the Python package hands them over (dicts with every
//! key), turned into the crates' plans and option structs as the command line does.

use crate::error::{fail, Context, Res};
use miso_pipeline::request::{Data, WelchRequest};
use miso_records::{Format, OpenOptions, ReadOptions};
use miso_spectral::{Detrend, NonFinite, Scaling, Welch, WelchConfig, Window};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

/// Welch options: `--nperseg`, `--overlap`/`--noverlap`, `--nfft`, `--window`,
/// `--symmetric-window`, `--detrend`, `--scaling`.
#[derive(Debug, Clone, FromPyObject)]
#[pyo3(from_item_all)]
pub struct WelchArgs {
    pub nperseg: usize,
    /// Fraction of nperseg; `None` (and no `noverlap`) is half a segment.
    pub overlap: Option<f64>,
    pub noverlap: Option<usize>,
    pub nfft: Option<usize>,
    pub window: String,
    pub symmetric_window: bool,
    pub detrend: String,
    pub scaling: String,
    /// `"error"` or `"drop-segments"`.
    pub non_finite: String,
}

fn choice<T: Copy>(what: &str, text: &str, values: &[(&str, T)]) -> Res<T> {
    let lower = text.trim().to_ascii_lowercase();
    match values.iter().find(|(name, _)| *name == lower) {
        Some((_, value)) => Ok(*value),
        None => {
            let names: Vec<&str> = values.iter().map(|(name, _)| *name).collect();
            Err(fail(format!(
                "invalid value '{text}' for '--{what}' [possible values: {}]",
                names.join(", ")
            )))
        }
    }
}

impl WelchArgs {
    /// The plan for sampling rate `fs`, with the command line's messages.
    pub fn plan(&self, fs: f64) -> Res<Welch> {
        self.config()?
            .sample_rate(fs)
            .build()
            .context("invalid spectral parameters")
    }

    /// The library's configuration (at 1 Hz until the rate is known), as the analysis
    /// request makes it.
    pub fn config(&self) -> Res<WelchConfig> {
        Ok(self.request(None)?.config())
    }
}

/// Reading options: the command line's input-format flags and `--fs`.
#[derive(Debug, Clone, FromPyObject)]
#[pyo3(from_item_all)]
pub struct ReadArgs {
    pub fs: Option<f64>,
    pub format: Option<String>,
    pub channels: Option<usize>,
    pub names: Option<Vec<String>>,
    pub delimiter: Option<String>,
    pub skip_rows: Option<usize>,
    pub header_rows: Option<usize>,
    pub comment: Option<String>,
    pub decimal: Option<String>,
    pub resample: Option<f64>,
    pub allow_truncated: bool,
}

/// `--delimiter`, `--comment` or `--decimal` parsed as the command line parses it, with its message.
fn parsed(flag: &str, text: &str, parse: fn(&str) -> Result<u8, String>) -> Res<u8> {
    parse(text).map_err(|why| fail(format!("invalid value '{text}' for '--{flag}': {why}")))
}

impl ReadArgs {
    /// `--fs`, refused unless positive (the command line's check, before any reading).
    pub fn checked_fs(&self) -> Res<Option<f64>> {
        miso_pipeline::check_given_rate(self.fs)?;
        Ok(self.fs)
    }

    /// The reader library's options.
    pub fn open_options(&self) -> Res<OpenOptions> {
        let format = match &self.format {
            None => None,
            Some(name) => {
                let lower = name.trim().to_ascii_lowercase();
                match Format::ALL.iter().find(|f| f.name() == lower) {
                    Some(format) => Some(*format),
                    None => {
                        let names: Vec<&str> = Format::ALL.iter().map(|f| f.name()).collect();
                        return Err(fail(format!(
                            "invalid value '{name}' for '--format <FORMAT>' [possible values: {}]",
                            names.join(", ")
                        )));
                    }
                }
            }
        };
        Ok(OpenOptions {
            format,
            channels: self.channels,
            names: self.names.clone(),
            delimiter: self
                .delimiter
                .as_deref()
                .map(|d| parsed("delimiter <D>", d, miso_records::parse_delimiter))
                .transpose()?,
            skip_rows: self.skip_rows,
            header_rows: self.header_rows,
            comment: self
                .comment
                .as_deref()
                .map(|c| parsed("comment <CHAR>", c, miso_records::parse_comment))
                .transpose()?,
            decimal: self
                .decimal
                .as_deref()
                .map(|d| parsed("decimal <MARK>", d, miso_records::parse_decimal))
                .transpose()?,
            read: ReadOptions {
                fs: self.fs,
                allow_truncated: self.allow_truncated,
                allow_non_finite: false,
            },
            resample: self.resample,
            start_times: miso_records::StartTimes::Align,
            // Read, not mapped: a mapped file truncated by another process would raise
            // SIGBUS in the interpreter, which a library must not take over.
            memory_map: false,
        })
    }
}

impl WelchArgs {
    /// The settings of an analysis request at the given rate `fs`; the segment length and
    /// window left at their defaults are `None`, so that a state file's own stand.
    pub fn request(&self, fs: Option<f64>) -> Res<WelchRequest> {
        let window: Window = self.window.parse().context("--window")?;
        Ok(WelchRequest {
            fs,
            nperseg: Some(self.nperseg).filter(|&n| n != miso_pipeline::request::DEFAULT_NPERSEG),
            overlap: self.overlap,
            noverlap: self.noverlap,
            nfft: self.nfft,
            window: Some(window).filter(|w| *w != Window::Hann),
            symmetric_window: self.symmetric_window,
            detrend: Some(choice(
                "detrend",
                &self.detrend,
                &[
                    ("none", Detrend::None),
                    ("constant", Detrend::Constant),
                    ("linear", Detrend::Linear),
                ],
            )?),
            scaling: Some(choice(
                "scaling",
                &self.scaling,
                &[
                    ("density", Scaling::Density),
                    ("spectrum", Scaling::Spectrum),
                ],
            )?),
            non_finite: choice(
                "non_finite",
                &self.non_finite,
                &[
                    ("error", NonFinite::Error),
                    ("drop-segments", NonFinite::DropSegments),
                ],
            )?,
        })
    }
}

/// Derived channels given as `(name, expression)` pairs, as `NAME=EXPR` definitions (the
/// name quoted where it cannot be written bare); an empty name passes the expression on as
/// a whole definition.
pub fn definitions(derive: &[(String, String)]) -> Vec<String> {
    derive
        .iter()
        .map(|(name, expression)| match name.is_empty() {
            true => expression.clone(),
            false => miso_records::derive::definition(name, expression),
        })
        .collect()
}

/// A file from Python: a path (`str`, `os.PathLike`), or `(name, bytes)`, a file's bytes in
/// memory (what a binary file object, `io.BytesIO` or `open(…, "rb")`, reads), named `name`
/// in errors and told by its extension where no format is given.
pub struct FileArg(pub Data);

impl<'a, 'py> FromPyObject<'a, 'py> for FileArg {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        if let Ok((name, bytes)) = obj.extract::<(std::path::PathBuf, Bound<'py, PyBytes>)>() {
            let bytes = bytes.as_bytes().into();
            return Ok(FileArg(Data::Bytes { name, bytes }));
        }
        Ok(FileArg(Data::Path(obj.extract()?)))
    }
}

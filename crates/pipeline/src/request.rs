//! One analysis request and its result: what `spectral coherence`, `spectral spectra`,
//! `spectral accumulate` and the Python package (`miso.coherence`, …) ask, handled once.
//!
//! A front end maps its own syntax (flags, keyword arguments) onto an [`AnalysisRequest`]:
//!
//! - the **data** ([`Data`]): a path to a recording in any format the reader library opens,
//!   or to a state file of `spectral accumulate` (recognised by its signature), or columns
//!   already in memory ([`Table`]: names, samples, an optional time column);
//! - the **channels** ([`Choice`]): the inputs and outputs of a coherence analysis, or the
//!   columns of a spectra table; by default every data channel (the last one as the output),
//!   see [`crate::coherence_channels`] and [`crate::spectra_columns`];
//! - the **derived channels** (`NAME=EXPR`, see [`miso_records::derive`]), computed while the
//!   record streams and usable as any channel;
//! - the **Welch settings** ([`WelchRequest`]) and the sampling rate, if given;
//! - **names** for the chosen channels, and renamings `OLD=NEW` of them.
//!
//! [`AnalysisRequest::estimate`] opens the data, chooses the channels, streams them through
//! the Welch plan and returns an [`Estimate`] (the sums, still open for merging);
//! [`Estimate::finish`] averages them into a [`Finished`] spectral matrix, and
//! [`Finished::coherence`] conditions each output on the inputs at a confidence
//! level ([`OutputCoherence`]). The CSV table, the JSON document, the summary text and the
//! Python objects are all rendered from these types; the summary band is a [`Band`].
//!
//! ```
//! use miso_pipeline::request::{AnalysisRequest, Choice, Data, Table, WelchRequest};
//! // Two channels at 100 Hz: y is x delayed by one sample, so y is coherent with x.
//! let x: Vec<f64> = (0..2048).map(|n| ((n * 7919) % 1000) as f64 / 1000.0 - 0.5).collect();
//! let y: Vec<f64> = std::iter::once(0.0).chain(x[..2047].iter().copied()).collect();
//! let table = std::sync::Arc::new(Table::new("<memory>", vec!["x".into(), "y".into()], vec![x, y]));
//! let request = AnalysisRequest {
//!     choice: Choice::Coherence { inputs: None, outputs: None },
//!     welch: WelchRequest { fs: Some(100.0), nperseg: Some(256), ..WelchRequest::default() },
//!     ..AnalysisRequest::new(Data::Columns(table))
//! };
//! let finished = request.estimate().unwrap().finish().unwrap();
//! assert_eq!(finished.names(), ["x", "y"]);
//! let outputs = finished.coherence(0.95).unwrap();
//! assert_eq!(outputs[0].output_name, "y");
//! assert!(outputs[0].miso.ordinary[0][10] > 0.99);
//! ```

use crate::defaults::DefaultChoice;
use crate::table::{table_rate, table_source, TableError};
use crate::{PipelineError, Selected};
use miso_records::{OpenOptions, ReadError, RecordInfo, RecordSource, Source};
use miso_spectral::state_file::StateFile;
use miso_spectral::stats::Reliability;
use miso_spectral::{
    Detrend, Miso, NonFinite, Scaling, SpectralError, SpectralMatrix, Symmetry, WelchAccumulator,
    WelchConfig, Window,
};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Where the samples come from.
#[derive(Debug, Clone)]
pub enum Data {
    /// A recording in any format the reader library opens (`-` is CSV on standard input),
    /// or a state file of `spectral accumulate`, told apart by its first bytes.
    Path(PathBuf),
    /// A file's bytes in memory, what [`Data::Path`] reads from a path: a recording in any
    /// format, or a state file. `name` names it in errors and, where the open options give
    /// no format, tells the format by its extension, as a path's does.
    Bytes {
        /// The file's name.
        name: PathBuf,
        /// Its contents.
        bytes: Arc<[u8]>,
    },
    /// Columns already in memory.
    Columns(Arc<Table>),
}

impl Data {
    /// The file's path or name; `None` for columns.
    pub fn file_name(&self) -> Option<&Path> {
        match self {
            Data::Path(path) => Some(path),
            Data::Bytes { name, .. } => Some(name),
            Data::Columns(_) => None,
        }
    }

    /// The file of a path ([`miso_records::open`]) or of bytes ([`miso_records::read`], the
    /// same reader) opened as `options` say; `None` for columns.
    pub fn open_file(
        &self,
        options: &OpenOptions,
    ) -> Option<miso_records::Result<Box<dyn RecordSource>>> {
        match self {
            Data::Path(path) => Some(miso_records::open(path, options)),
            Data::Bytes { name, bytes } => Some(miso_records::read(
                name,
                std::io::Cursor::new(Arc::clone(bytes)),
                options,
            )),
            Data::Columns(_) => None,
        }
    }

    /// Whether the data is standard input (`-`), read once from its start: nothing can be
    /// read from it twice.
    fn is_stdin(&self) -> bool {
        matches!(self, Data::Path(path) if Source::new(path).is_stdin())
    }
}

pub use crate::table::{SharedFrames, Table, TableSamples};

/// Which channels are analysed. Keys are names or 1-based indices (see
/// [`miso_records::resolve_column`]).
#[derive(Debug, Clone)]
pub enum Choice {
    /// Columns of a spectra table (every data column when `None`).
    Spectra {
        /// The columns, in table order.
        columns: Option<Vec<String>>,
    },
    /// Inputs in conditioning order (every data column but the outputs when `None`), then
    /// one or more outputs (the last data column when `None`).
    Coherence {
        /// The inputs.
        inputs: Option<Vec<String>>,
        /// The outputs.
        outputs: Option<Vec<String>>,
    },
}

/// The Welch settings as a user gives them: `None` is the default (and, for a state file,
/// the state's own setting).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WelchRequest {
    /// The sampling rate, Hz; without it the record must tell its own.
    pub fs: Option<f64>,
    /// Segment length in samples [default: 4096].
    pub nperseg: Option<usize>,
    /// Overlap as a fraction of `nperseg` (`noverlap = floor(F·nperseg)`) [default: half].
    pub overlap: Option<f64>,
    /// Overlap in samples (instead of `overlap`).
    pub noverlap: Option<usize>,
    /// FFT length [default: `nperseg`].
    pub nfft: Option<usize>,
    /// The window [default: Hann].
    pub window: Option<Window>,
    /// The symmetric window instead of the periodic one.
    pub symmetric_window: bool,
    /// Trend removed from each segment [default: constant].
    pub detrend: Option<Detrend>,
    /// Density or spectrum [default: density].
    pub scaling: Option<Scaling>,
    /// What a non-finite sample does [default: refused].
    pub non_finite: NonFinite,
}

/// The segment length when none is given.
pub const DEFAULT_NPERSEG: usize = 4096;

impl WelchRequest {
    /// The library's configuration (at `fs`, or 1 Hz until the record's rate is known).
    pub fn config(&self) -> WelchConfig {
        let mut config = WelchConfig::new(
            self.fs.unwrap_or(1.0),
            self.nperseg.unwrap_or(DEFAULT_NPERSEG),
        )
        .window(self.window.unwrap_or(Window::Hann))
        .symmetry(if self.symmetric_window {
            Symmetry::Symmetric
        } else {
            Symmetry::Periodic
        })
        .detrend(self.detrend.unwrap_or(Detrend::Constant))
        .scaling(self.scaling.unwrap_or(Scaling::Density))
        .non_finite(self.non_finite);
        config = match (self.noverlap, self.overlap) {
            (Some(noverlap), _) => config.noverlap(noverlap),
            (None, Some(fraction)) => config.overlap_fraction(fraction),
            (None, None) => config,
        };
        if let Some(nfft) = self.nfft {
            config = config.nfft(nfft);
        }
        config
    }
}

/// A Welch setting given with a state file that differs from the state's.
#[derive(Debug, Clone, PartialEq)]
pub struct SettingDiffers {
    /// Which setting (`nperseg`, `window`, `nfft`, `noverlap`, `fs`).
    pub setting: &'static str,
    /// The value given.
    pub given: String,
    /// The state's value.
    pub state: String,
}

/// Why a request could not be answered, beyond the pipeline's own errors. Each variant
/// carries the facts; the front ends word them.
#[derive(Debug, thiserror::Error)]
pub enum RequestError {
    /// Opening, choosing, streaming.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// A derived channel's definition does not parse or names no channel.
    #[error("{source_name}: {error}")]
    Derive {
        /// The record.
        source_name: String,
        /// The definition's error.
        error: miso_records::derive::DeriveError,
    },
    /// Derived channels asked of a state file, whose sums are finished.
    #[error("{file}: a state holds finished Welch sums: derived channels must be given when it is accumulated")]
    DerivedFromState {
        /// The state file.
        file: String,
    },
    /// A state file that cannot be read or decoded.
    #[error("{file}: corrupt state: {error}")]
    CorruptState {
        /// The state file.
        file: String,
        /// What the decoder said.
        error: SpectralError,
    },
    /// A state file that cannot be read at all.
    #[error("{file}: cannot read: {error}")]
    StateIo {
        /// The state file.
        file: String,
        /// The system's error.
        error: std::io::Error,
    },
    /// Welch settings that would have changed a state's sums.
    #[error("{file}: the state's Welch sums were made with other settings: {}", differs.iter().map(|d| format!("{} {} (the state's is {})", d.setting, d.given, d.state)).collect::<Vec<_>>().join(", "))]
    StateSettings {
        /// The state file.
        file: String,
        /// Each setting that differs.
        differs: Vec<SettingDiffers>,
    },
    /// In-memory columns of different lengths.
    #[error("{source_name}: column '{name}' has {rows} rows, the others {expected}")]
    ColumnLength {
        /// The data.
        source_name: String,
        /// The column.
        name: String,
        /// Its rows.
        rows: usize,
        /// The first column's rows.
        expected: usize,
    },
    /// A non-finite sample in memory.
    #[error("{source_name}: column '{name}', row {row}: value {value} is not finite (NaN and Inf are not data)")]
    NotFinite {
        /// The data.
        source_name: String,
        /// The column.
        name: String,
        /// 0-based row.
        row: usize,
        /// The value.
        value: f64,
    },
    /// The estimator refused the finished sums (too few segments, a bad level).
    #[error("{file}: {error}")]
    Spectral {
        /// The record.
        file: String,
        /// What the estimator said.
        error: SpectralError,
    },
    /// A confidence level outside (0, 1).
    #[error("{0}")]
    Level(SpectralError),
    /// Names for the channels that are neither one per channel of the file nor one per
    /// chosen channel.
    #[error(
        "{file}: {given} names given for {chosen} chosen channels (and not one per channel of the file)"
    )]
    NamesCount {
        /// The record.
        file: String,
        /// The names given.
        given: usize,
        /// The channels chosen.
        chosen: usize,
    },
    /// Two chosen channels under one name after renaming.
    #[error("{file}: two chosen channels are named '{name}'")]
    NamedTwice {
        /// The record.
        file: String,
        /// The name.
        name: String,
    },
}

impl From<TableError> for RequestError {
    fn from(error: TableError) -> Self {
        match error {
            TableError::Read(error) => error.into(),
            TableError::ColumnLength {
                source_name,
                name,
                rows,
                expected,
            } => RequestError::ColumnLength {
                source_name,
                name,
                rows,
                expected,
            },
            TableError::NotFinite {
                source_name,
                name,
                row,
                value,
            } => RequestError::NotFinite {
                source_name,
                name,
                row,
                value,
            },
        }
    }
}

impl From<ReadError> for RequestError {
    fn from(error: ReadError) -> Self {
        RequestError::Pipeline(PipelineError::Read(error))
    }
}

/// What a request returns.
pub type Result<T, E = RequestError> = std::result::Result<T, E>;

/// One analysis, as a front end asks it.
#[derive(Debug, Clone)]
pub struct AnalysisRequest {
    /// The samples.
    pub data: Data,
    /// How a path is read (format, names, CSV layout, resampling, truncation); its
    /// `read.fs` is set from [`WelchRequest::fs`].
    pub open: OpenOptions,
    /// Derived channels, `NAME=EXPR`, in order.
    pub derive: Vec<String>,
    /// The channels analysed.
    pub choice: Choice,
    /// The Welch settings.
    pub welch: WelchRequest,
    /// Names for the channels: as many as the file has (they replace its names, as
    /// [`OpenOptions::names`]), or, with channels chosen by key, as many as are chosen
    /// (they name those, in order).
    pub names: Option<Vec<String>>,
    /// `(old, new)`: chosen channels renamed after the choice. An old name that is not
    /// chosen is left out of [`Estimate::renamed`].
    pub rename: Vec<(String, String)>,
}

impl AnalysisRequest {
    /// A spectra request of every data column of `data` with the default settings.
    pub fn new(data: Data) -> Self {
        AnalysisRequest {
            data,
            open: OpenOptions::default(),
            derive: Vec::new(),
            choice: Choice::Spectra { columns: None },
            welch: WelchRequest::default(),
            names: None,
            rename: Vec::new(),
        }
    }

    /// Whether the request names its channels by key (rather than taking the defaults).
    fn keyed(&self) -> bool {
        match &self.choice {
            Choice::Spectra { columns } => columns.is_some(),
            Choice::Coherence { inputs, outputs } => inputs.is_some() || outputs.is_some(),
        }
    }

    /// [`names`](Self::names) and [`rename`](Self::rename) applied to the chosen channels
    /// of `estimate` (`given`: whether the names went to the reader already).
    fn name_chosen(&self, mut estimate: Estimate, given: bool) -> Result<Estimate> {
        if let (Some(names), false) = (&self.names, given) {
            if names.len() != estimate.channels.len() {
                return Err(RequestError::NamesCount {
                    file: estimate.record.source.to_string(),
                    given: names.len(),
                    chosen: estimate.channels.len(),
                });
            }
            for (&c, name) in estimate.channels.iter().zip(names) {
                estimate.record.names[c] = name.clone();
            }
        }
        for (old, new) in &self.rename {
            let chosen = estimate
                .channels
                .iter()
                .copied()
                .find(|&c| estimate.record.names[c] == *old);
            if let Some(c) = chosen {
                estimate.record.names[c] = new.clone();
                estimate.renamed.push(old.clone());
            }
        }
        let names = estimate.names();
        for (position, name) in names.iter().enumerate() {
            if names[..position].contains(name) {
                return Err(RequestError::NamedTwice {
                    file: estimate.record.source.to_string(),
                    name: name.to_string(),
                });
            }
        }
        Ok(estimate)
    }

    /// Open the data, choose the channels and stream them through the Welch plan.
    ///
    /// A path that holds a state of `spectral accumulate` gives that state's sums (its
    /// settings: any setting given must be the state's); a recording or a table is streamed
    /// in constant memory beyond the table itself, with the rate rules of [`crate::stream`].
    pub fn estimate(&self) -> Result<Estimate> {
        let state = match &self.data {
            Data::Path(path) => read_state(path)?.map(|state| (path.as_path(), state)),
            Data::Bytes { name, bytes } => {
                state_in_bytes(name, bytes)?.map(|state| (name.as_path(), state))
            }
            Data::Columns(_) => None,
        };
        if let Some((path, state)) = state {
            let estimate = self.state_estimate(path, state)?;
            return self.name_chosen(estimate, false);
        }
        let (mut record, given) = self.open_named()?;
        let estimate = self.stream_estimate(&mut *record)?;
        self.name_chosen(estimate, given)
    }

    /// The record with [`names`](Self::names) given to the reader where they name every
    /// channel of the file, or where no channel is chosen by key (the reader then says
    /// what does not fit); whether they were. The file is opened once: where channels are
    /// chosen by key, the opened record tells whether the names fit it.
    fn open_named(&self) -> Result<(Box<dyn RecordSource>, bool)> {
        let Some(names) = &self.names else {
            return Ok((self.open_record(None)?, false));
        };
        match &self.data {
            Data::Path(_) | Data::Bytes { .. } if !self.keyed() || self.data.is_stdin() => {
                Ok((self.open_record(Some(names))?, true))
            }
            Data::Path(_) | Data::Bytes { .. } => {
                let (mut record, options) = self.open_plain(None)?;
                let whole = record.info().names.len() == names.len();
                if whole {
                    record.rename(names)?;
                }
                Ok((self.with_derived(record, options)?, whole))
            }
            Data::Columns(table) => {
                let whole = table.names.len() == names.len();
                Ok((self.open_record(whole.then_some(names))?, whole))
            }
        }
    }

    /// Stream the chosen channels of `record`.
    fn stream_estimate(&self, record: &mut dyn RecordSource) -> Result<Estimate> {
        let selected = self.stream(&mut *record)?;
        let Selected {
            columns: _,
            names,
            inputs,
            streamed,
            default,
        } = selected;
        let record = RecordInfo {
            names,
            ..streamed.record
        };
        let mut warnings = streamed.warnings;
        if let Some(left) = default.as_ref().and_then(DefaultChoice::left_out_text) {
            warnings.push(format!(
                "{}: left out of the default choice: {left}",
                record.source
            ));
        }
        Ok(Estimate {
            channels: (0..record.names.len()).collect(),
            record,
            inputs,
            accumulator: streamed.accumulator,
            warnings,
            derived: self.derive.clone(),
            renamed: Vec::new(),
            default,
        })
    }

    /// The record of a path or a table, with the derived channels; `names` replace the
    /// file's.
    pub fn open_record(&self, names: Option<&Vec<String>>) -> Result<Box<dyn RecordSource>> {
        let (record, options) = self.open_plain(names)?;
        self.with_derived(record, options)
    }

    /// The record of a path (with the options it was opened with) or a table, without the
    /// derived channels; `names` replace the file's.
    fn open_plain(
        &self,
        names: Option<&Vec<String>>,
    ) -> Result<(Box<dyn RecordSource>, Option<OpenOptions>)> {
        Ok(match &self.data {
            Data::Path(_) | Data::Bytes { .. } => {
                let mut options = self.open.clone();
                options.read.fs = self.welch.fs;
                // Non-finite samples reach the estimator only when it leaves them out.
                options.read.allow_non_finite = self.welch.non_finite == NonFinite::DropSegments;
                if self.names.is_some() {
                    options.names = names.cloned();
                }
                let record = self.open_file(&options)?;
                (record, Some(options))
            }
            Data::Columns(table) => {
                let mut source =
                    table_source(Arc::clone(table), self.welch.non_finite == NonFinite::Error)
                        .map_err(RequestError::from)?;
                if let Some(names) = names {
                    source.rename(names)?;
                }
                (Box::new(source), None)
            }
        })
    }

    /// The file of [`Data::Path`] or [`Data::Bytes`] opened with `options`.
    fn open_file(&self, options: &OpenOptions) -> Result<Box<dyn RecordSource>> {
        match self.data.open_file(options) {
            Some(record) => Ok(record?),
            None => unreachable!("columns are not a file"),
        }
    }

    /// `record` (opened with `options`, for a file) with the derived channels.
    fn with_derived(
        &self,
        mut record: Box<dyn RecordSource>,
        options: Option<OpenOptions>,
    ) -> Result<Box<dyn RecordSource>> {
        if self.derive.is_empty() {
            return Ok(record);
        }
        // Derived channels that differentiate or integrate need the rate before the first
        // row: the given one, the stated one, or a time column's, read in a first pass.
        let rate = match self
            .welch
            .fs
            .or_else(|| record.stated_rate().map(|(rate, _)| rate))
        {
            Some(rate) => Some(rate),
            None if record.time_column().is_some() => match (&self.data, options) {
                (Data::Path(_) | Data::Bytes { .. }, Some(options)) if !self.data.is_stdin() => {
                    // The time column is read through once for its rate, then the
                    // record read from its start (renamed as it was).
                    let names = record.info().names;
                    let rate = miso_records::time_column_rate(&mut *record)?;
                    drop(record);
                    let mut record = self.open_file(&options)?;
                    if record.info().names != names {
                        record.rename(&names)?;
                    }
                    return self.derived(record, rate);
                }
                (Data::Columns(table), _) => Some(table_rate(table)?),
                _ => None,
            },
            None => None,
        };
        self.derived(record, rate)
    }

    /// `record` with the derived channels at rate `fs`.
    fn derived(
        &self,
        record: Box<dyn RecordSource>,
        fs: Option<f64>,
    ) -> Result<Box<dyn RecordSource>> {
        let source_name = record.info().source.to_string();
        let derived = miso_records::derive::Derived::new(record, &self.derive, fs)
            .map_err(|error| RequestError::Derive { source_name, error })?;
        Ok(Box::new(derived))
    }

    /// The chosen channels of `record` streamed through the plan.
    fn stream(&self, record: &mut dyn RecordSource) -> Result<Selected> {
        let config = self.welch.config();
        let fs = self.welch.fs;
        let selected = match &self.choice {
            Choice::Spectra { columns } => {
                crate::stream_spectra(record, columns.as_deref(), &config, fs)?
            }
            Choice::Coherence { inputs, outputs } => {
                crate::stream_coherence(record, inputs.as_deref(), outputs.as_deref(), &config, fs)?
            }
        };
        Ok(selected)
    }

    /// The sums of a state file, with the channels chosen among its names.
    fn state_estimate(&self, path: &Path, file: StateFile) -> Result<Estimate> {
        let source = Source::new(path);
        let name = source.to_string();
        if !self.derive.is_empty() {
            return Err(RequestError::DerivedFromState { file: name });
        }
        let plan = file.state.plan().map_err(|error| RequestError::Spectral {
            file: name.clone(),
            error,
        })?;
        let differs = state_differs(&self.welch, plan.settings());
        if !differs.is_empty() {
            return Err(RequestError::StateSettings {
                file: name,
                differs,
            });
        }
        let rows = file.state.samples() as usize;
        let accumulator =
            file.state
                .into_accumulator()
                .map_err(|error| RequestError::Spectral {
                    file: name.clone(),
                    error,
                })?;
        let record = RecordInfo {
            source,
            names: file.names,
            rows,
        };
        let column = |key: &str| miso_records::resolve_column(&record.source, &record.names, key);
        let keyed = self.keyed();
        let (channels, inputs) = match &self.choice {
            Choice::Spectra { columns } => (
                crate::spectra_columns(&record, None, &column, columns.as_deref())?,
                0,
            ),
            Choice::Coherence { inputs, outputs } => {
                let (inputs, outputs) = crate::coherence_channels(
                    &record,
                    None,
                    &column,
                    inputs.as_deref(),
                    outputs.as_deref(),
                )?;
                let q = inputs.len();
                (inputs.into_iter().chain(outputs).collect(), q)
            }
        };
        let default = (!keyed).then(|| crate::defaults::DefaultChoice {
            channels: channels.iter().map(|&c| record.names[c].clone()).collect(),
            shape: Default::default(),
            left_out: Vec::new(),
        });
        Ok(Estimate {
            record,
            channels,
            inputs,
            accumulator,
            warnings: Vec::new(),
            derived: Vec::new(),
            renamed: Vec::new(),
            default,
        })
    }
}

/// The settings of `welch` given (not left to their defaults) that differ from a state's
/// `settings`; the rate to 0.1 %.
fn state_differs(
    welch: &WelchRequest,
    settings: &miso_spectral::WelchSettings,
) -> Vec<SettingDiffers> {
    let mut differs = Vec::new();
    let mut differ = |setting, given: String, state: String| {
        differs.push(SettingDiffers {
            setting,
            given,
            state,
        })
    };
    if let Some(n) = welch
        .nperseg
        .filter(|&n| n != DEFAULT_NPERSEG && n != settings.nperseg)
    {
        differ("nperseg", n.to_string(), settings.nperseg.to_string());
    }
    if let Some(window) = welch
        .window
        .as_ref()
        .filter(|&w| *w != Window::Hann && *w != settings.window_kind)
    {
        differ(
            "window",
            window.to_string(),
            settings.window_kind.to_string(),
        );
    }
    if let Some(nfft) = welch.nfft.filter(|&n| n != settings.nfft) {
        differ("nfft", nfft.to_string(), settings.nfft.to_string());
    }
    if let Some(noverlap) = welch.noverlap.filter(|&n| n != settings.noverlap) {
        differ(
            "noverlap",
            noverlap.to_string(),
            settings.noverlap.to_string(),
        );
    }
    if let Some(fs) = welch
        .fs
        .filter(|&fs| (fs - settings.fs).abs() > 1e-3 * settings.fs)
    {
        differ("fs", fs.to_string(), settings.fs.to_string());
    }
    differs
}

/// The state in `path`, if the file is one (it starts with the state signature); `None` for
/// anything else (a recording), for standard input and for a pipe.
pub fn read_state(path: &Path) -> Result<Option<StateFile>> {
    if path == Path::new("-") {
        return Ok(None);
    }
    // A state file is a regular file; the first bytes of a pipe, read to tell, would be
    // taken from the record.
    if !std::fs::metadata(path).is_ok_and(|m| m.is_file()) {
        return Ok(None);
    }
    let mut start = [0u8; 8];
    let Ok(mut file) = std::fs::File::open(path) else {
        return Ok(None);
    };
    if file.read_exact(&mut start).is_err() || !StateFile::is_state_file(&start) {
        return Ok(None);
    }
    let bytes = std::fs::read(path).map_err(|error| RequestError::StateIo {
        file: Source::new(path).to_string(),
        error,
    })?;
    Ok(Some(parse_state(path, &bytes)?))
}

/// The state file `bytes` hold, named `name` in errors; `None` where they are not one.
fn state_in_bytes(name: &Path, bytes: &[u8]) -> Result<Option<StateFile>> {
    if !bytes.get(..8).is_some_and(StateFile::is_state_file) {
        return Ok(None);
    }
    Ok(Some(parse_state(name, bytes)?))
}

/// The state file of `bytes`, which start with its signature, named `name` in errors.
fn parse_state(name: &Path, bytes: &[u8]) -> Result<StateFile> {
    StateFile::from_bytes(bytes).map_err(|error| RequestError::CorruptState {
        file: Source::new(name).to_string(),
        error,
    })
}

/// Welch sums of the chosen channels, still open (to merge with another record's).
pub struct Estimate {
    /// Source, the names of the accumulator's channels, and the rows read.
    pub record: RecordInfo,
    /// The chosen channels (accumulator channels), in order: for coherence the inputs,
    /// then the outputs. Every channel of a recording; a state's chosen ones.
    pub channels: Vec<usize>,
    /// How many of `channels` are inputs (0 for spectra).
    pub inputs: usize,
    /// The sums, labelled with the record's rate.
    pub accumulator: WelchAccumulator,
    /// What the reader wants the user to know (a truncated block dropped).
    pub warnings: Vec<String>,
    /// The derived channels, `NAME=EXPR`, as evaluated.
    pub derived: Vec<String>,
    /// The old names of [`AnalysisRequest::rename`] that named a chosen channel.
    pub renamed: Vec<String>,
    /// The default choice, where no channel was named: the channels taken and those left
    /// out (their length or rate differs), see [`crate::defaults`].
    pub default: Option<DefaultChoice>,
}

impl Estimate {
    /// The names of the chosen channels, in order.
    pub fn names(&self) -> Vec<&str> {
        self.channels
            .iter()
            .map(|&c| self.record.names[c].as_str())
            .collect()
    }

    /// Average the sums into the spectral matrix.
    pub fn finish(self) -> Result<Finished> {
        let file = self.record.source.to_string();
        let default = (self.inputs > 0).then_some(self.default.as_ref()).flatten();
        let matrix = self
            .accumulator
            .finish()
            .map_err(|error| chosen_spectral(file, error, default))?;
        Ok(Finished {
            record: self.record,
            channels: self.channels,
            inputs: self.inputs,
            matrix: Arc::new(matrix),
            warnings: self.warnings,
            derived: self.derived,
            default: self.default,
        })
    }
}

/// The averaged spectral matrix of an [`Estimate`].
pub struct Finished {
    /// Source, the names of the matrix's channels, and the rows read.
    pub record: RecordInfo,
    /// The chosen channels (matrix channels): inputs, then outputs.
    pub channels: Vec<usize>,
    /// How many of `channels` are inputs (0 for spectra).
    pub inputs: usize,
    /// The matrix, shared by the analyses of each output.
    pub matrix: Arc<SpectralMatrix>,
    /// What the reader wants the user to know.
    pub warnings: Vec<String>,
    /// The derived channels, `NAME=EXPR`.
    pub derived: Vec<String>,
    /// The default choice, where no channel was named (see [`Estimate::default`]).
    pub default: Option<DefaultChoice>,
}

/// The estimator's `error` about `file`: [`RequestError::Spectral`], or, with channels
/// chosen by `default`, the [`PipelineError::Chosen`] that names them.
fn chosen_spectral(
    file: String,
    error: SpectralError,
    default: Option<&DefaultChoice>,
) -> RequestError {
    match default {
        None => RequestError::Spectral { file, error },
        Some(choice) => RequestError::Pipeline(crate::chosen_error(
            PipelineError::Spectral { file, error },
            Some(choice),
            Vec::new(),
        )),
    }
}

/// The conditioning of one output on the inputs, with its statistics.
pub struct OutputCoherence {
    /// The output's name.
    pub output_name: String,
    /// Its matrix channel.
    pub output: usize,
    /// The inputs' names, in conditioning order.
    pub input_names: Vec<String>,
    /// Their matrix channels, in conditioning order.
    pub inputs: Vec<usize>,
    /// Ordinary, partial and multiple coherence, spectra, responses.
    pub miso: Miso,
    /// Confidence limits, significance levels and random errors.
    pub reliability: Reliability,
}

/// Refuse a confidence level outside (0, 1) before any work.
pub fn check_level(level: f64) -> Result<()> {
    if level > 0.0 && level < 1.0 {
        return Ok(());
    }
    Err(RequestError::Level(SpectralError::Probability {
        what: "confidence level",
        value: level,
    }))
}

impl Finished {
    /// The names of the chosen channels, in order.
    pub fn names(&self) -> Vec<&str> {
        self.channels
            .iter()
            .map(|&c| self.record.names[c].as_str())
            .collect()
    }

    /// The inputs' matrix channels, in the order given.
    pub fn input_channels(&self) -> &[usize] {
        &self.channels[..self.inputs]
    }

    /// The outputs' matrix channels.
    pub fn output_channels(&self) -> &[usize] {
        &self.channels[self.inputs..]
    }

    /// Each output conditioned on the inputs in the order given, at confidence `level`.
    pub fn coherence(&self, level: f64) -> Result<Vec<OutputCoherence>> {
        check_level(level)?;
        self.output_channels()
            .iter()
            .map(|&output| self.analyse(self.input_channels(), output, level))
            .collect()
    }

    /// `output` (a matrix channel) conditioned on `order` (matrix channels, conditioning
    /// order), at confidence `level`.
    pub fn analyse(&self, order: &[usize], output: usize, level: f64) -> Result<OutputCoherence> {
        let file = self.record.source.to_string();
        let default = (self.inputs > 0).then_some(self.default.as_ref()).flatten();
        let miso = Miso::analyse(&self.matrix, order, output)
            .map_err(|error| chosen_spectral(file, error, default))?;
        let reliability = Reliability::compute(&miso, self.matrix.settings(), level)
            .map_err(RequestError::Level)?;
        Ok(OutputCoherence {
            output_name: self.record.names[output].clone(),
            output,
            input_names: order
                .iter()
                .map(|&c| self.record.names[c].clone())
                .collect(),
            inputs: order.to_vec(),
            miso,
            reliability,
        })
    }
}

pub use crate::summary::{Band, BandError, BandReason};

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture(relative: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/data")
            .join(relative)
    }

    /// The request's matrix and the names of its channels, in Debug form (every f64 in its
    /// shortest round-trip text: equal text, equal bits), or the error's message.
    fn analysed(request: &AnalysisRequest) -> std::result::Result<String, String> {
        let finished = request
            .estimate()
            .and_then(Estimate::finish)
            .map_err(|e| e.to_string())?;
        Ok(format!("{:?} {:?}", finished.names(), finished.matrix))
    }

    fn from_bytes(request: &AnalysisRequest) -> AnalysisRequest {
        let Data::Path(path) = &request.data else {
            unreachable!("the requests here read a path")
        };
        AnalysisRequest {
            data: Data::Bytes {
                name: path.clone(),
                bytes: std::fs::read(path).unwrap().into(),
            },
            ..request.clone()
        }
    }

    /// The columns of `path`, read whole.
    fn columns_of(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
        let mut record = miso_records::open(path, &Default::default()).unwrap();
        let names = record.info().names;
        let mut columns = vec![Vec::new(); names.len()];
        while let Some(batch) = record.next_batch().unwrap() {
            for piece in batch {
                for (column, part) in columns.iter_mut().zip(&piece.columns) {
                    column.extend_from_slice(part);
                }
            }
        }
        (names, columns)
    }

    /// Columns in memory are fed to the estimator in place (no batches, no reading thread),
    /// in stretches that complete several panels each: the same bits as the same samples
    /// read from their file, and a time column checked as the file's is (its rate; a step
    /// that is off, reported at its row).
    #[test]
    fn a_table_is_analysed_as_the_file_of_its_samples() {
        let csv = fixture("rig/mat/rig.csv");
        let welch = WelchRequest {
            nperseg: Some(64),
            ..WelchRequest::default()
        };
        let request = |data| AnalysisRequest {
            choice: Choice::Coherence {
                inputs: None,
                outputs: Some(vec!["response_m".into()]),
            },
            welch: welch.clone(),
            ..AnalysisRequest::new(data)
        };
        let (names, mut columns) = columns_of(&csv);
        let table = |columns: &Vec<Vec<f64>>| {
            Data::Columns(Arc::new(Table::new(
                "<memory>",
                names.clone(),
                columns.clone(),
            )))
        };
        // 4096 rows: 127 segments of 64, three whole panels of 32 and a partial one.
        let file = analysed(&request(Data::Path(csv))).unwrap();
        assert_eq!(file, analysed(&request(table(&columns))).unwrap());
        columns[0][3000] += 0.5;
        let refused = analysed(&request(table(&columns))).unwrap_err();
        assert!(
            refused.contains("<memory>:3000:1 (column 'time_s')"),
            "{refused}"
        );
    }

    /// The rows of a C-ordered array (a table of frames, read in place) are analysed as the
    /// table of their columns: the same bits with the inputs chosen out of order, with a
    /// derived channel (which reads the frames in batches), and the same errors, for a bad
    /// time step and for a non-finite sample.
    #[test]
    fn a_table_of_frames_is_analysed_as_its_columns() {
        let csv = fixture("rig/mat/rig.csv");
        let (names, mut columns) = columns_of(&csv);
        let welch = WelchRequest {
            nperseg: Some(64),
            ..WelchRequest::default()
        };
        let request = |data, derive: &[&str]| AnalysisRequest {
            choice: Choice::Coherence {
                inputs: Some(vec![names[3].clone(), names[1].clone()]),
                outputs: Some(vec!["response_m".into()]),
            },
            derive: derive.iter().map(|d| d.to_string()).collect(),
            welch: welch.clone(),
            ..AnalysisRequest::new(data)
        };
        let tables = |columns: &Vec<Vec<f64>>| {
            let rows = columns[0].len();
            let frames: Vec<f64> = (0..rows)
                .flat_map(|r| columns.iter().map(move |c| c[r]))
                .collect();
            let shared = SharedFrames(Arc::new(frames));
            let of_frames = Table::of_frames("<memory>", names.clone(), shared, columns.len());
            assert_eq!(of_frames.time, Some(0));
            let of_columns = Table::new("<memory>", names.clone(), columns.clone());
            [of_columns, of_frames].map(|table| Data::Columns(Arc::new(table)))
        };
        for derive in [&[][..], &["v=diff(road_m)"][..]] {
            let [by_columns, by_frames] = tables(&columns);
            let expected = analysed(&request(by_columns, derive)).unwrap();
            assert_eq!(analysed(&request(by_frames, derive)).unwrap(), expected);
        }
        columns[0][3000] += 0.5;
        let [by_columns, by_frames] = tables(&columns);
        let refused = analysed(&request(by_frames, &[])).unwrap_err();
        assert_eq!(refused, analysed(&request(by_columns, &[])).unwrap_err());
        assert!(
            refused.contains("<memory>:3000:1 (column 'time_s')"),
            "{refused}"
        );
        columns[0][3000] -= 0.5;
        columns[3][2000] = f64::NAN;
        let [by_columns, by_frames] = tables(&columns);
        let refused = analysed(&request(by_frames, &[])).unwrap_err();
        assert_eq!(refused, analysed(&request(by_columns, &[])).unwrap_err());
        assert!(refused.contains("2000"), "{refused}");
    }

    #[test]
    fn a_file_in_memory_is_analysed_as_the_file_is() {
        let csv = fixture("rig/mat/rig.csv");
        let welch = WelchRequest {
            nperseg: Some(256),
            ..WelchRequest::default()
        };
        let coherence = AnalysisRequest {
            choice: Choice::Coherence {
                inputs: Some(vec!["engine_n".into(), "v".into()]),
                outputs: Some(vec!["response_m".into()]),
            },
            // A derivative needs the rate before the first row: the time column is read
            // through once for it, from the bytes as from the file.
            derive: vec!["v=diff(road_m)".into()],
            welch: welch.clone(),
            ..AnalysisRequest::new(Data::Path(csv.clone()))
        };
        let mat = AnalysisRequest {
            welch: welch.clone(),
            ..AnalysisRequest::new(Data::Path(fixture("rig/mat/rig_v73.mat")))
        };
        let unknown = AnalysisRequest {
            choice: Choice::Spectra {
                columns: Some(vec!["nothing".into()]),
            },
            welch,
            ..AnalysisRequest::new(Data::Path(csv))
        };
        for request in [coherence, mat] {
            let file = analysed(&request).unwrap();
            assert_eq!(file, analysed(&from_bytes(&request)).unwrap());
        }
        let refused = analysed(&from_bytes(&unknown)).unwrap_err();
        assert_eq!(analysed(&unknown).unwrap_err(), refused);
        assert!(refused.contains("rig.csv"), "{refused}");
    }

    #[test]
    fn a_state_file_in_memory_gives_its_sums() {
        let request = AnalysisRequest {
            welch: WelchRequest {
                nperseg: Some(128),
                ..WelchRequest::default()
            },
            ..AnalysisRequest::new(Data::Path(fixture("rig/mat/rig.csv")))
        };
        let estimate = request.estimate().unwrap();
        let names: Vec<String> = estimate.names().iter().map(|n| n.to_string()).collect();
        let state = estimate.accumulator.state();
        let records = vec!["rig.csv".to_string()];
        let bytes = StateFile {
            names,
            records,
            state,
        }
        .to_bytes();
        let from_state = AnalysisRequest::new(Data::Bytes {
            name: "sums.state".into(),
            bytes: bytes.clone().into(),
        });
        assert_eq!(analysed(&from_state).unwrap(), analysed(&request).unwrap());
        let mut cut = bytes;
        cut.truncate(cut.len() / 2);
        let corrupt = AnalysisRequest::new(Data::Bytes {
            name: "cut.state".into(),
            bytes: cut.into(),
        });
        let err = analysed(&corrupt).unwrap_err();
        assert!(err.contains("cut.state"), "{err}");
    }
}

//! From a recording to Welch sums: the one path shared by `spectral coherence`, `spectral
//! spectra`, `spectral accumulate` and the Python package.
//!
//! Three steps, each written once here:
//!
//! 1. **Which channels**: [`coherence_channels`] (inputs, then one or more outputs; by
//!    default the last data column is the output and the others the inputs) and
//!    [`spectra_columns`] (every data column by default). Neither takes the time column, nor
//!    a channel twice. Where a file's channels have their own lengths and rates, the
//!    default is the largest set that shares one length and one rate ([`defaults`]).
//! 2. **Which rate**: [`check_rate`] before any data is read (a given rate must be a positive
//!    number; without one the record must tell its own), and after the read the given rate,
//!    a stated one (a header's, a rig channel's) and a time column's must agree to 0.1 %.
//! 3. **Streaming**: [`stream`] pushes the chosen channels batch by batch into a
//!    [`WelchAccumulator`], never holding the record in memory, reading the next batch on its
//!    own thread while this one is transformed.
//!
//! [`stream_spectra`] and [`stream_coherence`] are the three steps in order, as `spectral
//! spectra` (and `accumulate`) and `spectral coherence` take them.
//!
//! The record-length rule (one segment at least; `q + 1` averages for `q` inputs) is the
//! spectral library's, [`WelchSettings::check_length`](miso_spectral::WelchSettings::check_length).
//!
//! The errors carry the facts (the rates, the column), and their messages name no front
//! end's syntax: the command line and the Python package word the options they are about
//! (`--fs` / `fs=`, `--columns` / `columns=`) in their own terms.
#![deny(missing_docs)]

pub mod defaults;
pub mod frf;
pub mod request;
pub mod runup;
pub mod summary;
mod table;

use defaults::DefaultChoice;
use miso_records::{ChannelShape, Held, Piece, ReadError, RecordInfo, RecordSource, UniformTime};
use miso_spectral::{SpectralError, Welch, WelchAccumulator, WelchConfig};

/// Why a recording could not be brought to Welch sums.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The reader's error, with its file and position.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The estimator refused the data of `file` (a non-finite sample, too short a record).
    #[error("{file}: {error}")]
    Spectral {
        /// The record.
        file: String,
        /// What the estimator said.
        error: SpectralError,
    },
    /// The Welch options make no plan.
    #[error("invalid spectral parameters: {0}")]
    Plan(SpectralError),
    /// A given sampling rate that is not a positive number.
    #[error("the sampling rate must be a positive number of Hz, got {0}")]
    InvalidRate(f64),
    /// A given sampling rate that disagrees with the record's own by more than 0.1 %.
    #[error("{file}: the sampling rate given, {given} Hz, disagrees with {what} ({measured} Hz)")]
    RateDisagrees {
        /// The record.
        file: String,
        /// The rate given, Hz.
        given: f64,
        /// The record's rate, Hz.
        measured: f64,
        /// Where the record's rate comes from ("the time column 'time_s'", "the WAV header").
        what: String,
    },
    /// No data column to take as the output.
    #[error("{file}: no data column besides the time column")]
    NoDataColumn {
        /// The record.
        file: String,
    },
    /// No input column left besides the outputs.
    #[error("{file}: no input columns: the file needs at least one column besides the output")]
    NoInputs {
        /// The record.
        file: String,
    },
    /// No column to analyse.
    #[error("{file}: no column to analyse besides the time column")]
    NoColumns {
        /// The record.
        file: String,
    },
    /// The time column named as a channel to analyse.
    #[error("{file}: column '{name}' is the time column and cannot be analysed")]
    TimeColumn {
        /// The record.
        file: String,
        /// The column's name.
        name: String,
    },
    /// A channel given by a 0-based position past the last channel (or before the first).
    #[error("{file}: column index {index} does not exist: the data has {} columns ({})", names.len(), names.join(", "))]
    NoSuchPosition {
        /// The record.
        file: String,
        /// The position given.
        index: i64,
        /// The channels there are.
        names: Vec<String>,
    },
    /// A channel named twice among the inputs and the outputs.
    #[error("{file}: column '{name}' is used twice among the inputs and the output")]
    UsedTwice {
        /// The record.
        file: String,
        /// The column's name.
        name: String,
    },
    /// A column named twice in the columns to analyse.
    #[error("{file}: column '{name}' is listed twice among the columns to analyse")]
    ListedTwice {
        /// The record.
        file: String,
        /// The column's name.
        name: String,
    },
    /// An error that follows from the channels chosen: the default ones (no channel
    /// named), or channels of different lengths, analysed over the shortest.
    #[error("{}", chosen_message(file, default.as_deref(), lengths, error, "no channels named"))]
    Chosen {
        /// The record.
        file: String,
        /// The default choice, where the channels were not named.
        default: Option<Box<DefaultChoice>>,
        /// `(name, samples)` of each channel used, where their lengths differ (else empty).
        lengths: Vec<(String, u64)>,
        /// The error (its message starts with the file).
        error: Box<PipelineError>,
    },
}

/// The message of [`PipelineError::Chosen`] with `error`'s own message (`message`),
/// `unnamed` saying in the front end's words that no channel was named (`no --inputs
/// given`): `a.mat: with the default channels a, b, c (no --inputs given): too few
/// averages: …`, and `a.mat: too few averages: … (the channels used differ in length:
/// stray 10000 samples, a 120000; they were analysed over the shortest)`.
pub fn chosen_message(
    file: &str,
    default: Option<&DefaultChoice>,
    lengths: &[(String, u64)],
    message: &impl std::fmt::Display,
    unnamed: &str,
) -> String {
    let message = message.to_string();
    let inner = message
        .strip_prefix(&format!("{file}: "))
        .unwrap_or(&message);
    let mut text = format!("{file}: ");
    if let Some(choice) = default {
        text.push_str(&format!(
            "with the default channels {} ({unnamed}",
            choice.channels.join(", ")
        ));
        if let Some(left) = choice.left_out_text() {
            text.push_str(&format!("; left out: {left}"));
        }
        text.push_str("): ");
    }
    text.push_str(inner);
    if !lengths.is_empty() {
        let lengths: Vec<String> = lengths
            .iter()
            .enumerate()
            .map(|(k, (name, n))| match k {
                0 => format!("{name} {n} samples"),
                _ => format!("{name} {n}"),
            })
            .collect();
        text.push_str(&format!(
            " (the channels used differ in length: {}; they were analysed over the shortest)",
            lengths.join(", ")
        ));
    }
    text
}

impl PipelineError {
    /// The estimator's error `error` about `file`.
    pub fn spectral(file: impl ToString, error: SpectralError) -> Self {
        PipelineError::Spectral {
            file: file.to_string(),
            error,
        }
    }
}

/// What the pipeline returns.
pub type Result<T, E = PipelineError> = std::result::Result<T, E>;

/// The columns of `header` other than the time column `time`, in file order.
fn data_columns(header: &RecordInfo, time: Option<usize>) -> Vec<usize> {
    (0..header.names.len())
        .filter(|&c| Some(c) != time)
        .collect()
}

/// The inputs (in the order given) and the outputs among the channels `header` names, each
/// key resolved by `column` (a name or a 1-based index, as [`miso_records::resolve_column`]).
///
/// `outputs: None` is the last data column; `inputs: None` is every other data column, in
/// file order. The time column `time` is never analysed, and no channel may appear twice.
pub fn coherence_channels(
    header: &RecordInfo,
    time: Option<usize>,
    column: &dyn Fn(&str) -> miso_records::Result<usize>,
    inputs: Option<&[String]>,
    outputs: Option<&[String]>,
) -> Result<(Vec<usize>, Vec<usize>)> {
    let data = data_columns(header, time);
    coherence_among(header, time, &data, &by_key(column), inputs, outputs)
}

/// A resolver of [`coherence_among`] from one of text keys (trimmed first).
fn by_key(
    column: &dyn Fn(&str) -> miso_records::Result<usize>,
) -> impl Fn(&String) -> Result<usize> + '_ {
    move |key| Ok(column(key.trim())?)
}

/// [`coherence_channels`] with the defaults taken among `data` (column indices), each key
/// (of whatever kind the front end names channels by) resolved by `column`.
fn coherence_among<K>(
    header: &RecordInfo,
    time: Option<usize>,
    data: &[usize],
    column: &dyn Fn(&K) -> Result<usize>,
    inputs: Option<&[K]>,
    outputs: Option<&[K]>,
) -> Result<(Vec<usize>, Vec<usize>)> {
    let file = header.source.to_string();
    let outputs: Vec<usize> = match outputs {
        Some(keys) => keys.iter().map(column).collect::<Result<_>>()?,
        None => vec![*data
            .last()
            .ok_or_else(|| PipelineError::NoDataColumn { file: file.clone() })?],
    };
    let inputs: Vec<usize> = match inputs {
        Some(keys) => keys.iter().map(column).collect::<Result<_>>()?,
        None => data
            .iter()
            .copied()
            .filter(|c| !outputs.contains(c))
            .collect(),
    };
    if inputs.is_empty() {
        return Err(PipelineError::NoInputs { file });
    }
    let all: Vec<usize> = inputs.iter().chain(&outputs).copied().collect();
    if let Some(&c) = all.iter().find(|&&c| Some(c) == time) {
        let name = header.names[c].clone();
        return Err(PipelineError::TimeColumn { file, name });
    }
    for (position, &c) in all.iter().enumerate() {
        if all[..position].contains(&c) {
            let name = header.names[c].clone();
            return Err(PipelineError::UsedTwice { file, name });
        }
    }
    Ok((inputs, outputs))
}

/// A channel as a front end names it: by its 0-based position, or by a key as the command
/// line takes it (a name, or a 1-based number in the text).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ChannelKey {
    /// The 0-based position among the channels (a negative one does not exist).
    Position(i64),
    /// A name, or a 1-based number ([`miso_records::resolve_column`]).
    Key(String),
}

/// The inputs and the output among the channels `names` of data named `source` that has no
/// time column (an accumulator's channels, say), by the rule of [`coherence_channels`] (the
/// command line's): `output: None` is the last channel, `inputs: None` every other channel
/// in order; no channel twice.
///
/// ```
/// use miso_pipeline::{coherence_of_channels, ChannelKey};
/// let names: Vec<String> = ["a", "b", "y"].map(String::from).to_vec();
/// assert_eq!(coherence_of_channels("<data>", &names, None, None).unwrap(), (vec![0, 1], 2));
/// let inputs = [ChannelKey::Key("y".into())];
/// let output = ChannelKey::Position(0);
/// assert_eq!(
///     coherence_of_channels("<data>", &names, Some(&inputs), Some(&output)).unwrap(),
///     (vec![2], 0)
/// );
/// ```
pub fn coherence_of_channels(
    source: &str,
    names: &[String],
    inputs: Option<&[ChannelKey]>,
    output: Option<&ChannelKey>,
) -> Result<(Vec<usize>, usize)> {
    let header = RecordInfo {
        source: miso_records::Source::new(std::path::Path::new(source)),
        names: names.to_vec(),
        rows: 0,
    };
    let position = |key: &ChannelKey| -> Result<usize> {
        match key {
            ChannelKey::Position(index) => usize::try_from(*index)
                .ok()
                .filter(|&c| c < names.len())
                .ok_or_else(|| PipelineError::NoSuchPosition {
                    file: source.to_string(),
                    index: *index,
                    names: names.to_vec(),
                }),
            ChannelKey::Key(key) => Ok(header.column(key)?),
        }
    };
    let data: Vec<usize> = (0..names.len()).collect();
    let (inputs, outputs) = coherence_among(
        &header,
        None,
        &data,
        &position,
        inputs,
        output.map(std::slice::from_ref),
    )?;
    Ok((inputs, outputs[0]))
}

/// The channels `keys` names among those of `header` (every data column when `None`), each
/// resolved by `column`: none twice, not the time column `time`.
pub fn spectra_columns(
    header: &RecordInfo,
    time: Option<usize>,
    column: &dyn Fn(&str) -> miso_records::Result<usize>,
    keys: Option<&[String]>,
) -> Result<Vec<usize>> {
    let file = || header.source.to_string();
    let columns = match keys {
        Some(keys) => {
            let mut columns = Vec::with_capacity(keys.len());
            for key in keys {
                let c = column(key.trim())?;
                let name = header.names[c].clone();
                if Some(c) == time {
                    return Err(PipelineError::TimeColumn { file: file(), name });
                }
                if columns.contains(&c) {
                    return Err(PipelineError::ListedTwice { file: file(), name });
                }
                columns.push(c);
            }
            columns
        }
        None => data_columns(header, time),
    };
    if columns.is_empty() {
        return Err(PipelineError::NoColumns { file: file() });
    }
    Ok(columns)
}

/// Refuse a given rate `fs` that is not a positive number.
pub fn check_given_rate(fs: Option<f64>) -> Result<()> {
    match fs {
        Some(fs) if !(fs.is_finite() && fs > 0.0) => Err(PipelineError::InvalidRate(fs)),
        _ => Ok(()),
    }
}

/// Refuse a given rate `fs` that is not a positive number, and a record with no way to tell
/// its sampling rate (no rate given, no time column, none stated), before any data is read.
pub fn check_rate(fs: Option<f64>, record: &dyn RecordSource) -> Result<()> {
    check_given_rate(fs)?;
    if fs.is_none() && record.time_column().is_none() && record.stated_rate().is_none() {
        return Err(record.missing_rate().into());
    }
    Ok(())
}

/// The sampling rate of `file` from the given `fs` and the `measured` one (`(rate, where it
/// comes from)`): both at hand, they must agree to 0.1 % and `fs` is used; one of them, that
/// one; neither, `None`.
///
/// ```
/// use miso_pipeline::{agree_rates, PipelineError};
/// let header = Some((1000.0, "the WAV header".to_string()));
/// assert_eq!(agree_rates("a.wav", Some(1000.5), header.clone()).unwrap(), Some(1000.5));
/// assert_eq!(agree_rates("a.wav", None, header.clone()).unwrap(), Some(1000.0));
/// assert!(matches!(
///     agree_rates("a.wav", Some(1002.0), header),
///     Err(PipelineError::RateDisagrees { .. })
/// ));
/// assert_eq!(agree_rates("a.wav", None, None).unwrap(), None);
/// ```
pub fn agree_rates(
    file: &str,
    fs: Option<f64>,
    measured: Option<(f64, String)>,
) -> Result<Option<f64>> {
    match (fs, measured) {
        (Some(given), Some((measured, what))) => {
            if (given - measured).abs() > 1e-3 * measured {
                return Err(PipelineError::RateDisagrees {
                    file: file.to_string(),
                    given,
                    measured,
                    what,
                });
            }
            Ok(Some(given))
        }
        (None, Some((measured, _))) => Ok(Some(measured)),
        (given, None) => Ok(given),
    }
}

/// The sampling rate of a record read to the end: [`agree_rates`] of the given `fs` and the
/// `measured` one; neither at hand, the record's [`RecordSource::missing_rate`] error.
pub fn final_rate(
    record: &dyn RecordSource,
    fs: Option<f64>,
    measured: Option<(f64, String)>,
) -> Result<f64> {
    let file = record.info().source.to_string();
    agree_rates(&file, fs, measured)?.ok_or_else(|| record.missing_rate().into())
}

/// A record streamed through a Welch plan, not yet averaged.
pub struct Streamed {
    /// Source, names and the number of rows read.
    pub record: RecordInfo,
    /// The sums, labelled with the record's sampling rate.
    pub accumulator: WelchAccumulator,
    /// The plan (for its settings: overlap, segments in a length).
    pub welch: Welch,
    /// What the reader wants the user to know (a truncated block dropped).
    pub warnings: Vec<String>,
}

/// A record passed over by [`pass`], besides what its batches fed.
pub struct Passed {
    /// Source, names and the rows read.
    pub record: RecordInfo,
    /// The rate: given, stated or measured on the time column (they agree to 0.1 %).
    pub fs: f64,
    /// What the reader wants the user to know (a truncated block dropped).
    pub warnings: Vec<String>,
}

/// Why a [`pass`] stopped: the pipeline's own error, or the consumer's.
#[derive(Debug)]
pub enum PassError<E> {
    /// Reading, the rate rules, the time column.
    Pipeline(PipelineError),
    /// What `start` or `each` returned.
    Consumer(E),
}

impl<E> From<PipelineError> for PassError<E> {
    fn from(error: PipelineError) -> Self {
        PassError::Pipeline(error)
    }
}

impl<E> From<ReadError> for PassError<E> {
    fn from(error: ReadError) -> Self {
        PassError::Pipeline(PipelineError::Read(error))
    }
}

/// Pass the channels `order` (column indices, in that order) of `record`, batch by batch,
/// to `each(state, channels, first_row)`, under the rate rules: the rate given (`fs`) must
/// be a positive number, and it, a stated one ([`RecordSource::stated_rate`]) and a time
/// column's must agree to 0.1 % (see [`final_rate`]); a time column is checked row by row
/// (see [`UniformTime`]). `start` makes the state once the channels are selected, from the
/// rate known before the first batch (given or stated; a time column's is known only at
/// the end, in [`Passed::fs`]).
///
/// Columns the source holds in memory already ([`RecordSource::take_held`]) are fed in
/// place, in stretches of [`HELD_ROWS`] rows, on this thread (frames of a C-ordered array are
/// split into columns stretch by stretch; [`pass_rows`] hands them over as they are).
/// Otherwise reading and parsing the next batch (on its own thread) overlaps the work on
/// this one.
/// Batches arrive in file order, so the first error in the file is still the one reported;
/// one batch waits in the channel at most, so memory stays bounded. Used batches go back
/// to the reader, which parses the next one into their storage: fresh multi-megabyte
/// buffers per batch cost page faults and, freed, TLB flushes on both cores.
pub fn pass<S, E>(
    record: &mut dyn RecordSource,
    order: &[usize],
    fs: Option<f64>,
    start: impl FnOnce(Option<f64>) -> std::result::Result<S, E>,
    mut each: impl FnMut(&mut S, &[&[f64]], usize) -> std::result::Result<(), E>,
) -> std::result::Result<(S, Passed), PassError<E>> {
    let mut split = Vec::new();
    pass_rows(record, order, fs, start, |state, rows, first| match rows {
        Rows::Columns(channels) => each(state, channels, first),
        Rows::Frames {
            frames,
            width,
            columns,
        } => {
            let total = frames.len() / width;
            for start in (0..total).step_by(HELD_ROWS) {
                let end = (start + HELD_ROWS).min(total);
                let held = Held::Frames { frames, width };
                split.resize_with(columns.len(), Vec::new);
                for (&c, column) in columns.iter().zip(&mut split) {
                    column.clear();
                    held.extend_column(c, start..end, column);
                }
                let channels: Vec<&[f64]> = split.iter().map(Vec::as_slice).collect();
                each(state, &channels, first + start)?;
            }
            Ok(())
        }
    })
}

/// Rows of the chosen channels as [`pass_rows`] hands them to its consumer.
#[derive(Debug, Clone, Copy)]
pub enum Rows<'a> {
    /// One slice per channel of the order.
    Columns(&'a [&'a [f64]]),
    /// Row-major frames of `width` samples (a C-ordered array's rows, all of them): channel
    /// `c` of the order is sample `columns[c]` of each frame.
    Frames {
        /// The samples, frame by frame.
        frames: &'a [f64],
        /// Samples per frame.
        width: usize,
        /// The column of each channel.
        columns: &'a [usize],
    },
}

/// [`pass`], with the rows of frames held in memory handed over whole, in place, as
/// [`Rows::Frames`] (everything else as [`Rows::Columns`]).
pub fn pass_rows<S, E>(
    record: &mut dyn RecordSource,
    order: &[usize],
    fs: Option<f64>,
    start: impl FnOnce(Option<f64>) -> std::result::Result<S, E>,
    mut each: impl FnMut(&mut S, Rows<'_>, usize) -> std::result::Result<(), E>,
) -> std::result::Result<(S, Passed), PassError<E>> {
    record.select(order)?;
    check_rate(fs, record)?;
    let header = record.info();
    let file = header.source.to_string();
    let time = record.time_column();
    let stated = record.stated_rate();
    if stated.is_some() {
        agree_rates(&file, fs, stated.clone())?;
    }
    let mut state = start(fs.or(stated.as_ref().map(|s| s.0))).map_err(PassError::Consumer)?;
    let mut clock =
        time.map(|c| UniformTime::new(header.source.clone(), header.names[c].clone(), c));
    match record.take_held() {
        // Already in memory: fed in place, on this thread.
        Some(Held::Columns(columns)) => {
            let total = columns.first().map_or(0, Vec::len);
            let mut lines = Vec::new();
            for start in (0..total).step_by(HELD_ROWS) {
                let end = (start + HELD_ROWS).min(total);
                if let (Some(clock), Some(c)) = (clock.as_mut(), time) {
                    lines.clear();
                    lines.extend(start as u64..end as u64);
                    clock.push_rows(&columns[c][start..end], &lines)?;
                }
                let channels: Vec<&[f64]> =
                    order.iter().map(|&c| &columns[c][start..end]).collect();
                each(&mut state, Rows::Columns(&channels), start).map_err(PassError::Consumer)?;
            }
        }
        Some(held @ Held::Frames { frames, width }) => {
            if let (Some(clock), Some(c)) = (clock.as_mut(), time) {
                table::push_held_times(clock, held, c)?;
            }
            let frames = &frames[..held.rows() * width];
            let rows = Rows::Frames {
                frames,
                width,
                columns: order,
            };
            each(&mut state, rows, 0).map_err(PassError::Consumer)?;
        }
        None => {
            let mut each = |state: &mut S, channels: &[&[f64]], first| {
                each(state, Rows::Columns(channels), first)
            };
            pass_batches(record, order, (clock.as_mut(), time), &mut state, &mut each)?;
        }
    }
    let warnings = record.warnings();
    let measured = measured_rate((clock.as_ref(), time), &header, stated)?;
    let fs = final_rate(record, fs, measured)?;
    let passed = Passed {
        record: record.info(),
        fs,
        warnings,
    };
    Ok((state, passed))
}

/// The rate a record's time column measured once all of it was read (`clock`, with what
/// tells it), or else the one the record `stated`.
fn measured_rate(
    (clock, time): (Option<&UniformTime>, Option<usize>),
    header: &RecordInfo,
    stated: Option<(f64, String)>,
) -> std::result::Result<Option<(f64, String)>, ReadError> {
    Ok(match clock {
        Some(clock) => {
            let name = &header.names[time.expect("a clock has a time column")];
            Some((clock.finish()?, format!("the time column '{name}'")))
        }
        None => stated,
    })
}

/// Rows per stretch of the columns held in memory that [`pass`] hands to its consumer.
const HELD_ROWS: usize = 1 << 18;

/// [`pass`]'s batches, read and parsed on a thread of their own, handed to `each` in file
/// order (the time column, if any, checked by `clock` first).
fn pass_batches<S, E>(
    record: &mut dyn RecordSource,
    order: &[usize],
    (mut clock, time): (Option<&mut UniformTime>, Option<usize>),
    state: &mut S,
    each: &mut impl FnMut(&mut S, &[&[f64]], usize) -> std::result::Result<(), E>,
) -> std::result::Result<(), PassError<E>> {
    let mut rows = 0;
    std::thread::scope(|scope| -> std::result::Result<(), PassError<E>> {
        let (sender, batches) =
            std::sync::mpsc::sync_channel::<miso_records::Result<Vec<Piece>>>(1);
        let (recycle, returned) = std::sync::mpsc::channel::<Vec<Piece>>();
        let reader = &mut *record;
        scope.spawn(move || loop {
            let spare = returned.try_recv().unwrap_or_default();
            let batch = match reader.next_owned_batch(spare) {
                Ok(Some(batch)) => Ok(batch),
                Ok(None) => break,
                Err(error) => Err(error),
            };
            let failed = batch.is_err();
            // A closed channel means the consumer stopped at an error of its own.
            if sender.send(batch).is_err() || failed {
                break;
            }
        });
        for batch in batches {
            let batch = batch?;
            for piece in &batch {
                if let (Some(clock), Some(c)) = (clock.as_deref_mut(), time) {
                    clock.push_rows(&piece.columns[c], &piece.lines)?;
                }
                let channels: Vec<&[f64]> =
                    order.iter().map(|&c| piece.columns[c].as_slice()).collect();
                let length = channels.first().map_or(0, |c| c.len());
                each(state, &channels, rows).map_err(PassError::Consumer)?;
                rows += length;
            }
            // The reader may have finished already; then the batch is simply dropped.
            let _ = recycle.send(batch);
        }
        Ok(())
    })
}

/// Stream channels `order` (column indices, in that order) of `record` through the plan
/// `config` describes, at the given rate `fs` or the record's own ([`pass`]).
///
/// The record is never held in memory: each batch goes straight into the accumulator. A
/// time column's rate, known only at the end, is applied with
/// [`WelchAccumulator::set_sample_rate`], which gives bit for bit the plan built with that
/// rate (until then the plan runs at `config`'s rate). A record shorter than one segment is
/// refused.
pub fn stream(
    record: &mut dyn RecordSource,
    order: &[usize],
    config: &WelchConfig,
    fs: Option<f64>,
) -> Result<Streamed> {
    let file = record.info().source.to_string();
    let start = |rate: Option<f64>| -> Result<(Welch, WelchAccumulator)> {
        let mut config = config.clone();
        if let Some(rate) = rate {
            config = config.sample_rate(rate);
        }
        let welch = config.build().map_err(PipelineError::Plan)?;
        let accumulator = welch
            .accumulator(order.len())
            .map_err(|error| PipelineError::spectral(&file, error))?;
        Ok((welch, accumulator))
    };
    let push = |(_, accumulator): &mut (Welch, WelchAccumulator), rows: Rows<'_>, _| {
        match rows {
            Rows::Columns(channels) => accumulator.push_channels(channels),
            Rows::Frames {
                frames,
                width,
                columns,
            } => accumulator.push_frames(frames, width, columns),
        }
        .map_err(|error| PipelineError::spectral(&file, error))
    };
    let ((welch, mut accumulator), passed) =
        pass_rows(record, order, fs, start, push).map_err(|error| match error {
            PassError::Pipeline(error) | PassError::Consumer(error) => error,
        })?;
    let Passed {
        record: info,
        fs: rate,
        mut warnings,
    } = passed;
    if let Some((channel, sample, value)) = accumulator.first_dropped() {
        warnings.push(format!(
            "{} Welch segments left out: they hold a non-finite sample (the first: '{}', sample {sample} (0-based), {value})",
            accumulator.dropped_segments(),
            info.names[order[channel]],
        ));
    }
    accumulator
        .set_sample_rate(rate)
        .map_err(|error| PipelineError::spectral(&file, error))?;
    welch
        .settings()
        .check_length(info.rows(), 0)
        .map_err(|error| PipelineError::spectral(&file, error))?;
    Ok(Streamed {
        record: info,
        accumulator,
        welch,
        warnings,
    })
}

/// A record streamed with the channels chosen by name.
pub struct Selected {
    /// The channels streamed (column indices of the record), in stream order: for
    /// coherence, the inputs, then the outputs.
    pub columns: Vec<usize>,
    /// Their names, in the same order.
    pub names: Vec<String>,
    /// How many of them are inputs (0 for spectra).
    pub inputs: usize,
    /// The sums and what the reader said.
    pub streamed: Streamed,
    /// The default choice, where no channel was named (with the channels left out).
    pub default: Option<DefaultChoice>,
}

/// [`check_rate`], [`spectra_columns`] of `keys` (with no keys, the [`defaults`]: the
/// largest set of data columns of one length and rate), then [`stream`] of those columns.
pub fn stream_spectra(
    record: &mut dyn RecordSource,
    keys: Option<&[String]>,
    config: &WelchConfig,
    fs: Option<f64>,
) -> Result<Selected> {
    check_rate(fs, record)?;
    let header = record.info();
    let time = record.time_column();
    let columns = spectra_columns(&header, time, &|key| record.column(key), keys)?;
    let (columns, default) = match keys {
        Some(_) => (columns, None),
        None => {
            let shapes = record.shapes();
            let (taken, left) = defaults::largest_agreeing(&columns, &shapes);
            let choice = defaults::describe(&header.names, &shapes, &taken, &left);
            (taken, Some(choice))
        }
    };
    let mut selected = select_and_stream(record, &header, columns, 0, config, fs)?;
    selected.default = default;
    Ok(selected)
}

/// [`check_rate`], [`coherence_channels`] of `inputs` and `outputs`, then [`stream`] of the
/// inputs and the outputs, refusing a record with fewer averages than the inputs need
/// ([`WelchSettings::check_length`](miso_spectral::WelchSettings::check_length)).
///
/// With neither inputs nor outputs, the channels are the [`defaults`]: the largest set of
/// data columns of one length and rate, the last of them the output (every data column
/// where that set is a single channel). An error that follows
/// from the channels (too few averages for the inputs, no input) is then
/// [`PipelineError::Chosen`], naming the default choice; with channels named that differ
/// in length, it names their lengths.
pub fn stream_coherence(
    record: &mut dyn RecordSource,
    inputs: Option<&[String]>,
    outputs: Option<&[String]>,
    config: &WelchConfig,
    fs: Option<f64>,
) -> Result<Selected> {
    check_rate(fs, record)?;
    let header = record.info();
    let time = record.time_column();
    let shapes = record.shapes();
    let all = data_columns(&header, time);
    let (data, default) = match (inputs, outputs) {
        (None, None) => {
            let (mut taken, mut left) = defaults::largest_agreeing(&all, &shapes);
            // One channel is no analysis: every channel then, as the file has them (the
            // rig reader refuses channels of different rates, naming each one's).
            if taken.len() < 2 {
                (taken, left) = (all.clone(), Vec::new());
            }
            let choice = defaults::describe(&header.names, &shapes, &taken, &left);
            (taken, Some(choice))
        }
        _ => (all, None),
    };
    let chosen = |error, columns: &[usize], default: &Option<DefaultChoice>| {
        let lengths = differing_lengths(&header, &shapes, columns);
        chosen_error(error, default.as_ref(), lengths)
    };
    let (inputs, outputs) = coherence_among(
        &header,
        time,
        &data,
        &by_key(&|key| record.column(key)),
        inputs,
        outputs,
    )
    .map_err(|error| chosen(error, &data, &default))?;
    let q = inputs.len();
    let columns: Vec<usize> = inputs.into_iter().chain(outputs).collect();
    let default = default.map(|choice| DefaultChoice {
        channels: columns.iter().map(|&c| header.names[c].clone()).collect(),
        ..choice
    });
    let mut selected = select_and_stream(record, &header, columns.clone(), q, config, fs)
        .map_err(|error| chosen(error, &columns, &default))?;
    let streamed = &selected.streamed;
    streamed
        .welch
        .settings()
        .check_length(streamed.record.rows(), q)
        .map_err(|error| {
            let error = PipelineError::spectral(&header.source, error);
            chosen(error, &columns, &default)
        })?;
    selected.default = default;
    Ok(selected)
}

/// `error` as [`PipelineError::Chosen`] where it follows from the channels: the estimator's
/// error (too few averages, too short a record) with the `default` choice or with `lengths`
/// that differ, and the want of an input with the default choice; otherwise as it is.
pub fn chosen_error(
    error: PipelineError,
    default: Option<&DefaultChoice>,
    lengths: Vec<(String, u64)>,
) -> PipelineError {
    let (file, follows) = match &error {
        PipelineError::Spectral { file, .. } => (file.clone(), true),
        PipelineError::NoInputs { file } => (file.clone(), default.is_some()),
        _ => return error,
    };
    if !follows || (default.is_none() && lengths.is_empty()) {
        return error;
    }
    let lengths = match &error {
        PipelineError::Spectral { .. } => lengths,
        _ => Vec::new(),
    };
    PipelineError::Chosen {
        file,
        default: default.cloned().map(Box::new),
        lengths,
        error: Box::new(error),
    }
}

/// `(name, samples)` of the `columns` of `header`, where `shapes` tells lengths that
/// differ among them; else empty.
fn differing_lengths(
    header: &RecordInfo,
    shapes: &[ChannelShape],
    columns: &[usize],
) -> Vec<(String, u64)> {
    let lengths: Vec<(String, u64)> = columns
        .iter()
        .filter_map(|&c| Some((header.names[c].clone(), shapes.get(c)?.samples?)))
        .collect();
    match lengths.iter().any(|(_, n)| *n != lengths[0].1) {
        true => lengths,
        false => Vec::new(),
    }
}

/// [`stream`] of `columns` of `record` (whose header is `header`), with their names.
fn select_and_stream(
    record: &mut dyn RecordSource,
    header: &RecordInfo,
    columns: Vec<usize>,
    inputs: usize,
    config: &WelchConfig,
    fs: Option<f64>,
) -> Result<Selected> {
    let streamed = stream(record, &columns, config, fs)?;
    let names = columns.iter().map(|&c| header.names[c].clone()).collect();
    Ok(Selected {
        columns,
        names,
        inputs,
        streamed,
        default: None,
    })
}

/// An FRF estimate of a record, with the names of its channels.
pub struct FrfRecord {
    /// Source, names and the number of rows read.
    pub record: RecordInfo,
    /// The names of the inputs, in the order given.
    pub input_names: Vec<String>,
    /// The names of the outputs, in the order given.
    pub output_names: Vec<String>,
    /// The estimate (its channel indices are positions in the streamed matrix: the inputs,
    /// then the outputs).
    pub frf: miso_spectral::Frf,
    /// What the reader wants the user to know.
    pub warnings: Vec<String>,
    /// `(name, unit)` of each channel the recording states a unit for (a rig format's
    /// channels, a CSV's units row or `name [unit]` header).
    pub units: Vec<(String, String)>,
}

/// [`stream_coherence`] of `inputs` and `outputs`, then [`miso_spectral::Frf::estimate`]
/// by `estimator` with `|H|` bounds at `level`, from the one spectral matrix of the pass.
pub fn stream_frf(
    record: &mut dyn RecordSource,
    inputs: &[String],
    outputs: &[String],
    config: &WelchConfig,
    fs: Option<f64>,
    estimator: miso_spectral::Estimator,
    level: f64,
) -> Result<FrfRecord> {
    if !(level > 0.0 && level < 1.0) {
        return Err(PipelineError::Plan(SpectralError::Probability {
            what: "confidence level",
            value: level,
        }));
    }
    let (q, r) = (inputs.len(), outputs.len());
    if estimator == miso_spectral::Estimator::H2 && q > 1 && r < q {
        return Err(PipelineError::Plan(SpectralError::TooFewOutputs {
            inputs: q,
            outputs: r,
        }));
    }
    let selected = stream_coherence(record, Some(inputs), Some(outputs), config, fs)?;
    let units: Vec<(String, String)> = record
        .info()
        .names
        .into_iter()
        .zip(record.units())
        .filter(|(_, unit)| !unit.is_empty())
        .collect();
    let source = selected.streamed.record.source.to_string();
    let matrix = selected
        .streamed
        .accumulator
        .finish()
        .map_err(|error| PipelineError::spectral(&source, error))?;
    let positions: Vec<usize> = (0..q + r).collect();
    let frf =
        miso_spectral::Frf::estimate(&matrix, &positions[..q], &positions[q..], estimator, level)
            .map_err(|error| PipelineError::spectral(&source, error))?;
    let mut names = selected.names;
    let output_names = names.split_off(q);
    Ok(FrfRecord {
        record: selected.streamed.record,
        input_names: names,
        output_names,
        frf,
        warnings: selected.streamed.warnings,
        units,
    })
}

/// A record read whole into memory: the chosen channels and the sampling rate.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// Source, names and the number of rows read.
    pub record: RecordInfo,
    /// The channels read (column indices of the record), in the order asked.
    pub columns: Vec<usize>,
    /// Their names, in the same order.
    pub names: Vec<String>,
    /// Their samples, `data[channel][row]`.
    pub data: Vec<Vec<f64>>,
    /// The sampling rate, Hz (given, stated or the time column's; see [`final_rate`]).
    pub fs: f64,
    /// What the reader wants the user to know.
    pub warnings: Vec<String>,
}

/// Read the channels `keys` of `record` whole ([`spectra_columns`] resolves them: none
/// twice, not the time column), with the rate rules of [`stream`]: for analyses that need
/// the whole record at once (a speed from a tacho, order tracking).
pub fn load(record: &mut dyn RecordSource, keys: &[String], fs: Option<f64>) -> Result<Loaded> {
    check_rate(fs, record)?;
    let header = record.info();
    let time = record.time_column();
    let columns = spectra_columns(&header, time, &|key| record.column(key), Some(keys))?;
    record.select(&columns)?;
    let file = header.source.to_string();
    let stated = record.stated_rate();
    if stated.is_some() {
        agree_rates(&file, fs, stated.clone())?;
    }
    let mut clock =
        time.map(|c| UniformTime::new(header.source.clone(), header.names[c].clone(), c));
    let mut data: Vec<Vec<f64>> = vec![Vec::new(); columns.len()];
    while let Some(batch) = record.next_owned_batch(Vec::new())? {
        for piece in &batch {
            if let (Some(clock), Some(c)) = (clock.as_mut(), time) {
                clock.push_rows(&piece.columns[c], &piece.lines)?;
            }
            for (out, &c) in data.iter_mut().zip(&columns) {
                out.extend_from_slice(&piece.columns[c]);
            }
        }
    }
    let warnings = record.warnings();
    let info = record.info();
    let measured = measured_rate((clock.as_ref(), time), &header, stated)?;
    let fs = final_rate(record, fs, measured)?;
    let names = columns.iter().map(|&c| header.names[c].clone()).collect();
    Ok(Loaded {
        record: info,
        columns,
        names,
        data,
        fs,
        warnings,
    })
}

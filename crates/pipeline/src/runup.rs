//! Run-ups: the rpm map (`spectral rpm-map`, `miso.rpm_map`) and computed order tracking
//! (`spectral orders`, `miso.orders`) of a recording, each a typed request handled once
//! here, with a typed result whose table has the same columns for every front end.
//!
//! - [`RpmMapJob::run`]: each Welch segment to the rpm bin of its mean speed, then the MISO
//!   analysis of `spectral coherence` per bin ([`miso_orders::analysis::analyse_map`]). In
//!   the time domain a path (not standard input) or a table is streamed: segments go to
//!   their bins as they arrive, so memory does not grow with the record. With a tacho the
//!   channels and the tacho are read once and held (up to 2^25 samples) until the tacho's
//!   speed is known, then binned; a longer record is read three times (the tacho's range,
//!   its crossings, then the data), holding nothing. The order domain reads the record
//!   whole (it resamples the whole record).
//! - [`OrdersJob::run`]: the record read whole, resampled to constant angle increments and
//!   cut into order cuts or order spectra per rpm bin ([`miso_orders::order_cuts`]).
//!
//! The rows of the results: [`RpmMapResult::row`] (one per (bin, frequency), columns
//! [`RpmMapResult::columns`]) and [`OrdersResult::row`] (one per bin, or per (bin, order
//! line) for spectra). The last column of each (`segments`, `blocks`) is a count.
//!
//! ```
//! use miso_orders::{RpmMapRequest, Speed};
//! use miso_pipeline::request::{AnalysisRequest, Data, Table, WelchRequest};
//! use miso_pipeline::runup::{MapDomain, RpmMapJob, SpeedChannel};
//! // 2 s at 1 kHz: a constant 1500 rpm, y = 2·x.
//! let x: Vec<f64> = (0..2000).map(|n| ((n * 7919) % 1000) as f64 / 1000.0 - 0.5).collect();
//! let y: Vec<f64> = x.iter().map(|v| 2.0 * v).collect();
//! let rpm = vec![1500.0; 2000];
//! let names = vec!["x".to_string(), "y".to_string(), "rpm".to_string()];
//! let table = std::sync::Arc::new(Table::new("<memory>", names, vec![x, y, rpm]));
//! let job = RpmMapJob {
//!     record: AnalysisRequest {
//!         welch: WelchRequest { fs: Some(1000.0), nperseg: Some(256), ..WelchRequest::default() },
//!         ..AnalysisRequest::new(Data::Columns(table))
//!     },
//!     inputs: vec!["x".into()],
//!     output: "y".into(),
//!     speed: SpeedChannel { key: "rpm".into(), speed: Speed::Rpm },
//!     bins: RpmMapRequest { rpm_step: 100.0, range: None },
//!     domain: MapDomain::Time,
//!     level: 0.95,
//! };
//! let map = job.run().unwrap();
//! assert_eq!(map.bins.len(), 1);
//! assert_eq!(map.bins[0].rpm, 1500.0);
//! let mut row = Vec::new();
//! let segments = map.row(10, &mut row);
//! assert_eq!(segments, map.bins[0].segments);
//! assert_eq!(map.columns()[4], "ordinary_x");
//! assert!((row[4] - 1.0).abs() < 1e-9); // y is exactly 2·x: coherence 1
//! ```

use crate::request::{AnalysisRequest, RequestError, WelchRequest};
use crate::{PassError, PipelineError};
use miso_orders::analysis::{analyse_bin, analyse_map, BinAnalysis};
use miso_orders::map::MapStream;
use miso_orders::tacho::{Crossings, SpeedCursor, TachoRange};
use miso_orders::{
    angle_resample, order_cuts, OrderCuts, OrderError, OrderRequest, RpmMapRequest, Speed,
};
use miso_records::{RecordSource, Source};
use miso_spectral::WelchConfig;

/// Why a run-up analysis could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RunupError {
    /// Opening the data (a path or a table) failed.
    #[error(transparent)]
    Request(#[from] RequestError),
    /// Reading, choosing the channels, the rate rules, the Welch plan.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// The speed (its channel or its tacho) of `file` is unusable.
    #[error("{file}: {speed}: {error}")]
    Speed {
        /// The record.
        file: String,
        /// The speed channel as [`SpeedChannel::describe`] names it.
        speed: String,
        /// What is wrong with it.
        error: OrderError,
    },
    /// The analysis of `file` failed (a data sample, too short a record, too many bins).
    #[error("{file}: {error}")]
    Order {
        /// The record.
        file: String,
        /// What failed.
        error: OrderError,
    },
    /// The rpm bins asked cannot be made (before any data is read).
    #[error(transparent)]
    Bins(OrderError),
}

/// What the run-ups return.
pub type Result<T, E = RunupError> = std::result::Result<T, E>;

/// The channel the speed comes from and how to read it.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedChannel {
    /// The channel (name or 1-based index).
    pub key: String,
    /// A speed in rpm, or a tacho.
    pub speed: Speed,
}

impl SpeedChannel {
    /// How an error about the speed names it: `speed channel 'KEY'` or `tacho 'KEY'`.
    pub fn describe(&self) -> String {
        match self.speed {
            Speed::Rpm => format!("speed channel '{}'", self.key),
            Speed::Tacho { .. } => format!("tacho '{}'", self.key),
        }
    }

    fn fault(&self, file: &str, error: OrderError) -> RunupError {
        RunupError::Speed {
            file: file.to_string(),
            speed: self.describe(),
            error,
        }
    }
}

fn order_error(file: &str, error: OrderError) -> RunupError {
    RunupError::Order {
        file: file.to_string(),
        error,
    }
}

/// The frequency axis of an rpm map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapDomain {
    /// Time samples, frequency in Hz.
    Time,
    /// Channels resampled to `samples_per_rev` angle samples per revolution ([`angle_resample`]);
    /// frequency in orders. The Welch settings then count angle samples.
    Order {
        /// Angle samples per revolution (at least 4).
        samples_per_rev: usize,
    },
}

impl MapDomain {
    /// The name of the frequency column: `frequency_hz` or `order`.
    pub fn axis(&self) -> &'static str {
        match self {
            MapDomain::Time => "frequency_hz",
            MapDomain::Order { .. } => "order",
        }
    }
}

/// An rpm map as a front end asks it.
#[derive(Debug, Clone)]
pub struct RpmMapJob {
    /// The data (path or table), how it is read, derived channels, and the Welch settings
    /// with the sampling rate (its `choice` and `rename` are not used).
    pub record: AnalysisRequest,
    /// Input channels, in conditioning order.
    pub inputs: Vec<String>,
    /// The output channel.
    pub output: String,
    /// The speed.
    pub speed: SpeedChannel,
    /// Width and range of the rpm bins.
    pub bins: RpmMapRequest,
    /// Hz or orders.
    pub domain: MapDomain,
    /// Confidence level of the significance levels, in (0, 1).
    pub level: f64,
}

/// An analysed rpm map.
#[derive(Debug, Clone)]
pub struct RpmMapResult {
    /// The record.
    pub source: String,
    /// Input names in conditioning order.
    pub inputs: Vec<String>,
    /// The output's name.
    pub output: String,
    /// The name of the frequency column ([`MapDomain::axis`]).
    pub axis: &'static str,
    /// Frequencies (Hz) or orders of the rows.
    pub frequencies: Vec<f64>,
    /// The bins, in rising rpm.
    pub bins: Vec<BinAnalysis>,
}

/// The columns of a map with inputs `inputs` and frequency column `axis`:
/// `rpm, AXIS, averages, output_psd, ordinary_<X>…, partial_<X>…, multiple,
/// significance_ordinary, significance_<X>…, significance_multiple, segments`.
pub fn map_columns(inputs: &[String], axis: &str) -> Vec<String> {
    let mut names = vec![
        "rpm".to_string(),
        axis.to_string(),
        "averages".to_string(),
        "output_psd".to_string(),
    ];
    names.extend(inputs.iter().map(|x| format!("ordinary_{x}")));
    names.extend(inputs.iter().map(|x| format!("partial_{x}")));
    names.push("multiple".to_string());
    names.push("significance_ordinary".to_string());
    names.extend(inputs.iter().map(|x| format!("significance_{x}")));
    names.push("significance_multiple".to_string());
    names.push("segments".to_string());
    names
}

impl RpmMapResult {
    /// The table's columns ([`map_columns`]).
    pub fn columns(&self) -> Vec<String> {
        map_columns(&self.inputs, self.axis)
    }

    /// Rows of the table: one per (bin, frequency).
    pub fn rows(&self) -> usize {
        self.bins.len() * self.frequencies.len()
    }

    /// Row `r` (bin `r / frequencies`, frequency `r % frequencies`) into `values`: every
    /// column but the last, NaN past `averages` for a bin without an analysis; returns the
    /// last column, the bin's segments.
    pub fn row(&self, r: usize, values: &mut Vec<f64>) -> usize {
        let (b, k) = (r / self.frequencies.len(), r % self.frequencies.len());
        values.clear();
        self.each_bin_column(b, |column| values.push(column.at(k)));
        values.pop();
        self.bins[b].segments
    }

    /// The columns of bin `b`, in the order of [`columns`](Self::columns), the segments
    /// last: `each` is called once per column.
    pub fn each_bin_column<'a>(&'a self, b: usize, mut each: impl FnMut(BinColumn<'a>)) {
        let bin = &self.bins[b];
        let q = self.inputs.len();
        each(BinColumn::All(bin.rpm));
        each(BinColumn::Each(&self.frequencies));
        each(BinColumn::Each(&bin.averages));
        match &bin.result {
            Some((miso, significance)) => {
                each(BinColumn::Each(&miso.output_psd));
                miso.ordinary.iter().for_each(|v| each(BinColumn::Each(v)));
                miso.partial.iter().for_each(|v| each(BinColumn::Each(v)));
                each(BinColumn::Each(&miso.multiple));
                each(BinColumn::Each(&significance.ordinary));
                significance
                    .partial
                    .iter()
                    .for_each(|v| each(BinColumn::Each(v)));
                each(BinColumn::Each(&significance.multiple));
            }
            None => (0..2 * q + 2 + q + 2).for_each(|_| each(BinColumn::Missing)),
        }
        each(BinColumn::All(bin.segments as f64));
    }
}

/// One column of a bin of an rpm map ([`RpmMapResult::each_bin_column`]).
#[derive(Debug, Clone, Copy)]
pub enum BinColumn<'a> {
    /// A value per frequency.
    Each(&'a [f64]),
    /// One value for every frequency (the bin's rpm, its segments).
    All(f64),
    /// NaN at every frequency: a column of the analysis, in a bin without one.
    Missing,
}

impl BinColumn<'_> {
    /// The value at frequency `k`.
    pub fn at(&self, k: usize) -> f64 {
        match self {
            BinColumn::Each(values) => values[k],
            BinColumn::All(value) => *value,
            BinColumn::Missing => f64::NAN,
        }
    }
}

/// The request that opens the data of `record` as the readers take it: the rate given, the
/// names, the derived channels (the Welch settings are for the analysis, not the reading).
fn opener(record: &AnalysisRequest) -> AnalysisRequest {
    AnalysisRequest {
        welch: WelchRequest {
            fs: record.welch.fs,
            ..WelchRequest::default()
        },
        ..record.clone()
    }
}

fn open(request: &AnalysisRequest) -> Result<Box<dyn RecordSource>> {
    Ok(request.open_record(request.names.as_ref())?)
}

fn plan(config: WelchConfig) -> Result<miso_spectral::Welch> {
    config
        .build()
        .map_err(|error| RunupError::Pipeline(PipelineError::Plan(error)))
}

/// What a pass over a record found: its source, the names of the channels read, the rate,
/// the rows.
struct Pass {
    source: String,
    names: Vec<String>,
    fs: f64,
    rows: usize,
}

/// One pass over the channels `keys` of the data, batch by batch, with the rate rules of
/// [`crate::pass`] (the next batch read on its own thread): `each(channels, first_row)`
/// gets every piece.
fn pass(
    request: &AnalysisRequest,
    keys: &[String],
    mut each: impl FnMut(&[&[f64]], usize),
) -> Result<Pass> {
    let fs = request.welch.fs;
    let mut record = open(request)?;
    let record = &mut *record;
    let header = record.info();
    let time = record.time_column();
    let columns = crate::spectra_columns(&header, time, &|key| record.column(key), Some(keys))?;
    let ((), passed) = crate::pass(
        record,
        &columns,
        fs,
        |_| Ok::<(), std::convert::Infallible>(()),
        |_, c, first| {
            each(c, first);
            Ok(())
        },
    )
    .map_err(|error| match error {
        PassError::Pipeline(error) => RunupError::Pipeline(error),
        PassError::Consumer(never) => match never {},
    })?;
    Ok(Pass {
        source: passed.record.source.to_string(),
        names: columns.iter().map(|&c| header.names[c].clone()).collect(),
        fs: passed.fs,
        rows: passed.record.rows(),
    })
}

impl RpmMapJob {
    /// The map: the level checked, the data opened, streamed or read whole (see the
    /// module's description), binned and analysed.
    pub fn run(&self) -> Result<RpmMapResult> {
        crate::request::check_level(self.level)?;
        let opener = opener(&self.record);
        let streamed = self.domain == MapDomain::Time
            && !matches!(&self.record.data, crate::request::Data::Path(p) if Source::new(p).is_stdin());
        if streamed {
            self.stream(&opener)
        } else {
            self.load(&opener)
        }
    }

    fn result(
        &self,
        source: String,
        names: &[String],
        frequencies: Vec<f64>,
        bins: Vec<BinAnalysis>,
    ) -> RpmMapResult {
        let q = self.inputs.len();
        RpmMapResult {
            source,
            inputs: names[..q].to_vec(),
            output: names[q].clone(),
            axis: self.domain.axis(),
            frequencies,
            bins,
        }
    }

    /// The map of a record read whole.
    fn load(&self, opener: &AnalysisRequest) -> Result<RpmMapResult> {
        let fs = self.record.welch.fs;
        let mut record = open(opener)?;
        let mut keys = self.inputs.clone();
        keys.push(self.output.clone());
        keys.push(self.speed.key.clone());
        let loaded = crate::load(&mut *record, &keys, fs)?;
        let source = loaded.record.source.to_string();
        let q = self.inputs.len();
        let rpm = self
            .speed
            .speed
            .rpm(&loaded.data[q + 1], loaded.fs)
            .map_err(|error| self.speed.fault(&source, error))?;
        let channels: Vec<&[f64]> = loaded.data[..=q].iter().map(Vec::as_slice).collect();
        let mut config = self.record.welch.config();
        let resampled;
        let (channels, rpm) = match self.domain {
            MapDomain::Time => {
                config = config.sample_rate(loaded.fs);
                (channels, rpm)
            }
            MapDomain::Order { samples_per_rev } => {
                resampled = angle_resample(&channels, &rpm, loaded.fs, samples_per_rev)
                    .map_err(|error| order_error(&source, error))?;
                config = config.sample_rate(samples_per_rev as f64);
                let channels = resampled.channels.iter().map(Vec::as_slice).collect();
                (channels, resampled.rpm.clone())
            }
        };
        let welch = plan(config)?;
        let bins =
            self.map_in_memory(&welch, &channels, &rpm, |error| order_error(&source, error))?;
        let frequencies = welch.settings().frequencies();
        Ok(self.result(source, &loaded.names, frequencies, bins))
    }

    /// The analysed bins of `channels` held in memory at the speed `rpm` (rpm per sample),
    /// each bin summed and analysed on the thread that takes it
    /// ([`miso_orders::map::rpm_map_each`]); `fault` names the map's errors.
    fn map_in_memory(
        &self,
        welch: &miso_spectral::Welch,
        channels: &[&[f64]],
        rpm: &[f64],
        fault: impl Fn(OrderError) -> RunupError,
    ) -> Result<Vec<BinAnalysis>> {
        let q = self.inputs.len();
        let inputs: Vec<usize> = (0..q).collect();
        let settings = welch.settings();
        let analyse = |bin| analyse_bin(bin, settings, &inputs, q, self.level);
        let map = miso_orders::map::rpm_map_each(welch, channels, rpm, &self.bins, analyse)
            .map_err(fault)?;
        Ok(map.bins)
    }

    /// The map of a time-domain record streamed.
    fn stream(&self, opener: &AnalysisRequest) -> Result<RpmMapResult> {
        self.stream_holding(opener, HELD_SAMPLES)
    }

    /// [`stream`](Self::stream), a tacho's single read holding at most `budget` samples.
    ///
    /// A speed channel: one pass, each segment to its bin as it arrives. A tacho: the speed
    /// at a sample depends on crossings after it, on the crossing level (by default from the
    /// tacho's extremes over the whole record) and on the sampling rate (from a time column,
    /// known only at the end), so one pass reads the channels and the tacho and holds them,
    /// then bins them once the tacho's speed is known. A record of more than `budget`
    /// samples (all its channels together) is not held: the pass then only finds the
    /// tacho's range, and two more follow (the crossings, then the data), so memory does
    /// not grow with the record. Both give the same map, bit for bit.
    fn stream_holding(&self, opener: &AnalysisRequest, budget: usize) -> Result<RpmMapResult> {
        let q = self.inputs.len();
        let mut keys = self.inputs.clone();
        keys.push(self.output.clone());
        keys.push(self.speed.key.clone());
        let Speed::Tacho {
            pulses_per_rev,
            level,
        } = self.speed.speed
        else {
            let mut config = self.record.welch.config();
            if let Some(rate) = self.record.welch.fs {
                config = config.sample_rate(rate);
            }
            let welch = plan(config)?;
            let mut feed = Feed::new(&welch, q, &self.bins, None)?;
            let done = pass(opener, &keys, |c, first| feed.push(c, first))?;
            return self.finish(feed, done, &welch);
        };
        // One read of every channel and the tacho; the channels held while they fit.
        let mut range = TachoRange::new();
        let mut held = Some(vec![Vec::<f64>::new(); q + 2]);
        let mut count = 0usize;
        let found = pass(opener, &keys, |c, _| {
            range.push(c[q + 1]);
            let Some(columns) = held.as_mut() else {
                return;
            };
            let len = c[0].len();
            let fits = count
                .checked_add(len * (q + 2))
                .is_some_and(|total| total <= budget)
                && columns
                    .iter_mut()
                    .all(|column| column.try_reserve(len).is_ok());
            if fits {
                for (column, data) in columns.iter_mut().zip(c) {
                    column.extend_from_slice(data);
                }
                count += len * (q + 2);
            } else {
                held = None;
            }
        })?;
        let fault = |error| self.speed.fault(&found.source, error);
        let level = match level {
            Some(level) => {
                range.check_finite().map_err(fault)?;
                level
            }
            None => range.level(None).map_err(fault)?,
        };
        let mut crossings = Crossings::new(level);
        let held = match held {
            Some(columns) => {
                crossings.push(&columns[q + 1]);
                Some(columns)
            }
            None => {
                // Too long to hold: the crossings from a pass over the tacho alone.
                let tacho_key = [self.speed.key.clone()];
                pass(opener, &tacho_key, |c, _| crossings.push(c[0]))?;
                None
            }
        };
        let curve = crossings.speed(found.fs, pulses_per_rev).map_err(fault)?;
        let welch = plan(self.record.welch.config().sample_rate(found.fs))?;
        let Some(columns) = held else {
            let mut feed = Feed::new(&welch, q, &self.bins, Some(curve.cursor()))?;
            keys.pop();
            let done = pass(opener, &keys, |c, first| feed.push(c, first))?;
            return self.finish(feed, done, &welch);
        };
        // Held: the speed at every sample, then the map of the record in memory, its bins on
        // all threads (the same bits as streaming it).
        let rpm = curve.samples(columns[0].len());
        self.check_rows(&found, &welch)?;
        let channels: Vec<&[f64]> = columns[..=q].iter().map(Vec::as_slice).collect();
        let bins = self.map_in_memory(&welch, &channels, &rpm, |error| {
            self.map_error(&found.source, error)
        })?;
        let frequencies = welch.settings().frequencies();
        Ok(self.result(found.source, &found.names, frequencies, bins))
    }

    /// A map's error: a speed channel's fault is the speed's, the others the record's.
    fn map_error(&self, source: &str, error: OrderError) -> RunupError {
        match error {
            OrderError::NonFinite { .. } | OrderError::NonPositiveSpeed { .. } => {
                self.speed.fault(source, error)
            }
            other => order_error(source, other),
        }
    }

    /// The record of the pass `done` is long enough for one segment of `welch`.
    fn check_rows(&self, done: &Pass, welch: &miso_spectral::Welch) -> Result<()> {
        welch
            .settings()
            .check_length(done.rows, 0)
            .map_err(|error| PipelineError::spectral(&done.source, error))?;
        Ok(())
    }

    /// The map of what `feed` was given by the pass `done`.
    fn finish(
        &self,
        feed: Feed<'_, '_>,
        done: Pass,
        welch: &miso_spectral::Welch,
    ) -> Result<RpmMapResult> {
        if let Some(error) = feed.failed {
            return Err(self.map_error(&done.source, error));
        }
        self.check_rows(&done, welch)?;
        let map = feed
            .stream
            .finish(Some(done.fs))
            .map_err(|error| order_error(&done.source, error))?;
        let q = self.inputs.len();
        let inputs: Vec<usize> = (0..q).collect();
        let mut settings = welch.settings().clone();
        settings.fs = done.fs;
        let bins = analyse_map(map, &settings, &inputs, q, self.level)
            .map_err(|error| order_error(&done.source, error))?;
        Ok(self.result(done.source, &done.names, settings.frequencies(), bins))
    }
}

/// Samples (all channels together) a tacho's single read holds: 2^25, 256 MiB; a longer
/// record is read three times instead ([`RpmMapJob`]'s `stream_holding`).
const HELD_SAMPLES: usize = 1 << 25;

/// The segments of a streamed map going to their bins: channels `0..=q` of each piece, the
/// speed from channel `q + 1` or, for a tacho, from its speed curve.
struct Feed<'w, 'c> {
    q: usize,
    stream: MapStream<'w>,
    cursor: Option<SpeedCursor<'c>>,
    rpm: Vec<f64>,
    /// The first error; what follows is not binned.
    failed: Option<OrderError>,
}

impl<'w, 'c> Feed<'w, 'c> {
    fn new(
        welch: &'w miso_spectral::Welch,
        q: usize,
        bins: &RpmMapRequest,
        cursor: Option<SpeedCursor<'c>>,
    ) -> Result<Self> {
        Ok(Feed {
            q,
            stream: MapStream::new(welch, q + 1, bins).map_err(RunupError::Bins)?,
            cursor,
            rpm: Vec::new(),
            failed: None,
        })
    }

    /// The piece `c` of the record, its first row `first`.
    fn push(&mut self, c: &[&[f64]], first: usize) {
        if self.failed.is_some() {
            return;
        }
        let q = self.q;
        let speed: &[f64] = match self.cursor.as_mut() {
            Some(cursor) => {
                self.rpm.clear();
                self.rpm
                    .extend((0..c[0].len()).map(|n| cursor.at((first + n) as f64)));
                &self.rpm
            }
            None => c[q + 1],
        };
        if let Err(error) = self.stream.push(&c[..=q], speed) {
            self.failed = Some(error);
        }
    }
}

/// Computed order tracking as a front end asks it.
#[derive(Debug, Clone)]
pub struct OrdersJob {
    /// The data (path or table), how it is read, derived channels and the sampling rate
    /// (`welch.fs`; the other Welch settings are not used).
    pub record: AnalysisRequest,
    /// The channels tracked.
    pub columns: Vec<String>,
    /// The speed.
    pub speed: SpeedChannel,
    /// The orders, bins, block length and amplitude convention.
    pub cuts: OrderRequest,
    /// How each order is written in the cuts' column names (`<column>_order_<label>`), one
    /// per order; empty: the orders as numbers (`2`, `2.5`).
    pub labels: Vec<String>,
    /// Angle samples per revolution (4 to 65536).
    pub samples_per_rev: usize,
    /// The order spectrum of each bin instead of the cuts.
    pub spectrum: bool,
}

/// Order cuts or spectra of a record.
#[derive(Debug, Clone)]
pub struct OrdersResult {
    /// The record.
    pub source: String,
    /// The tracked channels' names.
    pub names: Vec<String>,
    /// How the orders are written in the cuts' column names.
    pub labels: Vec<String>,
    /// Spectra rows rather than cuts.
    pub spectrum: bool,
    /// The anti-aliasing low-pass of the resampling, Hz: flat to the first, zero from the
    /// second (`None`: none needed).
    pub filter_hz: Option<(f64, f64)>,
    /// The cuts and spectra per rpm bin.
    pub cuts: OrderCuts,
}

impl OrdersResult {
    /// The columns: `rpm, <column>_order_<k>…, blocks` for cuts, `rpm, order, <column>…,
    /// blocks` for spectra.
    pub fn columns(&self) -> Vec<String> {
        let mut header = vec!["rpm".to_string()];
        if self.spectrum {
            header.push("order".to_string());
            header.extend(self.names.iter().cloned());
        } else {
            for name in &self.names {
                for label in &self.labels {
                    header.push(format!("{name}_order_{label}"));
                }
            }
        }
        header.push("blocks".to_string());
        header
    }

    /// Rows: one per bin (cuts) or per (bin, order line) (spectra).
    pub fn rows(&self) -> usize {
        match self.spectrum {
            true => self.cuts.rpm.len() * self.cuts.spectrum_orders.len(),
            false => self.cuts.rpm.len(),
        }
    }

    /// Row `r` into `values`: every column but the last; returns the last, the bin's blocks.
    pub fn row(&self, r: usize, values: &mut Vec<f64>) -> usize {
        values.clear();
        let cuts = &self.cuts;
        if self.spectrum {
            let lines = cuts.spectrum_orders.len();
            let (b, k) = (r / lines, r % lines);
            values.extend([cuts.rpm[b], cuts.spectrum_orders[k]]);
            values.extend(cuts.spectra[b].iter().map(|channel| channel[k]));
            cuts.blocks[b]
        } else {
            values.push(cuts.rpm[r]);
            for channel in &cuts.cuts {
                values.extend(channel.iter().map(|order| order[r]));
            }
            cuts.blocks[r]
        }
    }
}

impl OrdersJob {
    /// Read the record whole, compute its speed, resample it and cut it.
    pub fn run(&self) -> Result<OrdersResult> {
        let opener = opener(&self.record);
        let fs = self.record.welch.fs;
        let mut record = open(&opener)?;
        let mut keys = self.columns.clone();
        keys.push(self.speed.key.clone());
        let loaded = crate::load(&mut *record, &keys, fs)?;
        let source = loaded.record.source.to_string();
        let q = self.columns.len();
        let rpm = self
            .speed
            .speed
            .rpm(&loaded.data[q], loaded.fs)
            .map_err(|error| self.speed.fault(&source, error))?;
        let channels: Vec<&[f64]> = loaded.data[..q].iter().map(Vec::as_slice).collect();
        let domain = angle_resample(&channels, &rpm, loaded.fs, self.samples_per_rev)
            .map_err(|error| order_error(&source, error))?;
        let cuts = order_cuts(&domain, &self.cuts).map_err(|error| order_error(&source, error))?;
        let labels = match self.labels.is_empty() {
            true => self.cuts.orders.iter().map(|k| k.to_string()).collect(),
            false => self.labels.clone(),
        };
        Ok(OrdersResult {
            source,
            names: loaded.names[..q].to_vec(),
            labels,
            spectrum: self.spectrum,
            filter_hz: domain.filter_hz,
            cuts,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::request::{Data, Table};
    use std::sync::Arc;

    const FS: f64 = 1000.0;
    const ROWS: usize = 20_000;

    /// A run-up 900 → 2400 rpm over 20 s at 1 kHz: two inputs, an output, the true speed and
    /// a once-per-revolution tacho (5 V for a fifth of each revolution).
    fn run_up() -> Vec<(String, Vec<f64>)> {
        let mut state = 12345u64;
        let mut noise = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (mut x1, mut x2, mut y, mut rpm, mut tacho) = (vec![], vec![], vec![], vec![], vec![]);
        let mut revs = 0.0;
        for n in 0..ROWS {
            let speed = 900.0 + 1500.0 * n as f64 / (ROWS - 1) as f64;
            let a = noise();
            let b = 0.5 * a + noise();
            x1.push(a);
            x2.push(b);
            y.push(a + 0.5 * b + 0.1 * noise() + 0.3 * (4.0 * std::f64::consts::PI * revs).sin());
            rpm.push(speed);
            tacho.push(if revs % 1.0 < 0.2 { 5.0 } else { 0.0 });
            revs += speed / 60.0 / FS;
        }
        let time = (0..ROWS).map(|n| n as f64 / FS).collect();
        [
            ("time_s", time),
            ("x1", x1),
            ("x2", x2),
            ("y", y),
            ("rpm", rpm),
            ("tacho_v", tacho),
        ]
        .into_iter()
        .map(|(name, column)| (name.to_string(), column))
        .collect()
    }

    fn job(columns: &[(String, Vec<f64>)], speed: SpeedChannel, fs: Option<f64>) -> RpmMapJob {
        let names = columns.iter().map(|c| c.0.clone()).collect();
        let data = columns.iter().map(|c| c.1.clone()).collect();
        let table = Arc::new(Table::new("<memory>", names, data));
        RpmMapJob {
            record: AnalysisRequest {
                welch: WelchRequest {
                    fs,
                    nperseg: Some(256),
                    ..WelchRequest::default()
                },
                ..AnalysisRequest::new(Data::Columns(table))
            },
            inputs: vec!["x1".into(), "x2".into()],
            output: "y".into(),
            speed,
            bins: RpmMapRequest {
                rpm_step: 100.0,
                range: None,
            },
            domain: MapDomain::Time,
            level: 0.95,
        }
    }

    fn tacho(level: Option<f64>) -> SpeedChannel {
        SpeedChannel {
            key: "tacho_v".into(),
            speed: Speed::Tacho {
                pulses_per_rev: 1,
                level,
            },
        }
    }

    /// Every row of the two maps the same bits (and the same segments).
    fn assert_same(a: &RpmMapResult, b: &RpmMapResult, what: &str) {
        assert_eq!(a.rows(), b.rows(), "{what}");
        assert_eq!(a.columns(), b.columns(), "{what}");
        let (mut ra, mut rb) = (Vec::new(), Vec::new());
        for r in 0..a.rows() {
            assert_eq!(a.row(r, &mut ra), b.row(r, &mut rb), "{what}: row {r}");
            let (ba, bb): (Vec<u64>, Vec<u64>) = (
                ra.iter().map(|v| v.to_bits()).collect(),
                rb.iter().map(|v| v.to_bits()).collect(),
            );
            assert_eq!(ba, bb, "{what}: row {r}");
        }
    }

    fn map(job: &RpmMapJob, budget: usize) -> RpmMapResult {
        job.stream_holding(&opener(&job.record), budget).unwrap()
    }

    #[test]
    fn the_tacho_route_is_the_speed_channel_route_with_the_tachos_speed() {
        // No time column, the rate given: the tacho's speed as `tacho_rpm` computes it is
        // the speed channel of the other route.
        let mut columns = run_up();
        columns.remove(0);
        let speed = miso_orders::tacho_rpm(&columns[4].1, FS, 1, None).unwrap();
        let held = map(&job(&columns, tacho(None), Some(FS)), HELD_SAMPLES);
        // Enough bins, most analysed: the comparison is not of empty maps.
        assert!(held.bins.len() >= 14, "{}", held.bins.len());
        assert!(held.bins.iter().filter(|b| b.result.is_some()).count() >= 14);
        let total: usize = held.bins.iter().map(|b| b.segments).sum();
        assert_eq!(total, (ROWS - 256) / 128 + 1);
        columns[3].1 = speed;
        let rpm = SpeedChannel {
            key: "rpm".into(),
            speed: Speed::Rpm,
        };
        let from_rpm = map(&job(&columns, rpm, Some(FS)), HELD_SAMPLES);
        assert_same(&held, &from_rpm, "tacho against its speed as a channel");
        // Not held (too long for the budget): read three times, the same map.
        let passes = map(&job(&columns, tacho(None), Some(FS)), 0);
        assert_same(&held, &passes, "held against three passes");
        // The level given, halfway as found; and the whole-record route.
        let given = map(&job(&columns, tacho(Some(2.5)), Some(FS)), HELD_SAMPLES);
        assert_same(&held, &given, "level given");
        let whole = job(&columns, tacho(None), Some(FS));
        let whole = whole.load(&opener(&whole.record)).unwrap();
        assert_same(&held, &whole, "whole record");
    }

    #[test]
    fn a_rate_from_the_time_column_gives_the_same_map_held_or_not() {
        let columns = run_up();
        let job = job(&columns, tacho(None), None);
        let held = map(&job, HELD_SAMPLES);
        assert!(held.bins.len() >= 14);
        assert_same(&held, &map(&job, 100_000), "a budget met halfway");
        assert_same(
            &held,
            &job.load(&opener(&job.record)).unwrap(),
            "whole record",
        );
    }
}

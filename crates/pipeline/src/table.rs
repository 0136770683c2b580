//! In-memory columns ([`Table`]) handed out as batches of rows, as a file's reader hands out
//! its own.

use miso_records::{
    Frames, Held, HeldSamples, MemorySource, ReadError, RecordInfo, Source, UniformTime,
};
use rayon::prelude::*;
use std::path::Path;
use std::sync::Arc;

/// Columns in memory, as a data frame holds them (every column the same length), or as the
/// rows of a C-ordered array.
#[derive(Debug, Clone)]
pub struct Table {
    /// How errors name the data (`<DataFrame>`, `<dict>`).
    pub source: String,
    /// One name per column.
    pub names: Vec<String>,
    /// The samples, column by column or frame by frame.
    pub samples: TableSamples,
    /// The column of sampling times (uniform to 0.1 %), if any: by default the first of
    /// `time_s`, `time`, `t` among the names, as for a CSV file.
    pub time: Option<usize>,
    /// The rate the data states (a recording read earlier), Hz.
    pub stated_rate: Option<f64>,
}

/// The samples of a [`Table`].
#[derive(Debug, Clone)]
pub enum TableSamples {
    /// One vector per column.
    Columns(Vec<Vec<f64>>),
    /// Row-major frames, one sample per column each, read where their owner keeps them.
    Frames(Frames<SharedFrames>),
}

/// Row-major samples whose owner (a numpy array) shares them with the table, read in place.
#[derive(Clone)]
pub struct SharedFrames(pub Arc<dyn AsRef<[f64]> + Send + Sync>);

impl AsRef<[f64]> for SharedFrames {
    fn as_ref(&self) -> &[f64] {
        (*self.0).as_ref()
    }
}

impl std::fmt::Debug for SharedFrames {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SharedFrames({} samples)", self.as_ref().len())
    }
}

impl HeldSamples for TableSamples {
    fn held(&self) -> Held<'_> {
        match self {
            TableSamples::Columns(columns) => columns.held(),
            TableSamples::Frames(frames) => frames.held(),
        }
    }
}

impl Table {
    /// Columns `columns` named `names`, the time column found by name.
    pub fn new(source: impl Into<String>, names: Vec<String>, columns: Vec<Vec<f64>>) -> Self {
        Self::of(source.into(), names, TableSamples::Columns(columns))
    }

    /// The frames of `width` samples of `frames` (`frames[r·width + c]` is row `r` of the
    /// column named `names[c]`; a partial last frame is left out), read in place: the
    /// layout of a C-ordered `(rows, width)` array.
    pub fn of_frames(
        source: impl Into<String>,
        names: Vec<String>,
        frames: SharedFrames,
        width: usize,
    ) -> Self {
        let frames = TableSamples::Frames(Frames { frames, width });
        Self::of(source.into(), names, frames)
    }

    /// `samples` named `names`, the time column found by name.
    fn of(source: String, names: Vec<String>, samples: TableSamples) -> Self {
        let time = RecordInfo {
            source: Source::new(Path::new(&source)),
            names: names.clone(),
            rows: 0,
        }
        .time_column();
        Table {
            source,
            names,
            samples,
            time,
            stated_rate: None,
        }
    }
}

/// Why in-memory columns cannot be streamed.
#[derive(Debug)]
pub enum TableError {
    /// What the in-memory source refuses (names that are not one per column).
    Read(ReadError),
    /// Columns of different lengths.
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
    /// A sample that is not finite.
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
}

/// The rate of a table's time column, checked uniform.
pub(crate) fn table_rate(table: &Table) -> Result<f64, ReadError> {
    let time = table.time.expect("a table with a time column");
    let source = Source::new(Path::new(&table.source));
    let mut clock = UniformTime::new(source, table.names[time].clone(), time);
    push_held_times(&mut clock, table.samples.held(), time)?;
    clock.finish()
}

/// Push every row of column `c` of `held` to `clock`, row `r` as line `r`: a column held as
/// such read in place, a column of frames gathered first.
pub(crate) fn push_held_times(
    clock: &mut UniformTime,
    held: Held<'_>,
    c: usize,
) -> Result<(), ReadError> {
    let gathered;
    let times = match held {
        Held::Columns(columns) => &columns[c][..],
        Held::Frames { .. } => {
            let mut times = Vec::new();
            held.extend_column(c, 0..held.rows(), &mut times);
            gathered = times;
            &gathered[..]
        }
    };
    let lines: Vec<u64> = (0..times.len() as u64).collect();
    clock.push_rows(times, &lines)
}

/// A shared [`Table`]'s samples, as a [`MemorySource`] holds them (nothing copied).
pub(crate) struct TableColumns(Arc<Table>);

impl HeldSamples for TableColumns {
    fn held(&self) -> Held<'_> {
        self.0.samples.held()
    }
}

/// A [`Table`] handed out as batches of rows, as a file's reader does: a [`MemorySource`]
/// of the shared table's columns. With `finite_only`, a non-finite sample is refused here
/// (with its column and row), else it is left to the estimator's policy.
pub(crate) fn table_source(
    table: Arc<Table>,
    finite_only: bool,
) -> Result<MemorySource<TableColumns>, TableError> {
    if let TableSamples::Columns(columns) = &table.samples {
        let rows = columns.first().map_or(0, Vec::len);
        for (name, column) in table.names.iter().zip(columns) {
            if column.len() != rows {
                return Err(TableError::ColumnLength {
                    source_name: table.source.clone(),
                    name: name.clone(),
                    rows: column.len(),
                    expected: rows,
                });
            }
        }
    }
    // The columns searched side by side (a table of millions of rows takes milliseconds per
    // column); the first bad sample of the first column that has one is reported, as a
    // search column by column would.
    let held = table.samples.held();
    let clean = match held {
        Held::Frames { frames, .. } => finite_only && miso_spectral::all_finite_parallel(frames),
        Held::Columns(_) => false,
    };
    let bad = table
        .names
        .par_iter()
        .enumerate()
        .map(|(c, name)| {
            let data_column = Some(name) != table.time.map(|t| &table.names[t]);
            if clean || !finite_only && data_column || c >= held.width() {
                return None;
            }
            first_non_finite_of(held, c).map(|(row, value)| (name, row, value))
        })
        .find_first(Option::is_some)
        .flatten();
    if let Some((name, row, value)) = bad {
        return Err(TableError::NotFinite {
            source_name: table.source.clone(),
            name: name.clone(),
            row,
            value,
        });
    }
    let names = table.names.clone();
    let source = table.source.clone();
    let (time, rate) = (table.time, table.stated_rate);
    let record = MemorySource::new(&source, names, TableColumns(table))
        .map_err(TableError::Read)?
        .with_time_column(time);
    Ok(match rate {
        Some(rate) => record.with_stated_rate(rate, "the recording's rate"),
        None => record,
    })
}

/// The row and value of the first non-finite sample of column `c` of `held`, if any.
fn first_non_finite_of(held: Held<'_>, c: usize) -> Option<(usize, f64)> {
    match held {
        Held::Columns(columns) => {
            miso_spectral::first_non_finite(&columns[c]).map(|row| (row, columns[c][row]))
        }
        Held::Frames { frames, width } => {
            miso_spectral::first_non_finite_in_frames(frames, width, c)
        }
    }
}

//! In-memory columns ([`Table`]) handed out as batches of rows, as a file's reader hands out
//! its own.

use miso_records::{MemorySource, ReadError, RecordInfo, Source};
use rayon::prelude::*;
use std::mem::MaybeUninit;
use std::path::Path;
use std::sync::Arc;

/// Columns in memory, as a data frame holds them: every column the same length.
#[derive(Debug, Clone)]
pub struct Table {
    /// How errors name the data (`<DataFrame>`, `<dict>`).
    pub source: String,
    /// One name per column.
    pub names: Vec<String>,
    /// The samples, column by column.
    pub columns: Vec<Vec<f64>>,
    /// The column of sampling times (uniform to 0.1 %), if any: by default the first of
    /// `time_s`, `time`, `t` among the names, as for a CSV file.
    pub time: Option<usize>,
    /// The rate the data states (a recording read earlier), Hz.
    pub stated_rate: Option<f64>,
}

impl Table {
    /// Columns `columns` named `names`, the time column found by name.
    pub fn new(source: impl Into<String>, names: Vec<String>, columns: Vec<Vec<f64>>) -> Self {
        let source = source.into();
        let time = RecordInfo {
            source: Source::new(Path::new(&source)),
            names: names.clone(),
            rows: 0,
        }
        .time_column();
        Table {
            source,
            names,
            columns,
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
    let mut clock = miso_records::UniformTime::new(source, table.names[time].clone(), time);
    let lines: Vec<u64> = (0..table.columns[time].len() as u64).collect();
    clock.push_rows(&table.columns[time], &lines)?;
    clock.finish()
}

/// The columns of row-major frames of `channels` samples each (`frames[r·channels + c]` is
/// row `r` of column `c`), as a numpy array of shape `(rows, channels)` in C order holds
/// them; a partial last frame is left out.
///
/// ```text
/// columns[c][r] = frames[r·channels + c]
/// ```
///
/// Copied in parallel by blocks of rows, into columns that are not zeroed first (a memset of
/// every column on one thread took as long as the copy on two).
///
/// ```
/// use miso_pipeline::request::columns_of_frames;
/// let columns = columns_of_frames(&[1.0, 10.0, 2.0, 20.0, 3.0, 30.0], 2);
/// assert_eq!(columns, [vec![1.0, 2.0, 3.0], vec![10.0, 20.0, 30.0]]);
/// ```
pub fn columns_of_frames(frames: &[f64], channels: usize) -> Vec<Vec<f64>> {
    const ROWS: usize = 4096;
    if channels == 0 {
        return Vec::new();
    }
    let rows = frames.len() / channels;
    let mut columns: Vec<Vec<f64>> = (0..channels).map(|_| Vec::with_capacity(rows)).collect();
    // Per block of rows, the part of every column it fills.
    let mut blocks: Vec<Vec<&mut [MaybeUninit<f64>]>> =
        (0..rows.div_ceil(ROWS)).map(|_| Vec::new()).collect();
    for column in &mut columns {
        let places = &mut column.spare_capacity_mut()[..rows];
        for (block, part) in blocks.iter_mut().zip(places.chunks_mut(ROWS)) {
            block.push(part);
        }
    }
    blocks
        .into_par_iter()
        .enumerate()
        .for_each(|(b, mut parts)| {
            let block = &frames[b * ROWS * channels..];
            for (r, frame) in block
                .chunks_exact(channels)
                .take(parts[0].len())
                .enumerate()
            {
                for (part, &value) in parts.iter_mut().zip(frame) {
                    part[r].write(value);
                }
            }
        });
    for column in &mut columns {
        // SAFETY: the blocks cover rows `0..rows` of every column (`chunks_mut` of the
        // first `rows` places), and each block wrote every place of its parts: its
        // `parts[0].len()` frames, all present (`rows · channels ≤ frames.len()`), one
        // value per column each.
        unsafe { column.set_len(rows) };
    }
    columns
}

/// A shared [`Table`]'s columns, as a [`MemorySource`] holds them (nothing copied).
pub(crate) struct TableColumns(Arc<Table>);

impl AsRef<[Vec<f64>]> for TableColumns {
    fn as_ref(&self) -> &[Vec<f64>] {
        &self.0.columns
    }
}

/// A [`Table`] handed out as batches of rows, as a file's reader does: a [`MemorySource`]
/// of the shared table's columns. With `finite_only`, a non-finite sample is refused here
/// (with its column and row), else it is left to the estimator's policy.
pub(crate) fn table_source(
    table: Arc<Table>,
    finite_only: bool,
) -> Result<MemorySource<TableColumns>, TableError> {
    let rows = table.columns.first().map_or(0, Vec::len);
    for (name, column) in table.names.iter().zip(&table.columns) {
        if column.len() != rows {
            return Err(TableError::ColumnLength {
                source_name: table.source.clone(),
                name: name.clone(),
                rows: column.len(),
                expected: rows,
            });
        }
    }
    // The columns searched side by side (a table of millions of rows takes milliseconds per
    // column); the first bad sample of the first column that has one is reported, as a
    // search column by column would.
    let bad = table
        .names
        .par_iter()
        .zip(&table.columns)
        .map(|(name, column)| {
            let data_column = Some(name) != table.time.map(|t| &table.names[t]);
            if !finite_only && data_column {
                return None;
            }
            miso_spectral::first_non_finite(column).map(|row| (name, row, column[row]))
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

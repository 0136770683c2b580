//! In-memory columns ([`Table`]) handed out as batches of rows, as a file's reader hands out
//! its own.

use miso_records::{MemorySource, ReadError, RecordInfo, Source};
use rayon::prelude::*;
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

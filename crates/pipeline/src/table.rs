//! In-memory columns ([`Table`]) handed out as batches of rows, as a file's reader hands out
//! its own.

use miso_records::{Piece, ReadError, RecordInfo, RecordSource, Source};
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
#[derive(Debug, Clone, PartialEq)]
pub enum TableError {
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

/// Rows per batch of a table.
const TABLE_BATCH: usize = 65536;

/// A [`Table`] handed out as batches of rows, as a file's reader does.
pub(crate) struct TableSource {
    table: Arc<Table>,
    pub(crate) names: Vec<String>,
    source: Source,
    rows: usize,
    at: usize,
    piece: [Piece; 1],
}

impl TableSource {
    /// The table's batches; with `finite_only`, a non-finite sample is refused here (with its
    /// column and row), else it is left to the estimator's policy.
    pub(crate) fn new(table: Arc<Table>, finite_only: bool) -> Result<Self, TableError> {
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
            let data_column = Some(name) != table.time.map(|t| &table.names[t]);
            if !finite_only && data_column {
                continue;
            }
            if let Some((row, &value)) = column.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(TableError::NotFinite {
                    source_name: table.source.clone(),
                    name: name.clone(),
                    row,
                    value,
                });
            }
        }
        Ok(TableSource {
            source: Source::new(Path::new(&table.source)),
            names: table.names.clone(),
            table,
            rows,
            at: 0,
            piece: [Piece::default()],
        })
    }
}

impl RecordSource for TableSource {
    fn info(&self) -> RecordInfo {
        RecordInfo {
            source: self.source.clone(),
            names: self.names.clone(),
            rows: self.at,
        }
    }

    fn next_batch(&mut self) -> miso_records::Result<Option<&[Piece]>> {
        if self.at >= self.rows {
            if self.rows == 0 {
                return Err(self.source.error(miso_records::ErrorKind::Empty));
            }
            return Ok(None);
        }
        let end = (self.at + TABLE_BATCH).min(self.rows);
        let piece = &mut self.piece[0];
        piece.clear(self.table.columns.len());
        for (column, values) in piece.columns.iter_mut().zip(&self.table.columns) {
            column.extend_from_slice(&values[self.at..end]);
        }
        piece.lines.extend(self.at as u64..end as u64);
        self.at = end;
        Ok(Some(&self.piece))
    }

    fn time_column(&self) -> Option<usize> {
        self.table.time
    }

    fn rename(&mut self, names: &[String]) -> miso_records::Result<()> {
        if names.len() != self.names.len() {
            return Err(self.source.error(miso_records::ErrorKind::NameCount {
                given: names.len() as u32,
                found: self.names.len() as u32,
                columns: Vec::new(),
            }));
        }
        self.names = names.to_vec();
        Ok(())
    }

    fn stated_rate(&self) -> Option<(f64, String)> {
        self.table
            .stated_rate
            .map(|rate| (rate, "the recording's rate".to_string()))
    }

    fn missing_rate(&self) -> ReadError {
        self.source.error(miso_records::ErrorKind::NoRate(
            "no time column (time_s, time or t) to tell the sampling rate".to_string(),
        ))
    }
}

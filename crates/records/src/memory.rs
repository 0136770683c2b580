//! Samples already in memory as a [`RecordSource`]: [`MemorySource`], of columns or of
//! row-major frames ([`Held`]).

use crate::batch::{Held, Piece, RecordInfo, Source};
use crate::error::{ErrorKind, ReadError, Result};
use crate::source::{rename_in, RecordSource};
use std::path::Path;

/// Rows per batch of columns in memory.
const MEMORY_BATCH: usize = 1 << 16;

/// What holds the samples of a [`MemorySource`]: columns (`Vec<Vec<f64>>`) or row-major
/// frames ([`Frames`]), or a shared table of either.
pub trait HeldSamples: Send {
    /// The samples, in their layout.
    fn held(&self) -> Held<'_>;
}

impl HeldSamples for Vec<Vec<f64>> {
    fn held(&self) -> Held<'_> {
        Held::Columns(self)
    }
}

/// Row-major frames of `width` samples held by `F` (a `Vec<f64>`, or a buffer shared with
/// another owner), as [`MemorySource`] reads them.
#[derive(Debug, Clone)]
pub struct Frames<F> {
    /// The samples, frame by frame.
    pub frames: F,
    /// Samples per frame.
    pub width: usize,
}

impl<F: AsRef<[f64]> + Send> HeldSamples for Frames<F> {
    fn held(&self) -> Held<'_> {
        Held::Frames {
            frames: self.frames.as_ref(),
            width: self.width,
        }
    }
}

/// Named columns of `f64` in memory (a data frame's, a dict's, a recording read earlier, the
/// columns of a C-ordered array) handed out in batches of rows, as a file's reader hands out
/// its own: the record of an analysis of data that is not a file.
///
/// The rate is the time column's (found by name, `time_s`, `time` or `t`, as for a CSV
/// file, and checked uniform by the analysis) or the one [stated](Self::with_rate). `C` is
/// anything that holds the samples ([`HeldSamples`]: `Vec<Vec<f64>>`, [`Frames`], or a
/// shared table), so nothing is copied but one batch at a time.
///
/// ```
/// use miso_records::{MemorySource, RecordSource};
/// let columns = vec![vec![1.0, 2.0, 3.0], vec![0.5, 0.25, 0.125]];
/// let mut record = MemorySource::new("<data>", vec!["a_m".into(), "b_n".into()], columns)
///     .unwrap()
///     .with_rate(100.0);
/// assert_eq!(record.stated_rate().unwrap().0, 100.0);
/// let batch = record.next_batch().unwrap().unwrap();
/// assert_eq!(batch[0].columns[1], [0.5, 0.25, 0.125]);
/// assert!(record.next_batch().unwrap().is_none());
///
/// // The same columns as the rows of a C-ordered array.
/// use miso_records::Frames;
/// let frames = Frames { frames: vec![1.0, 0.5, 2.0, 0.25, 3.0, 0.125], width: 2 };
/// let mut record = MemorySource::new("<array>", vec!["a_m".into(), "b_n".into()], frames).unwrap();
/// assert_eq!(record.next_batch().unwrap().unwrap()[0].columns[1], [0.5, 0.25, 0.125]);
/// ```
pub struct MemorySource<C = Vec<Vec<f64>>> {
    columns: C,
    names: Vec<String>,
    source: Source,
    time: Option<usize>,
    rate: Option<(f64, String)>,
    rows: usize,
    at: usize,
    piece: [Piece; 1],
}

impl<C: HeldSamples> MemorySource<C> {
    /// `columns`, one per name, every one as long as the first, named `source` in errors
    /// (`<DataFrame>`, `<dict>`): [`ErrorKind::NameCount`] for names that are not one per
    /// column, [`ErrorKind::ColumnLength`] for a column whose length differs.
    pub fn new(source: &str, names: Vec<String>, columns: C) -> Result<Self> {
        let source = Source::new(Path::new(source));
        let held = columns.held();
        if held.width() != names.len() {
            return Err(source.error(ErrorKind::NameCount {
                given: names.len() as u32,
                found: held.width() as u32,
                columns: Vec::new(),
            }));
        }
        let rows = held.rows();
        if let Some((name, c)) = names
            .iter()
            .zip(0..)
            .find(|&(_, c)| held.rows_of(c) != rows)
        {
            return Err(source.error(ErrorKind::ColumnLength {
                name: name.as_str().into(),
                rows: held.rows_of(c) as u64,
                expected: rows as u64,
            }));
        }
        let time = RecordInfo {
            source: source.clone(),
            names: names.clone(),
            rows: 0,
        }
        .time_column();
        Ok(MemorySource {
            columns,
            names,
            source,
            time,
            rate: None,
            rows,
            at: 0,
            piece: [Piece::default()],
        })
    }

    /// The same columns with the time column `time` (an index into the names) instead of
    /// the one found by name; `None`: no time column.
    pub fn with_time_column(mut self, time: Option<usize>) -> Self {
        self.time = time.filter(|&c| c < self.names.len());
        self
    }

    /// The same columns at the stated rate `fs` (Hz), as a file's header states one.
    pub fn with_rate(self, fs: f64) -> Self {
        self.with_stated_rate(fs, "the stated rate")
    }

    /// [`with_rate`](Self::with_rate), saying what states it ("the recording's rate").
    pub fn with_stated_rate(mut self, fs: f64, what: &str) -> Self {
        self.rate = Some((fs, what.to_string()));
        self
    }

    /// The samples held.
    pub fn held(&self) -> Held<'_> {
        self.columns.held()
    }

    /// The rows of the next batch, moving past them; `None` after the last
    /// ([`ErrorKind::Empty`] for a table without rows).
    fn next_rows(&mut self) -> Result<Option<std::ops::Range<usize>>> {
        if self.at >= self.rows {
            if self.rows == 0 {
                return Err(self.source.error(ErrorKind::Empty));
            }
            return Ok(None);
        }
        let rows = self.at..(self.at + MEMORY_BATCH).min(self.rows);
        self.at = rows.end;
        Ok(Some(rows))
    }
}

impl<C: HeldSamples> RecordSource for MemorySource<C> {
    fn info(&self) -> RecordInfo {
        RecordInfo {
            source: self.source.clone(),
            names: self.names.clone(),
            rows: self.at,
        }
    }

    fn next_batch(&mut self) -> Result<Option<&[Piece]>> {
        let Some(rows) = self.next_rows()? else {
            return Ok(None);
        };
        fill(&mut self.piece[0], self.columns.held(), rows);
        Ok(Some(&self.piece))
    }

    /// The next batch straight into `spare`'s first piece, without the copy of the
    /// default (the batch is already a copy of the columns).
    fn next_owned_batch(&mut self, mut spare: Vec<Piece>) -> Result<Option<Vec<Piece>>> {
        let Some(rows) = self.next_rows()? else {
            return Ok(None);
        };
        spare.resize_with(1, Piece::default);
        fill(&mut spare[0], self.columns.held(), rows);
        Ok(Some(spare))
    }

    fn take_held(&mut self) -> Option<Held<'_>> {
        if self.at > 0 || self.rows == 0 {
            return None;
        }
        self.at = self.rows;
        Some(self.columns.held())
    }

    fn time_column(&self) -> Option<usize> {
        self.time
    }

    fn stated_rate(&self) -> Option<(f64, String)> {
        self.rate.clone()
    }

    fn missing_rate(&self) -> ReadError {
        self.source.error(ErrorKind::NoRate(
            "no time column (time_s, time or t) to tell the sampling rate".to_string(),
        ))
    }

    fn rename(&mut self, names: &[String]) -> Result<()> {
        rename_in(&self.source, &mut self.names, names, Vec::new())
    }
}

/// Make `piece` the rows `rows` of the samples `held`.
fn fill(piece: &mut Piece, held: Held<'_>, rows: std::ops::Range<usize>) {
    piece.clear(held.width());
    for (c, column) in piece.columns.iter_mut().enumerate() {
        held.extend_column(c, rows.clone(), column);
    }
    piece.lines.extend(rows.start as u64..rows.end as u64);
}

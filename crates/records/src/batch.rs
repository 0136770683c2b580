//! What every reader hands out, and the checks shared by all of them: where the data came
//! from ([`Source`]), the record's names and row count ([`RecordInfo`]), rows column by
//! column ([`Piece`]), or every sample whole where a source holds them in memory already
//! ([`Held`]), the choice of a column by name ([`resolve_column`]) and the check of a time
//! column ([`UniformTime`]).

use crate::error::{ChannelRef, ErrorKind, Position, ReadError, Result};
use std::fmt;
use std::path::{Path, PathBuf};

/// Names of a time column, in order of preference.
pub const TIME_COLUMNS: [&str; 3] = ["time_s", "time", "t"];

/// Where the data came from, for messages.
#[derive(Debug, Clone)]
pub struct Source(PathBuf);

impl Source {
    /// A file path, or `-` for standard input.
    pub fn new(path: &Path) -> Self {
        Source(path.to_path_buf())
    }

    /// The path (`-` for standard input).
    pub fn path(&self) -> &Path {
        &self.0
    }

    /// Its bytes: standard input for `-`, else the file opened, with the file's size when
    /// it is a regular file (`None` for standard input, a pipe or a device). A file that
    /// cannot be opened is an error naming it.
    pub fn open_reader(&self) -> Result<(Box<dyn std::io::Read + Send>, Option<u64>)> {
        if self.is_stdin() {
            return Ok((Box::new(std::io::stdin()), None));
        }
        let file = std::fs::File::open(&self.0).map_err(|err| self.io("cannot open", err))?;
        let metadata = file.metadata().map_err(|err| self.io("cannot open", err))?;
        Ok((Box::new(file), metadata.is_file().then_some(metadata.len())))
    }

    /// The file mapped into memory, if it is a regular file of at least `at_least` bytes
    /// that can be mapped; `None` for standard input, anything smaller or not a regular
    /// file, or a mapping the system refuses (read it then).
    pub(crate) fn map_file(&self, at_least: u64) -> Result<Option<crate::mapped::MappedFile>> {
        // Told from the path first, without opening it: opening a named pipe takes its
        // writer, which a second open (to read it instead) would then wait for in vain.
        let regular =
            |metadata: &std::fs::Metadata| metadata.is_file() && metadata.len() >= at_least;
        if self.is_stdin() || !std::fs::metadata(&self.0).is_ok_and(|m| regular(&m)) {
            return Ok(None);
        }
        let file = std::fs::File::open(&self.0).map_err(|err| self.io("cannot open", err))?;
        let metadata = file.metadata().map_err(|err| self.io("cannot open", err))?;
        if !regular(&metadata) {
            return Ok(None);
        }
        Ok(crate::mapped::MappedFile::map(&file, metadata.len()))
    }

    /// Whether this is standard input.
    pub fn is_stdin(&self) -> bool {
        self.0 == Path::new("-")
    }

    /// An error of `kind` about the whole file.
    pub fn error(&self, kind: ErrorKind) -> ReadError {
        ReadError::file(&self.0, kind)
    }

    /// An error of `kind` at `position`.
    pub fn error_at(&self, position: Position, kind: ErrorKind) -> ReadError {
        ReadError::new(&self.0, position, kind)
    }

    /// A file-level [`ErrorKind::Invalid`] error with this message.
    pub fn invalid(&self, message: impl Into<String>) -> ReadError {
        self.error(ErrorKind::Invalid(message.into()))
    }

    /// An I/O error while doing `what` ("cannot open", "cannot read").
    pub fn io(&self, what: &str, err: std::io::Error) -> ReadError {
        // An `Io` error (its kind kept, so that a front end can tell a missing file).
        let err = std::io::Error::new(err.kind(), format!("{what}: {err}"));
        self.error(ErrorKind::Io(err))
    }
}

impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_stdin() {
            f.write_str("<stdin>")
        } else {
            write!(f, "{}", self.0.display())
        }
    }
}

/// What is known about a record without holding its samples: source, names, row count.
#[derive(Debug, Clone)]
pub struct RecordInfo {
    /// Where it came from.
    pub source: Source,
    /// Column names, in file order.
    pub names: Vec<String>,
    /// Data rows read.
    pub rows: usize,
}

impl RecordInfo {
    /// Rows (samples per column).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Index of the time column, if there is one (`time_s`, `time` or `t`).
    pub fn time_column(&self) -> Option<usize> {
        time_column(&self.names)
    }

    /// Resolve a column given by name or by 1-based index.
    pub fn column(&self, key: &str) -> Result<usize> {
        resolve_column(&self.source, &self.names, key)
    }
}

fn time_column(names: &[String]) -> Option<usize> {
    TIME_COLUMNS
        .iter()
        .find_map(|time| names.iter().position(|name| name == time))
}

/// The index of the column `key` of `names`: a name, or a 1-based number.
pub fn resolve_column(source: &Source, names: &[String], key: &str) -> Result<usize> {
    if let Some(index) = names.iter().position(|name| name == key) {
        return Ok(index);
    }
    if let Ok(number) = key.parse::<usize>() {
        if (1..=names.len()).contains(&number) {
            return Ok(number - 1);
        }
        return Err(source.error(ErrorKind::Channel(format!(
            "column {number} does not exist: the file has {} columns ({})",
            names.len(),
            names.join(", ")
        ))));
    }
    Err(source.error(ErrorKind::Channel(format!(
        "unknown column '{key}' (columns: {})",
        names.join(", ")
    ))))
}

/// Relative deviation from the running mean step at which a step is refused at once.
const GROSS_STEP: f64 = 1e-2;
/// Relative deviation from the final mean step that any step may have.
const UNIFORM_STEP: f64 = 1e-3;

/// The sampling rate of a time column, checked row by row as a stream goes by.
///
/// Accepted exactly when every time is after the previous one and every step is within
/// 0.1 % of the mean step `(t_last − t_0)/(n − 1)`; then `fs = (n − 1)/(t_last − t_0)`.
/// The mean step is only known at the end, so the check is in two parts:
///
/// * at each row, a time that does not increase, or a step more than 1 % away from the mean
///   of the steps so far (a dropped or repeated sample, a jump), is refused at that row, at
///   once; a file that passes the 0.1 % rule never trips this, because the running mean is
///   then itself within 0.1 % of the final mean;
/// * at the end, the smallest and the largest step are compared with the mean step; the
///   error names the row of the step that is furthest off.
#[derive(Debug, Clone)]
pub struct UniformTime {
    source: Source,
    name: String,
    column: usize,
    rows: u64,
    first: f64,
    first_line: u64,
    previous: f64,
    smallest: (f64, u64),
    largest: (f64, u64),
}

impl UniformTime {
    /// A check of column `column` (0-based) named `name` of `source`.
    pub fn new(source: Source, name: String, column: usize) -> Self {
        UniformTime {
            source,
            name,
            column,
            rows: 0,
            first: 0.0,
            first_line: 0,
            previous: 0.0,
            smallest: (f64::INFINITY, 0),
            largest: (f64::NEG_INFINITY, 0),
        }
    }

    /// An error at `line` of the time column.
    fn error(&self, line: u64, message: String) -> ReadError {
        self.error_kind(line, ErrorKind::NonUniform(message))
    }

    /// An error of `kind` at `line` of the time column.
    fn error_kind(&self, line: u64, kind: ErrorKind) -> ReadError {
        self.source.error_at(
            Position::Text {
                line,
                column: Some(ChannelRef::new(self.column, self.name.clone())),
            },
            kind,
        )
    }

    /// The times `times` of the next rows, at file lines `lines` (as many).
    ///
    /// The same as [`push`](Self::push) row by row, in one pass without a branch per row
    /// where every row passes: the checks of all rows are folded into one flag, and the
    /// smallest and largest step into two running values whose lines are looked up only
    /// where they change. Where some row fails, the rows are pushed one by one, from the
    /// state before them, for that row's error.
    pub fn push_rows(&mut self, times: &[f64], lines: &[u64]) -> Result<()> {
        let rows = times.len().min(lines.len());
        // The first two rows of the column set the start and the first step.
        let head = (2u64.saturating_sub(self.rows) as usize).min(rows);
        for (&t, &line) in times[..head].iter().zip(&lines[..head]) {
            self.push(t, line)?;
        }
        let (times, lines) = (&times[head..rows], &lines[head..rows]);
        let Some(&last) = times.last() else {
            return Ok(());
        };
        let mut fails = false;
        let (mut smallest, mut largest) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut previous = self.previous;
        let mut steps = (self.rows - 1) as f64;
        for &t in times {
            // `push`'s tests as written there (a NaN fails neither, as it does not there).
            let here = t - previous;
            let span = previous - self.first;
            fails |= (t <= previous) | ((here * steps - span).abs() > GROSS_STEP * span);
            smallest = if here < smallest { here } else { smallest };
            largest = if here > largest { here } else { largest };
            previous = t;
            steps += 1.0;
        }
        if fails {
            for (&t, &line) in times.iter().zip(lines) {
                self.push(t, line)?;
            }
            return Ok(());
        }
        // The first row whose step is `step` (the one `push` would have kept).
        let line_of = |step: f64| {
            let mut previous = self.previous;
            for (&t, &line) in times.iter().zip(lines) {
                if t - previous == step {
                    return line;
                }
                previous = t;
            }
            unreachable!("a step of the rows is theirs")
        };
        if smallest < self.smallest.0 {
            self.smallest = (smallest, line_of(smallest));
        }
        if largest > self.largest.0 {
            self.largest = (largest, line_of(largest));
        }
        self.previous = last;
        self.rows += times.len() as u64;
        Ok(())
    }

    /// The time `t` of the next row, at file line `line`.
    #[inline]
    pub fn push(&mut self, t: f64, line: u64) -> Result<()> {
        if self.rows == 0 {
            self.first = t;
            self.first_line = line;
        } else {
            if t <= self.previous {
                return Err(self.error(
                    line,
                    format!(
                        "time {t} is not after the previous {} (time must increase)",
                        self.previous
                    ),
                ));
            }
            let here = t - self.previous;
            if self.rows >= 2 {
                // |here − mean| > GROSS_STEP·mean with mean = span/(rows − 1), multiplied
                // through by rows − 1 so that a row costs no division.
                let span = self.previous - self.first;
                let steps = (self.rows - 1) as f64;
                if (here * steps - span).abs() > GROSS_STEP * span {
                    let mean = span / steps;
                    return Err(self.error_kind(
                        line,
                        ErrorKind::TimeStep {
                            step: here,
                            mean,
                            so_far: true,
                        },
                    ));
                }
            }
            if here < self.smallest.0 {
                self.smallest = (here, line);
            }
            if here > self.largest.0 {
                self.largest = (here, line);
            }
        }
        self.previous = t;
        self.rows += 1;
        Ok(())
    }

    /// The sampling rate, once every row is in.
    pub fn finish(&self) -> Result<f64> {
        if self.rows < 2 {
            return Err(self.error(
                self.first_line,
                "one sample is not enough to tell the sampling rate".to_string(),
            ));
        }
        let step = (self.previous - self.first) / (self.rows - 1) as f64;
        let low = step - self.smallest.0;
        let high = self.largest.0 - step;
        let (deviation, (here, line)) = if high >= low {
            (high, self.largest)
        } else {
            (low, self.smallest)
        };
        if deviation > UNIFORM_STEP * step {
            return Err(self.error_kind(
                line,
                ErrorKind::TimeStep {
                    step: here,
                    mean: step,
                    so_far: false,
                },
            ));
        }
        Ok(1.0 / step)
    }
}

/// Rows of one stretch of a batch, column by column.
#[derive(Debug, Default, Clone)]
pub struct Piece {
    /// `columns[c][row]`.
    pub columns: Vec<Vec<f64>>,
    /// 1-based file line of each row (for binary formats, the 0-based frame index).
    pub lines: Vec<u64>,
    /// Lines of text in the stretch (rows and empty lines).
    pub(crate) newlines: u64,
    /// Scratch: positions of the delimiters and line ends of the stretch (see [`find_marks`]).
    pub(crate) marks: Vec<u32>,
    /// Scratch: the stretch's numbers row by row (see [`RowMajor`]), before they are split
    /// into `columns`.
    pub(crate) row_major: Vec<f64>,
}

impl Piece {
    /// Rows in the piece.
    pub fn rows(&self) -> usize {
        self.lines.len()
    }

    /// Make this piece a copy of `other`, in the storage it already has.
    pub fn copy_from(&mut self, other: &Piece) {
        self.columns.resize_with(other.columns.len(), Vec::new);
        for (column, source) in self.columns.iter_mut().zip(&other.columns) {
            column.clear();
            column.extend_from_slice(source);
        }
        self.lines.clear();
        self.lines.extend_from_slice(&other.lines);
        self.newlines = other.newlines;
    }

    /// Empty the piece for `columns` columns, keeping its storage (for readers of other
    /// formats, which fill `columns` and `lines` themselves).
    pub fn clear(&mut self, columns: usize) {
        self.columns.resize_with(columns, Vec::new);
        for column in &mut self.columns {
            column.clear();
        }
        self.lines.clear();
        self.newlines = 0;
    }
}

/// Samples in memory, in the layout of whatever holds them.
#[derive(Debug, Clone, Copy)]
pub enum Held<'a> {
    /// One slice per column (a data frame's columns, a dict's values).
    Columns(&'a [Vec<f64>]),
    /// Row-major frames of `width` samples, as a C-ordered `(rows, width)` array holds them:
    /// `frames[r·width + c]` is row `r` of column `c` (a partial last frame is left out).
    Frames {
        /// The samples, frame by frame.
        frames: &'a [f64],
        /// Samples per frame: the number of columns.
        width: usize,
    },
}

impl Held<'_> {
    /// Columns held.
    pub fn width(&self) -> usize {
        match *self {
            Held::Columns(columns) => columns.len(),
            Held::Frames { width, .. } => width,
        }
    }

    /// Rows of the first column (none without columns).
    pub fn rows(&self) -> usize {
        if self.width() == 0 {
            0
        } else {
            self.rows_of(0)
        }
    }

    /// Rows of column `c`.
    pub(crate) fn rows_of(&self, c: usize) -> usize {
        match *self {
            Held::Columns(columns) => columns[c].len(),
            Held::Frames { frames, width } => frames.len() / width,
        }
    }

    /// Append rows `rows` of column `c` to `out`.
    pub fn extend_column(&self, c: usize, rows: std::ops::Range<usize>, out: &mut Vec<f64>) {
        match *self {
            Held::Columns(columns) => out.extend_from_slice(&columns[c][rows]),
            Held::Frames { frames, width } => {
                let block = &frames[rows.start * width..rows.end * width];
                out.extend(block.iter().skip(c).step_by(width));
            }
        }
    }
}

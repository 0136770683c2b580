//! Readers for recorded channels: CSV with a header row (file or stdin).
//!
//! Every error names the source and, where it applies, the line (1-based, as an editor shows
//! it) and the column (1-based, with its name).

use anyhow::{bail, Context, Result};
use std::fmt;
use std::io::Read;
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

    fn is_stdin(&self) -> bool {
        self.0 == Path::new("-")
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

/// Channels read column by column, with their names.
#[derive(Debug, Clone)]
pub struct Table {
    /// Where it came from.
    pub source: Source,
    /// Column names, in file order.
    pub names: Vec<String>,
    /// Column data, `columns[c][row]`.
    pub columns: Vec<Vec<f64>>,
    /// 1-based file line of each data row (for messages about a row).
    pub lines: Vec<u64>,
}

impl Table {
    /// Rows (samples per column).
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// Index of the time column, if there is one (`time_s`, `time` or `t`).
    pub fn time_column(&self) -> Option<usize> {
        TIME_COLUMNS
            .iter()
            .find_map(|time| self.names.iter().position(|name| name == time))
    }

    /// Resolve a column given by name or by 1-based index.
    pub fn column(&self, key: &str) -> Result<usize> {
        if let Some(index) = self.names.iter().position(|name| name == key) {
            return Ok(index);
        }
        if let Ok(number) = key.parse::<usize>() {
            if (1..=self.names.len()).contains(&number) {
                return Ok(number - 1);
            }
            bail!(
                "{}: column {number} does not exist: the file has {} columns ({})",
                self.source,
                self.names.len(),
                self.names.join(", ")
            );
        }
        bail!(
            "{}: unknown column '{key}' (columns: {})",
            self.source,
            self.names.join(", ")
        )
    }

    /// Sampling frequency from the time column: `fs = (n − 1)/(t_last − t_0)`.
    ///
    /// The time must increase at every row and be uniform: every step within 0.1 % of the
    /// mean step (generous for rounded time stamps, strict enough to catch a dropped sample).
    pub fn sample_rate_from_time(&self, time: usize) -> Result<f64> {
        let t = &self.columns[time];
        let name = &self.names[time];
        let position = |row: usize| {
            format!(
                "{}:{}:{} (column '{name}')",
                self.source,
                self.lines[row],
                time + 1
            )
        };
        if t.len() < 2 {
            bail!(
                "{}: one sample is not enough to tell the sampling rate",
                position(0)
            );
        }
        for row in 1..t.len() {
            if t[row] <= t[row - 1] {
                bail!(
                    "{}: time {} is not after the previous {} (time must increase)",
                    position(row),
                    t[row],
                    t[row - 1]
                );
            }
        }
        let step = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
        for row in 1..t.len() {
            let here = t[row] - t[row - 1];
            if (here - step).abs() > 1e-3 * step {
                bail!(
                    "{}: time step {here} s differs from the mean step {step} s by {:.1} % (sampling must be uniform; resample, or give --fs to ignore the time column)",
                    position(row),
                    100.0 * (here - step).abs() / step
                );
            }
        }
        Ok(1.0 / step)
    }
}

/// Read a CSV file (or stdin for `-`) with a header row into columns of finite numbers.
pub fn read_csv(path: &Path) -> Result<Table> {
    let source = Source::new(path);
    let reader: Box<dyn Read> = if source.is_stdin() {
        Box::new(std::io::stdin().lock())
    } else {
        let file = std::fs::File::open(path).with_context(|| format!("{source}: cannot open"))?;
        Box::new(file)
    };
    parse_csv(source, reader)
}

fn parse_csv(source: Source, reader: Box<dyn Read>) -> Result<Table> {
    let mut csv = csv::ReaderBuilder::new()
        .has_headers(false)
        .trim(csv::Trim::All)
        .flexible(true)
        .buffer_capacity(1 << 16)
        .from_reader(reader);
    let mut record = csv::ByteRecord::new();
    let has_header = csv
        .read_byte_record(&mut record)
        .map_err(|err| csv_error(&source, err))?;
    if !has_header {
        bail!("{source}: the file is empty; expected a header row of column names");
    }
    let header_line = record.position().map_or(1, |p| p.line());
    let mut names = Vec::with_capacity(record.len());
    for (index, field) in record.iter().enumerate() {
        let name = std::str::from_utf8(field).map_err(|_| {
            anyhow::anyhow!(
                "{source}:{header_line}:{}: column name is not valid UTF-8",
                index + 1
            )
        })?;
        if name.is_empty() {
            bail!("{source}:{header_line}:{}: empty column name", index + 1);
        }
        if let Some(first) = names.iter().position(|n: &String| n == name) {
            bail!(
                "{source}:{header_line}:{}: duplicate column name '{name}' (also column {})",
                index + 1,
                first + 1
            );
        }
        names.push(name.to_string());
    }
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    let mut lines = Vec::new();
    while csv
        .read_byte_record(&mut record)
        .map_err(|err| csv_error(&source, err))?
    {
        let line = record.position().map_or(0, |p| p.line());
        lines.push(line);
        if record.len() != names.len() {
            bail!(
                "{source}:{line}: {} fields, but the header has {} (ragged row)",
                record.len(),
                names.len()
            );
        }
        for (index, (field, column)) in record.iter().zip(&mut columns).enumerate() {
            column.push(parse_number(field).map_err(|problem| {
                anyhow::anyhow!(
                    "{source}:{line}:{}: column '{}': {problem}",
                    index + 1,
                    names[index]
                )
            })?);
        }
    }
    if lines.is_empty() {
        bail!("{source}: no data rows after the header");
    }
    Ok(Table {
        source,
        names,
        columns,
        lines,
    })
}

/// Parse one finite number, or say what is wrong with the cell.
fn parse_number(field: &[u8]) -> std::result::Result<f64, String> {
    if field.is_empty() {
        return Err("empty cell".into());
    }
    let text = std::str::from_utf8(field).map_err(|_| "cell is not valid UTF-8".to_string())?;
    match text.parse::<f64>() {
        Ok(value) if value.is_finite() => Ok(value),
        Ok(_) => Err(format!(
            "value '{text}' is not finite (NaN and Inf are not data)"
        )),
        Err(_) => Err(format!("cannot read '{text}' as a number")),
    }
}

fn csv_error(source: &Source, err: csv::Error) -> anyhow::Error {
    match err.kind() {
        csv::ErrorKind::Io(io) => anyhow::anyhow!("{source}: cannot read: {io}"),
        csv::ErrorKind::Utf8 { pos, .. } => match pos {
            Some(pos) => anyhow::anyhow!("{source}:{}: not valid UTF-8", pos.line()),
            None => anyhow::anyhow!("{source}: not valid UTF-8"),
        },
        _ => match err.position() {
            Some(pos) => anyhow::anyhow!("{source}:{}: {err}", pos.line()),
            None => anyhow::anyhow!("{source}: {err}"),
        },
    }
}

//! The lines before the data: the header row (column names, units in brackets, the
//! delimiter), a units row, the decimal mark, `#` metadata lines and the time column.

use super::number::{parse_number, unquote};
use super::{delimiter_name, trim_cr, CsvStream, BATCH_BYTES};
use crate::batch::RecordInfo;
use crate::error::{ChannelRef, ErrorKind, Position, Result};

/// The delimiter of a header line (see
/// [`CsvOptions::delimiter`](super::CsvOptions::delimiter)), or why it is ambiguous.
fn detect_delimiter(header: &[u8]) -> std::result::Result<u8, ErrorKind> {
    let count = |d: u8| header.iter().filter(|&&b| b == d).count();
    match (count(b','), count(b';'), count(b'\t')) {
        (0, 0, 0) => Ok(b','),
        (0, _, 0) => Ok(b';'),
        (0, 0, _) => Ok(b'\t'),
        (0, _, _) => Err(ErrorKind::AmbiguousDelimiter),
        _ => Ok(b','),
    }
}

impl CsvStream {
    pub(super) fn read_header(&mut self) -> Result<()> {
        let source = self.source.clone();
        self.fill(BATCH_BYTES)?;
        let empty = self.text.is_empty();
        for skipped in 0..self.options.skip_rows {
            if !self.skip_line()? {
                if empty {
                    return Err(
                        source.invalid("the file is empty; expected a header row of column names")
                    );
                }
                return Err(source.error(ErrorKind::EndsInSkippedRows {
                    skipped,
                    skip_rows: self.options.skip_rows,
                }));
            }
        }
        // Skip empty lines (and comment lines) before the header, as the csv crate does; `#`
        // lines there are a metadata block (which may give the rate), whatever the comment
        // character.
        //
        // The last `#` line is the header where the first other line is already numbers
        // (`numpy.savetxt(header=…)` writes `# time_s,a,b`).
        let mut last_metadata: Option<(Vec<u8>, u64)> = None;
        let (header, header_line, end) = loop {
            let end = self.line_end(0)?;
            let stop = end.unwrap_or(self.text.len());
            let line = trim_cr(&self.text[..stop]).to_vec();
            let comment =
                self.options.comment.is_some() && line.first() == self.options.comment.as_ref();
            let metadata = line.first() == Some(&b'#');
            if metadata {
                self.metadata_line(&line);
                last_metadata = Some((line[1..].trim_ascii().to_vec(), self.next_line));
            }
            if !line.is_empty() && !comment && !metadata {
                if let Some((names, at)) = last_metadata.take() {
                    let numbers = line
                        .split(|&b| matches!(b, b',' | b';' | b'\t'))
                        .all(|field| parse_number(unquote(field)).is_ok());
                    if numbers && !names.is_empty() {
                        break (names, at, None);
                    }
                }
                break (line, self.next_line, Some(stop));
            }
            if end.is_none() {
                if empty {
                    return Err(
                        source.invalid("the file is empty; expected a header row of column names")
                    );
                }
                return Err(source.invalid(
                    "no header row of column names (only empty, skipped or comment lines)",
                ));
            }
            self.text.drain(..stop + 1);
            self.next_line += 1;
        };
        let at_header = |column: Option<usize>, message: String| {
            source.error_at(
                Position::Text {
                    line: header_line,
                    column: column.map(|c| ChannelRef::new(c, "")),
                },
                ErrorKind::Invalid(message),
            )
        };
        if self.options.delimiter.is_none() {
            self.delimiter = detect_delimiter(&header).map_err(|kind| {
                source.error_at(
                    Position::Text {
                        line: header_line,
                        column: None,
                    },
                    kind,
                )
            })?;
        }
        let mut csv = csv::ReaderBuilder::new()
            .has_headers(false)
            .delimiter(self.delimiter)
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(&header[..]);
        let mut record = csv::ByteRecord::new();
        if !csv
            .read_byte_record(&mut record)
            .map_err(|err| at_header(None, err.to_string()))?
        {
            return Err(source.invalid("the file is empty; expected a header row of column names"));
        }
        let count = record.len();
        self.fields = count;
        // An unnamed first column is an index (`DataFrame.to_csv()` writes one by default),
        // an unnamed last one the empty field after a delimiter that ends every line.
        self.index_column = count > 1 && record[0].is_empty();
        self.trailing_delimiter =
            count > 1 + usize::from(self.index_column) && record[count - 1].is_empty();
        let named = usize::from(self.index_column)..count - usize::from(self.trailing_delimiter);
        for index in named {
            let field = &record[index];
            let text = std::str::from_utf8(field).map_err(|_| {
                at_header(Some(index), "column name is not valid UTF-8".to_string())
            })?;
            if text.is_empty() {
                return Err(at_header(Some(index), "empty column name".to_string()));
            }
            let (name, unit) = split_unit(text);
            if let Some(first) = self.names.iter().position(|n| n == name) {
                return Err(at_header(
                    Some(index),
                    format!("duplicate column name '{name}' (also column {})", first + 1),
                ));
            }
            self.names.push(name.to_string());
            self.units.push(unit.to_string());
        }
        if self.index_column {
            self.notes.push((
                "index column".to_string(),
                "the unnamed first column (row labels, as pandas writes them) is skipped"
                    .to_string(),
            ));
        }
        if self.trailing_delimiter {
            self.notes.push((
                "trailing delimiter".to_string(),
                "every line ends with a delimiter: the empty last field is ignored".to_string(),
            ));
        }
        if let Some(end) = end {
            let consumed = (end + 1).min(self.text.len());
            self.text.drain(..consumed);
            self.next_line += 1;
        } else {
            self.notes.push((
                "header".to_string(),
                format!("the column names are the '#' line {header_line}"),
            ));
        }
        for _ in 1..self.options.header_rows {
            if !self.skip_line()? {
                return Err(source.invalid("no data rows after the header"));
            }
        }
        if self.options.header_rows == 1 {
            self.units_row()?;
        }
        self.decimal_mark(header_line)?;
        self.time = self.find_time();
        if let Some((rate, from)) = &self.stated_rate {
            self.notes
                .push(("sample rate".to_string(), format!("{rate} Hz, from {from}")));
        }
        Ok(())
    }

    /// Take a units row right under the header (`s,m/s2,m/s2,N`, as DIAdem, Dewesoft and
    /// LabVIEW export it): a line of as many fields as the header, none of them a number
    /// and at least one not empty. Its units replace those of the header.
    fn units_row(&mut self) -> Result<()> {
        let Some(end) = self.line_end(0)? else {
            return Ok(());
        };
        let line = trim_cr(&self.text[..end]);
        let fields: Vec<&[u8]> = line.split(|&b| b == self.delimiter).collect();
        // A number with either decimal mark (the mark is told after this line).
        let number = |field: &[u8]| {
            let field = unquote(field);
            let pointed: Vec<u8> = field
                .iter()
                .map(|&b| if b == b',' { b'.' } else { b })
                .collect();
            parse_number(field).is_ok() || parse_number(&pointed).is_ok()
        };
        if fields.len() != self.fields
            || fields.iter().all(|f| unquote(f).is_empty())
            || fields.iter().any(|f| number(f))
        {
            return Ok(());
        }
        let first = usize::from(self.index_column);
        let units: Vec<String> = fields[first..first + self.names.len()]
            .iter()
            .map(|f| String::from_utf8_lossy(unquote(f)).into_owned())
            .collect();
        for (unit, given) in self.units.iter_mut().zip(units) {
            if !given.is_empty() {
                *unit = given;
            }
        }
        self.notes.push((
            "units row".to_string(),
            format!("line {} gives the channels' units", self.next_line),
        ));
        self.text.drain(..end + 1);
        self.next_line += 1;
        Ok(())
    }

    /// Whether the comma is the decimal mark: in a file delimited by `;` (or tab), whose
    /// first data line has commas in its numbers (`-0,0012`) and no points. A first line
    /// with both is refused as ambiguous.
    fn decimal_mark(&mut self, header_line: u64) -> Result<()> {
        match self.options.decimal {
            Some(b',') if self.delimiter == b',' => {
                return Err(self.source.error(ErrorKind::Option(
                    "a comma cannot be both the delimiter and the decimal mark".to_string(),
                )))
            }
            Some(mark) => {
                self.decimal_comma = mark == b',';
                return Ok(());
            }
            None if self.delimiter == b',' => return Ok(()),
            None => {}
        }
        let stop = self.line_end(0)?.unwrap_or(self.text.len());
        let line = trim_cr(&self.text[..stop]);
        let commas = line.contains(&b',');
        if !commas {
            return Ok(());
        }
        if line.contains(&b'.') {
            return Err(self.source.error_at(
                Position::Text {
                    line: self.next_line,
                    column: None,
                },
                ErrorKind::AmbiguousDecimal,
            ));
        }
        self.decimal_comma = true;
        self.notes.push((
            "decimal mark".to_string(),
            format!(
                "a comma (the delimiter is {}; line {} has commas in its numbers)",
                delimiter_name(self.delimiter),
                self.next_line.max(header_line + 1)
            ),
        ));
        Ok(())
    }

    /// The time column and the factor to seconds: a column named `time_s`, `time` or `t`
    /// (in any case; `time` and `t` in `s` or without a unit), or `time_ms`, `t_ms`, or
    /// `time` / `t` in `ms`.
    fn find_time(&self) -> Option<(usize, f64)> {
        let scale = |c: usize| -> Option<f64> {
            let name = self.names[c].to_ascii_lowercase();
            let unit = self.units[c].as_str();
            match (name.as_str(), unit) {
                ("time_s" | "t_s", _) | ("time" | "t", "" | "s" | "sec") => Some(1.0),
                ("time_ms" | "t_ms", _) | ("time" | "t", "ms") => Some(1e-3),
                _ => None,
            }
        };
        // The exact names first, in their order of preference; then any spelling.
        let info = RecordInfo {
            source: self.source.clone(),
            names: self.names.clone(),
            rows: 0,
        };
        if let Some(c) = info.time_column() {
            return scale(c).map(|factor| (c, factor));
        }
        (0..self.names.len()).find_map(|c| scale(c).map(|factor| (c, factor)))
    }

    /// Note what a `#` line before the header says; take the rate from `# Sample rate:
    /// 1000 Hz`, `# fs = 1000` (keys `sample rate`, `sampling rate`, `sample_rate`,
    /// `samplerate`, `sampling frequency`, `fs`; the value in Hz, or with `Hz` or `kHz`).
    fn metadata_line(&mut self, line: &[u8]) {
        let text = String::from_utf8_lossy(&line[1..]);
        let Some((key, value)) = text.split_once([':', '=']) else {
            return;
        };
        let key = key.trim().to_ascii_lowercase();
        let value = value.trim();
        let known = [
            "sample rate",
            "sampling rate",
            "sample_rate",
            "samplerate",
            "sampling frequency",
            "sample rate (hz)",
            "fs",
        ];
        if !known.contains(&key.as_str()) || self.stated_rate.is_some() {
            return;
        }
        let lower = value.to_ascii_lowercase();
        let (number, factor) = if let Some(n) = lower.strip_suffix("khz") {
            (n, 1e3)
        } else if let Some(n) = lower.strip_suffix("hz") {
            (n, 1.0)
        } else {
            (lower.as_str(), 1.0)
        };
        if let Ok(rate) = number.trim().parse::<f64>() {
            let rate = rate * factor;
            if rate.is_finite() && rate > 0.0 {
                self.stated_rate = Some((rate, format!("line {}", self.next_line)));
            }
        }
    }
}

/// A header name and the unit it ends with: `x1 [m/s^2]` and `x2 (m/s^2)` are `x1` and
/// `x2` in `m/s^2`; a name without a bracketed end has no unit.
///
/// ```text
/// "Time [s]" → ("Time", "s"),  "force" → ("force", "")
/// ```
fn split_unit(text: &str) -> (&str, &str) {
    for (open, close) in [('[', ']'), ('(', ')')] {
        if let Some(inner) = text.strip_suffix(close) {
            if let Some(at) = inner.rfind(open) {
                let name = inner[..at].trim();
                let unit = inner[at + 1..].trim();
                if !name.is_empty() {
                    return (name, unit);
                }
            }
        }
    }
    (text, "")
}

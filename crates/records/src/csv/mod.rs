//! Readers for recorded channels: CSV with a header row (file or stdin); the WAV and raw
//! binary readers are in `crate::formats`, which joins all of them behind one trait.
//!
//! Every error names the source and, where it applies, the line (1-based, as an editor shows
//! it) and the column (1-based, with its name).
//!
//! [`CsvStream`] reads a file in batches of about 1 MB and parses each batch on all threads
//! (rayon), so memory stays constant whatever the length of the record (an endless stdin
//! included). Data rows are split
//! at the delimiter (see [`CsvOptions`]: a comma, or `;` or tab told from the header line)
//! and at lines (`\n` or `\r\n`); cells are trimmed of ASCII white space and may be quoted
//! (`"1.5"`); empty lines (and comment lines, if asked) are skipped but counted. The header
//! row is read with the `csv` crate's rules.

mod eisel_lemire;
mod header;
mod marks;
mod number;
mod powers;
mod read_ahead;
mod rows;
#[cfg(target_arch = "x86_64")]
mod simd;

use crate::batch::{Piece, RecordInfo, Source};
use crate::error::{ChannelRef, ErrorKind, Position, ReadError, Result};
use crate::mapped::MappedFile;
use rayon::prelude::*;
use read_ahead::ReadAhead;
use rows::{parse_piece, Layout, RowError};
use std::io::Read;
use std::path::Path;

/// Text read per batch: a batch is parsed in parallel, then handed out.
const BATCH_BYTES: usize = 1 << 20;

/// A delimiter by its character or name: `,` (`comma`), `;` (`semicolon`), `|`, `:`, or a
/// tab (`\t`, `tab`, or the character). Anything else is refused with a message that says
/// what to use, as `--delimiter` words it.
///
/// ```
/// assert_eq!(miso_records::parse_delimiter("tab"), Ok(b'\t'));
/// assert!(miso_records::parse_delimiter(".").is_err());
/// ```
pub fn parse_delimiter(text: &str) -> std::result::Result<u8, String> {
    match text {
        "," | "comma" => Ok(b','),
        ";" | "semicolon" => Ok(b';'),
        "|" => Ok(b'|'),
        ":" => Ok(b':'),
        "\t" | "\\t" | "tab" => Ok(b'\t'),
        _ => Err(format!(
            "'{text}' is not a delimiter: use ',', ';', '|', ':' or tab"
        )),
    }
}

/// A comment character: one printable ASCII symbol that cannot start a number (not a
/// letter, digit, `+`, `-`, `.` or `"`).
///
/// ```
/// assert_eq!(miso_records::parse_comment("#"), Ok(b'#'));
/// assert!(miso_records::parse_comment("-").is_err());
/// ```
pub fn parse_comment(text: &str) -> std::result::Result<u8, String> {
    match text.as_bytes() {
        [c] if c.is_ascii_graphic() && !c.is_ascii_alphanumeric() && !b"+-.\"".contains(c) => {
            Ok(*c)
        }
        _ => Err(format!(
            "'{text}' is not a comment character: use one symbol such as '#' or '%'"
        )),
    }
}

/// A decimal mark: `.` (`point`) or `,` (`comma`).
///
/// ```
/// assert_eq!(miso_records::parse_decimal(","), Ok(b','));
/// assert!(miso_records::parse_decimal(";").is_err());
/// ```
pub fn parse_decimal(text: &str) -> std::result::Result<u8, String> {
    match text {
        "." | "point" => Ok(b'.'),
        "," | "comma" => Ok(b','),
        _ => Err(format!("'{text}' is not a decimal mark: use '.' or ','")),
    }
}

/// How a CSV file is laid out: delimiter, lines around the header, comment lines.
///
/// The default is what `spectral` has always read: comma-separated (or the one delimiter the
/// header line shows, see [`delimiter`](Self::delimiter)), the header on the first non-empty
/// line, no comment lines.
#[derive(Debug, Clone, Copy)]
pub struct CsvOptions {
    /// The field delimiter; `None` tells it from the header line: a comma if the header has
    /// one; otherwise `;` or tab if the header has exactly one of the two; otherwise (a
    /// single column) a comma. A header with `;` and tabs but no comma is refused as
    /// ambiguous.
    pub delimiter: Option<u8>,
    /// Lines skipped before the header, whatever they hold (a title, units, metadata).
    pub skip_rows: usize,
    /// Header lines: the first gives the column names, the others (units, say) are skipped.
    pub header_rows: usize,
    /// Lines whose first byte is this are skipped wherever they are (counted as lines).
    pub comment: Option<u8>,
    /// The decimal mark, `.` or `,`; `None` tells it from the first data line: a comma in a
    /// file delimited by `;` or tab whose numbers have commas and no points.
    pub decimal: Option<u8>,
    /// Read a regular file of 8 MiB or more through a memory mapping instead of `read` (see
    /// [`crate::OpenOptions::memory_map`]).
    pub memory_map: bool,
}

/// The size from which [`CsvOptions::memory_map`] maps a file: below it the mapping saves
/// less than it costs to set up.
pub(crate) const MAP_BYTES: u64 = 8 << 20;

impl Default for CsvOptions {
    fn default() -> Self {
        CsvOptions {
            delimiter: None,
            skip_rows: 0,
            header_rows: 1,
            comment: None,
            decimal: None,
            memory_map: false,
        }
    }
}

/// A delimiter as messages show it.
pub fn delimiter_name(delimiter: u8) -> String {
    match delimiter {
        b'\t' => "tab".to_string(),
        other => format!("'{}'", other as char),
    }
}

/// A CSV file (or stdin) read in batches of rows, in constant memory.
///
/// The header is read by [`open`](Self::open); [`next_batch`](Self::next_batch) then hands out
/// the rows of the next few MB of text as [`Piece`]s in file order, until the end.
pub struct CsvStream {
    source: Source,
    reader: Input,
    names: Vec<String>,
    /// Text not yet parsed; starts at the beginning of a line.
    text: Vec<u8>,
    /// File line of `text[0]`.
    next_line: u64,
    eof: bool,
    rows: usize,
    pieces: Vec<Piece>,
    options: CsvOptions,
    /// The delimiter in use (given or detected).
    delimiter: u8,
    /// Each column's unit (from the header's `name [unit]` or a units row), or empty.
    units: Vec<String>,
    /// Fields of a data line, the index column and an empty last one included.
    fields: usize,
    /// Whether the first field is an unnamed index column (pandas' `to_csv()` default),
    /// read but not handed out.
    index_column: bool,
    /// Whether every line ends with a delimiter: an empty last field without a name.
    trailing_delimiter: bool,
    /// The time column and the factor that brings it to seconds (`1e-3` for `time_ms`).
    time: Option<(usize, f64)>,
    /// The rate a `#` line before the header gives, and where.
    stated_rate: Option<(f64, String)>,
    /// What the reader made of the file's shape, for `info`: (what, how).
    notes: Vec<(String, String)>,
    /// Whether the comma is the decimal mark (`;`-delimited, `-0,0012`): commas are read
    /// as points.
    decimal_comma: bool,
}

impl CsvStream {
    /// Open a file (or stdin for `-`) and read its header row (the default layout).
    #[allow(dead_code)] // for the benches; the CLI uses `open_with`
    pub fn open(path: &Path) -> Result<Self> {
        Self::open_with(path, CsvOptions::default())
    }

    /// Open a file (or stdin for `-`) laid out as `options` says and read its header.
    ///
    /// Dropping the stream of a regular file waits for its read-ahead thread to end; on
    /// standard input, a pipe or a device it does not (a read there may never return).
    pub fn open_with(path: &Path, options: CsvOptions) -> Result<Self> {
        let source = Source::new(path);
        if options.memory_map {
            if let Some(file) = source.map_file(MAP_BYTES)? {
                return Self::with_input(source, Input::Mapped(file), options);
            }
        }
        let (reader, size) = source.open_reader()?;
        Self::with_read_ahead(source, reader, options, size.is_some())
    }

    /// Read the header from `reader` laid out as `options` says, naming it `source`.
    ///
    /// Dropping the stream waits for its read-ahead thread, which stops at its next read:
    /// `reader`'s reads must return (bytes in memory, a file). A reader that may block for
    /// good, such as a pipe, is for [`open_with`](Self::open_with) with `-`.
    pub fn from_reader_with(
        source: Source,
        reader: Box<dyn Read + Send>,
        options: CsvOptions,
    ) -> Result<Self> {
        Self::with_read_ahead(source, reader, options, true)
    }

    /// The stream over `reader`; `wait`: whether dropping it waits for its thread.
    fn with_read_ahead(
        source: Source,
        reader: Box<dyn Read + Send>,
        options: CsvOptions,
        wait: bool,
    ) -> Result<Self> {
        Self::with_input(
            source,
            Input::ReadAhead(ReadAhead::new(reader, wait)),
            options,
        )
    }

    /// The stream over `reader`, its header read.
    fn with_input(source: Source, reader: Input, options: CsvOptions) -> Result<Self> {
        let mut stream = CsvStream {
            source,
            reader,
            names: Vec::new(),
            text: Vec::new(),
            next_line: 1,
            eof: false,
            rows: 0,
            pieces: Vec::new(),
            options,
            delimiter: options.delimiter.unwrap_or(b','),
            units: Vec::new(),
            fields: 0,
            index_column: false,
            trailing_delimiter: false,
            time: None,
            stated_rate: None,
            notes: Vec::new(),
            decimal_comma: false,
        };
        stream.read_header()?;
        Ok(stream)
    }

    /// Column names, in file order.
    #[allow(dead_code)] // for the benches
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Replace the header's column names (before any data is read), e.g. with `--names`.
    ///
    /// There must be as many names as columns (that they are distinct and non-empty is the
    /// caller's to check).
    pub fn rename(&mut self, names: &[String]) -> Result<()> {
        if names.len() != self.names.len() {
            return Err(self.source.error(ErrorKind::NameCount {
                given: names.len() as u32,
                found: self.names.len() as u32,
                columns: self.names.clone(),
            }));
        }
        self.names = names.to_vec();
        Ok(())
    }

    /// Source, names and the rows read so far.
    pub fn info(&self) -> RecordInfo {
        RecordInfo {
            source: self.source.clone(),
            names: self.names.clone(),
            rows: self.rows,
        }
    }

    /// Read until `text` holds at least `want` bytes or the input ends, or until it holds
    /// complete lines up to the end of a chunk of the read-ahead.
    ///
    /// Chunks end at line ends, so text that ends where a chunk ended is a batch as it is;
    /// once it is used up, the next chunk is taken whole as the text, without a copy.
    fn fill(&mut self, want: usize) -> Result<()> {
        while !self.eof && self.text.len() < want {
            let between = self.reader.between_chunks();
            if between && self.text.last() == Some(&b'\n') {
                break;
            }
            let got = if between && self.text.is_empty() {
                self.reader.take_chunk(&mut self.text)
            } else {
                let missing = want - self.text.len();
                self.reader.append_to(&mut self.text, missing)
            }
            .map_err(|err| self.source.io("cannot read", err))?;
            if got == 0 {
                self.eof = true;
            }
        }
        Ok(())
    }

    /// Length of the first line of `text[from..]` and whether it ended in `\n`; reads more as
    /// needed.
    fn line_end(&mut self, from: usize) -> Result<Option<usize>> {
        loop {
            if let Some(i) = self.text[from..].iter().position(|&b| b == b'\n') {
                return Ok(Some(from + i));
            }
            if self.eof {
                return Ok(None);
            }
            let want = (2 * self.text.len()).max(BATCH_BYTES);
            self.fill(want)?;
        }
    }

    /// Drop the first line of `text` (whatever it holds); false if there was none.
    fn skip_line(&mut self) -> Result<bool> {
        if self.text.is_empty() && self.eof {
            return Ok(false);
        }
        let end = self.line_end(0)?;
        let consumed = end.map_or(self.text.len(), |i| i + 1);
        self.text.drain(..consumed);
        self.next_line += 1;
        Ok(true)
    }

    /// The column that gives the sampling times, if any: a column named `time_s`, `time` or
    /// `t` (in any case; `time` and `t` in `s` or without a unit), or `time_ms`, `t_ms`, or
    /// `time` / `t` in `ms`.
    pub fn time_column(&self) -> Option<usize> {
        self.time.map(|(c, _)| c)
    }

    /// The rate a `#` line before the header gives (`# Sample rate: 1000 Hz`), and where;
    /// only for a file without a time column (whose times then give the rate).
    pub fn stated_rate(&self) -> Option<(f64, String)> {
        self.stated_rate.clone().filter(|_| self.time.is_none())
    }

    /// Each column's unit as the file gives it (header `name [unit]` or a units row), or
    /// empty.
    pub fn units(&self) -> &[String] {
        &self.units
    }

    /// What the reader made of the file's shape (an index column skipped, a units row, the
    /// rate from a `#` line), as (what, how) pairs for `info`.
    pub fn notes(&self) -> &[(String, String)] {
        &self.notes
    }

    /// Parse the next batch of rows; `None` at the end of the input.
    ///
    /// Fails, naming file, line and column, at the first bad row in file order; fails with
    /// "no data rows" at the end when there were none.
    pub fn next_batch(&mut self) -> Result<Option<&[Piece]>> {
        // A mapped file's batches are parsed where they lie (unless a decimal comma is to
        // be replaced): the text read with the header, the mapping's bytes just before its
        // position, is handed back first.
        let mut mapped = false;
        if !self.decimal_comma {
            if let Some(file) = self.reader.mapped() {
                mapped = self.text.is_empty() || file.unread(self.text.len());
                if mapped {
                    self.text.clear();
                }
            }
        }
        let complete = if let (true, Input::Mapped(file)) = (mapped, &self.reader) {
            mapped_batch(file.rest())
        } else {
            self.fill(BATCH_BYTES)?;
            // Complete lines only, unless the input has ended.
            match self.text.iter().rposition(|&b| b == b'\n') {
                Some(i) if !self.eof => i + 1,
                _ if self.eof => self.text.len(),
                _ => match self.line_end(0)? {
                    Some(i) => i + 1,
                    None => self.text.len(),
                },
            }
        };
        if complete == 0 {
            if self.rows == 0 {
                return Err(self.source.invalid("no data rows after the header"));
            }
            return Ok(None);
        }
        if self.decimal_comma {
            for byte in &mut self.text[..complete] {
                if *byte == b',' {
                    *byte = b'.';
                }
            }
        }
        let text = match &self.reader {
            Input::Mapped(file) if mapped => &file.rest()[..complete],
            _ => &self.text[..complete],
        };
        // Cut the batch at line starts into a few stretches per thread.
        let wanted = 4 * rayon::current_num_threads().max(1);
        let target = complete.div_ceil(wanted).max(1 << 16);
        let mut bounds = vec![0];
        while let Some(&last) = bounds.last() {
            if last >= complete {
                break;
            }
            let cut = (last + target).min(complete);
            let cut = match text[cut..].iter().position(|&b| b == b'\n') {
                Some(i) if cut < complete => cut + i + 1,
                _ => complete,
            };
            bounds.push(cut);
        }
        let stretches = bounds.len() - 1;
        let layout = Layout {
            columns: self.fields,
            delimiter: self.delimiter,
            comment: self.options.comment,
            index_column: self.index_column,
            trailing_delimiter: self.trailing_delimiter,
        };
        while self.pieces.len() < stretches {
            self.pieces.push(Piece::default());
        }
        let outcomes: Vec<std::result::Result<(), (u64, RowError)>> = self.pieces[..stretches]
            .par_iter_mut()
            .enumerate()
            .map(|(i, piece)| parse_piece(&text[bounds[i]..bounds[i + 1]], layout, piece))
            .collect();
        let mut line = self.next_line;
        for (piece, outcome) in self.pieces.iter_mut().zip(outcomes) {
            if let Err((relative, error)) = outcome {
                return Err(self.row_error(line + relative, error));
            }
            for l in &mut piece.lines {
                *l += line;
            }
            if let Some((c, factor)) = self.time {
                if factor != 1.0 {
                    piece.columns[c].iter_mut().for_each(|t| *t *= factor);
                }
            }
            line += piece.newlines;
            self.rows += piece.rows();
        }
        self.next_line = line;
        if let (true, Input::Mapped(file)) = (mapped, &mut self.reader) {
            file.advance(complete);
            file.release();
            self.eof = file.rest().is_empty();
        } else {
            self.text.drain(..complete);
        }
        if self.rows == 0 && self.eof && self.text.is_empty() {
            return Err(self.source.invalid("no data rows after the header"));
        }
        Ok(Some(&self.pieces[..stretches]))
    }

    /// The next batch, parsed straight into `spare` (the storage of an earlier batch) and
    /// handed over whole: no copy, and no fresh buffers once a few batches have gone round.
    pub fn next_owned_batch(&mut self, spare: Vec<Piece>) -> Result<Option<Vec<Piece>>> {
        let kept = std::mem::replace(&mut self.pieces, spare);
        let stretches = match self.next_batch()? {
            Some(pieces) => pieces.len(),
            None => {
                self.pieces = kept;
                return Ok(None);
            }
        };
        let mut batch = std::mem::replace(&mut self.pieces, kept);
        batch.truncate(stretches);
        Ok(Some(batch))
    }

    fn row_error(&self, line: u64, error: RowError) -> ReadError {
        match error {
            RowError::Ragged { fields } => self.source.error_at(
                Position::Text { line, column: None },
                ErrorKind::Invalid(format!(
                    "{fields} fields, but the header has {} (ragged row{})",
                    self.fields,
                    if self.delimiter == b',' {
                        String::new()
                    } else {
                        format!("; delimiter {}", delimiter_name(self.delimiter))
                    }
                )),
            ),
            RowError::Cell { column, problem } => {
                let name = match column.checked_sub(usize::from(self.index_column)) {
                    Some(c) if c < self.names.len() => self.names[c].clone(),
                    Some(_) => "(unnamed last)".to_string(),
                    None => "(index)".to_string(),
                };
                self.source.error_at(
                    Position::Text {
                        line,
                        column: Some(ChannelRef::new(column, name)),
                    },
                    ErrorKind::Invalid(problem),
                )
            }
        }
    }
}

/// Where a stream's text comes from: read ahead on a thread of its own, or a file mapped
/// into memory, read where it lies.
enum Input {
    ReadAhead(ReadAhead),
    Mapped(MappedFile),
}

impl Input {
    fn mapped(&mut self) -> Option<&mut MappedFile> {
        match self {
            Input::ReadAhead(_) => None,
            Input::Mapped(file) => Some(file),
        }
    }

    /// See [`ReadAhead::between_chunks`]; a mapping has no chunks (its text is appended
    /// as asked).
    fn between_chunks(&self) -> bool {
        match self {
            Input::ReadAhead(reader) => reader.between_chunks(),
            Input::Mapped(_) => false,
        }
    }

    /// See [`ReadAhead::take_chunk`].
    fn take_chunk(&mut self, text: &mut Vec<u8>) -> std::io::Result<usize> {
        match self {
            Input::ReadAhead(reader) => reader.take_chunk(text),
            Input::Mapped(_) => self.append_to(text, BATCH_BYTES),
        }
    }

    /// See [`ReadAhead::append_to`].
    fn append_to(&mut self, text: &mut Vec<u8>, max: usize) -> std::io::Result<usize> {
        match self {
            Input::ReadAhead(reader) => reader.append_to(text, max),
            Input::Mapped(file) => {
                let rest = file.rest();
                let count = rest.len().min(max.max(1));
                text.extend_from_slice(&rest[..count]);
                file.advance(count);
                Ok(count)
            }
        }
    }
}

/// The length of the next batch of a mapping's `rest`: whole lines of about
/// [`BATCH_BYTES`] (a longer line whole), or all of it at the end.
fn mapped_batch(rest: &[u8]) -> usize {
    if rest.len() <= BATCH_BYTES {
        return rest.len();
    }
    match rest[..BATCH_BYTES].iter().rposition(|&b| b == b'\n') {
        Some(i) => i + 1,
        None => rest[BATCH_BYTES..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(rest.len(), |i| BATCH_BYTES + i + 1),
    }
}

fn trim_cr(line: &[u8]) -> &[u8] {
    line.strip_suffix(b"\r").unwrap_or(line)
}

#[cfg(test)]
mod tests;

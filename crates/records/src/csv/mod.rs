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
mod powers;

use crate::batch::{Piece, RecordInfo, Source};
use crate::error::{ChannelRef, ErrorKind, Position, ReadError, Result};
use eisel_lemire::eisel_lemire;
use rayon::prelude::*;
use std::io::Read;
use std::path::Path;

/// Bytes per read of [`ReadAhead`].
const READ_AHEAD_BYTES: usize = 1 << 20;

/// A reader that reads ahead, on a thread of its own, into a chunk or two of
/// [`READ_AHEAD_BYTES`]: the copy out of the kernel (or the wait on a pipe) overlaps the
/// parsing of the text before it. Chunks go back to the thread to be filled again.
///
/// A chunk ends at a line end where it can: the partial line after the chunk's last line
/// end starts the next chunk instead (a line longer than a chunk is sent as it is). A reader
/// that has used up its text can then take a whole chunk as its text, without a copy
/// ([`take_chunk`](Self::take_chunk)).
///
/// Dropped, it disconnects from the thread, which then stops at its next read or send; with
/// `wait` it also waits for the thread to end (for a reader whose reads return: a file, bytes
/// in memory), so that no thread outlives the stream. Without, the thread is left to end on
/// its own, as it must be on a pipe that may never deliver another byte.
struct ReadAhead {
    chunks: std::sync::mpsc::Receiver<std::io::Result<Vec<u8>>>,
    spare: std::sync::mpsc::Sender<Vec<u8>>,
    current: Vec<u8>,
    position: usize,
    ended: bool,
    thread: Option<std::thread::JoinHandle<()>>,
    wait: bool,
}

impl Drop for ReadAhead {
    fn drop(&mut self) {
        if !self.wait {
            return;
        }
        // Disconnect first: a send the thread is blocked in fails, and it stops.
        let (_, disconnected) = std::sync::mpsc::sync_channel(0);
        drop(std::mem::replace(&mut self.chunks, disconnected));
        if let Some(thread) = self.thread.take() {
            // A panic of the reader's own code has nothing left to report to.
            let _ = thread.join();
        }
    }
}

impl ReadAhead {
    fn new(mut reader: Box<dyn Read + Send>, wait: bool) -> Self {
        let (sender, chunks) = std::sync::mpsc::sync_channel(1);
        let (spare, returned) = std::sync::mpsc::channel::<Vec<u8>>();
        // The thread ends at the end of the input, at an error, or when the stream is
        // dropped (its next send fails); on an endless pipe it waits in `read` until the
        // process exits.
        let thread = std::thread::spawn(move || {
            // The partial line at the end of the last chunk read.
            let mut carry: Vec<u8> = Vec::new();
            loop {
                let mut chunk = returned
                    .try_recv()
                    .unwrap_or_else(|_| Vec::with_capacity(READ_AHEAD_BYTES + (1 << 16)));
                chunk.clear();
                chunk.append(&mut carry);
                let read = (&mut reader)
                    .take(READ_AHEAD_BYTES as u64)
                    .read_to_end(&mut chunk);
                let last = match read {
                    // The end of the input: what was carried goes first, on its own, then
                    // an empty chunk says that this was all.
                    Ok(0) => chunk.is_empty(),
                    Ok(_) => {
                        if let Some(end) = chunk.iter().rposition(|&b| b == b'\n') {
                            carry.extend_from_slice(&chunk[end + 1..]);
                            chunk.truncate(end + 1);
                        }
                        false
                    }
                    Err(_) => true,
                };
                if sender.send(read.map(|_| chunk)).is_err() || last {
                    break;
                }
            }
        });
        ReadAhead {
            chunks,
            spare,
            current: Vec::new(),
            position: 0,
            ended: false,
            thread: Some(thread),
            wait,
        }
    }

    /// Whether the chunk [`append_to`](Self::append_to) reads from is used up, so that the
    /// next one can be taken whole.
    fn between_chunks(&self) -> bool {
        self.position == self.current.len()
    }

    /// Make the next chunk `text` (which must be empty), without copying it; its length, 0
    /// only at the end of the input. The old buffer of `text` goes back to the thread.
    fn take_chunk(&mut self, text: &mut Vec<u8>) -> std::io::Result<usize> {
        debug_assert!(text.is_empty() && self.between_chunks());
        if self.ended {
            return Ok(0);
        }
        match self.chunks.recv() {
            Ok(Ok(chunk)) => {
                self.ended = chunk.is_empty();
                let used = std::mem::replace(text, chunk);
                // The thread may have ended already; the buffer is then dropped.
                let _ = self.spare.send(used);
                Ok(text.len())
            }
            Ok(Err(error)) => {
                self.ended = true;
                Err(error)
            }
            Err(_) => {
                self.ended = true;
                Err(std::io::Error::other("the reading thread stopped"))
            }
        }
    }

    /// Append up to `max` bytes to `text`; 0 only at the end of the input.
    fn append_to(&mut self, text: &mut Vec<u8>, max: usize) -> std::io::Result<usize> {
        while self.position == self.current.len() {
            if self.ended {
                return Ok(0);
            }
            match self.chunks.recv() {
                Ok(Ok(chunk)) => {
                    self.ended = chunk.is_empty();
                    let used = std::mem::replace(&mut self.current, chunk);
                    // The thread may have ended already; the chunk is then dropped.
                    let _ = self.spare.send(used);
                    self.position = 0;
                }
                Ok(Err(error)) => {
                    self.ended = true;
                    return Err(error);
                }
                Err(_) => {
                    self.ended = true;
                    return Err(std::io::Error::other("the reading thread stopped"));
                }
            }
        }
        let available = &self.current[self.position..];
        let count = available.len().min(max.max(1));
        text.extend_from_slice(&available[..count]);
        self.position += count;
        Ok(count)
    }
}

/// Text read per batch: a batch is parsed in parallel, then handed out.
const BATCH_BYTES: usize = 1 << 20;

/// What went wrong in a row of a piece, before the line number is known.
enum RowError {
    Ragged { fields: usize },
    Cell { column: usize, problem: String },
}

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
}

impl Default for CsvOptions {
    fn default() -> Self {
        CsvOptions {
            delimiter: None,
            skip_rows: 0,
            header_rows: 1,
            comment: None,
            decimal: None,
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

/// The delimiter of a header line (see [`CsvOptions::delimiter`]), or why it is ambiguous.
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

/// A CSV file (or stdin) read in batches of rows, in constant memory.
///
/// The header is read by [`open`](Self::open); [`next_batch`](Self::next_batch) then hands out
/// the rows of the next few MB of text as [`Piece`]s in file order, until the end.
pub struct CsvStream {
    source: Source,
    reader: ReadAhead,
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
        let mut stream = CsvStream {
            source,
            reader: ReadAhead::new(reader, wait),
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

    fn read_header(&mut self) -> Result<()> {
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
        self.fill(BATCH_BYTES)?;
        // Complete lines only, unless the input has ended.
        let complete = match self.text.iter().rposition(|&b| b == b'\n') {
            Some(i) if !self.eof => i + 1,
            _ if self.eof => self.text.len(),
            _ => match self.line_end(0)? {
                Some(i) => i + 1,
                None => self.text.len(),
            },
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
        let text = &self.text[..complete];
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
        self.text.drain(..complete);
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

/// What the row parser needs to know of the file's layout.
#[derive(Debug, Clone, Copy)]
struct Layout {
    /// Fields of a line, an index column and an empty last field included.
    columns: usize,
    delimiter: u8,
    comment: Option<u8>,
    /// The first field is read but not handed out.
    index_column: bool,
    /// The last field is empty on every line (a line ends with the delimiter).
    trailing_delimiter: bool,
}

impl Layout {
    /// Numbers read per row (into the row-major buffer).
    fn read(&self) -> usize {
        self.columns - usize::from(self.trailing_delimiter)
    }

    /// Columns handed out.
    fn kept(&self) -> usize {
        self.read() - usize::from(self.index_column)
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

fn trim_cr(line: &[u8]) -> &[u8] {
    line.strip_suffix(b"\r").unwrap_or(line)
}

/// Parse the lines of `text` (which starts at a line start) into `piece`, with line numbers
/// relative to the first line (0-based); an error carries its relative line.
fn parse_piece(
    text: &[u8],
    layout: Layout,
    piece: &mut Piece,
) -> std::result::Result<(), (u64, RowError)> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("sse4.1")
        && std::arch::is_x86_feature_detected!("popcnt")
    {
        // SAFETY: the CPU has SSE4.1 (and so SSSE3) and POPCNT, the features the function is
        // compiled for.
        return unsafe { parse_piece_sse41(text, layout, piece) };
    }
    parse_piece_with::<false>(text, layout, piece)
}

/// [`parse_piece`] with the numbers of fast rows read by [`simd::field`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse4.1,popcnt")]
fn parse_piece_sse41(
    text: &[u8],
    layout: Layout,
    piece: &mut Piece,
) -> std::result::Result<(), (u64, RowError)> {
    parse_piece_with::<true>(text, layout, piece)
}

/// The body of [`parse_piece`]; `SIMD` only where the CPU has SSE4.1.
#[inline(always)]
fn parse_piece_with<const SIMD: bool>(
    text: &[u8],
    layout: Layout,
    piece: &mut Piece,
) -> std::result::Result<(), (u64, RowError)> {
    let delimiter = layout.delimiter;
    let columns = layout.read();
    let first = usize::from(layout.index_column);
    piece.clear(layout.kept());
    // Where every field ends, found first and all at once, so that the numbers can then be
    // read independently of one another (see [`fast_row`]). A stretch too long for `u32`
    // positions (a single line of gigabytes) takes the general path throughout.
    let mut marks = std::mem::take(&mut piece.marks);
    let count = if u32::try_from(text.len()).is_ok() {
        find_marks(text, delimiter, &mut marks)
    } else {
        0
    };
    // The rows go into vectors whose headers are this thread's own (on its stack, and a
    // fresh array of column headers from its own allocations): the pieces of a batch sit
    // side by side, and threads writing through headers that share a cache line slow each
    // other down. Put back at the end, whatever the outcome.
    let mut row_major = std::mem::take(&mut piece.row_major);
    let mut lines = std::mem::take(&mut piece.lines);
    let mut rows = RowMajor {
        values: &mut row_major,
        columns,
        rows: 0,
    };
    let outcome = parse_rows::<SIMD>(text, layout, &marks[..count], &mut rows, &mut lines);
    let kept = rows.rows * columns;
    let mut values: Vec<Vec<f64>> = Vec::with_capacity(columns);
    values.append(&mut piece.columns);
    if outcome.is_ok() {
        for (c, column) in values.iter_mut().enumerate() {
            column.extend(
                row_major[..kept]
                    .chunks_exact(columns)
                    .map(|row| row[first + c]),
            );
        }
    }
    piece.columns = values;
    piece.lines = lines;
    piece.marks = marks;
    piece.row_major = row_major;
    piece.newlines = outcome?;
    Ok(())
}

/// The numbers of a stretch, row by row, `columns` to a row, in a buffer kept from one
/// stretch to the next.
///
/// One running row index instead of a push into each column's vector: a push loads and
/// stores the vector's length, and cost about 20 instructions a number.
struct RowMajor<'a> {
    values: &'a mut Vec<f64>,
    columns: usize,
    /// Rows kept so far.
    rows: usize,
}

impl RowMajor<'_> {
    /// The place of the next row, to fill and then [`keep`](Self::keep) (or leave, to be
    /// written over).
    #[inline(always)]
    fn next(&mut self) -> &mut [f64] {
        let end = (self.rows + 1) * self.columns;
        if self.values.len() < end {
            let grown = (2 * self.values.len()).max(end);
            self.values.resize(grown, 0.0);
        }
        &mut self.values[end - self.columns..end]
    }

    /// Count the row at [`next`](Self::next) as read.
    #[inline(always)]
    fn keep(&mut self) {
        self.rows += 1;
    }
}

/// The rows of `text` (field ends at `marks`) into `values` and `lines`; the number of lines.
#[inline(always)]
fn parse_rows<const SIMD: bool>(
    text: &[u8],
    layout: Layout,
    marks: &[u32],
    values: &mut RowMajor<'_>,
    lines: &mut Vec<u64>,
) -> std::result::Result<u64, (u64, RowError)> {
    let Layout {
        columns,
        delimiter,
        comment,
        trailing_delimiter,
        ..
    } = layout;
    let mut line = 0u64;
    let mut row_start = 0;
    // Index into `marks` of the first mark at or after `row_start`.
    let mut mark = 0;
    while row_start < text.len() {
        let first = text[row_start];
        if first != b'\n' && first != b'\r' && Some(first) != comment {
            if let Some(ends) = marks.get(mark..mark + columns) {
                let row = values.next();
                if fast_row::<SIMD>(text, row_start, ends, delimiter, trailing_delimiter, row) {
                    values.keep();
                    lines.push(line);
                    line += 1;
                    row_start = ends[columns - 1] as usize + 1;
                    mark += columns;
                    continue;
                }
            }
        }
        let rest = &text[row_start..];
        let (row, next) = match rest.iter().position(|&b| b == b'\n') {
            Some(i) => (&rest[..i], &rest[i + 1..]),
            None => (rest, &rest[rest.len()..]),
        };
        let row = trim_cr(row);
        if !row.is_empty() && row.first() != comment.as_ref() {
            let fields = 1 + row.iter().filter(|&&b| b == delimiter).count();
            if fields != columns {
                return Err((line, RowError::Ragged { fields }));
            }
            let slots = values.next();
            for (column, (field, slot)) in row
                .split(|&b| b == delimiter)
                .zip(slots.iter_mut())
                .enumerate()
            {
                match parse_number(unquote(field)) {
                    Ok(value) => *slot = value,
                    Err(problem) => return Err((line, RowError::Cell { column, problem })),
                }
            }
            if trailing_delimiter {
                let last = row.rsplit(|&b| b == delimiter).next().unwrap_or_default();
                if !unquote(last).is_empty() {
                    let problem = format!(
                        "'{}' in the last column, which has no name and is empty on the other lines",
                        String::from_utf8_lossy(unquote(last))
                    );
                    let column = columns - 1;
                    return Err((line, RowError::Cell { column, problem }));
                }
            }
            values.keep();
            lines.push(line);
        }
        line += 1;
        row_start = text.len() - next.len();
        while marks.get(mark).is_some_and(|&m| (m as usize) < row_start) {
            mark += 1;
        }
    }
    Ok(line)
}

/// The signature of [`parse_piece`] (for tests that run each of its paths).
#[cfg(test)]
type StretchParser = fn(&[u8], Layout, &mut Piece) -> std::result::Result<(), (u64, RowError)>;

/// A cell without surrounding white space and quotes.
fn unquote(field: &[u8]) -> &[u8] {
    let field = field.trim_ascii();
    match field {
        [b'"', inner @ .., b'"'] => inner.trim_ascii(),
        _ => field,
    }
}

/// Powers of ten that are exact in an f64.
const EXACT_POWERS: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The common case of a decimal number, exactly as `str::parse::<f64>` would give it, or
/// `None` to let the general parser decide.
fn parse_fast(field: &[u8]) -> Option<f64> {
    match scan_number_at(field, 0) {
        Some((value, end)) if end == field.len() => Some(value),
        _ => None,
    }
}

/// A decimal number starting at `bytes[start]` and the index just after it, exactly as
/// `str::parse::<f64>` would read it, or `None` to let the general parser decide.
///
/// With at most 19 significant digits the significand `m` is an exact integer. Clinger's
/// fast path: when `m ≤ 2^53` and the power of ten `10^e` (|e| ≤ 22) is exact too, the one
/// multiplication or division `m·10^e` is correctly rounded, which is what the standard
/// parser returns. Otherwise (16 to 19 digits, as `%.17g` writes arbitrary doubles, or a
/// larger exponent) [`eisel_lemire`] rounds `m·10^e` from a 128-bit power of ten, or
/// declines the rare cases it cannot decide.
#[inline(always)]
fn scan_number_at(bytes: &[u8], start: usize) -> Option<(f64, usize)> {
    let (negative, mut i) = split_sign(bytes, start)?;
    // Digits before and after the point, accumulated with wrapping arithmetic: more than 19
    // digits in all are left to the general parser below, so an overflow is never used.
    let mut significand: u64 = 0;
    let integer_start = i;
    i = scan_digits(bytes, i, &mut significand);
    let integer_digits = i - integer_start;
    let mut fraction_digits = 0;
    if bytes.get(i) == Some(&b'.') {
        let fraction_start = i + 1;
        i = scan_digits(bytes, fraction_start, &mut significand);
        fraction_digits = i - fraction_start;
    }
    let digits = integer_digits + fraction_digits;
    // No digits at all, or more than 19 significant ones: the wrapped significand is then
    // not the number's (leading zeros do not count: `0.00012345678901234567`).
    if digits == 0 || (digits > 19 && significant_digits(&bytes[integer_start..i]) > 19) {
        return None;
    }
    let mut exponent = 0i32;
    if matches!(bytes.get(i), Some(b'e' | b'E')) {
        i += 1;
        let negative_exponent = match bytes.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let mut value = 0u64;
        let exponent_start = i;
        i = scan_digits(bytes, i, &mut value);
        if i == exponent_start || i - exponent_start > 4 {
            return None;
        }
        exponent = if negative_exponent {
            -(value as i32)
        } else {
            value as i32
        };
    }
    // Far outside the table of powers (a field of a million leading zeros) is left to the
    // standard parser too.
    let power = i32::try_from(i64::from(exponent) - fraction_digits as i64).ok()?;
    round_decimal(significand, power, negative).map(|value| (value, i))
}

/// `±significand · 10^power` correctly rounded, as `str::parse::<f64>` gives it, or `None`
/// for the rare cases left to the standard parser.
///
/// Clinger's fast path where `significand ≤ 2^53` and `10^|power|` is exact (`|power| ≤
/// 22`): the one multiplication or division of two exact values is correctly rounded.
/// Otherwise [`eisel_lemire`].
#[inline(always)]
fn round_decimal(significand: u64, power: i32, negative: bool) -> Option<f64> {
    if significand > 1 << 53 || !(-22..=22).contains(&power) {
        return eisel_lemire(significand, power, negative);
    }
    let m = significand as f64;
    let value = if power >= 0 {
        m * EXACT_POWERS[power as usize]
    } else {
        m / EXACT_POWERS[(-power) as usize]
    };
    let sign = u64::from(negative) << 63;
    Some(f64::from_bits(value.to_bits() | sign))
}

/// The digits of `number` (digits and at most one point) after its leading zeros.
#[cold]
fn significant_digits(number: &[u8]) -> usize {
    let digits = number.iter().filter(|b| b.is_ascii_digit());
    let leading = digits.clone().take_while(|&&b| b == b'0').count();
    digits.count() - leading
}

/// Whether the number at `bytes[start]` is negative, and where it goes on after its optional
/// `-` or `+`; `None` at the end of `bytes`.
///
/// Without a branch: in measured data the sign is a coin toss, which no branch predictor
/// gets right.
#[inline(always)]
fn split_sign(bytes: &[u8], start: usize) -> Option<(bool, usize)> {
    let first = *bytes.get(start)?;
    let negative = first == b'-';
    Some((negative, start + usize::from(negative | (first == b'+'))))
}

/// `10^n` for `n ≤ 8`, as integers.
const DIGIT_SCALES: [u64; 9] = [
    1,
    10,
    100,
    1_000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
];

/// Append the run of decimal digits at `bytes[start..]` to `significand` (wrapping) and
/// return the index after it, eight bytes at a time (see [`digit_run`]): no branch per digit.
#[inline]
fn scan_digits(bytes: &[u8], start: usize, significand: &mut u64) -> usize {
    let mut i = start;
    loop {
        let (value, count) = digit_run(eight_bytes(bytes, i));
        *significand = significand
            .wrapping_mul(DIGIT_SCALES[count])
            .wrapping_add(value);
        i += count;
        if count < 8 {
            return i;
        }
    }
}

/// The eight bytes at `bytes[i..]`, little-endian, padded with zero bytes (not digits) past
/// the end.
#[inline]
fn eight_bytes(bytes: &[u8], i: usize) -> u64 {
    match bytes.get(i..i + 8) {
        Some(chunk) => u64::from_le_bytes(chunk.try_into().expect("eight bytes")),
        None => {
            let mut padded = [0u8; 8];
            let rest = bytes.get(i..).unwrap_or_default();
            padded[..rest.len()].copy_from_slice(rest);
            u64::from_le_bytes(padded)
        }
    }
}

/// The leading run of ASCII digits in `word` (eight bytes, first in the lowest byte): its
/// value and its length (0 to 8).
///
/// A byte is a digit exactly when neither `byte − 0x30` (below `'0'`: borrow, top bit set;
/// `≥ 0xb0`: top bit set) nor `byte + 0x46` (`≥ 0x3a`, above `'9'`, up to `0xb9`: top bit
/// set) has its top bit set. A carry or borrow only moves up from a byte that is itself
/// refused, so the lowest refused byte is exactly the first non-digit. The run's digits are
/// shifted to the top bytes (the bytes below become leading zeros) and combined pairwise,
/// 8 × 1 → 4 × 2 → 2 × 4 → 1 × 8, each step multiplying the lower (earlier, more
/// significant) half by 10, 100 or 10⁴.
#[inline]
fn digit_run(word: u64) -> (u64, usize) {
    let digits = word.wrapping_sub(0x3030_3030_3030_3030);
    let above_nine = word.wrapping_add(0x4646_4646_4646_4646);
    let refused = (digits | above_nine) & 0x8080_8080_8080_8080;
    let count = (refused.trailing_zeros() / 8) as usize;
    let run = digits.checked_shl(64 - 8 * count as u32).unwrap_or(0);
    let pairs = (run.wrapping_mul(10) + (run >> 8)) & 0x00ff_00ff_00ff_00ff;
    let quads = (pairs.wrapping_mul(100) + (pairs >> 16)) & 0x0000_ffff_0000_ffff;
    let value = (quads.wrapping_mul(10_000) + (quads >> 32)) & 0xffff_ffff;
    (value, count)
}

/// One row of plain numbers (`1.5,-2e-3,…`) starting at `text[start]`, whose fields end at
/// `ends` (the row's next marks, see [`find_marks`]), into `row` (one place per column);
/// `false` (`row` then holds nothing of use) for anything else: white space, quotes, a bad
/// cell, a line end too early or too late.
///
/// With the field ends known beforehand, each number is read from its own start: the reads
/// of a row do not wait for one another, where a left-to-right scan makes every number wait
/// for the end of the one before it.
///
/// With `SIMD` (only where the CPU has SSE4.1), a field of at most 16 bytes is read by
/// [`simd::field`] first, a longer one by [`simd::long_field`].
#[inline(always)]
fn fast_row<const SIMD: bool>(
    text: &[u8],
    start: usize,
    ends: &[u32],
    delimiter: u8,
    trailing_delimiter: bool,
    row: &mut [f64],
) -> bool {
    let mut field_start = start;
    let last = ends.len() - 1;
    let numbers = ends.len() - usize::from(trailing_delimiter);
    for (c, &end) in ends[..numbers].iter().enumerate() {
        let end = end as usize;
        // The byte that must close the field: chosen, not branched on (a branch on the
        // column in a short loop of columns was mispredicted).
        let closing = if c < last { delimiter } else { b'\n' };
        let closes = match text.get(end) {
            Some(&b) => b == closing,
            None => c == last,
        };
        #[cfg(target_arch = "x86_64")]
        if SIMD && closes {
            // SAFETY: `SIMD` is only set on the path taken where the CPU has SSE4.1 and
            // POPCNT.
            let value = unsafe {
                if end - field_start <= 16 {
                    simd::field(text, field_start, end)
                } else {
                    simd::long_field(text, field_start, end)
                }
            };
            if let Some(value) = value {
                row[c] = value;
                field_start = end + 1;
                continue;
            }
        }
        let value = match scan_number_at(text, field_start) {
            Some((value, stop)) if closes && stop == end => Some(value),
            // `\r\n` line ends.
            Some((value, stop))
                if closes && c == last && stop + 1 == end && text[stop] == b'\r' =>
            {
                Some(value)
            }
            _ => None,
        };
        let Some(value) = value else {
            return false;
        };
        row[c] = value;
        field_start = end + 1;
    }
    if trailing_delimiter {
        // The empty field after the line's last delimiter (`\r` of a `\r\n` line end).
        let end = ends[last] as usize;
        let closes = text.get(end).is_none_or(|&b| b == b'\n');
        let empty = end == field_start || (end == field_start + 1 && text[field_start] == b'\r');
        return closes && empty;
    }
    true
}

#[cfg(target_arch = "x86_64")]
mod simd {
    //! Numbers read with SSE4.1, sixteen bytes at a time.

    use super::{eisel_lemire, split_sign, EXACT_POWERS};
    use std::arch::x86_64::*;

    /// Shuffle controls that right-align the digits of a field: entry `[len − 1][point]` is
    /// for a field of `len` bytes (after any sign) with its point at byte `point`
    /// (`point = 16`: no point). Output byte `j` of 16 takes the field's digit that belongs
    /// there, or zero (`0x80`) below the digits: leading zeros.
    static ALIGN: [[[u8; 16]; 17]; 16] = align_table();

    const fn align_table() -> [[[u8; 16]; 17]; 16] {
        let mut table = [[[0x80u8; 16]; 17]; 16];
        let mut len = 1;
        while len <= 16 {
            let mut point = 0;
            while point <= 16 {
                // Walk the field from its last byte, filling the output from its last byte.
                let mut source = len;
                let mut out = 16;
                while source > 0 {
                    source -= 1;
                    if source != point {
                        out -= 1;
                        table[len - 1][point][out] = source as u8;
                    }
                }
                point += 1;
            }
            len += 1;
        }
        table
    }

    /// The number that is exactly `text[start..end]`, for the common shape only: an optional
    /// sign, then digits with at most one point among them, at most 16 bytes and at most 15
    /// digits after the sign, and 16 readable bytes after the sign; `None` for anything
    /// else (which the general scanner then reads, or refuses).
    ///
    /// The bytes are classified in one go (digit, point) into bit masks; a byte shuffle from
    /// [`ALIGN`] then drops the point and moves the digits to the top of a 16-byte register
    /// (the bytes below are zero: leading zeros), and three multiply-add steps turn 16
    /// digits into two 8-digit numbers. With at most 15 digits the significand is below
    /// 2^53 and `10^fraction_digits` is exact, so the one division is correctly rounded
    /// (Clinger), as the standard parser's result is.
    #[target_feature(enable = "sse4.1,popcnt")]
    #[inline]
    pub(super) fn field(text: &[u8], start: usize, end: usize) -> Option<f64> {
        let (negative, start) = split_sign(text, start)?;
        let len = end.checked_sub(start)?;
        if len == 0 || len > 16 {
            return None;
        }
        let window: &[u8; 16] = text.get(start..start + 16)?.try_into().ok()?;
        // SAFETY: `window` is 16 readable bytes; the load has no alignment requirement.
        let bytes = unsafe { _mm_loadu_si128(window.as_ptr().cast()) };
        let values = _mm_sub_epi8(bytes, _mm_set1_epi8(b'0' as i8));
        let digit_lanes = _mm_cmpeq_epi8(_mm_min_epu8(values, _mm_set1_epi8(9)), values);
        let field = (1u32 << len) - 1;
        let digits = _mm_movemask_epi8(digit_lanes) as u32 & field;
        let points =
            _mm_movemask_epi8(_mm_cmpeq_epi8(bytes, _mm_set1_epi8(b'.' as i8))) as u32 & field;
        // Digits and one point at most fill the field; 1 to 15 digits.
        let count = digits.count_ones();
        if digits | points != field
            || points & points.wrapping_sub(1) != 0
            || count.wrapping_sub(1) >= 15
        {
            return None;
        }
        // The point's byte, 16 without one.
        let point = (points | 1 << 16).trailing_zeros() as usize;
        let fraction_digits = if points != 0 { len - 1 - point } else { 0 };
        let index = ALIGN[len - 1][point];
        // SAFETY: `index` is 16 readable bytes; the load has no alignment requirement.
        let index = unsafe { _mm_loadu_si128(index.as_ptr().cast()) };
        // SAFETY: the CPU has SSE4.1, this function's feature.
        let significand = unsafe { sixteen_digits(_mm_shuffle_epi8(values, index)) };
        let value = significand as f64 / EXACT_POWERS[fraction_digits];
        Some(if negative { -value } else { value })
    }

    /// `10^n` for `n ≤ 19`, as integers.
    const POWERS: [u64; 20] = {
        let mut table = [1u64; 20];
        let mut n = 1;
        while n < 20 {
            table[n] = table[n - 1] * 10;
            n += 1;
        }
        table
    };

    /// The number that is exactly `text[start..end]`, for the shape in which full-precision
    /// doubles are written (`-0.004965368265851146`, `1.2345678901234567e-05`): an optional
    /// sign, 1 to 19 digits with at most one point among them (at most 16 before it), then
    /// optionally `e` or `E`, an optional sign and 1 to 4 digits; at most 32 bytes after the
    /// sign, and at least 64 bytes of `text` before `end`. `None` for anything else (which
    /// the general scanner then reads, or refuses).
    ///
    /// The 32 bytes that end at `end` are classified at once (digit, point, exponent
    /// letter) into bit masks, the field in their top `len` bits. Each digit run (before
    /// and after the point) is then read from the 16 bytes that end where it ends, the
    /// bytes before the run masked to zero (leading zeros), and combined three
    /// multiply-add steps at a time as [`field`] does; a run of 17 to 19 digits is two
    /// such reads. With at most 19 digits the significand is exact in a `u64`, and
    /// [`eisel_lemire`] rounds it as the standard parser does (or declines).
    #[target_feature(enable = "sse4.1,popcnt")]
    #[inline]
    pub(super) fn long_field(text: &[u8], start: usize, end: usize) -> Option<f64> {
        let (negative, start) = split_sign(text, start)?;
        let len = end.checked_sub(start)?;
        if len == 0 || len > 32 || end < 64 || end > text.len() {
            return None;
        }
        let base = end - 32;
        // SAFETY: `base + 32 = end ≤ text.len()`: both 16-byte loads are in bounds; loads
        // have no alignment requirement.
        let (low, high) = unsafe {
            let window = text.as_ptr().add(base);
            (
                _mm_loadu_si128(window.cast()),
                _mm_loadu_si128(window.add(16).cast()),
            )
        };
        let mask_of = |bytes: __m128i, wanted: u8| {
            _mm_movemask_epi8(_mm_cmpeq_epi8(bytes, _mm_set1_epi8(wanted as i8))) as u32
        };
        let digit_mask = |bytes: __m128i| {
            let values = _mm_sub_epi8(bytes, _mm_set1_epi8(b'0' as i8));
            _mm_movemask_epi8(_mm_cmpeq_epi8(
                _mm_min_epu8(values, _mm_set1_epi8(9)),
                values,
            )) as u32
        };
        let lower_case = |bytes: __m128i| _mm_or_si128(bytes, _mm_set1_epi8(0x20));
        let field = u32::MAX << (32 - len);
        let digits = (digit_mask(low) | digit_mask(high) << 16) & field;
        let points = (mask_of(low, b'.') | mask_of(high, b'.') << 16) & field;
        let letters =
            (mask_of(lower_case(low), b'e') | mask_of(lower_case(high), b'e') << 16) & field;
        // The mantissa's lanes end at the exponent letter, or at the field's end.
        let (mantissa_end, exponent) = if letters == 0 {
            (32, 0)
        } else {
            if letters & letters.wrapping_sub(1) != 0 {
                return None;
            }
            let lane = letters.trailing_zeros() as usize;
            (lane, exponent_at(text, base + lane + 1, end)?)
        };
        let mantissa = field & ((1u64 << mantissa_end) - 1) as u32;
        let count = (digits & mantissa).count_ones() as usize;
        if (digits | points) & mantissa != mantissa
            || points & mantissa & (points & mantissa).wrapping_sub(1) != 0
            || count.wrapping_sub(1) >= 19
        {
            return None;
        }
        // The point's lane, the mantissa's end without one.
        let point = (u64::from(points & mantissa) | 1 << mantissa_end).trailing_zeros() as usize;
        let integer_digits = point - (32 - len);
        let fraction_digits = count - integer_digits;
        if integer_digits > 16 {
            return None;
        }
        // Each run read from the 16 bytes that end where it ends; the fraction's digits
        // above its lower 16 from the 16 bytes before those, without a branch on the count
        // (16, 17 and 18 fraction digits are equally common in such files).
        let fraction_end = base + mantissa_end;
        // SAFETY: the CPU has SSE4.1 (this function's feature); both runs end within
        // `text[base..end]` and `base ≥ 32`, so the 16 bytes before each run's end, and the
        // 16 before those, are in `text`.
        let (integer, upper, lower) = unsafe {
            (
                sixteen(text, base + point, integer_digits),
                sixteen(text, fraction_end - 16, fraction_digits.saturating_sub(16)),
                sixteen(text, fraction_end, fraction_digits.min(16)),
            )
        };
        let fraction = upper * POWERS[16] + lower;
        let significand = integer * POWERS[fraction_digits] + fraction;
        // Always Eisel–Lemire: whether a significand of 16 or 17 digits is above 2^53 (where
        // Clinger's path would not apply) is a coin toss no branch predictor gets right.
        // Where it declines (an exact short decimal can sit on its undecided edge), the
        // general scanner reads the field again.
        eisel_lemire(significand, exponent - fraction_digits as i32, negative)
    }

    /// The exponent written at `text[start..end]`: an optional sign and 1 to 4 digits.
    #[inline(always)]
    fn exponent_at(text: &[u8], start: usize, end: usize) -> Option<i32> {
        let digits = text.get(start..end)?;
        let (negative, digits) = match digits {
            [b'-', rest @ ..] => (true, rest),
            [b'+', rest @ ..] => (false, rest),
            _ => (false, digits),
        };
        if digits.is_empty() || digits.len() > 4 {
            return None;
        }
        let mut value = 0i32;
        for &digit in digits {
            let digit = digit.wrapping_sub(b'0');
            if digit > 9 {
                return None;
            }
            value = value * 10 + i32::from(digit);
        }
        Some(if negative { -value } else { value })
    }

    /// The value of the `count` (at most 16) decimal digits that end just before
    /// `text[end]`.
    ///
    /// Always inlined into its callers, which have SSE4.1, rather than compiled for the
    /// feature itself: a function of its own was not inlined into the large row parser.
    ///
    /// # Safety
    /// The CPU has SSE4.1; `16 ≤ end ≤ text.len()`.
    #[inline(always)]
    unsafe fn sixteen(text: &[u8], end: usize, count: usize) -> u64 {
        debug_assert!(16 <= end && end <= text.len() && count <= 16);
        // SAFETY: the CPU has SSE4.1, as the caller promises; `text[end − 16..end]` is in
        // bounds (the caller's promise too), and the load has no alignment requirement.
        unsafe {
            let bytes = _mm_loadu_si128(text.as_ptr().add(end - 16).cast());
            let values = _mm_sub_epi8(bytes, _mm_set1_epi8(b'0' as i8));
            // Lanes `16 − count` and above are the run's digits; those below become zeros.
            let lanes = _mm_setr_epi8(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
            let keep = _mm_cmpgt_epi8(lanes, _mm_set1_epi8(15 - count as i8));
            sixteen_digits(_mm_and_si128(values, keep))
        }
    }

    /// The 16-digit number whose digits (values 0 to 9, the most significant first) are the
    /// bytes of `digits`: pairs, then fours, then eights combined by multiply-adds, and the
    /// two eights joined.
    ///
    /// # Safety
    /// The CPU has SSE4.1 (inlined, as [`sixteen`] is, into callers that have it).
    #[inline(always)]
    unsafe fn sixteen_digits(digits: __m128i) -> u64 {
        // SAFETY: the CPU has SSSE3 and SSE4.1, as the caller promises.
        unsafe {
            let pairs = _mm_maddubs_epi16(digits, _mm_set1_epi16(0x010a));
            let quads = _mm_madd_epi16(pairs, _mm_set1_epi32(0x0001_0064));
            let packed = _mm_packus_epi32(quads, quads);
            let octets = _mm_madd_epi16(packed, _mm_set1_epi32(0x0001_2710));
            let high = _mm_cvtsi128_si32(octets) as u32;
            let low = _mm_extract_epi32::<1>(octets) as u32;
            u64::from(high) * 100_000_000 + u64::from(low)
        }
    }
}

/// The positions of every `delimiter` and line end (`\n`) in `text`, in order, and
/// `text.len()` at the end when the text does not end with a line end, into
/// `marks[..count]`; returns `count`.
///
/// 32 bytes at a time with AVX2 where the CPU has it, eight at a time otherwise; the
/// positions of a block's marks are written without a branch per mark. `marks` is a buffer
/// that keeps its length from one call to the next, so that it is not filled with zeros
/// again for every stretch.
fn find_marks(text: &[u8], delimiter: u8, marks: &mut Vec<u32>) -> usize {
    #[cfg(target_arch = "x86_64")]
    let wide = std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("popcnt");
    #[cfg(not(target_arch = "x86_64"))]
    let wide = false;
    find_marks_with(text, delimiter, marks, wide)
}

/// [`find_marks`], with AVX2 only when `avx2` (which must then be available).
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables, unused_mut))]
fn find_marks_with(text: &[u8], delimiter: u8, marks: &mut Vec<u32>, avx2: bool) -> usize {
    let mut count = 0;
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: the CPU has AVX2 and POPCNT, the features the function is compiled for.
        done = unsafe { find_marks_avx2(text, delimiter, marks, &mut count) };
    }
    for (index, chunk) in text[done..].chunks(8).enumerate() {
        let word = eight_bytes(chunk, 0);
        let bits = bytes_equal(word, delimiter) | bytes_equal(word, b'\n');
        // Bit 8·i + 7 stands for byte i; a short last chunk is padded with zero bytes,
        // which are neither.
        mark_positions(marks, &mut count, done + 8 * index, bits, 3);
    }
    if text.last().is_some_and(|&b| b != b'\n') {
        if marks.len() == count {
            marks.push(0);
        }
        marks[count] = text.len() as u32;
        count += 1;
    }
    count
}

/// Find the marks of the whole 32-byte blocks of `text` (see [`find_marks`]); returns the
/// bytes done.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
fn find_marks_avx2(text: &[u8], delimiter: u8, marks: &mut Vec<u32>, count: &mut usize) -> usize {
    use std::arch::x86_64::*;
    let delimiters = _mm256_set1_epi8(delimiter as i8);
    let newlines = _mm256_set1_epi8(b'\n' as i8);
    let blocks = text.len() / 32;
    for (index, block) in text.chunks_exact(32).enumerate() {
        // SAFETY: `block` is 32 readable bytes; the load has no alignment requirement.
        let bytes = unsafe { _mm256_loadu_si256(block.as_ptr().cast()) };
        let hits = _mm256_or_si256(
            _mm256_cmpeq_epi8(bytes, delimiters),
            _mm256_cmpeq_epi8(bytes, newlines),
        );
        let bits = _mm256_movemask_epi8(hits) as u32;
        mark_positions(marks, count, 32 * index, u64::from(bits), 0);
    }
    32 * blocks
}

/// Append `base + (bit index >> shift)` for every set bit of `bits` to `marks[..*count]`.
///
/// `marks` is used as a buffer beyond `count`: the first four positions are written whatever
/// `bits` holds (unused slots are overwritten later), and only a block with more marks than
/// that loops, so the usual block costs no mispredicted branch.
#[inline(always)]
fn mark_positions(marks: &mut Vec<u32>, count: &mut usize, base: usize, bits: u64, shift: u32) {
    if marks.len() < *count + 64 {
        marks.resize(2 * marks.len() + 64, 0);
    }
    let base = base as u32;
    let slots: &mut [u32; 4] = (&mut marks[*count..*count + 4])
        .try_into()
        .expect("four slots");
    let mut rest = bits;
    for slot in slots.iter_mut() {
        *slot = base + (rest.trailing_zeros() >> shift);
        rest &= rest.wrapping_sub(1);
    }
    let mut at = *count + 4;
    while rest != 0 {
        marks[at] = base + (rest.trailing_zeros() >> shift);
        rest &= rest - 1;
        at += 1;
    }
    *count += bits.count_ones() as usize;
}

/// The bytes of `word` equal to `byte`, as their top bits (`0x80` in each such byte).
///
/// Exact for every byte, with no false positives above a match (unlike the shorter
/// `(v − 0x01…) & !v` test): `(v & 0x7f) + 0x7f` sets the top bit of every byte whose low
/// seven bits are not all zero, without a carry into the next byte.
#[inline(always)]
fn bytes_equal(word: u64, byte: u8) -> u64 {
    let v = word ^ u64::from_ne_bytes([byte; 8]);
    let low7 = 0x7f7f_7f7f_7f7f_7f7f;
    !(((v & low7) + low7) | v | low7)
}

/// Parse one finite number, or say what is wrong with the cell.
fn parse_number(field: &[u8]) -> std::result::Result<f64, String> {
    if let Some(value) = parse_fast(field) {
        return Ok(value);
    }
    if field.is_empty() {
        return Err("empty cell".into());
    }
    let text = std::str::from_utf8(field).map_err(|_| "cell is not valid UTF-8".to_string())?;
    match text.parse::<f64>() {
        Ok(value) if value.is_finite() => Ok(value),
        Ok(_) => Err(format!(
            "value '{text}' is not finite (NaN and Inf are not data)"
        )),
        Err(_) if text.contains(',') => Err(format!(
            "cannot read '{text}' as a number (a decimal comma, where the file's first data line has points)"
        )),
        Err(_) => Err(format!("cannot read '{text}' as a number")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delimiters_and_comments_parse() {
        assert_eq!(parse_delimiter("tab"), Ok(b'\t'));
        assert_eq!(parse_delimiter("\\t"), Ok(b'\t'));
        assert_eq!(parse_delimiter("\t"), Ok(b'\t'));
        assert_eq!(parse_delimiter(";"), Ok(b';'));
        assert!(parse_delimiter(".").is_err());
        assert_eq!(parse_comment("#"), Ok(b'#'));
        assert!(parse_comment("-").is_err());
        assert!(parse_comment("ab").is_err());
    }

    #[test]
    fn fast_parser_agrees_with_the_standard_one_bit_for_bit() {
        let mut lcg = miso_testkit::Lcg::new(1);
        let mut next = move || lcg.next_u64() >> 11;
        let mut cases: Vec<String> = [
            "0",
            "-0",
            "+1",
            "1.",
            ".5",
            "0.1",
            "1e22",
            "1e23",
            "9007199254740993",
            "1e-22",
            "123456789012345678901",
            "4.9e-324",
            "-1.5E+3",
            "00012.50",
            "1e",
            ".",
            "-",
            "1x",
            "inf",
            "NaN",
            "1e0001",
            "52.4287",
            "0.205110164",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for _ in 0..100_000 {
            let bits = next();
            let value = f64::from_bits(bits << 11 | next() & 0x7ff) % 1e6;
            let digits = (next() % 18) as usize + 1;
            cases.push(format!("{value:.digits$e}"));
            cases.push(format!("{:.*}", (next() % 12) as usize, value));
            cases.push(format!("{}", (next() % 100_000) as f64 / 10_000.0));
        }
        let mut taken = 0;
        #[cfg(target_arch = "x86_64")]
        let sse41 = std::arch::is_x86_feature_detected!("sse4.1")
            && std::arch::is_x86_feature_detected!("popcnt");
        #[cfg(target_arch = "x86_64")]
        let (mut taken_simd, mut taken_long) = (0, 0);
        for case in &cases {
            let fast = parse_fast(case.as_bytes());
            let standard = case.parse::<f64>().ok();
            if let Some(fast) = fast {
                assert_eq!(Some(fast.to_bits()), standard.map(f64::to_bits), "{case}");
                taken += 1;
            }
            #[cfg(target_arch = "x86_64")]
            if sse41 {
                // The field followed by a delimiter and other text, as in a file.
                let text = format!("{case},9876543210.5,\n");
                // SAFETY: the CPU has SSE4.1 and POPCNT.
                if let Some(simd) = unsafe { simd::field(text.as_bytes(), 0, case.len()) } {
                    assert_eq!(Some(simd.to_bits()), standard.map(f64::to_bits), "{case}");
                    taken_simd += 1;
                }
                // After a line of other text, as the long-field reader needs.
                let text = format!("{LONG_FIELD_PREFIX}{case},9876543210.5,\n");
                let start = LONG_FIELD_PREFIX.len();
                // SAFETY: the CPU has SSE4.1 and POPCNT.
                let long = unsafe { simd::long_field(text.as_bytes(), start, start + case.len()) };
                if let Some(long) = long {
                    assert_eq!(Some(long.to_bits()), standard.map(f64::to_bits), "{case}");
                    taken_long += 1;
                }
            }
        }
        #[cfg(target_arch = "x86_64")]
        if sse41 {
            assert!(
                taken_simd > cases.len() / 3,
                "SSE4.1 path took {taken_simd}"
            );
            assert!(
                taken_long > cases.len() / 2,
                "long-field path took {taken_long}"
            );
        }
        // The fast path must be the common path, not a parser that declines everything.
        assert!(
            taken > cases.len() / 2,
            "fast path took {taken} of {}",
            cases.len()
        );
        for short in [
            "0.0001",
            "52.4287",
            "-0.205110164",
            "1.25e-7",
            "123456789.5",
        ] {
            assert!(parse_fast(short.as_bytes()).is_some(), "{short}");
        }
    }

    /// `value` as C's `%.17g` writes it (numpy's `savetxt(fmt="%.17g")`): 17 significant
    /// digits, positional for decimal exponents −5 to 16, trailing zeros dropped.
    fn percent_17g(value: f64) -> String {
        let scientific = format!("{value:.16e}");
        let (digits, exponent) = scientific.split_once('e').unwrap();
        let exponent: i32 = exponent.parse().unwrap();
        let trim = |text: &str| {
            if text.contains('.') {
                text.trim_end_matches('0').trim_end_matches('.').to_string()
            } else {
                text.to_string()
            }
        };
        if (-5..17).contains(&exponent) {
            trim(&format!("{value:.*}", (16 - exponent) as usize))
        } else {
            format!(
                "{}e{}{:02}",
                trim(digits),
                if exponent < 0 { '-' } else { '+' },
                exponent.abs()
            )
        }
    }

    /// Arbitrary doubles (random bit patterns: every exponent, subnormals included) as
    /// Rust's `{}` and `{:e}` (shortest round trip, as pandas' `to_csv` and Python's `repr`
    /// write them) and as `%.17g` write them: read exactly as `str::parse` reads them, and
    /// nearly all of them on the fast path, which a 17-digit significand no longer leaves.
    #[test]
    fn full_precision_doubles_are_read_exactly_on_the_fast_path() {
        let mut random = miso_testkit::SplitMix::new(17);
        let mut cases = Vec::new();
        let mut others = Vec::new();
        for _ in 0..100_000 {
            let value = f64::from_bits(random.next_u64());
            if !value.is_finite() {
                continue;
            }
            // Data-like magnitudes too: most measured values lie within 1e-6..1e6.
            let scaled = (random.uniform() - 0.5) * 10f64.powi((random.next_u64() % 13) as i32 - 6);
            for v in [value, scaled] {
                cases.push(format!("{v:e}"));
                cases.push(percent_17g(v));
            }
            cases.push(format!("{scaled}"));
            // Positional, every digit written out (`1e300` as 301 digits): exact, though
            // more than 19 significant digits leave the fast path.
            others.push(format!("{value}"));
        }
        let edges = [
            "9007199254740991",
            "9007199254740992",
            "9007199254740993",
            "9007199254740994",
            "9007199254740995",
            "18446744073709551615",
            "18446744073709551616",
            "9999999999999999999",
            "99999999999999999999",
            "12345678901234567890",
            "0.00012345678901234567",
            "-0.000000000000000000012345678901234567",
            "2.2250738585072011e-308",
            "2.2250738585072014e-308",
            "4.9406564584124654e-324",
            "2.4703282292062327e-324",
            "1.7976931348623157e308",
            "1.7976931348623159e308",
            "1e308",
            "1e-308",
            "1e-400",
            "1e400",
            "-0",
            "-0.0",
            "-0e9999",
            "0e-9999",
            "1e9999",
            "9.109383701528e-31",
            "0.30000000000000004",
            "123456789012345678e-10",
            "7.2057594037927933e16",
            "1.00000000000000011102230246251565404236316680908203125",
            "1.0000000000000001110223024625156540423631668090820312",
            "1.00000000000000011102230246251565404236316680908203124",
            "2.0000000000000004440892098500626161694526672363281250",
        ];
        cases.extend(edges.iter().map(|s| s.to_string()));
        let mut taken = 0;
        for (index, case) in cases.iter().chain(&others).enumerate() {
            let standard = case.parse::<f64>().ok().filter(|v| v.is_finite());
            if let Some(fast) = parse_fast(case.as_bytes()) {
                assert_eq!(Some(fast.to_bits()), standard.map(f64::to_bits), "{case}");
                taken += usize::from(index < cases.len());
            }
            // What the reader as a whole returns, whichever path reads it.
            let read = parse_number(case.as_bytes()).ok();
            assert_eq!(read.map(f64::to_bits), standard.map(f64::to_bits), "{case}");
        }
        assert!(
            taken as f64 > 0.99 * cases.len() as f64,
            "fast path took {taken} of {}",
            cases.len()
        );
        for edge in ["9007199254740993", "0.30000000000000004", "-0", "1e308"] {
            assert!(parse_fast(edge.as_bytes()).is_some(), "{edge}");
        }
    }

    /// Every field of the fuzz corpus's CSV files, read by the fast path, is what
    /// `str::parse` reads.
    #[test]
    fn fuzz_corpus_fields_read_as_the_standard_parser_reads_them() {
        let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/csv");
        let Ok(entries) = std::fs::read_dir(&corpus) else {
            return;
        };
        let mut fields = 0;
        for entry in entries {
            let bytes = std::fs::read(entry.unwrap().path()).unwrap();
            for field in bytes[1.min(bytes.len())..]
                .split(|&b| matches!(b, b',' | b';' | b'\t' | b'\n' | b'\r' | b' '))
            {
                let standard = std::str::from_utf8(field)
                    .ok()
                    .and_then(|text| text.parse::<f64>().ok())
                    .filter(|v| v.is_finite());
                if let Some(fast) = parse_fast(field) {
                    assert_eq!(
                        Some(fast.to_bits()),
                        standard.map(f64::to_bits),
                        "{field:?}"
                    );
                    fields += 1;
                }
            }
        }
        assert!(fields > 0, "no numbers in {}", corpus.display());
    }

    /// Every shape the SSE4.1 reader takes (sign, 1 to 16 bytes, the point anywhere or
    /// nowhere) is read, and read as `str::parse` reads it; longer fields are declined.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn sse41_fields_of_every_length_and_point_position() {
        if !(std::arch::is_x86_feature_detected!("sse4.1")
            && std::arch::is_x86_feature_detected!("popcnt"))
        {
            return;
        }
        for sign in ["", "-", "+"] {
            for len in 1..=17usize {
                for point in (0..len).map(Some).chain([None]) {
                    for seed in 0..7u32 {
                        let body: String = (0..len)
                            .map(|i| match point {
                                Some(p) if p == i => '.',
                                _ => char::from(b'0' + ((i as u32 * 7 + seed * 3) % 10) as u8),
                            })
                            .collect();
                        let case = format!("{sign}{body}");
                        let text = format!("{case},98765432109876543,\n");
                        let digits = len - usize::from(point.is_some());
                        // SAFETY: the CPU has SSE4.1 and POPCNT.
                        let got = unsafe { simd::field(text.as_bytes(), 0, case.len()) };
                        let standard = case.parse::<f64>().ok();
                        if len <= 16 && (1..=15).contains(&digits) {
                            assert_eq!(got.map(f64::to_bits), standard.map(f64::to_bits), "{case}");
                        } else {
                            assert_eq!(got, None, "{case}");
                        }
                    }
                }
            }
        }
    }

    /// What comes before a field in the long-field reader's tests: 64 bytes of other rows.
    #[cfg(target_arch = "x86_64")]
    const LONG_FIELD_PREFIX: &str =
        "0.25,1e3,-7\n0.25,1e3,-7\n0.25,1e3,-7\n0.25,1e3,-7\n0.25,1e3,-7\n0.2\n";

    /// Every shape the long-field reader takes (sign, 1 to 19 digits, the point anywhere or
    /// nowhere, with and without an exponent, up to 32 bytes) is read, and read as
    /// `str::parse` reads it; anything else is declined.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn sse41_long_fields_of_every_shape() {
        if !(std::arch::is_x86_feature_detected!("sse4.1")
            && std::arch::is_x86_feature_detected!("popcnt"))
        {
            return;
        }
        assert_eq!(LONG_FIELD_PREFIX.len(), 64);
        let mut read = 0;
        for sign in ["", "-", "+"] {
            for len in 1..=34usize {
                for point in (0..len).map(Some).chain([None]) {
                    for exponent in ["", "e-05", "E+17", "e3", "e-100", "e+0200"] {
                        for seed in 0..3u32 {
                            let body: String = (0..len)
                                .map(|i| match point {
                                    Some(p) if p == i => '.',
                                    _ => char::from(
                                        b'0' + ((i as u32 * 7 + seed * 3 + 1) % 10) as u8,
                                    ),
                                })
                                .collect();
                            let case = format!("{sign}{body}{exponent}");
                            let text = format!("{LONG_FIELD_PREFIX}{case},98765432109876543,\n");
                            let start = LONG_FIELD_PREFIX.len();
                            // SAFETY: the CPU has SSE4.1 and POPCNT.
                            let got = unsafe {
                                simd::long_field(text.as_bytes(), start, start + case.len())
                            };
                            let standard = case.parse::<f64>().ok();
                            let digits = len - usize::from(point.is_some());
                            let bytes = len + exponent.len();
                            let integer_digits = point.unwrap_or(len);
                            if bytes <= 32 && (1..=19).contains(&digits) && integer_digits <= 16 {
                                // The decimal taken apart here, and rounded by the
                                // method the reader uses, which declines the products it
                                // cannot decide (tested against `str::parse` on its own).
                                let mantissa: String =
                                    body.chars().filter(char::is_ascii_digit).collect();
                                let fraction = point.map_or(0, |p| len - 1 - p) as i32;
                                let power = exponent
                                    .get(1..)
                                    .map_or(0, |e| e.parse::<i32>().expect("the test's exponents"));
                                let rounded = eisel_lemire(
                                    mantissa.parse().expect("at most 19 digits"),
                                    power - fraction,
                                    sign == "-",
                                );
                                assert_eq!(
                                    got.map(f64::to_bits),
                                    rounded.map(f64::to_bits),
                                    "{case}"
                                );
                                if let Some(got) = got {
                                    assert_eq!(Some(got.to_bits()), standard.map(f64::to_bits));
                                    read += 1;
                                }
                            } else {
                                assert_eq!(got, None, "{case}");
                            }
                        }
                    }
                }
            }
        }
        assert!(read > 10_000, "{read} shapes read");
        // Not numbers, or not in the reader's shape: declined, whatever `str::parse` says.
        for case in [
            ".",
            "-",
            "1.2.3",
            "1e5e5",
            "1-2",
            "1e",
            "e5",
            "1e+",
            "1e12345",
            "--1",
            "1,5",
            "0.12345678901234567890",
            "1 .5",
            "1e5.0",
        ] {
            let text = format!("{LONG_FIELD_PREFIX}{case}\n");
            let start = LONG_FIELD_PREFIX.len();
            // SAFETY: the CPU has SSE4.1 and POPCNT.
            let got = unsafe { simd::long_field(text.as_bytes(), start, start + case.len()) };
            assert_eq!(got, None, "{case}");
        }
        // Too close to the start of the text for the loads before the field.
        let case = "0.33231932078346726";
        // SAFETY: the CPU has SSE4.1 and POPCNT.
        let got = unsafe { simd::long_field(case.as_bytes(), 0, case.len()) };
        assert_eq!(got, None);
    }

    #[test]
    fn digit_runs_of_every_length_and_any_stop_byte() {
        for count in 0..=8 {
            for stop in [b',', b'.', b'e', b'\n', b'/', b':', 0u8, 0xff] {
                let mut bytes = [stop; 8];
                let mut expected = 0u64;
                for (i, byte) in bytes.iter_mut().take(count).enumerate() {
                    let digit = (i * 7 + count) % 10;
                    *byte = b'0' + digit as u8;
                    expected = expected * 10 + digit as u64;
                }
                let run = digit_run(u64::from_le_bytes(bytes));
                assert_eq!(run, (expected, count), "{count} digits then {stop:#x}");
            }
        }
    }

    /// Marks found in blocks agree with a byte-by-byte search, for every length around the
    /// block sizes, with blocks full of marks, and with and without a final line end.
    #[test]
    fn marks_are_every_delimiter_and_line_end() {
        let mut lcg = miso_testkit::Lcg::new(5);
        let mut marks = Vec::new();
        for len in (0..100).chain([255, 256, 257, 1000]) {
            for density in [3u64, 16] {
                let text: Vec<u8> = (0..len)
                    .map(|_| {
                        let state = lcg.next_u64();
                        match (state >> 33) % density {
                            0 => b',',
                            1 => b'\n',
                            2 => b';',
                            _ => b'0' + ((state >> 40) % 10) as u8,
                        }
                    })
                    .collect();
                let mut expected: Vec<u32> = (0..len as u32)
                    .filter(|&i| matches!(text[i as usize], b',' | b'\n'))
                    .collect();
                if text.last().is_some_and(|&b| b != b'\n') {
                    expected.push(len as u32);
                }
                // The buffer is used again, as a stream does, at every length.
                let count = find_marks(&text, b',', &mut marks);
                assert_eq!(marks[..count], expected, "length {len}, density {density}");
                let count = find_marks_with(&text, b',', &mut marks, false);
                assert_eq!(
                    marks[..count],
                    expected,
                    "eight bytes at a time, length {len}"
                );
            }
        }
    }

    /// The stretch parser against a plain reference (split lines, split fields, the general
    /// number parser) on text that mixes fast rows with every kind of row the fast path
    /// refuses: a comment holding delimiters, quotes, blank lines, CRLF, spaces, exponents,
    /// long numbers; with and without a final line end.
    #[test]
    fn stretches_parse_like_a_plain_line_by_line_reader() {
        let lines = [
            "0.5,-12345678901,3e2",
            "# a comment, with delimiters,,",
            "\"1.5\",2,3",
            "",
            "1.25,2,3\r",
            " 4 ,5, 6",
            "-0.000123456789,1234567890123456789,+7.",
            "\r",
            ".5,0,-0",
            "1.5e-7,2E+3,123456789012.345",
        ];
        let layout = Layout {
            columns: 3,
            delimiter: b',',
            comment: Some(b'#'),
            index_column: false,
            trailing_delimiter: false,
        };
        let mut expected: Vec<Vec<u64>> = vec![Vec::new(); 3];
        let mut expected_lines = Vec::new();
        for (number, line) in lines.iter().enumerate() {
            let row = line.strip_suffix('\r').unwrap_or(line);
            if row.is_empty() || row.starts_with('#') {
                continue;
            }
            for (column, field) in expected.iter_mut().zip(row.split(',')) {
                column.push(parse_number(unquote(field.as_bytes())).unwrap().to_bits());
            }
            expected_lines.push(number as u64);
        }
        let mut piece = Piece::default();
        // The plain path, and whatever `parse_piece` picks on this CPU.
        let parsers: [StretchParser; 2] = [parse_piece_with::<false>, parse_piece];
        for (final_line_end, parse) in [true, false]
            .into_iter()
            .flat_map(|end| parsers.map(|p| (end, p)))
        {
            let mut text = lines.join("\n");
            if final_line_end {
                text.push('\n');
            }
            parse(text.as_bytes(), layout, &mut piece)
                .map_err(|(line, _)| line)
                .unwrap();
            for (c, column) in piece.columns.iter().enumerate() {
                let got: Vec<u64> = column.iter().map(|v| v.to_bits()).collect();
                assert_eq!(got, expected[c], "column {c}");
            }
            assert_eq!(piece.lines, expected_lines);
            assert_eq!(piece.newlines, lines.len() as u64);
        }
        // A ragged row after fast ones is reported at its own line.
        let text = b"1,2,3\n4,5,6\n7,8\n9,10,11\n";
        match parse_piece(text, layout, &mut piece) {
            Err((2, RowError::Ragged { fields: 2 })) => {}
            Err((line, _)) => panic!("error at line {line}"),
            Ok(()) => panic!("a ragged row was accepted"),
        }
    }

    /// A reader that hands out its text in reads of varying, mostly small, sizes.
    struct Trickle {
        text: Vec<u8>,
        at: usize,
        read: usize,
    }

    impl Read for Trickle {
        fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
            self.read += 1;
            let size = [1, 7, 4096, 65_536, 300_000][self.read % 5];
            let n = size.min(out.len()).min(self.text.len() - self.at);
            out[..n].copy_from_slice(&self.text[self.at..self.at + n]);
            self.at += n;
            Ok(n)
        }
    }

    /// Every row and its file line, batch by batch through [`CsvStream`], or the error.
    fn stream_rows(text: &[u8]) -> Result<(Vec<Vec<u64>>, Vec<u64>)> {
        let reader = Trickle {
            text: text.to_vec(),
            at: 0,
            read: 0,
        };
        let source = Source::new(Path::new("chunks.csv"));
        let mut stream =
            CsvStream::from_reader_with(source, Box::new(reader), CsvOptions::default())?;
        let mut columns: Vec<Vec<u64>> = vec![Vec::new(); stream.names().len()];
        let mut lines = Vec::new();
        while let Some(pieces) = stream.next_batch()? {
            for piece in pieces {
                for (column, part) in columns.iter_mut().zip(&piece.columns) {
                    column.extend(part.iter().map(|v| v.to_bits()));
                }
                lines.extend_from_slice(&piece.lines);
            }
        }
        Ok((columns, lines))
    }

    #[test]
    fn read_ahead_chunks_cut_at_line_ends_lose_and_repeat_nothing() {
        // About 3.4 MB of rows of varying length, so that reads and chunks end anywhere in a
        // line, and one row longer than a chunk (1.2 MB of leading zeros).
        let mut text = String::from("t,a,b\n");
        let mut expected: Vec<Vec<u64>> = vec![Vec::new(); 3];
        let mut expected_lines = Vec::new();
        for n in 0..120_000u64 {
            let row = if n == 70_000 {
                format!("{n},{}1.5,-2", "0".repeat(1_200_000))
            } else {
                format!("{n},{},{}", (n as f64 * 0.37).sin(), n % 1000)
            };
            for (column, field) in expected.iter_mut().zip(row.split(',')) {
                column.push(field.parse::<f64>().unwrap().to_bits());
            }
            // The header is line 1.
            expected_lines.push(n + 2);
            text.push_str(&row);
            text.push('\n');
        }
        assert!(text.len() > 4 * READ_AHEAD_BYTES);
        let (columns, lines) = stream_rows(text.as_bytes()).unwrap();
        assert_eq!(lines, expected_lines);
        assert!(columns == expected, "values differ");
        // Without a final line end, the last row is still read.
        text.pop();
        let (columns, lines) = stream_rows(text.as_bytes()).unwrap();
        assert_eq!(lines, expected_lines);
        assert!(
            columns == expected,
            "values differ without a final line end"
        );
        // A bad cell far past the first chunks is reported at its own line and column.
        let bad_line = 100_002;
        let mut rows: Vec<&str> = text.split('\n').collect();
        let broken = rows[bad_line - 1].replacen(',', ",x", 1);
        rows[bad_line - 1] = &broken;
        let message = format!("{:#}", stream_rows(rows.join("\n").as_bytes()).unwrap_err());
        assert!(
            message.starts_with(&format!("chunks.csv:{bad_line}:2 (column 'a')")),
            "{message}"
        );
    }
}

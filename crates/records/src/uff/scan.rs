//! The scan over the datasets at open: each dataset 58's header records, its data located
//! (ASCII or binary 58b), other datasets skipped, truncation told.

use super::*;

/// Where the file ends early.
pub(super) struct Cut {
    /// The listed channel whose data the cut is in, with its complete samples (> 0).
    pub(super) channel: Option<(usize, u64)>,
    /// What was being read, for the warning.
    pub(super) what: String,
}

/// The fields of a `58b`-style dataset line.
pub(super) struct BinaryHeader {
    pub(super) byte_order: i64,
    pub(super) fp_format: i64,
    pub(super) ascii_lines: u64,
    pub(super) bytes: u64,
}

/// The open-time pass over the file.
pub(super) struct Scan<'a> {
    pub(super) path: &'a Path,
    pub(super) r: BufReader<Input>,
    /// Byte offset of the next unread byte.
    pub(super) pos: u64,
    /// Number of the next line, while no binary data has been skipped.
    pub(super) line: Option<u64>,
    pub(super) len: u64,
}

/// One line read in the scan.
pub(super) struct Line {
    pub(super) start: u64,
    pub(super) number: Option<u64>,
    pub(super) terminated: bool,
}

impl Scan<'_> {
    pub(super) fn io(&self, err: io::Error) -> ReadError {
        ReadError::io(self.path, Some(self.pos), err)
    }

    pub(super) fn corrupt(&self, byte: u64, what: impl Into<String>) -> ReadError {
        ReadError::corrupt(self.path, byte, what)
    }

    /// The next line, or `None` at the end of the file.
    pub(super) fn line(&mut self, buf: &mut Vec<u8>) -> Result<Option<Line>> {
        let start = self.pos;
        let number = self.line;
        let (consumed, terminated) = match read_line(&mut self.r, buf).map_err(|e| self.io(e))? {
            RawLine::Eof => return Ok(None),
            RawLine::Terminated(n) => (n, true),
            RawLine::Unterminated(n) => (n, false),
            RawLine::TooLong => {
                return Err(self.corrupt(
                    start,
                    format!(
                        "a line longer than {MAX_LINE} bytes (universal files have 80 columns)"
                    ),
                ))
            }
        };
        self.pos += consumed;
        self.line = self.line.map(|l| l + 1);
        Ok(Some(Line {
            start,
            number,
            terminated,
        }))
    }

    /// The next line that is not blank.
    pub(super) fn nonblank(&mut self, buf: &mut Vec<u8>) -> Result<Option<Line>> {
        loop {
            match self.line(buf)? {
                Some(line) if trim(buf).is_empty() => {
                    if !line.terminated {
                        return Ok(None);
                    }
                }
                other => return Ok(other),
            }
        }
    }

    /// Skip `n` bytes of binary data; false (at the end of the file) if fewer are left.
    pub(super) fn skip(&mut self, n: u64) -> Result<bool> {
        let Some(end) = self.pos.checked_add(n).filter(|&e| e <= self.len) else {
            return Ok(false);
        };
        self.r
            .seek(SeekFrom::Start(end))
            .map_err(|e| ReadError::io(self.path, Some(end), e))?;
        self.pos = end;
        self.line = None;
        Ok(true)
    }
}

/// What the scan of one dataset found.
pub(super) enum Outcome {
    Done,
    Cut(Cut),
}

/// The parts of a dataset 58 header that matter here.
pub(super) struct Header58 {
    pub(super) name: String,
    pub(super) unit: String,
    pub(super) id_lines: [String; 4],
    pub(super) function_type: i64,
    pub(super) ordinate_type: i64,
    pub(super) values: u64,
    pub(super) even: bool,
    pub(super) increment: f64,
    /// Significant digits the increment is written with.
    pub(super) increment_digits: u32,
}

/// Everything `open` gathers.
pub(super) struct Index {
    pub(super) channels: Vec<ChannelInfo>,
    pub(super) records: Vec<Record>,
    pub(super) metadata: Option<Vec<(String, String)>>,
    pub(super) warnings: Vec<String>,
    pub(super) datasets_58: u64,
    /// Datasets 58 skipped (only the first [`MAX_SKIP_NOTES`] get a warning each).
    pub(super) skipped: u64,
    pub(super) other_datasets: Vec<String>,
    pub(super) binary_58: bool,
    pub(super) text_58: bool,
}

/// The file must open with a `-1` line (after blank lines, if any).
pub(super) fn check_magic(path: &Path, r: &mut BufReader<Input>) -> Result<()> {
    let head = r.fill_buf().map_err(|e| ReadError::io(path, Some(0), e))?;
    let head = &head[..head.len().min(4096)];
    let start = head.iter().position(|b| !b.is_ascii_whitespace());
    let bad = || {
        ReadError::new(
            path,
            Position::byte(0),
            ErrorKind::BadMagic {
                format: "universal file (UFF)",
                expected: "a '    -1' line".to_string(),
            },
        )
    };
    let Some(start) = start else {
        return Err(ReadError::file(path, ErrorKind::Empty));
    };
    let rest = &head[start..];
    if rest.starts_with(b"-1") && rest.get(2).is_none_or(|b| b.is_ascii_whitespace()) {
        Ok(())
    } else {
        Err(bad())
    }
}

/// Decide what a file that ends early gives: the error, or (allowed) the channels cut to
/// their complete samples and a warning.
pub(super) fn truncated(
    path: &Path,
    len: u64,
    index: &mut Index,
    cut: Cut,
    options: &ReadOptions,
) -> Result<()> {
    let complete = match cut.channel {
        Some((_, complete)) => complete,
        None => index.records.iter().map(|r| r.samples).min().unwrap_or(0),
    };
    if !options.allow_truncated {
        let channel = cut
            .channel
            .map(|(i, _)| ChannelRef::new(i, index.channels[i].name.clone()));
        return Err(ReadError::new(
            path,
            Position::Binary {
                byte: len,
                channel,
                sample: None,
            },
            ErrorKind::Truncated {
                complete_samples: complete,
            },
        ));
    }
    match cut.channel {
        Some((i, complete)) => {
            for (record, channel) in index.records.iter_mut().zip(&mut index.channels) {
                record.samples = record.samples.min(complete);
                channel.samples = Some(record.samples);
            }
            index.warnings.push(format!(
                "the file ends at byte {len}, inside the data of channel {} ({}): every channel is read up to its {complete} complete samples",
                i + 1,
                index.channels[i].name
            ));
        }
        None => index.warnings.push(format!(
            "the file ends at byte {len}, inside {}: the datasets before it are read",
            cut.what
        )),
    }
    Ok(())
}

/// Parse a dataset number line: the number, and the binary fields where it reads `NNb`.
pub(super) fn dataset_line(
    scan: &Scan,
    start: u64,
    line: &[u8],
) -> Result<(u64, Option<BinaryHeader>)> {
    let t = trim(line);
    let digits = t.iter().take_while(|b| b.is_ascii_digit()).count();
    let bad =
        |what: &str| scan.corrupt(start, format!("dataset number line '{}': {what}", text(t)));
    let number = std::str::from_utf8(&t[..digits])
        .ok()
        .and_then(|s| s.parse::<u64>().ok())
        .ok_or_else(|| bad("no dataset number"))?;
    let rest = &t[digits..];
    if rest.first().is_some_and(|b| b.eq_ignore_ascii_case(&b'b')) {
        let mut f = cells(&rest[1..]).map(|(_, c)| integer(c));
        let mut next = || f.next().flatten();
        let (Some(byte_order), Some(fp_format), Some(ascii_lines), Some(bytes)) =
            (next(), next(), next(), next())
        else {
            return Err(bad(
                "a binary dataset line needs byte ordering, floating-point format, ASCII lines and bytes",
            ));
        };
        let (Ok(ascii_lines), Ok(bytes)) = (u64::try_from(ascii_lines), u64::try_from(bytes))
        else {
            return Err(bad("negative line or byte count"));
        };
        Ok((
            number,
            Some(BinaryHeader {
                byte_order,
                fp_format,
                ascii_lines,
                bytes,
            }),
        ))
    } else if trim(rest).is_empty() || rest[0].is_ascii_whitespace() {
        Ok((number, None))
    } else {
        Err(bad("not a dataset number"))
    }
}

/// Scan one dataset, its opening `-1` already read.
pub(super) fn dataset(
    scan: &mut Scan,
    index: &mut Index,
    options: &ReadOptions,
    buf: &mut Vec<u8>,
    values: &mut Vec<f64>,
) -> Result<Outcome> {
    let dataset_start = scan.pos;
    let Some(id) = scan.line(buf)? else {
        return Ok(Outcome::Cut(Cut {
            channel: None,
            what: format!("the dataset opened at byte {dataset_start}"),
        }));
    };
    let (number, binary) = dataset_line(scan, id.start, buf)?;
    if number != 58 {
        let name = format!("{number}{}", if binary.is_some() { "b" } else { "" });
        if (index.other_datasets.len() as u64) < MAX_SKIP_NOTES
            && !index.other_datasets.contains(&name)
        {
            index.other_datasets.push(name.clone());
        }
        let what = format!("dataset {name} at byte {}", id.start);
        return skip_dataset(scan, buf, binary.as_ref(), 0, what);
    }
    index.datasets_58 += 1;
    let k = index.datasets_58;
    let what = format!("dataset 58 at byte {}", id.start);
    let Some((records, starts)) = header_records(scan, buf, binary.is_some())? else {
        return Ok(Outcome::Cut(Cut {
            channel: None,
            what: format!("the header of {what}"),
        }));
    };
    let header = header_58(scan, k, &records, &starts)?;
    if index.metadata.is_none() {
        let meta = header
            .id_lines
            .iter()
            .enumerate()
            .filter(|(_, v)| !v.is_empty())
            .map(|(i, v)| (format!("ID line {}", i + 2), v.clone()))
            .collect();
        index.metadata = Some(meta);
    }
    let (precision, storage, skip_reason) = channel_kind(scan, id.start, &header, &binary)?;
    let name = if header.name.is_empty() {
        format!("record{k}")
    } else {
        header.name.clone()
    };
    let (Some(precision), None) = (precision, &skip_reason) else {
        index.skipped += 1;
        if index.skipped <= MAX_SKIP_NOTES {
            index.warnings.push(format!(
                "{what} ('{name}'): {}; skipped",
                skip_reason.unwrap_or_default()
            ));
        }
        return skip_dataset(scan, buf, binary.as_ref(), 11, what);
    };
    let rate = channel_rate(scan, &header, options, &name, starts[6])?;
    let index_of = index.channels.len();
    let data_type = data_type_name(storage, precision, header.even);
    let mut record = Record {
        storage,
        precision,
        uneven: !header.even,
        data_offset: scan.pos,
        data_line: scan.line,
        samples: header.values,
    };
    let channel = ChannelInfo {
        group: String::new(),
        name: name.clone(),
        unit: header.unit.clone(),
        sample_rate_hz: rate,
        samples: Some(header.values),
        data_type,
    };
    if record.uneven {
        // Listed, refused when selected: its values are not read here.
        let outcome = skip_dataset(scan, buf, binary.as_ref(), 11, what)?;
        if matches!(outcome, Outcome::Done) {
            push_channel(index, record, channel);
        }
        return Ok(outcome);
    }
    let outcome = match storage {
        Storage::Text => text_data(scan, buf, values, &record, &channel, index_of, &what)?,
        Storage::Binary { .. } => {
            let bytes = binary.as_ref().map_or(0, |b| b.bytes);
            binary_data(scan, buf, &record, &channel, index_of, bytes, starts[6])?
        }
    };
    match outcome {
        Ok(()) => {
            push_channel(index, record, channel);
            Ok(Outcome::Done)
        }
        Err(complete) => {
            if complete > 0 {
                record.samples = complete;
                push_channel(index, record, channel);
            }
            Ok(Outcome::Cut(Cut {
                channel: (complete > 0).then_some((index_of, complete)),
                what: format!("the data of {what} ('{name}')"),
            }))
        }
    }
}

/// Records 1-11 of a dataset 58, and the byte where each starts.
type HeaderRecords = (Vec<Vec<u8>>, Vec<u64>);

/// Records 1-11 of a dataset 58 and where each starts; `None` when the file ends among them
/// (in a binary dataset, also when its last header line is not ended).
fn header_records(
    scan: &mut Scan,
    buf: &mut Vec<u8>,
    binary: bool,
) -> Result<Option<HeaderRecords>> {
    let mut records: Vec<Vec<u8>> = Vec::with_capacity(11);
    let mut starts = Vec::with_capacity(11);
    for _ in 0..11 {
        match scan.line(buf)? {
            Some(line) if line.terminated || !binary => {
                records.push(buf.clone());
                starts.push(line.start);
            }
            _ => return Ok(None),
        }
    }
    Ok(Some((records, starts)))
}

/// Is the dataset a channel? Its precision and storage, or why it is skipped (the first
/// reason found: not a time response, complex or unknown ordinates, a binary format that is
/// not IEEE 754 or an unknown byte order). A 58b header that does not give 11 ASCII lines is
/// an error (at `id_start`).
fn channel_kind(
    scan: &Scan,
    id_start: u64,
    header: &Header58,
    binary: &Option<BinaryHeader>,
) -> Result<(Option<Precision>, Storage, Option<String>)> {
    let mut skip_reason = None;
    if header.function_type != 1 {
        let kind = usize::try_from(header.function_type)
            .ok()
            .and_then(|t| FUNCTION_TYPES.get(t))
            .unwrap_or(&"unknown");
        skip_reason = Some(format!(
            "function type {} ({kind}) is not a time response",
            header.function_type
        ));
    }
    let precision = match header.ordinate_type {
        2 => Some(Precision::F32),
        4 => Some(Precision::F64),
        5 | 6 => {
            skip_reason.get_or_insert_with(|| "complex ordinates are not a time signal".into());
            None
        }
        t => {
            skip_reason.get_or_insert_with(|| format!("unknown ordinate data type {t}"));
            None
        }
    };
    let mut storage = Storage::Text;
    if let Some(b) = &binary {
        if b.ascii_lines != 11 {
            return Err(scan.corrupt(
                id_start,
                format!(
                    "a 58b header line gives {} ASCII lines; dataset 58 has 11",
                    b.ascii_lines
                ),
            ));
        }
        match (b.byte_order, b.fp_format) {
            (1 | 2, 2) => {
                storage = Storage::Binary {
                    big_endian: b.byte_order == 2,
                }
            }
            (1 | 2, f) => {
                let name = match f {
                    1 => "DEC VMS",
                    3 => "IBM 5/370",
                    _ => "unknown",
                };
                skip_reason.get_or_insert_with(|| {
                    format!("floating-point format {f} ({name}) is not IEEE 754")
                });
            }
            (o, _) => {
                skip_reason.get_or_insert_with(|| format!("unknown byte ordering {o}"));
            }
        }
    }
    Ok((precision, storage, skip_reason))
}

/// The sample rate of an evenly spaced channel, from its abscissa increment (written with
/// `increment_digits` digits), else the rate of the options; `None` for an uneven abscissa.
/// No rate at all is an error at record 7 (`record_7`).
fn channel_rate(
    scan: &Scan,
    header: &Header58,
    options: &ReadOptions,
    name: &str,
    record_7: u64,
) -> Result<Option<f64>> {
    Ok(if !header.even {
        None
    } else if header.increment.is_finite() && header.increment > 0.0 {
        Some(sample_rate(header.increment, header.increment_digits))
    } else if let Some(fs) = options.fs {
        Some(fs)
    } else {
        return Err(ReadError::new(
            scan.path,
            Position::byte(record_7),
            ErrorKind::NoRate(format!(
                "channel '{name}': abscissa increment {} gives no sample rate; give one",
                header.increment
            )),
        ));
    })
}

/// The channel's data type as `info` lists it: precision, storage, byte order, spacing.
fn data_type_name(storage: Storage, precision: Precision, even: bool) -> String {
    match (storage, even) {
        (Storage::Text, true) => format!("{} (text)", precision.name()),
        (Storage::Text, false) => format!("{} (text, uneven abscissa)", precision.name()),
        (Storage::Binary { big_endian }, even) => format!(
            "{}{}{}",
            precision.name(),
            if big_endian { " (big-endian)" } else { "" },
            if even { "" } else { " (uneven abscissa)" }
        ),
    }
}

pub(super) fn push_channel(index: &mut Index, record: Record, channel: ChannelInfo) {
    match record.storage {
        Storage::Text => index.text_58 = true,
        Storage::Binary { .. } => index.binary_58 = true,
    }
    index.records.push(record);
    index.channels.push(channel);
}

/// Records 1, 2-5, 6, 7 and 9 of a dataset 58.
pub(super) fn header_58(
    scan: &Scan,
    k: u64,
    records: &[Vec<u8>],
    starts: &[u64],
) -> Result<Header58> {
    let bad = |i: usize, what: &str| {
        scan.corrupt(
            starts[i],
            format!(
                "record {} of dataset 58 number {k} ({what}): '{}'",
                i + 1,
                text(trim(&records[i]))
            ),
        )
    };
    let r6 = &records[5];
    let function_type = integer(field(r6, 0, 5))
        .or_else(|| cells(r6).next().and_then(|(_, c)| integer(c)))
        .ok_or_else(|| bad(5, "no function type"))?;
    let r7 = &records[6];
    let fixed = (
        integer(field(r7, 0, 10)),
        integer(field(r7, 10, 10)),
        integer(field(r7, 20, 10)),
        decimal(field(r7, 43, 13)),
    );
    let (ordinate_type, values, spacing, increment) = match fixed {
        (Some(a), Some(b), Some(c), Some(d)) => (a, b, c, d),
        _ => {
            let f: Vec<&[u8]> = cells(r7).map(|(_, c)| c).take(6).collect();
            match (
                f.first().and_then(|c| integer(c)),
                f.get(1).and_then(|c| integer(c)),
                f.get(2).and_then(|c| integer(c)),
                f.get(4).and_then(|c| decimal(c)),
            ) {
                (Some(a), Some(b), Some(c), Some(d)) => (a, b, c, d),
                _ => {
                    return Err(bad(
                        6,
                        "data form: type, count, spacing, minimum, increment",
                    ))
                }
            }
        }
    };
    let values = u64::try_from(values).map_err(|_| bad(6, "a negative number of values"))?;
    let even = match spacing {
        0 => false,
        1 => true,
        _ => {
            return Err(bad(
                6,
                "abscissa spacing is neither 0 (uneven) nor 1 (even)",
            ))
        }
    };
    Ok(Header58 {
        name: label(&records[0]),
        unit: label(field(&records[8], 46, 21)),
        id_lines: [1, 2, 3, 4].map(|i| label(&records[i])),
        function_type,
        ordinate_type,
        values,
        even,
        increment: increment.0,
        increment_digits: increment.1,
    })
}

/// Skip the rest of a dataset that is not read: its binary part by its byte count, text up
/// to the closing `-1`.
pub(super) fn skip_dataset(
    scan: &mut Scan,
    buf: &mut Vec<u8>,
    binary: Option<&BinaryHeader>,
    lines_read: u64,
    what: String,
) -> Result<Outcome> {
    let cut = |what: String| {
        Ok(Outcome::Cut(Cut {
            channel: None,
            what,
        }))
    };
    if let Some(b) = binary {
        for _ in lines_read..b.ascii_lines {
            match scan.line(buf)? {
                Some(line) if line.terminated => {}
                _ => return cut(what),
            }
        }
        if !scan.skip(b.bytes)? {
            return cut(what);
        }
        return closing(scan, buf, &what);
    }
    loop {
        match scan.line(buf)? {
            None => return cut(what),
            Some(_) if is_end_line(buf) => return Ok(Outcome::Done),
            Some(_) => {}
        }
    }
}

/// The closing `-1` after binary data or after a text record's values. A file that ends
/// here instead is taken as complete.
pub(super) fn closing(scan: &mut Scan, buf: &mut Vec<u8>, what: &str) -> Result<Outcome> {
    match scan.nonblank(buf)? {
        None => Ok(Outcome::Done),
        Some(_) if is_end_line(buf) => Ok(Outcome::Done),
        Some(line) => Err(scan.corrupt(
            line.start,
            format!(
                "{what}: its data should end with a '    -1' line, not '{}' (more values than record 7 declares?)",
                text(&trim(buf)[..trim(buf).len().min(40)])
            ),
        )),
    }
}

/// Scan a text record's values: their count must be the one record 7 declares. `Err(n)`:
/// the file ends after `n` complete samples.
pub(super) fn text_data(
    scan: &mut Scan,
    buf: &mut Vec<u8>,
    values: &mut Vec<f64>,
    record: &Record,
    channel: &ChannelInfo,
    index_of: usize,
    what: &str,
) -> Result<Result<(), u64>> {
    let want = record.samples;
    let mut got = 0u64;
    let mut last_line = scan.pos;
    while got < want {
        let Some(line) = scan.line(buf)? else {
            return Ok(Err(got));
        };
        if !line.terminated {
            return Ok(Err(got));
        }
        if is_end_line(buf) {
            return Err(ReadError::new(
                scan.path,
                line_position(line.start, line.number, index_of, channel, got),
                ErrorKind::Corrupt(format!(
                    "{what}: record 7 declares {want} values, the data holds {got}"
                )),
            ));
        }
        values.clear();
        parse_line(buf, record.precision.width(), values).map_err(|(col, cell)| {
            not_a_number(scan.path, &line, col, index_of, channel, got, cell)
        })?;
        got += values.len() as u64;
        last_line = line.start;
    }
    if got > want {
        return Err(scan.corrupt(
            last_line,
            format!("{what}: record 7 declares {want} values, the data holds more"),
        ));
    }
    closing(scan, buf, what).map(|_| Ok(()))
}

/// Where a text line is: its line number and channel, or where lines cannot be counted
/// (binary data before it), its byte offset, channel and first sample.
pub(super) fn line_position(
    start: u64,
    number: Option<u64>,
    index_of: usize,
    channel: &ChannelInfo,
    sample: u64,
) -> Position {
    let column = Some(ChannelRef::new(index_of, channel.name.clone()));
    match number {
        Some(line) => Position::Text { line, column },
        None => Position::Binary {
            byte: start,
            channel: column,
            sample: Some(sample),
        },
    }
}

pub(super) fn not_a_number(
    path: &Path,
    line: &Line,
    col: usize,
    index_of: usize,
    channel: &ChannelInfo,
    sample: u64,
    cell: String,
) -> ReadError {
    ReadError::new(
        path,
        line_position(
            line.start + col as u64,
            line.number,
            index_of,
            channel,
            sample,
        ),
        ErrorKind::NotANumber { text: cell },
    )
}

/// Check a binary record's byte count and skip its data. `Err(n)`: the file ends after `n`
/// complete samples.
pub(super) fn binary_data(
    scan: &mut Scan,
    buf: &mut Vec<u8>,
    record: &Record,
    channel: &ChannelInfo,
    index_of: usize,
    bytes: u64,
    record7: u64,
) -> Result<Result<(), u64>> {
    let size = record.precision.size();
    let need = record.samples.checked_mul(size);
    if need != Some(bytes) {
        return Err(ReadError::new(
            scan.path,
            Position::Binary {
                byte: record7,
                channel: Some(ChannelRef::new(index_of, channel.name.clone())),
                sample: None,
            },
            ErrorKind::Corrupt(format!(
                "record 7 declares {} {} values, the 58b header {bytes} data bytes ({} values)",
                record.samples,
                record.precision.name(),
                bytes / size
            )),
        ));
    }
    let start = scan.pos;
    if !scan.skip(bytes)? {
        return Ok(Err(scan.len.saturating_sub(start) / size));
    }
    closing(scan, buf, &format!("58b channel '{}'", channel.name)).map(|_| Ok(()))
}

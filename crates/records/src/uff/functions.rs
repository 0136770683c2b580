//! The datasets 58 that are not time responses — frequency response functions, coherences,
//! spectra — read whole: their record 6 (function type, response and reference nodes and
//! directions), abscissa, units and values, real or complex.
//!
//! The [`Reader`](super::Reader) skips them (they are no channels of a recording);
//! [`read_functions`] gives them back, for `spectral info` and for a round trip of what
//! [`write`](super::write) writes. Time responses (function type 1) are passed over. A file
//! that ends inside a dataset is [`ErrorKind::Truncated`]; a record 7 whose count the data
//! contradicts, or a cell that is no number, is [`ErrorKind::Corrupt`], at its byte.
//!
//! ```
//! use miso_records::uff::{read_functions, Values};
//! use miso_records::uff::{write_function, Dof, Function, Ordinates};
//! let h = [[1.0, -0.5], [0.125, 2.0]];
//! let function = Function {
//!     function_type: 4,
//!     id_lines: ["y/x".into(), String::new(), String::new(), String::new(), String::new()],
//!     response: Dof { node: 2, direction: -3 },
//!     reference: Dof { node: 1, direction: 1 },
//!     abscissa_min: 0.0,
//!     abscissa_increment: 0.25,
//!     ordinates: Ordinates::Complex(&h),
//!     numerator: ("y".into(), "m".into()),
//!     denominator: ("x".into(), "N".into()),
//! };
//! let path = std::env::temp_dir().join(format!("doc-functions-{}.uff", std::process::id()));
//! let mut file = std::fs::File::create(&path).unwrap();
//! write_function(&mut file, &function, 1, true).unwrap();
//! drop(file);
//! let read = read_functions(&path).unwrap();
//! std::fs::remove_file(&path).unwrap();
//! assert_eq!(read[0].values, Values::Complex(h.to_vec()));
//! assert_eq!((read[0].response_node, read[0].response_direction), (2, -3));
//! assert_eq!(read[0].numerator_unit, "m");
//! ```

use super::{cells, decimal, field, integer, is_end_line, label, number, FUNCTION_TYPES};
use crate::error::{ErrorKind, Position, ReadError, Result};
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

/// The values of a function.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// Real ordinates (types 2 and 4).
    Real(Vec<f64>),
    /// Complex ordinates `[re, im]` (types 5 and 6).
    Complex(Vec<[f64; 2]>),
}

impl Values {
    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            Values::Real(v) => v.len(),
            Values::Complex(v) => v.len(),
        }
    }

    /// True when there is no value.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One dataset 58 that is not a time response.
#[derive(Debug, Clone, PartialEq)]
pub struct FunctionDataset {
    /// Byte offset of its `-1` line.
    pub byte: u64,
    /// ID lines 1 to 5 (`NONE` read as empty).
    pub id_lines: [String; 5],
    /// Function type of record 6 (4 frequency response function, 6 coherence, …).
    pub function_type: i64,
    /// Response node and direction (record 6).
    pub response_node: i64,
    /// Response direction.
    pub response_direction: i64,
    /// Reference node.
    pub reference_node: i64,
    /// Reference direction.
    pub reference_direction: i64,
    /// First abscissa value.
    pub abscissa_min: f64,
    /// Abscissa increment (even spacing), or NaN for uneven spacing.
    pub abscissa_increment: f64,
    /// Ordinate (numerator) unit, record 9.
    pub numerator_unit: String,
    /// Ordinate denominator unit, record 10.
    pub denominator_unit: String,
    /// The values.
    pub values: Values,
}

impl FunctionDataset {
    /// The function type's name: `frequency response function`, `coherence`, ….
    pub fn function_name(&self) -> &'static str {
        usize::try_from(self.function_type)
            .ok()
            .and_then(|t| FUNCTION_TYPES.get(t))
            .copied()
            .unwrap_or("unknown")
    }
}

struct Lines<'a> {
    path: &'a Path,
    r: BufReader<File>,
    pos: u64,
}

impl Lines<'_> {
    fn io(&self, error: std::io::Error) -> ReadError {
        ReadError::new(self.path, Position::byte(self.pos), ErrorKind::Io(error))
    }

    /// The next line without its end, and where it starts; `None` at the end of the file.
    fn line(&mut self, buf: &mut Vec<u8>) -> Result<Option<u64>> {
        buf.clear();
        let start = self.pos;
        let n = self.r.read_until(b'\n', buf).map_err(|e| self.io(e))?;
        if n == 0 {
            return Ok(None);
        }
        self.pos += n as u64;
        while buf.last().is_some_and(|b| *b == b'\n' || *b == b'\r') {
            buf.pop();
        }
        Ok(Some(start))
    }

    /// The file ends inside a dataset.
    fn cut(&self) -> ReadError {
        ReadError::new(
            self.path,
            Position::byte(self.pos),
            ErrorKind::Truncated {
                complete_samples: 0,
            },
        )
    }

    fn corrupt(&self, byte: u64, what: String) -> ReadError {
        ReadError::new(self.path, Position::byte(byte), ErrorKind::Corrupt(what))
    }
}

/// Every dataset 58 (ASCII or 58b) of the file at `path` that is not a time response, in file
/// order, values read whole.
pub fn read_functions(path: &Path) -> Result<Vec<FunctionDataset>> {
    let file =
        File::open(path).map_err(|e| ReadError::new(path, Position::byte(0), ErrorKind::Io(e)))?;
    let mut lines = Lines {
        path,
        r: BufReader::new(file),
        pos: 0,
    };
    let mut buf = Vec::new();
    let mut found = Vec::new();
    loop {
        // Up to the next `-1`.
        let start = loop {
            match lines.line(&mut buf)? {
                None => return Ok(found),
                Some(start) if is_end_line(&buf) => break start,
                Some(_) => {}
            }
        };
        let Some(id_start) = lines.line(&mut buf)? else {
            return Ok(found);
        };
        let header = Header::parse(&buf);
        if header.dataset != Some(58) {
            skip_dataset(&mut lines, &mut buf, &header)?;
            continue;
        }
        if let Some(dataset) = read_function(&mut lines, &mut buf, start, id_start, &header)? {
            found.push(dataset);
        }
    }
}

/// The line after a dataset's `-1`: its number, and for a binary (`58b`) dataset the
/// byte order (`1` little, `2` big endian), the lines of text before the data and the data's
/// byte count.
struct Header {
    dataset: Option<i64>,
    binary: bool,
    byte_order: i64,
    lines_after: i64,
    bytes: i64,
}

impl Header {
    fn parse(line: &[u8]) -> Header {
        let cells_of: Vec<&[u8]> = cells(line).map(|(_, c)| c).collect();
        let first = cells_of.first().copied().unwrap_or(b"");
        let (number_text, binary) = match first.strip_suffix(b"b").or(first.strip_suffix(b"B")) {
            Some(n) => (n, true),
            None => (first, false),
        };
        let at = |i: usize| cells_of.get(i).and_then(|c| integer(c));
        Header {
            dataset: integer(number_text),
            binary,
            byte_order: at(1).unwrap_or(1),
            lines_after: at(3).unwrap_or(0),
            bytes: at(4).unwrap_or(-1),
        }
    }
}

/// Another dataset than 58: up to its closing `-1` (a binary one by its byte count).
fn skip_dataset(lines: &mut Lines, buf: &mut Vec<u8>, header: &Header) -> Result<()> {
    if header.binary {
        for _ in 0..header.lines_after {
            lines.line(buf)?.ok_or_else(|| lines.cut())?;
        }
        skip_bytes(lines, header.bytes.max(0) as u64)?;
    }
    loop {
        match lines.line(buf)? {
            None => return Err(lines.cut()),
            Some(_) if is_end_line(buf) => return Ok(()),
            Some(_) => {}
        }
    }
}

/// Record 7 of a dataset 58: how many values of which kind follow.
struct Layout {
    count: usize,
    complex: bool,
    single: bool,
    /// Even abscissa spacing (otherwise abscissa and ordinate are interleaved).
    even: bool,
    /// Numbers per value: 1 or 2 (complex), plus the abscissa of an uneven one.
    per_value: usize,
    /// Numbers in the data: `count · per_value`.
    numbers: usize,
    abscissa_min: f64,
    abscissa_increment: f64,
}

impl Layout {
    /// Record 7 (ordinate type, count, spacing, minimum, increment), or `None` when it is
    /// not one.
    fn parse(record: &[u8]) -> Option<Layout> {
        let r7: Vec<&[u8]> = cells(record).map(|(_, c)| c).collect();
        let get = |i: usize| r7.get(i).copied().unwrap_or(b"");
        let (ordinate, count, spacing, abscissa_min) = (
            integer(get(0))?,
            integer(get(1))?,
            integer(get(2))?,
            number(get(3))?,
        );
        let abscissa_increment = decimal(get(4))?.0;
        let count = usize::try_from(count).ok()?;
        let (complex, single) = match ordinate {
            2 => (false, true),
            4 => (false, false),
            5 => (true, true),
            6 => (true, false),
            _ => return None,
        };
        let even = spacing == 1;
        let per_value = (if complex { 2 } else { 1 }) + usize::from(!even);
        Some(Layout {
            count,
            complex,
            single,
            even,
            per_value,
            numbers: count.checked_mul(per_value)?,
            abscissa_min,
            abscissa_increment,
        })
    }
}

/// The dataset 58 whose `-1` is at byte `start` and whose header line is at `id_start`:
/// its 11 records, then its values; `None` for a time response (function type 1), whose
/// values are skipped.
fn read_function(
    lines: &mut Lines,
    buf: &mut Vec<u8>,
    start: u64,
    id_start: u64,
    header: &Header,
) -> Result<Option<FunctionDataset>> {
    let bytes = match (header.binary, header.bytes) {
        (false, _) => 0,
        (true, bytes) if bytes >= 0 => bytes as u64,
        (true, _) => {
            return Err(lines.corrupt(id_start, "58b header line without a byte count".into()))
        }
    };
    let mut records: Vec<Vec<u8>> = Vec::with_capacity(11);
    let mut starts = Vec::with_capacity(11);
    for _ in 0..11 {
        let s = lines.line(buf)?.ok_or_else(|| lines.cut())?;
        records.push(buf.clone());
        starts.push(s);
    }
    let bad = |i: usize| lines.corrupt(starts[i], format!("record {} of dataset 58", i + 1));
    let r6: Vec<i64> = cells(&records[5]).filter_map(|(_, c)| integer(c)).collect();
    let function_type = integer(field(&records[5], 0, 5))
        .or(r6.first().copied())
        .ok_or_else(|| bad(5))?;
    let layout = Layout::parse(&records[6]).ok_or_else(|| bad(6))?;
    let time_response = function_type == 1;
    let mut data = if header.binary {
        let little_endian = header.byte_order != 2;
        read_binary(
            lines,
            buf,
            &layout,
            bytes,
            little_endian,
            time_response,
            starts[6],
        )?
    } else {
        read_text(lines, buf, &layout, time_response, starts[6])?
    };
    if time_response {
        return Ok(None);
    }
    if !layout.even {
        // Drop the abscissa of each (x, value) group.
        data = data
            .chunks_exact(layout.per_value)
            .flat_map(|c| c[1..].to_vec())
            .collect();
    }
    let values = if layout.complex {
        Values::Complex(data.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
    } else {
        Values::Real(data)
    };
    // Record 6, (2(I5,I10),2(1X,10A1,I10,I4)): by its columns, else (a writer that
    // did not keep them) the integers in order: type, id, version, load case, node,
    // direction, node, direction (the entity names are text).
    let r = &records[5];
    let fixed = [(41, 10), (51, 4), (66, 10), (76, 4)].map(|(s, w)| integer(field(r, s, w)));
    let node = |i: usize| match fixed {
        [Some(_), Some(_), Some(_), Some(_)] => fixed[i].unwrap_or(0),
        _ => r6.get(4 + i).copied().unwrap_or(0),
    };
    Ok(Some(FunctionDataset {
        byte: start,
        id_lines: [0, 1, 2, 3, 4].map(|i| label(&records[i])),
        function_type,
        response_node: node(0),
        response_direction: node(1),
        reference_node: node(2),
        reference_direction: node(3),
        abscissa_min: layout.abscissa_min,
        abscissa_increment: if layout.even {
            layout.abscissa_increment
        } else {
            f64::NAN
        },
        numerator_unit: label(field(&records[8], 46, 21)),
        denominator_unit: label(field(&records[9], 46, 21)),
        values,
    }))
}

/// The `bytes` data bytes of a 58b dataset as numbers (none for a time response, whose data
/// is skipped), then its closing `-1`; `record_7` is where record 7 starts.
fn read_binary(
    lines: &mut Lines,
    buf: &mut Vec<u8>,
    layout: &Layout,
    bytes: u64,
    little_endian: bool,
    time_response: bool,
    record_7: u64,
) -> Result<Vec<f64>> {
    let size = if layout.single { 4 } else { 8 };
    if layout.numbers as u64 * size != bytes {
        return Err(lines.corrupt(
            record_7,
            format!(
                "record 7 declares {} values, the 58b header {bytes} data bytes",
                layout.count
            ),
        ));
    }
    let mut data = Vec::new();
    if time_response {
        skip_bytes(lines, bytes)?;
    } else {
        let mut raw = vec![0u8; bytes as usize];
        lines.r.read_exact(&mut raw).map_err(|_| lines.cut())?;
        lines.pos += bytes;
        let single = layout.single;
        data = raw
            .chunks_exact(size as usize)
            .map(|c| match (single, little_endian) {
                (true, true) => f32::from_le_bytes(c.try_into().unwrap()) as f64,
                (true, false) => f32::from_be_bytes(c.try_into().unwrap()) as f64,
                (false, true) => f64::from_le_bytes(c.try_into().unwrap()),
                (false, false) => f64::from_be_bytes(c.try_into().unwrap()),
            })
            .collect();
    }
    // The closing -1 (after an optional line end).
    loop {
        match lines.line(buf)? {
            None => return Err(lines.cut()),
            Some(_) if is_end_line(buf) => return Ok(data),
            Some(_) if buf.iter().all(u8::is_ascii_whitespace) => {}
            Some(s) => return Err(lines.corrupt(s, "58b data not followed by -1".into())),
        }
    }
}

/// The numbers of an ASCII dataset 58 up to its closing `-1` (none for a time response,
/// whose lines are skipped), checked against the count of record 7 (at `record_7`).
fn read_text(
    lines: &mut Lines,
    buf: &mut Vec<u8>,
    layout: &Layout,
    time_response: bool,
    record_7: u64,
) -> Result<Vec<f64>> {
    let mut data = Vec::new();
    loop {
        let Some(s) = lines.line(buf)? else {
            if data.len() == layout.numbers || time_response {
                break;
            }
            return Err(lines.cut());
        };
        if is_end_line(buf) {
            break;
        }
        if time_response {
            continue;
        }
        for (col, cell) in cells(buf) {
            let value = number(cell).ok_or_else(|| {
                lines.corrupt(
                    s + col as u64,
                    format!("'{}' is not a number", String::from_utf8_lossy(cell)),
                )
            })?;
            data.push(value);
        }
    }
    if !time_response && data.len() != layout.numbers {
        return Err(lines.corrupt(
            record_7,
            format!(
                "record 7 declares {} values, the data holds {} numbers for {}",
                layout.count,
                data.len(),
                layout.numbers
            ),
        ));
    }
    Ok(data)
}

fn skip_bytes(lines: &mut Lines, bytes: u64) -> Result<()> {
    let copied = std::io::copy(&mut (&mut lines.r).take(bytes), &mut std::io::sink())
        .map_err(|e| lines.io(e))?;
    lines.pos += copied;
    if copied < bytes {
        return Err(lines.cut());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::uff::write::{write_function, Dof, Function, Ordinates};

    fn function<'a>(kind: i32, ordinates: Ordinates<'a>) -> Function<'a> {
        Function {
            function_type: kind,
            id_lines: [
                "acc/force".into(),
                "Response: acc  Reference: force".into(),
                String::new(),
                String::new(),
                String::new(),
            ],
            response: Dof {
                node: 101,
                direction: -2,
            },
            reference: Dof {
                node: 7,
                direction: 3,
            },
            abscissa_min: 0.0,
            abscissa_increment: 0.125,
            ordinates,
            numerator: ("acc".into(), "m/s^2".into()),
            denominator: ("force".into(), "N".into()),
        }
    }

    /// What a value written in E20.12 reads back as.
    fn to_digits(value: f64) -> f64 {
        format!("{value:.12E}").parse().unwrap()
    }

    #[test]
    fn written_functions_read_back_to_the_digits_written() {
        let h: Vec<[f64; 2]> = (0..37)
            .map(|k| {
                let x = k as f64 * 0.37;
                [x.sin() / 3.0, -x.cos() * 1e-7]
            })
            .collect();
        let coherence: Vec<f64> = (0..37).map(|k| 1.0 / (1.0 + k as f64 / 7.0)).collect();
        let dir = tempfile::tempdir().unwrap();
        for binary in [false, true] {
            let path = dir.path().join("round.uff");
            let mut out = Vec::new();
            write_function(&mut out, &function(4, Ordinates::Complex(&h)), 1, binary).unwrap();
            write_function(
                &mut out,
                &function(6, Ordinates::Real(&coherence)),
                2,
                binary,
            )
            .unwrap();
            std::fs::write(&path, &out).unwrap();
            let read = read_functions(&path).unwrap();
            assert_eq!(read.len(), 2);
            let (frf, coh) = (&read[0], &read[1]);
            let round = |v: f64| if binary { v } else { to_digits(v) };
            let want: Vec<[f64; 2]> = h.iter().map(|[a, b]| [round(*a), round(*b)]).collect();
            assert_eq!(frf.values, Values::Complex(want));
            let want: Vec<f64> = coherence.iter().map(|&v| round(v)).collect();
            assert_eq!(coh.values, Values::Real(want));
            assert_eq!((frf.function_type, coh.function_type), (4, 6));
            assert_eq!(frf.function_name(), "frequency response function");
            assert_eq!(
                (
                    frf.response_node,
                    frf.response_direction,
                    frf.reference_node,
                    frf.reference_direction
                ),
                (101, -2, 7, 3)
            );
            assert_eq!(frf.abscissa_increment, 0.125);
            assert_eq!(
                (frf.numerator_unit.as_str(), frf.denominator_unit.as_str()),
                ("m/s^2", "N")
            );
            assert_eq!(frf.id_lines[0], "acc/force");
            // The Reader skips them, naming why.
            let error = crate::uff::open(&path, &Default::default()).unwrap_err();
            assert!(
                error.to_string().contains("frequency response function"),
                "{error}"
            );
        }
    }

    #[test]
    fn a_cut_or_miscounted_dataset_is_an_error_at_its_byte() {
        let h = [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.uff");
        let mut out = Vec::new();
        write_function(&mut out, &function(4, Ordinates::Complex(&h)), 1, false).unwrap();
        let text = String::from_utf8(out).unwrap();
        // One value fewer than record 7 declares.
        let fewer = text.replace(
            "  5.000000000000E+00  6.000000000000E+00\n",
            "  5.000000000000E+00\n",
        );
        std::fs::write(&path, fewer).unwrap();
        let error = read_functions(&path).unwrap_err();
        assert!(matches!(error.kind, ErrorKind::Corrupt(_)), "{error}");
        // Cut inside the header.
        std::fs::write(&path, &text[..200]).unwrap();
        let error = read_functions(&path).unwrap_err();
        assert!(matches!(error.kind, ErrorKind::Truncated { .. }), "{error}");
    }
}

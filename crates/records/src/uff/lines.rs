//! UFF lines and fields: reading a line, fixed-width fields, numbers in Fortran forms, and
//! the data lines of an ASCII dataset.

use super::*;

/// How a line read ended.
pub(super) enum RawLine {
    /// No byte was left.
    Eof,
    /// Ended by `\n` (stripped, with a `\r` before it), after this many bytes.
    Terminated(u64),
    /// The file ended first, after this many bytes.
    Unterminated(u64),
    /// Longer than [`MAX_LINE`].
    TooLong,
}

/// One line into `buf`, without its line end.
pub(super) fn read_line<R: BufRead>(r: &mut R, buf: &mut Vec<u8>) -> io::Result<RawLine> {
    buf.clear();
    let mut consumed = 0u64;
    loop {
        let avail = match r.fill_buf() {
            Ok(avail) => avail,
            Err(err) if err.kind() == io::ErrorKind::Interrupted => continue,
            Err(err) => return Err(err),
        };
        if avail.is_empty() {
            if consumed == 0 {
                return Ok(RawLine::Eof);
            }
            if buf.last() == Some(&b'\r') {
                buf.pop();
            }
            return Ok(RawLine::Unterminated(consumed));
        }
        let (take, ends) = match avail.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (avail.len(), false),
        };
        if buf.len() + take > MAX_LINE + 2 {
            return Ok(RawLine::TooLong);
        }
        buf.extend_from_slice(&avail[..take]);
        r.consume(take);
        consumed += take as u64;
        if ends {
            buf.pop();
            if buf.last() == Some(&b'\r') {
                buf.pop();
            }
            return Ok(RawLine::Terminated(consumed));
        }
    }
}

/// `bytes` without leading and trailing ASCII whitespace.
pub(super) fn trim(bytes: &[u8]) -> &[u8] {
    let start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(bytes.len());
    let end = bytes
        .iter()
        .rposition(|b| !b.is_ascii_whitespace())
        .map_or(start, |i| i + 1);
    &bytes[start..end.max(start)]
}

/// Columns `start..start + width` of a fixed-width line, trimmed (empty past its end).
pub(super) fn field(line: &[u8], start: usize, width: usize) -> &[u8] {
    let s = start.min(line.len());
    let e = start.saturating_add(width).min(line.len());
    trim(&line[s..e])
}

pub(super) fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// A label as the file gives it: trimmed, `NONE` as nothing.
pub(super) fn label(bytes: &[u8]) -> String {
    let t = trim(bytes);
    if t.eq_ignore_ascii_case(b"NONE") {
        String::new()
    } else {
        text(t)
    }
}

pub(super) fn is_end_line(line: &[u8]) -> bool {
    trim(line) == b"-1"
}

/// A number as Fortran writes it (a `D` exponent read as `E`).
pub(super) fn number(cell: &[u8]) -> Option<f64> {
    if cell.is_empty() || cell.len() > 64 {
        return None;
    }
    let mut buf = [0u8; 64];
    for (d, &s) in buf.iter_mut().zip(cell) {
        *d = if s == b'D' || s == b'd' { b'E' } else { s };
    }
    std::str::from_utf8(&buf[..cell.len()]).ok()?.parse().ok()
}

/// A number and the significant digits of its mantissa as written.
pub(super) fn decimal(cell: &[u8]) -> Option<(f64, u32)> {
    let v = number(cell)?;
    let mantissa = cell
        .iter()
        .take_while(|b| !matches!(b, b'e' | b'E' | b'd' | b'D'))
        .filter(|b| b.is_ascii_digit())
        .skip_while(|&&b| b == b'0')
        .count();
    Some((v, mantissa.max(1) as u32))
}

/// The sample rate an abscissa increment written with `digits` significant digits stands
/// for: the whole number of hertz whose increment rounds to it, where there is one
/// (E13.5 keeps 6 digits: 48 kHz is written 2.08333E-05, whose inverse is 48000.08), else
/// 1 / increment.
pub(super) fn sample_rate(increment: f64, digits: u32) -> f64 {
    let inverse = 1.0 / increment;
    let whole = inverse.round();
    if !(1.0..=1e12).contains(&whole) {
        return inverse;
    }
    let exponent = increment.log10().floor() as i32;
    let half_unit = 0.5 * 10f64.powi(exponent - digits as i32 + 1);
    if (1.0 / whole - increment).abs() <= half_unit * (1.0 + 1e-9) {
        whole
    } else {
        inverse
    }
}

pub(super) fn integer(cell: &[u8]) -> Option<i64> {
    std::str::from_utf8(cell).ok()?.parse().ok()
}

/// Whitespace-separated cells of `line`, each with its byte column.
pub(super) fn cells(line: &[u8]) -> impl Iterator<Item = (usize, &[u8])> {
    let mut i = 0;
    std::iter::from_fn(move || {
        while i < line.len() && line[i].is_ascii_whitespace() {
            i += 1;
        }
        if i == line.len() {
            return None;
        }
        let start = i;
        while i < line.len() && !line[i].is_ascii_whitespace() {
            i += 1;
        }
        Some((start, &line[start..i]))
    })
}

/// The values of one data line into `out` (appended); on failure the byte column and text
/// of the first cell that is no number.
pub(super) fn parse_line(
    line: &[u8],
    width: usize,
    out: &mut Vec<f64>,
) -> Result<(), (usize, String)> {
    let mark = out.len();
    // By whitespace: what nearly every writer gives.
    let mut first_bad = None;
    for (col, cell) in cells(line) {
        match number(cell) {
            Some(v) => out.push(v),
            None => {
                first_bad = Some((col, text(cell)));
                break;
            }
        }
    }
    let Some(bad) = first_bad else {
        return Ok(());
    };
    // By fixed-width fields: numbers that fill their field touch their neighbour.
    out.truncate(mark);
    let mut ok = true;
    let mut start = 0;
    while start < line.len() {
        let cell = field(line, start, width);
        if !cell.is_empty() {
            match number(cell) {
                Some(v) => out.push(v),
                None => {
                    ok = false;
                    break;
                }
            }
        }
        start += width;
    }
    if ok {
        return Ok(());
    }
    // By a sign after a digit or a point, where each piece still reads as a real number
    // (it has a point or an exponent), so `0.1+100` is not taken as two numbers.
    out.truncate(mark);
    for (_, cell) in cells(line) {
        let mut piece = 0;
        for k in 1..=cell.len() {
            let split = k == cell.len()
                || ((cell[k] == b'-' || cell[k] == b'+')
                    && (cell[k - 1].is_ascii_digit() || cell[k - 1] == b'.'));
            if split {
                let part = &cell[piece..k];
                let real = part
                    .iter()
                    .any(|&b| matches!(b, b'.' | b'e' | b'E' | b'd' | b'D'));
                match number(part) {
                    Some(v) if real || part.len() == cell.len() => out.push(v),
                    _ => {
                        out.truncate(mark);
                        return Err(bad);
                    }
                }
                piece = k;
            }
        }
    }
    Ok(())
}

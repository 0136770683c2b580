//! The data rows of a stretch of text: the field ends found first, then each row read,
//! a row of plain numbers on the fast path, any other field by field.

use super::marks::find_marks;
use super::number::{parse_number, scan_number_at, unquote};
#[cfg(target_arch = "x86_64")]
use super::simd;
use super::trim_cr;
use crate::batch::Piece;

/// What went wrong in a row of a piece, before the line number is known.
pub(super) enum RowError {
    Ragged { fields: usize },
    Cell { column: usize, problem: String },
}

/// What the row parser needs to know of the file's layout.
#[derive(Debug, Clone, Copy)]
pub(super) struct Layout {
    /// Fields of a line, an index column and an empty last field included.
    pub(super) columns: usize,
    pub(super) delimiter: u8,
    pub(super) comment: Option<u8>,
    /// The first field is read but not handed out.
    pub(super) index_column: bool,
    /// The last field is empty on every line (a line ends with the delimiter).
    pub(super) trailing_delimiter: bool,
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

/// Parse the lines of `text` (which starts at a line start) into `piece`, with line numbers
/// relative to the first line (0-based); an error carries its relative line.
pub(super) fn parse_piece(
    text: &[u8],
    layout: Layout,
    piece: &mut Piece,
) -> std::result::Result<(), (u64, RowError)> {
    #[cfg(target_arch = "x86_64")]
    if super::marks::has_avx2_bit_ops() {
        // SAFETY: the CPU has AVX2 (and so SSE4.1), POPCNT, BMI1, BMI2 and LZCNT, the features
        // the function is compiled for.
        return unsafe { parse_piece_avx2(text, layout, piece) };
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("sse4.1")
        && std::arch::is_x86_feature_detected!("popcnt")
    {
        // SAFETY: the CPU has SSE4.1 (and so SSSE3) and POPCNT, the features the function is
        // compiled for.
        return unsafe { parse_piece_sse41(text, layout, piece) };
    }
    parse_piece_with::<PORTABLE>(text, layout, piece)
}

/// The instruction sets a row parser may use: none beyond the baseline.
pub(super) const PORTABLE: u8 = 0;
/// SSE4.1 and POPCNT: [`simd::field`] and [`simd::long_field`].
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(super) const SSE41: u8 = 1;
/// AVX2, BMI1, BMI2 and LZCNT as well: [`simd::unit_field`] first for long fields, and
/// the shifts and leading-zero counts of the number reader in one instruction each.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(super) const AVX2: u8 = 2;

/// [`parse_piece`] with the numbers of fast rows read by [`simd::field`] and
/// [`simd::long_field`].
///
/// # Safety
/// The CPU has SSE4.1 and POPCNT.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "sse4.1,popcnt")]
pub(super) fn parse_piece_sse41(
    text: &[u8],
    layout: Layout,
    piece: &mut Piece,
) -> std::result::Result<(), (u64, RowError)> {
    parse_piece_with::<SSE41>(text, layout, piece)
}

/// [`parse_piece`] with long fields read by [`simd::unit_field`] where they have its
/// shape.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt,bmi1,bmi2,lzcnt")]
fn parse_piece_avx2(
    text: &[u8],
    layout: Layout,
    piece: &mut Piece,
) -> std::result::Result<(), (u64, RowError)> {
    parse_piece_with::<AVX2>(text, layout, piece)
}

/// The body of [`parse_piece`]; `LEVEL` ([`PORTABLE`], [`SSE41`] or [`AVX2`]) only as high
/// as the CPU allows.
#[inline(always)]
pub(super) fn parse_piece_with<const LEVEL: u8>(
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
    let outcome = parse_rows::<LEVEL>(text, layout, &marks[..count], &mut rows, &mut lines);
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
fn parse_rows<const LEVEL: u8>(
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
                if fast_row::<LEVEL>(text, row_start, ends, delimiter, trailing_delimiter, row) {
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

/// One row of plain numbers (`1.5,-2e-3,…`) starting at `text[start]`, whose fields end at
/// `ends` (the row's next marks, see [`find_marks`]), into `row` (one place per column);
/// `false` (`row` then holds nothing of use) for anything else: white space, quotes, a bad
/// cell, a line end too early or too late.
///
/// With the field ends known beforehand, each number is read from its own start: the reads
/// of a row do not wait for one another, where a left-to-right scan makes every number wait
/// for the end of the one before it.
///
/// With `LEVEL` [`SSE41`] or above (only where the CPU has it), a field of at most 16 bytes
/// is read by [`simd::field`] first, a longer one by [`simd::long_field`], or at [`AVX2`] by
/// [`simd::unit_field`] where it has that shape.
#[inline(always)]
fn fast_row<const LEVEL: u8>(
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
        if LEVEL >= SSE41 && closes {
            // SAFETY: `LEVEL` is only `SSE41` on a path taken where the CPU has SSE4.1 and
            // POPCNT, and `AVX2` where it has AVX2 as well.
            let value = unsafe {
                if end - field_start <= 16 {
                    simd::field(text, field_start, end)
                } else if LEVEL == AVX2 {
                    simd::unit_field(text, field_start, end)
                        .or_else(|| simd::long_field(text, field_start, end))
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

/// The signature of [`parse_piece`] (for tests that run each of its paths).
#[cfg(test)]
pub(super) type StretchParser =
    fn(&[u8], Layout, &mut Piece) -> std::result::Result<(), (u64, RowError)>;

//! What `spectral coherence` reports: the per-bin CSV, the JSON document and the summary.

use crate::render::analysis::Analysis;
use crate::render::output::float_text;
use anyhow::{Context, Result};
use miso_pipeline::summary::{BandSummary, Spread};
use miso_records::RecordInfo;
use miso_spectral::stats::Reliability;
use std::borrow::Cow;
use std::io::Write;

/// Columns of the per-bin CSV (see [`miso_spectral::table::columns`]).
fn csv_columns<'a>(
    analysis: &'a Analysis,
    reliability: &'a Reliability,
) -> Vec<miso_spectral::table::Column<'a>> {
    let mut columns =
        miso_spectral::table::columns(&analysis.miso, reliability, &analysis.input_names);
    if let Some(principal) = &analysis.principal {
        for (k, values) in principal.eigenvalues.iter().enumerate() {
            columns.push((format!("eigenvalue_{}", k + 1), Cow::Borrowed(values)));
        }
        for (k, values) in principal.virtual_coherence.iter().enumerate() {
            columns.push((
                format!("virtual_coherence_{}", k + 1),
                Cow::Borrowed(values),
            ));
        }
        columns.push((
            "virtual_multiple".into(),
            Cow::Borrowed(&principal.virtual_multiple),
        ));
    }
    columns
}

/// Bytes per formatted value in [`BlockText`]: more than the longest text of an `f64`
/// ([`float_text`]: 24, as in `-1.7976931348623157e+308`).
const SLOT: usize = 32;

/// The CSV text of a block of rows, in a buffer that is kept from block to block.
#[derive(Default)]
pub struct BlockText {
    /// The rows, `,`-separated, each ending in a line end, in `text[..end]`; the rest is
    /// room to copy whole slots into, kept (not truncated) so that it is not zeroed again.
    text: Vec<u8>,
    end: usize,
}

/// The values of a block as text, before they are laid out in rows: one per thread.
#[derive(Default)]
struct Slots {
    /// The text of value `(row, column)` at `(row·columns + column)·SLOT`.
    bytes: Vec<u8>,
    /// Its length.
    lengths: Vec<u8>,
}

thread_local! {
    static SLOTS: std::cell::RefCell<Slots> = std::cell::RefCell::new(Slots::default());
}

/// Copy `source` (at most 16 bytes past the first 16, at most [`SLOT`] in all) to the start
/// of `slot` with fixed-size moves: two that may overlap instead of a call to `memcpy`.
#[inline]
fn copy_short(slot: &mut [u8], source: &[u8]) {
    let n = source.len();
    if n >= 16 {
        slot[..16].copy_from_slice(&source[..16]);
        slot[n - 16..n].copy_from_slice(&source[n - 16..]);
    } else if n >= 8 {
        slot[..8].copy_from_slice(&source[..8]);
        slot[n - 8..n].copy_from_slice(&source[n - 8..]);
    } else {
        slot[..n].copy_from_slice(source);
    }
}

impl BlockText {
    /// Format `rows` of `columns` into `text`.
    ///
    /// The values are formatted column by column (into this thread's [`Slots`]), then laid
    /// out row by row. Consecutive values of a column have similar sizes and lengths, so the
    /// formatter's branches predict better: on the reference output's values, one thread,
    /// 26–35 ns per value with the layout, against 40–47 ns formatting row by row into one
    /// buffer (scratch harnesses, not committed). A value equal to the one above it
    /// (significance levels, averages and the autospectrum errors are constant over the
    /// interior bins) is copied rather than formatted again. Each value's slot is copied whole, a fixed-size
    /// move, and the write position then advances by the value's length.
    pub fn format(
        &mut self,
        columns: &[miso_spectral::table::Column<'_>],
        rows: std::ops::Range<usize>,
    ) {
        SLOTS.with_borrow_mut(|slots| self.format_with(slots, columns, rows));
    }

    fn format_with(
        &mut self,
        slots: &mut Slots,
        columns: &[miso_spectral::table::Column<'_>],
        rows: std::ops::Range<usize>,
    ) {
        let (count, width) = (rows.len(), columns.len());
        if width == 0 {
            self.end = 0;
            return;
        }
        slots.bytes.resize(count * width * SLOT, 0);
        slots.lengths.resize(count * width, 0);
        let mut buffer = zmij::Buffer::new();
        for (column, (_, values)) in columns.iter().enumerate() {
            let mut above: Option<u64> = None;
            for (row, &value) in values[rows.clone()].iter().enumerate() {
                let at = row * width + column;
                if above == Some(value.to_bits()) {
                    let from = at - width;
                    slots
                        .bytes
                        .copy_within(from * SLOT..(from + 1) * SLOT, at * SLOT);
                    slots.lengths[at] = slots.lengths[from];
                } else {
                    let text = float_text(&mut buffer, value).as_bytes();
                    copy_short(&mut slots.bytes[at * SLOT..(at + 1) * SLOT], text);
                    slots.lengths[at] = text.len() as u8;
                    above = Some(value.to_bits());
                }
            }
        }
        // Every value with its separator fits `SLOT + 1` bytes, and the last slot copied may
        // reach `SLOT` bytes past its value's end.
        let room = count * width * (SLOT + 1) + SLOT;
        if self.text.len() < room {
            self.text.resize(room, 0);
        }
        let mut end = 0;
        let rows_of_slots = slots.bytes.chunks_exact(width * SLOT);
        for (row, lengths) in rows_of_slots.zip(slots.lengths.chunks_exact(width)) {
            for (slot, &length) in row.chunks_exact(SLOT).zip(lengths) {
                self.text[end..end + SLOT].copy_from_slice(slot);
                end += usize::from(length);
                self.text[end] = b',';
                end += 1;
            }
            self.text[end - 1] = b'\n';
        }
        self.end = end;
    }

    /// The formatted rows.
    fn bytes(&self) -> &[u8] {
        &self.text[..self.end]
    }
}

/// The per-bin CSV: a header row, then one row per one-sided bin; floats round-trip.
///
/// Rows are formatted in fixed blocks on all threads and written in order, so the bytes do
/// not depend on the thread count.
pub fn write_csv(
    analysis: &Analysis,
    reliability: &Reliability,
    out: &mut dyn Write,
) -> Result<()> {
    write_table(&csv_columns(analysis, reliability), out)
}

/// A table of equally long columns as CSV: a header row of the names, then one row per
/// value, formatted in blocks of rows on all threads (see [`write_blocks`]).
pub fn write_table(
    columns: &[miso_spectral::table::Column<'_>],
    out: &mut dyn Write,
) -> Result<()> {
    const ROWS_PER_BLOCK: usize = 64;
    let header: Vec<&str> = columns.iter().map(|(name, _)| name.as_str()).collect();
    writeln!(out, "{}", header.join(","))?;
    let rows = columns.first().map_or(0, |(_, values)| values.len());
    write_blocks(
        out,
        rows.div_ceil(ROWS_PER_BLOCK),
        ROWS_PER_BLOCK * columns.len(),
        |block, text| {
            let start = block * ROWS_PER_BLOCK;
            text.format(columns, start..(start + ROWS_PER_BLOCK).min(rows));
        },
    )
}

/// Values formatted a thread per group in [`write_blocks`]: 16 blocks of an rpm map's 64 rows
/// of 20 columns. With groups of 2 blocks a thread (a few tens of microseconds of work) the
/// threads waited on the hand-overs for much of a large output (the map took about 2 %
/// longer on the 2-core machine of docs/performance.md); many more than this take fresh
/// pages for buffers of megabytes when the rows are wide (a coherence table of 16 inputs).
const GROUP_VALUES: usize = 16 * 64 * 20;

/// Write `blocks` blocks of CSV rows in order, block `b` formatted by `format_block(b,
/// text)` (with [`BlockText::format`]).
///
/// Blocks are formatted in parallel a group at a time, into buffers that are used again,
/// by one formatting thread; this thread writes each group while the next one is
/// formatted. The hand-over waits for both sides, so two groups are in memory. The bytes
/// do not depend on the thread count.
///
/// A group holds about [`GROUP_VALUES`] values a thread (`values_per_block`: the values of
/// a block), from 2 to 16 blocks a thread.
pub fn write_blocks(
    out: &mut dyn Write,
    blocks: usize,
    values_per_block: usize,
    format_block: impl Fn(usize, &mut BlockText) + Sync,
) -> Result<()> {
    use rayon::prelude::*;
    let per_thread = (GROUP_VALUES / values_per_block.max(1)).clamp(2, 16);
    let group = per_thread * rayon::current_num_threads().max(1);
    std::thread::scope(|scope| -> Result<()> {
        let (formatted, to_write) = std::sync::mpsc::sync_channel::<Vec<BlockText>>(0);
        let (written, returned) = std::sync::mpsc::channel::<Vec<BlockText>>();
        let format_block = &format_block;
        scope.spawn(move || {
            for first in (0..blocks).step_by(group) {
                let mut texts = returned.try_recv().unwrap_or_default();
                texts.resize_with(group.min(blocks - first), BlockText::default);
                texts
                    .par_iter_mut()
                    .enumerate()
                    .for_each(|(i, text)| format_block(first + i, text));
                // A closed channel means the writer stopped at an error.
                if formatted.send(texts).is_err() {
                    break;
                }
            }
        });
        for texts in to_write {
            for text in &texts {
                out.write_all(text.bytes())?;
            }
            let _ = written.send(texts);
        }
        Ok(())
    })?;
    Ok(())
}

/// The inputs' names in the order given (before `--order auto`), the order of the
/// spectral matrix.
fn given_names(analysis: &Analysis) -> Vec<&str> {
    let mut names = vec![""; analysis.input_names.len()];
    for (name, &channel) in analysis.input_names.iter().zip(&analysis.input_channels) {
        names[channel] = name;
    }
    names
}

/// The human summary: settings, averages, significance levels, and per input the
/// min/mean/max of ordinary and partial coherence over the band with the number of bins in
/// which the partial coherence is significant.
pub fn summary(
    table: &RecordInfo,
    analysis: &Analysis,
    reliability: &Reliability,
    band: (f64, f64),
) -> String {
    use std::fmt::Write as _;
    let miso = &analysis.miso;
    let r = reliability;
    let settings = analysis.matrix.settings();
    let summary = BandSummary::new(miso, r, &analysis.input_names, band);
    let bins = &summary.bins;
    let mut s = String::new();
    let rows = table.rows();
    let _ = writeln!(s, "spectral coherence: {}", table.source);
    let _ = writeln!(
        s,
        "  output {}; inputs in conditioning order: {}{}",
        analysis.output_name,
        analysis.input_names.join(", "),
        if analysis.auto_order {
            " (--order auto: by band-mean ordinary coherence, a heuristic)"
        } else {
            ""
        }
    );
    for definition in &analysis.derived {
        let _ = writeln!(s, "  derived: {definition}");
    }
    let _ = writeln!(
        s,
        "  {rows} samples at {} Hz ({} s); {} window, nperseg {}, noverlap {}, nfft {}, detrend {}",
        settings.fs,
        rows as f64 / settings.fs,
        settings.window_kind,
        settings.nperseg,
        settings.noverlap,
        settings.nfft,
        format!("{:?}", settings.detrend).to_lowercase()
    );
    let (band_lo, band_hi) = (summary.first_hz, summary.last_hz);
    let _ = writeln!(
        s,
        "  averages: n_s = {} segments, n_d = {:.1} equivalent independent averages (Welch, window overlap)",
        miso.segments, r.equivalent_averages
    );
    let _ = writeln!(
        s,
        "  band {band_lo} to {band_hi} Hz: {} bins, resolution {} Hz",
        bins.len(),
        settings.fs / settings.nfft as f64
    );
    let level_percent = 100.0 * r.level;
    let _ = writeln!(
        s,
        "  a coherence below its significance level is indistinguishable from 0 at α = {:.3}; {level_percent:.0} % intervals in the CSV/JSON",
        r.alpha
    );
    let width = analysis
        .input_names
        .iter()
        .map(String::len)
        .max()
        .unwrap_or(5)
        .max(8);
    let _ = writeln!(
        s,
        "\n  {:width$}  {:>26}  {:>26}  {:>9}  partial significant in",
        "input", "ordinary min / mean / max", "partial min / mean / max", "sig.level"
    );
    let format3 = |s: Spread| format!("{:>8.4} {:>8.4} {:>8.4}", s.min, s.mean, s.max);
    for input in &summary.inputs {
        let _ = writeln!(
            s,
            "  {:width$}  {:>26}  {:>26}  {:>9.4}  {} of {} bins",
            input.name,
            format3(input.ordinary),
            format3(input.partial),
            input.significance_level,
            input.significant_bins,
            bins.len()
        );
    }
    let _ = writeln!(
        s,
        "  {:width$}  {:>26}  {:>26}  {:>9.4}  {} of {} bins",
        "multiple",
        format3(summary.multiple),
        "",
        summary.multiple_significance_level,
        summary.multiple_significant_bins,
        bins.len()
    );
    let _ = writeln!(
        s,
        "  (sig.level of the i-th input's partial coherence uses n_d − (i − 1) averages; ordinary: {:.4})",
        summary.ordinary_significance_level
    );
    write_order_ranges(&mut s, analysis, width);
    write_principal(&mut s, analysis, bins, width);
    for line in warning_lines(analysis) {
        let _ = writeln!(s, "  {line}");
    }
    s
}

/// The summary's table of the partial coherence and output share of each input over all
/// orders of conditioning (`--order all`), when the analysis has it.
fn write_order_ranges(s: &mut String, analysis: &Analysis, width: usize) {
    use std::fmt::Write as _;
    let Some(ranges) = &analysis.order_ranges else {
        return;
    };
    let names = given_names(analysis);
    let _ = writeln!(
        s,
        "\n  over all {} orders (band means)    partial min / max     share of output min / max",
        (1..=names.len()).product::<usize>()
    );
    for (name, range) in names.iter().zip(ranges) {
        let _ = writeln!(
            s,
            "  {name:width$}  {:>28.4}  {:>7.4}  {:>14.4}  {:>7.4}",
            range.partial.min,
            range.partial.max,
            range.coherent_fraction.min,
            range.coherent_fraction.max,
        );
    }
}

/// The summary's table of the principal inputs' virtual coherences, when the analysis has
/// them.
fn write_principal(s: &mut String, analysis: &Analysis, bins: &[usize], width: usize) {
    use std::fmt::Write as _;
    let format3 = |s: Spread| format!("{:>8.4} {:>8.4} {:>8.4}", s.min, s.mean, s.max);
    let Some(principal) = &analysis.principal else {
        return;
    };
    let _ = writeln!(
        s,
        "\n  principal inputs (descending eigenvalue)  virtual coherence min / mean / max"
    );
    for (k, values) in principal.virtual_coherence.iter().enumerate() {
        let _ = writeln!(
            s,
            "  {:width$}  {:>26}",
            format!("principal {}", k + 1),
            format3(Spread::of(values, bins))
        );
    }
    let _ = writeln!(
        s,
        "  {:width$}  {:>26}  (= multiple coherence)",
        "sum",
        format3(Spread::of(&principal.virtual_multiple, bins))
    );
}

/// Everything flagged by the analysis, one sentence each.
pub fn warning_lines(analysis: &Analysis) -> Vec<String> {
    let miso = &analysis.miso;
    let w = &miso.warnings;
    let bins = miso.frequencies.len();
    let mut lines: Vec<String> = analysis
        .record_warnings
        .iter()
        .map(|w| format!("warning: {w}"))
        .collect();
    for (i, name) in analysis.input_names.iter().enumerate() {
        if w.degenerate_input_bins[i] > 0 {
            lines.push(format!(
                "warning: {name} is a linear function of the inputs before it at {} of {bins} bins: its partial coherence is NaN there and it is left out of later conditioning",
                w.degenerate_input_bins[i]
            ));
        }
        if w.no_power_bins[i] > 0 {
            lines.push(format!(
                "warning: no power in {name} at {} of {bins} bins (200 dB or more below its peak): its coherences are NaN there and it is left out of the conditioning there",
                w.no_power_bins[i]
            ));
        }
    }
    if w.noise_free_output_bins > 0 {
        lines.push(format!(
            "warning: at {} of {bins} bins the output is (to round-off) a linear function of the inputs: noise set to 0, multiple coherence 1",
            w.noise_free_output_bins
        ));
    }
    if w.zero_output_bins > 0 {
        lines.push(format!(
            "warning: no power in {} at {} of {bins} bins (200 dB or more below its peak): its coherences are NaN there",
            analysis.output_name, w.zero_output_bins
        ));
    }
    if w.singular_bins > 0 {
        lines.push(format!(
            "note: partial_all_others is NaN at {} of {bins} bins where the spectral matrix is singular",
            w.singular_bins
        ));
    }
    if w.rounded_to_one > 0 {
        lines.push(format!(
            "note: {} coherence values exceeded 1 by round-off and were set to 1",
            w.rounded_to_one
        ));
    }
    lines
}

/// The whole analysis as one JSON document: settings, averages, every per-bin column of the
/// CSV under `bins` (NaN as `null`), and the warnings.
///
/// `pandas.DataFrame(doc["bins"])` gives the CSV's table.
pub fn write_json(
    table: &RecordInfo,
    analysis: &Analysis,
    reliability: &Reliability,
    band: (f64, f64),
    out: &mut dyn Write,
) -> Result<()> {
    use serde_json::{json, Map, Value};
    let settings = analysis.matrix.settings();
    let miso = &analysis.miso;
    let mut bins = Map::new();
    for (name, values) in csv_columns(analysis, reliability) {
        let values: Vec<Value> = values
            .iter()
            .map(|&v| if v.is_finite() { json!(v) } else { Value::Null })
            .collect();
        bins.insert(name, Value::Array(values));
    }
    let w = &miso.warnings;
    let document = json!({
        "source": table.source.to_string(),
        "output": analysis.output_name,
        "inputs": analysis.input_names,
        "settings": {
            "fs_hz": settings.fs,
            "samples": analysis.matrix.samples(),
            "nperseg": settings.nperseg,
            "noverlap": settings.noverlap,
            "nfft": settings.nfft,
            "window": settings.window_kind.to_string(),
            "symmetric_window": settings.symmetry == miso_spectral::Symmetry::Symmetric,
            "detrend": format!("{:?}", settings.detrend).to_lowercase(),
            "scaling": format!("{:?}", settings.scaling).to_lowercase(),
            "frequency_resolution_hz": settings.fs / settings.nfft as f64,
            "derived": analysis.derived,
            "order": if analysis.auto_order { "auto" } else { "given" },
        },
        "segments": miso.segments,
        "equivalent_averages": reliability.equivalent_averages,
        "confidence_level": reliability.level,
        "significance_alpha": reliability.alpha,
        "summary_band_hz": [band.0, band.1],
        "bins": Value::Object(bins),
        "orders": analysis.order_ranges.as_ref().map(|ranges| {
            let names = given_names(analysis);
            let order_names = |order: &[usize]| -> Vec<&str> { order.iter().map(|&c| names[c]).collect() };
            ranges
                .iter()
                .zip(&names)
                .map(|(range, name)| {
                    json!({
                        "input": name,
                        "partial_min": range.partial.min,
                        "partial_min_order": order_names(&range.partial.min_order),
                        "partial_max": range.partial.max,
                        "partial_max_order": order_names(&range.partial.max_order),
                        "coherent_fraction_min": range.coherent_fraction.min,
                        "coherent_fraction_max": range.coherent_fraction.max,
                    })
                })
                .collect::<Vec<_>>()
        }),
        "principal": analysis.principal.as_ref().map(|p| json!({
            "scaling": format!("{:?}", p.scaling).to_lowercase(),
            "degenerate_eigenvalue_bins": p.warnings.degenerate_eigenvalue_bins,
        })),
        "warnings": {
            "messages": warning_lines(analysis),
            "degenerate_input_bins": w.degenerate_input_bins,
            "no_power_bins": w.no_power_bins,
            "undefined_ordinary_bins": w.undefined_ordinary_bins,
            "noise_free_output_bins": w.noise_free_output_bins,
            "zero_output_bins": w.zero_output_bins,
            "singular_bins": w.singular_bins,
            "rounded_to_one": w.rounded_to_one,
        },
    });
    serde_json::to_writer(&mut *out, &document).context("cannot write JSON")?;
    writeln!(out)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::output::push_float;

    /// Row by row, value by value: what [`BlockText::format`] must reproduce.
    fn naive(columns: &[miso_spectral::table::Column<'_>], rows: std::ops::Range<usize>) -> String {
        let mut text = String::new();
        for k in rows {
            for (index, (_, values)) in columns.iter().enumerate() {
                if index > 0 {
                    text.push(',');
                }
                push_float(&mut text, values[k]);
            }
            text.push('\n');
        }
        text
    }

    #[test]
    fn block_text_matches_row_by_row_formatting() {
        let mut lcg = miso_testkit::Lcg::new(7);
        let mut next = move || lcg.next_u64();
        let rows = 150;
        let special = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            -f64::MAX,
            -f64::MIN_POSITIVE,
            -2.225_073_858_507_201e-308,
            5e-324,
            1e21,
            123.0,
            12_345.678,
            0.123_456_7,
            1.5e-7,
        ];
        // Random bit patterns (any magnitude), repeated values, and runs of the specials.
        let data: Vec<Vec<f64>> = vec![
            (0..rows).map(|_| f64::from_bits(next())).collect(),
            (0..rows).map(|k| ((k / 7) as f64).sqrt()).collect(),
            (0..rows).map(|k| special[k % special.len()]).collect(),
            (0..rows)
                .map(|k| special[(k / 3) % special.len()])
                .collect(),
            vec![0.024_8; rows],
        ];
        let columns: Vec<miso_spectral::table::Column<'_>> = data
            .iter()
            .map(|values| (String::new(), std::borrow::Cow::Borrowed(values.as_slice())))
            .collect();
        let longest = columns[2].1.iter().map(|&v| {
            let mut line = String::new();
            push_float(&mut line, v);
            line.len()
        });
        assert!(longest.max().unwrap() <= SLOT);
        let mut block = BlockText::default();
        // Blocks of several sizes into the same buffers, as the writer uses them.
        for range in [0..64, 64..128, 128..150, 3..4, 0..150, 10..10] {
            block.format(&columns, range.clone());
            assert_eq!(
                std::str::from_utf8(block.bytes()).unwrap(),
                naive(&columns, range.clone()),
                "rows {range:?}"
            );
        }
    }
}

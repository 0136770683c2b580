//! What `spectral coherence` reports: the per-bin CSV, the JSON document and the summary.

use crate::coherence::Analysis;
use crate::input::RecordInfo;
use crate::output::push_float;
use anyhow::{bail, Context, Result};
use std::io::Write;

/// The summary band `[lo, hi]` in Hz; default everything above DC.
pub fn parse_band(text: Option<&str>, fs: f64) -> Result<(f64, f64)> {
    let nyquist = fs / 2.0;
    let Some(text) = text else {
        return Ok((f64::MIN_POSITIVE, nyquist));
    };
    let (lo, hi) = text
        .split_once(':')
        .with_context(|| format!("--band '{text}': expected LO:HI in Hz, e.g. 10:500"))?;
    let parse = |value: &str, default: f64| -> Result<f64> {
        if value.trim().is_empty() {
            return Ok(default);
        }
        let number: f64 = value
            .trim()
            .parse()
            .with_context(|| format!("--band '{text}': '{value}' is not a number"))?;
        if !number.is_finite() || number < 0.0 {
            bail!("--band '{text}': {value} is not a frequency in Hz");
        }
        Ok(number)
    };
    let (lo, hi) = (parse(lo, 0.0)?, parse(hi, nyquist)?);
    if lo > hi {
        bail!("--band '{text}': LO is above HI");
    }
    Ok((lo, hi))
}

/// Columns of the per-bin CSV: name and values, in order.
fn csv_columns(analysis: &Analysis) -> Vec<(String, Vec<f64>)> {
    let miso = &analysis.miso;
    let names = &analysis.input_names;
    let mut columns = vec![
        ("frequency_hz".to_string(), miso.frequencies.clone()),
        ("output_psd".to_string(), miso.output_psd.clone()),
    ];
    let mut per_input = |prefix: &str, suffix: &str, values: &[Vec<f64>]| {
        for (name, values) in names.iter().zip(values) {
            columns.push((format!("{prefix}{name}{suffix}"), values.clone()));
        }
    };
    per_input("ordinary_", "", &miso.ordinary);
    per_input("partial_", "", &miso.partial);
    columns.push(("multiple".to_string(), miso.multiple.clone()));
    let mut per_input = |prefix: &str, suffix: &str, values: &[Vec<f64>]| {
        for (name, values) in names.iter().zip(values) {
            columns.push((format!("{prefix}{name}{suffix}"), values.clone()));
        }
    };
    per_input("partial_all_others_", "", &miso.partial_all_others);
    per_input("conditioned_psd_", "", &miso.conditioned_input_psd);
    per_input("coherent_output_psd_", "", &miso.coherent_output_psd);
    let frf_re: Vec<Vec<f64>> = miso
        .conditioned_frf
        .iter()
        .map(|v| v.iter().map(|c| c.re).collect())
        .collect();
    let frf_im: Vec<Vec<f64>> = miso
        .conditioned_frf
        .iter()
        .map(|v| v.iter().map(|c| c.im).collect())
        .collect();
    for (name, (re, im)) in names.iter().zip(frf_re.into_iter().zip(frf_im)) {
        columns.push((format!("frf_{name}_re"), re));
        columns.push((format!("frf_{name}_im"), im));
    }
    columns.push(("noise_psd".to_string(), miso.noise_psd.clone()));
    columns
}

pub fn write_csv(analysis: &Analysis, out: &mut dyn Write) -> Result<()> {
    let columns = csv_columns(analysis);
    let header: Vec<&str> = columns.iter().map(|(name, _)| name.as_str()).collect();
    writeln!(out, "{}", header.join(","))?;
    let mut line = String::with_capacity(columns.len() * 24);
    for k in 0..analysis.miso.frequencies.len() {
        line.clear();
        for (index, (_, values)) in columns.iter().enumerate() {
            if index > 0 {
                line.push(',');
            }
            push_float(&mut line, values[k]);
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    Ok(())
}

/// Min, mean and max over the finite values at `bins`, and how many were NaN.
fn min_mean_max(values: &[f64], bins: &[usize]) -> (f64, f64, f64, usize) {
    let (mut min, mut max, mut sum, mut count, mut nan) =
        (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0, 0);
    for &k in bins {
        let v = values[k];
        if v.is_nan() {
            nan += 1;
            continue;
        }
        min = min.min(v);
        max = max.max(v);
        sum += v;
        count += 1;
    }
    if count == 0 {
        return (f64::NAN, f64::NAN, f64::NAN, nan);
    }
    (min, sum / count as f64, max, nan)
}

/// The human summary.
pub fn summary(table: &RecordInfo, analysis: &Analysis, band: (f64, f64)) -> String {
    use std::fmt::Write as _;
    let miso = &analysis.miso;
    let settings = analysis.matrix.settings();
    let bins: Vec<usize> = (0..miso.frequencies.len())
        .filter(|&k| miso.frequencies[k] >= band.0 && miso.frequencies[k] <= band.1)
        .collect();
    let mut s = String::new();
    let rows = table.rows();
    let _ = writeln!(s, "spectral coherence: {}", table.source);
    let _ = writeln!(
        s,
        "  output {}; inputs in conditioning order: {}",
        analysis.output_name,
        analysis.input_names.join(", ")
    );
    let _ = writeln!(
        s,
        "  {rows} samples at {} Hz ({} s); {} window, nperseg {}, noverlap {}, nfft {}, detrend {:?}",
        settings.fs,
        rows as f64 / settings.fs,
        settings.window_kind,
        settings.nperseg,
        settings.noverlap,
        settings.nfft,
        settings.detrend
    );
    let (band_lo, band_hi) = match (bins.first(), bins.last()) {
        (Some(&a), Some(&b)) => (miso.frequencies[a], miso.frequencies[b]),
        _ => (f64::NAN, f64::NAN),
    };
    let _ = writeln!(
        s,
        "  averages: {} segments; band {} to {} Hz ({} bins, resolution {} Hz)",
        miso.segments,
        band_lo,
        band_hi,
        bins.len(),
        settings.fs / settings.nfft as f64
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
        "\n  {:width$}  {:>26}  {:>26}",
        "input", "ordinary min / mean / max", "partial min / mean / max"
    );
    let format3 =
        |(min, mean, max, _): (f64, f64, f64, usize)| format!("{min:>8.4} {mean:>8.4} {max:>8.4}");
    for (i, name) in analysis.input_names.iter().enumerate() {
        let ordinary = min_mean_max(&miso.ordinary[i], &bins);
        let partial = min_mean_max(&miso.partial[i], &bins);
        let _ = writeln!(
            s,
            "  {name:width$}  {:>26}  {:>26}",
            format3(ordinary),
            format3(partial)
        );
    }
    let multiple = min_mean_max(&miso.multiple, &bins);
    let _ = writeln!(s, "  {:width$}  {:>26}", "multiple", format3(multiple));
    for line in warning_lines(analysis) {
        let _ = writeln!(s, "  {line}");
    }
    s
}

/// Everything flagged by the analysis, one sentence each.
pub fn warning_lines(analysis: &Analysis) -> Vec<String> {
    let miso = &analysis.miso;
    let w = &miso.warnings;
    let bins = miso.frequencies.len();
    let mut lines = Vec::new();
    for (i, name) in analysis.input_names.iter().enumerate() {
        if w.degenerate_input_bins[i] > 0 {
            lines.push(format!(
                "warning: {name} is a linear function of the inputs before it at {} of {bins} bins: its partial coherence is NaN there and it is left out of later conditioning",
                w.degenerate_input_bins[i]
            ));
        }
        if w.undefined_ordinary_bins[i] > 0 {
            lines.push(format!(
                "warning: {name} has a zero autospectrum at {} of {bins} bins: its ordinary coherence is NaN there",
                w.undefined_ordinary_bins[i]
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
            "warning: the output autospectrum is zero at {} of {bins} bins: its coherences are NaN there",
            w.zero_output_bins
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
    band: (f64, f64),
    out: &mut dyn Write,
) -> Result<()> {
    use serde_json::{json, Map, Value};
    let settings = analysis.matrix.settings();
    let miso = &analysis.miso;
    let mut bins = Map::new();
    for (name, values) in csv_columns(analysis) {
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
            "symmetric_window": settings.symmetry == spectral::Symmetry::Symmetric,
            "detrend": format!("{:?}", settings.detrend).to_lowercase(),
            "scaling": format!("{:?}", settings.scaling).to_lowercase(),
            "frequency_resolution_hz": settings.fs / settings.nfft as f64,
        },
        "segments": miso.segments,
        "summary_band_hz": [band.0, band.1],
        "bins": Value::Object(bins),
        "warnings": {
            "messages": warning_lines(analysis),
            "degenerate_input_bins": w.degenerate_input_bins,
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

//! `spectral coherence`: MISO analysis of a recorded or simulated CSV file.

use crate::input::{self, Table};
use crate::output::{push_float, write_atomically};
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use spectral::{Detrend, Miso, Scaling, SpectralMatrix, Symmetry, WelchConfig, Window};
use std::io::Write;
use std::path::PathBuf;

/// Options of `spectral coherence`.
#[derive(Args, Debug)]
#[command(after_help = "\
The file has a header row. A time column (time_s, time or t) gives the sampling rate and must \
be uniform; without one, --fs is required. By default the output is the last column and the \
inputs are all other columns in file order; the order of --inputs is the conditioning order.

Output (-o): one CSV row per one-sided frequency bin with the columns
  frequency_hz, output_psd, ordinary_<X>..., partial_<X>..., multiple,
then partial_all_others_<X>..., conditioned_psd_<X>..., coherent_output_psd_<X>...,
frf_<X>_re, frf_<X>_im..., noise_psd. The summary on stdout (stderr with -o -) gives, per \
input, the min/mean/max of ordinary and partial coherence over the band and the number of \
averaged segments.")]
pub struct CoherenceArgs {
    /// CSV file with a header row, or - for standard input.
    pub file: PathBuf,

    /// Input columns (names or 1-based indices), comma-separated, in conditioning order.
    #[arg(long, value_delimiter = ',', value_name = "A,B,...")]
    pub inputs: Option<Vec<String>>,

    /// Output column (name or 1-based index) [default: the last column].
    #[arg(long, value_name = "Y")]
    pub output: Option<String>,

    /// Sampling frequency in Hz (required when the file has no time column).
    #[arg(long, value_name = "HZ")]
    pub fs: Option<f64>,

    /// Segment length in samples.
    #[arg(long, default_value_t = 4096, value_name = "N")]
    pub nperseg: usize,

    /// Overlap of consecutive segments as a fraction of nperseg: noverlap = floor(F·nperseg).
    #[arg(
        long,
        default_value_t = 0.5,
        value_name = "F",
        conflicts_with = "noverlap"
    )]
    pub overlap: f64,

    /// Overlap in samples (instead of --overlap).
    #[arg(long, value_name = "N")]
    pub noverlap: Option<usize>,

    /// FFT length, at least nperseg (segments are zero-padded) [default: nperseg].
    #[arg(long, value_name = "N")]
    pub nfft: Option<usize>,

    /// Window: hann, hamming, blackman, boxcar, flattop, tukey[:ALPHA], kaiser:BETA.
    #[arg(long, default_value = "hann", value_name = "W")]
    pub window: String,

    /// Use the symmetric window instead of the periodic one (scipy's fftbins=False).
    #[arg(long)]
    pub symmetric_window: bool,

    /// Trend removed from each segment before windowing.
    #[arg(long, value_enum, default_value_t = DetrendArg::Constant)]
    pub detrend: DetrendArg,

    /// Spectral scaling: density (units²/Hz) or spectrum (units²).
    #[arg(long, value_enum, default_value_t = ScalingArg::Density)]
    pub scaling: ScalingArg,

    /// Frequency band LO:HI in Hz for the summary (either side may be empty)
    /// [default: all bins above 0 Hz].
    #[arg(long, value_name = "LO:HI")]
    pub band: Option<String>,

    /// Write the per-bin results as CSV to this file (- for stdout).
    #[arg(short = 'o', long = "output-file", value_name = "OUT.csv")]
    pub output_file: Option<PathBuf>,
}

/// `--detrend` values.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum DetrendArg {
    /// No detrending.
    None,
    /// Subtract each segment's mean.
    Constant,
    /// Subtract each segment's least-squares line.
    Linear,
}

/// `--scaling` values.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ScalingArg {
    /// Power spectral density.
    Density,
    /// Power spectrum.
    Spectrum,
}

/// The analysis as a whole: what was read, what was computed.
pub struct Analysis {
    /// Input column names, in conditioning order.
    pub input_names: Vec<String>,
    /// Output column name.
    pub output_name: String,
    /// The spectral matrix of inputs then output.
    pub matrix: SpectralMatrix,
    /// The conditioning result.
    pub miso: Miso,
}

/// Run `spectral coherence`.
pub fn run(args: CoherenceArgs) -> Result<()> {
    let table = input::read_csv(&args.file)?;
    let analysis = analyse(&table, &args)?;
    let band = parse_band(args.band.as_deref(), analysis.matrix.settings().fs)?;
    let to_stdout = args.output_file.as_deref() == Some(std::path::Path::new("-"));
    if let Some(path) = &args.output_file {
        write_atomically(path, |out| write_csv(&analysis, out))?;
    }
    let summary = summary(&table, &analysis, band);
    if to_stdout {
        eprint!("{summary}");
    } else {
        print!("{summary}");
    }
    Ok(())
}

/// Resolve the columns, the sampling rate and the Welch plan; estimate and condition.
pub fn analyse(table: &Table, args: &CoherenceArgs) -> Result<Analysis> {
    let source = &table.source;
    let time = table.time_column();
    let fs = match (args.fs, time) {
        (Some(fs), Some(time)) => {
            let from_time = table.sample_rate_from_time(time)?;
            if (fs - from_time).abs() > 1e-3 * from_time {
                bail!(
                    "{source}: --fs {fs} Hz disagrees with the time column '{}' ({from_time} Hz)",
                    table.names[time]
                );
            }
            fs
        }
        (Some(fs), None) => fs,
        (None, Some(time)) => table.sample_rate_from_time(time)?,
        (None, None) => bail!(
            "{source}: no time column (time_s, time or t) to tell the sampling rate: give --fs HZ"
        ),
    };
    if !(fs.is_finite() && fs > 0.0) {
        bail!("--fs must be a positive number of Hz, got {fs}");
    }
    let data_columns: Vec<usize> = (0..table.names.len())
        .filter(|&c| Some(c) != time)
        .collect();
    let output = match &args.output {
        Some(key) => table.column(key)?,
        None => *data_columns
            .last()
            .with_context(|| format!("{source}: no data column besides the time column"))?,
    };
    let inputs: Vec<usize> = match &args.inputs {
        Some(keys) => keys
            .iter()
            .map(|key| table.column(key.trim()))
            .collect::<Result<_>>()?,
        None => data_columns
            .iter()
            .copied()
            .filter(|&c| c != output)
            .collect(),
    };
    if inputs.is_empty() {
        bail!("{source}: no input columns: the file needs at least one column besides the output");
    }
    for &column in inputs.iter().chain([&output]) {
        if Some(column) == time && (args.inputs.is_some() || args.output.is_some()) {
            bail!(
                "{source}: column '{}' is the time column and cannot be analysed",
                table.names[column]
            );
        }
    }
    for (position, &column) in inputs.iter().enumerate() {
        if column == output || inputs[..position].contains(&column) {
            bail!(
                "{source}: column '{}' is used twice among the inputs and the output",
                table.names[column]
            );
        }
    }
    let window: Window = args.window.parse().context("--window")?;
    let mut config = WelchConfig::new(fs, args.nperseg)
        .window(window)
        .symmetry(if args.symmetric_window {
            Symmetry::Symmetric
        } else {
            Symmetry::Periodic
        })
        .detrend(match args.detrend {
            DetrendArg::None => Detrend::None,
            DetrendArg::Constant => Detrend::Constant,
            DetrendArg::Linear => Detrend::Linear,
        })
        .scaling(match args.scaling {
            ScalingArg::Density => Scaling::Density,
            ScalingArg::Spectrum => Scaling::Spectrum,
        });
    config = match args.noverlap {
        Some(noverlap) => config.noverlap(noverlap),
        None => config.overlap_fraction(args.overlap),
    };
    if let Some(nfft) = args.nfft {
        config = config.nfft(nfft);
    }
    let welch = config.build().context("invalid spectral parameters")?;
    let rows = table.rows();
    if rows < args.nperseg {
        bail!(
            "{source}: {rows} samples, fewer than one segment of --nperseg {}",
            args.nperseg
        );
    }
    let segments = welch.settings().segments_in(rows);
    if segments < inputs.len() + 1 {
        bail!(
            "{source}: {rows} samples give {segments} segments of {} (overlap {}); {} inputs need at least {} averages: use a smaller --nperseg or a longer record",
            args.nperseg,
            welch.noverlap(),
            inputs.len(),
            inputs.len() + 1
        );
    }
    let channels: Vec<&[f64]> = inputs
        .iter()
        .chain([&output])
        .map(|&c| table.columns[c].as_slice())
        .collect();
    let matrix = welch
        .spectral_matrix(&channels)
        .with_context(|| format!("{source}"))?;
    let order: Vec<usize> = (0..inputs.len()).collect();
    let miso = Miso::analyse(&matrix, &order, inputs.len()).with_context(|| format!("{source}"))?;
    Ok(Analysis {
        input_names: inputs.iter().map(|&c| table.names[c].clone()).collect(),
        output_name: table.names[output].clone(),
        matrix,
        miso,
    })
}

/// The summary band `[lo, hi]` in Hz; default everything above DC.
fn parse_band(text: Option<&str>, fs: f64) -> Result<(f64, f64)> {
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

fn write_csv(analysis: &Analysis, out: &mut dyn Write) -> Result<()> {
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
fn summary(table: &Table, analysis: &Analysis, band: (f64, f64)) -> String {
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
    let w = &miso.warnings;
    for (i, name) in analysis.input_names.iter().enumerate() {
        if w.degenerate_input_bins[i] > 0 {
            let _ = writeln!(
                s,
                "  warning: {name} is a linear function of the inputs before it at {} of {} bins: its partial coherence is NaN there and it is left out of later conditioning",
                w.degenerate_input_bins[i],
                miso.frequencies.len()
            );
        }
        if w.undefined_ordinary_bins[i] > 0 {
            let _ = writeln!(
                s,
                "  warning: {name} has a zero autospectrum at {} bins: its ordinary coherence is NaN there",
                w.undefined_ordinary_bins[i]
            );
        }
    }
    if w.noise_free_output_bins > 0 {
        let _ = writeln!(
            s,
            "  warning: at {} bins the output is (to round-off) a linear function of the inputs: noise set to 0, multiple coherence 1",
            w.noise_free_output_bins
        );
    }
    if w.zero_output_bins > 0 {
        let _ = writeln!(
            s,
            "  warning: the output autospectrum is zero at {} bins: coherences NaN there",
            w.zero_output_bins
        );
    }
    if w.rounded_to_one > 0 {
        let _ = writeln!(
            s,
            "  note: {} coherence values exceeded 1 by round-off and were set to 1",
            w.rounded_to_one
        );
    }
    s
}

//! `spectral spectra`: Welch auto and cross spectra of chosen columns, as CSV.
//!
//! The scipy-compatible building block: column `psd_<X>` equals `scipy.signal.welch(x)` and
//! `csd_<X>_<Y>_re`/`_im` equal `scipy.signal.csd(x, y)` (one-sided, `conj(X)·Y`), with the
//! same window, segment, overlap, detrend and scaling options.

use crate::coherence::{DetrendArg, ScalingArg};
use crate::input::{self, Table};
use crate::output::{push_float, write_atomically};
use anyhow::{bail, Context, Result};
use clap::Args;
use spectral::{Detrend, Scaling, Symmetry, Welch, WelchConfig, Window};
use std::io::Write;
use std::path::PathBuf;

/// Welch estimator options (the same flags and defaults as `spectral coherence`).
#[derive(Args, Debug, Clone)]
pub struct WelchOptions {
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
}

impl WelchOptions {
    /// The Welch plan for sampling rate `fs`.
    pub fn plan(&self, fs: f64) -> Result<Welch> {
        let window: Window = self.window.parse().context("--window")?;
        let mut config = WelchConfig::new(fs, self.nperseg)
            .window(window)
            .symmetry(if self.symmetric_window {
                Symmetry::Symmetric
            } else {
                Symmetry::Periodic
            })
            .detrend(match self.detrend {
                DetrendArg::None => Detrend::None,
                DetrendArg::Constant => Detrend::Constant,
                DetrendArg::Linear => Detrend::Linear,
            })
            .scaling(match self.scaling {
                ScalingArg::Density => Scaling::Density,
                ScalingArg::Spectrum => Scaling::Spectrum,
            });
        config = match self.noverlap {
            Some(noverlap) => config.noverlap(noverlap),
            None => config.overlap_fraction(self.overlap),
        };
        if let Some(nfft) = self.nfft {
            config = config.nfft(nfft);
        }
        config.build().context("invalid spectral parameters")
    }

    /// The sampling rate: from the time column of `table` and/or `--fs` (they must agree).
    pub fn sample_rate(&self, table: &Table) -> Result<f64> {
        let source = &table.source;
        let fs = match (self.fs, table.time_column()) {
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
        Ok(fs)
    }
}

/// Options of `spectral spectra`.
#[derive(Args, Debug)]
#[command(after_help = "\
The file has a header row. A time column (time_s, time or t) gives the sampling rate and must \
be uniform; without one, --fs is required. By default every column except the time column is \
analysed, in file order.

Output (-o): one CSV row per one-sided frequency bin with the columns
  frequency_hz, psd_<X>... (one per column), csd_<X>_<Y>_re, csd_<X>_<Y>_im...
(one pair per pair of columns X before Y in the given order). psd_<X> is scipy.signal.welch(x) \
and csd_<X>_<Y> is scipy.signal.csd(x, y) = E[conj(X)·Y], one-sided, in units² per Hz \
(density) or units² (spectrum).")]
pub struct SpectraArgs {
    /// CSV file with a header row, or - for standard input.
    pub file: PathBuf,

    /// Columns (names or 1-based indices), comma-separated [default: all but the time column].
    #[arg(long, value_delimiter = ',', value_name = "A,B,...")]
    pub columns: Option<Vec<String>>,

    /// Welch options.
    #[command(flatten)]
    pub welch: WelchOptions,

    /// Write the spectra as CSV to this file (- for stdout).
    #[arg(short = 'o', long = "output-file", value_name = "OUT.csv")]
    pub output_file: PathBuf,
}

/// Run `spectral spectra`.
pub fn run(args: SpectraArgs) -> Result<()> {
    let table = input::read_csv(&args.file)?;
    let source = &table.source;
    let fs = args.welch.sample_rate(&table)?;
    let time = table.time_column();
    let columns: Vec<usize> = match &args.columns {
        Some(keys) => {
            let mut columns = Vec::with_capacity(keys.len());
            for key in keys {
                let column = table.column(key.trim())?;
                if Some(column) == time {
                    bail!(
                        "{source}: column '{}' is the time column and cannot be analysed",
                        table.names[column]
                    );
                }
                if columns.contains(&column) {
                    bail!(
                        "{source}: column '{}' is listed twice in --columns",
                        table.names[column]
                    );
                }
                columns.push(column);
            }
            columns
        }
        None => (0..table.names.len())
            .filter(|&c| Some(c) != time)
            .collect(),
    };
    if columns.is_empty() {
        bail!("{source}: no column to analyse besides the time column");
    }
    let welch = args.welch.plan(fs)?;
    let rows = table.rows();
    if rows < args.welch.nperseg {
        bail!(
            "{source}: {rows} samples, fewer than one segment of --nperseg {}",
            args.welch.nperseg
        );
    }
    let channels: Vec<&[f64]> = columns
        .iter()
        .map(|&c| table.columns[c].as_slice())
        .collect();
    let matrix = welch
        .spectral_matrix(&channels)
        .with_context(|| format!("{source}"))?;
    let names: Vec<&str> = columns.iter().map(|&c| table.names[c].as_str()).collect();
    let to_stdout = args.output_file.as_os_str() == "-";
    let path = &args.output_file;
    write_atomically(path, |out| {
        write_spectra(&matrix, &names, out)
            .with_context(|| format!("{}: cannot write output file", path.display()))
    })?;
    let settings = matrix.settings();
    let summary = format!(
        "{source}: {} columns, fs {} Hz, {} segments of {} samples (overlap {}, nfft {}), {} bins of {} Hz\n",
        names.len(),
        fs,
        matrix.segments(),
        settings.nperseg,
        settings.noverlap,
        settings.nfft,
        matrix.bins(),
        fs / settings.nfft as f64,
    );
    if to_stdout {
        eprint!("{summary}");
    } else {
        print!("{summary}");
    }
    Ok(())
}

/// The CSV: `frequency_hz`, then `psd_<X>` per channel, then `csd_<X>_<Y>_re/_im` for X
/// before Y.
pub fn write_spectra(
    matrix: &spectral::SpectralMatrix,
    names: &[&str],
    out: &mut dyn Write,
) -> Result<()> {
    let p = names.len();
    let mut line = String::from("frequency_hz");
    for name in names {
        line.push_str(",psd_");
        line.push_str(name);
    }
    for i in 0..p {
        for j in i + 1..p {
            for part in ["re", "im"] {
                line.push_str(&format!(",csd_{}_{}_{part}", names[i], names[j]));
            }
        }
    }
    line.push('\n');
    out.write_all(line.as_bytes())?;
    for (k, &f) in matrix.frequencies().iter().enumerate() {
        line.clear();
        push_float(&mut line, f);
        for i in 0..p {
            line.push(',');
            push_float(&mut line, matrix.get(k, i, i).re);
        }
        for i in 0..p {
            for j in i + 1..p {
                let value = matrix.get(k, i, j);
                line.push(',');
                push_float(&mut line, value.re);
                line.push(',');
                push_float(&mut line, value.im);
            }
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    Ok(())
}

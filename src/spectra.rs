//! `spectral spectra`: Welch auto and cross spectra of chosen columns, as CSV.
//!
//! The scipy-compatible building block: column `psd_<X>` equals `scipy.signal.welch(x)` and
//! `csd_<X>_<Y>_re`/`_im` equal `scipy.signal.csd(x, y)` (one-sided, `conj(X)·Y`), with the
//! same window, segment, overlap, detrend and scaling options.
//!
//! Also home of the Welch options shared with `spectral coherence` ([`WelchOptions`]), which
//! hand the library's streaming path ([`pipeline::stream`]) its configuration.

use crate::formats::{self, InputOptions};
use crate::output::{push_float, write_atomically};
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use pipeline::Streamed;
use records::{RecordInfo, RecordSource};
use spectral::{Detrend, Scaling, Symmetry, WelchConfig, Window};
use std::io::Write;
use std::path::PathBuf;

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

/// Welch estimator options, shared by `spectral coherence` and `spectral spectra` (the same
/// flags and defaults in both).
#[derive(Args, Debug, Clone)]
pub struct WelchOptions {
    /// Sampling frequency in Hz (required when the file has no time column and no rate of
    /// its own, e.g. raw f32/f64; checked against a time column or a WAV header).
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
    /// The options as they are when no flag is given.
    pub fn defaults() -> WelchOptions {
        #[derive(clap::Parser)]
        struct Only {
            #[command(flatten)]
            welch: WelchOptions,
        }
        <Only as clap::Parser>::parse_from(["spectral"]).welch
    }

    /// The Welch options as the library's configuration (at `--fs`, or 1 Hz until the
    /// record's own rate is known).
    pub fn config(&self) -> Result<WelchConfig> {
        let window: Window = self.window.parse().context("--window")?;
        let mut config = WelchConfig::new(self.fs.unwrap_or(1.0), self.nperseg)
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
        Ok(config)
    }

    /// Refuse a bad `--fs`, and a record with no way to tell its sampling rate, before any
    /// data is read ([`pipeline::check_rate`]).
    pub fn check_rate(&self, record: &dyn RecordSource) -> Result<()> {
        pipeline::check_rate(self.fs, record).map_err(crate::pipeline_error)
    }

    /// Stream channels `order` (column indices) of `record` through the plan, in that order
    /// ([`pipeline::stream`]: constant memory, the rate from `--fs`, a header or a time
    /// column, two of them agreeing to 0.1 %). Fails when the record is shorter than a
    /// segment.
    pub fn stream(&self, record: &mut dyn RecordSource, order: &[usize]) -> Result<Streamed> {
        let config = self.config()?;
        pipeline::stream(record, order, &config, self.fs).map_err(crate::pipeline_error)
    }
}

/// Options of `spectral spectra`.
#[derive(Args, Debug)]
#[command(after_help = "\
The file is CSV with a header row, WAV, or raw f32/f64 (see Input format). In a CSV a time \
column (time_s, time or t) gives the sampling rate and must be uniform; a WAV header gives \
it; otherwise --fs is required. By default every column (channel) except the time column is \
analysed, in file order.

Output (-o): one CSV row per one-sided frequency bin with the columns
  frequency_hz, psd_<X>... (one per column), csd_<X>_<Y>_re, csd_<X>_<Y>_im...
(one pair per pair of columns X before Y in the given order). psd_<X> is scipy.signal.welch(x) \
and csd_<X>_<Y> is scipy.signal.csd(x, y) = E[conj(X)·Y], one-sided, in units² per Hz \
(density) or units² (spectrum).")]
pub struct SpectraArgs {
    /// The recording (any format `spectral coherence` reads), a state file of
    /// `spectral accumulate`, or - for CSV on standard input.
    pub file: PathBuf,

    /// Columns (names or 1-based indices), comma-separated [default: all but the time column].
    #[arg(long, value_delimiter = ',', value_name = "A,B,...")]
    pub columns: Option<Vec<String>>,

    /// Welch options.
    #[command(flatten)]
    pub welch: WelchOptions,

    /// Input format options.
    #[command(flatten)]
    pub input: InputOptions,

    /// Write the spectra as CSV to this file (- for stdout).
    #[arg(short = 'o', long = "output-file", value_name = "OUT.csv")]
    pub output_file: PathBuf,
}

/// The channels `keys` names (all but the time column when `None`) among those `header`
/// names, each resolved by `column`: none twice, not the time column
/// ([`pipeline::spectra_columns`]).
pub fn choose_columns(
    header: &RecordInfo,
    time: Option<usize>,
    column: &dyn Fn(&str) -> records::Result<usize>,
    keys: Option<&[String]>,
) -> Result<Vec<usize>> {
    pipeline::spectra_columns(header, time, column, keys).map_err(crate::pipeline_error)
}

/// Run `spectral spectra`.
pub fn run(args: SpectraArgs) -> Result<()> {
    crate::output::check_output_path(&args.output_file)?;
    crate::output::check_distinct(&[("input", &args.file)], &[("-o", &args.output_file)])?;
    let (header, matrix, channels) = match crate::state::read_state(&args.file)? {
        Some(file) => {
            let state = crate::state::finish_state(&args.file, file, &args.welch, &args.input)?;
            let header = state.header;
            let column = |key: &str| records::resolve_column(&header.source, &header.names, key);
            let channels = choose_columns(&header, None, &column, args.columns.as_deref())?;
            (header, state.matrix, channels)
        }
        None => {
            let mut record = formats::open(&args.file, &args.input, args.welch.fs)?;
            let header = record.info();
            args.welch.check_rate(&*record)?;
            let time = record.time_column();
            let columns = choose_columns(
                &header,
                time,
                &|key| record.column(key),
                args.columns.as_deref(),
            )?;
            let streamed = args.welch.stream(&mut *record, &columns)?;
            let matrix = streamed
                .accumulator
                .finish()
                .with_context(|| format!("{}", header.source))?;
            let names = columns.iter().map(|&c| header.names[c].clone()).collect();
            let header = RecordInfo { names, ..header };
            let channels = (0..columns.len()).collect();
            (header, matrix, channels)
        }
    };
    let source = &header.source;
    let fs = matrix.settings().fs;
    let names: Vec<&str> = channels.iter().map(|&c| header.names[c].as_str()).collect();
    let to_stdout = crate::output::is_stdout(&args.output_file);
    let path = &args.output_file;
    write_atomically(path, |out| {
        write_spectra(&matrix, &channels, &names, out)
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
    crate::sink::summary(to_stdout, &summary)
}

/// The CSV: `frequency_hz`, then `psd_<X>` per channel, then `csd_<X>_<Y>_re/_im` for X
/// before Y.
pub fn write_spectra(
    matrix: &spectral::SpectralMatrix,
    channels: &[usize],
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
        for &c in channels {
            line.push(',');
            push_float(&mut line, matrix.get(k, c, c).re);
        }
        for i in 0..p {
            for j in i + 1..p {
                let value = matrix.get(k, channels[i], channels[j]);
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

//! `spectral coherence`: MISO analysis of a recorded or simulated CSV file.

use crate::input::{self, Table};
use crate::output::write_atomically;
use crate::report::{parse_band, summary, write_csv, write_json};
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use spectral::{Detrend, Miso, Scaling, SpectralMatrix, Symmetry, WelchConfig, Window};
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

    /// Write everything (settings, averages, per-bin quantities, warnings) as JSON.
    #[arg(long, value_name = "OUT.json")]
    pub json: Option<PathBuf>,

    /// Plot ordinary, partial and multiple coherence against frequency (SVG, or PNG by
    /// the file's extension).
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,

    /// Logarithmic frequency axis in the plot.
    #[arg(long)]
    pub log_frequency: bool,

    /// Confidence level of the intervals; 1 − level is the significance α.
    #[arg(long, default_value_t = 0.95, value_name = "P")]
    pub level: f64,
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
    if let Some(path) = &args.json {
        write_atomically(path, |out| write_json(&table, &analysis, band, out))?;
    }
    if let Some(path) = &args.plot {
        crate::plot::coherence_plot(path, &analysis, args.log_frequency)?;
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

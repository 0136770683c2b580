//! `spectral coherence`: MISO analysis of a recorded or simulated CSV file.

use crate::input::{self, RecordInfo};
use crate::output::write_atomically;
use crate::report::{parse_band, summary, write_csv, write_json};
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use spectral::stats::Reliability;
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
    // Refuse unwritable outputs before reading or computing anything.
    let outputs = [&args.output_file, &args.json, &args.plot];
    for path in outputs.iter().copied().flatten() {
        crate::output::check_output_path(path)?;
    }
    if let Some(path) = &args.plot {
        crate::plot::check_plot_path(path)?;
    }
    let stdout = std::path::Path::new("-");
    if outputs
        .iter()
        .filter(|p| p.as_deref() == Some(stdout))
        .count()
        > 1
    {
        bail!("only one of -o, --json and --plot can write to stdout (-)");
    }
    let (table, analysis) = analyse(input::CsvStream::open(&args.file)?, &args)?;
    let band = parse_band(args.band.as_deref(), analysis.matrix.settings().fs)?;
    let reliability = Reliability::compute(&analysis.miso, analysis.matrix.settings(), args.level)
        .context("--level")?;
    let to_stdout = args.output_file.as_deref() == Some(std::path::Path::new("-"));
    if let Some(path) = &args.output_file {
        write_atomically(path, |out| write_csv(&analysis, &reliability, out))?;
    }
    if let Some(path) = &args.json {
        write_atomically(path, |out| {
            write_json(&table, &analysis, &reliability, band, out)
        })?;
    }
    if let Some(path) = &args.plot {
        crate::plot::coherence_plot(path, &analysis, args.log_frequency)?;
    }
    let summary = summary(&table, &analysis, &reliability, band);
    if to_stdout {
        eprint!("{summary}");
    } else {
        print!("{summary}");
    }
    Ok(())
}

/// Resolve the columns, the sampling rate and the Welch plan; stream the record through the
/// estimator and condition.
///
/// The record is never held in memory: the header gives the columns, the plan is made before
/// the first data row, and each parsed batch goes straight into the accumulator. A time
/// column is checked row by row (see [`input::UniformTime`]); its sampling rate, known only at
/// the end, is applied with [`spectral::WelchAccumulator::set_sample_rate`], which gives bit
/// for bit the plan built with that rate.
pub fn analyse(
    mut stream: input::CsvStream,
    args: &CoherenceArgs,
) -> Result<(RecordInfo, Analysis)> {
    let header = stream.info();
    let source = &header.source;
    let time = header.time_column();
    if let Some(fs) = args.fs {
        if !(fs.is_finite() && fs > 0.0) {
            bail!("--fs must be a positive number of Hz, got {fs}");
        }
    } else if time.is_none() {
        bail!(
            "{source}: no time column (time_s, time or t) to tell the sampling rate: give --fs HZ"
        );
    }
    let data_columns: Vec<usize> = (0..header.names.len())
        .filter(|&c| Some(c) != time)
        .collect();
    let output = match &args.output {
        Some(key) => header.column(key)?,
        None => *data_columns
            .last()
            .with_context(|| format!("{source}: no data column besides the time column"))?,
    };
    let inputs: Vec<usize> = match &args.inputs {
        Some(keys) => keys
            .iter()
            .map(|key| header.column(key.trim()))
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
                header.names[column]
            );
        }
    }
    for (position, &column) in inputs.iter().enumerate() {
        if column == output || inputs[..position].contains(&column) {
            bail!(
                "{source}: column '{}' is used twice among the inputs and the output",
                header.names[column]
            );
        }
    }
    let window: Window = args.window.parse().context("--window")?;
    // Without --fs the rate comes from the time column at the end; 1 Hz until then.
    let mut config = WelchConfig::new(args.fs.unwrap_or(1.0), args.nperseg)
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
    let order: Vec<usize> = inputs.iter().copied().chain([output]).collect();
    let mut accumulator = welch
        .accumulator(order.len())
        .with_context(|| format!("{source}"))?;
    let mut clock =
        time.map(|c| input::UniformTime::new(source.clone(), header.names[c].clone(), c));
    while let Some(pieces) = stream.next_batch()? {
        for piece in pieces {
            if let (Some(clock), Some(c)) = (clock.as_mut(), time) {
                for (&t, &line) in piece.columns[c].iter().zip(&piece.lines) {
                    clock.push(t, line)?;
                }
            }
            let channels: Vec<&[f64]> =
                order.iter().map(|&c| piece.columns[c].as_slice()).collect();
            accumulator
                .push_channels(&channels)
                .with_context(|| format!("{source}"))?;
        }
    }
    let record = stream.info();
    let fs = match (args.fs, &clock) {
        (Some(fs), Some(clock)) => {
            let from_time = clock.finish()?;
            if (fs - from_time).abs() > 1e-3 * from_time {
                bail!(
                    "{source}: --fs {fs} Hz disagrees with the time column '{}' ({from_time} Hz)",
                    header.names[time.expect("a clock has a time column")]
                );
            }
            fs
        }
        (None, Some(clock)) => clock.finish()?,
        (Some(fs), None) => fs,
        (None, None) => unreachable!("refused above"),
    };
    accumulator
        .set_sample_rate(fs)
        .with_context(|| format!("{source}"))?;
    let rows = record.rows();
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
    let matrix = accumulator.finish().with_context(|| format!("{source}"))?;
    let order: Vec<usize> = (0..inputs.len()).collect();
    let miso = Miso::analyse(&matrix, &order, inputs.len()).with_context(|| format!("{source}"))?;
    let analysis = Analysis {
        input_names: inputs.iter().map(|&c| header.names[c].clone()).collect(),
        output_name: header.names[output].clone(),
        matrix,
        miso,
    };
    Ok((record, analysis))
}

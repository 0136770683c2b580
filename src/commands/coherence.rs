//! `spectral coherence`: MISO analysis of a recorded or simulated record (CSV, WAV or raw).

use crate::flags::input::InputOptions;
use crate::flags::welch::WelchOptions;
pub use crate::render::analysis::Analysis;
use crate::render::output::write_atomically;
use crate::render::report::{summary, write_csv, write_json};
use anyhow::{bail, Context, Result};
use clap::Args;
use miso_records::RecordInfo;
use miso_spectral::stats::Reliability;
use miso_spectral::{Miso, SpectralMatrix};
use std::path::PathBuf;
use std::sync::Arc;

/// Options of `spectral coherence`.
#[derive(Args, Debug)]
#[command(after_help = "\
The file is CSV with a header row, WAV, or raw f32/f64 (see Input format). In a CSV a time \
column (time_s, time or t) gives the sampling rate and must be uniform; a WAV header gives it; \
otherwise --fs is required. Columns (channels) are chosen by name or 1-based index. By default the output is the last column and the \
inputs are all other columns in file order; the order of --inputs is the conditioning order. \
Where a file's channels have their own lengths or rates (MATLAB variables, MDF 4 and TDMS \
groups, UFF datasets), the default is the largest set of channels of one length and one rate \
(a tie: the set holding the last channel, else the one first in file order), and the summary \
names the channels left out and why; an error that follows from the default channels names \
them.

Output (-o): one CSV row per one-sided frequency bin. The first columns are exactly
  frequency_hz, output_psd, ordinary_<X>..., partial_<X>..., multiple
then the reliability at --level: <quantity>_<X>_lo and _hi (confidence limits of ordinary and \
partial coherence; multiple_lo, multiple_hi), significance_ordinary, significance_<X> (the \
level below which X's partial coherence is indistinguishable from zero), significance_multiple, \
averages (n_d of the bin), normalised random errors (..._random_error), bias-corrected partial \
and multiple coherence; then partial_all_others_<X> (each input conditioned on all the others) \
with its limits, conditioned_psd_<X>, coherent_output_psd_<X>, frf_<X>_re/_im with their \
errors, noise_psd. NaN marks a bin where a quantity is undefined (counted in the summary). \
--json writes the same columns under \"bins\" (NaN as null) with the settings, n_s, n_d and \
warnings. The summary on stdout (stderr with -o -) gives, per input, the min/mean/max of ordinary \
and partial coherence over the band, its significance level and the number of bins in which it \
is significant, with n_s segments and n_d equivalent averages.")]
pub struct CoherenceArgs {
    /// The recording: CSV (with a header row), WAV, raw f32/f64, TDMS, MDF 4, UFF 58 or MATLAB
    /// file, a state file of `spectral accumulate`, or - for CSV on standard input.
    pub file: PathBuf,

    /// Input columns (names or 1-based indices), comma-separated, in conditioning order.
    #[arg(long, value_delimiter = ',', value_name = "A,B,...")]
    pub inputs: Option<Vec<String>>,

    /// Output column (name or 1-based index) [default: the last column].
    #[arg(long, value_name = "Y", conflicts_with = "outputs")]
    pub output: Option<String>,

    /// Several outputs, each analysed against the same inputs from one spectral matrix (one
    /// pass over the data); -o is then a directory receiving <output>.csv for each, the same
    /// bytes as a run with --output <output>; the summary and --json carry every output.
    #[arg(long, value_delimiter = ',', value_name = "Y1,Y2,...")]
    pub outputs: Option<Vec<String>>,

    /// Welch options.
    #[command(flatten)]
    pub welch: WelchOptions,

    /// Input format options.
    #[command(flatten)]
    pub input: InputOptions,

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

    /// Conditioning order: `given` (the order of --inputs, or the file's) or `auto`
    /// (descending band-mean ordinary coherence with the output: a heuristic, shown in the
    /// summary).
    #[arg(long, value_enum, default_value_t = OrderArg::Given, value_name = "ORDER")]
    pub order: OrderArg,

    /// For up to 5 inputs, each input's band-mean partial coherence (and share of the output
    /// spectrum) over every conditioning order: how much the conclusion depends on the order.
    #[arg(long)]
    pub orders: bool,

    /// Principal (virtual) inputs: per bin the eigen-decomposition of the input spectral
    /// matrix, with eigenvalue_<k> and virtual_coherence_<k> (k = 1 the largest) in the CSV
    /// and JSON; their sum is the multiple coherence, whatever the order.
    #[arg(long)]
    pub principal: bool,
}

/// `--order` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OrderArg {
    /// The order given.
    Given,
    /// By band-mean ordinary coherence with the output, highest first.
    Auto,
}

/// Run `spectral coherence`.
pub fn run(args: CoherenceArgs) -> Result<()> {
    // Refuse unwritable outputs before reading or computing anything.
    match &args.output_file {
        // With --outputs, -o is a directory receiving one file per output.
        Some(path) if args.outputs.is_some() => {
            crate::render::output::check_output_directory(path)?
        }
        Some(path) => crate::render::output::check_output_path(path)?,
        None => {}
    }
    for path in [&args.json, &args.plot].into_iter().flatten() {
        crate::render::output::check_output_path(path)?;
    }
    if let Some(path) = &args.plot {
        crate::render::plot::check_plot_path(path)?;
    }
    let named = [
        ("-o", &args.output_file),
        ("--json", &args.json),
        ("--plot", &args.plot),
    ];
    let named: Vec<_> = named
        .iter()
        .filter_map(|(option, path)| Some((*option, path.as_deref()?)))
        .collect();
    crate::render::output::check_distinct(&[("input", &args.file)], &named)?;
    if args.outputs.is_some() && args.plot.is_some() {
        bail!("--plot draws one output: use --output, or leave --plot out with --outputs");
    }
    let band = crate::flags::request::band(args.band.as_deref())?;
    let (table, analyses) = analyse(&args)?;
    let to_stdout = args
        .output_file
        .as_deref()
        .is_some_and(crate::render::output::is_stdout);
    let mut reports = Vec::with_capacity(analyses.len());
    for analysis in &analyses {
        let band = crate::flags::request::band_range(&band, analysis.matrix.settings().fs)?;
        let reliability =
            Reliability::compute(&analysis.miso, analysis.matrix.settings(), args.level)
                .context("--level")?;
        reports.push((band, reliability));
    }
    if let Some(path) = &args.output_file {
        if args.outputs.is_some() {
            write_directory(path, &analyses, &reports)?;
        } else {
            write_atomically(path, |out| write_csv(&analyses[0], &reports[0].1, out))?;
        }
    }
    if let Some(path) = &args.json {
        write_atomically(path, |out| {
            if args.outputs.is_none() {
                return write_json(&table, &analyses[0], &reports[0].1, reports[0].0, out);
            }
            // One document per output, in the order given, as a JSON array under "outputs".
            out.write_all(b"{\"outputs\": [\n")?;
            for (n, (analysis, (band, reliability))) in analyses.iter().zip(&reports).enumerate() {
                if n > 0 {
                    out.write_all(b",\n")?;
                }
                write_json(&table, analysis, reliability, *band, out)?;
            }
            out.write_all(b"]}\n")?;
            Ok(())
        })?;
    }
    if let Some(path) = &args.plot {
        crate::render::plot::coherence_plot(path, &analyses[0], args.log_frequency)?;
    }
    let summaries: Vec<String> = analyses
        .iter()
        .zip(&reports)
        .map(|(analysis, (band, reliability))| summary(&table, analysis, reliability, *band))
        .collect();
    crate::render::sink::summary(to_stdout, &summaries.join("\n"))
}

/// `-o DIR` with `--outputs`: `DIR/<output>.csv` for each output, the directory made if
/// missing; each file complete or absent.
fn write_directory(
    directory: &std::path::Path,
    analyses: &[Analysis],
    reports: &[((f64, f64), Reliability)],
) -> Result<()> {
    if crate::render::output::is_stdout(directory) {
        bail!("-o - cannot hold one CSV per output: give a directory with --outputs");
    }
    std::fs::create_dir_all(directory)
        .with_context(|| format!("{}: cannot create the directory", directory.display()))?;
    for (analysis, (_, reliability)) in analyses.iter().zip(reports) {
        let path = directory.join(format!("{}.csv", analysis.output_name.replace('/', "_")));
        write_atomically(&path, |out| write_csv(analysis, reliability, out))?;
    }
    Ok(())
}

/// The outputs `--outputs` or `--output` name, if any.
fn output_keys(args: &CoherenceArgs) -> Option<Vec<String>> {
    args.outputs
        .clone()
        .or_else(|| args.output.as_ref().map(|key| vec![key.clone()]))
}

/// The analysis `args` ask of their file (a recording, streamed in constant memory with the
/// rate from `--fs`, a header or a time column; or a state of `spectral accumulate`): the
/// pipeline's [`AnalysisRequest`](miso_pipeline::request::AnalysisRequest), then each output
/// conditioned on the inputs.
pub fn analyse(args: &CoherenceArgs) -> Result<(RecordInfo, Vec<Analysis>)> {
    use crate::render::errors::request_error;
    let choice = miso_pipeline::request::Choice::Coherence {
        inputs: args.inputs.clone(),
        outputs: output_keys(args),
    };
    let request = crate::flags::request::request(&args.file, &args.input, &args.welch, choice)?;
    let finished = crate::flags::request::estimate(&request)?
        .finish()
        .map_err(request_error)?;
    let table = finished.record.clone();
    let analyses = finished
        .output_channels()
        .iter()
        .map(|&output| {
            conclude(
                &table.source,
                Arc::clone(&finished.matrix),
                &table.names,
                finished.input_channels(),
                output,
                args,
                finished.warnings.clone(),
            )
        })
        .collect::<Result<_>>()?;
    Ok((table, analyses))
}

/// The analysis of `matrix` (channels named `names`): the inputs `given` (matrix channels,
/// in the order given) against the output channel `output_channel`, as `args` ask (order,
/// order ranges, principal inputs).
pub fn conclude(
    source: &miso_records::Source,
    matrix: Arc<SpectralMatrix>,
    names: &[String],
    given: &[usize],
    output_channel: usize,
    args: &CoherenceArgs,
    record_warnings: Vec<String>,
) -> Result<Analysis> {
    let given = given.to_vec();
    let band = crate::flags::request::band(args.band.as_deref())?;
    let band = crate::flags::request::band_range(&band, matrix.settings().fs)?;
    let order = match args.order {
        OrderArg::Given => given.clone(),
        OrderArg::Auto => {
            miso_spectral::order::auto_order(&matrix, &given, output_channel, Some(band))
                .with_context(|| format!("{source}: --order auto"))?
        }
    };
    let miso =
        Miso::analyse(&matrix, &order, output_channel).with_context(|| format!("{source}"))?;
    let order_ranges = match args.orders {
        false => None,
        true => Some(
            miso_spectral::order::order_ranges(&matrix, &given, output_channel, Some(band))
                .with_context(|| format!("{source}: --orders"))?,
        ),
    };
    let principal = match args.principal {
        false => None,
        true => Some(
            miso_spectral::Principal::analyse(&matrix, &given, output_channel)
                .with_context(|| format!("{source}: --principal"))?,
        ),
    };
    let analysis = Analysis {
        input_names: order.iter().map(|&c| names[c].clone()).collect(),
        input_channels: order.clone(),
        auto_order: args.order == OrderArg::Auto,
        derived: args.input.definitions()?,
        order_ranges,
        principal,
        output_name: names[output_channel].clone(),
        matrix,
        miso,
        record_warnings,
    };
    Ok(analysis)
}

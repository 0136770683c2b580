//! `spectral rpm-map`: the MISO analysis of `spectral coherence` per rpm bin of a run-up.

use crate::flags::input::{self, InputOptions};
use crate::flags::speed::{check_rpm_step, parse_rpm_range, SpeedOptions};
use crate::flags::welch::WelchOptions;
use crate::render::output::write_atomically;
use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use miso_orders::RpmMapRequest;
use miso_pipeline::request::AnalysisRequest;
use miso_pipeline::runup::{MapDomain, RpmMapJob, RpmMapResult, SpeedChannel};
use std::io::Write;
use std::path::PathBuf;

/// The frequency axis of the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Domain {
    /// Time samples, frequency in Hz.
    Time,
    /// Channels resampled to constant angle increments (see `spectral orders`), frequency
    /// in orders (cycles per revolution).
    Order,
}

/// Options of `spectral rpm-map`.
#[derive(Args, Debug)]
#[command(after_help = "\
Each Welch segment goes to the rpm bin of its mean speed: bins of width --rpm-step centred \
on its multiples. Per bin the segments give a spectral matrix and the analysis of `spectral \
coherence` (ordinary, partial and multiple coherence, n_d of the bin, significance at \
--level). A record at one constant speed gives, in its bin, exactly the numbers of `spectral \
coherence` on the same samples.

Output (-o): CSV in long form, one row per (rpm bin, frequency):
  rpm,frequency_hz,averages,output_psd,ordinary_<X>...,partial_<X>...,multiple,
  significance_ordinary,significance_<X>...,significance_multiple,segments
(order instead of frequency_hz with --domain order). averages is n_d of the bin (n_d/2 at \
DC and Nyquist); segments the Welch segments in it. Every bin of the range is written: a \
bin with fewer segments than the inputs need (q + 1) has its averages and NaN elsewhere. \
The summary (stdout, stderr with -o -) lists the bins with their segments.

--plot map.svg: colour maps, engine speed against frequency (or order), of the output's \
autospectrum (dB) and of each partial coherence, with colour bars; --order-lines draws \
orders over them.")]
pub struct RpmMapArgs {
    /// The recording (any format `spectral coherence` reads).
    pub file: PathBuf,

    /// Speed options.
    #[command(flatten)]
    pub speed: SpeedOptions,

    /// Input columns (names or 1-based indices), comma-separated, in conditioning order.
    #[arg(long, value_delimiter = ',', value_name = "A,B,...", required = true)]
    pub inputs: Vec<String>,

    /// Output column (name or 1-based index).
    #[arg(long, value_name = "Y", required = true)]
    pub output: String,

    /// Width of the rpm bins, rpm; bins are centred on its multiples.
    #[arg(long, value_name = "S", required = true)]
    pub rpm_step: f64,

    /// Bins whose centres lie in LO:HI, rpm [default: every bin a segment falls in].
    #[arg(long, value_name = "LO:HI")]
    pub rpm_range: Option<String>,

    /// Frequency axis: time (Hz) or order (cycles per revolution, after resampling to
    /// --samples-per-rev; the Welch options then count angle samples).
    #[arg(long, value_enum, default_value_t = Domain::Time)]
    pub domain: Domain,

    /// Angle samples per revolution with --domain order.
    #[arg(long, default_value_t = 128, value_name = "N")]
    pub samples_per_rev: usize,

    /// Welch options.
    #[command(flatten)]
    pub welch: WelchOptions,

    /// Input format options.
    #[command(flatten)]
    pub input: InputOptions,

    /// Confidence level; 1 − level is the significance α.
    #[arg(long, default_value_t = 0.95, value_name = "P")]
    pub level: f64,

    /// Write the map as CSV to this file (- for stdout).
    #[arg(short = 'o', long = "output-file", value_name = "MAP.csv")]
    pub output_file: Option<PathBuf>,

    /// Draw colour maps (SVG): the output's autospectrum in dB and each partial coherence,
    /// engine speed against frequency (or order), with a colour bar.
    #[arg(long, value_name = "MAP.svg")]
    pub plot: Option<PathBuf>,

    /// Orders to draw over the colour maps, comma-separated (e.g. 2,4): the lines
    /// f = k·rpm/60 (horizontal lines with --domain order).
    #[arg(long, value_delimiter = ',', value_name = "K,...", requires = "plot")]
    pub order_lines: Vec<String>,

    /// Top of the colour maps' frequency axis, Hz (orders with --domain order) [default:
    /// the Nyquist frequency].
    #[arg(long, value_name = "F", requires = "plot")]
    pub plot_max_frequency: Option<f64>,

    /// Colour range of the autospectrum map, dB below its largest value.
    #[arg(long, default_value_t = 60.0, value_name = "DB", requires = "plot")]
    pub plot_db_range: f64,
}

/// The orders of `--order-lines`: finite, above 0.
pub fn parse_order_lines(texts: &[String]) -> Result<Vec<f64>> {
    texts
        .iter()
        .map(|text| match text.trim().parse::<f64>() {
            Ok(order) if order.is_finite() && order > 0.0 => Ok(order),
            _ => bail!("--order-lines expects orders above 0, got '{text}'"),
        })
        .collect()
}

/// Run `spectral rpm-map`.
pub fn run(args: RpmMapArgs) -> Result<()> {
    if let Some(path) = &args.output_file {
        crate::render::output::check_output_path(path)?;
        crate::render::output::check_distinct(&[("input", &args.file)], &[("-o", path)])?;
    }
    if let Some(path) = &args.plot {
        crate::render::plot::check_plot_path(path)?;
        crate::render::output::check_distinct(&[("input", &args.file)], &[("--plot", path)])?;
        if let Some(out) = &args.output_file {
            if out == path {
                bail!("--plot and -o name the same file: {}", path.display());
            }
        }
    }
    let order_lines = parse_order_lines(&args.order_lines)?;
    if let Some(top) = args.plot_max_frequency {
        if !(top.is_finite() && top > 0.0) {
            bail!("--plot-max-frequency must be above 0, got {top}");
        }
    }
    if !(args.plot_db_range.is_finite() && args.plot_db_range > 0.0) {
        bail!(
            "--plot-db-range must be above 0 dB, got {}",
            args.plot_db_range
        );
    }
    let step = check_rpm_step(args.rpm_step)?;
    let range = args.rpm_range.as_deref().map(parse_rpm_range).transpose()?;
    if !(args.level > 0.0 && args.level < 1.0) {
        bail!("--level must be between 0 and 1, got {}", args.level);
    }
    if args.domain == Domain::Order && args.samples_per_rev < 4 {
        bail!(
            "--samples-per-rev must be at least 4, got {}",
            args.samples_per_rev
        );
    }
    let (key, speed) = args.speed.source()?;
    let welch = args.welch.request()?;
    let job = RpmMapJob {
        record: AnalysisRequest {
            welch,
            ..input::request(&args.file, &args.input, args.welch.fs)?
        },
        inputs: args.inputs.clone(),
        output: args.output.clone(),
        speed: SpeedChannel { key, speed },
        bins: RpmMapRequest {
            rpm_step: step,
            range,
        },
        domain: match args.domain {
            Domain::Time => MapDomain::Time,
            Domain::Order => MapDomain::Order {
                samples_per_rev: args.samples_per_rev,
            },
        },
        level: args.level,
    };
    let result = job.run().map_err(crate::runup_error)?;
    if let Some(path) = &args.output_file {
        write_atomically(path, |out| write_map_csv(&result, out))?;
    }
    if let Some(path) = &args.plot {
        let plot = map_plot(
            &result,
            &result.output,
            &MapPlotOptions {
                rpm_step: step,
                order_domain: args.domain == Domain::Order,
                order_lines,
                max_frequency: args.plot_max_frequency,
                db_range: args.plot_db_range,
            },
        );
        crate::render::plot::rpm_map_plot(path, &plot)?;
    }
    let to_stdout = args
        .output_file
        .as_deref()
        .is_some_and(crate::render::output::is_stdout);
    crate::render::sink::summary(to_stdout, &summary(&args, &result))
}

/// The map as CSV, one row per (bin, frequency), columns [`RpmMapResult::columns`]: the
/// values of [`RpmMapResult::row`], the segments last (as a float, `9.0`).
///
/// Formatted column by column in blocks of rows of one bin, on all threads, and written in
/// order ([`crate::render::report::write_blocks`]): the bytes do not depend on the thread
/// count.
pub fn write_map_csv(result: &RpmMapResult, out: &mut dyn Write) -> Result<()> {
    use miso_pipeline::runup::BinColumn;
    use std::borrow::Cow;
    const ROWS_PER_BLOCK: usize = 64;
    let header = result.columns();
    writeln!(out, "{}", header.join(","))?;
    let lines = result.frequencies.len();
    let missing = vec![f64::NAN; lines];
    // Each bin's columns, in the order of `RpmMapResult::columns`.
    let bins: Vec<Vec<miso_spectral::table::Column<'_>>> = (0..result.bins.len())
        .map(|b| {
            let mut columns = Vec::with_capacity(header.len());
            result.each_bin_column(b, |column| {
                let values = match column {
                    BinColumn::Each(values) => Cow::Borrowed(values),
                    BinColumn::All(value) => Cow::Owned(vec![value; lines]),
                    BinColumn::Missing => Cow::Borrowed(&missing[..]),
                };
                columns.push((String::new(), values));
            });
            columns
        })
        .collect();
    let per_bin = lines.div_ceil(ROWS_PER_BLOCK);
    let values_per_block = ROWS_PER_BLOCK * header.len();
    crate::render::report::write_blocks(
        out,
        bins.len() * per_bin,
        values_per_block,
        |block, text| {
            let (bin, start) = (block / per_bin, block % per_bin * ROWS_PER_BLOCK);
            text.format(&bins[bin], start..(start + ROWS_PER_BLOCK).min(lines));
        },
    )
}

/// How the colour maps of an rpm map are drawn.
pub struct MapPlotOptions {
    /// Width of the rpm bins, rpm.
    pub rpm_step: f64,
    /// The rows are orders, not Hz.
    pub order_domain: bool,
    /// Orders drawn over the maps.
    pub order_lines: Vec<f64>,
    /// Top of the vertical axis; `None`: the last row (Nyquist).
    pub max_frequency: Option<f64>,
    /// Colour range of the autospectrum, dB below its largest value.
    pub db_range: f64,
}

/// The colour maps of a map: the output's autospectrum, `10·log10(G_yy)` (dB re 1 unit²/Hz,
/// per order in the order domain), over `db_range` dB below its largest value, then the
/// ordered partial coherence of each input on 0 … 1. Bins without an analysis are NaN (grey).
pub fn map_plot(
    result: &RpmMapResult,
    output: &str,
    options: &MapPlotOptions,
) -> crate::render::plot::RpmMapPlot {
    use crate::render::plot::{MapPanel, RpmMapPlot};
    let rows = result.frequencies.len();
    let column = |pick: &dyn Fn(&miso_spectral::Miso) -> &[f64], db: bool| -> Vec<Vec<f64>> {
        result
            .bins
            .iter()
            .map(|bin| match &bin.result {
                Some((miso, _)) => pick(miso)
                    .iter()
                    .map(|&v| if db { 10.0 * v.log10() } else { v })
                    .collect(),
                None => vec![f64::NAN; rows],
            })
            .collect()
    };
    let psd = column(&|m| &m.output_psd, true);
    let top = psd
        .iter()
        .flatten()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    let top = if top.is_finite() { top } else { 0.0 };
    let per = if options.order_domain { "order" } else { "Hz" };
    let mut panels = vec![MapPanel {
        title: format!("autospectrum of {output}"),
        colour_label: format!("G_yy (dB re 1 unit²/{per})"),
        values: psd,
        range: (top - options.db_range, top),
    }];
    for (i, name) in result.inputs.iter().enumerate() {
        let title = if i == 0 {
            format!("partial coherence of {output} with {name}")
        } else {
            format!("partial coherence of {output} with {name} · {i}!")
        };
        panels.push(MapPanel {
            title,
            colour_label: "partial coherence γ² (-)".into(),
            values: column(&|m| &m.partial[i], false),
            range: (0.0, 1.0),
        });
    }
    let last = result.frequencies.last().copied().unwrap_or(1.0);
    RpmMapPlot {
        rpm: result.bins.iter().map(|b| b.rpm).collect(),
        rpm_step: options.rpm_step,
        frequencies: result.frequencies.clone(),
        max_frequency: options
            .max_frequency
            .unwrap_or(last)
            .min(last.max(f64::MIN_POSITIVE)),
        order_domain: options.order_domain,
        order_lines: options.order_lines.clone(),
        panels,
    }
}

fn summary(args: &RpmMapArgs, result: &RpmMapResult) -> String {
    let (source, output) = (&result.source, &result.output);
    let analysed = result.bins.iter().filter(|b| b.result.is_some()).count();
    let mut text = format!(
        "spectral rpm-map: {source}: output {output}, inputs {}; {} bins of {} rpm ({analysed} analysed)\n",
        result.inputs.join(","),
        result.bins.len(),
        args.rpm_step
    );
    for bin in &result.bins {
        let note = if bin.result.is_some() {
            ""
        } else {
            "  (too few segments: NaN)"
        };
        text.push_str(&format!(
            "  {:>8} rpm  {:>4} segments{note}\n",
            bin.rpm, bin.segments
        ));
    }
    text
}

//! `spectral rpm-map`: the MISO analysis of `spectral coherence` per rpm bin of a run-up.

use crate::flags::input::{self, InputOptions};
use crate::flags::speed::{check_rpm_step, parse_rpm_range, SpeedOptions};
use crate::flags::welch::WelchOptions;
use crate::render::output::{push_float, write_atomically};
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use miso_orders::analysis::{analyse_map, BinAnalysis};
use miso_orders::map::MapStream;
use miso_orders::{angle_resample, rpm_map, RpmMapRequest};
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

/// What the front ends need of an rpm map: the channel names and the analysed bins.
pub struct MapResult {
    /// Input names in conditioning order.
    pub inputs: Vec<String>,
    /// Frequencies (Hz) or orders of the rows.
    pub frequencies: Vec<f64>,
    /// The bins.
    pub bins: Vec<BinAnalysis>,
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
    let (speed_key, speed) = args.speed.source()?;
    let q = args.inputs.len();
    let streamed = args.domain == Domain::Time && !miso_records::Source::new(&args.file).is_stdin();
    let (source, names, result) = if streamed {
        stream_map(&args, &speed_key, speed, step, range)?
    } else {
        load_map(&args, &speed_key, speed, step, range)?
    };
    let axis = match args.domain {
        Domain::Time => "frequency_hz",
        Domain::Order => "order",
    };
    if let Some(path) = &args.output_file {
        write_atomically(path, |out| write_map_csv(&result, axis, out))?;
    }
    if let Some(path) = &args.plot {
        let plot = map_plot(
            &result,
            &names[q],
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
    crate::render::sink::summary(to_stdout, &summary(&source, &args, &result, &names[q]))
}

/// The record's source, the names of the channels (inputs, then the output) and the map.
type Mapped = (String, Vec<String>, MapResult);

/// The map of a record read whole (the order domain resamples the whole record; stdin
/// cannot be read twice).
fn load_map(
    args: &RpmMapArgs,
    speed_key: &str,
    speed: miso_orders::Speed,
    step: f64,
    range: Option<(f64, f64)>,
) -> Result<Mapped> {
    let mut record = input::open(&args.file, &args.input, args.welch.fs)?;
    let mut keys = args.inputs.clone();
    keys.push(args.output.clone());
    keys.push(speed_key.to_string());
    let loaded =
        miso_pipeline::load(&mut *record, &keys, args.welch.fs).map_err(crate::pipeline_error)?;
    let source = loaded.record.source.to_string();
    let q = args.inputs.len();
    let rpm = speed
        .rpm(&loaded.data[q + 1], loaded.fs)
        .with_context(|| format!("{source}: {}", args.speed.describe()))?;
    let channels: Vec<&[f64]> = loaded.data[..=q].iter().map(Vec::as_slice).collect();
    let mut config = args.welch.config()?;
    let resampled;
    let (channels, rpm) = match args.domain {
        Domain::Time => {
            config = config.sample_rate(loaded.fs);
            (channels, rpm)
        }
        Domain::Order => {
            resampled = angle_resample(&channels, &rpm, loaded.fs, args.samples_per_rev)
                .with_context(|| source.clone())?;
            config = config.sample_rate(args.samples_per_rev as f64);
            let channels = resampled.channels.iter().map(Vec::as_slice).collect();
            (channels, resampled.rpm.clone())
        }
    };
    let welch = config
        .build()
        .map_err(|error| anyhow::Error::new(miso_pipeline::PipelineError::Plan(error)))?;
    let request = RpmMapRequest {
        rpm_step: step,
        range,
    };
    let map = rpm_map(&welch, &channels, &rpm, &request).with_context(|| source.clone())?;
    let inputs: Vec<usize> = (0..q).collect();
    let bins = analyse_map(&map, welch.settings(), &inputs, q, args.level)
        .with_context(|| source.clone())?;
    let result = MapResult {
        inputs: loaded.names[..q].to_vec(),
        frequencies: welch.settings().frequencies(),
        bins,
    };
    Ok((source, loaded.names[..=q].to_vec(), result))
}

/// What a pass over a record found: its header, the names of the channels read, the rate.
struct Pass {
    record: miso_records::RecordInfo,
    names: Vec<String>,
    fs: f64,
}

/// One pass over the channels `keys` of the file, batch by batch, with the rate rules of
/// `spectral coherence`: `each(channels, first_row)` gets every piece.
fn pass(
    args: &RpmMapArgs,
    keys: &[String],
    mut each: impl FnMut(&[&[f64]], usize) -> Result<()>,
) -> Result<Pass> {
    use miso_pipeline::{spectra_columns, PassError};
    let fs = args.welch.fs;
    let mut record = input::open(&args.file, &args.input, fs)?;
    let record = &mut *record;
    let fail = crate::pipeline_error;
    let header = record.info();
    let time = record.time_column();
    let columns =
        spectra_columns(&header, time, &|key| record.column(key), Some(keys)).map_err(fail)?;
    // As `spectral coherence` streams: the next batch is read and parsed on its own thread
    // while this one is mapped.
    let ((), passed) = miso_pipeline::pass(
        record,
        &columns,
        fs,
        |_| Ok(()),
        |_, c, first| each(c, first),
    )
    .map_err(|error| match error {
        PassError::Pipeline(error) => fail(error),
        PassError::Consumer(error) => error,
    })?;
    Ok(Pass {
        record: passed.record,
        names: columns.iter().map(|&c| header.names[c].clone()).collect(),
        fs: passed.fs,
    })
}

/// The map of a time-domain record streamed: segments go to their bins as they arrive, so
/// memory does not grow with the record. A speed channel takes one pass; a tacho first
/// passes over the tacho alone (twice without --tacho-level: its range, then its crossings).
fn stream_map(
    args: &RpmMapArgs,
    speed_key: &str,
    speed: miso_orders::Speed,
    step: f64,
    range: Option<(f64, f64)>,
) -> Result<Mapped> {
    use miso_orders::tacho::{Crossings, TachoRange};
    let q = args.inputs.len();
    let describe = args.speed.describe();
    // The tacho's speed curve, from passes over the tacho alone.
    let curve = match speed {
        miso_orders::Speed::Rpm => None,
        miso_orders::Speed::Tacho {
            pulses_per_rev,
            level,
        } => {
            let tacho_key = [speed_key.to_string()];
            let level = match level {
                Some(level) => level,
                None => {
                    let mut range = TachoRange::new();
                    let found = pass(args, &tacho_key, |c, _| {
                        range.push(c[0]);
                        Ok(())
                    })?;
                    let source = found.record.source.to_string();
                    range
                        .level(None)
                        .with_context(|| format!("{source}: {describe}"))?
                }
            };
            let mut crossings = Crossings::new(level);
            let mut range = TachoRange::new();
            let found = pass(args, &tacho_key, |c, _| {
                range.push(c[0]);
                crossings.push(c[0]);
                Ok(())
            })?;
            let source = found.record.source.to_string();
            let context = || format!("{source}: {describe}");
            range.check_finite().with_context(context)?;
            let curve = crossings
                .speed(found.fs, pulses_per_rev)
                .with_context(context)?;
            Some((curve, found.fs))
        }
    };
    let mut keys = args.inputs.clone();
    keys.push(args.output.clone());
    if curve.is_none() {
        keys.push(speed_key.to_string());
    }
    let mut config = args.welch.config()?;
    if let Some(rate) = curve.as_ref().map(|c| c.1).or(args.welch.fs) {
        config = config.sample_rate(rate);
    }
    let welch = config
        .build()
        .map_err(|error| anyhow::Error::new(miso_pipeline::PipelineError::Plan(error)))?;
    let request = RpmMapRequest {
        rpm_step: step,
        range,
    };
    let mut stream = MapStream::new(&welch, q + 1, &request)?;
    let mut cursor = curve.as_ref().map(|c| c.0.cursor());
    let mut rpm = Vec::new();
    let mut failed: Option<miso_orders::OrderError> = None;
    let done = pass(args, &keys, |c, first| {
        if failed.is_some() {
            return Ok(());
        }
        let speed: &[f64] = match cursor.as_mut() {
            Some(cursor) => {
                rpm.clear();
                rpm.extend((0..c[0].len()).map(|n| cursor.at((first + n) as f64)));
                &rpm
            }
            None => c[q + 1],
        };
        if let Err(error) = stream.push(&c[..=q], speed) {
            failed = Some(error);
        }
        Ok(())
    })?;
    let source = done.record.source.to_string();
    if let Some(error) = failed {
        // A speed channel's fault is the speed's; the others the record's.
        return Err(match error {
            miso_orders::OrderError::NonFinite { .. }
            | miso_orders::OrderError::NonPositiveSpeed { .. } => {
                anyhow::Error::new(error).context(format!("{source}: {describe}"))
            }
            other => anyhow::Error::new(other).context(source.clone()),
        });
    }
    welch
        .settings()
        .check_length(done.record.rows(), 0)
        .map_err(|error| {
            anyhow::Error::new(miso_pipeline::PipelineError::spectral(&source, error))
        })?;
    let map = stream
        .finish(Some(done.fs))
        .with_context(|| source.clone())?;
    let inputs: Vec<usize> = (0..q).collect();
    let mut settings = welch.settings().clone();
    settings.fs = done.fs;
    let bins =
        analyse_map(&map, &settings, &inputs, q, args.level).with_context(|| source.clone())?;
    let result = MapResult {
        inputs: done.names[..q].to_vec(),
        frequencies: settings.frequencies(),
        bins,
    };
    Ok((source, done.names[..=q].to_vec(), result))
}

/// The CSV header of a map.
pub fn map_columns(inputs: &[String], axis: &str) -> Vec<String> {
    let mut names = vec![
        "rpm".to_string(),
        axis.to_string(),
        "averages".to_string(),
        "output_psd".to_string(),
    ];
    names.extend(inputs.iter().map(|x| format!("ordinary_{x}")));
    names.extend(inputs.iter().map(|x| format!("partial_{x}")));
    names.push("multiple".to_string());
    names.push("significance_ordinary".to_string());
    names.extend(inputs.iter().map(|x| format!("significance_{x}")));
    names.push("significance_multiple".to_string());
    names.push("segments".to_string());
    names
}

/// The map as CSV, one row per (bin, frequency).
pub fn write_map_csv(result: &MapResult, axis: &str, out: &mut dyn Write) -> Result<()> {
    let header = map_columns(&result.inputs, axis);
    writeln!(out, "{}", header.join(","))?;
    let q = result.inputs.len();
    let mut line = String::new();
    let mut values = Vec::with_capacity(header.len());
    for bin in &result.bins {
        for (k, &frequency) in result.frequencies.iter().enumerate() {
            values.clear();
            values.extend([bin.rpm, frequency, bin.averages[k]]);
            match &bin.result {
                Some((miso, reliability)) => {
                    values.push(miso.output_psd[k]);
                    values.extend(miso.ordinary.iter().map(|v| v[k]));
                    values.extend(miso.partial.iter().map(|v| v[k]));
                    values.push(miso.multiple[k]);
                    values.push(reliability.ordinary_significance[k]);
                    values.extend(reliability.partial_significance.iter().map(|v| v[k]));
                    values.push(reliability.multiple_significance[k]);
                }
                None => values.extend(std::iter::repeat_n(f64::NAN, 2 * q + 2 + q + 2)),
            }
            values.push(bin.segments as f64);
            line.clear();
            for &value in &values {
                push_float(&mut line, value);
                line.push(',');
            }
            line.pop();
            line.push('\n');
            out.write_all(line.as_bytes())?;
        }
    }
    Ok(())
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
    result: &MapResult,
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

fn summary(source: &str, args: &RpmMapArgs, result: &MapResult, output: &str) -> String {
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

//! `spectral orders`: computed order tracking of a run-up: order cuts and order spectra per
//! rpm bin.

use crate::flags::input::{self, InputOptions};
use crate::flags::speed::{check_rpm_step, parse_rpm_range, SpeedOptions};
use crate::render::output::{push_float, write_atomically};
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use miso_orders::{angle_resample, order_cuts, Amplitude, OrderCuts, OrderRequest};
use std::io::Write;
use std::path::PathBuf;

/// `--amplitude` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AmplitudeArg {
    /// Root mean square (peak/√2 for a sinusoid).
    Rms,
    /// Peak amplitude.
    Peak,
}

/// Options of `spectral orders`.
#[derive(Args, Debug)]
#[command(after_help = "\
Each column is low-passed (zero-phase; flat to 0.4 × --samples-per-rev orders at the lowest \
speed) and resampled to --samples-per-rev samples per revolution of the integrated speed. The \
angle-domain signal is cut into Hann-windowed blocks of --revolutions revolutions, overlapped \
by half; each block goes to the rpm bin (width --rpm-step, centred on its multiples) of its \
mean speed, and a bin's amplitude is the power mean of its blocks'. Orders are read on the \
lines k/--revolutions (the nearest one).

Output (-o): one row per rpm bin, rpm,<column>_order_<k>...,blocks (RMS by default, in the \
column's unit; NaN for a bin without blocks). With --spectrum: one row per (rpm bin, order \
line), rpm,order,<column>...,blocks. docs/orders.md gives the definitions.")]
pub struct OrdersArgs {
    /// The recording (any format `spectral coherence` reads).
    pub file: PathBuf,

    /// Speed options.
    #[command(flatten)]
    pub speed: SpeedOptions,

    /// Columns to track (names or 1-based indices), comma-separated.
    #[arg(long, value_delimiter = ',', value_name = "A,B,...", required = true)]
    pub columns: Vec<String>,

    /// Orders to cut, comma-separated (e.g. 2,4).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "K,...",
        required_unless_present = "spectrum"
    )]
    pub orders: Vec<String>,

    /// Width of the rpm bins, rpm; bins are centred on its multiples.
    #[arg(long, default_value_t = 50.0, value_name = "S")]
    pub rpm_step: f64,

    /// Bins whose centres lie in LO:HI, rpm [default: every bin a block falls in].
    #[arg(long, value_name = "LO:HI")]
    pub rpm_range: Option<String>,

    /// Amplitude convention.
    #[arg(long, value_enum, default_value_t = AmplitudeArg::Rms)]
    pub amplitude: AmplitudeArg,

    /// Angle samples per revolution of the resampled signal.
    #[arg(long, default_value_t = 128, value_name = "N")]
    pub samples_per_rev: usize,

    /// Revolutions per block: the order resolution is 1/R.
    #[arg(long, default_value_t = 16, value_name = "R")]
    pub revolutions: usize,

    /// Write the order spectrum of each rpm bin instead of the cuts.
    #[arg(long)]
    pub spectrum: bool,

    /// Sampling rate, Hz, when the file does not state it.
    #[arg(long, value_name = "HZ")]
    pub fs: Option<f64>,

    /// Input format options.
    #[command(flatten)]
    pub input: InputOptions,

    /// Write the cuts (or the spectra) as CSV to this file (- for stdout).
    #[arg(short = 'o', long = "output-file", value_name = "OUT.csv")]
    pub output_file: Option<PathBuf>,
}

/// Run `spectral orders`.
pub fn run(args: OrdersArgs) -> Result<()> {
    if let Some(path) = &args.output_file {
        crate::render::output::check_output_path(path)?;
        crate::render::output::check_distinct(&[("input", &args.file)], &[("-o", path)])?;
    }
    let step = check_rpm_step(args.rpm_step)?;
    let range = args.rpm_range.as_deref().map(parse_rpm_range).transpose()?;
    if args.samples_per_rev < 4 || args.samples_per_rev > 1 << 16 {
        bail!(
            "--samples-per-rev must be 4 to 65536, got {}",
            args.samples_per_rev
        );
    }
    if args.revolutions == 0 || args.revolutions > 1 << 16 {
        bail!("--revolutions must be 1 to 65536, got {}", args.revolutions);
    }
    let mut orders = Vec::with_capacity(args.orders.len());
    for text in &args.orders {
        match text.trim().parse::<f64>() {
            Ok(order) if order.is_finite() && order >= 0.0 => orders.push(order),
            _ => bail!("--orders expects non-negative numbers, got '{text}'"),
        }
    }
    let (speed_key, speed) = args.speed.source()?;
    let mut record = input::open(&args.file, &args.input, args.fs)?;
    let mut keys = args.columns.clone();
    keys.push(speed_key);
    let loaded =
        miso_pipeline::load(&mut *record, &keys, args.fs).map_err(crate::pipeline_error)?;
    let source = loaded.record.source.to_string();
    let q = args.columns.len();
    let rpm = speed
        .rpm(&loaded.data[q], loaded.fs)
        .with_context(|| format!("{source}: {}", args.speed.describe()))?;
    let channels: Vec<&[f64]> = loaded.data[..q].iter().map(Vec::as_slice).collect();
    let domain = angle_resample(&channels, &rpm, loaded.fs, args.samples_per_rev)
        .with_context(|| source.clone())?;
    let request = OrderRequest {
        orders,
        rpm_step: step,
        range,
        revolutions: args.revolutions,
        amplitude: match args.amplitude {
            AmplitudeArg::Rms => Amplitude::Rms,
            AmplitudeArg::Peak => Amplitude::Peak,
        },
    };
    let cuts = order_cuts(&domain, &request).with_context(|| source.clone())?;
    let names = &loaded.names[..q];
    if let Some(path) = &args.output_file {
        write_atomically(path, |out| {
            if args.spectrum {
                write_spectrum_csv(&cuts, names, out)
            } else {
                write_cuts_csv(&cuts, names, &args.orders, out)
            }
        })?;
    }
    let to_stdout = args
        .output_file
        .as_deref()
        .is_some_and(crate::render::output::is_stdout);
    let filter = match domain.filter_hz {
        Some((pass, stop)) => {
            format!("anti-aliasing low-pass flat to {pass:.1} Hz, zero from {stop:.1} Hz")
        }
        None => "no anti-aliasing filter needed".to_string(),
    };
    let text = format!(
        "spectral orders: {source}: {} columns, {} rpm bins of {} rpm from {} to {} rpm, {} samples/rev, {filter}\n",
        q,
        cuts.rpm.len(),
        step,
        cuts.rpm.first().copied().unwrap_or(f64::NAN),
        cuts.rpm.last().copied().unwrap_or(f64::NAN),
        args.samples_per_rev,
    );
    crate::render::sink::summary(to_stdout, &text)
}

/// The cuts: `rpm,<column>_order_<k>...,blocks`.
pub fn cuts_columns(names: &[String], orders: &[String]) -> Vec<String> {
    let mut header = vec!["rpm".to_string()];
    for name in names {
        for order in orders {
            header.push(format!("{name}_order_{}", order.trim()));
        }
    }
    header.push("blocks".to_string());
    header
}

/// One row: `values`, then the block count written as an integer.
fn write_row(out: &mut dyn Write, values: &[f64], blocks: usize) -> std::io::Result<()> {
    let mut line = String::new();
    for &value in values {
        push_float(&mut line, value);
        line.push(',');
    }
    line.push_str(&blocks.to_string());
    line.push('\n');
    out.write_all(line.as_bytes())
}

fn write_cuts_csv(
    cuts: &OrderCuts,
    names: &[String],
    orders: &[String],
    out: &mut dyn Write,
) -> Result<()> {
    writeln!(out, "{}", cuts_columns(names, orders).join(","))?;
    for (b, &rpm) in cuts.rpm.iter().enumerate() {
        let mut values = vec![rpm];
        for channel in &cuts.cuts {
            values.extend(channel.iter().map(|order| order[b]));
        }
        write_row(out, &values, cuts.blocks[b])?;
    }
    Ok(())
}

fn write_spectrum_csv(cuts: &OrderCuts, names: &[String], out: &mut dyn Write) -> Result<()> {
    let mut header = vec!["rpm".to_string(), "order".to_string()];
    header.extend(names.iter().cloned());
    header.push("blocks".to_string());
    writeln!(out, "{}", header.join(","))?;
    for (b, &rpm) in cuts.rpm.iter().enumerate() {
        for (k, &order) in cuts.spectrum_orders.iter().enumerate() {
            let mut values = vec![rpm, order];
            values.extend(cuts.spectra[b].iter().map(|channel| channel[k]));
            write_row(out, &values, cuts.blocks[b])?;
        }
    }
    Ok(())
}

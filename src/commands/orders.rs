//! `spectral orders`: computed order tracking of a run-up: order cuts and order spectra per
//! rpm bin.

use crate::flags::input::{self, InputOptions};
use crate::flags::speed::{check_rpm_step, parse_rpm_range, SpeedOptions};
use crate::render::output::{push_float, write_atomically};
use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use miso_orders::{Amplitude, OrderRequest};
use miso_pipeline::runup::{OrdersJob, OrdersResult, SpeedChannel};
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
    let (key, speed) = args.speed.source()?;
    let job = OrdersJob {
        record: input::request(&args.file, &args.input, args.fs)?,
        columns: args.columns.clone(),
        speed: SpeedChannel { key, speed },
        cuts: OrderRequest {
            orders,
            rpm_step: step,
            range,
            revolutions: args.revolutions,
            amplitude: match args.amplitude {
                AmplitudeArg::Rms => Amplitude::Rms,
                AmplitudeArg::Peak => Amplitude::Peak,
            },
        },
        labels: args.orders.iter().map(|o| o.trim().to_string()).collect(),
        samples_per_rev: args.samples_per_rev,
        spectrum: args.spectrum,
    };
    let result = job.run().map_err(crate::runup_error)?;
    let (source, cuts) = (&result.source, &result.cuts);
    let q = result.names.len();
    if let Some(path) = &args.output_file {
        write_atomically(path, |out| write_csv(&result, out))?;
    }
    let to_stdout = args
        .output_file
        .as_deref()
        .is_some_and(crate::render::output::is_stdout);
    let filter = match result.filter_hz {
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

/// The cuts (or spectra) as CSV, columns [`OrdersResult::columns`]; the blocks written as
/// an integer.
fn write_csv(result: &OrdersResult, out: &mut dyn Write) -> Result<()> {
    writeln!(out, "{}", result.columns().join(","))?;
    let mut line = String::new();
    let mut values = Vec::new();
    for r in 0..result.rows() {
        let blocks = result.row(r, &mut values);
        line.clear();
        for &value in &values {
            push_float(&mut line, value);
            line.push(',');
        }
        line.push_str(&blocks.to_string());
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    Ok(())
}

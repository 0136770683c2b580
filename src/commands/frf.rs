//! `spectral frf`: system frequency response functions H1, H2 or Hv of one or several inputs
//! and outputs ([`miso_spectral::Frf`]), with random errors and `|H|` bounds, as CSV or as
//! Universal File dataset 58.

use crate::flags::input::{self, InputOptions};
use crate::flags::welch::WelchOptions;
use crate::render::output::write_atomically;
use crate::render::report::write_table;
use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use miso_pipeline::frf::{self as frf_table, write_uff, UffOptions};
use miso_pipeline::FrfRecord;
use miso_records::uff::Dof;
use miso_spectral::Estimator;
use std::io::Write;
use std::path::{Path, PathBuf};

/// `--estimator` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EstimatorArg {
    /// G_xx⁻¹·G_xy: noise on the outputs (the least-squares, order-free system).
    H1,
    /// G_yy / G_yx (several inputs: least squares over at least as many outputs): noise on
    /// the inputs.
    H2,
    /// Total least squares: noise on inputs and outputs.
    Hv,
}

impl From<EstimatorArg> for Estimator {
    fn from(estimator: EstimatorArg) -> Estimator {
        match estimator {
            EstimatorArg::H1 => Estimator::H1,
            EstimatorArg::H2 => Estimator::H2,
            EstimatorArg::Hv => Estimator::Hv,
        }
    }
}

/// Options of `spectral frf`.
#[derive(Args, Debug)]
#[command(after_help = "\
The file is any recording `spectral coherence` reads. One pass over the data gives the \
spectral matrix of the inputs and outputs, from which every FRF is computed (see docs/frf.md).

CSV output (-o FILE.csv, or - for stdout): one row per one-sided frequency bin with the columns
  frequency_hz, then for each output Y and input X
  <Y>/<X>_re, <Y>/<X>_im, <Y>/<X>_magnitude, <Y>/<X>_phase_rad,
  <Y>/<X>_magnitude_random_error, <Y>/<X>_phase_sd_rad, <Y>/<X>_magnitude_lower,
  <Y>/<X>_magnitude_upper,
then coherence_<Y> for each output (ordinary coherence for one input, multiple coherence for \
several). The phase is in (-pi, pi]; the random errors are Bendat & Piersol's (normalised \
random error of |H|, standard deviation of the phase from the coherence and n_d), the bounds \
|H|·(1 ± z·error) at --level. NaN marks a bin where the FRF is undefined (a singular input \
matrix: counted in the summary).")]
pub struct FrfArgs {
    /// The recording: CSV (with a header row), WAV, raw f32/f64, TDMS, MDF 4, UFF 58 or
    /// MATLAB file, or - for CSV on standard input.
    pub file: PathBuf,

    /// Input (reference) columns, names or 1-based indices, comma-separated.
    #[arg(long, value_delimiter = ',', value_name = "X1,X2,...", required = true)]
    pub inputs: Vec<String>,

    /// Output (response) columns, names or 1-based indices, comma-separated.
    #[arg(long, value_delimiter = ',', value_name = "Y1,Y2,...", required = true)]
    pub outputs: Vec<String>,

    /// FRF estimator.
    #[arg(long, value_enum, default_value_t = EstimatorArg::H1, value_name = "E")]
    pub estimator: EstimatorArg,

    /// Welch options.
    #[command(flatten)]
    pub welch: WelchOptions,

    /// Input format options.
    #[command(flatten)]
    pub input: InputOptions,

    /// Confidence level of the |H| bounds.
    #[arg(long, default_value_t = 0.95, value_name = "P")]
    pub level: f64,

    /// Write the FRFs to this file: CSV, or UFF dataset 58 when it ends in .uff or .unv
    /// (- for CSV on stdout).
    #[arg(short = 'o', long = "output-file", value_name = "OUT.csv|OUT.uff")]
    pub output_file: PathBuf,

    /// UFF output: binary 58b datasets (exact doubles) instead of ASCII 58.
    #[arg(long)]
    pub uff_binary: bool,

    /// UFF output: also one coherence dataset (function type 6) per output.
    #[arg(long)]
    pub with_coherence: bool,

    /// UFF output: node and direction of channels, NAME=NODE:DIR (DIR an integer -6..6 or
    /// X, Y, Z, RX, RY, RZ with an optional sign) [default: the inputs, then the outputs,
    /// numbered 1, 2, ... in the order given, direction 0 (scalar)].
    #[arg(long, value_delimiter = ',', value_name = "NAME=NODE:DIR,...")]
    pub nodes: Vec<String>,
}

/// A `--nodes` entry: `NAME=NODE:DIR`.
fn parse_node(text: &str) -> Result<(String, Dof)> {
    let bad = || anyhow::anyhow!("--nodes: '{text}' is not NAME=NODE:DIR (e.g. acc_1=12:+Z)");
    let (name, rest) = text.rsplit_once('=').ok_or_else(bad)?;
    let (node, direction) = rest.split_once(':').ok_or_else(bad)?;
    let node: i64 = node.trim().parse().map_err(|_| bad())?;
    let direction = direction.trim();
    let direction: i32 = match direction.parse::<i32>() {
        Ok(value) if (-6..=6).contains(&value) => value,
        Ok(_) => return Err(bad()),
        Err(_) => {
            let (sign, axis) = match direction.as_bytes().first() {
                Some(b'-') => (-1, &direction[1..]),
                Some(b'+') => (1, &direction[1..]),
                _ => (1, direction),
            };
            let code = match axis.to_ascii_uppercase().as_str() {
                "X" => 1,
                "Y" => 2,
                "Z" => 3,
                "RX" => 4,
                "RY" => 5,
                "RZ" => 6,
                _ => return Err(bad()),
            };
            sign * code
        }
    };
    Ok((name.trim().to_string(), Dof { node, direction }))
}

/// Run `spectral frf`.
pub fn run(args: FrfArgs) -> Result<()> {
    let uff = is_uff(&args.output_file);
    if !uff && (args.uff_binary || args.with_coherence || !args.nodes.is_empty()) {
        bail!("--uff-binary, --with-coherence and --nodes apply to UFF output: give -o FILE.uff");
    }
    let mut nodes = Vec::with_capacity(args.nodes.len());
    for text in &args.nodes {
        nodes.push(parse_node(text)?);
    }
    crate::render::output::check_output_path(&args.output_file)?;
    crate::render::output::check_distinct(&[("input", &args.file)], &[("-o", &args.output_file)])?;
    let config = args.welch.config()?;
    let mut record = input::open(&args.file, &args.input, args.welch.fs)?;
    let estimate = miso_pipeline::stream_frf(
        &mut *record,
        &args.inputs,
        &args.outputs,
        &config,
        args.welch.fs,
        args.estimator.into(),
        args.level,
    )
    .map_err(crate::pipeline_error)?;
    drop(record);
    for (name, _) in &nodes {
        let known = estimate.input_names.iter().chain(&estimate.output_names);
        if !known.clone().any(|n| n == name) {
            bail!("--nodes: '{name}' is not among the inputs and outputs");
        }
    }
    let path = &args.output_file;
    if uff {
        let options = UffOptions {
            binary: args.uff_binary,
            with_coherence: args.with_coherence,
            nodes,
            units: estimate.units.clone(),
        };
        write_atomically(path, |out| Ok(write_uff(&estimate, &options, out)?))?;
    } else {
        write_atomically(path, |out| write_csv(&estimate, out))?;
    }
    let to_stdout = crate::render::output::is_stdout(path);
    crate::render::sink::summary(to_stdout, &summary(&estimate))
}

/// Whether `path` names a Universal File (`.uff`, `.unv`, any case).
pub fn is_uff(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("uff") || e.eq_ignore_ascii_case("unv"))
}

/// The CSV of `estimate`.
pub fn write_csv(estimate: &FrfRecord, out: &mut dyn Write) -> Result<()> {
    write_table(&frf_table::columns(estimate), out)
}

/// What the run did, with the bins where something was undefined.
fn summary(estimate: &FrfRecord) -> String {
    let frf = &estimate.frf;
    let mut text = format!(
        "{}: {} of {} input(s) [{}] to {} output(s) [{}], {} segments (n_d {:.1}), {} bins, bounds at {}\n",
        estimate.record.source,
        frf.estimator.name().to_uppercase(),
        frf.inputs(),
        estimate.input_names.join(", "),
        frf.outputs(),
        estimate.output_names.join(", "),
        frf.segments,
        frf.equivalent_averages,
        frf.frequencies.len(),
        frf.level,
    );
    let w = &frf.warnings;
    if w.singular_input_bins > 0 {
        text.push_str(&format!(
            "warning: the input matrix is singular at {} bins (inputs linearly dependent there): FRFs NaN\n",
            w.singular_input_bins
        ));
    }
    if w.singular_estimator_bins > 0 {
        text.push_str(&format!(
            "warning: the {} system is singular at {} bins: FRFs NaN\n",
            frf.estimator.name().to_uppercase(),
            w.singular_estimator_bins
        ));
    }
    if w.zero_output_bins > 0 {
        text.push_str(&format!(
            "warning: an output autospectrum is zero at {} bins: coherence NaN\n",
            w.zero_output_bins
        ));
    }
    for warning in &estimate.warnings {
        text.push_str(&format!("warning: {warning}\n"));
    }
    text
}

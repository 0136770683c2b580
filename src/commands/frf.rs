//! `spectral frf`: system frequency response functions H1, H2 or Hv of one or several inputs
//! and outputs ([`miso_spectral::Frf`]), with random errors and `|H|` bounds, as CSV or as
//! Universal File dataset 58.

use crate::flags::input::{self, InputOptions};
use crate::flags::welch::WelchOptions;
use crate::render::output::{push_float, write_atomically};
use anyhow::Result;
use clap::{Args, ValueEnum};
use miso_pipeline::FrfRecord;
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
}

/// Run `spectral frf`.
pub fn run(args: FrfArgs) -> Result<()> {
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
    let path = &args.output_file;
    write_atomically(path, |out| write_csv(&estimate, out))?;
    let to_stdout = crate::render::output::is_stdout(path);
    crate::render::sink::summary(to_stdout, &summary(&estimate))
}

/// Whether `path` names a Universal File (`.uff`, `.unv`, any case).
pub fn is_uff(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("uff") || e.eq_ignore_ascii_case("unv"))
}

/// The column names of the CSV, after `frequency_hz`.
pub fn column_names(input_names: &[String], output_names: &[String]) -> Vec<String> {
    const PARTS: [&str; 8] = [
        "re",
        "im",
        "magnitude",
        "phase_rad",
        "magnitude_random_error",
        "phase_sd_rad",
        "magnitude_lower",
        "magnitude_upper",
    ];
    let mut names = Vec::new();
    for y in output_names {
        for x in input_names {
            names.extend(PARTS.iter().map(|part| format!("{y}/{x}_{part}")));
        }
    }
    names.extend(output_names.iter().map(|y| format!("coherence_{y}")));
    names
}

/// The CSV of `estimate`.
pub fn write_csv(estimate: &FrfRecord, out: &mut dyn Write) -> Result<()> {
    let frf = &estimate.frf;
    let mut line = String::from("frequency_hz");
    for name in column_names(&estimate.input_names, &estimate.output_names) {
        line.push(',');
        line.push_str(&name);
    }
    line.push('\n');
    out.write_all(line.as_bytes())?;
    for (k, &f) in frf.frequencies.iter().enumerate() {
        line.clear();
        push_float(&mut line, f);
        for j in 0..frf.outputs() {
            for i in 0..frf.inputs() {
                let h = frf.h[j][i][k];
                let values = [
                    h.re,
                    h.im,
                    h.norm(),
                    h.arg(),
                    frf.magnitude_random_error[j][i][k],
                    frf.phase_sd_rad[j][i][k],
                    frf.magnitude_lower[j][i][k],
                    frf.magnitude_upper[j][i][k],
                ];
                for value in values {
                    line.push(',');
                    push_float(&mut line, value);
                }
            }
        }
        for coherence in &frf.coherence {
            line.push(',');
            push_float(&mut line, coherence[k]);
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    Ok(())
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

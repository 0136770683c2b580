//! `spectral spectra`: Welch auto and cross spectra of chosen columns, as CSV.
//!
//! The scipy-compatible building block: column `psd_<X>` equals `scipy.signal.welch(x)` and
//! `csd_<X>_<Y>_re`/`_im` equal `scipy.signal.csd(x, y)` (one-sided, `conj(X)·Y`), with the
//! same window, segment, overlap, detrend and scaling options.
//!
//! The Welch options it shares with `spectral coherence` are in [`crate::flags::welch`].

use crate::flags::input::InputOptions;
use crate::flags::welch::WelchOptions;
use crate::render::output::{push_float, write_atomically};
use anyhow::{Context, Result};
use clap::Args;
use std::io::Write;
use std::path::PathBuf;

/// Options of `spectral spectra`.
#[derive(Args, Debug)]
#[command(after_help = "\
The file is CSV with a header row, WAV, or raw f32/f64 (see Input format). In a CSV a time \
column (time_s, time or t) gives the sampling rate and must be uniform; a WAV header gives \
it; otherwise --fs is required. By default every column (channel) except the time column is \
analysed, in file order; where a file's channels have their own lengths or rates (MATLAB \
variables, MDF 4 and TDMS groups, UFF datasets), the largest set of one length and one rate, \
the others named in the summary.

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

/// Run `spectral spectra`.
pub fn run(args: SpectraArgs) -> Result<()> {
    crate::render::output::check_output_path(&args.output_file)?;
    crate::render::output::check_distinct(&[("input", &args.file)], &[("-o", &args.output_file)])?;
    let choice = miso_pipeline::request::Choice::Spectra {
        columns: args.columns.clone(),
    };
    let request = crate::flags::request::request(&args.file, &args.input, &args.welch, choice)?;
    let finished = crate::flags::request::estimate(&request)?
        .finish()
        .map_err(crate::render::errors::request_error)?;
    let (header, matrix, channels) = (&finished.record, &finished.matrix, &finished.channels);
    let source = &header.source;
    let fs = matrix.settings().fs;
    let names: Vec<&str> = channels.iter().map(|&c| header.names[c].as_str()).collect();
    let to_stdout = crate::render::output::is_stdout(&args.output_file);
    let path = &args.output_file;
    write_atomically(path, |out| {
        write_spectra(matrix, channels, &names, out)
            .with_context(|| format!("{}: cannot write output file", path.display()))
    })?;
    let settings = matrix.settings();
    let mut summary = format!(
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
    if let Some(left) = finished.default.as_ref().and_then(|d| d.left_out_text()) {
        summary.push_str(&format!(
            "warning: {source}: left out of the default choice: {left}\n"
        ));
    }
    crate::render::sink::summary(to_stdout, &summary)
}

/// The CSV: `frequency_hz`, then `psd_<X>` per channel, then `csd_<X>_<Y>_re/_im` for X
/// before Y.
pub fn write_spectra(
    matrix: &miso_spectral::SpectralMatrix,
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

//! `spectral accumulate` and `spectral merge`: Welch sums of many recordings in one state
//! file, and the reading of a state where a recording is expected.
//!
//! Welch sums are additive: a test campaign is one state per file (each file's segments
//! its own, none spanning two files), merged in the order given. `spectral coherence STATE`
//! and `spectral spectra STATE` analyse the merged sums as they would a recording; the
//! options that would change the sums (segment length, window, detrend…) come from the
//! state.

use crate::flags::input::InputOptions;
use crate::flags::welch::WelchOptions;
use crate::render::output::write_atomically;
use anyhow::{bail, Context, Result};
use clap::Args;
use miso_spectral::state_file::StateFile;
use miso_spectral::WelchAccumulator;
use std::path::{Path, PathBuf};

/// Options of `spectral accumulate`.
#[derive(Args, Debug)]
#[command(after_help = "\
Each file is streamed through the Welch estimator on its own (its segments never span two \
files) and the sums are merged in the order given; every file must have the chosen columns \
under the same names and, to 1e-9 relative, the same sampling rate. The state (-o) holds the \
sums, the column names and the file names; `spectral coherence STATE` and `spectral spectra \
STATE` analyse it as a recording, and `spectral merge` joins states.")]
pub struct AccumulateArgs {
    /// Recordings (any format `spectral coherence` reads).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,

    /// Columns to keep (names or 1-based indices) [default: every column but the time
    /// column].
    #[arg(long, value_delimiter = ',', value_name = "A,B,...")]
    pub columns: Option<Vec<String>>,

    /// Welch options.
    #[command(flatten)]
    pub welch: WelchOptions,

    /// Input format options.
    #[command(flatten)]
    pub input: InputOptions,

    /// The state file to write.
    #[arg(short = 'o', long = "output-file", value_name = "STATE")]
    pub output_file: PathBuf,
}

/// Options of `spectral merge`.
#[derive(Args, Debug)]
pub struct MergeArgs {
    /// State files (from `spectral accumulate` or `spectral merge`), merged in this order.
    #[arg(required = true)]
    pub states: Vec<PathBuf>,

    /// The merged state file to write.
    #[arg(short = 'o', long = "output-file", value_name = "STATE")]
    pub output_file: PathBuf,
}

/// Run `spectral accumulate`.
pub fn accumulate(args: AccumulateArgs) -> Result<()> {
    check_outputs(&args.files, &args.output_file)?;
    let mut merged: Option<(WelchAccumulator, Vec<String>)> = None;
    let mut renamed = Vec::new();
    let mut last = None;
    let mut left_out = String::new();
    for file in &args.files {
        let choice = miso_pipeline::request::Choice::Spectra {
            columns: args.columns.clone(),
        };
        let request = crate::flags::request::request(file, &args.input, &args.welch, choice)?;
        let estimate = request
            .estimate()
            .map_err(crate::render::errors::request_error)?;
        renamed.extend(estimate.renamed.iter().cloned());
        last = Some(request.clone());
        let header = &estimate.record;
        if let Some(left) = estimate.default.as_ref().and_then(|d| d.left_out_text()) {
            left_out.push_str(&format!(
                "warning: {}: left out of the default choice: {left}\n",
                header.source
            ));
        }
        if estimate.channels.iter().copied().ne(0..header.names.len()) {
            bail!(
                "{}: a state's channels cannot be chosen when it is accumulated: join states with spectral merge",
                header.source
            );
        }
        let names = header.names.clone();
        merged = Some(match merged {
            None => (estimate.accumulator, names),
            Some((mut accumulator, first)) => {
                if names != first {
                    bail!(
                        "{}: columns {} differ from the first file's {}: {}",
                        header.source,
                        names.join(", "),
                        first.join(", "),
                        mapping_advice(&names, &first, args.columns.is_some())
                    );
                }
                accumulator
                    .merge(estimate.accumulator)
                    .with_context(|| format!("{}", header.source))?;
                (accumulator, first)
            }
        });
    }
    let (accumulator, names) = merged.expect("clap requires one file at least");
    if let Some(request) = &last {
        crate::flags::request::check_renamed(request, &renamed, &"the files")?;
    }
    let file = StateFile {
        names,
        records: args.files.iter().map(|f| f.display().to_string()).collect(),
        state: accumulator.state(),
    };
    write_state(&args.output_file, &file)?;
    let summary = format!(
        "{}: {} files, {} channels, {} segments of {} samples, fs {} Hz\n{left_out}",
        args.output_file.display(),
        file.records.len(),
        file.names.len(),
        file.state.segments(),
        accumulator.settings().nperseg,
        file.state.fs()
    );
    crate::render::sink::summary(
        crate::render::output::is_stdout(&args.output_file),
        &summary,
    )
}

/// What differs between a file's channel names `names` and the first file's `first`, and
/// how to map them (`columns`: whether `--columns` chose them).
fn mapping_advice(names: &[String], first: &[String], columns: bool) -> String {
    if names.len() == first.len() {
        let pairs: Vec<String> = names
            .iter()
            .zip(first)
            .filter(|(here, there)| here != there)
            .map(|(here, there)| format!("{here}={there}"))
            .collect();
        let what: Vec<String> = names
            .iter()
            .zip(first)
            .filter(|(here, there)| here != there)
            .map(|(here, there)| format!("'{here}' here is '{there}' there"))
            .collect();
        return format!(
            "{}; map them with --rename {}",
            what.join(", "),
            pairs.join(",")
        );
    }
    let missing: Vec<&str> = first
        .iter()
        .filter(|n| !names.contains(n))
        .map(String::as_str)
        .collect();
    let extra: Vec<&str> = names
        .iter()
        .filter(|n| !first.contains(n))
        .map(String::as_str)
        .collect();
    let mut what = Vec::new();
    if !missing.is_empty() {
        what.push(format!("no {} here", missing.join(", ")));
    }
    if !extra.is_empty() {
        what.push(format!("{} not in the first file", extra.join(", ")));
    }
    if what.is_empty() {
        what.push("the same channels in another order".to_string());
    }
    let fix = if columns {
        "--columns names each file's channels as that file does: map other names with --rename OLD=NEW"
    } else {
        "choose the common channels with --columns, and map other names with --rename OLD=NEW"
    };
    format!("{}; {fix}", what.join(", "))
}

/// Run `spectral merge`.
pub fn merge(args: MergeArgs) -> Result<()> {
    check_outputs(&args.states, &args.output_file)?;
    let mut merged: Option<(WelchAccumulator, StateFile)> = None;
    for path in &args.states {
        let file = read_state(path)?.with_context(|| {
            format!(
                "{}: not a state file of spectral accumulate",
                path.display()
            )
        })?;
        let accumulator = file
            .state
            .clone()
            .into_accumulator()
            .with_context(|| format!("{}", path.display()))?;
        merged = Some(match merged {
            None => (accumulator, file),
            Some((mut total, mut first)) => {
                if file.names != first.names {
                    bail!(
                        "{}: channels {} differ from the first state's {}",
                        path.display(),
                        file.names.join(", "),
                        first.names.join(", ")
                    );
                }
                total
                    .merge(accumulator)
                    .with_context(|| format!("{}", path.display()))?;
                first.records.extend(file.records);
                (total, first)
            }
        });
    }
    let (total, mut file) = merged.expect("clap requires one state at least");
    file.state = total.state();
    write_state(&args.output_file, &file)?;
    let summary = format!(
        "{}: {} records, {} channels, {} segments\n",
        args.output_file.display(),
        file.records.len(),
        file.names.len(),
        file.state.segments()
    );
    crate::render::sink::summary(
        crate::render::output::is_stdout(&args.output_file),
        &summary,
    )
}

/// Refuse an output that is one of the inputs, before any work.
fn check_outputs(inputs: &[PathBuf], output: &Path) -> Result<()> {
    crate::render::output::check_output_path(output)?;
    let inputs: Vec<(&str, &Path)> = inputs.iter().map(|p| ("input", p.as_path())).collect();
    crate::render::output::check_distinct(&inputs, &[("-o", output)])
}

fn write_state(path: &Path, file: &StateFile) -> Result<()> {
    let bytes = file.to_bytes();
    write_atomically(path, |out| {
        out.write_all(&bytes)
            .with_context(|| format!("{}: cannot write", path.display()))
    })
}

/// The state in `path`, if the file is one (it starts with the state signature); `None` for
/// anything else (a recording), and for standard input.
pub fn read_state(path: &Path) -> Result<Option<StateFile>> {
    miso_pipeline::request::read_state(path).map_err(crate::render::errors::request_error)
}

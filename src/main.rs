//! `spectral`: the miso command-line tool.
//!
//! Subcommands join the `spectral` library (Welch spectra, conditioning, statistics) and the
//! `sim` library (the FAP 1314 powertrain-mount model) to files. Every user-facing failure is a
//! single line on stderr and exit status 2. A reader of stdout that goes away early
//! (`spectral simulate -o - | head`) ends the program quietly with status 0.

use clap::{CommandFactory, Parser, Subcommand};
use std::io::Write;

// The floor plan: `flags` turns the command line into typed options (shared by several
// subcommands), `commands` holds one module per subcommand, `render` writes what an analysis
// gives (CSV, JSON, summaries, SVG plots) and owns the atomic output files.
mod commands;
mod flags;
mod render;

use commands::{
    bench, coherence, docs, frf, info, orders, reproduce, rpm_map, simulate, spectra, state,
};
use render::sink;

/// Which of several correlated excitations drives a response, and at which frequency.
#[derive(Parser, Debug)]
#[command(name = "spectral", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Ordinary, partial and multiple coherence of an output with ordered inputs (MISO).
    Coherence(Box<coherence::CoherenceArgs>),
    /// Frequency response functions H1, H2 or Hv of inputs to outputs, with random errors (CSV
    /// or UFF 58).
    Frf(Box<frf::FrfArgs>),
    /// The MISO analysis per rpm bin of a run-up: coherences against rpm and frequency.
    RpmMap(Box<rpm_map::RpmMapArgs>),
    /// Computed order tracking of a run-up: order cuts and order spectra per rpm bin.
    Orders(Box<orders::OrdersArgs>),
    /// Simulate the FAP 1314 powertrain on four mounts and write its excitations and heat flux.
    Simulate(simulate::SimulateArgs),
    /// Welch auto and cross spectra of chosen columns (scipy.signal.welch / csd), as CSV.
    Spectra(Box<spectra::SpectraArgs>),
    /// Welch sums of many recordings (each file's segments separate) in one state file.
    Accumulate(Box<state::AccumulateArgs>),
    /// Merge state files of `spectral accumulate` in the order given.
    Merge(state::MergeArgs),
    /// What a recording holds: channels with group, unit, rate, samples and type; metadata.
    Info(info::InfoArgs),
    /// The paper's study in one command: both mount types, Tables 5-7, Fig. 5, 6, 9, report.md.
    Reproduce(Box<reproduce::ReproduceArgs>),
    /// How fast this machine runs each stage: FFT GFLOP/s, Welch segments and products,
    /// conditioning per bin.
    Bench(bench::BenchArgs),
    /// Shell completions (bash, zsh, fish, powershell, elvish), to stdout.
    Completions(docs::CompletionsArgs),
    /// The manual page (roff) of spectral or of one subcommand, to stdout.
    Man(docs::ManArgs),
    /// The Markdown of docs/cli.md (every subcommand's --help), to stdout.
    #[command(hide = true)]
    HelpMarkdown,
}

fn main() {
    // Large CSV files are read through a memory mapping (`InputOptions::open_options`).
    miso_records::exit_on_sigbus(
        "error: an input file changed while it was read (it was truncated by another process)\n",
    );
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(err) if !err.use_stderr() => {
            // --help and --version.
            let _ = err.print();
            std::process::exit(0);
        }
        Err(err) => {
            // A usage error: its first line, then exit status 2.
            let rendered = err.render().to_string();
            let first = rendered
                .lines()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("error");
            let first = first.trim_start_matches("error: ");
            fail(&format!("{first} (see --help)"));
        }
    };
    let result = match cli.command {
        Command::Coherence(args) => coherence::run(*args),
        Command::Frf(args) => frf::run(*args),
        Command::RpmMap(args) => rpm_map::run(*args),
        Command::Orders(args) => orders::run(*args),
        Command::Simulate(args) => simulate::run(args),
        Command::Spectra(args) => spectra::run(*args),
        Command::Reproduce(args) => reproduce::run(*args),
        Command::Info(args) => info::run(args),
        Command::Accumulate(args) => state::accumulate(*args),
        Command::Merge(args) => state::merge(args),
        Command::Bench(args) => bench::run(args),
        Command::Completions(args) => docs::completions(args, Cli::command()),
        Command::Man(args) => docs::man(args, Cli::command()),
        Command::HelpMarkdown => docs::help_markdown(Cli::command()),
    };
    if let Err(err) = result {
        if sink::is_closed_stream(&err) {
            // The reader of stdout (or stderr) is gone, as with `| head`: nothing to report.
            std::process::exit(0);
        }
        fail(&render::errors::message(&err));
    }
}

/// The pipeline's error as the binary's: a reader's error stays one (so that a truncation
/// gets its hint), the others keep their message.
fn pipeline_error(error: miso_pipeline::PipelineError) -> anyhow::Error {
    match error {
        miso_pipeline::PipelineError::Read(read) => read.into(),
        other => other.into(),
    }
}

/// A run-up's error as the command line words it: the reader's and the request's errors as
/// everywhere, a speed's or an analysis's under the file (and the speed channel) it is about.
fn runup_error(error: miso_pipeline::runup::RunupError) -> anyhow::Error {
    use miso_pipeline::runup::RunupError;
    match error {
        RunupError::Request(error) => crate::render::errors::request_error(error),
        RunupError::Pipeline(error) => pipeline_error(error),
        RunupError::Speed { file, speed, error } => {
            anyhow::Error::new(error).context(format!("{file}: {speed}"))
        }
        RunupError::Order { file, error } => anyhow::Error::new(error).context(file),
        RunupError::Bins(error) => anyhow::Error::new(error),
    }
}

/// Report `message` as the one line of a failure and exit with status 2. A closed or full
/// stderr loses the message, not the status.
fn fail(message: &str) -> ! {
    let _ = writeln!(std::io::stderr().lock(), "spectral: error: {message}");
    std::process::exit(2);
}

//! `spectral reproduce`: the paper's whole study in one command.
//!
//! Simulates the FAP 1314 powertrain on classic and on hydraulic mounts (built-in
//! `data/fap1314.toml`, read as in `docs/model.md`), compares the heat with the paper's Table 5,
//! runs the MISO analysis of the heat flux on the four excitations in the paper's order
//! (Tables 6 and 7) and the same analysis of two linear responses (deformation and force of
//! mount 1), then the heat flux on nonlinear functions of the frame velocity (its squares and
//! the cube at the mounts, from forward differences; again with central differences) with the
//! inertial force and the torque, whose coherent output spectra say which excitation supplies
//! how much of the heat, and writes the CSVs, the figures (Fig. 5, 6, 9 and the coherent
//! output spectra) and a `report.md` into one directory.
//!
//! Memory stays small whatever the run's length: the samples stream from the simulator into
//! two Welch accumulators (one segment per channel pending; the derived channels one sample
//! late, as they need the next sample) and into plot envelopes (a few thousand points);
//! nothing holds the time series.
//!
//! The study's files, each on one subject: [`paper`] the published values, [`channels`] what
//! is analysed, [`simulation`] the runs, [`tables`] Tables 5-7, [`sources`] the nonlinear
//! analysis, [`figures`] the SVGs, [`report`] `report.md` (a list of sections),
//! [`summary`] stdout, [`text`] how numbers are written; this file reads the options and
//! runs them in order.

mod channels;
mod figures;
mod paper;
mod report;
mod runup;
mod simulation;
mod sources;
mod summary;
mod tables;
mod text;

use crate::render::analysis::Analysis;
use crate::render::output::write_atomically;
use anyhow::{anyhow, bail, Context, Result};
use channels::{CHANNELS, LETTERS, RESPONSES};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use miso_sim::{mount_mask, MountKind, Params, Summary};
use miso_spectral::{Welch, WelchConfig};
use simulation::Run;
use sources::Sources;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tables::{Case, Table5Row};

/// Options of `spectral reproduce`.
#[derive(Args, Debug)]
#[command(after_help = "\
Runs the paper's study on the built-in parameters (data/fap1314.toml) and writes into DIR:
  report.md                       what was run, Tables 5-7 side by side with the paper, verdicts
  table5.csv                      heat amount and effective heat flux, paper and ours
  partial_coherence_tables.csv    Tables 6/7 form for every analysis (min/max, n_d, significance)
  coherence_<mounts>_<output>.csv per-bin MISO results (same columns as `spectral coherence -o`)
  heat_<mounts>_envelope.csv      heat flux min/max and heat amount per plotted time block
  sources_heat_flux_<mounts>.csv  heat flux on the frame-velocity terms, D, E: coherent output
                                  spectra, noise, multiple coherence (forward and central diff.)
  sources_heat_flux_shares.csv    their band-integrated shares of the heat-flux power
  fig5_heat_amount.svg, fig6_heat_flux_<mounts>.svg, fig9_coherence_<mounts>_<output>.svg,
  sources_heat_flux_<mounts>.svg
  runup_map.csv, runup_order2.csv  the 800 -> 2400 rpm run-up: rpm map of mount 1's deformation
                                  on the four excitations, second-order cut of the inertial
                                  force and each excitation's share at the second order
  runup_deformation.svg, runup_rpm_map.svg, runup_order2.svg, runup_order2_shares.svg
Takes a few seconds in a release build (two runs of 524288 RK4 steps).")]
pub struct ReproduceArgs {
    /// Directory for the report, CSVs and figures (created if missing; an existing one that
    /// holds only these files is replaced whole, one holding anything else is refused).
    #[arg(long, default_value = "reproduce-out", value_name = "DIR")]
    pub out: PathBuf,

    /// No progress bar on stderr.
    #[arg(long)]
    pub quiet: bool,

    /// Seed of the random excitations.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub seed: u64,

    /// Number of RK4 steps per run [default: simulation.steps of the parameters, 524288 =
    /// 52.43 s]; shorter runs are for quick checks (the paper's 52 s values need the default).
    #[arg(long, value_name = "N")]
    pub steps: Option<u64>,

    /// Welch segment length in samples (Hann, 50 % overlap, constant detrend).
    #[arg(long, default_value_t = 4096, value_name = "N")]
    pub nperseg: usize,

    /// Confidence level; 1 − level is the significance α of the coherence tests.
    #[arg(long, default_value_t = 0.95, value_name = "P")]
    pub level: f64,

    /// Parameter file (TOML, every key of data/fap1314.toml) [default: the built-in copy].
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
}

/// The parameters of a run of the study, read and checked before anything is simulated.
struct Setup {
    params: Params,
    /// Where the parameters came from, as the report names it.
    params_source: String,
    steps: u64,
    welch: Welch,
    /// The two runs: name and which mounts are hydraulic.
    kinds: [(&'static str, [MountKind; 4]); 2],
}

/// Everything the study computes, before any file is written.
struct Study {
    runs: Vec<Run>,
    /// The sensitivity run with hydraulic damping on mounts 1 and 2 only.
    two_mounts: Summary,
    cases: Vec<Case>,
    /// The analyses that `cases` summarise, in the same order.
    analyses: Vec<Analysis>,
    sources: Vec<Sources>,
    /// Definitions of the nonlinear inputs, as `spectral coherence --derive` writes them.
    definitions: [String; 5],
    table5: Vec<Table5Row>,
    /// The 800 → 2400 rpm run-up.
    runup: runup::RunUpStudy,
    /// Time taken by the simulations and the analyses.
    elapsed: Duration,
}

/// Run `spectral reproduce`.
pub fn run(args: ReproduceArgs) -> Result<()> {
    let started = Instant::now();
    let setup = setup(&args)?;
    let progress = progress_bar(args.quiet, setup.steps)?;
    let study = study(&args, &setup, &progress, started)?;
    // Everything is computed: write the files, into a directory that takes --out's place
    // once they are all written.
    crate::render::output::write_directory(&args.out, |out| {
        write_outputs(out, &args, &setup, &study)
    })?;
    let summary = format!(
        "{}wrote {} ({:.1} s)\n",
        summary::terminal_summary(&study.table5, &study.runs, &study.cases, &study.sources),
        args.out.join("report.md").display(),
        started.elapsed().as_secs_f64()
    );
    crate::render::sink::summary(false, &summary)
}

/// Check the options, read the parameters and check that `--out` can take the files.
fn setup(args: &ReproduceArgs) -> Result<Setup> {
    if !(args.level > 0.0 && args.level < 1.0) {
        bail!("--level must be between 0 and 1, got {}", args.level);
    }
    let (params, params_source) = match &args.params {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("{}: cannot read parameter file", path.display()))?;
            let params =
                Params::from_toml_str(&text).map_err(|err| anyhow!("{}: {err}", path.display()))?;
            (params, path.display().to_string())
        }
        None => (
            Params::fap1314(),
            "data/fap1314.toml (built in)".to_string(),
        ),
    };
    let steps = args.steps.unwrap_or(params.simulation.steps);
    let dt = params.simulation.dt_s;
    let fs = 1.0 / dt;
    let welch = WelchConfig::new(fs, args.nperseg)
        .build()
        .context("invalid spectral parameters")?;
    let samples = usize::try_from(steps).unwrap_or(usize::MAX);
    welch
        .settings()
        .check_length(samples, LETTERS.len())
        .with_context(|| format!("--steps {steps} with --nperseg {}", args.nperseg))?;
    let names = output_names();
    crate::render::output::check_directory_target(&args.out, &names)?;
    let outputs: Vec<PathBuf> = names.iter().map(|name| args.out.join(name)).collect();
    let outputs: Vec<_> = outputs.iter().map(|p| ("--out", p.as_path())).collect();
    let inputs: Vec<_> = args
        .params
        .iter()
        .map(|p| ("--params", p.as_path()))
        .collect();
    crate::render::output::check_distinct(&inputs, &outputs)?;

    let hydraulic = mount_mask(
        &params.simulation.hydraulic_mounts,
        "simulation.hydraulic_mounts",
    )
    .map_err(|err| anyhow!("{params_source}: {err}"))?;
    let kinds = [
        ("classic", [MountKind::Classic; 4]),
        ("hydraulic", hydraulic),
    ];
    Ok(Setup {
        params,
        params_source,
        steps,
        welch,
        kinds,
    })
}

/// The progress bar on stderr: hidden with `--quiet` or when stderr is not a terminal.
fn progress_bar(quiet: bool, steps: u64) -> Result<ProgressBar> {
    if quiet || !std::io::stderr().is_terminal() {
        return Ok(ProgressBar::hidden());
    }
    let bar = ProgressBar::new(3 * steps);
    bar.set_style(
        ProgressStyle::with_template("{msg:>18} [{bar:32}] {percent:>3}% {elapsed} (eta {eta})")
            .map_err(|e| anyhow!("progress bar: {e}"))?
            .progress_chars("=> "),
    );
    Ok(bar)
}

/// Simulate the runs and analyse them.
fn study(
    args: &ReproduceArgs,
    setup: &Setup,
    progress: &ProgressBar,
    started: Instant,
) -> Result<Study> {
    let params = &setup.params;
    let mut runs = Vec::new();
    for (name, mounts) in setup.kinds {
        progress.set_message(format!("simulating {name}"));
        let run = simulation::simulate(
            params,
            name,
            mounts,
            args.seed,
            setup.steps,
            &setup.welch,
            progress,
        )?;
        runs.push(run);
    }
    // Sensitivity: hydraulic damping on one mount per side only (docs/model.md).
    progress.set_message("two-mount variant");
    let two_mounts = simulation::two_mounts(params, args.seed, setup.steps, progress)?;
    progress.set_message("spectral analysis");

    let (cases, analyses) = tables::analyse_responses(&runs, args.level)?;
    let sources = runs
        .iter()
        .enumerate()
        .map(|(r, run)| sources::analyse_sources(r, run))
        .collect::<Result<Vec<_>>>()?;
    let definitions = channels::nonlinear_definitions(&params.mounts.b_m);
    progress.set_message("run-up");
    let runup = runup::run_up(
        params,
        args.seed,
        runup::steps(params, setup.steps),
        &setup.welch,
    )?;
    progress.finish_and_clear();
    let elapsed = started.elapsed();
    let table5 = tables::table5_rows(&runs, &two_mounts, params);
    Ok(Study {
        runs,
        two_mounts,
        cases,
        analyses,
        sources,
        definitions,
        table5,
        runup,
        elapsed,
    })
}

/// Write every file of the study into `out` (the directory that takes `--out`'s place).
fn write_outputs(out: &Path, args: &ReproduceArgs, setup: &Setup, study: &Study) -> Result<()> {
    let runs = &study.runs;
    write_atomically(&out.join("table5.csv"), |w| {
        tables::write_table5_csv(&study.table5, w)
    })?;
    write_atomically(&out.join("partial_coherence_tables.csv"), |w| {
        tables::write_tables_csv(runs, &study.cases, w)
    })?;
    for (case, analysis) in study.cases.iter().zip(&study.analyses) {
        let path = out.join(format!("coherence_{}.csv", case.file_stem));
        let reliability = miso_spectral::stats::Reliability::compute(
            &analysis.miso,
            analysis.matrix.settings(),
            args.level,
        )?;
        write_atomically(&path, |w| {
            crate::render::report::write_csv(analysis, &reliability, w)
        })?;
        figures::coherence_figure(out, &runs[case.run], case, analysis, args.level)?;
    }
    for run in runs {
        write_atomically(&out.join(format!("heat_{}_envelope.csv", run.name)), |w| {
            figures::write_envelope_csv(run, w)
        })?;
        figures::heat_flux_figure(&out.join(format!("fig6_heat_flux_{}.svg", run.name)), run)?;
    }
    figures::heat_amount_figure(&out.join("fig5_heat_amount.svg"), runs)?;
    for source in &study.sources {
        let run = &runs[source.run];
        write_atomically(
            &out.join(format!("sources_heat_flux_{}.csv", run.name)),
            |w| sources::write_sources_csv(source, w),
        )?;
        figures::sources_figure(
            &out.join(format!("sources_heat_flux_{}.svg", run.name)),
            run,
            source,
        )?;
    }
    write_atomically(&out.join("sources_heat_flux_shares.csv"), |w| {
        sources::write_shares_csv(runs, &study.sources, &study.definitions, w)
    })?;
    runup::write_files(out, &study.runup)?;
    let report = report::report_markdown(&report::ReportInputs {
        args,
        params: &setup.params,
        params_source: &setup.params_source,
        steps: setup.steps,
        runs,
        two_mounts: &study.two_mounts,
        table5: &study.table5,
        cases: &study.cases,
        sources: &study.sources,
        definitions: &study.definitions,
        runup: &study.runup,
        elapsed: study.elapsed,
    });
    write_atomically(&out.join("report.md"), |w| {
        w.write_all(report.as_bytes())?;
        Ok(())
    })
}

/// The names of the files written into `--out`: a directory holding only these can be
/// replaced by a new run.
fn output_names() -> Vec<String> {
    let mut names: Vec<String> = ["table5.csv", "partial_coherence_tables.csv", "report.md"]
        .map(String::from)
        .into();
    names.push("fig5_heat_amount.svg".to_string());
    names.push("sources_heat_flux_shares.csv".to_string());
    names.extend(runup::FILES.map(String::from));
    for run in ["classic", "hydraulic"] {
        for &(output, _) in &RESPONSES {
            let stem = format!("{run}_{}", CHANNELS[output]);
            names.push(format!("coherence_{stem}.csv"));
            names.push(format!("fig9_coherence_{stem}.svg"));
        }
        names.push(format!("heat_{run}_envelope.csv"));
        names.push(format!("fig6_heat_flux_{run}.svg"));
        names.push(format!("sources_heat_flux_{run}.csv"));
        names.push(format!("sources_heat_flux_{run}.svg"));
    }
    names
}

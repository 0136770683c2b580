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

use crate::render::analysis::Analysis;
use crate::render::output::{push_float, write_atomically};
use crate::render::plot::{self, colour, CoherenceOptions, Envelope, Panel, Series};
use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use miso_sim::{channels, mount_mask, MountKind, Options, Params, Sample, Simulation, Summary};
use miso_spectral::stats::{coherence_significance, Reliability};
use miso_spectral::{Miso, SpectralMatrix, WelchConfig};
use std::fmt::Write as _;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// The paper's Table 5 and the energies quoted with Fig. 5.
mod paper {
    /// Classic mounts, heat amount at 52 s, J (text with Fig. 5).
    pub const CLASSIC_ENERGY_J: f64 = 4.85e8;
    /// Hydraulic mounts, heat amount at 52 s, J.
    pub const HYDRAULIC_ENERGY_J: f64 = 2.37e10;
    /// Classic mounts, "effective value of heat flux", W (Table 5).
    pub const CLASSIC_EFFECTIVE_W: f64 = 8.261e6;
    /// Hydraulic mounts, "effective value of heat flux", W (Table 5).
    pub const HYDRAULIC_EFFECTIVE_W: f64 = 3.639e8;
    /// Table 6 (mechanical mounts): min and max partial coherence of B, C, D, E.
    pub const TABLE6: [(f64, f64); 4] =
        [(0.308, 0.843), (0.230, 0.869), (0.661, 1.0), (0.541, 0.956)];
    /// Table 7 (hydraulic mounts).
    pub const TABLE7: [(f64, f64); 4] =
        [(0.252, 0.741), (0.216, 0.897), (0.721, 1.0), (0.600, 0.839)];
}

/// The paper's letters of the four inputs (Fig. 9, Tables 6 and 7), in its order.
const LETTERS: [&str; 4] = ["B", "C", "D", "E"];

/// Channels streamed into the spectral estimate: the four inputs, then the responses.
const CHANNELS: [&str; 7] = [
    channels::FRAME_Z,
    channels::FRAME_ROLL,
    channels::INERTIAL_FORCE,
    channels::ENGINE_TORQUE,
    channels::HEAT_FLUX,
    channels::MOUNT_DEFORMATION[0],
    channels::MOUNT_FORCE[0],
];

/// The responses analysed, as channel index and a description.
const RESPONSES: [(usize, &str); 3] = [
    (4, "heat flux P = Σ F_i·Δ'_i (eq. 12), the paper's output"),
    (5, "deformation Δ_1 of mount 1 (eq. 6), a linear response"),
    (6, "force F_1 of mount 1 (eq. 4 + 5), nearly linear"),
];

/// Channels of the nonlinear analysis of the heat flux, streamed into a second spectral
/// estimate: the frame-velocity terms from forward differences (the conditioning order of
/// that analysis: nonlinear terms first), the inertial force and torque, the heat flux, then
/// the same frame-velocity terms from central differences.
///
/// With `u_z = diff(frame_z_m)`, `u_φ = diff(frame_roll_rad)` (forward differences, the
/// frame velocity of each step) and `b_i` the mounts' lever arms: `u_z²`, `u_φ²` and
/// `Σ_i |u_z − b_i·u_φ|³`, the cube of the frame's velocity at each mount.
const NONLINEAR_CHANNELS: [&str; 9] = [
    "frame_z_rate_sq",
    "frame_roll_rate_sq",
    "frame_rate_cube_sum",
    channels::INERTIAL_FORCE,
    channels::ENGINE_TORQUE,
    channels::HEAT_FLUX,
    "frame_z_rate_sq_central",
    "frame_roll_rate_sq_central",
    "frame_rate_cube_sum_central",
];

/// The nonlinear analysis's inputs (forward differences) in conditioning order, its output,
/// and the inputs with central differences.
const NONLINEAR_INPUTS: [usize; 5] = [0, 1, 2, 3, 4];
const NONLINEAR_OUTPUT: usize = 5;
const NONLINEAR_CENTRAL_INPUTS: [usize; 5] = [6, 7, 8, 3, 4];

/// Definitions of the nonlinear inputs, as `spectral coherence --derive` writes them (the
/// cube with the lever arms of the run's parameters).
fn nonlinear_definitions(b: &[f64; 4]) -> [String; 5] {
    let (z, roll) = (channels::FRAME_Z, channels::FRAME_ROLL);
    let cube = b
        .iter()
        .map(|b| {
            if *b < 0.0 {
                format!("abs(diff({z}) + {}*diff({roll}))^3", -b)
            } else {
                format!("abs(diff({z}) - {b}*diff({roll}))^3")
            }
        })
        .collect::<Vec<_>>()
        .join(" + ");
    [
        format!("diff({z})^2"),
        format!("diff({roll})^2"),
        cube,
        channels::INERTIAL_FORCE.to_string(),
        channels::ENGINE_TORQUE.to_string(),
    ]
}

/// Samples per pixel column of the time-series figures: about this many columns.
const ENVELOPE_COLUMNS: usize = 1500;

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

/// One simulated run with its spectral matrix and plot envelopes.
struct Run {
    /// `classic` or `hydraulic`.
    name: &'static str,
    /// Which mounts were hydraulic.
    mounts: [MountKind; 4],
    summary: Summary,
    /// A(52 s), when the run is at least 52 s long.
    energy_at_52_s: Option<f64>,
    matrix: Arc<SpectralMatrix>,
    /// Spectral matrix of [`NONLINEAR_CHANNELS`].
    nonlinear: Arc<SpectralMatrix>,
    heat_flux: Envelope,
    heat_energy: Envelope,
}

/// One row of a Tables 6/7 style table.
struct InputRow {
    letter: &'static str,
    name: &'static str,
    ordinary: (f64, f64),
    partial: (f64, f64),
    /// Frequency of the largest partial coherence, Hz.
    partial_max_hz: f64,
    /// Bins of the band where the partial coherence is defined.
    defined: usize,
    bins: usize,
    /// Per-bin significance level of this partial coherence (at α).
    level: f64,
    /// Level that the largest of `bins` estimates exceeds with probability α when the true
    /// coherence is zero everywhere (Šidák correction over the bins).
    family_level: f64,
    significant: usize,
}

/// One MISO analysis of a run, summarised.
struct Case {
    run: usize,
    /// Significance α of the tests.
    alpha: f64,
    output: usize,
    n_d: f64,
    rows: Vec<InputRow>,
    multiple: (f64, f64),
    multiple_median: f64,
    warnings: Vec<String>,
    file_stem: String,
}

/// Run `spectral reproduce`.
pub fn run(args: ReproduceArgs) -> Result<()> {
    let started = Instant::now();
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
    let kinds: [(&'static str, [MountKind; 4]); 2] = [
        ("classic", [MountKind::Classic; 4]),
        ("hydraulic", hydraulic),
    ];

    let progress = if args.quiet || !std::io::stderr().is_terminal() {
        ProgressBar::hidden()
    } else {
        let bar = ProgressBar::new(3 * steps);
        bar.set_style(
            ProgressStyle::with_template(
                "{msg:>18} [{bar:32}] {percent:>3}% {elapsed} (eta {eta})",
            )
            .map_err(|e| anyhow!("progress bar: {e}"))?
            .progress_chars("=> "),
        );
        bar
    };

    let mut runs = Vec::new();
    for (name, mounts) in kinds {
        progress.set_message(format!("simulating {name}"));
        let run = simulate(&params, name, mounts, args.seed, steps, &welch, &progress)?;
        runs.push(run);
    }
    // Sensitivity: hydraulic damping on one mount per side only (docs/model.md).
    progress.set_message("two-mount variant");
    let two_mounts = {
        let mut options = Options::new(&params, MountKind::Classic);
        options.mounts = mount_mask(&[1, 2], "two-mount variant")?;
        options.seed = args.seed;
        options.steps = steps;
        let simulation = Simulation::new(&params, options)?;
        let tick = 1 << 14;
        let summary = simulation.run(|sample: &Sample| {
            if sample.step % tick == tick - 1 {
                progress.inc(tick);
            }
            Ok::<(), std::convert::Infallible>(())
        });
        match summary {
            Ok(summary) => summary,
            Err(never) => match never {},
        }
    };
    progress.set_message("spectral analysis");

    let mut cases = Vec::new();
    let mut analyses = Vec::new();
    for (r, run) in runs.iter().enumerate() {
        for &(output, _) in &RESPONSES {
            let miso = Miso::analyse(&run.matrix, &[0, 1, 2, 3], output)
                .with_context(|| format!("{} run", run.name))?;
            let analysis = Analysis {
                input_names: CHANNELS[..4].iter().map(|s| s.to_string()).collect(),
                output_name: CHANNELS[output].to_string(),
                matrix: Arc::clone(&run.matrix),
                miso,
                record_warnings: Vec::new(),
                input_channels: (0..4).collect(),
                auto_order: false,
                order_ranges: None,
                principal: None,
                derived: Vec::new(),
            };
            let case = summarise(r, output, run, &analysis, args.level)?;
            cases.push(case);
            analyses.push(analysis);
        }
    }
    let sources = runs
        .iter()
        .enumerate()
        .map(|(r, run)| analyse_sources(r, run))
        .collect::<Result<Vec<_>>>()?;
    let definitions = nonlinear_definitions(&params.mounts.b_m);
    progress.finish_and_clear();
    let elapsed_analysis = started.elapsed();

    // Everything is computed: write the files, into a directory that takes --out's place
    // once they are all written.
    let table5 = table5_rows(&runs, &two_mounts, &params);
    crate::render::output::write_directory(&args.out, |out| {
        write_atomically(&out.join("table5.csv"), |w| write_table5_csv(&table5, w))?;
        write_atomically(&out.join("partial_coherence_tables.csv"), |w| {
            write_tables_csv(&runs, &cases, w)
        })?;
        for (case, analysis) in cases.iter().zip(&analyses) {
            let path = out.join(format!("coherence_{}.csv", case.file_stem));
            let reliability = miso_spectral::stats::Reliability::compute(
                &analysis.miso,
                analysis.matrix.settings(),
                args.level,
            )?;
            write_atomically(&path, |w| {
                crate::render::report::write_csv(analysis, &reliability, w)
            })?;
            let run = &runs[case.run];
            let level = case.rows.first().map(|r| r.level).unwrap_or(f64::NAN);
            plot::coherence_plot_with(
                &out.join(format!("fig9_coherence_{}.svg", case.file_stem)),
                analysis,
                &CoherenceOptions {
                    log_frequency: true,
                    title: Some(format!("{} mounts, {}", run.name, CHANNELS[case.output])),
                    significance: level.is_finite().then(|| {
                        (
                            level,
                            format!(
                                "{:.0} % significance level (n_d = {:.0})",
                                100.0 * (1.0 - args.level),
                                case.n_d
                            ),
                        )
                    }),
                },
            )?;
        }
        for run in &runs {
            write_atomically(&out.join(format!("heat_{}_envelope.csv", run.name)), |w| {
                write_envelope_csv(run, w)
            })?;
            heat_flux_figure(&out.join(format!("fig6_heat_flux_{}.svg", run.name)), run)?;
        }
        heat_amount_figure(&out.join("fig5_heat_amount.svg"), &runs)?;
        for source in &sources {
            let run = &runs[source.run];
            write_atomically(
                &out.join(format!("sources_heat_flux_{}.csv", run.name)),
                |w| write_sources_csv(source, w),
            )?;
            sources_figure(
                &out.join(format!("sources_heat_flux_{}.svg", run.name)),
                run,
                source,
            )?;
        }
        write_atomically(&out.join("sources_heat_flux_shares.csv"), |w| {
            write_shares_csv(&runs, &sources, &definitions, w)
        })?;
        let report = report_markdown(&ReportInputs {
            args: &args,
            params: &params,
            params_source: &params_source,
            steps,
            runs: &runs,
            two_mounts: &two_mounts,
            table5: &table5,
            cases: &cases,
            sources: &sources,
            definitions: &definitions,
            elapsed: elapsed_analysis,
        });
        write_atomically(&out.join("report.md"), |w| {
            w.write_all(report.as_bytes())?;
            Ok(())
        })
    })?;

    let summary = format!(
        "{}wrote {} ({:.1} s)\n",
        terminal_summary(&table5, &runs, &cases, &sources),
        args.out.join("report.md").display(),
        started.elapsed().as_secs_f64()
    );
    crate::render::sink::summary(false, &summary)
}

/// The names of the files written into `--out`: a directory holding only these can be
/// replaced by a new run.
fn output_names() -> Vec<String> {
    let mut names: Vec<String> = ["table5.csv", "partial_coherence_tables.csv", "report.md"]
        .map(String::from)
        .into();
    names.push("fig5_heat_amount.svg".to_string());
    names.push("sources_heat_flux_shares.csv".to_string());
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

/// Simulate one mount configuration, streaming the samples into the spectral accumulator
/// and the plot envelopes.
fn simulate(
    params: &Params,
    name: &'static str,
    mounts: [MountKind; 4],
    seed: u64,
    steps: u64,
    welch: &miso_spectral::Welch,
    progress: &ProgressBar,
) -> Result<Run> {
    let mut options = Options::new(params, MountKind::Classic);
    options.mounts = mounts;
    options.seed = seed;
    options.steps = steps;
    let dt = options.dt_s;
    let simulation = Simulation::new(params, options).map_err(|err| anyhow!("{name}: {err}"))?;
    let mut accumulator = welch.accumulator(CHANNELS.len())?;
    let mut nonlinear = welch.accumulator(NONLINEAR_CHANNELS.len())?;
    let chunk = 8192usize;
    let mut frames: Vec<f64> = Vec::with_capacity(chunk * CHANNELS.len());
    let mut nonlinear_frames: Vec<f64> = Vec::with_capacity(chunk * NONLINEAR_CHANNELS.len());
    let mut rows = NonlinearRows::new(1.0 / dt, params.mounts.b_m);
    let diverged = |err: miso_spectral::SpectralError| {
        anyhow!("{name} mounts: the simulation diverged ({err}); check the parameters")
    };
    let mut heat_flux = Envelope::new(steps, ENVELOPE_COLUMNS);
    let mut heat_energy = Envelope::new(steps, ENVELOPE_COLUMNS);
    // A(t + dt) is reported with step n; A(52 s) is that of step 52/dt − 1.
    let step_52 = (52.0 / dt).round() as u64;
    let mut energy_at_52_s = None;
    let summary = simulation.run(|s: &Sample| -> Result<()> {
        frames.extend_from_slice(&[
            s.frame_z_m,
            s.frame_roll_rad,
            s.inertial_force_n,
            s.engine_torque_nm,
            s.heat_flux_w,
            s.mount_deformation_m[0],
            s.mount_force_n[0],
        ]);
        rows.push(
            FrameRow {
                frame_z: s.frame_z_m,
                frame_roll: s.frame_roll_rad,
                inertial_force: s.inertial_force_n,
                torque: s.engine_torque_nm,
                heat_flux: s.heat_flux_w,
            },
            &mut nonlinear_frames,
        );
        heat_flux.push(s.time_s, s.heat_flux_w);
        heat_energy.push(s.time_s + dt, s.heat_energy_j);
        if step_52 >= 1 && s.step == step_52 - 1 {
            energy_at_52_s = Some(s.heat_energy_j);
        }
        if frames.len() == frames.capacity() {
            accumulator.push_interleaved(&frames).map_err(diverged)?;
            frames.clear();
            progress.inc(chunk as u64);
        }
        if nonlinear_frames.len() >= chunk * NONLINEAR_CHANNELS.len() {
            nonlinear
                .push_interleaved(&nonlinear_frames)
                .map_err(diverged)?;
            nonlinear_frames.clear();
        }
        Ok(())
    })?;
    accumulator.push_interleaved(&frames).map_err(diverged)?;
    rows.finish(&mut nonlinear_frames);
    nonlinear
        .push_interleaved(&nonlinear_frames)
        .map_err(diverged)?;
    progress.inc((frames.len() / CHANNELS.len()) as u64);
    if !summary.is_finite() {
        bail!("{name} mounts: the simulation diverged (non-finite state); check the parameters");
    }
    heat_flux.finish();
    heat_energy.finish();
    Ok(Run {
        name,
        mounts,
        summary,
        energy_at_52_s,
        matrix: Arc::new(accumulator.finish()?),
        nonlinear: Arc::new(nonlinear.finish()?),
        heat_flux,
        heat_energy,
    })
}

/// The samples of one step that the nonlinear analysis needs.
#[derive(Clone, Copy)]
struct FrameRow {
    frame_z: f64,
    frame_roll: f64,
    inertial_force: f64,
    torque: f64,
    heat_flux: f64,
}

/// Forms the rows of [`NONLINEAR_CHANNELS`] while the samples stream: a row needs the next
/// sample's frame (forward and central differences) and the previous one's (central), so
/// the rows come out one sample late and the last at [`NonlinearRows::finish`].
///
/// The arithmetic is that of `spectral coherence --derive`: `diff(x)` is
/// `(x[k+1] − x[k])·fs` with the last sample repeating the last difference, `gradient(x)`
/// is `(x[k+1] − x[k−1])/(2h)` inside and one-sided `(x[1] − x[0])/h`, `(x[n−1] − x[n−2])/h`
/// at the ends (`h = 1/fs`), `x^2 = x·x` and `abs(x)^3 = (|x|·|x|)·|x|`.
struct NonlinearRows {
    fs: f64,
    h: f64,
    b: [f64; 4],
    /// Samples k − 1 and k (k is the row to be formed next).
    previous: Option<FrameRow>,
    current: Option<FrameRow>,
    /// The last forward differences `(u_z, u_φ)`, repeated by the last row.
    last_forward: (f64, f64),
}

impl NonlinearRows {
    fn new(fs: f64, b: [f64; 4]) -> Self {
        Self {
            fs,
            h: 1.0 / fs,
            b,
            previous: None,
            current: None,
            last_forward: (0.0, 0.0),
        }
    }

    /// Take sample k + 1; append row k (if there is one) to `frames`.
    fn push(&mut self, next: FrameRow, frames: &mut Vec<f64>) {
        if let Some(current) = self.current {
            let forward = (
                (next.frame_z - current.frame_z) * self.fs,
                (next.frame_roll - current.frame_roll) * self.fs,
            );
            let central = match self.previous {
                Some(previous) => (
                    (next.frame_z - previous.frame_z) / (2.0 * self.h),
                    (next.frame_roll - previous.frame_roll) / (2.0 * self.h),
                ),
                None => (
                    (next.frame_z - current.frame_z) / self.h,
                    (next.frame_roll - current.frame_roll) / self.h,
                ),
            };
            self.last_forward = forward;
            self.emit(&current, forward, central, frames);
        }
        self.previous = self.current;
        self.current = Some(next);
    }

    /// Append the last row.
    fn finish(&mut self, frames: &mut Vec<f64>) {
        if let Some(current) = self.current.take() {
            let central = match self.previous {
                Some(previous) => (
                    (current.frame_z - previous.frame_z) / self.h,
                    (current.frame_roll - previous.frame_roll) / self.h,
                ),
                None => (0.0, 0.0),
            };
            let forward = self.last_forward;
            self.emit(&current, forward, central, frames);
        }
    }

    fn emit(
        &self,
        row: &FrameRow,
        forward: (f64, f64),
        central: (f64, f64),
        frames: &mut Vec<f64>,
    ) {
        let terms = |(z_rate, roll_rate): (f64, f64)| {
            let c = self.b.map(|b| {
                let rate = (z_rate - b * roll_rate).abs();
                (rate * rate) * rate
            });
            let cube = ((c[0] + c[1]) + c[2]) + c[3];
            [z_rate * z_rate, roll_rate * roll_rate, cube]
        };
        frames.extend_from_slice(&terms(forward));
        frames.extend_from_slice(&[row.inertial_force, row.torque, row.heat_flux]);
        frames.extend_from_slice(&terms(central));
    }
}

/// Min and max over the finite values of `values` at bins `from..`, and how many are finite.
fn finite_range(values: &[f64], from: usize) -> (f64, f64, usize) {
    let (mut lo, mut hi, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0);
    for &v in &values[from..] {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
            n += 1;
        }
    }
    if n == 0 {
        (f64::NAN, f64::NAN, 0)
    } else {
        (lo, hi, n)
    }
}

/// The Tables 6/7 numbers of one analysis. The band is every bin above 0 Hz.
fn summarise(run: usize, output: usize, r: &Run, analysis: &Analysis, level: f64) -> Result<Case> {
    let miso = &analysis.miso;
    let reliability = Reliability::compute(miso, analysis.matrix.settings(), level)?;
    let alpha = 1.0 - level;
    let n_d = reliability.equivalent_averages;
    let bins = miso.frequencies.len() - 1;
    let band = miso.frequencies[1]..=f64::INFINITY;
    let mut rows = Vec::new();
    for (i, letter) in LETTERS.iter().enumerate() {
        let (o_lo, o_hi, _) = finite_range(&miso.ordinary[i], 1);
        let (p_lo, p_hi, defined) = finite_range(&miso.partial[i], 1);
        let (significant, _) = reliability.significant_bins(miso, i, band.clone());
        rows.push(InputRow {
            letter,
            name: CHANNELS[i],
            ordinary: (o_lo, o_hi),
            partial: (p_lo, p_hi),
            partial_max_hz: miso.partial[i]
                .iter()
                .position(|&v| v == p_hi)
                .map(|k| miso.frequencies[k])
                .unwrap_or(f64::NAN),
            defined,
            bins,
            level: coherence_significance(n_d, i, alpha),
            family_level: coherence_significance(
                n_d,
                i,
                1.0 - (1.0 - alpha).powf(1.0 / defined.max(1) as f64),
            ),
            significant,
        });
    }
    let (m_lo, m_hi, _) = finite_range(&miso.multiple, 1);
    let mut sorted: Vec<f64> = miso.multiple[1..]
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    sorted.sort_by(f64::total_cmp);
    let multiple_median = sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN);
    Ok(Case {
        run,
        alpha,
        output,
        n_d,
        rows,
        multiple: (m_lo, m_hi),
        multiple_median,
        warnings: crate::render::report::warning_lines(analysis),
        file_stem: format!("{}_{}", r.name, CHANNELS[output]),
    })
}

/// The heat flux analysed on the nonlinear frame-velocity inputs of one run.
struct Sources {
    run: usize,
    /// Inputs from forward differences, in the order of [`NONLINEAR_INPUTS`].
    forward: Miso,
    /// The same with central differences ([`NONLINEAR_CENTRAL_INPUTS`]).
    central: Miso,
    /// Per input: its coherent output spectrum integrated over the band, as a fraction of
    /// the output spectrum integrated over the band.
    shares: Vec<f64>,
    /// The noise spectrum's fraction, likewise.
    noise_share: f64,
    /// Min, mean and max of the multiple coherence over the band (forward differences).
    multiple: (f64, f64, f64),
    /// The same with central differences.
    central_multiple: (f64, f64, f64),
    /// The shares of the inputs and of the noise with central differences.
    central_shares: Vec<f64>,
    central_noise_share: f64,
    /// What the two conditionings flagged.
    warnings: Vec<String>,
}

/// Min, mean and max of the finite values of `values` at bins `from..`.
fn band_stats(values: &[f64], from: usize) -> (f64, f64, f64) {
    let (lo, hi, n) = finite_range(values, from);
    let sum: f64 = values[from..].iter().filter(|v| v.is_finite()).sum();
    (lo, if n == 0 { f64::NAN } else { sum / n as f64 }, hi)
}

/// `spectra` integrated over the bins `from..` as fractions of `total` integrated so
/// (equal bin widths: sums).
fn band_shares(spectra: &[Vec<f64>], total: &[f64], from: usize) -> Vec<f64> {
    let total: f64 = total[from..].iter().sum();
    spectra
        .iter()
        .map(|spectrum| spectrum[from..].iter().sum::<f64>() / total)
        .collect()
}

/// The heat flux on the nonlinear inputs: conditioning order [`NONLINEAR_INPUTS`] (the
/// frame-velocity terms first, then the inertial force and the torque), and the same with
/// central differences. The band is every bin above 0 Hz, as for Tables 6 and 7.
fn analyse_sources(r: usize, run: &Run) -> Result<Sources> {
    let forward = Miso::analyse(&run.nonlinear, &NONLINEAR_INPUTS, NONLINEAR_OUTPUT)
        .with_context(|| format!("{} run, nonlinear inputs", run.name))?;
    let central = Miso::analyse(&run.nonlinear, &NONLINEAR_CENTRAL_INPUTS, NONLINEAR_OUTPUT)
        .with_context(|| format!("{} run, nonlinear inputs (central differences)", run.name))?;
    // What the conditioning flagged, in the words of `spectral coherence`.
    let flagged = |miso: Miso, inputs: &[usize]| {
        let analysis = Analysis {
            input_names: inputs
                .iter()
                .map(|&i| NONLINEAR_CHANNELS[i].to_string())
                .collect(),
            output_name: NONLINEAR_CHANNELS[NONLINEAR_OUTPUT].to_string(),
            matrix: Arc::clone(&run.nonlinear),
            miso,
            record_warnings: Vec::new(),
            input_channels: inputs.to_vec(),
            auto_order: false,
            order_ranges: None,
            principal: None,
            derived: Vec::new(),
        };
        let lines = crate::render::report::warning_lines(&analysis);
        (analysis.miso, lines)
    };
    let (forward, mut warnings) = flagged(forward, &NONLINEAR_INPUTS);
    let (central, central_warnings) = flagged(central, &NONLINEAR_CENTRAL_INPUTS);
    warnings.extend(
        central_warnings
            .into_iter()
            .map(|line| format!("{line} (central differences)")),
    );
    let shares = band_shares(&forward.coherent_output_psd, &forward.output_psd, 1);
    let noise_share = band_shares(
        std::slice::from_ref(&forward.noise_psd),
        &forward.output_psd,
        1,
    )[0];
    let central_shares = band_shares(&central.coherent_output_psd, &central.output_psd, 1);
    let central_noise_share = band_shares(
        std::slice::from_ref(&central.noise_psd),
        &central.output_psd,
        1,
    )[0];
    Ok(Sources {
        run: r,
        multiple: band_stats(&forward.multiple, 1),
        central_multiple: band_stats(&central.multiple, 1),
        forward,
        central,
        shares,
        noise_share,
        central_shares,
        central_noise_share,
        warnings,
    })
}

/// Per-bin values of the nonlinear analysis: the output spectrum, each input's coherent
/// output spectrum, the noise spectrum, and the multiple coherence with forward and with
/// central differences.
fn write_sources_csv(sources: &Sources, w: &mut dyn Write) -> Result<()> {
    let miso = &sources.forward;
    let mut header = String::from("frequency_hz,output_psd");
    for &i in &NONLINEAR_INPUTS {
        let _ = write!(header, ",coherent_output_psd_{}", NONLINEAR_CHANNELS[i]);
    }
    header.push_str(",noise_psd,multiple,multiple_central");
    writeln!(w, "{header}")?;
    for k in 0..miso.frequencies.len() {
        let mut line = String::new();
        push_float(&mut line, miso.frequencies[k]);
        for value in std::iter::once(miso.output_psd[k])
            .chain(miso.coherent_output_psd.iter().map(|c| c[k]))
            .chain([
                miso.noise_psd[k],
                miso.multiple[k],
                sources.central.multiple[k],
            ])
        {
            line.push(',');
            push_float(&mut line, value);
        }
        writeln!(w, "{line}")?;
    }
    Ok(())
}

/// The band-integrated shares of every run: one row per input and one for the noise.
fn write_shares_csv(
    runs: &[Run],
    sources: &[Sources],
    definitions: &[String; 5],
    w: &mut dyn Write,
) -> Result<()> {
    writeln!(
        w,
        "mounts,input,definition,share,share_central,multiple_min,multiple_mean,multiple_max,\
         multiple_central_min,multiple_central_mean,multiple_central_max"
    )?;
    for source in sources {
        let name = runs[source.run].name;
        let rows = NONLINEAR_INPUTS
            .iter()
            .enumerate()
            .map(|(i, &channel)| {
                (
                    NONLINEAR_CHANNELS[channel],
                    definitions[i].as_str(),
                    source.shares[i],
                    source.central_shares[i],
                )
            })
            .chain(std::iter::once((
                "noise",
                "not explained by the inputs",
                source.noise_share,
                source.central_noise_share,
            )));
        for (input, definition, share, central) in rows {
            let mut line = format!("{name},{input},\"{definition}\"");
            let (m, c) = (source.multiple, source.central_multiple);
            for value in [share, central, m.0, m.1, m.2, c.0, c.1, c.2] {
                line.push(',');
                push_float(&mut line, value);
            }
            writeln!(w, "{line}")?;
        }
    }
    Ok(())
}

fn sources_figure(path: &Path, run: &Run, sources: &Sources) -> Result<()> {
    let names: Vec<String> = NONLINEAR_INPUTS
        .iter()
        .map(|&i| NONLINEAR_CHANNELS[i].to_string())
        .collect();
    plot::sources_plot(
        path,
        &plot::SourcesPlot {
            title: format!(
                "{} mounts, heat_flux_w on the frame-velocity terms",
                run.name
            ),
            psd_label: "heat-flux PSD (W²/Hz), log scale".into(),
            input_names: &names,
            miso: &sources.forward,
            other_multiple: vec![(
                "multiple coherence, central differences".into(),
                &sources.central.multiple,
            )],
            log_frequency: true,
            floor: 1e-8,
        },
    )
}

/// The small linear part of the heat flux: the mean engine torque preloads the mounts in
/// roll (static roll φ_s = M̄_t / Σ c1·b_i²), so the elastic work `Σ c1·Δ_i·Δ'_i` contains
/// `−c1·φ_s·Σb_i²·φ0'`, linear in the frame roll rate.
fn preload_note(p: &Params, runs: &[Run], n_d: f64) -> String {
    let e = &p.engine;
    let mean_torque = -e.torque_nm
        * e.final_drive_ratio
        * e.gearbox_ratio
        * (e.torque_base_factor + 0.5 * e.torque_random_factor);
    let sum_b2: f64 = p.mounts.b_m.iter().map(|b| b * b).sum();
    let roll_stiffness = p.stiffness.c1_n_per_m * sum_b2;
    let static_roll = mean_torque / roll_stiffness;
    let roll_rate_std = p.excitation.frame_roll_amplitude_rad / p.simulation.dt_s / 6.0_f64.sqrt();
    let linear_std = p.stiffness.c1_n_per_m * static_roll.abs() * sum_b2 * roll_rate_std;
    let fractions: Vec<String> = runs
        .iter()
        .map(|run| {
            format!(
                "{:.1e} ({} mounts)",
                (linear_std / run.summary.std_heat_flux_w).powi(2),
                run.name
            )
        })
        .collect();
    format!(
        "*Note on a small real linear part.* The mean engine torque ({mean_torque:.0} N·m) preloads the mounts in roll (static roll \
         φ_s ≈ {static_roll:.2e} rad), so the elastic work c1·Δ_i·Δ'_i summed over the mounts contains −c1·φ_s·Σb_i²·φ0', a term linear in the \
         frame roll rate (input C). Its share of the heat-flux variance is about {}, rising toward high frequencies where the roll rate's spectrum \
         is largest: at most a few tenths of the estimator's noise floor 1/n_d = {:.4}, so at most a slight excess of frame-roll bins above the \
         per-bin level, too small to make a single bin significant, and nothing like the paper's 0.2–0.9.",
        fractions.join(", "),
        1.0 / n_d
    )
}

/// One row of Table 5: quantity, unit, the paper's value (if it gives one), ours.
struct Table5Row {
    quantity: String,
    unit: &'static str,
    paper: Option<f64>,
    ours: f64,
}

fn table5_rows(runs: &[Run], two_mounts: &Summary, params: &Params) -> Vec<Table5Row> {
    let (classic, hydraulic) = (&runs[0], &runs[1]);
    let energy = |run: &Run| run.energy_at_52_s.unwrap_or(f64::NAN);
    let mut rows = vec![
        Table5Row {
            quantity: "classic: heat amount A at 52 s".into(),
            unit: "J",
            paper: Some(paper::CLASSIC_ENERGY_J),
            ours: energy(classic),
        },
        Table5Row {
            quantity: "hydraulic: heat amount A at 52 s".into(),
            unit: "J",
            paper: Some(paper::HYDRAULIC_ENERGY_J),
            ours: energy(hydraulic),
        },
        Table5Row {
            quantity: "hydraulic / classic heat amount".into(),
            unit: "-",
            paper: Some(paper::HYDRAULIC_ENERGY_J / paper::CLASSIC_ENERGY_J),
            ours: energy(hydraulic) / energy(classic),
        },
        Table5Row {
            quantity: "classic: effective heat flux (std of P)".into(),
            unit: "W",
            paper: Some(paper::CLASSIC_EFFECTIVE_W),
            ours: classic.summary.std_heat_flux_w,
        },
        Table5Row {
            quantity: "hydraulic: effective heat flux (std of P)".into(),
            unit: "W",
            paper: Some(paper::HYDRAULIC_EFFECTIVE_W),
            ours: hydraulic.summary.std_heat_flux_w,
        },
        Table5Row {
            quantity: "hydraulic / classic effective heat flux".into(),
            unit: "-",
            paper: Some(paper::HYDRAULIC_EFFECTIVE_W / paper::CLASSIC_EFFECTIVE_W),
            ours: hydraulic.summary.std_heat_flux_w / classic.summary.std_heat_flux_w,
        },
    ];
    for run in runs {
        let s = &run.summary;
        rows.push(Table5Row {
            quantity: format!(
                "{}: heat amount A(T) at T = {:.2} s",
                run.name, s.duration_s
            ),
            unit: "J",
            paper: None,
            ours: s.heat_energy_j,
        });
        rows.push(Table5Row {
            quantity: format!("{}: mean heat flux A(T)/T", run.name),
            unit: "W",
            paper: None,
            ours: s.mean_heat_flux_w,
        });
        rows.push(Table5Row {
            quantity: format!("{}: analytic mean heat flux (docs/model.md)", run.name),
            unit: "W",
            paper: None,
            ours: analytic_mean_heat_flux(params, &run.mounts),
        });
        rows.push(Table5Row {
            quantity: format!("{}: RMS of P", run.name),
            unit: "W",
            paper: None,
            ours: s.rms_heat_flux_w,
        });
        rows.push(Table5Row {
            quantity: format!("{}: damping work alone", run.name),
            unit: "J",
            paper: None,
            ours: s.damping_energy_j,
        });
    }
    rows.push(Table5Row {
        quantity: "hydraulic on mounts 1, 2 only: A(T) / classic A(T)".into(),
        unit: "-",
        paper: None,
        ours: two_mounts.heat_energy_j / runs[0].summary.heat_energy_j,
    });
    rows.push(Table5Row {
        quantity: "hydraulic on mounts 1, 2 only: std of P / classic".into(),
        unit: "-",
        paper: None,
        ours: two_mounts.std_heat_flux_w / runs[0].summary.std_heat_flux_w,
    });
    rows
}

/// `4·Σ (k1·E[v²] + k2·E[|v|³])`-style estimate of the mean heat flux (docs/model.md): the body
/// cannot follow the 10 kHz frame input, so a mount's deformation rate is the frame's,
/// `v_i = −Z0' + b_i·φ0'`, each a difference of two uniform draws over one step
/// (a triangular variable), and the elastic work averages out.
fn analytic_mean_heat_flux(params: &Params, mounts: &[MountKind; 4]) -> f64 {
    let dt = params.simulation.dt_s;
    let z = params.excitation.frame_z_amplitude_m / dt;
    let roll = params.excitation.frame_roll_amplitude_rad / dt;
    // Midpoint rule over the two triangular densities (1 − |t|) on [−1, 1].
    let n = 600;
    let h = 2.0 / n as f64;
    let nodes: Vec<(f64, f64)> = (0..n)
        .map(|k| {
            let t = -1.0 + (k as f64 + 0.5) * h;
            (t, (1.0 - t.abs()) * h)
        })
        .collect();
    let mut total = 0.0;
    for (i, kind) in mounts.iter().enumerate() {
        let damping = match kind {
            MountKind::Classic => params.damping.classic,
            MountKind::Hydraulic => params.damping.hydraulic,
        };
        let b = params.mounts.b_m[i];
        let (mut v2, mut v3) = (0.0, 0.0);
        for &(t1, w1) in &nodes {
            for &(t2, w2) in &nodes {
                let v = -z * t1 + b * roll * t2;
                let w = w1 * w2;
                v2 += w * v * v;
                v3 += w * (v * v * v).abs();
            }
        }
        total += damping.k1_n_s_per_m * v2 + damping.k2_n_s2_per_m2 * v3;
    }
    total
}

fn csv_float(line: &mut String, value: Option<f64>) {
    if let Some(value) = value {
        push_float(line, value);
    }
}

fn write_table5_csv(rows: &[Table5Row], w: &mut dyn Write) -> Result<()> {
    writeln!(w, "quantity,unit,paper,ours,ours_over_paper")?;
    for row in rows {
        let mut line = format!("\"{}\",{},", row.quantity, row.unit);
        csv_float(&mut line, row.paper);
        line.push(',');
        push_float(&mut line, row.ours);
        line.push(',');
        csv_float(&mut line, row.paper.map(|p| row.ours / p));
        writeln!(w, "{line}")?;
    }
    Ok(())
}

fn paper_table(run: &Run, output: usize) -> Option<&'static [(f64, f64); 4]> {
    match (run.name, output) {
        ("classic", 4) => Some(&paper::TABLE6),
        ("hydraulic", 4) => Some(&paper::TABLE7),
        _ => None,
    }
}

fn write_tables_csv(runs: &[Run], cases: &[Case], w: &mut dyn Write) -> Result<()> {
    writeln!(
        w,
        "mounts,output,input_letter,input,ordinary_min,ordinary_max,partial_min,partial_max,\
         defined_bins,bins,n_d,significance_level,family_level,significant_bins,\
         expected_significant_by_chance,paper_partial_min,paper_partial_max"
    )?;
    for case in cases {
        let run = &runs[case.run];
        let paper = paper_table(run, case.output);
        for (i, row) in case.rows.iter().enumerate() {
            let mut line = format!(
                "{},{},{},{},",
                run.name, CHANNELS[case.output], row.letter, row.name
            );
            for value in [row.ordinary.0, row.ordinary.1, row.partial.0, row.partial.1] {
                push_float(&mut line, value);
                line.push(',');
            }
            let _ = write!(line, "{},{},", row.defined, row.bins);
            for value in [case.n_d, row.level, row.family_level] {
                push_float(&mut line, value);
                line.push(',');
            }
            let _ = write!(line, "{},", row.significant);
            push_float(&mut line, row.defined as f64 * case.alpha);
            line.push(',');
            csv_float(&mut line, paper.map(|p| p[i].0));
            line.push(',');
            csv_float(&mut line, paper.map(|p| p[i].1));
            writeln!(w, "{line}")?;
        }
    }
    Ok(())
}

fn write_envelope_csv(run: &Run, w: &mut dyn Write) -> Result<()> {
    writeln!(
        w,
        "time_s,heat_flux_min_w,heat_flux_max_w,heat_energy_j  # {} samples per row",
        run.heat_flux.block()
    )?;
    for (flux, energy) in run.heat_flux.blocks.iter().zip(&run.heat_energy.blocks) {
        let mut line = String::new();
        push_float(&mut line, flux.0);
        for value in [flux.1, flux.2, energy.3] {
            line.push(',');
            push_float(&mut line, value);
        }
        writeln!(w, "{line}")?;
    }
    Ok(())
}

fn heat_amount_figure(path: &Path, runs: &[Run]) -> Result<()> {
    let mut panel = Panel {
        title: "Fig. 5: heat amount (mount work) A(t)".into(),
        x_label: "time t (s)".into(),
        y_label: "heat amount A (J), log scale".into(),
        y_log: true,
        ..Panel::default()
    };
    for (i, run) in runs.iter().enumerate() {
        let points = run
            .heat_energy
            .blocks
            .iter()
            .map(|&(_, _, _, last)| last)
            .zip(run.heat_energy.blocks.iter().map(|b| b.0))
            .map(|(a, t)| (t + run.heat_energy.block() as f64 * run.summary.dt_s, a))
            .collect();
        panel.series.push(Series::new(
            format!("{} mounts", run.name),
            points,
            colour(i),
        ));
    }
    plot::line_plot(path, plot::SIZE, &[panel])
}

fn heat_flux_figure(path: &Path, run: &Run) -> Result<()> {
    let panel = Panel {
        title: format!(
            "Fig. 6: heat flux P(t), {} mounts (min/max per {} samples)",
            run.name,
            run.heat_flux.block()
        ),
        x_label: "time t (s)".into(),
        y_label: "heat flux P (W)".into(),
        series: vec![Series::new(
            format!("P = Σ F_i·Δ'_i, {} mounts", run.name),
            run.heat_flux.points(),
            colour(if run.name == "classic" { 0 } else { 1 }),
        )],
        ..Panel::default()
    };
    plot::line_plot(path, plot::SIZE, &[panel])
}

/// α as written by a person: `0.05`, not `0.050000000000000044`.
fn alpha_text(alpha: f64) -> String {
    let text = format!("{alpha:.4}");
    text.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// `value` with 4 significant digits in scientific notation.
fn sci(value: f64) -> String {
    if value.is_nan() {
        "–".into()
    } else if value != 0.0 && (value.abs() >= 1e4 || value.abs() < 1e-2) {
        format!("{value:.3e}")
    } else {
        format!("{value:.4}")
    }
}

fn ratio_text(ours: f64, paper: f64) -> String {
    let ratio = ours / paper;
    if !ratio.is_finite() {
        "–".into()
    } else if (ratio - 1.0).abs() < 0.005 {
        "= paper".into()
    } else if (0.5..2.0).contains(&ratio) {
        format!("{:+.1} %", 100.0 * (ratio - 1.0))
    } else {
        format!("{ratio:.2}×")
    }
}

/// Everything the report is made from.
struct ReportInputs<'a> {
    args: &'a ReproduceArgs,
    params: &'a Params,
    params_source: &'a str,
    steps: u64,
    runs: &'a [Run],
    two_mounts: &'a Summary,
    table5: &'a [Table5Row],
    cases: &'a [Case],
    sources: &'a [Sources],
    definitions: &'a [String; 5],
    elapsed: std::time::Duration,
}

fn table5_markdown(rows: &[Table5Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| quantity | unit | paper | ours | ours vs paper |");
    let _ = writeln!(s, "|---|---|---:|---:|---:|");
    for row in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            row.quantity,
            row.unit,
            row.paper.map(sci).unwrap_or_default(),
            sci(row.ours),
            row.paper
                .map(|p| ratio_text(row.ours, p))
                .unwrap_or_default()
        );
    }
    s
}

fn case_markdown(run: &Run, case: &Case, level: f64) -> String {
    let mut s = String::new();
    let paper = paper_table(run, case.output);
    let alpha = 1.0 - level;
    let _ = writeln!(
        s,
        "| input | partial min | partial max (at Hz) | {}ordinary max | defined bins | level (α = {}) | max-of-bins level | bins above level (chance ≈ {:.0}) | significant? |",
        if paper.is_some() { "paper min–max | " } else { "" },
        alpha_text(alpha),
        alpha * case.rows[0].bins as f64,
    );
    let _ = writeln!(
        s,
        "|---|---:|---:|{}---:|---:|---:|---:|---:|---|",
        if paper.is_some() { "---:|" } else { "" }
    );
    for (i, row) in case.rows.iter().enumerate() {
        let verdict = verdict(row, alpha);
        let _ = writeln!(
            s,
            "| {} {} | {:.4} | {:.4} ({:.1}) | {}{:.4} | {} of {} | {:.4} | {:.4} | {} | {} |",
            row.letter,
            row.name,
            row.partial.0,
            row.partial.1,
            row.partial_max_hz,
            paper
                .map(|p| format!("{:.3}–{:.3} | ", p[i].0, p[i].1))
                .unwrap_or_default(),
            row.ordinary.1,
            row.defined,
            row.bins,
            row.level,
            row.family_level,
            row.significant,
            verdict
        );
    }
    let _ = writeln!(
        s,
        "\nMultiple coherence: min {:.4}, median {:.4}, max {:.4}. n_d = {:.1} equivalent averages.",
        case.multiple.0, case.multiple_median, case.multiple.1, case.n_d
    );
    s
}

/// A fraction as a percentage with enough digits to be read (at least 2 significant ones).
fn percent(fraction: f64) -> String {
    let value = 100.0 * fraction;
    if !value.is_finite() {
        "–".into()
    } else if value.abs() >= 10.0 {
        // 99.96 % is not "100.0 %".
        let text = format!("{value:.1}");
        if text == "100.0" && value < 100.0 {
            format!("{value:.2} %")
        } else {
            format!("{text} %")
        }
    } else if value.abs() >= 0.1 {
        format!("{value:.2} %")
    } else {
        format!("{value:.1e} %")
    }
}

/// The report's section on the heat flux with the nonlinear frame-velocity inputs.
fn sources_markdown(c: &ReportInputs<'_>) -> String {
    let mut s = String::new();
    let p = c.params;
    let fs = 1.0 / p.simulation.dt_s;
    let b = p.mounts.b_m;
    let sum_b: f64 = b.iter().sum();
    let sum_b2: f64 = b.iter().map(|b| b * b).sum();
    let d = c.definitions;
    let _ = writeln!(
        s,
        "## What drives the heat: the heat flux on nonlinear frame-velocity inputs\n"
    );
    let _ = writeln!(
        s,
        "The heat flux is not linear in any excitation, so Tables 6/7 cannot say which one \
         drives it; conditioning on inputs that are the right *functions* of the excitations \
         can. The damping power of mount i is k1·Δ'_i² + k2·|Δ'_i|³ (eq. 5 times Δ'_i), and \
         the body cannot follow the {:.0} Hz frame input, so the deformation rate \
         Δ'_i = Z' − Z0' − b_i(φ' − φ0') is nearly the frame's velocity at the mount, \
         −(Z0' − b_i·φ0'). With u_z = diff(frame_z_m) and u_φ = diff(frame_roll_rad), the \
         inputs, in the conditioning order (nonlinear terms first, then the two other \
         excitations as they are; the method and the order are explained in \
         docs/reverse-path.md in the miso repository):\n",
        fs
    );
    let _ = writeln!(
        s,
        "| # | input | definition (`spectral coherence --derive`) | what it stands for |"
    );
    let _ = writeln!(s, "|---|---|---|---|");
    let meaning = [
        format!(
            "vertical frame velocity squared; Σ_i b_i = {sum_b} here, so Σ_i (u_z − b_i·u_φ)² = 4·u_z² + {sum_b2:.2}·u_φ² \
             exactly: the k1 part of the heat is a sum of this input and the next"
        ),
        "roll frame velocity squared".to_string(),
        format!(
            "the k2 part: the cube of the frame's velocity at each mount (b = {b:?} m); after the squares it takes \
             only what they do not explain"
        ),
        "D, second-order inertial force, linear".to_string(),
        "E, engine torque reaction, linear".to_string(),
    ];
    for (i, &channel) in NONLINEAR_INPUTS.iter().enumerate() {
        let _ = writeln!(
            s,
            "| {} | `{}` | `{}` | {} |",
            i + 1,
            NONLINEAR_CHANNELS[channel],
            d[i],
            meaning[i]
        );
    }
    let _ = writeln!(
        s,
        "\nThe cube is of the frame's velocity at the mount, not of the mount's deformation rate Δ'_i: an input built from the \
         frame excitation alone keeps the attribution to the excitations, while Δ'_i also holds the body's response to D and E.\n"
    );
    let central_text: Vec<String> = c
        .sources
        .iter()
        .map(|source| {
            let m = source.central_multiple;
            format!(
                "{:.3} in the band mean ({:.3}–{:.3}) on {} mounts",
                m.1, m.0, m.2, c.runs[source.run].name
            )
        })
        .collect();
    let _ = writeln!(
        s,
        "**The derivative.** u_z and u_φ are *forward* differences: diff(x)[k] = (x[k+1] − x[k])·fs with fs = {fs} Hz, the \
         last sample repeating the last difference. This is exactly the frame velocity the model applies during step k: the \
         frame displacement is drawn at every step and linear in between (see docs/model.md in the miso repository), so the \
         forward difference at k is the velocity of the step from t_k to t_(k+1). A *central* difference, (x[k+1] − x[k−1])·fs/2 \
         (numpy.gradient; `gradient()` of `--derive`), is the mean of two independent steps' velocities, and its square is \
         neither step's square: with the same three terms from central differences the multiple coherence of this run is {}. \
         The definition of the derivative is part of the result.\n",
        central_text.join(" and ")
    );
    let _ = writeln!(
        s,
        "Shares: each input's coherent output spectrum |L_iy|²·G_ii·(i−1)! and the noise spectrum G_yy·5!, integrated over \
         every bin above 0 Hz, as fractions of the heat-flux spectrum integrated so (the heat flux's variance); at every bin \
         they add up to the heat-flux spectrum, so the shares with the noise add up to 1.\n"
    );
    let mut header = String::from("| input |");
    let mut rule = String::from("|---|");
    for source in c.sources {
        let name = c.runs[source.run].name;
        let _ = write!(
            header,
            " {name}: share | {name}: share, central differences |"
        );
        rule.push_str("---:|---:|");
    }
    let _ = writeln!(s, "{header}\n{rule}");
    for (i, &channel) in NONLINEAR_INPUTS.iter().enumerate() {
        let mut line = format!("| {} `{}` |", i + 1, NONLINEAR_CHANNELS[channel]);
        for source in c.sources {
            let _ = write!(
                line,
                " {} | {} |",
                percent(source.shares[i]),
                percent(source.central_shares[i])
            );
        }
        let _ = writeln!(s, "{line}");
    }
    let mut line = String::from("| noise (not explained) |");
    for source in c.sources {
        let _ = write!(
            line,
            " {} | {} |",
            percent(source.noise_share),
            percent(source.central_noise_share)
        );
    }
    let _ = writeln!(s, "{line}");
    let mut line = String::from("| multiple coherence min / mean / max |");
    for source in c.sources {
        let (m, k) = (source.multiple, source.central_multiple);
        let _ = write!(
            line,
            " {:.4} / {:.4} / {:.4} | {:.4} / {:.4} / {:.4} |",
            m.0, m.1, m.2, k.0, k.1, k.2
        );
    }
    let _ = writeln!(s, "{line}\n");
    let n_d = c.cases.first().map_or(f64::NAN, |case| case.n_d);
    for source in c.sources {
        let run = &c.runs[source.run];
        let sh = &source.shares;
        let under = |x: f64| {
            if x < 0.01 {
                format!("{} (under 1 %)", percent(x))
            } else {
                percent(x)
            }
        };
        let _ = writeln!(
            s,
            "**What drives the heat, {} mounts.** The frame's vertical and roll velocities, through the damping, supply {} \
             and {} of the heat-flux power, and their cubic term at the mounts a further {} (the squares, ordered first, also take \
             the part of the cubic term that goes with them): {} from the frame velocity in all. The inertial force supplies {} \
             and the torque {}: the share that an input unrelated to the heat flux gets by chance is about the noise share \
             divided by n_d = {:.1}, here {}, so neither supplies anything measurable. The five inputs leave {} unexplained, \
             which includes the elastic work Σ(c1Δ_i + c2Δ_i² + c3Δ_i³)·Δ'_i that none of them represents. The multiple \
             coherence is {:.4}–{:.4} over the bins (mean {:.4}), against {:.4} (mean) with central differences.\n",
            run.name,
            percent(sh[0]),
            percent(sh[1]),
            percent(sh[2]),
            percent(sh[0] + sh[1] + sh[2]),
            under(sh[3]),
            under(sh[4]),
            n_d,
            percent(source.noise_share / n_d),
            percent(source.noise_share),
            source.multiple.0,
            source.multiple.2,
            source.multiple.1,
            source.central_multiple.1
        );
        let _ = writeln!(
            s,
            "![coherent output spectra, {0} mounts](sources_heat_flux_{0}.svg)\n",
            run.name
        );
    }
    let _ = writeln!(
        s,
        "Per-bin values: `sources_heat_flux_<mounts>.csv`; the shares and multiple coherences: `sources_heat_flux_shares.csv`. \
         The same analysis of a recording: `spectral coherence FILE --derive 'frame_z_rate_sq={}' --derive \
         'frame_roll_rate_sq={}' --derive 'frame_rate_cube_sum={}' --inputs frame_z_rate_sq,frame_roll_rate_sq,\
         frame_rate_cube_sum,inertial_force_n,engine_torque_nm --output heat_flux_w`.\n",
        d[0], d[1], d[2]
    );
    s
}

/// Whether an input's partial coherence is significant anywhere: its largest value must
/// exceed the level that the largest of the defined bins' estimates passes by chance with
/// probability α; with many bins about α of them exceed the per-bin level by chance.
fn verdict(row: &InputRow, alpha: f64) -> &'static str {
    let expected = alpha * row.defined as f64;
    if row.defined == 0 {
        "undefined"
    } else if row.partial.1 > row.family_level {
        "yes"
    } else if (row.significant as f64) > expected + 3.0 * expected.sqrt() + 1.0 {
        "weak (more bins than chance)"
    } else {
        "no (chance level)"
    }
}

fn report_markdown(c: &ReportInputs<'_>) -> String {
    let mut s = String::new();
    let p = c.params;
    let classic = &c.runs[0];
    let hydraulic = &c.runs[1];
    let dt = p.simulation.dt_s;
    let settings = classic.matrix.settings();
    let level = c.args.level;
    let alpha = 1.0 - level;
    let _ = writeln!(
        s,
        "# FAP 1314 powertrain mounts: the paper's study, reproduced\n"
    );
    let _ = writeln!(
        s,
        "Generated by `spectral reproduce --seed {} --steps {} --nperseg {}` (miso {}). \
         Simulation and analysis took {:.1} s. The paper is Demić & Glišović, *Contribution to \
         research of thermal loads in commercial vehicles powertrain mounts*; the model is read \
         as in docs/model.md in the miso repository.\n",
        c.args.seed,
        c.steps,
        c.args.nperseg,
        env!("CARGO_PKG_VERSION"),
        c.elapsed.as_secs_f64()
    );
    let _ = writeln!(s, "## What was run\n");
    let _ = writeln!(
        s,
        "- Model: rigid powertrain with bounce Z and roll φ (M = {} kg, I_x = {} kg·m²) on four \
         mounts at b = {:?} m with the nonlinear stiffness of Table 3 (c1 = {:e} N/m) and the \
         damping of Table 4, classic RK4 from rest with dt = {dt} s for {} steps ({:.2} s). \
         Parameters: {}.",
        p.powertrain.mass_kg,
        p.powertrain.roll_inertia_kg_m2,
        p.mounts.b_m,
        p.stiffness.c1_n_per_m,
        c.steps,
        c.steps as f64 * dt,
        c.params_source
    );
    let _ = writeln!(
        s,
        "- Excitations, in the paper's order: **B** frame vertical displacement `frame_z_m` \
         (±{} m, white, eq. 11), **C** frame roll `frame_roll_rad` (±{} rad, assumed), **D** \
         second-order inertial force `inertial_force_n` (a pure tone at {:.2} Hz, eq. 8, \
         assumed engine data), **E** engine torque reaction `engine_torque_nm` (eq. 10). Seed {}.",
        p.excitation.frame_z_amplitude_m / 2.0,
        p.excitation.frame_roll_amplitude_rad / 2.0,
        2.0 * p.engine.speed_rpm / 60.0,
        c.args.seed
    );
    let _ = writeln!(
        s,
        "- Runs: **classic** (k1 = {} N·s/m, k2 = {} N·s²/m² on all four mounts) and \
         **hydraulic** (k1 = {}, k2 = {} on mounts {:?}); a third run with hydraulic damping \
         on mounts 1 and 2 only (one per side) is a sensitivity check for the ratio.",
        p.damping.classic.k1_n_s_per_m,
        p.damping.classic.k2_n_s2_per_m2,
        p.damping.hydraulic.k1_n_s_per_m,
        p.damping.hydraulic.k2_n_s2_per_m2,
        p.simulation.hydraulic_mounts
    );
    let _ = writeln!(
        s,
        "- Spectra: Welch, fs = {} Hz, periodic Hann, nperseg = {} ({:.3} Hz bins), noverlap = \
         {}, constant detrend, density scaling: {} segments, n_d = {:.1} equivalent \
         independent averages. MISO by ordered conditioning in the order B, C, D, E. Band: every \
         bin above 0 Hz up to {} Hz. Significance at α = {}: the per-bin level is the value a zero coherence exceeds with probability α at one bin; the max-of-bins level is the value that the largest of all bins' estimates exceeds with probability α (Šidák), which is what \"is any value significant\" must be tested against.\n",
        settings.fs,
        settings.nperseg,
        settings.fs / settings.nfft as f64,
        settings.noverlap,
        classic.matrix.segments(),
        c.cases[0].n_d,
        settings.fs / 2.0,
        alpha_text(alpha)
    );

    // Table 5.
    let _ = writeln!(s, "## Table 5: heat amount and effective heat flux\n");
    s.push_str(&table5_markdown(c.table5));
    s.push('\n');
    let rel = |ours: f64, paper: f64| 100.0 * (ours / paper - 1.0);
    let classic_energy = classic
        .energy_at_52_s
        .unwrap_or(classic.summary.heat_energy_j);
    let hydraulic_energy = hydraulic
        .energy_at_52_s
        .unwrap_or(hydraulic.summary.heat_energy_j);
    if classic.energy_at_52_s.is_none() {
        let _ = writeln!(
            s,
            "*This run is shorter than 52 s: the \"at 52 s\" rows are empty and the comparison \
             below uses A(T); heat grows about linearly in time, so expect A(T) ≈ paper × \
             T/52 s.*\n"
        );
    }
    let energy_text = if classic.energy_at_52_s.is_some() {
        format!(
            "the heat amount at 52 s is {:+.1} % and ",
            rel(classic_energy, paper::CLASSIC_ENERGY_J)
        )
    } else {
        "(the heat amount is not comparable: the run is shorter than 52 s) ".to_string()
    };
    let _ = writeln!(s, "**What matches.** Classic mounts: {energy_text}the effective heat flux {:+.1} % from the paper's. \
        The reading of docs/model.md (frame velocity as the finite difference of a displacement drawn fresh every step, heat flux averaged over the RK4 stages, \"effective value\" = standard deviation of P, \
        which is below the paper's own mean flux A/T, so it cannot be an RMS) reproduces the classic numbers to within a few per cent. \
        The mean flux A(T)/T agrees with the analytic estimate of docs/model.md (damping power of the frame velocity: the body cannot follow a 10 kHz input) to {:+.1} % (classic) and {:+.1} % (hydraulic).\n",
        rel(classic.summary.std_heat_flux_w, paper::CLASSIC_EFFECTIVE_W),
        rel(classic.summary.mean_heat_flux_w, analytic_mean_heat_flux(p, &classic.mounts)),
        rel(hydraulic.summary.mean_heat_flux_w, analytic_mean_heat_flux(p, &hydraulic.mounts)),
    );
    let ratio = hydraulic_energy / classic_energy;
    let two_ratio = c.two_mounts.heat_energy_j / classic.summary.heat_energy_j;
    let _ = writeln!(s, "**What does not.** Hydraulic mounts: the heat amount is {} and the effective flux {:.2}× the paper's, and the \
        hydraulic/classic ratio is {:.1} instead of the paper's ≈ 49. With four identical mounts the heat is the damping power of the same frame velocity, \
        so the ratio is the damping ratio (k1: 62000/620 = 100, k2: 100/1 = 100), whatever the seed; no reading with four identical mounts gives 49. \
        Hydraulic damping on only two mounts, one per side (an option of `spectral simulate --hydraulic-mounts 1,2`, off by default because the paper says all four \
        mounts were alike), gives a ratio of {:.1}, close to the paper's: a plausible explanation of the paper's number, not a claim. The absolute values also \
        depend on dt (heat ∝ dt⁻², docs/model.md): they are properties of the paper's excitation model, not of real mounts, as the paper itself notes.\n",
        if hydraulic.energy_at_52_s.is_some() {
            format!("{:.2}×", hydraulic_energy / paper::HYDRAULIC_ENERGY_J)
        } else {
            "not comparable (short run)".to_string()
        },
        hydraulic.summary.std_heat_flux_w / paper::HYDRAULIC_EFFECTIVE_W,
        ratio,
        two_ratio
    );

    // Tables 6 and 7.
    let _ = writeln!(
        s,
        "## Tables 6 and 7: partial coherence of the heat flux with B, C, D, E\n"
    );
    for case in c.cases.iter().filter(|case| case.output == 4) {
        let run = &c.runs[case.run];
        let _ = writeln!(
            s,
            "### {} mounts (paper: Table {})\n",
            run.name,
            if run.name == "classic" { 6 } else { 7 }
        );
        s.push_str(&case_markdown(run, case, level));
        let _ = writeln!(
            s,
            "\n![partial coherence, {0} mounts, heat flux](fig9_coherence_{1}.svg)\n",
            run.name, case.file_stem
        );
    }
    let heat_cases: Vec<&Case> = c.cases.iter().filter(|case| case.output == 4).collect();
    let heat_max = heat_cases
        .iter()
        .flat_map(|case| case.rows.iter().map(|r| r.partial.1))
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    let flagged: Vec<String> = heat_cases
        .iter()
        .flat_map(|case| {
            let run = &c.runs[case.run];
            case.rows
                .iter()
                .filter(|row| verdict(row, alpha) != "no (chance level)")
                .map(move |row| {
                    format!(
                        "{} {} ({} mounts: {:.3} at {:.1} Hz, {} of {} bins above the per-bin level)",
                        row.letter, row.name, run.name, row.partial.1, row.partial_max_hz, row.significant, row.defined
                    )
                })
        })
        .collect();
    let tests = heat_cases.len() * LETTERS.len();
    let significance_text = if flagged.is_empty() {
        format!(
            "No value is significant: every input's largest partial coherence stays below the max-of-bins level, and the number of bins above the \
             per-bin level is what chance gives (about α·N = {:.0})",
            alpha * c.cases[0].rows[0].bins as f64
        )
    } else {
        format!(
            "Flagged: {}. These are {} of {tests} max-of-bins tests (4 inputs × {} runs; the runs share the excitation seed, so an outlier bin \
             repeats); each test alone has a false-alarm probability α = {}, and the levels assume Gaussian data, which the heat flux (a sum of products) is not. \
             A verdict \"weak\" means more bins above the per-bin level than chance gives (beyond 3σ of the binomial count) while no single value is \
             significant: a small real linear part, see the note on the mount preload below",
            flagged.join("; "),
            flagged.len(),
            heat_cases.len(),
            alpha_text(alpha)
        )
    };
    let undefined_d: Vec<String> = heat_cases
        .iter()
        .map(|case| {
            let row = &case.rows[2];
            format!(
                "{} of {} bins defined ({} mounts)",
                row.defined, row.bins, c.runs[case.run].name
            )
        })
        .collect();
    let _ = writeln!(s, "**What does not match, and why.** The paper reports partial coherences of 0.22–1.0 for every input. Here the largest partial \
        coherence of the heat flux with any input, over all bins, is {:.3}. {significance_text}. The heat flux is quadratic in the excitation velocity \
        (P ≈ Σ k1·v² + k2·|v|³), so its *linear* coherence with every input is physically ≈ 0; with n_d = {:.0} averages a zero coherence is \
        estimated as about 1/n_d = {:.4} on average and the estimates scatter at that noise floor. Values like the paper's arise from the same data only with \
        very few averages (about 7, where 1/n_d ≈ 0.14 and the maximum over many bins approaches 1): estimation bias, not coupling. So Tables 6/7 are not a \
        target for the estimator; they are why this toolkit prints n_d and a significance level next to every coherence. The inertial force D is a pure \
        tone at {:.2} Hz: away from its line its spectrum is only window leakage, so its partial coherence there carries no information; where its \
        conditioned spectrum is at round-off it is flagged and NaN ({}). Which excitation does drive the heat is answered in the section after the next note, with nonlinear functions of the excitations as inputs.\n",
        heat_max,
        c.cases[0].n_d,
        1.0 / c.cases[0].n_d,
        2.0 * p.engine.speed_rpm / 60.0,
        undefined_d.join(", "),
    );

    let preload = preload_note(p, c.runs, c.cases[0].n_d);
    let _ = writeln!(s, "{preload}\n");

    s.push_str(&sources_markdown(c));

    // Linear responses.
    let _ = writeln!(s, "## The same analysis on linear responses of the model\n");
    let _ = writeln!(s, "Mount deformation Δ_1 = Z − Z0 − b_1(φ − φ0) is linear in the state and the frame inputs; the mount force F_1 adds the \
        nonlinear terms c2Δ², c3Δ³ and k2·Δ'|Δ'|. For these, partial coherences are meaningful: an input that enters linearly shows a partial coherence well above the significance level wherever its \
        contribution is not swamped, and the per-case verdicts below say which inputs are detected.\n");
    for case in c.cases.iter().filter(|case| case.output != 4) {
        let run = &c.runs[case.run];
        let _ = writeln!(
            s,
            "### {} mounts, output `{}` ({})\n",
            run.name,
            CHANNELS[case.output],
            RESPONSES
                .iter()
                .find(|r| r.0 == case.output)
                .map(|r| r.1)
                .unwrap_or("")
        );
        s.push_str(&case_markdown(run, case, level));
        let detected: Vec<String> = case
            .rows
            .iter()
            .filter(|row| verdict(row, alpha) == "yes")
            .map(|row| format!("{} ({}, max {:.3})", row.letter, row.name, row.partial.1))
            .collect();
        let missed: Vec<String> = case
            .rows
            .iter()
            .filter(|row| verdict(row, alpha) != "yes")
            .map(|row| format!("{} ({})", row.letter, row.name))
            .collect();
        let _ = writeln!(
            s,
            "\nSignificant: {}. At chance level: {}.",
            if detected.is_empty() {
                "none".to_string()
            } else {
                detected.join(", ")
            },
            if missed.is_empty() {
                "none".to_string()
            } else {
                missed.join(", ")
            },
        );
        let _ = writeln!(
            s,
            "\n![coherence, {}](fig9_coherence_{}.svg)\n",
            case.file_stem, case.file_stem
        );
    }

    // Figures and files.
    let _ = writeln!(s, "## Figures\n");
    let _ = writeln!(
        s,
        "- Fig. 5, heat amount on a log axis: ![heat amount](fig5_heat_amount.svg)"
    );
    for run in c.runs {
        let _ = writeln!(
            s,
            "- Fig. 6, heat flux, {0} mounts (min and max of every {1} samples): ![heat flux](fig6_heat_flux_{0}.svg)",
            run.name,
            run.heat_flux.block()
        );
    }
    let _ = writeln!(
        s,
        "- Fig. 9, ordinary, partial and multiple coherence: the `fig9_coherence_*.svg` files linked above."
    );
    let _ = writeln!(
        s,
        "- Coherent output spectra of the heat flux on the frame-velocity terms, with the multiple coherence: the \
         `sources_heat_flux_*.svg` files linked above.\n"
    );
    let _ = writeln!(s, "## Files\n");
    let _ = writeln!(s, "- `table5.csv`: the Table 5 comparison above.");
    let _ = writeln!(s, "- `partial_coherence_tables.csv`: every row of the Tables 6/7-style tables, with n_d and levels.");
    let _ = writeln!(s, "- `coherence_<mounts>_<output>.csv`: per-bin results of each analysis (columns of `spectral coherence -o`).");
    let _ = writeln!(
        s,
        "- `heat_<mounts>_envelope.csv`: the plotted heat-flux envelope and heat amount."
    );
    let _ = writeln!(s, "- `sources_heat_flux_<mounts>.csv`: per bin, the heat-flux spectrum, the coherent output spectrum of each frame-velocity term, D and E, the noise spectrum, and the multiple coherence with forward and with central differences.");
    let _ = writeln!(
        s,
        "- `sources_heat_flux_shares.csv`: the band-integrated shares and the multiple coherence's min/mean/max.\n"
    );
    let _ = writeln!(s, "## Warnings of the analyses\n");
    for case in c.cases {
        let run = &c.runs[case.run];
        for warning in &case.warnings {
            let _ = writeln!(s, "- {} / {}: {}", run.name, CHANNELS[case.output], warning);
        }
    }
    for source in c.sources {
        for warning in &source.warnings {
            let _ = writeln!(
                s,
                "- {} / heat_flux_w on the frame-velocity terms: {}",
                c.runs[source.run].name, warning
            );
        }
    }
    s
}

/// What is printed on stdout: Table 5 and the Tables 6/7 style rows.
fn terminal_summary(
    table5: &[Table5Row],
    runs: &[Run],
    cases: &[Case],
    sources: &[Sources],
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Table 5 (paper vs ours)");
    for row in table5.iter().filter(|r| r.paper.is_some()) {
        let paper = row.paper.unwrap_or(f64::NAN);
        let _ = writeln!(
            s,
            "  {:<44} {:>11} {:>11} {:>10}  {}",
            row.quantity,
            sci(paper),
            sci(row.ours),
            ratio_text(row.ours, paper),
            row.unit
        );
    }
    for case in cases {
        let run = &runs[case.run];
        let paper = paper_table(run, case.output);
        let _ = writeln!(
            s,
            "{} mounts, output {} (n_d = {:.1}): partial coherence min–max{}",
            run.name,
            CHANNELS[case.output],
            case.n_d,
            if paper.is_some() { " [paper]" } else { "" }
        );
        for (i, row) in case.rows.iter().enumerate() {
            let _ = writeln!(
                s,
                "  {} {:<18} {:.4}–{:.4}{}  level {:.4}, max-of-bins {:.4}, {} of {} bins above level: significant {}",
                row.letter,
                row.name,
                row.partial.0,
                row.partial.1,
                paper
                    .map(|p| format!(" [{:.3}–{:.3}]", p[i].0, p[i].1))
                    .unwrap_or_default(),
                row.level,
                row.family_level,
                row.significant,
                row.defined,
                verdict(row, case.alpha)
            );
        }
    }
    for source in sources {
        let (m, k) = (source.multiple, source.central_multiple);
        let _ = writeln!(
            s,
            "{} mounts, heat_flux_w on the frame-velocity terms: multiple coherence {:.4}–{:.4} (mean {:.4}; central differences: mean {:.4})",
            runs[source.run].name, m.0, m.2, m.1, k.1
        );
        let shares: Vec<String> = NONLINEAR_INPUTS
            .iter()
            .zip(&source.shares)
            .map(|(&i, &share)| format!("{} {}", NONLINEAR_CHANNELS[i], percent(share)))
            .chain(std::iter::once(format!(
                "noise {}",
                percent(source.noise_share)
            )))
            .collect();
        let _ = writeln!(s, "  share of the heat-flux power: {}", shares.join(", "));
    }
    s
}

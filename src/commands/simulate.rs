//! `spectral simulate`: run the FAP 1314 powertrain-mount model and write its excitations and
//! heat flux as CSV.

use crate::render::output::{push_float, write_atomically};
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use miso_sim::{mount_mask, MountKind, Options, Params, Sample, Simulation, Summary};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::sync::{mpsc, Mutex};

/// The built-in parameter file (`data/fap1314.toml`), used without `--params`.
const DEFAULT_PARAMS: &str = include_str!("../../data/fap1314.toml");

/// Mount type for all mounts (`--mounts`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Mounts {
    /// Rubber-metal mounts (Table 4, mechanical).
    Classic,
    /// Hydraulic mounts (Table 4, hydraulic) on the mounts of --hydraulic-mounts.
    Hydraulic,
}

/// The most RK4 steps a run may take: 10¹² steps (about 100 TB of CSV, a month of one
/// core) bound what a typing slip can start.
const MAX_STEPS: u64 = 1_000_000_000_000;

/// Options of `spectral simulate`.
#[derive(Args, Debug)]
#[command(after_help = "\
Output (-o FILE, or -o - for stdout): one CSV row per RK4 step with the columns
  time_s,frame_z_m,frame_roll_rad,inertial_force_n,engine_torque_nm,heat_flux_w
(the paper's four inputs in order, then the heat flux), so `spectral coherence FILE` needs no \
options. With --extra-channels these follow: body_z_m, body_roll_rad, mount<i>_deformation_m, \
mount<i>_force_n, mount<i>_heat_flux_w for i = 1..4, heat_energy_j. Instantaneous values are \
at time_s; heat fluxes are RK4-stage means over [time_s, time_s + dt]; heat_energy_j is the \
mount work up to time_s + dt. Without -o no samples are written and only the summary is \
printed.

The summary (stdout, or stderr with -o -) gives the duration, the mount work A(T), and the \
mean, standard deviation (the paper's \"effective value\") and RMS of the heat flux.

The heat scales roughly as dt^-2: the frame displacement is white noise drawn every step, so \
its velocity grows as the step shrinks. Keep dt = 1e-4 s to compare with the paper.")]
pub struct SimulateArgs {
    /// Mount type [default: classic, or hydraulic when --hydraulic-mounts is given].
    #[arg(long, value_enum)]
    pub mounts: Option<Mounts>,

    /// Which mounts (1-4, Table 2) are hydraulic, comma-separated; implies --mounts hydraulic
    /// [default: simulation.hydraulic_mounts of the parameter file, all four]. One per side,
    /// e.g. 1,2, gives a hydraulic/classic heat ratio near the paper's 49.
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    pub hydraulic_mounts: Option<Vec<u8>>,

    /// Parameter file (TOML, every key of data/fap1314.toml) [default: the built-in copy of
    /// data/fap1314.toml].
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,

    /// Seed of the random excitations (PCG32 streams seeded through SplitMix64).
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub seed: u64,

    /// Number of RK4 steps [default: simulation.steps of the parameter file, 524288].
    #[arg(long, value_name = "N")]
    pub steps: Option<u64>,

    /// RK4 time step in seconds [default: simulation.dt_s of the parameter file, 1e-4].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub dt: Option<f64>,

    /// Also write the body motion, each mount's deformation, force and heat flux, and the
    /// cumulative heat.
    #[arg(long, requires = "output")]
    pub extra_channels: bool,

    /// Sweep the engine speed linearly from RPM0 to RPM1 over the record (the inertial force
    /// follows the crank angle) and write engine_speed_rpm and tacho_v as the last columns;
    /// --steps defaults to 2 s per 50 rpm of sweep.
    #[arg(long, value_name = "RPM0:RPM1")]
    pub run_up: Option<String>,

    /// Output CSV file, or - for stdout [default: none, summary only].
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    pub output: Option<PathBuf>,
}

/// Run `spectral simulate`.
pub fn run(args: SimulateArgs) -> Result<()> {
    if let Some(path) = &args.output {
        crate::render::output::check_output_path(path)?;
        let inputs: Vec<_> = args
            .params
            .iter()
            .map(|p| ("--params", p.as_path()))
            .collect();
        crate::render::output::check_distinct(&inputs, &[("-o", path)])?;
    }
    let params = load_params(&args)?;
    let kind = match (args.mounts, &args.hydraulic_mounts) {
        (Some(Mounts::Classic), Some(_)) => {
            bail!("--hydraulic-mounts cannot be combined with --mounts classic")
        }
        (Some(Mounts::Classic), None) | (None, None) => MountKind::Classic,
        (Some(Mounts::Hydraulic), _) | (None, Some(_)) => MountKind::Hydraulic,
    };
    let mut options = Options::new(&params, kind);
    if let Some(list) = &args.hydraulic_mounts {
        options.mounts = mount_mask(list, "--hydraulic-mounts")?;
    }
    options.seed = args.seed;
    if let Some(steps) = args.steps {
        if steps > MAX_STEPS {
            bail!(
                "--steps {steps} is more than {MAX_STEPS} steps (the CSV would take about {:.0} TB): simulate in parts",
                steps as f64 * 100.0 / 1e12
            );
        }
        options.steps = steps;
    }
    if let Some(dt) = args.dt {
        options.dt_s = dt;
    }
    if let Some(text) = &args.run_up {
        let sweep = parse_run_up(text)?;
        if args.steps.is_none() && options.dt_s.is_finite() && options.dt_s > 0.0 {
            let steps = sweep.default_steps(options.dt_s);
            if steps > MAX_STEPS {
                bail!("--run-up {text}: the default record of {steps} steps is too long: give --steps");
            }
            options.steps = steps;
        }
        options.run_up = Some(sweep);
    }
    let simulation = Simulation::new(&params, options.clone()).map_err(|err| match err {
        // Name the command-line option, not the library's field.
        miso_sim::SimError::Invalid { name, reason } if name == "dt" || name == "steps" => {
            anyhow::anyhow!("--{name}: {reason}")
        }
        other => anyhow::Error::new(other),
    })?;

    let summary = match &args.output {
        None => {
            let summary = simulation.summary();
            check_finite(&summary)?;
            summary
        }
        Some(path) => {
            let mut summary = None;
            write_atomically(path, |writer| {
                let result = write_csv(&simulation, args.extra_channels, writer)
                    .with_context(|| format!("{}: cannot write output", path.display()))?;
                check_finite(&result)?;
                summary = Some(result);
                Ok(())
            })?;
            summary.expect("filled on success")
        }
    };
    let report = format_summary(&args, &options, &summary);
    let to_stdout = args
        .output
        .as_deref()
        .is_some_and(crate::render::output::is_stdout);
    crate::render::sink::summary(to_stdout, &report)
}

/// `RPM0:RPM1`, both positive.
fn parse_run_up(text: &str) -> Result<miso_sim::model::RunUp> {
    let parsed = text.split_once(':').and_then(|(a, b)| {
        Some(miso_sim::model::RunUp {
            start_rpm: a.trim().parse().ok()?,
            end_rpm: b.trim().parse().ok()?,
        })
    });
    match parsed {
        Some(sweep) if sweep.validate().is_ok() => Ok(sweep),
        _ => bail!("--run-up expects RPM0:RPM1 with two positive speeds in rpm, got '{text}'"),
    }
}

fn load_params(args: &SimulateArgs) -> Result<Params> {
    match &args.params {
        None => Params::from_toml_str(DEFAULT_PARAMS).context("built-in parameters"),
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("{}: cannot read parameter file", path.display()))?;
            Params::from_toml_str(&text).with_context(|| format!("{}", path.display()))
        }
    }
}

fn check_finite(summary: &Summary) -> Result<()> {
    if summary.is_finite() {
        Ok(())
    } else {
        bail!(
            "the simulation diverged (non-finite state or heat); use a smaller --dt (now {} s)",
            summary.dt_s
        )
    }
}

/// The CSV header, with the extra channels when asked for.
fn header(extra: bool, run_up: bool) -> String {
    let mut line = miso_sim::channels::columns_with(extra, run_up).join(",");
    line.push('\n');
    line
}

/// Values per block handed to a formatting thread (8192 rows of six columns, about 1 MB of
/// text).
const BLOCK_VALUES: usize = 49_152;

/// The values of one CSV row of `sample`, in header order, appended to `values`.
fn push_row(values: &mut Vec<f64>, sample: &Sample, extra: bool, run_up: bool) {
    values.extend_from_slice(&[
        sample.time_s,
        sample.frame_z_m,
        sample.frame_roll_rad,
        sample.inertial_force_n,
        sample.engine_torque_nm,
        sample.heat_flux_w,
    ]);
    if extra {
        values.extend_from_slice(&[sample.body_z_m, sample.body_roll_rad]);
        values.extend_from_slice(&sample.mount_deformation_m);
        values.extend_from_slice(&sample.mount_force_n);
        values.extend_from_slice(&sample.mount_heat_flux_w);
        values.push(sample.heat_energy_j);
    }
    if run_up {
        values.extend_from_slice(&[sample.engine_speed_rpm, sample.tacho_v]);
    }
}

/// CSV text of a block of rows (`columns` values each): shortest round-trip floats (zmij).
fn format_block(values: &[f64], columns: usize) -> String {
    let mut text = String::with_capacity(values.len() * 24);
    for row in values.chunks_exact(columns) {
        for &value in row {
            push_float(&mut text, value);
            text.push(',');
        }
        text.pop();
        text.push('\n');
    }
    text
}

/// Write the blocks of `pending` that are next in order, advancing `next`.
fn write_in_order(
    pending: &mut BTreeMap<u64, String>,
    next: &mut u64,
    writer: &mut dyn Write,
) -> std::io::Result<()> {
    while let Some(text) = pending.remove(next) {
        writer.write_all(text.as_bytes())?;
        *next += 1;
    }
    Ok(())
}

/// Stream every sample into `writer` as CSV rows.
///
/// Formatting the floats costs several times more than the RK4 step, so the simulation
/// (this thread) hands blocks of raw rows ([`BLOCK_VALUES`] values) to formatting threads, one per core,
/// and writes the returned text in block order: the bytes are the same whatever the number
/// of threads. Channels are bounded, so memory stays a few blocks whatever `--steps` is, and
/// a slow writer slows the simulation down rather than queueing text.
fn write_csv(simulation: &Simulation, extra: bool, writer: &mut dyn Write) -> Result<Summary> {
    let run_up = simulation.options().run_up.is_some();
    let header = header(extra, run_up);
    writer.write_all(header.as_bytes())?;
    // push_row writes the header's columns; a test checks every row has them all.
    let columns = header.split(',').count();
    let block_len = BLOCK_VALUES / columns * columns;
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(4);
    let (raw_sender, raw_receiver) = mpsc::sync_channel::<(u64, Vec<f64>)>(workers);
    let raw_receiver = Mutex::new(raw_receiver);
    let summary = std::thread::scope(|scope| -> std::io::Result<Summary> {
        // Moved in, so that every way out of this closure drops it and the workers stop.
        let raw_sender = raw_sender;
        let (text_sender, text_receiver) = mpsc::channel::<(u64, String)>();
        for _ in 0..workers {
            let (raw_receiver, text_sender) = (&raw_receiver, text_sender.clone());
            scope.spawn(move || loop {
                // A poisoned lock means another worker panicked; the scope re-raises it.
                let next = match raw_receiver.lock() {
                    Ok(receiver) => receiver.recv(),
                    Err(_) => return,
                };
                let Ok((index, values)) = next else { return };
                if text_sender
                    .send((index, format_block(&values, columns)))
                    .is_err()
                {
                    return;
                }
            });
        }
        drop(text_sender);

        // Text blocks that arrived out of order, and the index of the next one to write.
        let mut pending = BTreeMap::new();
        let mut next_to_write = 0u64;
        let lost = || std::io::Error::other("a CSV formatting thread stopped");
        let mut block = Vec::with_capacity(block_len);
        let mut blocks_sent = 0u64;
        let summary = simulation.run(|sample: &Sample| -> std::io::Result<()> {
            push_row(&mut block, sample, extra, run_up);
            if block.len() == block_len {
                let full = std::mem::replace(&mut block, Vec::with_capacity(block_len));
                raw_sender.send((blocks_sent, full)).map_err(|_| lost())?;
                blocks_sent += 1;
                pending.extend(text_receiver.try_iter());
                write_in_order(&mut pending, &mut next_to_write, &mut *writer)?;
            }
            Ok(())
        })?;
        if !block.is_empty() {
            raw_sender.send((blocks_sent, block)).map_err(|_| lost())?;
            blocks_sent += 1;
        }
        drop(raw_sender);
        while next_to_write < blocks_sent {
            let (index, text) = text_receiver.recv().map_err(|_| lost())?;
            pending.insert(index, text);
            write_in_order(&mut pending, &mut next_to_write, &mut *writer)?;
        }
        Ok(summary)
    })?;
    Ok(summary)
}

fn format_summary(args: &SimulateArgs, options: &Options, summary: &Summary) -> String {
    let hydraulic: Vec<String> = options
        .mounts
        .iter()
        .enumerate()
        .filter(|(_, kind)| **kind == MountKind::Hydraulic)
        .map(|(i, _)| (i + 1).to_string())
        .collect();
    let mounts = if hydraulic.is_empty() {
        "classic (all four)".to_string()
    } else {
        format!("hydraulic on mounts {}", hydraulic.join(","))
    };
    let params = match &args.params {
        Some(path) => path.display().to_string(),
        None => "built-in data/fap1314.toml".to_string(),
    };
    let output = match &args.output {
        Some(path) if path.as_os_str() == "-" => format!("stdout ({} rows)", summary.steps),
        Some(path) => format!("{} ({} rows)", path.display(), summary.steps),
        None => "none (summary only; use -o FILE)".to_string(),
    };
    let number = |value: f64| {
        let mut text = String::new();
        push_float(&mut text, value);
        text
    };
    let rows: [(&str, String); 13] = [
        ("mounts", mounts),
        ("parameters", params),
        ("seed", options.seed.to_string()),
        ("steps", summary.steps.to_string()),
        ("dt_s", number(summary.dt_s)),
        ("duration_s", number(summary.duration_s)),
        (
            "heat_energy_j (A(T), mount work)",
            format!("{:.6e}", summary.heat_energy_j),
        ),
        (
            "damping_energy_j (dissipated part)",
            format!("{:.6e}", summary.damping_energy_j),
        ),
        (
            "mean_heat_flux_w (A(T)/T)",
            format!("{:.6e}", summary.mean_heat_flux_w),
        ),
        (
            "std_heat_flux_w (paper: \"effective value\")",
            format!("{:.6e}", summary.std_heat_flux_w),
        ),
        (
            "rms_heat_flux_w",
            format!("{:.6e}", summary.rms_heat_flux_w),
        ),
        (
            "heat_flux_range_w",
            format!(
                "{:.6e} .. {:.6e}",
                summary.min_heat_flux_w, summary.max_heat_flux_w
            ),
        ),
        ("output", output),
    ];
    let width = rows.iter().map(|(label, _)| label.len()).max().unwrap_or(0);
    let mut report = String::from("spectral simulate: FAP 1314 powertrain on four mounts\n");
    for (label, value) in rows {
        report.push_str(&format!("  {label:<width$}  {value}\n"));
    }
    report
}

//! `spectral simulate`: run the FAP 1314 powertrain-mount model and write its excitations and
//! heat flux as CSV (issue 3).

use crate::output::{push_float, write_atomically};
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use sim::{mount_mask, MountKind, Options, Params, Sample, Simulation, Summary};
use std::io::Write;
use std::path::PathBuf;

/// The built-in parameter file (`data/fap1314.toml`), used without `--params`.
const DEFAULT_PARAMS: &str = include_str!("../data/fap1314.toml");

/// Columns of every CSV: the paper's four inputs in order, then the output.
const COLUMNS: [&str; 6] = [
    "time_s",
    "frame_z_m",
    "frame_roll_rad",
    "inertial_force_n",
    "engine_torque_nm",
    "heat_flux_w",
];

/// Mount type for all mounts (`--mounts`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Mounts {
    /// Rubber-metal mounts (Table 4, mechanical).
    Classic,
    /// Hydraulic mounts (Table 4, hydraulic) on the mounts of --hydraulic-mounts.
    Hydraulic,
}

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

    /// Output CSV file, or - for stdout [default: none, summary only].
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    pub output: Option<PathBuf>,
}

/// Run `spectral simulate`.
pub fn run(args: SimulateArgs) -> Result<()> {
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
        options.steps = steps;
    }
    if let Some(dt) = args.dt {
        options.dt_s = dt;
    }
    let simulation = Simulation::new(&params, options.clone()).map_err(|err| match err {
        // Name the command-line option, not the library's field.
        sim::SimError::Invalid { name, reason } if name == "dt" || name == "steps" => {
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
    if args.output.as_deref() == Some(std::path::Path::new("-")) {
        eprint!("{report}");
    } else {
        print!("{report}");
    }
    Ok(())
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
fn header(extra: bool) -> String {
    let mut names: Vec<String> = COLUMNS.iter().map(|c| c.to_string()).collect();
    if extra {
        names.push("body_z_m".into());
        names.push("body_roll_rad".into());
        for quantity in ["deformation_m", "force_n", "heat_flux_w"] {
            for mount in 1..=4 {
                names.push(format!("mount{mount}_{quantity}"));
            }
        }
        names.push("heat_energy_j".into());
    }
    let mut line = names.join(",");
    line.push('\n');
    line
}

/// Stream every sample into `writer` as a CSV row (one reused line buffer, ryu formatting).
fn write_csv(simulation: &Simulation, extra: bool, writer: &mut dyn Write) -> Result<Summary> {
    writer.write_all(header(extra).as_bytes())?;
    let mut line = String::with_capacity(512);
    let summary = simulation.run(|sample: &Sample| {
        line.clear();
        let mut push = |value: f64| {
            push_float(&mut line, value);
            line.push(',');
        };
        push(sample.time_s);
        push(sample.frame_z_m);
        push(sample.frame_roll_rad);
        push(sample.inertial_force_n);
        push(sample.engine_torque_nm);
        push(sample.heat_flux_w);
        if extra {
            push(sample.body_z_m);
            push(sample.body_roll_rad);
            for values in [
                &sample.mount_deformation_m,
                &sample.mount_force_n,
                &sample.mount_heat_flux_w,
            ] {
                for &value in values {
                    push(value);
                }
            }
            push(sample.heat_energy_j);
        }
        line.pop();
        line.push('\n');
        writer.write_all(line.as_bytes())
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

//! The run-up: the model swept from 800 to 2400 rpm on classic mounts, the speed from its
//! tacho, the rpm map of the mount-1 deformation on the four excitations (which one drives
//! the response at each speed), and the second-order cut of the inertial force against the
//! force's known amplitude.
//!
//! The run-up's channels are held in memory (seven channels of the run's length: 36 MB for
//! the default 640 000 steps): the speed from a tacho and the resampling to constant angle
//! increments need the whole record.

use super::channels::LETTERS;
use crate::commands::rpm_map::{map_plot, write_map_csv, MapPlotOptions};
use crate::render::output::{push_float, write_atomically};
use crate::render::plot::{self, colour, Series};
use anyhow::{anyhow, bail, Context, Result};
use miso_orders::analysis::{analyse_map, BinAnalysis};
use miso_orders::RpmMapRequest;
use miso_orders::{angle_resample, order_cuts, rpm_map, tacho_rpm, Amplitude, OrderRequest};
use miso_pipeline::runup::RpmMapResult;
use miso_sim::model::RunUp;
use miso_sim::{channels, MountKind, Options, Params, Sample, Simulation};
use miso_spectral::Welch;
use std::io::Write;
use std::path::Path;

/// The sweep of the study, rpm.
pub(super) const SWEEP: RunUp = RunUp {
    start_rpm: 800.0,
    end_rpm: 2400.0,
};

/// The order of the inertial force (`cos 2θ`).
pub(super) const ORDER: f64 = 2.0;

/// The excitations, in the paper's order (B, C, D, E), and the response.
pub(super) const INPUTS: [&str; 4] = [
    channels::FRAME_Z,
    channels::FRAME_ROLL,
    channels::INERTIAL_FORCE,
    channels::ENGINE_TORQUE,
];
/// Position of the inertial force in [`INPUTS`].
pub(super) const INERTIAL: usize = 2;
/// The response mapped.
pub(super) const OUTPUT: &str = channels::MOUNT_DEFORMATION[0];

/// The files the run-up writes.
pub(super) const FILES: [&str; 6] = [
    "runup_map.csv",
    "runup_order2.csv",
    "runup_deformation.svg",
    "runup_rpm_map.svg",
    "runup_order2.svg",
    "runup_order2_shares.svg",
];

/// What the run-up found.
pub(super) struct RunUpStudy {
    /// RK4 steps of the run-up.
    pub(super) steps: u64,
    /// Width of the rpm bins, rpm (50, coarser for a short run so that every bin holds
    /// enough segments).
    pub(super) rpm_step: f64,
    /// Largest relative error of the tacho's speed against the true one after the first two
    /// revolutions.
    pub(super) speed_error: f64,
    /// The map of the mount-1 deformation on [`INPUTS`].
    pub(super) map: RpmMapResult,
    /// Per bin: centre, the order-2 frequency line read, and each input's share of the
    /// output spectrum there (coherent output spectrum / output spectrum), then the noise's;
    /// NaN for a bin without analysis.
    pub(super) shares: Vec<(f64, f64, [f64; 5])>,
    /// The inertial force's second-order cut: bin centre, RMS (N), the known RMS of the bin
    /// (the power mean of `4·m_r·r·λ·ω²/√2` over its samples, N), blocks.
    pub(super) cut: Vec<(f64, f64, f64, usize)>,
    /// Largest relative error of the cut against the known RMS, first and last bin left out.
    pub(super) cut_error: f64,
    /// Revolutions per order-tracking block.
    pub(super) revolutions: usize,
    /// Mount-1 deformation against speed: min/max per block of samples.
    pub(super) envelope: Vec<(f64, f64, f64)>,
}

/// Speed ranges (first and last bin centre) of consecutive bins where the inertial force
/// supplies more than half of the response spectrum at the second order.
pub(super) fn dominant_ranges(study: &RunUpStudy) -> Vec<(f64, f64)> {
    let mut ranges: Vec<(f64, f64)> = Vec::new();
    let mut open = false;
    for &(rpm, _, shares) in &study.shares {
        if shares[INERTIAL] > 0.5 {
            match ranges.last_mut() {
                Some(last) if open => last.1 = rpm,
                _ => ranges.push((rpm, rpm)),
            }
            open = true;
        } else {
            open = false;
        }
    }
    ranges
}

/// The run-up's steps: 2 s per 50 rpm at the default length, scaled with `--steps`.
pub(super) fn steps(params: &Params, steps: u64) -> u64 {
    let full = SWEEP.default_steps(params.simulation.dt_s);
    let default = params.simulation.steps.max(1);
    ((full as f64 * steps as f64 / default as f64).round() as u64).max(1)
}

/// Simulate the run-up and analyse it with the study's Welch plan.
pub(super) fn run_up(params: &Params, seed: u64, steps: u64, welch: &Welch) -> Result<RunUpStudy> {
    let (data, tacho, truth, dt) = simulate(params, seed, steps)?;
    let fs = 1.0 / dt;
    let len = truth.len();
    let rpm = tacho_rpm(&tacho, fs, 1, None).context("run-up: tacho")?;
    // After the first two revolutions: the speed is exact from the second crossing on.
    let mut revolutions = 0.0;
    let mut speed_error: f64 = 0.0;
    for n in 0..len {
        revolutions += truth[n] / 60.0 * dt;
        if revolutions > 2.0 {
            speed_error = speed_error.max((rpm[n] / truth[n] - 1.0).abs());
        }
    }
    drop(tacho);

    // The rpm map: 50-rpm bins, coarser when the run is too short for eight segments a bin.
    let settings = welch.settings();
    let segments = settings.segments_in(len);
    let per_bin = segments as f64 / ((SWEEP.end_rpm - SWEEP.start_rpm) / 50.0);
    let rpm_step = 50.0 * (8.0 / per_bin).ceil().max(1.0);
    let channels: Vec<&[f64]> = data.iter().map(Vec::as_slice).collect();
    let request = RpmMapRequest {
        rpm_step,
        range: Some((SWEEP.start_rpm, SWEEP.end_rpm)),
    };
    let map = rpm_map(welch, &channels, &rpm, &request).context("run-up")?;
    let inputs: Vec<usize> = (0..INPUTS.len()).collect();
    let bins = analyse_map(map, settings, &inputs, INPUTS.len(), 0.95).context("run-up")?;
    let frequencies = settings.frequencies();
    let shares = bins
        .iter()
        .map(|bin| order_shares(bin, &frequencies))
        .collect();
    let map = RpmMapResult {
        source: "run-up".to_string(),
        inputs: INPUTS.iter().map(|s| s.to_string()).collect(),
        output: OUTPUT.to_string(),
        axis: "frequency_hz",
        frequencies,
        bins,
    };

    // The second-order cut of the inertial force, against its amplitude 4·m_r·r·λ·ω².
    let (cut, revolutions) = order_cut(params, channels[INERTIAL], &rpm, &truth, dt, rpm_step)?;
    let inner = if cut.len() > 2 {
        &cut[1..cut.len() - 1]
    } else {
        &cut[..]
    };
    let cut_error = inner
        .iter()
        .filter(|c| c.1.is_finite())
        .map(|c| (c.1 / c.2 - 1.0).abs())
        .fold(0.0, f64::max);

    let envelope = envelope(&data[INPUTS.len()], &truth);
    Ok(RunUpStudy {
        steps,
        rpm_step,
        speed_error,
        map,
        shares,
        cut,
        cut_error,
        revolutions,
        envelope,
    })
}

/// The run-up simulated: the excitations and the response (in [`INPUTS`] order, then
/// [`OUTPUT`]), the tacho, the true speed, and the time step.
#[allow(clippy::type_complexity)]
fn simulate(
    params: &Params,
    seed: u64,
    steps: u64,
) -> Result<(Vec<Vec<f64>>, Vec<f64>, Vec<f64>, f64)> {
    let mut options = Options::new(params, MountKind::Classic);
    options.seed = seed;
    options.steps = steps;
    options.run_up = Some(SWEEP);
    let dt = options.dt_s;
    let simulation = Simulation::new(params, options).map_err(|err| anyhow!("run-up: {err}"))?;
    let len = usize::try_from(steps).unwrap_or(usize::MAX);
    let mut data: Vec<Vec<f64>> = (0..INPUTS.len() + 1)
        .map(|_| Vec::with_capacity(len))
        .collect();
    let mut tacho = Vec::with_capacity(len);
    let mut truth = Vec::with_capacity(len);
    let summary = simulation.run(|s: &Sample| -> Result<()> {
        for (channel, value) in data.iter_mut().zip([
            s.frame_z_m,
            s.frame_roll_rad,
            s.inertial_force_n,
            s.engine_torque_nm,
            s.mount_deformation_m[0],
        ]) {
            channel.push(value);
        }
        tacho.push(s.tacho_v);
        truth.push(s.engine_speed_rpm);
        Ok(())
    })?;
    if !summary.is_finite() {
        bail!("run-up: the simulation diverged (non-finite state); check the parameters");
    }
    Ok((data, tacho, truth, dt))
}

/// The second-order cut of `force` (at step `dt`, speed `rpm` from the tacho, `truth` the
/// true speed) per bin of `rpm_step`, with the known RMS of each bin; and the revolutions
/// per block used.
#[allow(clippy::type_complexity)]
fn order_cut(
    params: &Params,
    force: &[f64],
    rpm: &[f64],
    truth: &[f64],
    dt: f64,
    rpm_step: f64,
) -> Result<(Vec<(f64, f64, f64, usize)>, usize)> {
    let fs = 1.0 / dt;
    let len = truth.len();
    // Blocks of 16 revolutions, fewer (down to 4) when a bin holds under 32 revolutions at
    // the start of a fast sweep, so that every bin gets blocks of its own speed.
    let duration = len as f64 * dt;
    let bin_seconds = duration * rpm_step / (SWEEP.end_rpm - SWEEP.start_rpm);
    let bin_revolutions = bin_seconds * SWEEP.start_rpm / 60.0;
    let revolutions = if bin_revolutions >= 32.0 {
        16
    } else {
        (bin_revolutions / 2.0).floor().clamp(4.0, 16.0) as usize
    };
    let domain = angle_resample(&[force], rpm, fs, 128).context("run-up")?;
    let cuts = order_cuts(
        &domain,
        &OrderRequest {
            orders: vec![ORDER],
            rpm_step,
            range: Some((SWEEP.start_rpm, SWEEP.end_rpm)),
            revolutions,
            amplitude: Amplitude::Rms,
        },
    )
    .context("run-up")?;
    // The known RMS of each bin: the power mean of 4·m_r·r·λ·ω(t)²/√2 over the samples whose
    // true speed falls in the bin.
    let engine = &params.engine;
    let factor = 4.0 * engine.reduced_mass_kg * engine.crank_radius_m * engine.crank_ratio;
    let first_bin = miso_orders::rpm_bin(cuts.rpm.first().copied().unwrap_or(0.0), rpm_step);
    let mut power = vec![(0.0, 0usize); cuts.rpm.len()];
    for &r in truth {
        let b = miso_orders::rpm_bin(r, rpm_step) - first_bin;
        if let Some(slot) = usize::try_from(b).ok().and_then(|b| power.get_mut(b)) {
            let omega = r * std::f64::consts::PI / 30.0;
            let rms = factor * omega * omega / std::f64::consts::SQRT_2;
            slot.0 += rms * rms;
            slot.1 += 1;
        }
    }
    let cut: Vec<(f64, f64, f64, usize)> = cuts
        .rpm
        .iter()
        .enumerate()
        .map(|(b, &r)| {
            let known = (power[b].0 / power[b].1 as f64).sqrt();
            (r, cuts.cuts[0][0][b], known, cuts.blocks[b])
        })
        .collect();
    Ok((cut, revolutions))
}

/// Min/max of `deformation` per block of samples, against the block's mean true speed.
fn envelope(deformation: &[f64], truth: &[f64]) -> Vec<(f64, f64, f64)> {
    let len = truth.len();
    // Deformation against speed: min/max per block.
    let block = len.div_ceil(plot_columns()).max(1);
    deformation
        .chunks(block)
        .zip(truth.chunks(block))
        .map(|(d, r)| {
            let (lo, hi) = d
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                    (lo.min(v), hi.max(v))
                });
            (r.iter().sum::<f64>() / r.len() as f64, lo, hi)
        })
        .collect()
}

fn plot_columns() -> usize {
    super::simulation::ENVELOPE_COLUMNS
}

/// The shares of the output spectrum at the second order of bin `bin`: the frequency line
/// nearest `2·rpm/60`, each input's coherent output spectrum and the noise spectrum divided
/// by the output spectrum there (they add up to 1).
fn order_shares(bin: &BinAnalysis, frequencies: &[f64]) -> (f64, f64, [f64; 5]) {
    let target = ORDER * bin.rpm / 60.0;
    let k = frequencies
        .iter()
        .enumerate()
        .min_by(|a, b| (a.1 - target).abs().total_cmp(&(b.1 - target).abs()))
        .map(|(k, _)| k)
        .unwrap_or(0);
    let mut shares = [f64::NAN; 5];
    if let Some((miso, _)) = &bin.result {
        let total = miso.output_psd[k];
        for (i, share) in shares.iter_mut().take(INPUTS.len()).enumerate() {
            *share = miso.coherent_output_psd[i][k] / total;
        }
        shares[4] = miso.noise_psd[k] / total;
    }
    (bin.rpm, frequencies[k], shares)
}

/// Write the run-up's CSVs and figures into `out`.
pub(super) fn write_files(out: &Path, study: &RunUpStudy) -> Result<()> {
    write_atomically(&out.join("runup_map.csv"), |w| write_map_csv(&study.map, w))?;
    write_atomically(&out.join("runup_order2.csv"), |w| write_order_csv(study, w))?;
    let mut deformation = plot::runup_panel(
        format!(
            "run-up {:.0} → {:.0} rpm, classic mounts: deformation of mount 1 (min/max per block)",
            SWEEP.start_rpm, SWEEP.end_rpm
        ),
        "mount-1 deformation Δ_1 (m)",
        &[SWEEP.start_rpm, SWEEP.end_rpm],
        0.0,
    );
    let points = study
        .envelope
        .iter()
        .flat_map(|&(r, lo, hi)| [(r, lo), (r, hi)])
        .collect();
    deformation
        .series
        .push(Series::new(OUTPUT, points, colour(0)));
    plot::line_plot(
        &out.join("runup_deformation.svg"),
        plot::SIZE,
        &[deformation],
    )?;

    let plot = map_plot(
        &study.map,
        OUTPUT,
        &MapPlotOptions {
            rpm_step: study.rpm_step,
            order_domain: false,
            order_lines: vec![2.0, 4.0],
            max_frequency: Some(200.0),
            db_range: 60.0,
        },
    );
    plot::rpm_map_plot(&out.join("runup_rpm_map.svg"), &plot)?;

    let rpm: Vec<f64> = study.cut.iter().map(|c| c.0).collect();
    let mut cut = plot::runup_panel(
        "second-order cut of the inertial force (RMS)",
        "inertial force, order 2, RMS (N)",
        &rpm,
        study.rpm_step,
    );
    cut.series.push(Series::new(
        format!(
            "order tracking (angle resampled, {} revolutions a block)",
            study.revolutions
        ),
        study.cut.iter().map(|c| (c.0, c.1)).collect(),
        colour(0),
    ));
    cut.series.push(Series::dashed(
        "known: power mean of 4·m_r·r·λ·ω²/√2 over the bin",
        study.cut.iter().map(|c| (c.0, c.2)).collect(),
        colour(6),
    ));
    plot::line_plot(&out.join("runup_order2.svg"), plot::SIZE, &[cut])?;

    let rpm: Vec<f64> = study.shares.iter().map(|s| s.0).collect();
    let mut shares = plot::runup_panel(
        "mount-1 deformation at the second order: share of each excitation",
        "share of the output spectrum (-)",
        &rpm,
        study.rpm_step,
    );
    shares.y_range = Some((0.0, 1.05));
    for (i, name) in INPUTS.iter().enumerate() {
        shares.series.push(Series::new(
            format!("{} {name}", LETTERS[i]),
            study.shares.iter().map(|s| (s.0, s.2[i])).collect(),
            colour(i),
        ));
    }
    shares.series.push(Series::dashed(
        "noise (not explained)",
        study.shares.iter().map(|s| (s.0, s.2[4])).collect(),
        colour(7),
    ));
    plot::line_plot(&out.join("runup_order2_shares.svg"), plot::SIZE, &[shares])
}

fn write_order_csv(study: &RunUpStudy, w: &mut dyn Write) -> Result<()> {
    let mut header = vec![
        "rpm".to_string(),
        "inertial_force_order_2_rms_n".into(),
        "inertial_force_order_2_known_rms_n".into(),
        "blocks".into(),
        "order_2_frequency_hz".into(),
    ];
    header.extend(INPUTS.iter().map(|x| format!("share_{x}")));
    header.push("share_noise".into());
    writeln!(w, "{}", header.join(","))?;
    for (cut, share) in study.cut.iter().zip(&study.shares) {
        let mut line = String::new();
        push_float(&mut line, cut.0);
        for value in [cut.1, cut.2] {
            line.push(',');
            push_float(&mut line, value);
        }
        line.push_str(&format!(",{}", cut.3));
        for &value in std::iter::once(&share.1).chain(&share.2) {
            line.push(',');
            push_float(&mut line, value);
        }
        writeln!(w, "{line}")?;
    }
    Ok(())
}

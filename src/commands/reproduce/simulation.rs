//! The two simulated runs: the samples stream from the simulator into two Welch
//! accumulators and the plot envelopes; and the two-mount variant, of which only the summary
//! is kept.

use super::channels::{CHANNELS, NONLINEAR_CHANNELS};
use crate::render::plot::Envelope;
use anyhow::{anyhow, bail, Result};
use indicatif::ProgressBar;
use miso_sim::{mount_mask, MountKind, Options, Params, Sample, Simulation, Summary};
use miso_spectral::SpectralMatrix;
use std::sync::Arc;

/// Samples per pixel column of the time-series figures: about this many columns.
pub(super) const ENVELOPE_COLUMNS: usize = 1500;

/// One simulated run with its spectral matrix and plot envelopes.
pub(super) struct Run {
    /// `classic` or `hydraulic`.
    pub(super) name: &'static str,
    /// Which mounts were hydraulic.
    pub(super) mounts: [MountKind; 4],
    pub(super) summary: Summary,
    /// A(52 s), when the run is at least 52 s long.
    pub(super) energy_at_52_s: Option<f64>,
    pub(super) matrix: Arc<SpectralMatrix>,
    /// Spectral matrix of [`NONLINEAR_CHANNELS`].
    pub(super) nonlinear: Arc<SpectralMatrix>,
    pub(super) heat_flux: Envelope,
    pub(super) heat_energy: Envelope,
}

/// Simulate one mount configuration, streaming the samples into the spectral accumulator
/// and the plot envelopes.
pub(super) fn simulate(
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

/// The sensitivity run: hydraulic damping on one mount per side only (mounts 1 and 2,
/// docs/model.md); only its summary is kept.
pub(super) fn two_mounts(
    params: &Params,
    seed: u64,
    steps: u64,
    progress: &ProgressBar,
) -> Result<Summary> {
    let mut options = Options::new(params, MountKind::Classic);
    options.mounts = mount_mask(&[1, 2], "two-mount variant")?;
    options.seed = seed;
    options.steps = steps;
    let simulation = Simulation::new(params, options)?;
    let tick = 1 << 14;
    let summary = simulation.run(|sample: &Sample| {
        if sample.step % tick == tick - 1 {
            progress.inc(tick);
        }
        Ok::<(), std::convert::Infallible>(())
    });
    match summary {
        Ok(summary) => Ok(summary),
        Err(never) => match never {},
    }
}

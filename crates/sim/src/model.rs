//! The 2-DOF bounce/roll powertrain on four mounts, integrated by classic RK4.

use crate::lanes::{F64x4, Lanes};
use crate::params::{check_dt, check_steps, mount_mask, MountKind, Params};

use crate::SimError;
use std::convert::Infallible;

mod step;

/// Which of the four excitations act (all by default; tests switch them off).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Excitations {
    /// Frame vertical displacement Z0 (eq. 11).
    pub frame_z: bool,
    /// Frame roll φ0 (assumed, docs/model.md).
    pub frame_roll: bool,
    /// Second-order inertial force F_in (eq. 8) and its moment (eq. 9).
    pub inertial_force: bool,
    /// Engine torque reaction M_t (eq. 10).
    pub engine_torque: bool,
}

impl Excitations {
    /// All four excitations, as in the paper.
    pub const ALL: Self = Self {
        frame_z: true,
        frame_roll: true,
        inertial_force: true,
        engine_torque: true,
    };
    /// No excitation: free vibration from the initial state.
    pub const NONE: Self = Self {
        frame_z: false,
        frame_roll: false,
        inertial_force: false,
        engine_torque: false,
    };
}

/// State of the powertrain: bounce Z and roll φ with their rates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    /// Bounce Z of the centre of gravity, m.
    pub z_m: f64,
    /// Bounce velocity Z', m/s.
    pub z_rate_m_per_s: f64,
    /// Roll angle φ, rad.
    pub roll_rad: f64,
    /// Roll rate φ', rad/s.
    pub roll_rate_rad_per_s: f64,
}

impl State {
    fn to_array(self) -> [f64; 4] {
        [
            self.z_m,
            self.z_rate_m_per_s,
            self.roll_rad,
            self.roll_rate_rad_per_s,
        ]
    }
}

/// How to run the model: mount types, seed, time step, length, excitations, initial state.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Type of mounts 1-4 (Table 2 numbering).
    pub mounts: [MountKind; 4],
    /// Seed of the three random excitation streams.
    pub seed: u64,
    /// RK4 time step, s.
    pub dt_s: f64,
    /// Number of RK4 steps (= number of samples).
    pub steps: u64,
    /// Which excitations act.
    pub excitations: Excitations,
    /// State at t = 0 (the paper starts at rest).
    pub initial_state: State,
    /// A linear sweep of the engine speed over the record instead of `engine.speed_rpm`.
    pub run_up: Option<RunUp>,
}

/// A linear sweep of the engine speed over the whole record, `steps·dt`.
///
/// The speed is `n(t) = n0 + (n1 − n0)·t/T` (rpm, `T = steps·dt`) and the crank angle its
/// integral, `θ(t) = 2π/60·(n0·t + (n1 − n0)·t²/(2T))`; the inertial force follows it,
/// `F_in = 4·m_r·r·ω(t)²·λ·cos 2θ(t)` with `ω = 2π·n/60`.
///
/// ```
/// use miso_sim::model::RunUp;
/// let sweep = RunUp { start_rpm: 800.0, end_rpm: 2400.0 };
/// // 2 s per 50 rpm by default: 64 s at dt = 1e-4 s.
/// assert_eq!(sweep.default_steps(1e-4), 640_000);
/// assert_eq!(sweep.speed_rpm(32.0, 64.0), 1600.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunUp {
    /// Speed at t = 0, rpm.
    pub start_rpm: f64,
    /// Speed at the end of the record, rpm.
    pub end_rpm: f64,
}

impl RunUp {
    /// Seconds of record per rpm of sweep in the default length (2 s per 50 rpm).
    pub const SECONDS_PER_RPM: f64 = 2.0 / 50.0;

    /// Check that both speeds are finite and positive.
    pub fn validate(&self) -> Result<(), SimError> {
        for (name, value) in [
            ("run_up.start_rpm", self.start_rpm),
            ("run_up.end_rpm", self.end_rpm),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SimError::invalid(
                    name,
                    format!("the engine speed must be positive, got {value}"),
                ));
            }
        }
        Ok(())
    }

    /// The default number of steps: 2 s per 50 rpm of sweep (at least one step), so that
    /// each 50-rpm bin holds about nine Welch segments of 4096 samples at 10 kHz.
    pub fn default_steps(&self, dt_s: f64) -> u64 {
        let seconds = (self.end_rpm - self.start_rpm).abs() * Self::SECONDS_PER_RPM;
        ((seconds / dt_s).round() as u64).max(1)
    }

    /// Speed at time `t_s` of a record of `duration_s`, rpm.
    pub fn speed_rpm(&self, t_s: f64, duration_s: f64) -> f64 {
        self.start_rpm + (self.end_rpm - self.start_rpm) * (t_s / duration_s)
    }

    /// Crank angle at time `t_s` of a record of `duration_s`, in revolutions.
    pub fn revolutions(&self, t_s: f64, duration_s: f64) -> f64 {
        (self.start_rpm * t_s + (self.end_rpm - self.start_rpm) * t_s * t_s / (2.0 * duration_s))
            / 60.0
    }
}

/// The tacho voltage of a once-per-revolution pulse, 0 / 5 V, high for the first 1/20 of
/// each revolution: at crank angle `revolutions` (in revolutions) sampled every
/// `revolutions_per_sample`.
///
/// Each edge is a linear ramp two samples long centred on the edge angle (an analogue
/// sensor's finite rise time, sampled), so the 2.5 V crossing interpolated between the two
/// samples around it falls on the edge itself: the rising edge at θ = 0 mod 2π.
///
/// ```
/// use miso_sim::model::tacho_v;
/// assert_eq!(tacho_v(3.02, 0.004), 5.0);
/// assert_eq!(tacho_v(3.5, 0.004), 0.0);
/// assert_eq!(tacho_v(3.0, 0.004), 2.5);
/// ```
pub fn tacho_v(revolutions: f64, revolutions_per_sample: f64) -> f64 {
    const HIGH_V: f64 = 5.0;
    const WIDTH_REV: f64 = 1.0 / 20.0;
    let wrap = |x: f64| x - x.round();
    let phase = revolutions - revolutions.floor();
    let ramp = 2.0 * revolutions_per_sample;
    let rising = (0.5 + wrap(phase) / ramp).clamp(0.0, 1.0);
    let falling = (0.5 - wrap(phase - WIDTH_REV) / ramp).clamp(0.0, 1.0);
    HIGH_V * rising.min(falling)
}

impl Options {
    /// The paper's run for one mount type: dt and steps from `params.simulation`, all
    /// excitations, start at rest, seed 1. `Hydraulic` makes the mounts listed in
    /// `params.simulation.hydraulic_mounts` hydraulic (all four in `data/fap1314.toml`).
    pub fn new(params: &Params, kind: MountKind) -> Self {
        let mounts = match kind {
            MountKind::Classic => [MountKind::Classic; 4],
            MountKind::Hydraulic => mount_mask(
                &params.simulation.hydraulic_mounts,
                "simulation.hydraulic_mounts",
            )
            .expect("validated parameters"),
        };
        Self {
            mounts,
            seed: 1,
            dt_s: params.simulation.dt_s,
            steps: params.simulation.steps,
            excitations: Excitations::ALL,
            initial_state: State::default(),
            run_up: None,
        }
    }
}

/// One output sample: the state of step n at `time_s = n·dt` and the heat of step n.
///
/// Instantaneous quantities (frame, forces, deformations, body) are at `time_s`; the heat
/// fluxes are the RK4-stage averages over `[time_s, time_s + dt]`, and `heat_energy_j` is
/// A(time_s + dt), the mount work up to the end of the step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Step index n.
    pub step: u64,
    /// Time t = n·dt, s.
    pub time_s: f64,
    /// Frame vertical displacement Z0 (eq. 11), m.
    pub frame_z_m: f64,
    /// Frame roll φ0, rad.
    pub frame_roll_rad: f64,
    /// Inertial force F_in(t) (eq. 8), N.
    pub inertial_force_n: f64,
    /// Engine torque reaction M_t of this step (eq. 10), N·m.
    pub engine_torque_nm: f64,
    /// Heat flux `P = Σ F_i·Δ'_i` (eq. 12), RK4-stage mean over the step, W.
    pub heat_flux_w: f64,
    /// Body bounce Z, m.
    pub body_z_m: f64,
    /// Body roll φ, rad.
    pub body_roll_rad: f64,
    /// Mount deformations Δ_i (eq. 6), m.
    pub mount_deformation_m: [f64; 4],
    /// Mount forces F_i (eq. 4 + eq. 5), N.
    pub mount_force_n: [f64; 4],
    /// Mount heat fluxes F_i·Δ'_i, RK4-stage mean over the step, W.
    pub mount_heat_flux_w: [f64; 4],
    /// Cumulative mount work A(t + dt) (eq. 12), J.
    pub heat_energy_j: f64,
    /// Engine speed at `time_s`, rpm.
    pub engine_speed_rpm: f64,
    /// Once-per-revolution tacho at `time_s`, V (see [`tacho_v`]).
    pub tacho_v: f64,
}

/// Totals and statistics of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Number of steps.
    pub steps: u64,
    /// Time step, s.
    pub dt_s: f64,
    /// Simulated duration T = steps·dt, s.
    pub duration_s: f64,
    /// Mount work A(T) = ∫ Σ F_i·Δ'_i dt (eq. 12), elastic and damping, J.
    pub heat_energy_j: f64,
    /// Work of the damping forces alone, ∫ Σ F_a,i·Δ'_i dt, J (the truly dissipated part).
    pub damping_energy_j: f64,
    /// Mean heat flux A(T)/T (eq. 13), W.
    pub mean_heat_flux_w: f64,
    /// Standard deviation of the per-step heat flux (population, 1/N), W: the paper's
    /// "effective value" (Table 5; it is below the paper's own mean, so not an RMS).
    pub std_heat_flux_w: f64,
    /// Root mean square of the per-step heat flux, W.
    pub rms_heat_flux_w: f64,
    /// Smallest per-step heat flux, W.
    pub min_heat_flux_w: f64,
    /// Largest per-step heat flux, W.
    pub max_heat_flux_w: f64,
    /// State at t = T.
    pub final_state: State,
}

impl Summary {
    /// Whether the run stayed finite (a diverging run, e.g. from an absurd dt, is not).
    pub fn is_finite(&self) -> bool {
        let s = self.final_state;
        [
            self.heat_energy_j,
            self.std_heat_flux_w,
            self.rms_heat_flux_w,
            s.z_m,
            s.z_rate_m_per_s,
            s.roll_rad,
            s.roll_rate_rad_per_s,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// sin and cos of `x` from IEEE basic operations only (reduction to [−π, π], halving to
/// |x| ≤ 1/16, Taylor series, double-angle formulas), so the inertial-force phase is the same
/// on every platform; the platform `libm` is not correctly rounded.
pub fn sin_cos(x: f64) -> (f64, f64) {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut y = x - two_pi * (x / two_pi).round();
    let mut halvings = 0;
    while y.abs() > 0.0625 {
        y *= 0.5;
        halvings += 1;
    }
    let y2 = y * y;
    let mut sin = y
        * (1.0
            - y2 / 6.0
                * (1.0 - y2 / 20.0 * (1.0 - y2 / 42.0 * (1.0 - y2 / 72.0 * (1.0 - y2 / 110.0)))));
    let mut cos = 1.0
        - y2 / 2.0
            * (1.0
                - y2 / 12.0
                    * (1.0
                        - y2 / 30.0 * (1.0 - y2 / 56.0 * (1.0 - y2 / 90.0 * (1.0 - y2 / 132.0)))));
    for _ in 0..halvings {
        let (s, c) = (sin, cos);
        sin = 2.0 * s * c;
        cos = c * c - s * s;
    }
    (sin, cos)
}

const ONE_SIXTH: f64 = 1.0 / 6.0;
const ONE_THIRD: f64 = 1.0 / 3.0;

/// The mount-force coefficients of eq. 4 and 5 as lanes.
struct ForceCoefficients<V> {
    c1: V,
    c2: V,
    c3: V,
    k1: V,
    k2: V,
}

/// A configured run of the model: parameters reduced to coefficients, plus [`Options`].
///
/// Equations (paper numbers; docs/model.md for the reading):
/// - deformation of mount i, eq. 6/7: `Δ_i = Z − Z0 − b_i(φ − φ0)`,
///   `Δ'_i = Z' − Z0' − b_i(φ' − φ0')`;
/// - mount force, eq. 4 + 5: `F_i = c1Δ + c2Δ² + c3Δ³ + k1Δ' + k2Δ'²·sign(Δ')`;
/// - bounce, eq. 2: `M Z'' = −Σ F_i + F_in cos γ`;
/// - roll, eq. 3: `I φ'' = Σ b_i F_i + b_E F_in cos γ + M_t`, where `b_E F_in cos γ` is the
///   x component of the moment `(a_E, b_E, c_E) × (−F_in sin γ, 0, F_in cos γ)` of eq. 9
///   (the sign `+Σ b_i F_i` follows from ∂Δ_i/∂φ = −b_i);
/// - excitations: `Z0 = A_z(u − 0.5)` (eq. 11) and `φ0 = A_φ(u' − 0.5)` drawn every step and
///   linear in between (so `Z0'` is the finite difference over the step);
///   `F_in = 4 m_r r ω² λ cos 2ωt` (eq. 8, with the `r` the printed equation drops);
///   `M_t = −M_e i0 im (0.95 + 0.1u'')` (eq. 10), constant over a step;
/// - heat flux, eq. 12: `P = Σ F_i Δ'_i`, averaged over the RK4 stages with weights
///   1-2-2-1/6 (exactly the RK4 integral of A as a fifth state), `A(t) = ∫ P dt`.
///
/// The RK4 stages are evaluated in mount coordinates: the intermediate mount rates are
/// `v_i + h·(free_i − Σ_j G_ij F_j)` with the mobility `G_ij = 1/M + b_i b_j / I`, which is
/// algebraically the same classic RK4 as on (Z, Z', φ, φ') but with a shorter dependency chain.
/// The mount state (body displacement and rate at each mount) is what the stages see; the
/// body state (Z, Z', φ, φ') is advanced alongside from the same stage forces and differs from
/// it only by rounding.
#[derive(Debug, Clone)]
pub struct Simulation {
    options: Options,
    mass_kg: f64,
    roll_inertia_kg_m2: f64,
    inverse_mass: f64,
    inverse_roll_inertia: f64,
    /// Mobility of the body at the mounts, `G_ij = 1/M + b_i b_j / I` (1/kg): the rate of
    /// change of mount i's deformation rate per newton of mount j's force.
    mobility: [F64x4; 4],
    lever_m: [f64; 4],
    c1: f64,
    c2: f64,
    c3: f64,
    k1: F64x4,
    k2: F64x4,
    inertial_amplitude_n: f64,
    /// `4·m_r·r·λ` (zero with the force off): the amplitude per ω², kg·m.
    inertial_factor_kg_m: f64,
    /// The constant engine speed, rpm (without a run-up).
    speed_rpm: f64,
    inertial_vertical_factor: f64,
    inertial_roll_arm_m: f64,
    /// cos and sin of the phase advance of cos 2ωt over half a step (2ω·dt/2).
    half_step_rotation: (f64, f64),
    torque_base_nm: f64,
    torque_random_nm: f64,
    frame_z_amplitude_m: f64,
    frame_roll_amplitude_rad: f64,
}

impl Simulation {
    /// Check `params` and `options` and precompute the model's coefficients.
    pub fn new(params: &Params, options: Options) -> Result<Self, SimError> {
        params.validate()?;
        check_dt(options.dt_s, "dt")?;
        check_steps(options.steps, "steps")?;
        if let Some(run_up) = &options.run_up {
            run_up.validate()?;
        }
        let state = options.initial_state.to_array();
        if !state.iter().all(|v| v.is_finite()) {
            return Err(SimError::invalid("initial_state", "must be finite"));
        }
        let mut k1 = [0.0; 4];
        let mut k2 = [0.0; 4];
        for (i, kind) in options.mounts.iter().enumerate() {
            let damping = match kind {
                MountKind::Classic => params.damping.classic,
                MountKind::Hydraulic => params.damping.hydraulic,
            };
            k1[i] = damping.k1_n_s_per_m;
            k2[i] = damping.k2_n_s2_per_m2;
        }
        let engine = &params.engine;
        let omega_rad_per_s = engine.speed_rpm * 2.0 * std::f64::consts::PI / 60.0;
        let (sin_gamma, cos_gamma) = sin_cos(engine.gamma_rad);
        let _ = sin_gamma; // the horizontal component −F_in sin γ has no DOF to act on
        let (half_sin, half_cos) = sin_cos(omega_rad_per_s * options.dt_s);
        let torque_scale = -engine.torque_nm * engine.final_drive_ratio * engine.gearbox_ratio;
        let ex = options.excitations;
        let on = |flag: bool| if flag { 1.0 } else { 0.0 };
        Ok(Self {
            mass_kg: params.powertrain.mass_kg,
            roll_inertia_kg_m2: params.powertrain.roll_inertia_kg_m2,
            inverse_mass: 1.0 / params.powertrain.mass_kg,
            inverse_roll_inertia: 1.0 / params.powertrain.roll_inertia_kg_m2,
            mobility: {
                let b = params.mounts.b_m;
                let (m, i) = (
                    params.powertrain.mass_kg,
                    params.powertrain.roll_inertia_kg_m2,
                );
                [0, 1, 2, 3].map(|col| F64x4([0, 1, 2, 3].map(|row| 1.0 / m + b[row] * b[col] / i)))
            },
            lever_m: params.mounts.b_m,
            c1: params.stiffness.c1_n_per_m,
            c2: params.stiffness.c2_n_per_m2,
            c3: params.stiffness.c3_n_per_m3,
            k1: F64x4(k1),
            k2: F64x4(k2),
            inertial_amplitude_n: on(ex.inertial_force)
                * 4.0
                * engine.reduced_mass_kg
                * engine.crank_radius_m
                * omega_rad_per_s
                * omega_rad_per_s
                * engine.crank_ratio,
            inertial_factor_kg_m: on(ex.inertial_force)
                * 4.0
                * engine.reduced_mass_kg
                * engine.crank_radius_m
                * engine.crank_ratio,
            speed_rpm: engine.speed_rpm,
            inertial_vertical_factor: cos_gamma,
            inertial_roll_arm_m: engine.attack_point_m[1],
            half_step_rotation: (half_cos, half_sin),
            torque_base_nm: on(ex.engine_torque) * torque_scale * engine.torque_base_factor,
            torque_random_nm: on(ex.engine_torque) * torque_scale * engine.torque_random_factor,
            frame_z_amplitude_m: on(ex.frame_z) * params.excitation.frame_z_amplitude_m,
            frame_roll_amplitude_rad: on(ex.frame_roll)
                * params.excitation.frame_roll_amplitude_rad,
            options,
        })
    }

    /// The options this simulation runs with.
    pub fn options(&self) -> &Options {
        &self.options
    }

    /// Elastic potential of one mount, `∫F_c dΔ = c1Δ²/2 + c2Δ³/3 + c3Δ⁴/4` (eq. 4), J.
    pub fn elastic_energy_j(&self, deformation_m: f64) -> f64 {
        let d = deformation_m;
        d * d * (self.c1 / 2.0 + d * (self.c2 / 3.0 + d * self.c3 / 4.0))
    }

    /// Mechanical energy of the powertrain with the frame at rest at zero: kinetic
    /// `M Z'²/2 + I φ'²/2` plus the elastic potential of the four mounts, J.
    pub fn mechanical_energy_j(&self, state: &State) -> f64 {
        let kinetic = 0.5 * self.mass_kg * state.z_rate_m_per_s * state.z_rate_m_per_s
            + 0.5 * self.roll_inertia_kg_m2 * state.roll_rate_rad_per_s * state.roll_rate_rad_per_s;
        let potential: f64 = self
            .lever_m
            .iter()
            .map(|b| self.elastic_energy_j(state.z_m - b * state.roll_rad))
            .sum();
        kinetic + potential
    }

    /// Mount forces (eq. 4 + 5) for deformations `d` and rates `v`: returns the total force
    /// and its damping part, per mount. `|Δ'|` clears the sign bit, so `k2Δ'|Δ'|` (=
    /// `k2Δ'²·sign(Δ')`) has no branch.
    #[inline(always)]
    fn mount_forces<V: Lanes>(c: &ForceCoefficients<V>, d: V, v: V) -> (V, V) {
        let elastic = d * (c.c1 + d * (c.c2 + d * c.c3));
        let damping = c.k1 * v + (c.k2 * v) * v.abs();
        (elastic + damping, damping)
    }

    /// Run without per-sample output and return the summary.
    pub fn summary(&self) -> Summary {
        match self.run(|_| Ok::<(), Infallible>(())) {
            Ok(summary) => summary,
            Err(never) => match never {},
        }
    }

    /// Run and hand every step's [`Sample`] to `sink`, in order; an error from the sink stops
    /// the run and is returned. Nothing is allocated per step.
    ///
    /// On x86-64 CPUs with AVX2 the same (generic) loop runs with the four mounts in one
    /// 256-bit register: the same IEEE operations in the same order, no fused multiply-add,
    /// so the results are bit-identical to the portable build; a test checks this.
    pub fn run<F, E>(&self, sink: F) -> Result<Summary, E>
    where
        F: FnMut(&Sample) -> Result<(), E>,
    {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, the only feature `run_avx2` is compiled for.
                return unsafe { self.run_avx2(sink) };
            }
        }
        self.run_portable(sink)
    }

    /// [`Simulation::run`] without the AVX2 dispatch (the portable code path).
    pub fn run_portable<F, E>(&self, sink: F) -> Result<Summary, E>
    where
        F: FnMut(&Sample) -> Result<(), E>,
    {
        self.run_loop::<F64x4, F, E>(sink)
    }

    /// The loop compiled for AVX2 with 256-bit lanes (no FMA: same operations, same
    /// rounding, same bits as [`Simulation::run_portable`]).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2<F, E>(&self, sink: F) -> Result<Summary, E>
    where
        F: FnMut(&Sample) -> Result<(), E>,
    {
        self.run_loop::<crate::lanes::avx2::Avx2F64x4, F, E>(sink)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_cos_agrees_with_libm() {
        for &x in &[
            0.0, 1e-9, 0.01, 0.0625, 0.3, 1.0, 2.5, -3.0, 10.0, 136.13, -1e3,
        ] {
            let (s, c) = sin_cos(x);
            assert!((s - x.sin()).abs() < 1e-13, "sin {x}: {s} vs {}", x.sin());
            assert!((c - x.cos()).abs() < 1e-13, "cos {x}: {c} vs {}", x.cos());
        }
    }

    #[test]
    fn inertial_force_phasor_tracks_the_cosine() {
        let params = Params::fap1314();
        let mut options = Options::new(&params, MountKind::Classic);
        options.steps = 200_000;
        let simulation = Simulation::new(&params, options).unwrap();
        let omega = params.engine.speed_rpm * std::f64::consts::PI / 30.0;
        let e = &params.engine;
        let amplitude = 4.0 * e.reduced_mass_kg * e.crank_radius_m * omega * omega * e.crank_ratio;
        let mut worst: f64 = 0.0;
        simulation
            .run(|sample| {
                let exact = amplitude * (2.0 * omega * sample.time_s).cos();
                worst = worst.max((sample.inertial_force_n - exact).abs());
                Ok::<(), Infallible>(())
            })
            .unwrap();
        assert!(worst < 1e-6 * amplitude, "worst phase error {worst} N");
    }

    #[test]
    fn mount_lists_are_checked() {
        assert_eq!(
            mount_mask(&[1, 3], "x").unwrap(),
            [
                MountKind::Hydraulic,
                MountKind::Classic,
                MountKind::Hydraulic,
                MountKind::Classic
            ]
        );
        assert!(mount_mask(&[0], "x").is_err());
        assert!(mount_mask(&[5], "x").is_err());
        assert!(mount_mask(&[2, 2], "x").is_err());
        assert_eq!(mount_mask(&[], "x").unwrap(), [MountKind::Classic; 4]);
    }
}

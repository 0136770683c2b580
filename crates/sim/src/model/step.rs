//! The loop of [`Simulation::run`]: one RK4 step of the model at the four mounts, as lanes
//! (one lane per mount), and the run's statistics.

use super::{sin_cos, tacho_v, RunUp};
use super::{ForceCoefficients, Sample, Simulation, State, Summary, ONE_SIXTH, ONE_THIRD};
use crate::lanes::Lanes;
use crate::rng::{next_unit, stream, Pcg32, Stream};

/// The constants of a run's loop: step fractions, levers, mobilities and the scales of the
/// body update, as lanes.
struct Constants<V> {
    dt: f64,
    half: f64,
    sixth: f64,
    third: f64,
    /// The levers `b_i` of the mounts.
    b: V,
    /// Columns of h·G, dt·G and dt/6·G (G is symmetric, so its columns are its rows).
    mobility_half: [V; 4],
    mobility_full: [V; 4],
    mobility_sixth: [V; 4],
    coefficients: ForceCoefficients<V>,
    body_z_scale: V,
    body_z_rate_scale: V,
    body_roll_scale: V,
    body_roll_rate_scale: V,
    body_roll_load_scale: V,
    body_roll_rate_load_scale: V,
}

/// What the loop carries from one step to the next.
///
/// `x` and `u` are the body displacement and rate at the mounts (the state the stages are
/// evaluated on), `v1` the first stage's mount deformation rate. The body (eq. 2, 3) is kept
/// as four lanes whose sum is the body coordinate (the lane-wise update is linear), so no
/// per-step horizontal sums are needed.
#[derive(Clone, Copy)]
struct LaneState<V> {
    x: V,
    u: V,
    v1: V,
    body_z: V,
    body_z_rate: V,
    body_roll: V,
    body_roll_rate: V,
}

/// The frame displacement at the mounts over one step (linear within it), and its rate over
/// the next step.
struct FrameStep<V> {
    start: V,
    middle: V,
    end: V,
    rate_next: V,
}

/// What a step gives besides the next state: the first stage's deformations and forces, the
/// heat flux per mount (RK4-weighted) and the damping work of the step.
struct StepOutput<V> {
    deformation: V,
    force: V,
    mount_heat_flux: V,
    damping_work: V,
}

/// The random excitations of a run, each from its own stream of the seed: the frame's
/// bounce and roll samples (eq. 11, `A(u − 0.5)`) and the engine torque (eq. 10).
struct Draws<'a> {
    simulation: &'a Simulation,
    frame_z: Pcg32,
    frame_roll: Pcg32,
    torque: Pcg32,
    torque_on: bool,
}

impl<'a> Draws<'a> {
    fn new(simulation: &'a Simulation) -> Self {
        let seed = simulation.options.seed;
        Draws {
            simulation,
            frame_z: stream(seed, Stream::FrameZ),
            frame_roll: stream(seed, Stream::FrameRoll),
            torque: stream(seed, Stream::EngineTorque),
            torque_on: simulation.torque_random_nm != 0.0 || simulation.torque_base_nm != 0.0,
        }
    }

    /// The next frame sample `(Z0, φ0)`.
    #[inline(always)]
    fn frame(&mut self) -> (f64, f64) {
        let draw = |rng: &mut Pcg32, amplitude: f64| {
            if amplitude == 0.0 {
                0.0
            } else {
                amplitude * (next_unit(rng) - 0.5)
            }
        };
        (
            draw(&mut self.frame_z, self.simulation.frame_z_amplitude_m),
            draw(
                &mut self.frame_roll,
                self.simulation.frame_roll_amplitude_rad,
            ),
        )
    }

    /// The next step's engine torque `M_t` (N·m).
    #[inline(always)]
    fn torque(&mut self) -> f64 {
        let s = self.simulation;
        if self.torque_on {
            s.torque_base_nm + s.torque_random_nm * next_unit(&mut self.torque)
        } else {
            0.0
        }
    }
}

/// The heat flux's extremes and shifted sums for its mean and variance (shift = the first
/// value, against cancellation).
struct FluxStatistics {
    shift: f64,
    sum: f64,
    sum_sq: f64,
    min: f64,
    max: f64,
}

impl FluxStatistics {
    fn new() -> Self {
        FluxStatistics {
            shift: 0.0,
            sum: 0.0,
            sum_sq: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }

    /// Add step `n`'s flux.
    #[inline(always)]
    fn push(&mut self, n: u64, heat_flux: f64) {
        if n == 0 {
            self.shift = heat_flux;
        }
        let centred = heat_flux - self.shift;
        self.sum += centred;
        self.sum_sq += centred * centred;
        // (A NaN flux leaves min and max as they are; the run is then not finite anyway.)
        self.min = if heat_flux < self.min {
            heat_flux
        } else {
            self.min
        };
        self.max = if heat_flux > self.max {
            heat_flux
        } else {
            self.max
        };
    }

    /// The standard deviation and the RMS of `count` values.
    fn std_and_rms(&self, count: f64) -> (f64, f64) {
        let mean_centred = self.sum / count;
        let variance = (self.sum_sq / count - mean_centred * mean_centred).max(0.0);
        let mean_flux = self.shift + mean_centred;
        (variance.sqrt(), (variance + mean_flux * mean_flux).sqrt())
    }
}

impl Simulation {
    /// The loop's constants for lanes `V`.
    #[inline(always)]
    fn constants<V: Lanes>(&self) -> Constants<V> {
        let dt = self.options.dt_s;
        let half = 0.5 * dt;
        let sixth = dt / 6.0;
        let sp = V::splat;
        let b = V::from_array(self.lever_m);
        let mobility = |scale: f64| {
            self.mobility
                .map(|column| V::from_array(column.0) * sp(scale))
        };
        Constants {
            dt,
            half,
            sixth,
            third: dt / 3.0,
            b,
            mobility_half: mobility(half),
            mobility_full: mobility(dt),
            mobility_sixth: mobility(sixth),
            coefficients: ForceCoefficients {
                c1: sp(self.c1),
                c2: sp(self.c2),
                c3: sp(self.c3),
                k1: V::from_array(self.k1.0),
                k2: V::from_array(self.k2.0),
            },
            body_z_scale: sp(dt * sixth * self.inverse_mass),
            body_z_rate_scale: sp(sixth * self.inverse_mass),
            body_roll_scale: sp(dt * sixth * self.inverse_roll_inertia) * b,
            body_roll_rate_scale: sp(sixth * self.inverse_roll_inertia) * b,
            body_roll_load_scale: sp(dt * sixth * self.inverse_roll_inertia),
            body_roll_rate_load_scale: sp(sixth * self.inverse_roll_inertia),
        }
    }

    /// External loads at a stage time: V = F_in cos γ (eq. 2) and R = b_E F_in cos γ + M_t
    /// (eq. 3, 9, 10).
    #[inline(always)]
    fn loads(&self, inertial_force: f64, torque: f64) -> (f64, f64) {
        let vertical = inertial_force * self.inertial_vertical_factor;
        (vertical, self.inertial_roll_arm_m * vertical + torque)
    }

    /// The mount-rate acceleration the loads cause, V/M − b_i R/I.
    #[inline(always)]
    fn load_acceleration<V: Lanes>(&self, b: V, (vertical, moment): (f64, f64)) -> V {
        V::splat(vertical * self.inverse_mass) - b * V::splat(moment * self.inverse_roll_inertia)
    }

    /// The inertial force at the start, middle and end of the step that starts at `time_s`,
    /// with the engine speed (rpm) and the revolutions at its start: from the rotated phasor
    /// `phases` (cos 2ωt at the three times) at constant speed, from the crank angle of the
    /// sweep in a run-up.
    #[inline(always)]
    fn inertial_forces(
        &self,
        run_up: Option<RunUp>,
        phases: [f64; 3],
        (time_s, half, dt, duration_s): (f64, f64, f64, f64),
    ) -> ([f64; 3], f64, f64) {
        match run_up {
            None => {
                let amplitude = self.inertial_amplitude_n;
                (
                    phases.map(|cos| amplitude * cos),
                    self.speed_rpm,
                    self.speed_rpm * time_s / 60.0,
                )
            }
            Some(sweep) => {
                let force = |t: f64| {
                    let omega = sweep.speed_rpm(t, duration_s) * (std::f64::consts::PI / 30.0);
                    let angle = sweep.revolutions(t, duration_s) * (2.0 * std::f64::consts::PI);
                    self.inertial_factor_kg_m * omega * omega * sin_cos(2.0 * angle).1
                };
                (
                    [force(time_s), force(time_s + half), force(time_s + dt)],
                    sweep.speed_rpm(time_s, duration_s),
                    sweep.revolutions(time_s, duration_s),
                )
            }
        }
    }

    /// One classic RK4 step carried out on the mount deformations and rates directly, and the
    /// body advanced from the same stage forces; `loads` at the start, middle and end.
    ///
    /// Stage k+1 sees the rate v1 + q_k, q_k = scale·(free acceleration − G·F_k), and the
    /// displacement of the RK4 intermediate state. `v1 + free_k` is formed before the forces
    /// are known, which keeps it off the dependency chain.
    #[inline(always)]
    fn advance<V: Lanes>(
        &self,
        k: &Constants<V>,
        s: &LaneState<V>,
        frame: &FrameStep<V>,
        [load_start, load_middle, load_end]: [(f64, f64); 3],
    ) -> (LaneState<V>, StepOutput<V>) {
        let sp = V::splat;
        let (dt, half, sixth) = (k.dt, k.half, k.sixth);
        let (x, u, v1) = (s.x, s.u, s.v1);
        let acceleration_start = self.load_acceleration(k.b, load_start);
        let acceleration_middle = self.load_acceleration(k.b, load_middle);
        let free_1 = sp(half) * acceleration_start;
        let free_2 = sp(half) * acceleration_middle;
        let free_3 = sp(dt) * acceleration_middle;
        let free_4 = sp(sixth) * self.load_acceleration(k.b, load_end);

        let d1 = x - frame.start;
        let (f1, damping1) = Self::mount_forces(&k.coefficients, d1, v1);
        let g1 = f1.times_columns(&k.mobility_half);
        let q1 = free_1 - g1;
        let v2 = (v1 + free_1) - g1;

        let offset_middle = x - frame.middle;
        let d2 = offset_middle + sp(half) * u;
        let (f2, damping2) = Self::mount_forces(&k.coefficients, d2, v2);
        let g2 = f2.times_columns(&k.mobility_half);
        let q2 = free_2 - g2;
        let v3 = (v1 + free_2) - g2;

        let d3 = offset_middle + sp(half) * (u + q1);
        let (f3, damping3) = Self::mount_forces(&k.coefficients, d3, v3);
        let g3 = f3.times_columns(&k.mobility_full);
        let q3 = free_3 - g3;
        let v4 = (v1 + free_3) - g3;

        let d4 = (x - frame.end) + sp(dt) * (u + q2);
        let (f4, damping4) = Self::mount_forces(&k.coefficients, d4, v4);
        let g4 = f4.times_columns(&k.mobility_sixth);

        // RK4 update at the mounts (q1, q2 = h·a1, h·a2; q3 = dt·a3):
        // x += dt·u + dt/6·(2q1 + 2q2 + q3), u += (q1 + 2q2 + q3)/3 + dt/6·a4.
        let x_next = (x + sp(dt) * u) + (sp(k.third) * (q1 + q2) + sp(sixth) * q3);
        let u_partial = (u + sp(ONE_THIRD) * ((q1 + q3) + sp(2.0) * q2)) + free_4;
        let u_next = u_partial - g4;
        let v1_next = (u_partial - frame.rate_next) - g4;

        // The body: Z += dt·Z' + dt²/6·(a1 + a2 + a3) and Z' += dt/6·(a1 + 2a2 + 2a3 + a4),
        // with a_k = (V_k − Σ_i F_ik)/M, and the same for φ with (R_k + Σ_i b_i F_ik)/I.
        let forces_123 = (f1 + f2) + f3;
        let forces_1221 = (f1 + f4) + sp(2.0) * (f2 + f3);
        let quarter = |(vertical, moment): (f64, f64)| (0.25 * vertical, 0.25 * moment);
        let (vertical_123, moment_123) = quarter((
            (load_start.0 + load_middle.0) + load_middle.0,
            (load_start.1 + load_middle.1) + load_middle.1,
        ));
        let (vertical_1221, moment_1221) = quarter((
            (load_start.0 + load_end.0) + 4.0 * load_middle.0,
            (load_start.1 + load_end.1) + 4.0 * load_middle.1,
        ));
        let next = LaneState {
            x: x_next,
            u: u_next,
            v1: v1_next,
            body_z: (s.body_z + sp(dt) * s.body_z_rate)
                + k.body_z_scale * (sp(vertical_123) - forces_123),
            body_z_rate: s.body_z_rate + k.body_z_rate_scale * (sp(vertical_1221) - forces_1221),
            body_roll: (s.body_roll + sp(dt) * s.body_roll_rate)
                + (k.body_roll_scale * forces_123 + k.body_roll_load_scale * sp(moment_123)),
            body_roll_rate: s.body_roll_rate
                + (k.body_roll_rate_scale * forces_1221
                    + k.body_roll_rate_load_scale * sp(moment_1221)),
        };

        // Heat flux P = Σ F_i Δ'_i (eq. 12) at the stages, weighted 1-2-2-1 / 6.
        let weighted = |p1: V, p2: V, p3: V, p4: V| (p1 + p4) + sp(2.0) * (p2 + p3);
        let output = StepOutput {
            deformation: d1,
            force: f1,
            mount_heat_flux: sp(ONE_SIXTH) * weighted(f1 * v1, f2 * v2, f3 * v3, f4 * v4),
            damping_work: sp(sixth)
                * weighted(damping1 * v1, damping2 * v2, damping3 * v3, damping4 * v4),
        };
        (next, output)
    }

    /// The whole run for lanes `V`: the excitations drawn step by step, [`Self::advance`],
    /// a [`Sample`] per step to `sink`, and the [`Summary`].
    #[inline(always)]
    pub(super) fn run_loop<V: Lanes, F, E>(&self, mut sink: F) -> Result<Summary, E>
    where
        F: FnMut(&Sample) -> Result<(), E>,
    {
        let o = &self.options;
        let k = self.constants::<V>();
        let (dt, half) = (k.dt, k.half);
        let inverse_dt = 1.0 / dt;
        let sp = V::splat;

        let mut draws = Draws::new(self);
        let (rot_cos, rot_sin) = self.half_step_rotation;
        let rotate = |(c, s): (f64, f64)| (c * rot_cos - s * rot_sin, s * rot_cos + c * rot_sin);
        // The frame displacement at the four mounts, Z0 − b_i φ0 (eq. 6).
        let frame_at_mounts = |(z, roll): (f64, f64)| sp(z) - k.b * sp(roll);
        let first_lane = |value: f64| V::from_array([value, 0.0, 0.0, 0.0]);

        let run_up = o.run_up;
        let duration_s = o.steps as f64 * dt;
        let s0 = o.initial_state;
        // The frame samples n, n + 1 and n + 2 (drawn one step ahead, so that the next
        // step's frame rate is known before this step ends).
        let mut frame_sample = draws.frame();
        let mut frame_sample_next = draws.frame();
        let mut frame_start = frame_at_mounts(frame_sample);
        let mut frame_end = frame_at_mounts(frame_sample_next);
        let u = sp(s0.z_rate_m_per_s) - k.b * sp(s0.roll_rate_rad_per_s);
        let mut state = LaneState {
            x: sp(s0.z_m) - k.b * sp(s0.roll_rad),
            u,
            v1: u - (frame_end - frame_start) * sp(inverse_dt),
            body_z: first_lane(s0.z_m),
            body_z_rate: first_lane(s0.z_rate_m_per_s),
            body_roll: first_lane(s0.roll_rad),
            body_roll_rate: first_lane(s0.roll_rate_rad_per_s),
        };
        // (cos 2ωt, sin 2ωt) at the start of the step, advanced by rotation.
        let mut phase = (1.0, 0.0);
        let mut heat_energy = 0.0;
        let mut damping_work = sp(0.0);
        let mut flux = FluxStatistics::new();

        for n in 0..o.steps {
            let frame_sample_after = draws.frame();
            let torque = draws.torque();
            // The frame is linear within the step (docs/model.md): middle value per mount.
            let frame_after = frame_at_mounts(frame_sample_after);
            let frame = FrameStep {
                start: frame_start,
                middle: sp(0.5) * (frame_start + frame_end),
                end: frame_end,
                rate_next: (frame_after - frame_end) * sp(inverse_dt),
            };
            let middle_phase = rotate(phase);
            let end_phase = rotate(middle_phase);
            let time_s = n as f64 * dt;
            let (forces, speed_rpm, revolutions) = self.inertial_forces(
                run_up,
                [phase.0, middle_phase.0, end_phase.0],
                (time_s, half, dt, duration_s),
            );
            let loads = forces.map(|force| self.loads(force, torque));
            let (next, step) = self.advance(&k, &state, &frame, loads);
            let heat_flux = step.mount_heat_flux.sum();
            damping_work = damping_work + step.damping_work;
            heat_energy += dt * heat_flux;

            sink(&Sample {
                step: n,
                time_s,
                frame_z_m: frame_sample.0,
                frame_roll_rad: frame_sample.1,
                inertial_force_n: forces[0],
                engine_torque_nm: torque,
                heat_flux_w: heat_flux,
                body_z_m: state.body_z.sum(),
                body_roll_rad: state.body_roll.sum(),
                mount_deformation_m: step.deformation.to_array(),
                mount_force_n: step.force.to_array(),
                mount_heat_flux_w: step.mount_heat_flux.to_array(),
                heat_energy_j: heat_energy,
                engine_speed_rpm: speed_rpm,
                tacho_v: tacho_v(revolutions, speed_rpm * dt / 60.0),
            })?;

            flux.push(n, heat_flux);

            state = next;
            frame_sample = frame_sample_next;
            frame_sample_next = frame_sample_after;
            frame_start = frame_end;
            frame_end = frame_after;
            // Keep |phase| = 1 (first-order renormalisation, no libm).
            let norm = 1.5 - 0.5 * (end_phase.0 * end_phase.0 + end_phase.1 * end_phase.1);
            phase = (end_phase.0 * norm, end_phase.1 * norm);
        }

        let count = o.steps as f64;
        let duration_s = count * dt;
        let (std_heat_flux_w, rms_heat_flux_w) = flux.std_and_rms(count);
        Ok(Summary {
            steps: o.steps,
            dt_s: dt,
            duration_s,
            heat_energy_j: heat_energy,
            damping_energy_j: damping_work.sum(),
            mean_heat_flux_w: heat_energy / duration_s,
            std_heat_flux_w,
            rms_heat_flux_w,
            min_heat_flux_w: flux.min,
            max_heat_flux_w: flux.max,
            final_state: State {
                z_m: state.body_z.sum(),
                z_rate_m_per_s: state.body_z_rate.sum(),
                roll_rad: state.body_roll.sum(),
                roll_rate_rad_per_s: state.body_roll_rate.sum(),
            },
        })
    }
}

//! Physics and reproducibility checks of the FAP 1314 model.

use miso_sim::{mount_mask, Excitations, MountKind, Options, Params, Sample, Simulation, State};
use std::convert::Infallible;

/// Collect every sample of a run.
fn samples(simulation: &Simulation) -> Vec<Sample> {
    let mut out = Vec::new();
    simulation
        .run(|sample| {
            out.push(*sample);
            Ok::<(), Infallible>(())
        })
        .unwrap();
    out
}

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn free_decay_options(params: &Params, kind: MountKind, steps: u64, dt_s: f64) -> Options {
    let mut options = Options::new(params, kind);
    options.excitations = Excitations::NONE;
    options.steps = steps;
    options.dt_s = dt_s;
    options.initial_state = State {
        z_m: 0.004,
        z_rate_m_per_s: 0.05,
        roll_rad: -0.01,
        roll_rate_rad_per_s: 0.3,
    };
    options
}

#[test]
fn free_decay_damping_work_equals_the_loss_of_mechanical_energy() {
    // The default parameters keep the nonlinear stiffness (c2, c3) and damping (k2).
    let params = Params::fap1314();
    for kind in [MountKind::Classic, MountKind::Hydraulic] {
        let options = free_decay_options(&params, kind, 20_000, 1e-4);
        let initial = options.initial_state;
        let simulation = Simulation::new(&params, options).unwrap();
        let summary = simulation.summary();
        let lost = simulation.mechanical_energy_j(&initial)
            - simulation.mechanical_energy_j(&summary.final_state);
        assert!(lost > 0.0);
        let error = relative(summary.damping_energy_j, lost);
        assert!(
            error < 1e-6,
            "{kind:?}: damping work {} J vs energy loss {lost} J ({error:e})",
            summary.damping_energy_j
        );
        // The total mount work A also holds the change of elastic energy.
        let potential = |s: &State| {
            params
                .mounts
                .b_m
                .iter()
                .map(|b| simulation.elastic_energy_j(s.z_m - b * s.roll_rad))
                .sum::<f64>()
        };
        let elastic_change = potential(&summary.final_state) - potential(&initial);
        let error = relative(
            summary.heat_energy_j,
            summary.damping_energy_j + elastic_change,
        );
        assert!(error < 1e-6, "{kind:?}: A vs damping + elastic ({error:e})");
    }
}

/// Closed-form free vibration of `x'' + 2ζω x' + ω² x = 0` (underdamped).
fn damped_oscillator(omega: f64, zeta: f64, x0: f64, v0: f64, t: f64) -> f64 {
    let omega_d = omega * (1.0 - zeta * zeta).sqrt();
    let decay = (-zeta * omega * t).exp();
    decay * (x0 * (omega_d * t).cos() + (v0 + zeta * omega * x0) / omega_d * (omega_d * t).sin())
}

#[test]
fn rk4_error_falls_sixteenfold_when_the_step_halves() {
    // Linearised model (c2 = c3 = k2 = 0), four identical mounts at b = ±0.4: bounce and roll
    // decouple into two damped oscillators, M Z'' = −4c1 Z − 4k1 Z' and
    // I φ'' = −Σb²(c1 φ + k1 φ').
    let mut params = Params::fap1314();
    params.stiffness.c2_n_per_m2 = 0.0;
    params.stiffness.c3_n_per_m3 = 0.0;
    params.damping.classic.k2_n_s2_per_m2 = 0.0;
    let m = params.powertrain.mass_kg;
    let inertia = params.powertrain.roll_inertia_kg_m2;
    let c1 = params.stiffness.c1_n_per_m;
    let k1 = params.damping.classic.k1_n_s_per_m;
    let b2: f64 = params.mounts.b_m.iter().map(|b| b * b).sum();
    let (omega_z, omega_r) = ((4.0 * c1 / m).sqrt(), (b2 * c1 / inertia).sqrt());
    let (zeta_z, zeta_r) = (
        4.0 * k1 / (2.0 * m * omega_z),
        b2 * k1 / (2.0 * inertia * omega_r),
    );
    let duration = 1.0;
    let errors: Vec<f64> = [2e-3_f64, 1e-3, 5e-4]
        .iter()
        .map(|&dt| {
            let steps = (duration / dt).round() as u64;
            let options = free_decay_options(&params, MountKind::Classic, steps, dt);
            let s0 = options.initial_state;
            let end = Simulation::new(&params, options)
                .unwrap()
                .summary()
                .final_state;
            let z = damped_oscillator(omega_z, zeta_z, s0.z_m, s0.z_rate_m_per_s, duration);
            let roll = damped_oscillator(
                omega_r,
                zeta_r,
                s0.roll_rad,
                s0.roll_rate_rad_per_s,
                duration,
            );
            // Mount-track units: metres at the mount.
            (end.z_m - z).abs() + 0.4 * (end.roll_rad - roll).abs()
        })
        .collect();
    for pair in errors.windows(2) {
        let ratio = pair[0] / pair[1];
        assert!(
            (12.0..20.0).contains(&ratio),
            "errors {errors:?}, ratio {ratio}"
        );
    }
    assert!(errors[2] < 1e-7, "errors {errors:?}");
}

/// 4·(k1·E[v²] + k2·E[|v|³]) per mount from the frame velocities of the run itself.
fn predicted_mean_flux(params: &Params, options: &Options, samples: &[Sample]) -> f64 {
    let dt = options.dt_s;
    let mut prediction = 0.0;
    for (i, b) in params.mounts.b_m.iter().enumerate() {
        let damping = match options.mounts[i] {
            MountKind::Classic => params.damping.classic,
            MountKind::Hydraulic => params.damping.hydraulic,
        };
        let (mut v2, mut v3) = (0.0, 0.0);
        for pair in samples.windows(2) {
            let v = ((pair[1].frame_z_m - pair[0].frame_z_m)
                - b * (pair[1].frame_roll_rad - pair[0].frame_roll_rad))
                / dt;
            v2 += v * v;
            v3 += (v * v * v).abs();
        }
        let n = (samples.len() - 1) as f64;
        prediction += damping.k1_n_s_per_m * v2 / n + damping.k2_n_s2_per_m2 * v3 / n;
    }
    prediction
}

#[test]
fn mean_heat_flux_matches_the_damping_of_the_frame_velocity() {
    // The body cannot follow the 10 kHz frame input, so Δ'_i ≈ −(Z0' − b_i φ0') and the
    // mean flux is Σ_i (k1 E[v_i²] + k2 E[|v_i|³]) (docs/model.md).
    let params = Params::fap1314();
    for kind in [MountKind::Classic, MountKind::Hydraulic] {
        let mut options = Options::new(&params, kind);
        options.seed = 11;
        options.steps = 131_072;
        let simulation = Simulation::new(&params, options.clone()).unwrap();
        let samples = samples(&simulation);
        let summary = simulation.summary();
        let prediction = predicted_mean_flux(&params, &options, &samples);
        let error = relative(summary.mean_heat_flux_w, prediction);
        assert!(
            error < 0.03,
            "{kind:?}: mean P {} W vs {prediction} W",
            summary.mean_heat_flux_w
        );

        // The frame velocity itself: E[v²] = (A_z² + b² A_φ²) / (6 dt²) for the difference of
        // two independent uniforms, 3333 m²/s² with the default parameters.
        let e = &params.excitation;
        let analytic = (e.frame_z_amplitude_m.powi(2) + 0.16 * e.frame_roll_amplitude_rad.powi(2))
            / (6.0 * options.dt_s * options.dt_s);
        assert!(relative(analytic, 3333.3) < 1e-3);
        let mut v2 = 0.0;
        for pair in samples.windows(2) {
            let v = ((pair[1].frame_z_m - pair[0].frame_z_m)
                - 0.4 * (pair[1].frame_roll_rad - pair[0].frame_roll_rad))
                / options.dt_s;
            v2 += v * v;
        }
        let measured = v2 / (samples.len() - 1) as f64;
        assert!(
            relative(measured, analytic) < 0.02,
            "E[v²] {measured} vs {analytic}"
        );
    }
}

// The paper (Fig. 5, Table 5): classic 4.85e8 J at 52 s and an effective flux of 8.261e6 W.
const PAPER_CLASSIC_ENERGY_J: f64 = 4.85e8;
const PAPER_CLASSIC_EFFECTIVE_FLUX_W: f64 = 8.261e6;

#[test]
fn full_default_runs_land_where_the_reading_says() {
    let params = Params::fap1314();
    let damping_ratio = params.damping.hydraulic.k1_n_s_per_m / params.damping.classic.k1_n_s_per_m;
    assert_eq!(damping_ratio, 100.0);
    for seed in [1, 2, 3, 20_240_601] {
        let run = |kind| {
            let mut options = Options::new(&params, kind);
            options.seed = seed;
            assert_eq!(options.steps, 524_288);
            Simulation::new(&params, options).unwrap().summary()
        };
        let classic = run(MountKind::Classic);
        let hydraulic = run(MountKind::Hydraulic);
        assert!((classic.duration_s - 52.4288).abs() < 1e-9);
        assert!(classic.std_heat_flux_w < classic.mean_heat_flux_w);
        assert!(classic.rms_heat_flux_w > classic.mean_heat_flux_w);
        for (what, value, target) in [
            (
                "classic A(T)",
                classic.heat_energy_j,
                PAPER_CLASSIC_ENERGY_J,
            ),
            (
                "classic std P",
                classic.std_heat_flux_w,
                PAPER_CLASSIC_EFFECTIVE_FLUX_W,
            ),
            (
                "hydraulic A(T)",
                hydraulic.heat_energy_j,
                damping_ratio * PAPER_CLASSIC_ENERGY_J,
            ),
            (
                "hydraulic std P",
                hydraulic.std_heat_flux_w,
                damping_ratio * PAPER_CLASSIC_EFFECTIVE_FLUX_W,
            ),
            (
                "ratio",
                hydraulic.heat_energy_j / classic.heat_energy_j,
                damping_ratio,
            ),
        ] {
            let error = relative(value, target);
            assert!(
                error < 0.03,
                "seed {seed}: {what} = {value:e}, target {target:e}"
            );
        }
    }
}

#[test]
fn two_hydraulic_mounts_halve_the_ratio() {
    // With one hydraulic mount per side the frame-velocity prediction gives the ratio
    // (2·100 + 2·1) / 4 = 50.5, near the paper's 49.
    let params = Params::fap1314();
    let mut options = Options::new(&params, MountKind::Classic);
    options.steps = 262_144;
    let classic = Simulation::new(&params, options.clone()).unwrap().summary();
    options.mounts = mount_mask(&[1, 2], "test").unwrap();
    let mixed = Simulation::new(&params, options).unwrap().summary();
    let ratio = mixed.heat_energy_j / classic.heat_energy_j;
    assert!(relative(ratio, 50.5) < 0.03, "ratio {ratio}");
}

#[test]
fn samples_are_consistent_with_the_summary() {
    let params = Params::fap1314();
    let mut options = Options::new(&params, MountKind::Hydraulic);
    options.steps = 10_000;
    let simulation = Simulation::new(&params, options.clone()).unwrap();
    let samples = samples(&simulation);
    let summary = simulation.summary();
    assert_eq!(samples.len(), 10_000);
    let last = samples.last().unwrap();
    assert_eq!(last.heat_energy_j, summary.heat_energy_j);
    let mut energy = 0.0;
    for (n, sample) in samples.iter().enumerate() {
        assert_eq!(sample.step, n as u64);
        assert_eq!(sample.time_s, n as f64 * options.dt_s);
        let per_mount: f64 = sample.mount_heat_flux_w.iter().sum();
        assert!((per_mount - sample.heat_flux_w).abs() <= 1e-9 * sample.heat_flux_w.abs() + 1e-6);
        energy += sample.heat_flux_w * options.dt_s;
        // Eq. 10: M_t within −M_e i0 im [0.95, 1.05].
        let full = 428.0 * 3.83;
        assert!(sample.engine_torque_nm <= -0.95 * full && sample.engine_torque_nm >= -1.05 * full);
        // Eq. 11: |Z0| ≤ 5 mm.
        assert!(sample.frame_z_m.abs() <= 0.005);
        // Eq. 6 at the sample time.
        let b = params.mounts.b_m;
        for (b, deformation) in b.iter().zip(sample.mount_deformation_m) {
            let d = sample.body_z_m
                - sample.frame_z_m
                - b * (sample.body_roll_rad - sample.frame_roll_rad);
            assert!((d - deformation).abs() < 1e-12);
        }
    }
    assert!(relative(energy, summary.heat_energy_j) < 1e-12);
    let mean: f64 = samples.iter().map(|s| s.heat_flux_w).sum::<f64>() / samples.len() as f64;
    let variance: f64 = samples
        .iter()
        .map(|s| (s.heat_flux_w - mean).powi(2))
        .sum::<f64>()
        / samples.len() as f64;
    assert!(relative(summary.std_heat_flux_w, variance.sqrt()) < 1e-9);
    assert!(relative(summary.mean_heat_flux_w, mean) < 1e-9);
}

#[test]
fn same_seed_same_bits_other_seed_other_excitation() {
    let params = Params::fap1314();
    let mut options = Options::new(&params, MountKind::Classic);
    options.steps = 5_000;
    options.seed = 42;
    let first = Simulation::new(&params, options.clone()).unwrap();
    let a = samples(&first);
    let b = samples(&Simulation::new(&params, options.clone()).unwrap());
    let bits = |s: &[Sample]| -> Vec<u64> {
        s.iter()
            .flat_map(|x| {
                [
                    x.frame_z_m,
                    x.frame_roll_rad,
                    x.engine_torque_nm,
                    x.heat_flux_w,
                    x.body_z_m,
                ]
            })
            .map(f64::to_bits)
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    // The AVX2 code path (where the CPU has it) and the portable one agree bit for bit.
    let mut portable = Vec::new();
    let portable_summary = first
        .run_portable(|sample| {
            portable.push(*sample);
            Ok::<(), Infallible>(())
        })
        .unwrap();
    assert_eq!(bits(&a), bits(&portable));
    assert_eq!(portable_summary, first.summary());

    options.seed = 43;
    let c = samples(&Simulation::new(&params, options).unwrap());
    let differing = a
        .iter()
        .zip(&c)
        .filter(|(x, y)| x.frame_z_m != y.frame_z_m)
        .count();
    assert!(differing > 4_990, "only {differing} frame samples differ");
    assert!(a
        .iter()
        .zip(&c)
        .any(|(x, y)| x.frame_roll_rad != y.frame_roll_rad));
    assert!(a
        .iter()
        .zip(&c)
        .any(|(x, y)| x.engine_torque_nm != y.engine_torque_nm));
    // Within a run the three random excitations are different streams.
    assert!(a
        .iter()
        .any(|x| x.frame_z_m / 0.01 != x.frame_roll_rad / 0.025));
}

#[test]
fn a_failing_sink_stops_the_run() {
    let params = Params::fap1314();
    let mut options = Options::new(&params, MountKind::Classic);
    options.steps = 1_000;
    let mut calls = 0;
    let result = Simulation::new(&params, options).unwrap().run(|sample| {
        calls += 1;
        if sample.step == 10 {
            Err("disk full")
        } else {
            Ok(())
        }
    });
    assert_eq!(result, Err("disk full"));
    assert_eq!(calls, 11);
}

#[test]
fn the_parameter_file_holds_the_paper_tables() {
    let p = Params::fap1314();
    assert_eq!(p.powertrain.mass_kg, 1680.0);
    assert_eq!(p.powertrain.roll_inertia_kg_m2, 85.0);
    assert_eq!(p.mounts.b_m, [0.4, -0.4, 0.4, -0.4]);
    assert_eq!(p.mounts.a_m, [0.5, 0.5, -0.5, -0.5]);
    assert_eq!(p.stiffness.c1_n_per_m, 1.2e6);
    assert_eq!(p.stiffness.c2_n_per_m2, 2.5e5);
    assert_eq!(p.stiffness.c3_n_per_m3, 6e4);
    assert_eq!(p.damping.classic.k1_n_s_per_m, 620.0);
    assert_eq!(p.damping.hydraulic.k2_n_s2_per_m2, 100.0);
    assert_eq!(p.engine.torque_nm, 428.0);
    assert_eq!(p.simulation.dt_s, 1e-4);
    assert_eq!(p.simulation.steps, 524_288);
    assert_eq!(p.simulation.hydraulic_mounts, vec![1, 2, 3, 4]);
}

#[test]
fn unknown_missing_and_bad_keys_are_named() {
    let text = miso_sim::params::DEFAULT_TOML;
    let unknown = text.replace("gamma_rad = 0.0", "gamma_rad = 0.0\ngama_rad = 0.0");
    let err = Params::from_toml_str(&unknown).unwrap_err().to_string();
    assert!(err.contains("gama_rad") && err.contains("line"), "{err}");

    let missing = text.replace("crank_ratio = 0.28", "");
    let err = Params::from_toml_str(&missing).unwrap_err().to_string();
    assert!(err.contains("crank_ratio"), "{err}");

    let zero_dt = text.replace("dt_s = 0.0001", "dt_s = 0.0");
    let err = Params::from_toml_str(&zero_dt).unwrap_err().to_string();
    assert!(err.contains("simulation.dt_s"), "{err}");

    let bad_mount = text.replace(
        "hydraulic_mounts = [1, 2, 3, 4]",
        "hydraulic_mounts = [1, 5]",
    );
    let err = Params::from_toml_str(&bad_mount).unwrap_err().to_string();
    assert!(
        err.contains("hydraulic_mounts") && err.contains('5'),
        "{err}"
    );

    let negative_mass = text.replace("mass_kg = 1680.0", "mass_kg = -1.0");
    let err = Params::from_toml_str(&negative_mass)
        .unwrap_err()
        .to_string();
    assert!(err.contains("powertrain.mass_kg"), "{err}");

    let params = Params::fap1314();
    let mut options = Options::new(&params, MountKind::Classic);
    options.steps = 0;
    assert!(Simulation::new(&params, options.clone())
        .unwrap_err()
        .to_string()
        .contains("steps"));
    options.steps = 1;
    options.dt_s = -1e-4;
    assert!(Simulation::new(&params, options)
        .unwrap_err()
        .to_string()
        .contains("dt"));
}

//! The run-up: the inertial force follows the swept crank angle, the speed column is the
//! sweep, and the tacho's rising edges fall on whole revolutions.

use miso_sim::model::{tacho_v, RunUp};
use miso_sim::{Excitations, MountKind, Options, Params, Sample, Simulation};
use std::convert::Infallible;
use std::f64::consts::PI;

fn samples(sweep: RunUp, steps: u64) -> (Params, Vec<Sample>) {
    let params = Params::fap1314();
    let mut options = Options::new(&params, MountKind::Classic);
    options.steps = steps;
    options.run_up = Some(sweep);
    let simulation = Simulation::new(&params, options).unwrap();
    let mut out = Vec::new();
    simulation
        .run(|s| {
            out.push(*s);
            Ok::<(), Infallible>(())
        })
        .unwrap();
    (params, out)
}

#[test]
fn inertial_force_follows_the_swept_angle() {
    let sweep = RunUp {
        start_rpm: 800.0,
        end_rpm: 2400.0,
    };
    let steps = 40_000;
    let (params, samples) = samples(sweep, steps);
    let e = &params.engine;
    let duration = steps as f64 * params.simulation.dt_s;
    let mut worst: f64 = 0.0;
    for s in &samples {
        // Independent route: the speed and angle written out from the sweep's definition.
        let t = s.time_s;
        let rpm = 800.0 + 1600.0 * t / duration;
        let theta = 2.0 * PI / 60.0 * (800.0 * t + 1600.0 * t * t / (2.0 * duration));
        let omega = rpm * PI / 30.0;
        let exact = 4.0
            * e.reduced_mass_kg
            * e.crank_radius_m
            * omega
            * omega
            * e.crank_ratio
            * (2.0 * theta).cos();
        worst = worst.max((s.inertial_force_n - exact).abs());
        assert!((s.engine_speed_rpm - rpm).abs() < 1e-9 * rpm);
    }
    let peak = 4.0
        * e.reduced_mass_kg
        * e.crank_radius_m
        * (2400.0 * PI / 30.0f64).powi(2)
        * e.crank_ratio;
    assert!(worst < 1e-9 * peak, "worst force error {worst} N");
}

#[test]
fn tacho_edges_fall_on_whole_revolutions() {
    let sweep = RunUp {
        start_rpm: 1000.0,
        end_rpm: 2000.0,
    };
    let steps = 20_000;
    let (params, samples) = samples(sweep, steps);
    let dt = params.simulation.dt_s;
    let duration = steps as f64 * dt;
    let mut edges = 0;
    for pair in samples.windows(2) {
        let (a, b) = (pair[0].tacho_v, pair[1].tacho_v);
        assert!((0.0..=5.0).contains(&a));
        if a < 2.5 && b >= 2.5 {
            let t = pair[0].time_s + dt * (2.5 - a) / (b - a);
            let revolutions = sweep.revolutions(t, duration);
            assert!(
                (revolutions - revolutions.round()).abs() < 1e-6,
                "edge at {revolutions} rev"
            );
            edges += 1;
        }
    }
    // θ(T) = (1000 + 2000)/2 rpm · 2 s = 50 revolutions; edges at 1..=49 (0 is the start).
    assert_eq!(edges, 49);
    // High for 1/20 revolution.
    assert_eq!(tacho_v(7.01, 0.004), 5.0);
    assert_eq!(tacho_v(7.06, 0.004), 0.0);
}

#[test]
fn a_constant_speed_run_is_unchanged_by_the_new_columns() {
    let params = Params::fap1314();
    let mut options = Options::new(&params, MountKind::Classic);
    options.steps = 1000;
    options.excitations = Excitations::ALL;
    let simulation = Simulation::new(&params, options.clone()).unwrap();
    let mut speeds = Vec::new();
    simulation
        .run(|s| {
            speeds.push(s.engine_speed_rpm);
            Ok::<(), Infallible>(())
        })
        .unwrap();
    assert!(speeds.iter().all(|&s| s == params.engine.speed_rpm));
    options.run_up = Some(RunUp {
        start_rpm: -1.0,
        end_rpm: 100.0,
    });
    assert!(Simulation::new(&params, options).is_err());
}

//! Throughput of the FAP 1314 simulator: RK4 steps per second, summary only and with a sink
//! that formats every sample as a CSV row (the `spectral simulate -o` path without the disk).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sim::{MountKind, Options, Params, Simulation};
use std::hint::black_box;

const STEPS: u64 = 524_288;

fn simulation(kind: MountKind) -> Simulation {
    let params = Params::fap1314();
    let mut options = Options::new(&params, kind);
    options.steps = STEPS;
    Simulation::new(&params, options).expect("valid parameters")
}

fn summary_only(c: &mut Criterion) {
    let mut group = c.benchmark_group("sim_summary");
    group.throughput(Throughput::Elements(STEPS));
    group.sample_size(20);
    for kind in [MountKind::Classic, MountKind::Hydraulic] {
        let simulation = simulation(kind);
        group.bench_function(BenchmarkId::from_parameter(format!("{kind:?}")), |b| {
            b.iter(|| black_box(simulation.summary()))
        });
    }
    group.finish();
}

fn with_csv_rows(c: &mut Criterion) {
    let mut group = c.benchmark_group("sim_csv_rows");
    group.throughput(Throughput::Elements(STEPS));
    group.sample_size(10);
    let simulation = simulation(MountKind::Classic);
    group.bench_function("classic", |b| {
        let mut line = String::with_capacity(256);
        let mut bytes = 0usize;
        b.iter(|| {
            simulation
                .run(|sample| {
                    line.clear();
                    let mut buffer = ryu::Buffer::new();
                    for value in [
                        sample.time_s,
                        sample.frame_z_m,
                        sample.frame_roll_rad,
                        sample.inertial_force_n,
                        sample.engine_torque_nm,
                        sample.heat_flux_w,
                    ] {
                        line.push_str(buffer.format(value));
                        line.push(',');
                    }
                    bytes += line.len();
                    Ok::<(), std::convert::Infallible>(())
                })
                .expect("infallible sink");
            black_box(bytes)
        })
    });
    group.finish();
}

criterion_group!(benches, summary_only, with_csv_rows);
criterion_main!(benches);

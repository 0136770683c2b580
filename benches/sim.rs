//! Throughput of the FAP 1314 simulator: RK4 steps per second, summary only (the dispatched
//! AVX2 loop and the portable one) and with a sink that formats every sample as a CSV row on
//! one thread (`spectral simulate -o` spreads this formatting over the cores; no disk here).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use miso_sim::{MountKind, Options, Params, Simulation};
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
    let simulation = simulation(MountKind::Classic);
    group.bench_function("Classic_portable", |b| {
        b.iter(|| {
            black_box(
                simulation
                    .run_portable(|_| Ok::<(), std::convert::Infallible>(()))
                    .expect("infallible sink"),
            )
        })
    });
    group.finish();
}

fn with_csv_rows(c: &mut Criterion) {
    let mut group = c.benchmark_group("sim_csv_rows");
    group.throughput(Throughput::Elements(STEPS));
    group.sample_size(10);
    let simulation = simulation(MountKind::Classic);
    group.bench_function("classic", |b| {
        // One reused text buffer, flushed (here: dropped) every 8192 rows as in the binary.
        let mut text = String::with_capacity(1 << 20);
        let mut bytes = 0usize;
        b.iter(|| {
            simulation
                .run(|sample| {
                    if sample.step % 8192 == 0 {
                        bytes += text.len();
                        text.clear();
                    }
                    let mut buffer = zmij::Buffer::new();
                    for value in [
                        sample.time_s,
                        sample.frame_z_m,
                        sample.frame_roll_rad,
                        sample.inertial_force_n,
                        sample.engine_torque_nm,
                        sample.heat_flux_w,
                    ] {
                        text.push_str(buffer.format(value));
                        text.push(',');
                    }
                    text.pop();
                    text.push('\n');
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

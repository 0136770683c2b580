//! The Welch cross-spectral matrix for 1…8 inputs plus an output, and the reference kernel of
//! the project (matrix + ordered conditioning, data in memory) on one thread and on all.
//!
//! `MISO_REFERENCE_CSV=path` makes the reference group read its data from that CSV (the
//! compare script passes the workload it generated); otherwise the bench makes its own
//! 524288 × 5 samples.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use miso_spectral::WelchConfig;
use std::hint::black_box;

mod common;

use common::noise;

#[path = "common/reference.rs"]
mod reference;

use reference::{kernel, SEED};

fn reference_kernel(c: &mut Criterion) {
    let data = reference::reference();
    let mut group = c.benchmark_group("reference/kernel");
    group.sample_size(20);
    group.measurement_time(std::time::Duration::from_secs(8));
    group.throughput(Throughput::Elements((data.len() * data[0].len()) as u64));
    let available = std::thread::available_parallelism().map_or(1, |n| n.get());
    for threads in [1, available] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        group.bench_function(BenchmarkId::new("threads", threads), |b| {
            b.iter(|| pool.install(|| black_box(kernel(&data))))
        });
    }
    group.finish();
}

fn matrix_by_inputs(c: &mut Criterion) {
    let rows = 65_536;
    let nperseg = 4096;
    let welch = WelchConfig::new(1.0, nperseg).build().unwrap();
    let mut group = c.benchmark_group("welch_matrix");
    group.sample_size(20);
    for inputs in 1..=8 {
        let data = noise(inputs + 1, rows, SEED);
        let channels: Vec<&[f64]> = data.iter().map(Vec::as_slice).collect();
        // Samples per second through the whole estimator, all channels counted.
        group.throughput(Throughput::Elements((rows * channels.len()) as u64));
        group.bench_function(BenchmarkId::new("inputs", inputs), |b| {
            b.iter(|| black_box(welch.spectral_matrix(black_box(&channels)).unwrap()))
        });
    }
    group.finish();
}

criterion_group!(benches, reference_kernel, matrix_by_inputs);
criterion_main!(benches);

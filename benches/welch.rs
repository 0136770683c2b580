//! The Welch cross-spectral matrix for 1…8 inputs plus an output, and the reference kernel of
//! issue 5 (matrix + ordered conditioning, data in memory) on one thread and on all.
//!
//! `MISO_REFERENCE_CSV=path` makes the reference group read its data from that CSV (the
//! compare script passes the workload it generated); otherwise the bench makes its own
//! 524288 × 5 samples.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use spectral::{Miso, WelchConfig};
use std::hint::black_box;

mod common;

use common::noise;

/// Seed of the bench data.
const SEED: u64 = 0x2545_f491_4f6c_dd1d;

#[path = "../src/input.rs"]
#[allow(dead_code)]
mod input;

const ROWS: usize = 524_288;
const NPERSEG: usize = 8192;

/// The reference workload: inputs then output, without the time column.
fn reference() -> Vec<Vec<f64>> {
    match std::env::var_os("MISO_REFERENCE_CSV") {
        Some(path) => {
            let mut stream =
                input::CsvStream::open(std::path::Path::new(&path)).expect("reference CSV");
            let time = stream.info().time_column();
            let mut columns = vec![Vec::new(); stream.names().len()];
            while let Some(pieces) = stream.next_batch().expect("reference CSV") {
                for piece in pieces {
                    for (column, part) in columns.iter_mut().zip(&piece.columns) {
                        column.extend_from_slice(part);
                    }
                }
            }
            columns
                .into_iter()
                .enumerate()
                .filter(|&(c, _)| Some(c) != time)
                .map(|(_, column)| column)
                .collect()
        }
        None => noise(5, ROWS, SEED),
    }
}

fn kernel(data: &[Vec<f64>]) -> Miso {
    let welch = WelchConfig::new(10_000.0, NPERSEG)
        .overlap_fraction(0.5)
        .build()
        .unwrap();
    let channels: Vec<&[f64]> = data.iter().map(Vec::as_slice).collect();
    let g = welch.spectral_matrix(&channels).unwrap();
    let q = data.len() - 1;
    let order: Vec<usize> = (0..q).collect();
    Miso::analyse(&g, &order, q).unwrap()
}

fn reference_kernel(c: &mut Criterion) {
    let data = reference();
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

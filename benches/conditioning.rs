//! Ordered conditioning (`Miso::analyse`) per bin, for 1…8, 16, 32 and 63 inputs (63 inputs
//! and the output: 64 channels).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use miso_spectral::{Miso, WelchConfig};
use std::hint::black_box;

mod common;

use common::noise;

/// Seed of the bench data.
const SEED: u64 = 0x9e37_79b9_7f4a_7c15;

fn conditioning(c: &mut Criterion) {
    let nperseg = 4096;
    let welch = WelchConfig::new(1.0, nperseg).build().unwrap();
    let mut group = c.benchmark_group("conditioning");
    for inputs in (1..=8).chain([16, 32, 63]) {
        // At least the 32 segments of the small cases, and more segments than channels.
        let segments = (inputs + 2).max(31);
        let data = noise(inputs + 1, (segments + 1) * nperseg / 2, SEED);
        let channels: Vec<&[f64]> = data.iter().map(Vec::as_slice).collect();
        let g = welch.spectral_matrix(&channels).unwrap();
        let order: Vec<usize> = (0..inputs).collect();
        // Elements are frequency bins: the time per bin is 1/throughput.
        group.throughput(Throughput::Elements(g.bins() as u64));
        group.bench_function(BenchmarkId::new("inputs", inputs), |b| {
            b.iter(|| black_box(Miso::analyse(black_box(&g), &order, inputs).unwrap()))
        });
    }
    group.finish();
}

criterion_group!(benches, conditioning);
criterion_main!(benches);

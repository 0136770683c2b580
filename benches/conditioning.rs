//! Ordered conditioning (`Miso::analyse`) per bin, for 1…8 inputs.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use spectral::{Miso, WelchConfig};
use std::hint::black_box;

fn noise(channels: usize, rows: usize) -> Vec<Vec<f64>> {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut data: Vec<Vec<f64>> = (0..channels)
        .map(|_| (0..rows).map(|_| next()).collect())
        .collect();
    for n in 0..rows {
        let sum: f64 = data[..channels - 1].iter().map(|c| c[n]).sum();
        data[channels - 1][n] += 0.5 * sum;
    }
    data
}

fn conditioning(c: &mut Criterion) {
    let nperseg = 4096;
    let welch = WelchConfig::new(1.0, nperseg).build().unwrap();
    let mut group = c.benchmark_group("conditioning");
    for inputs in 1..=8 {
        let data = noise(inputs + 1, 32 * nperseg);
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

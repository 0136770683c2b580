//! FFT throughput: the raw real FFT (realfft) by size, next to the Welch "FFT stage"
//! (`SegmentTransform`: constant detrend, window into the FFT buffer, zero-pad, transform) for
//! the same size. Throughput is reported as elements/s where one element is one floating-point
//! operation of the nominal count `2.5·N·log2 N` per real transform: criterion's `Gelem/s`
//! reads as GFLOP/s.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use miso_spectral::{Complex64, WelchConfig};
use realfft::RealFftPlanner;
use std::hint::black_box;

const SIZES: [usize; 9] = [256, 512, 1024, 2048, 4096, 8192, 16384, 32768, 65536];

fn flops(n: usize) -> u64 {
    (2.5 * n as f64 * (n as f64).log2()) as u64
}

fn signal(len: usize) -> Vec<f64> {
    (0..len)
        .map(|i| (0.013 * i as f64).sin() + 0.1 * ((i * 7919) % 1000) as f64 / 1000.0)
        .collect()
}

fn raw_realfft(c: &mut Criterion) {
    let mut group = c.benchmark_group("fft/realfft");
    for n in SIZES {
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(n);
        let source = signal(n);
        let mut input = fft.make_input_vec();
        let mut output = fft.make_output_vec();
        let mut scratch = fft.make_scratch_vec();
        group.throughput(Throughput::Elements(flops(n)));
        group.bench_function(BenchmarkId::from_parameter(n), |b| {
            b.iter(|| {
                // realfft uses its input as scratch: a fresh copy each time, as the stage does.
                input.copy_from_slice(&source);
                fft.process_with_scratch(&mut input, &mut output, &mut scratch)
                    .unwrap();
                black_box(&output);
            })
        });
    }
    group.finish();
}

fn welch_stage(c: &mut Criterion) {
    let mut group = c.benchmark_group("fft/welch_stage");
    for n in SIZES {
        let welch = WelchConfig::new(1.0, n).build().unwrap();
        let mut transform = welch.segment_transform();
        let segment = signal(n);
        let mut spectrum = vec![Complex64::new(0.0, 0.0); welch.bins()];
        group.throughput(Throughput::Elements(flops(n)));
        group.bench_function(BenchmarkId::from_parameter(n), |b| {
            b.iter(|| {
                transform
                    .transform(black_box(&segment), &mut spectrum)
                    .unwrap();
                black_box(&spectrum);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, raw_realfft, welch_stage);
criterion_main!(benches);

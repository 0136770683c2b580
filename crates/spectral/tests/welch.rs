//! The fast cross-spectral matrix against a direct per-segment DFT, streaming against
//! one-shot, and the matrix's structural properties.

#![allow(clippy::needless_range_loop)] // index loops read as the matrix formulas

use crate::common::{in_pool, Rng};
use miso_spectral::{
    Complex64, Detrend, Scaling, SpectralError, SpectralMatrix, WelchConfig, Window,
};
use proptest::prelude::*;
use std::f64::consts::PI;

/// Direct O(N²) DFT Welch estimate, written from the textbook definition.
fn naive_matrix(
    channels: &[&[f64]],
    fs: f64,
    window: &[f64],
    noverlap: usize,
    nfft: usize,
    detrend: Detrend,
) -> Vec<Vec<Vec<Complex64>>> {
    let nperseg = window.len();
    let step = nperseg - noverlap;
    let segments = (channels[0].len() - noverlap) / step;
    let bins = nfft / 2 + 1;
    let energy: f64 = window.iter().map(|w| w * w).sum();
    let p = channels.len();
    let mut g = vec![vec![vec![Complex64::new(0.0, 0.0); p]; p]; bins];
    for s in 0..segments {
        let spectra: Vec<Vec<Complex64>> = channels
            .iter()
            .map(|x| {
                let seg = &x[s * step..s * step + nperseg];
                let n = nperseg as f64;
                let mean = seg.iter().sum::<f64>() / n;
                let t_mean = (n - 1.0) / 2.0;
                let slope = seg
                    .iter()
                    .enumerate()
                    .map(|(i, v)| (i as f64 - t_mean) * (v - mean))
                    .sum::<f64>()
                    / (0..nperseg)
                        .map(|i| (i as f64 - t_mean).powi(2))
                        .sum::<f64>()
                        .max(1e-300);
                let values: Vec<f64> = seg
                    .iter()
                    .enumerate()
                    .map(|(i, &v)| match detrend {
                        Detrend::None => v,
                        Detrend::Constant => v - mean,
                        Detrend::Linear => v - mean - slope * (i as f64 - t_mean),
                    })
                    .zip(window)
                    .map(|(v, w)| v * w)
                    .collect();
                (0..bins)
                    .map(|k| {
                        values
                            .iter()
                            .enumerate()
                            .map(|(i, v)| {
                                Complex64::from_polar(*v, -2.0 * PI * (k * i) as f64 / nfft as f64)
                            })
                            .sum()
                    })
                    .collect()
            })
            .collect();
        for (k, gk) in g.iter_mut().enumerate() {
            let one_sided = if k == 0 || (nfft.is_multiple_of(2) && k == nfft / 2) {
                1.0
            } else {
                2.0
            };
            for i in 0..p {
                for j in 0..p {
                    gk[i][j] += spectra[i][k].conj() * spectra[j][k] * one_sided
                        / (fs * energy * segments as f64);
                }
            }
        }
    }
    g
}

fn assert_close_to_naive(g: &SpectralMatrix, naive: &[Vec<Vec<Complex64>>]) {
    let p = g.channels();
    for (k, nk) in naive.iter().enumerate() {
        for i in 0..p {
            for j in 0..p {
                let scale = (nk[i][i].re * nk[j][j].re).sqrt().max(1e-300);
                let error = (g.get(k, i, j) - nk[i][j]).norm() / scale;
                assert!(error < 1e-11, "bin {k} ({i},{j}): {error:e}");
            }
        }
    }
}

fn three_channels(len: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Rng::new(seed);
    let a = rng.white(len);
    let b = crate::common::add(&crate::common::fir(&[0.5, -0.3], &a), &rng.white(len));
    let c: Vec<f64> =
        crate::common::add(&crate::common::fir(&[0.2, 0.4, 0.1], &b), &rng.white(len))
            .iter()
            .enumerate()
            .map(|(n, v)| v + 0.01 * n as f64)
            .collect();
    vec![a, b, c]
}

#[test]
fn matrix_matches_direct_dft_for_every_detrend_and_padding() {
    let data = three_channels(700, 1);
    let channels: Vec<&[f64]> = data.iter().map(|c| c.as_slice()).collect();
    for (nperseg, noverlap, nfft, window) in [
        (64, 32, 64, Window::Hann),
        (63, 20, 63, Window::Blackman),
        (50, 0, 75, Window::Kaiser { beta: 6.0 }),
        (40, 30, 128, Window::Tukey { alpha: 0.3 }),
    ] {
        for detrend in [Detrend::None, Detrend::Constant, Detrend::Linear] {
            let welch = WelchConfig::new(100.0, nperseg)
                .window(window)
                .noverlap(noverlap)
                .nfft(nfft)
                .detrend(detrend)
                .build()
                .unwrap();
            let g = welch.spectral_matrix(&channels).unwrap();
            let naive = naive_matrix(
                &channels,
                100.0,
                &welch.settings().window,
                noverlap,
                nfft,
                detrend,
            );
            assert_close_to_naive(&g, &naive);
        }
    }
}

fn streamed(
    welch: &miso_spectral::Welch,
    data: &[Vec<f64>],
    chunk_sizes: &mut dyn FnMut() -> usize,
) -> SpectralMatrix {
    let mut accumulator = welch.accumulator(data.len()).unwrap();
    let mut start = 0;
    let len = data[0].len();
    while start < len {
        let end = (start + chunk_sizes().max(1)).min(len);
        let chunk: Vec<&[f64]> = data.iter().map(|c| &c[start..end]).collect();
        accumulator.push_channels(&chunk).unwrap();
        start = end;
    }
    accumulator.finish().unwrap()
}

fn assert_bit_identical(a: &SpectralMatrix, b: &SpectralMatrix) {
    assert_eq!(a.segments(), b.segments());
    assert_eq!(a.frequencies(), b.frequencies());
    for k in 0..a.bins() {
        assert_eq!(a.matrix(k), b.matrix(k), "bin {k}");
    }
}

#[test]
fn streaming_in_any_chunk_size_is_bit_identical_to_one_shot() {
    let data = three_channels(1000, 2);
    let channels: Vec<&[f64]> = data.iter().map(|c| c.as_slice()).collect();
    let nperseg = 64;
    let welch = WelchConfig::new(10.0, nperseg)
        .detrend(Detrend::Linear)
        .build()
        .unwrap();
    let one_shot = welch.spectral_matrix(&channels).unwrap();
    for size in [1, 7, nperseg - 1, nperseg, 1000] {
        assert_bit_identical(&streamed(&welch, &data, &mut || size), &one_shot);
    }
    let mut rng = Rng::new(3);
    assert_bit_identical(
        &streamed(&welch, &data, &mut || (rng.uniform() * 150.0) as usize),
        &one_shot,
    );
    // Interleaved frames, in uneven chunks.
    let frames: Vec<f64> = (0..1000)
        .flat_map(|n| data.iter().map(move |c| c[n]))
        .collect();
    let mut accumulator = welch.accumulator(3).unwrap();
    for chunk in frames.chunks(3 * 37) {
        accumulator.push_interleaved(chunk).unwrap();
    }
    assert_bit_identical(&accumulator.finish().unwrap(), &one_shot);
}

/// Across panels: a stream holds back its samples until a panel of segments is whole and
/// packs a record's last, partial panel to its own count; any chunking (one sample, less
/// than a group of segments, a panel and a bit, the whole record), and any thread count,
/// gives the bits of the one-shot estimate.
#[test]
fn streaming_across_panels_in_any_chunk_size_is_bit_identical_to_one_shot() {
    let data = three_channels(6000, 5);
    let channels: Vec<&[f64]> = data.iter().map(|c| c.as_slice()).collect();
    let nperseg = 64;
    let welch = WelchConfig::new(10.0, nperseg).build().unwrap();
    // 186 segments: five whole panels of 32 and a partial one.
    assert_eq!(welch.settings().segments_in(6000), 186);
    let one_shot = welch.spectral_matrix(&channels).unwrap();
    for threads in [1, 2, 3] {
        for size in [1, 5, 31, 32, 33, 255, 256, 257, 1057, 6000] {
            let streamed = in_pool(threads, || streamed(&welch, &data, &mut || size));
            assert_bit_identical(&streamed, &one_shot);
        }
        let mut rng = Rng::new(threads as u64);
        let mut size = || (rng.uniform() * 700.0) as usize;
        let streamed = in_pool(threads, || streamed(&welch, &data, &mut size));
        assert_bit_identical(&streamed, &one_shot);
    }
}

/// Frames read in place ([`push_frames`](miso_spectral::WelchAccumulator::push_frames)):
/// any subset and order of a C-ordered array's columns, pushed whole or in chunks (a later
/// chunk meeting held samples), on 1–3 threads, give the bits of the one-shot estimate of
/// those columns, on the direct products of few channels and on faer's; a non-finite
/// sample is reported as the columns report it.
#[test]
fn frames_read_in_place_give_the_bits_of_their_columns() {
    let (rows, width) = (3000, 16);
    let mut rng = Rng::new(21);
    let frames: Vec<f64> = rng.white(rows * width);
    let column = |k: usize| -> Vec<f64> { frames.iter().skip(k).step_by(width).copied().collect() };
    let welch = WelchConfig::new(10.0, 32).build().unwrap();
    // 186 segments: panels of 8 (3 channels) and of 32 (14 channels), and a partial one.
    assert_eq!(welch.settings().segments_in(rows), 186);
    let few = vec![15, 2, 7];
    let many: Vec<usize> = (1..15).rev().collect();
    for order in [few, many] {
        let columns: Vec<Vec<f64>> = order.iter().map(|&k| column(k)).collect();
        let slices: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
        let one_shot = welch.spectral_matrix(&slices).unwrap();
        for threads in [1, 2, 3] {
            for rows_per_push in [rows, 1000, 37] {
                let estimate = in_pool(threads, || {
                    let mut accumulator = welch.accumulator(order.len()).unwrap();
                    for chunk in frames.chunks(rows_per_push * width) {
                        accumulator.push_frames(chunk, width, &order).unwrap();
                    }
                    accumulator.finish().unwrap()
                });
                assert_bit_identical(&estimate, &one_shot);
            }
        }
        // The first non-finite sample of the first channel that has one, in the order given.
        let mut bad = frames.clone();
        bad[2500 * width + order[2]] = f64::NAN;
        bad[2000 * width + order[1]] = f64::INFINITY;
        bad[2900 * width + order[0]] = f64::NEG_INFINITY;
        let mut by_frames = welch.accumulator(order.len()).unwrap();
        let mut by_columns = welch.accumulator(order.len()).unwrap();
        by_frames
            .push_frames(&bad[..1000 * width], width, &order)
            .unwrap();
        let split: Vec<Vec<f64>> = order
            .iter()
            .map(|&k| bad.iter().skip(k).step_by(width).copied().collect())
            .collect();
        let head: Vec<&[f64]> = split.iter().map(|c| &c[..1000]).collect();
        let tail: Vec<&[f64]> = split.iter().map(|c| &c[1000..]).collect();
        by_columns.push_channels(&head).unwrap();
        let error = by_frames
            .push_frames(&bad[1000 * width..], width, &order)
            .unwrap_err();
        assert_eq!(
            error.to_string(),
            by_columns.push_channels(&tail).unwrap_err().to_string()
        );
        assert!(matches!(
            error,
            SpectralError::NonFinite { channel: 0, sample: 2900, value } if value == f64::NEG_INFINITY
        ));
    }
    let mut accumulator = welch.accumulator(2).unwrap();
    for (columns, width) in [(vec![0, 16], 16), (vec![0], 16), (vec![0, 1], 0)] {
        assert!(matches!(
            accumulator
                .push_frames(&frames, width, &columns)
                .unwrap_err(),
            SpectralError::FrameColumns { .. }
        ));
    }
    assert!(matches!(
        accumulator
            .push_frames(&frames[..33], 16, &[0, 1])
            .unwrap_err(),
        SpectralError::PartialFrame {
            len: 33,
            channels: 16
        }
    ));
}

#[test]
fn parseval_boxcar_density_integrates_to_the_segment_variance() {
    let mut rng = Rng::new(4);
    let x = rng.white(4096);
    for nperseg in [256, 255] {
        let fs = 50.0;
        let welch = WelchConfig::new(fs, nperseg)
            .window(Window::Boxcar)
            .noverlap(0)
            .build()
            .unwrap();
        let g = welch.spectral_matrix(&[&x]).unwrap();
        let df = fs / nperseg as f64;
        let integral: f64 = g.auto(0).iter().sum::<f64>() * df;
        let segments = g.segments();
        let variance: f64 = (0..segments)
            .map(|s| {
                let seg = &x[s * nperseg..(s + 1) * nperseg];
                let mean = seg.iter().sum::<f64>() / nperseg as f64;
                seg.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / nperseg as f64
            })
            .sum::<f64>()
            / segments as f64;
        assert!(
            (integral / variance - 1.0).abs() < 1e-12,
            "{integral} vs {variance}"
        );
    }
}

#[test]
fn spectrum_scaling_gives_the_amplitude_of_a_bin_centred_tone() {
    // A tone of amplitude A on a bin: spectrum scaling gives A²/2 (one-sided) at that bin.
    let fs = 1024.0;
    let x: Vec<f64> = (0..8192)
        .map(|n| 3.0 * (2.0 * PI * 64.0 * n as f64 / fs).cos())
        .collect();
    let welch = WelchConfig::new(fs, 1024)
        .window(Window::Flattop)
        .scaling(Scaling::Spectrum)
        .build()
        .unwrap();
    let g = welch.spectral_matrix(&[&x]).unwrap();
    assert!((g.auto(0)[64] / 4.5 - 1.0).abs() < 1e-9);
}

#[test]
fn invalid_parameters_are_refused_with_their_numbers() {
    assert_eq!(
        WelchConfig::new(1.0, 0).build().unwrap_err(),
        SpectralError::ZeroSegmentLength
    );
    assert_eq!(
        WelchConfig::new(1.0, 8).noverlap(8).build().unwrap_err(),
        SpectralError::OverlapTooLarge {
            noverlap: 8,
            nperseg: 8
        }
    );
    assert_eq!(
        WelchConfig::new(1.0, 8).nfft(4).build().unwrap_err(),
        SpectralError::FftTooShort {
            nfft: 4,
            nperseg: 8
        }
    );
    assert_eq!(
        WelchConfig::new(0.0, 8).build().unwrap_err(),
        SpectralError::SampleRate(0.0)
    );
    assert_eq!(
        WelchConfig::new(1.0, 8)
            .overlap_fraction(1.0)
            .build()
            .unwrap_err(),
        SpectralError::OverlapFraction(1.0)
    );
    let welch = WelchConfig::new(1.0, 8).build().unwrap();
    assert_eq!(
        welch.spectral_matrix(&[&[0.0; 7]]).unwrap_err(),
        SpectralError::NotEnoughSamples { needed: 8, got: 7 }
    );
    let mut data = vec![0.0; 16];
    data[5] = f64::NAN;
    assert!(matches!(
        welch.spectral_matrix(&[&[0.0; 16], &data]).unwrap_err(),
        SpectralError::NonFinite {
            channel: 1,
            sample: 5,
            ..
        }
    ));
    // Wherever the bad sample is: inside segments (first in channel order wins, even when
    // a later channel's is earlier in time), in the tail no segment covers (21 samples,
    // segments of 8 every 4 cover 0..20), or in a record too short for any segment.
    let clean = vec![0.5; 21];
    let mut early = clean.clone();
    early[2] = f64::NEG_INFINITY;
    let mut late = clean.clone();
    late[11] = f64::NAN;
    let mut tail = clean.clone();
    tail[20] = f64::INFINITY;
    for (channels, channel, sample) in [
        (vec![&clean, &late, &early], 1, 11),
        (vec![&clean, &clean, &tail], 2, 20),
    ] {
        let channels: Vec<&[f64]> = channels.iter().map(|c| c.as_slice()).collect();
        match welch.spectral_matrix(&channels).unwrap_err() {
            SpectralError::NonFinite {
                channel: c,
                sample: n,
                ..
            } => assert_eq!((c, n), (channel, sample)),
            other => panic!("{other:?}"),
        }
    }
    // Every position of the record, whichever segment (or none) it is checked in.
    for at in 0..clean.len() {
        let mut bad = clean.clone();
        bad[at] = f64::NAN;
        match welch.spectral_matrix(&[&clean, &bad]).unwrap_err() {
            SpectralError::NonFinite {
                channel: 1, sample, ..
            } => assert_eq!(sample, at),
            other => panic!("NaN at {at}: {other:?}"),
        }
    }
    assert!(matches!(
        welch.spectral_matrix(&[&tail[14..]]).unwrap_err(),
        SpectralError::NonFinite { sample: 6, .. }
    ));
    assert_eq!(
        welch
            .spectral_matrix(&[&[0.0; 16], &[0.0; 15]])
            .unwrap_err(),
        SpectralError::ChannelLength {
            channel: 1,
            expected: 16,
            got: 15
        }
    );
    let mut accumulator = welch.accumulator(2).unwrap();
    assert_eq!(
        accumulator.push_interleaved(&[1.0, 2.0, 3.0]).unwrap_err(),
        SpectralError::PartialFrame {
            len: 3,
            channels: 2
        }
    );
    accumulator
        .push_interleaved(&[1.0, 2.0, 3.0, f64::INFINITY])
        .unwrap_err();
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn matrix_is_hermitian_with_non_negative_real_diagonal(
        seed in any::<u64>(),
        nperseg in 4usize..80,
        overlap in 0.0f64..0.9,
        extra in 0usize..40,
        len in 100usize..600,
    ) {
        let data = three_channels(len.max(nperseg), seed);
        let channels: Vec<&[f64]> = data.iter().map(|c| c.as_slice()).collect();
        let welch = WelchConfig::new(1.0, nperseg)
            .overlap_fraction(overlap)
            .nfft(nperseg + extra)
            .build()
            .unwrap();
        let g = welch.spectral_matrix(&channels).unwrap();
        for k in 0..g.bins() {
            for i in 0..3 {
                prop_assert!(g.get(k, i, i).re >= 0.0);
                prop_assert_eq!(g.get(k, i, i).im, 0.0);
                for j in 0..3 {
                    prop_assert_eq!(g.get(k, i, j), g.get(k, j, i).conj());
                }
            }
            for i in 0..3 {
                for j in 0..3 {
                    let c = g.coherence(i, j)[k];
                    prop_assert!(c.is_nan() || (0.0..=1.0 + 1e-12).contains(&c), "{}", c);
                }
            }
        }
    }
}

/// A push refuses its first non-finite sample in channel order (the first channel that
/// holds one, even when a later channel's is earlier in time), at its index in the stream,
/// for small pushes searched channel by channel and large ones (from 2^20 samples) whose
/// channels are searched side by side; a clean push before it counts in the index.
#[test]
fn a_push_refuses_the_first_non_finite_sample_in_channel_order() {
    let welch = WelchConfig::new(1.0, 64).build().unwrap();
    for len in [100, 300_000] {
        let clean = vec![0.25; len];
        let mut early = clean.clone();
        early[3] = f64::NAN;
        let mut late = clean.clone();
        late[len - 7] = f64::INFINITY;
        let mut accumulator = welch.accumulator(4).unwrap();
        let (clean, early, late) = (clean.as_slice(), early.as_slice(), late.as_slice());
        accumulator.push_channels(&[clean; 4]).unwrap();
        let refused = accumulator
            .push_channels(&[clean, late, early, late])
            .unwrap_err();
        assert_eq!(
            refused,
            SpectralError::NonFinite {
                channel: 1,
                sample: len + len - 7,
                value: f64::INFINITY,
            },
            "{len} samples per channel"
        );
    }
}

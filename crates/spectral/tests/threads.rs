//! The cross-spectral matrix is bit for bit the same whatever the number of threads, one-shot
//! or streamed, and for block boundaries that do and do not fall on the end of the record.

use miso_spectral::{Detrend, Miso, SpectralMatrix, WelchConfig};

use crate::common::in_pool;
use miso_testkit::noise;

fn assert_bit_identical(a: &SpectralMatrix, b: &SpectralMatrix, what: &str) {
    assert_eq!(a.segments(), b.segments(), "{what}");
    assert_eq!(a.frequencies(), b.frequencies(), "{what}");
    for k in 0..a.bins() {
        for (x, y) in a.matrix(k).iter().zip(b.matrix(k)) {
            assert_eq!(x.re.to_bits(), y.re.to_bits(), "{what}: bin {k}");
            assert_eq!(x.im.to_bits(), y.im.to_bits(), "{what}: bin {k}");
        }
    }
}

#[test]
fn one_shot_and_streamed_are_identical_for_1_to_5_threads() {
    // 37 segments of 64 (step 32): four whole blocks of 8 and a partial one.
    for (len, detrend) in [(1216, Detrend::Constant), (1250, Detrend::Linear)] {
        let data = noise(4, len, 11);
        let channels: Vec<&[f64]> = data.iter().map(Vec::as_slice).collect();
        let welch = WelchConfig::new(100.0, 64)
            .detrend(detrend)
            .build()
            .unwrap();
        let reference = in_pool(1, || welch.spectral_matrix(&channels).unwrap());
        assert_eq!(reference.segments(), welch.settings().segments_in(len));
        for threads in 1..=5 {
            let one_shot = in_pool(threads, || welch.spectral_matrix(&channels).unwrap());
            assert_bit_identical(
                &one_shot,
                &reference,
                &format!("one-shot, {threads} threads"),
            );
            for chunk in [1, 29, 333, len] {
                let streamed = in_pool(threads, || {
                    let mut accumulator = welch.accumulator(4).unwrap();
                    let mut start = 0;
                    while start < len {
                        let end = (start + chunk).min(len);
                        let part: Vec<&[f64]> = data.iter().map(|c| &c[start..end]).collect();
                        accumulator.push_channels(&part).unwrap();
                        start = end;
                    }
                    accumulator.finish().unwrap()
                });
                assert_bit_identical(
                    &streamed,
                    &reference,
                    &format!("streamed in chunks of {chunk}, {threads} threads"),
                );
            }
        }
    }
}

#[test]
fn set_sample_rate_equals_a_plan_built_with_that_rate() {
    let data = noise(3, 3000, 5);
    let channels: Vec<&[f64]> = data.iter().map(Vec::as_slice).collect();
    let fs = 9_999.999_7;
    let direct = WelchConfig::new(fs, 256)
        .build()
        .unwrap()
        .spectral_matrix(&channels)
        .unwrap();
    let mut accumulator = WelchConfig::new(1.0, 256)
        .build()
        .unwrap()
        .accumulator(3)
        .unwrap();
    accumulator.push_channels(&channels).unwrap();
    accumulator.set_sample_rate(fs).unwrap();
    let relabelled = accumulator.finish().unwrap();
    assert_bit_identical(&relabelled, &direct, "relabelled");
    assert_eq!(relabelled.settings().fs, fs);
    let mut accumulator = WelchConfig::new(1.0, 256)
        .build()
        .unwrap()
        .accumulator(1)
        .unwrap();
    assert!(accumulator.set_sample_rate(0.0).is_err());
    assert!(accumulator.set_sample_rate(f64::NAN).is_err());
}

#[test]
fn conditioning_is_identical_for_1_to_3_threads() {
    let data = noise(4, 40_000, 9);
    let mut channels: Vec<Vec<f64>> = data.clone();
    // make the inputs correlated and the output depend on them
    for n in 0..channels[0].len() {
        channels[1][n] += 0.5 * data[0][n];
        channels[3][n] += data[0][n] - 0.7 * data[1][n] + 0.2 * data[2][n];
    }
    let slices: Vec<&[f64]> = channels.iter().map(|c| c.as_slice()).collect();
    // 1025 bins: several parallel tasks and a short last one
    let matrix = WelchConfig::new(1.0, 2048)
        .build()
        .unwrap()
        .spectral_matrix(&slices)
        .unwrap();
    let reference = in_pool(1, || Miso::analyse(&matrix, &[0, 1, 2], 3).unwrap());
    for threads in 2..=3 {
        let other = in_pool(threads, || Miso::analyse(&matrix, &[0, 1, 2], 3).unwrap());
        assert_eq!(other.frequencies, reference.frequencies);
        for (a, b) in [
            (&other.partial, &reference.partial),
            (&other.ordinary, &reference.ordinary),
            (&other.partial_all_others, &reference.partial_all_others),
            (&other.coherent_output_psd, &reference.coherent_output_psd),
        ] {
            assert_eq!(a.len(), 3);
            for (x, y) in a.iter().zip(b) {
                assert_eq!(x.len(), 1025);
                assert!(x.iter().zip(y).all(|(u, v)| u.to_bits() == v.to_bits()));
            }
        }
        assert_eq!(other.multiple, reference.multiple);
        assert_eq!(other.noise_psd, reference.noise_psd);
        assert_eq!(other.conditioned_frf, reference.conditioned_frf);
        assert_eq!(other.warnings, reference.warnings);
    }
}

#[test]
fn conditioning_of_many_inputs_is_identical_for_1_to_3_threads() {
    // 23 inputs and an output, 257 bins: three parallel tasks, the last a part stripe.
    let mut channels = noise(24, 256 * 41, 21);
    for c in 1..24 {
        let (before, rest) = channels.split_at_mut(c);
        for (v, p) in rest[0].iter_mut().zip(&before[c - 1]) {
            *v += 0.8 * p;
        }
    }
    let slices: Vec<&[f64]> = channels.iter().map(|c| c.as_slice()).collect();
    let matrix = WelchConfig::new(1.0, 512)
        .build()
        .unwrap()
        .spectral_matrix(&slices)
        .unwrap();
    let inputs: Vec<usize> = (0..23).collect();
    let bits = |m: &Miso| -> Vec<u64> {
        let mut all: Vec<f64> = Vec::new();
        for i in 0..23 {
            all.extend(&m.ordinary[i]);
            all.extend(&m.partial[i]);
            all.extend(&m.partial_all_others[i]);
            all.extend(&m.conditioned_input_psd[i]);
            all.extend(&m.conditioned_output_psd[i]);
            all.extend(&m.coherent_output_psd[i]);
            all.extend(m.conditioned_frf[i].iter().flat_map(|v| [v.re, v.im]));
        }
        all.extend(&m.multiple);
        all.extend(&m.noise_psd);
        all.iter().map(|v| v.to_bits()).collect()
    };
    let reference = in_pool(1, || Miso::analyse(&matrix, &inputs, 23).unwrap());
    assert_eq!(reference.warnings.singular_bins, 0);
    for threads in 2..=3 {
        let other = in_pool(threads, || Miso::analyse(&matrix, &inputs, 23).unwrap());
        assert_eq!(bits(&other), bits(&reference), "{threads} threads");
        assert_eq!(other.warnings, reference.warnings, "{threads} threads");
    }
}

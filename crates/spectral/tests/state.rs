//! Saved Welch states (binary and JSON) and merged records: bit for bit where the
//! documentation says so, the segment-weighted mean to rounding, and typed errors for
//! mismatched settings and corrupt input.
#![allow(clippy::needless_range_loop)] // the shared helpers' index loops read as the formulas

use crate::common::{in_pool, Rng};
use miso_spectral::{
    Detrend, Scaling, SpectralError, SpectralMatrix, Symmetry, Welch, WelchAccumulator,
    WelchConfig, WelchState, Window, STATE_FORMAT_VERSION,
};

fn record(channels: usize, len: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Rng::new(seed);
    let x = rng.white(len);
    (0..channels)
        .map(|c| {
            x.iter()
                .map(|v| (c + 1) as f64 * v + rng.normal())
                .collect()
        })
        .collect()
}

/// Push `data[.., from..to]` in chunks of `chunk`.
fn push(
    accumulator: &mut WelchAccumulator,
    data: &[Vec<f64>],
    from: usize,
    to: usize,
    chunk: usize,
) {
    let mut start = from;
    while start < to {
        let end = (start + chunk).min(to);
        let part: Vec<&[f64]> = data.iter().map(|c| &c[start..end]).collect();
        accumulator.push_channels(&part).unwrap();
        start = end;
    }
}

fn streamed(welch: &Welch, data: &[Vec<f64>], chunk: usize) -> WelchAccumulator {
    let mut accumulator = welch.accumulator(data.len()).unwrap();
    push(&mut accumulator, data, 0, data[0].len(), chunk);
    accumulator
}

fn assert_bit_identical(a: &SpectralMatrix, b: &SpectralMatrix, what: &str) {
    assert_eq!(a.segments(), b.segments(), "{what}");
    assert_eq!(a.samples(), b.samples(), "{what}");
    assert_eq!(a.frequencies(), b.frequencies(), "{what}");
    for k in 0..a.bins() {
        for (x, y) in a.matrix(k).iter().zip(b.matrix(k)) {
            assert_eq!(x.re.to_bits(), y.re.to_bits(), "{what}: bin {k}");
            assert_eq!(x.im.to_bits(), y.im.to_bits(), "{what}: bin {k}");
        }
    }
}

fn plan() -> Welch {
    WelchConfig::new(250.0, 64)
        .noverlap(40)
        .nfft(80)
        .window(Window::Tukey { alpha: 0.3 })
        .detrend(Detrend::Linear)
        .build()
        .unwrap()
}

#[test]
fn a_state_saved_mid_stream_continues_to_the_bits_of_the_uninterrupted_run() {
    let welch = plan();
    let len = 4000;
    let data = record(3, len, 1);
    let reference = in_pool(2, || streamed(&welch, &data, 500).finish().unwrap());
    assert_eq!(reference.segments(), welch.settings().segments_in(len));
    // Cuts before the first segment, inside the held-back blocks, and near the end.
    for cut in [10, 64, 700, 1333, 2900, 3999] {
        for (before, after) in [(1, 3), (3, 1), (2, 2)] {
            let first = in_pool(before, || {
                let mut accumulator = welch.accumulator(3).unwrap();
                push(&mut accumulator, &data, 0, cut, 97);
                accumulator.state()
            });
            assert_eq!(first.samples(), cut as u64);
            let bytes = first.to_bytes();
            let json = first.to_json().unwrap();
            let from_bytes = WelchState::from_bytes(&bytes).unwrap();
            let from_json = WelchState::from_json(&json).unwrap();
            assert_eq!(from_bytes.to_bytes(), bytes, "binary round trip");
            assert_eq!(from_json.to_bytes(), bytes, "JSON round trip");
            for (how, state) in [("binary", from_bytes), ("json", from_json)] {
                let resumed = in_pool(after, || {
                    let mut accumulator = match how {
                        "binary" => state.into_accumulator().unwrap(),
                        _ => WelchAccumulator::from_state(&welch, state).unwrap(),
                    };
                    push(&mut accumulator, &data, cut, len, 211);
                    accumulator.finish().unwrap()
                });
                assert_bit_identical(
                    &resumed,
                    &reference,
                    &format!("cut {cut}, {how}, threads {before} then {after}"),
                );
            }
        }
    }
}

#[test]
fn a_finished_state_finishes_without_the_stream() {
    let welch = plan();
    let data = record(2, 1500, 2);
    let reference = streamed(&welch, &data, 1500).finish().unwrap();
    let state = streamed(&welch, &data, 33).state();
    let restored = WelchState::from_bytes(&state.to_bytes())
        .unwrap()
        .into_accumulator()
        .unwrap();
    assert_bit_identical(&restored.finish().unwrap(), &reference, "restored");
}

#[test]
fn every_f64_bit_pattern_survives_json_and_binary() {
    // Pending samples are stored as pushed: fewer than nperseg keep them all.
    let welch = WelchConfig::new(1.0, 4096).build().unwrap();
    let mut special = vec![
        -0.0,
        0.0,
        f64::from_bits(1),                      // smallest subnormal
        -f64::from_bits(0x000f_ffff_ffff_ffff), // largest subnormal
        f64::MIN_POSITIVE,
        f64::MAX,
        f64::MIN,
        f64::EPSILON,
        0.1,
        1.0 / 3.0,
        2.225_073_858_507_201e-308,
        9_007_199_254_740_993.0,
    ];
    let mut rng = Rng::new(3);
    while special.len() < 4000 {
        let value = f64::from_bits(rng.next_u64());
        if value.is_finite() {
            special.push(value);
        }
    }
    let mut accumulator = welch.accumulator(1).unwrap();
    accumulator.push_channels(&[&special]).unwrap();
    let state = accumulator.state();
    let bytes = state.to_bytes();
    let json = state.to_json().unwrap();
    let from_json = WelchState::from_json(&json).unwrap();
    assert_eq!(from_json.to_bytes(), bytes);
    assert_eq!(WelchState::from_bytes(&bytes).unwrap().to_bytes(), bytes);
    // And the sums of a real estimate.
    let data = record(2, 3000, 4);
    let state = streamed(&plan(), &data, 3000).state();
    let bytes = state.to_bytes();
    assert_eq!(
        WelchState::from_json(&state.to_json().unwrap())
            .unwrap()
            .to_bytes(),
        bytes
    );
}

#[test]
fn the_state_exposes_what_rebuilds_its_plan() {
    let welch = plan();
    let state = welch.accumulator(2).unwrap().state();
    assert_eq!(state.format_version(), STATE_FORMAT_VERSION);
    assert_eq!(state.channels(), 2);
    assert_eq!(state.fs(), 250.0);
    let rebuilt = state.config().build().unwrap();
    assert_eq!(rebuilt.settings(), welch.settings());
}

/// `Σ_records n_r · G_r / Σ_records n_r`, entry by entry, against the merged estimate, with
/// the error bound relative to `Σ n_r·|G_r| / Σ n_r`.
fn assert_weighted_mean(merged: &SpectralMatrix, parts: &[&SpectralMatrix]) {
    let total: usize = parts.iter().map(|g| g.segments()).sum();
    assert_eq!(merged.segments(), total);
    let mut worst = 0.0f64;
    for k in 0..merged.bins() {
        for (at, value) in merged.matrix(k).iter().enumerate() {
            let mut mean = miso_spectral::Complex64::new(0.0, 0.0);
            let mut magnitude = 0.0;
            for g in parts {
                let n = g.segments() as f64;
                mean += g.matrix(k)[at] * n;
                magnitude += g.matrix(k)[at].norm() * n;
            }
            mean /= total as f64;
            magnitude /= total as f64;
            let error = (value - mean).norm() / magnitude;
            assert!(error <= 1e-12, "bin {k}, entry {at}: {value} vs {mean}");
            worst = worst.max(error);
        }
    }
    assert!(worst > 0.0 || merged.bins() > 0);
}

#[test]
fn merging_records_gives_the_segment_weighted_mean_of_their_estimates() {
    for welch in [
        plan(),
        WelchConfig::new(1000.0, 128)
            .scaling(Scaling::Spectrum)
            .build()
            .unwrap(),
    ] {
        let a = record(3, 5000, 5);
        let b = record(3, 1913, 6);
        let c = record(3, 777, 7);
        let g_a = streamed(&welch, &a, 5000).finish().unwrap();
        let g_b = streamed(&welch, &b, 1913).finish().unwrap();
        let g_c = streamed(&welch, &c, 777).finish().unwrap();
        let mut merged = streamed(&welch, &a, 301);
        merged.merge(streamed(&welch, &b, 64)).unwrap();
        merged.merge(streamed(&welch, &c, 1)).unwrap();
        let settings = welch.settings();
        assert_eq!(
            merged.segments(),
            settings.segments_in(5000) + settings.segments_in(1913) + settings.segments_in(777)
        );
        assert_eq!(merged.samples(), 5000 + 1913 + 777);
        let merged = merged.finish().unwrap();
        assert_eq!(merged.samples(), 5000 + 1913 + 777);
        assert_weighted_mean(&merged, &[&g_a, &g_b, &g_c]);
    }
}

#[test]
fn no_segment_spans_the_boundary_between_records() {
    // Two halves of one record, merged, have fewer segments than the whole: the segments that
    // would straddle the cut are not formed.
    let welch = WelchConfig::new(1.0, 64).build().unwrap();
    let data = record(1, 1000, 8);
    let (head, tail): (Vec<Vec<f64>>, Vec<Vec<f64>>) =
        (vec![data[0][..500].to_vec()], vec![data[0][500..].to_vec()]);
    let mut merged = streamed(&welch, &head, 1000);
    merged.merge(streamed(&welch, &tail, 1000)).unwrap();
    assert_eq!(merged.segments(), 2 * welch.settings().segments_in(500));
    assert!(merged.segments() < welch.settings().segments_in(1000));
}

#[test]
fn samples_pushed_after_a_merge_start_a_new_record() {
    let welch = plan();
    let (a, b, c) = (record(2, 1200, 9), record(2, 900, 10), record(2, 1500, 11));
    let mut pushed = streamed(&welch, &a, 100);
    pushed.merge(streamed(&welch, &b, 100)).unwrap();
    push(&mut pushed, &c, 0, 1500, 100);
    let pushed = pushed.finish().unwrap();
    let parts: Vec<SpectralMatrix> = [&a, &b, &c]
        .iter()
        .map(|r| streamed(&welch, r, 100).finish().unwrap())
        .collect();
    assert_weighted_mean(&pushed, &parts.iter().collect::<Vec<_>>());
}

#[test]
fn merge_bits_depend_on_the_records_not_on_threads_chunks_or_saving() {
    let welch = plan();
    let (a, b) = (record(4, 6000, 12), record(4, 2500, 13));
    let reference = in_pool(1, || {
        let mut merged = streamed(&welch, &a, 6000);
        merged.merge(streamed(&welch, &b, 2500)).unwrap();
        merged.finish().unwrap()
    });
    for (threads, chunk) in [(3, 77), (2, 1000), (1, 5)] {
        let merged = in_pool(threads, || {
            // A split over three workers' worth of chunks, B saved and loaded on the way.
            let mut merged = streamed(&welch, &a, chunk);
            let b_state =
                WelchState::from_bytes(&streamed(&welch, &b, chunk + 1).state().to_bytes())
                    .unwrap();
            merged.merge(b_state.into_accumulator().unwrap()).unwrap();
            merged.finish().unwrap()
        });
        assert_bit_identical(
            &merged,
            &reference,
            &format!("{threads} threads, chunk {chunk}"),
        );
    }
    // Merging an estimate without segments changes no bit.
    let alone = streamed(&welch, &a, 6000).finish().unwrap();
    let mut with_empty = streamed(&welch, &a, 6000);
    with_empty.merge(welch.accumulator(4).unwrap()).unwrap();
    let short = record(4, 30, 14);
    with_empty.merge(streamed(&welch, &short, 30)).unwrap();
    let with_empty = with_empty.finish().unwrap();
    assert_eq!(with_empty.samples(), 6030);
    for k in 0..alone.bins() {
        for (x, y) in alone.matrix(k).iter().zip(with_empty.matrix(k)) {
            assert_eq!(x.re.to_bits(), y.re.to_bits());
            assert_eq!(x.im.to_bits(), y.im.to_bits());
        }
    }
}

fn expect_differ(result: Result<(), SpectralError>, setting: &str) {
    match result {
        Err(SpectralError::SettingsDiffer { what, .. }) => assert_eq!(what, setting),
        other => panic!("{setting}: expected SettingsDiffer, got {other:?}"),
    }
}

#[test]
fn merging_different_settings_is_refused_naming_the_setting() {
    let base = || WelchConfig::new(100.0, 64);
    let ours = base().build().unwrap().accumulator(2).unwrap();
    let cases: [(&str, WelchConfig, usize); 9] = [
        ("window", base().window(Window::Hamming), 2),
        ("window", base().window(Window::Kaiser { beta: 1.0 }), 2),
        ("nperseg", WelchConfig::new(100.0, 128).noverlap(32), 2),
        ("noverlap", base().noverlap(16), 2),
        ("nfft", base().nfft(128), 2),
        ("detrend", base().detrend(Detrend::Linear), 2),
        ("scaling", base().scaling(Scaling::Spectrum), 2),
        ("symmetry", base().symmetry(Symmetry::Symmetric), 2),
        ("channels", base(), 3),
    ];
    for (setting, config, channels) in cases {
        let other = config
            .clone()
            .build()
            .unwrap()
            .accumulator(channels)
            .unwrap();
        expect_differ(ours.check_mergeable(&other), setting);
        let mut target = base().build().unwrap().accumulator(2).unwrap();
        expect_differ(target.merge(other), setting);
        // A state loaded on a plan of other settings is refused alike (the channel count is
        // the state's own, not the plan's).
        if setting == "channels" {
            continue;
        }
        let state = config
            .clone()
            .build()
            .unwrap()
            .accumulator(channels)
            .unwrap()
            .state();
        let result = WelchAccumulator::from_state(&base().build().unwrap(), state).map(|_| ());
        expect_differ(result, setting);
    }
    let error = SpectralError::SettingsDiffer {
        what: "nfft",
        ours: "64".into(),
        theirs: "128".into(),
    };
    assert_eq!(
        error.to_string(),
        "Welch settings differ: nfft is 64 here, 128 in the other estimate"
    );
}

#[test]
fn sample_rates_within_1e9_relative_agree() {
    let data = record(1, 700, 15);
    let estimate = |fs: f64| {
        let welch = WelchConfig::new(fs, 64).build().unwrap();
        streamed(&welch, &data, 700)
    };
    let mut ours = estimate(48_000.0);
    ours.merge(estimate(48_000.0 * (1.0 + 5e-10))).unwrap();
    ours.merge(estimate(48_000.0 * (1.0 - 9e-10))).unwrap();
    assert_eq!(ours.settings().fs, 48_000.0, "the receiver keeps its rate");
    expect_differ(ours.merge(estimate(48_000.0 * (1.0 + 1e-6))), "sample rate");
    // A state keeps its own rate when loaded on a plan of a rate that agrees.
    let state = estimate(48_000.0 * (1.0 + 5e-10)).state();
    let plan = WelchConfig::new(48_000.0, 64).build().unwrap();
    let loaded = WelchAccumulator::from_state(&plan, state.clone()).unwrap();
    assert_eq!(loaded.settings().fs, state.fs());
    assert_bit_identical(
        &loaded.finish().unwrap(),
        &estimate(48_000.0 * (1.0 + 5e-10)).finish().unwrap(),
        "state on a plan of an agreeing rate",
    );
}

fn small_state() -> WelchState {
    let welch = WelchConfig::new(10.0, 16)
        .window(Window::Kaiser { beta: 4.0 })
        .build()
        .unwrap();
    let data = record(2, 300, 16);
    let mut accumulator = welch.accumulator(2).unwrap();
    // Leaves samples pending.
    push(&mut accumulator, &data, 0, 300, 300);
    accumulator.state()
}

#[test]
fn another_format_version_is_a_typed_error() {
    let state = small_state();
    let mut bytes = state.to_bytes();
    bytes[8..12].copy_from_slice(&1u32.to_le_bytes());
    assert_eq!(
        WelchState::from_bytes(&bytes),
        Err(SpectralError::StateVersion {
            found: 1,
            supported: STATE_FORMAT_VERSION
        })
    );
    let json = state
        .to_json()
        .unwrap()
        .replacen("\"format_version\":2", "\"format_version\":7", 1);
    assert_eq!(
        WelchState::from_json(&json),
        Err(SpectralError::StateVersion {
            found: 7,
            supported: STATE_FORMAT_VERSION
        })
    );
    // A future layout with other fields still reports its version, not a missing field.
    let future = r#"{"format_version": 9, "something": []}"#;
    assert!(matches!(
        WelchState::from_json(future),
        Err(SpectralError::StateVersion { found: 9, .. })
    ));
}

fn expect_invalid(bytes: &[u8], what: &str) {
    match WelchState::from_bytes(bytes) {
        Err(SpectralError::InvalidState(_)) => {}
        other => panic!("{what}: expected InvalidState, got {other:?}"),
    }
}

#[test]
fn corrupt_bytes_are_errors_never_panics() {
    let state = small_state();
    assert!(state.pending_samples() > 0);
    let bytes = state.to_bytes();
    assert_eq!(WelchState::from_bytes(&bytes).as_ref(), Ok(&state));
    for len in 0..bytes.len() {
        expect_invalid(&bytes[..len], &format!("truncated to {len}"));
    }
    let mut long = bytes.clone();
    long.push(0);
    expect_invalid(&long, "trailing byte");
    let mut magic = bytes.clone();
    magic[0] = b'X';
    expect_invalid(&magic, "magic");
    expect_invalid(b"", "empty");
    // Lengths that run past the end, or overflow, are refused before they size anything.
    let sums_at = 104;
    let sums = u64::from_le_bytes(bytes[sums_at..sums_at + 8].try_into().unwrap());
    let pending_at = sums_at + 8 + 8 * sums as usize;
    for (at, value) in [
        (sums_at, u64::MAX),
        (sums_at, 1 << 40),
        (sums_at, sums + 1),
        (pending_at, u64::MAX),
        (pending_at, 1 << 61),
        (pending_at, 1 << 40),
        (56, u64::MAX), // channels
        (56, 1 << 32),
        (20, u64::MAX), // nperseg
        (36, 1 << 40),  // nfft
        (28, 16),       // noverlap = nperseg
        (80, 8),        // record segments
        (88, 0),        // record samples
        (64, 0),        // segments
        (96, 3),        // lanes
    ] {
        let mut patched = bytes.clone();
        patched[at..at + 8].copy_from_slice(&value.to_le_bytes());
        assert!(
            WelchState::from_bytes(&patched).is_err(),
            "offset {at} = {value} was accepted"
        );
    }
    // A non-finite pending sample.
    let mut nan = bytes.clone();
    let last = nan.len() - 8;
    nan[last..].copy_from_slice(&f64::NAN.to_le_bytes());
    expect_invalid(&nan, "NaN pending sample");
    // Every single byte changed to a few values: an error or a usable state, never a panic.
    for at in 0..bytes.len() {
        for value in [0x00, 0x01, 0x7f, 0x80, 0xff] {
            let mut patched = bytes.clone();
            patched[at] = value;
            if let Ok(state) = WelchState::from_bytes(&patched) {
                if let Ok(accumulator) = state.into_accumulator() {
                    let _ = accumulator.finish();
                }
            }
        }
    }
}

#[test]
fn corrupt_json_is_an_error() {
    let state = small_state();
    let json = state.to_json().unwrap();
    assert_eq!(WelchState::from_json(&json).as_ref(), Ok(&state));
    for len in [0, 1, json.len() / 2, json.len() - 1] {
        assert!(matches!(
            WelchState::from_json(&json[..len]),
            Err(SpectralError::InvalidState(_))
        ));
    }
    let wrong_channels = json.replacen("\"channels\":2", "\"channels\":3", 1);
    assert!(matches!(
        WelchState::from_json(&wrong_channels),
        Err(SpectralError::InvalidState(_))
    ));
    let unknown = json.replacen('{', "{\"extra\":1,", 1);
    assert!(WelchState::from_json(&unknown).is_err());
}

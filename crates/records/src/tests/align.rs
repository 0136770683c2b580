//! Channels whose first samples were taken at different times (MDF 4 channel groups written
//! by asammdf, TDMS channels written by nptdms with their own `wf_start_time` /
//! `wf_start_offset`): aligned onto the first channel's time grid by default, refused with
//! the offset on request; the phase of the cross-spectrum after alignment against the
//! delay's.

use super::common::rig_fixture;
use crate::resample::Resampler;
use crate::{ErrorKind, Format, OpenOptions, ReadOptions, Recording, StartTimes};
use std::f64::consts::PI;
use std::path::Path;

const FS: f64 = 1000.0;
/// Samples per channel in both fixtures.
const N: usize = 1024;

/// Every sample of `columns` of `path`, through [`crate::open`] with `options`; also
/// the warnings.
fn read(path: &Path, options: &OpenOptions, columns: &[usize]) -> (Vec<Vec<f64>>, Vec<String>) {
    let mut record = crate::open(path, options).unwrap();
    record.select(columns).unwrap();
    let mut out = vec![Vec::new(); columns.len()];
    while let Some(batch) = record.next_batch().unwrap() {
        for piece in batch {
            for (column, &c) in out.iter_mut().zip(columns) {
                column.extend_from_slice(&piece.columns[c]);
            }
        }
    }
    (out, record.warnings())
}

/// The samples of channel `channel` as the file holds them.
fn raw(recording: &mut dyn Recording, channel: usize) -> Vec<f64> {
    let mut out = vec![Vec::new()];
    while recording.next_block(&[channel], &mut out).unwrap() {}
    out.pop().unwrap()
}

/// The phase (rad) of the Welch cross-spectrum `sum conj(A) B` of `a` and `b` at `f` Hz:
/// Hann segments of 128 samples, half overlapping, each transformed by the direct DFT sum.
fn cross_phase(a: &[f64], b: &[f64], f: f64) -> f64 {
    const SEG: usize = 128;
    let window: Vec<f64> = (0..SEG)
        .map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / SEG as f64).cos())
        .collect();
    let (mut re, mut im) = (0.0, 0.0);
    let mut start = 0;
    while start + SEG <= a.len().min(b.len()) {
        let dft = |x: &[f64]| {
            let (mut r, mut i) = (0.0, 0.0);
            for (n, (&v, &w)) in x[start..start + SEG].iter().zip(&window).enumerate() {
                let (s, c) = (2.0 * PI * f * n as f64 / FS).sin_cos();
                r += w * v * c;
                i -= w * v * s;
            }
            (r, i)
        };
        let (ar, ai) = dft(a);
        let (br, bi) = dft(b);
        // conj(A) * B
        re += ar * br + ai * bi;
        im += ar * bi - ai * br;
        start += SEG / 2;
    }
    im.atan2(re)
}

/// Checks that `aligned` is `reference` delayed by `delay_s` in its passband: the
/// cross-spectrum's phase is `-2 pi f delay` (to 2 % of it at 400 Hz), where combining the
/// two sample by sample would give 0.
fn assert_delayed(reference: &[f64], aligned: &[f64], delay_s: f64) {
    for f in [50.0, 125.0, 250.0, 375.0, 400.0] {
        let truth = -2.0 * PI * f * delay_s;
        let phase = cross_phase(reference, aligned, f);
        assert!(
            (phase - truth).abs() < 0.02 * 2.0 * PI * 400.0 * delay_s.abs(),
            "at {f} Hz: phase {phase} rad, the delay's {truth} rad"
        );
    }
}

#[test]
fn mdf4_groups_that_start_apart_are_aligned_onto_the_first_groups_grid() {
    let path = rig_fixture("mdf4", "offsets.mf4");
    let mut file = crate::open_recording(&path, Format::Mdf4, &ReadOptions::default()).unwrap();
    let x = raw(&mut file, 0);
    assert_eq!(x.len(), N);
    let (got, warnings) = read(&path, &OpenOptions::default(), &[0, 1, 2]);
    // 'b' is a twentieth of a sample late: taken as it is; 'c' 0.28 samples: aligned, and
    // the rows where the filter reaches past c's ends dropped from every channel.
    let (lead, tail) = Resampler::shifted(FS, FS, -0.28).unwrap().lost_at_ends();
    assert_eq!((lead, tail), (163, 163));
    let kept = lead as usize..N - tail as usize;
    for column in &got {
        assert_eq!(column.len(), kept.len());
    }
    assert_eq!(got[0], x[kept.clone()], "the reference passes bit for bit");
    assert_eq!(got[1], x[kept.clone()], "b is within a tenth of a sample");
    assert_ne!(got[2], got[0]);
    assert_delayed(&got[0], &got[2], 0.28e-3);
    // Sample by sample, the phase would be 0: the error alignment removes.
    assert!(cross_phase(&got[0], &got[1], 400.0).abs() < 1e-12);
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(
        warnings[0].contains(
            "channels aligned onto the time grid of 'a' by band-limited interpolation ('c' starts 0.00028 s (0.280 samples) after it); the first 163 and last 163 samples"
        ),
        "{warnings:?}"
    );
}

#[test]
fn mdf4_alignment_at_a_common_rate() {
    // --resample aligns too: onto a's grid at 500 Hz.
    let path = rig_fixture("mdf4", "offsets.mf4");
    let options = OpenOptions {
        resample: Some(500.0),
        ..OpenOptions::default()
    };
    let (got, warnings) = read(&path, &options, &[0, 2]);
    let (_, lone) = read(&path, &options, &[0]);
    assert!(lone.is_empty(), "{lone:?}");
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("(0.140 samples)"), "{warnings:?}");
    let (lead, tail) = Resampler::shifted(FS, 500.0, -0.28).unwrap().lost_at_ends();
    assert_eq!(got[0].len(), N / 2 - (lead + tail) as usize);
    // At 500 Hz the passband ends at 225 Hz; four segments make the estimate noisier.
    for f in [50.0, 100.0, 150.0, 200.0] {
        let phase = cross_phase_at(&got[0], &got[1], f, 500.0);
        let truth = -2.0 * PI * f * 0.28e-3;
        assert!((phase - truth).abs() < 0.01, "{f} Hz: {phase} vs {truth}");
    }
}

/// [`cross_phase`] for samples at `fs`.
fn cross_phase_at(a: &[f64], b: &[f64], f: f64, fs: f64) -> f64 {
    cross_phase(a, b, f * FS / fs)
}

#[test]
fn mdf4_groups_that_start_apart_are_refused_when_asked() {
    let path = rig_fixture("mdf4", "offsets.mf4");
    let options = OpenOptions {
        start_times: StartTimes::Refuse,
        ..OpenOptions::default()
    };
    let mut record = crate::open(&path, &options).unwrap();
    record.select(&[0, 1]).unwrap();
    assert!(record.next_batch().unwrap().is_some());
    assert!(record.warnings().is_empty());
    let mut record = crate::open(&path, &options).unwrap();
    let err = record.select(&[0, 2]).unwrap_err();
    assert!(matches!(err.kind, ErrorKind::Misaligned(_)), "{err}");
    assert!(
        err.to_string().contains(
            "channel 'c' starts 0.00028 s (0.280 samples) after 'a': channels whose start times differ by more than a tenth of a sample are not combined sample by sample (give start_times = align to align them by time)"
        ),
        "{err}"
    );
}

#[test]
fn tdms_channels_with_their_own_start_times() {
    let path = rig_fixture("tdms", "offsets.tdms");
    let mut file = crate::open_recording(&path, Format::Tdms, &ReadOptions::default()).unwrap();
    let starts: Vec<f64> = (0..4).map(|c| file.start_time_s(c).unwrap()).collect();
    // nptdms's wf_start_offset (b, c) and wf_start_time 280 us later (d).
    let want = [0.0, 0.05e-3, 0.28e-3, 0.28e-3];
    for (got, want) in starts.iter().zip(want) {
        assert!((got - want).abs() < 1e-15, "{starts:?}");
    }
    let x = raw(&mut file, 0);
    let (got, warnings) = read(&path, &OpenOptions::default(), &[0, 1, 2, 3]);
    assert_eq!(got[0], x[163..N - 163]);
    assert_eq!(got[1], got[0]);
    assert_delayed(&got[0], &got[2], 0.28e-3);
    // The same offset told by the time stamp rather than the offset property.
    for (c, d) in got[2].iter().zip(&got[3]) {
        assert!((c - d).abs() < 1e-12, "{c} {d}");
    }
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("'d' starts"), "{warnings:?}");

    let options = OpenOptions {
        start_times: StartTimes::Refuse,
        ..OpenOptions::default()
    };
    let mut record = crate::open(&path, &options).unwrap();
    let err = record.select(&[0, 3]).unwrap_err();
    assert!(
        err.to_string().contains("channel 'd' starts 0.00028"),
        "{err}"
    );
}

//! [`NonFinite::DropSegments`]: the segments that hold a non-finite sample are left out and
//! the others stay on the record's grid, checked against the mean of the one-segment
//! estimates of exactly the segments that are finite; the same whatever the chunking.

use crate::common::Rng;
use miso_spectral::{NonFinite, SpectralError, WelchConfig};

const NPERSEG: usize = 64;
const NOVERLAP: usize = 32;

fn record(len: usize) -> Vec<Vec<f64>> {
    let mut rng = Rng::new(11);
    let x = rng.white(len);
    let y: Vec<f64> = x.iter().map(|v| 0.5 * v + rng.normal()).collect();
    vec![x, y]
}

fn config() -> WelchConfig {
    WelchConfig::new(100.0, NPERSEG).noverlap(NOVERLAP)
}

/// The mean of the one-segment estimates of the grid segments holding no non-finite sample.
fn reference(channels: &[Vec<f64>]) -> (Vec<miso_spectral::Complex64>, usize) {
    let step = NPERSEG - NOVERLAP;
    let len = channels[0].len();
    let one = config().build().unwrap();
    let mut sum: Vec<miso_spectral::Complex64> = Vec::new();
    let mut count = 0;
    for start in (0..=len - NPERSEG).step_by(step) {
        let segment: Vec<&[f64]> = channels
            .iter()
            .map(|c| &c[start..start + NPERSEG])
            .collect();
        if segment.iter().any(|c| c.iter().any(|v| !v.is_finite())) {
            continue;
        }
        let g = one.spectral_matrix(&segment).unwrap();
        let values = g.view().iter().copied().collect::<Vec<_>>();
        if sum.is_empty() {
            sum = values;
        } else {
            for (s, v) in sum.iter_mut().zip(values) {
                *s += v;
            }
        }
        count += 1;
    }
    for s in &mut sum {
        *s /= count as f64;
    }
    (sum, count)
}

#[test]
fn segments_touching_a_non_finite_sample_are_dropped_and_the_rest_kept_on_the_grid() {
    let mut channels = record(4000);
    channels[0][700] = f64::NAN;
    channels[1][701] = f64::NEG_INFINITY;
    channels[1][2500] = f64::INFINITY;
    let (want, kept) = reference(&channels);
    let expected_segments = (4000 - NPERSEG) / (NPERSEG - NOVERLAP) + 1;
    for chunk in [4000, 997, 64, 1] {
        let plan = config()
            .non_finite(NonFinite::DropSegments)
            .build()
            .unwrap();
        let mut acc = plan.accumulator(2).unwrap();
        for start in (0..4000).step_by(chunk) {
            let end = (start + chunk).min(4000);
            acc.push_channels(&[&channels[0][start..end], &channels[1][start..end]])
                .unwrap();
        }
        assert_eq!(acc.first_dropped().map(|(c, s, _)| (c, s)), Some((0, 700)));
        let dropped = acc.dropped_segments();
        let g = acc.finish().unwrap();
        assert_eq!(g.segments(), kept, "chunk {chunk}");
        // Two segments hold samples 700-701, two more sample 2500.
        assert_eq!(dropped, 4, "chunk {chunk}");
        assert_eq!(kept + dropped, expected_segments);
        let got: Vec<_> = g.view().iter().copied().collect();
        let scale = want.iter().map(|v| v.norm()).fold(0.0, f64::max);
        for (a, b) in got.iter().zip(&want) {
            assert!((a - b).norm() <= 1e-12 * scale, "chunk {chunk}: {a} vs {b}");
        }
    }
}

#[test]
fn by_default_a_non_finite_sample_is_refused_with_its_position() {
    let mut channels = record(1000);
    channels[1][321] = f64::NAN;
    let mut acc = config().build().unwrap().accumulator(2).unwrap();
    let err = acc
        .push_channels(&[&channels[0], &channels[1]])
        .unwrap_err();
    assert!(
        matches!(
            err,
            SpectralError::NonFinite {
                channel: 1,
                sample: 321,
                ..
            }
        ),
        "{err:?}"
    );
}

#[test]
fn interleaved_frames_drop_the_same_segments() {
    let mut channels = record(2000);
    channels[0][1000] = f64::NAN;
    let frames: Vec<f64> = (0..2000)
        .flat_map(|n| [channels[0][n], channels[1][n]])
        .collect();
    let plan = config()
        .non_finite(NonFinite::DropSegments)
        .build()
        .unwrap();
    let mut by_columns = plan.accumulator(2).unwrap();
    by_columns
        .push_channels(&[&channels[0], &channels[1]])
        .unwrap();
    let mut by_frames = plan.accumulator(2).unwrap();
    for frame in frames.chunks(2 * 333) {
        by_frames.push_interleaved(frame).unwrap();
    }
    assert_eq!(by_frames.dropped_segments(), by_columns.dropped_segments());
    let (a, b) = (by_columns.finish().unwrap(), by_frames.finish().unwrap());
    assert_eq!(a.segments(), b.segments());
    assert!(a.view().iter().zip(b.view().iter()).all(|(x, y)| x == y));
}

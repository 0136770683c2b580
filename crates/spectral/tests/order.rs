//! Order help: the heuristic order, and the ranges of partial coherence and coherent output
//! fraction over every order, against the two-input formulas written out.

#![allow(clippy::needless_range_loop)] // the shared helpers index their matrices

use crate::common::{add, fir, matrix_of, scaled, Rng};
use miso_spectral::order::{auto_order, order_ranges, OrderError, MAX_ORDER_INPUTS};
use miso_spectral::{Complex64, SpectralError};

fn band_mean(values: impl Iterator<Item = f64>) -> f64 {
    let values: Vec<f64> = values.collect();
    values.iter().sum::<f64>() / values.len() as f64
}

#[test]
fn independent_inputs_keep_their_share_whatever_the_order() {
    // Powers 1, 4, 9 through short filters, noise 2: P = 14, N = 2 (flat in frequency).
    let mut rng = Rng::new(31);
    let len = 64 * 400;
    let x: Vec<Vec<f64>> = (0..3).map(|_| rng.white(len)).collect();
    let y = add(
        &add(&scaled(&x[0], 1.0), &fir(&[0.0, 2.0], &x[1])),
        &add(&scaled(&x[2], -3.0), &scaled(&rng.white(len), 2f64.sqrt())),
    );
    let g = matrix_of(1.0, &[x[0].clone(), x[1].clone(), x[2].clone(), y], 64);
    let band = Some((0.05, 0.45));
    let ranges = order_ranges(&g, &[0, 1, 2], 3, band).unwrap();
    let (powers, total, noise) = ([1.0, 4.0, 9.0], 14.0, 2.0);
    for (range, power) in ranges.iter().zip(powers) {
        // The share of the output does not depend on the order ...
        let fraction = &range.coherent_fraction;
        assert!(fraction.width() < 0.02, "{range:?}");
        assert!(
            (fraction.min - power / (total + noise)).abs() < 0.02,
            "{range:?}"
        );
        // ... the partial coherence, relative to what earlier inputs left, does: least when
        // first, most when last.
        let partial = &range.partial;
        assert!(
            (partial.min - power / (total + noise)).abs() < 0.02,
            "{range:?}"
        );
        assert!(
            (partial.max - power / (power + noise)).abs() < 0.02,
            "{range:?}"
        );
        assert_eq!(partial.min_order[0], range.channel);
        assert_eq!(*partial.max_order.last().unwrap(), range.channel);
    }
    // When the noise dominates, even the partial coherences hardly move.
    let quiet = add(&add(&x[0], &x[1]), &scaled(&rng.white(len), 10.0));
    let g = matrix_of(1.0, &[x[0].clone(), x[1].clone(), quiet], 64);
    for range in order_ranges(&g, &[0, 1], 2, band).unwrap() {
        assert!(range.partial.width() < 0.01, "{range:?}");
        assert!((range.partial.max - 0.01).abs() < 0.005, "{range:?}");
    }
}

/// Two strongly correlated inputs: x2 is mostly x1.
fn correlated(len: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Rng::new(seed);
    let x1 = rng.white(len);
    let x2 = add(&fir(&[0.9, 0.2], &x1), &scaled(&rng.white(len), 0.15));
    let y = add(
        &add(&fir(&[1.0, -0.3], &x1), &scaled(&x2, 0.8)),
        &scaled(&rng.white(len), 0.3),
    );
    vec![x1, x2, y]
}

#[test]
fn correlated_inputs_credit_the_first_placed_and_match_the_two_input_formulas() {
    let g = matrix_of(1.0, &correlated(64 * 200, 8), 64);
    let band = (0.1, 0.4);
    let bins: Vec<usize> = (0..g.bins())
        .filter(|&k| g.frequencies()[k] >= band.0 && g.frequencies()[k] <= band.1)
        .collect();
    let ranges = order_ranges(&g, &[0, 1], 2, Some(band)).unwrap();
    let y = 2;
    for (range, (a, b)) in ranges.iter().zip([(0, 1), (1, 0)]) {
        assert_eq!(range.channel, a);
        // Input a first: its partial is its ordinary coherence, its share |G_ay|²/(G_aa·G_yy).
        let first = band_mean(
            bins.iter()
                .map(|&k| g.get(k, a, y).norm_sqr() / (g.get(k, a, a).re * g.get(k, y, y).re)),
        );
        // Input a after b: G_ay·b = G_ay − G_ab·G_by/G_bb, G_aa·b = G_aa − |G_ba|²/G_bb, ...
        let conditioned = |k: usize| -> (Complex64, f64, f64) {
            let gbb = g.get(k, b, b).re;
            let gay_b = g.get(k, a, y) - g.get(k, b, y) / gbb * g.get(k, a, b);
            let gaa_b = g.get(k, a, a).re - g.get(k, b, a).norm_sqr() / gbb;
            let gyy_b = g.get(k, y, y).re - g.get(k, b, y).norm_sqr() / gbb;
            (gay_b, gaa_b, gyy_b)
        };
        let last_partial = band_mean(bins.iter().map(|&k| {
            let (gay_b, gaa_b, gyy_b) = conditioned(k);
            gay_b.norm_sqr() / (gaa_b * gyy_b)
        }));
        let last_share = band_mean(bins.iter().map(|&k| {
            let (gay_b, gaa_b, _) = conditioned(k);
            gay_b.norm_sqr() / (gaa_b * g.get(k, y, y).re)
        }));
        let (p, f) = (&range.partial, &range.coherent_fraction);
        assert!((p.max - first).abs() < 1e-12 && (p.min - last_partial).abs() < 1e-12);
        assert!((f.max - first).abs() < 1e-12 && (f.min - last_share).abs() < 1e-12);
        assert_eq!(p.max_order, vec![a, b]);
        assert_eq!(p.min_order, vec![b, a]);
        // The first placed takes most of the output.
        assert!(p.width() > 0.5 && f.width() > 0.5, "{range:?}");
    }
    // The input with the higher ordinary coherence goes first.
    let order = auto_order(&g, &[0, 1], 2, Some(band)).unwrap();
    let mean = |i| band_mean(bins.iter().map(|&k| g.coherence(i, 2)[k]));
    assert_eq!(order[0], if mean(0) >= mean(1) { 0 } else { 1 });
}

#[test]
fn auto_order_sorts_by_ordinary_coherence_and_keeps_ties_in_order() {
    let mut rng = Rng::new(3);
    let len = 64 * 100;
    let x: Vec<Vec<f64>> = (0..4).map(|_| rng.white(len)).collect();
    // Coherences with y: x0 small, x1 = x3 (the same signal twice), x2 largest.
    let y = add(
        &add(&scaled(&x[0], 0.3), &scaled(&x[1], 1.0)),
        &add(&scaled(&x[2], 2.0), &scaled(&rng.white(len), 0.5)),
    );
    let g = matrix_of(
        1.0,
        &[x[0].clone(), x[1].clone(), x[2].clone(), x[1].clone(), y],
        64,
    );
    assert_eq!(
        auto_order(&g, &[0, 1, 2, 3], 4, None).unwrap(),
        [2, 1, 3, 0]
    );
    assert_eq!(
        auto_order(&g, &[3, 0, 2, 1], 4, None).unwrap(),
        [2, 3, 1, 0]
    );
    assert_eq!(
        auto_order(&g, &[0, 1], 4, Some((0.6, 0.7))).unwrap_err(),
        OrderError::EmptyBand {
            low: 0.6,
            high: 0.7
        }
    );
    assert_eq!(
        auto_order(&g, &[0, 4], 4, None).unwrap_err(),
        OrderError::Spectral(SpectralError::RepeatedChannel(4))
    );
}

#[test]
fn more_than_five_inputs_are_refused() {
    let mut rng = Rng::new(9);
    let data: Vec<Vec<f64>> = (0..7).map(|_| rng.white(64 * 20)).collect();
    let g = matrix_of(1.0, &data, 64);
    assert_eq!(
        order_ranges(&g, &[0, 1, 2, 3, 4, 5], 6, None).unwrap_err(),
        OrderError::TooManyInputs {
            inputs: 6,
            max: MAX_ORDER_INPUTS
        }
    );
    let five = order_ranges(&g, &[0, 1, 2, 3, 4], 6, None).unwrap();
    assert_eq!(five.len(), 5);
    for (range, channel) in five.iter().zip(0..) {
        assert_eq!(range.channel, channel);
        assert!(range.partial.min <= range.partial.max);
    }
}

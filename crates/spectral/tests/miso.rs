//! Ordered conditioning against independent routes (matrix inverse, product identity,
//! `G_yx·G_xx⁻¹·G_xy`), against exact theory on a synthetic system, and its invariances.

#![allow(clippy::needless_range_loop)] // index loops read as the matrix formulas

use crate::common::{add, fir, fir_response, matrix_of, naive_inverse, scaled, Rng};
use miso_spectral::{Complex64, Miso, SpectralError, SpectralMatrix};

/// Three correlated inputs and an output: x2 and x3 share parts of x1 and each other.
fn system(len: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Rng::new(seed);
    let e: Vec<Vec<f64>> = (0..4).map(|_| rng.white(len)).collect();
    let x1 = e[0].clone();
    let x2 = add(&fir(&[0.6, 0.3], &x1), &e[1]);
    let x3 = add(&add(&fir(&[0.0, -0.4], &x1), &fir(&[0.5], &x2)), &e[2]);
    let y = add(
        &add(&fir(&[1.0, 0.5], &x1), &fir(&[0.0, 0.8, -0.2], &x2)),
        &add(&fir(&[0.3], &x3), &scaled(&e[3], 0.7)),
    );
    vec![x1, x2, x3, y]
}

fn bin_matrix(g: &SpectralMatrix, k: usize, order: &[usize]) -> Vec<Vec<Complex64>> {
    order
        .iter()
        .map(|&i| order.iter().map(|&j| g.get(k, i, j)).collect())
        .collect()
}

#[test]
fn conditioning_agrees_with_the_matrix_inverse_and_its_identities() {
    let data = system(20_000, 11);
    let g = matrix_of(1.0, &data, 128);
    let miso = Miso::analyse(&g, &[0, 1, 2], 3).unwrap();
    assert!(miso.warnings.is_empty(), "{:?}", miso.warnings);
    for k in 1..g.bins() {
        let full = bin_matrix(&g, k, &[0, 1, 2, 3]);
        let inverse = naive_inverse(&full);
        // Partial coherence of each input on all others: |g_iy|²/(g_ii·g_yy).
        for i in 0..3 {
            let expected = inverse[i][3].norm_sqr() / (inverse[i][i].re * inverse[3][3].re);
            assert!(
                (miso.partial_all_others[i][k] - expected).abs() < 1e-9,
                "bin {k} input {i}"
            );
        }
        // The last ordered partial equals its all-others partial.
        assert!((miso.partial[2][k] - miso.partial_all_others[2][k]).abs() < 1e-9);
        // 1 − γ²_y:x = Π (1 − γ²_iy·(i−1)!).
        let product: f64 = (0..3).map(|i| 1.0 - miso.partial[i][k]).product();
        assert!((1.0 - miso.multiple[k] - product).abs() < 1e-9, "bin {k}");
        // γ²_y:x = G_yx·G_xx⁻¹·G_xy / G_yy.
        let gxx: Vec<Vec<Complex64>> = full[..3].iter().map(|row| row[..3].to_vec()).collect();
        let gxx_inverse = naive_inverse(&gxx);
        let mut quadratic = Complex64::new(0.0, 0.0);
        for i in 0..3 {
            for j in 0..3 {
                quadratic += full[3][i] * gxx_inverse[i][j] * full[j][3];
            }
        }
        let expected = quadratic.re / full[3][3].re;
        assert!((miso.multiple[k] - expected).abs() < 1e-9, "bin {k}");
        // Coherent output spectra + noise = output PSD.
        let total: f64 =
            (0..3).map(|i| miso.coherent_output_psd[i][k]).sum::<f64>() + miso.noise_psd[k];
        assert!((total / miso.output_psd[k] - 1.0).abs() < 1e-9, "bin {k}");
        // The first partial is the ordinary coherence.
        assert!((miso.partial[0][k] - miso.ordinary[0][k]).abs() < 1e-12);
        assert!((miso.ordinary[1][k] - g.coherence(1, 3)[k]).abs() < 1e-12);
    }
}

/// Exact spectral matrix of `system` from its filters: every channel is `Σ_s A_cs(f)·e_s`
/// with independent unit white sources `e_s`, so `G_ij = 2·Σ_s conj(A_is)·A_js` (fs = 1).
fn exact_matrix(f: f64) -> Vec<Vec<Complex64>> {
    let h = |taps: &[f64]| fir_response(taps, f, 1.0);
    let one = Complex64::new(1.0, 0.0);
    let zero = Complex64::new(0.0, 0.0);
    let x1 = [one, zero, zero, zero];
    let x2: Vec<Complex64> = (0..4)
        .map(|s| h(&[0.6, 0.3]) * x1[s] + if s == 1 { one } else { zero })
        .collect();
    let x3: Vec<Complex64> = (0..4)
        .map(|s| h(&[0.0, -0.4]) * x1[s] + h(&[0.5]) * x2[s] + if s == 2 { one } else { zero })
        .collect();
    let y: Vec<Complex64> = (0..4)
        .map(|s| {
            h(&[1.0, 0.5]) * x1[s]
                + h(&[0.0, 0.8, -0.2]) * x2[s]
                + h(&[0.3]) * x3[s]
                + if s == 3 {
                    Complex64::new(0.7, 0.0)
                } else {
                    zero
                }
        })
        .collect();
    let a = [x1.to_vec(), x2, x3, y];
    (0..4)
        .map(|i| {
            (0..4)
                .map(|j| (0..4).map(|s| a[i][s].conj() * a[j][s]).sum::<Complex64>() * 2.0)
                .collect()
        })
        .collect()
}

#[test]
fn estimates_converge_to_the_exact_coherences_of_a_synthetic_system() {
    let data = system(1 << 17, 12);
    let g = matrix_of(1.0, &data, 256);
    let miso = Miso::analyse(&g, &[0, 1, 2], 3).unwrap();
    let segments = g.segments() as f64;
    let tolerance = 0.8 / segments.sqrt();
    let (mut ordinary_error, mut partial_error, mut multiple_error, mut psd_error) =
        (0.0, 0.0, 0.0, 0.0);
    let bins = g.bins() - 2; // interior bins
    for k in 1..g.bins() - 1 {
        let exact = exact_matrix(miso.frequencies[k]);
        for i in 0..3 {
            let ordinary = exact[i][3].norm_sqr() / (exact[i][i].re * exact[3][3].re);
            ordinary_error += (miso.ordinary[i][k] - ordinary).abs() / (3 * bins) as f64;
        }
        // Ordered partial of x3 after x1, x2 = all-others partial of the last input.
        let inverse = naive_inverse(&exact);
        let partial = inverse[2][3].norm_sqr() / (inverse[2][2].re * inverse[3][3].re);
        partial_error += (miso.partial[2][k] - partial).abs() / bins as f64;
        let multiple = 1.0 - 1.0 / (inverse[3][3].re * exact[3][3].re);
        multiple_error += (miso.multiple[k] - multiple).abs() / bins as f64;
        psd_error += (miso.output_psd[k] / exact[3][3].re - 1.0).abs() / bins as f64;
    }
    // The PSD's relative random error is 1/√n_d with n_d ≈ n_s/1.06 (Hann, 50 %): its mean
    // absolute value is √(2/π)·√(1.06/n_s) ≈ 0.82/√n_s, so it gets a tolerance of 1.2/√n_s.
    let psd_tolerance = 1.2 / segments.sqrt();
    assert!(
        psd_error < psd_tolerance,
        "output psd: {psd_error:.4} ≥ {psd_tolerance:.4}"
    );
    for (name, error) in [
        ("ordinary", ordinary_error),
        ("partial", partial_error),
        ("multiple", multiple_error),
    ] {
        assert!(
            error < tolerance,
            "{name}: mean |error| {error:.4} ≥ {tolerance:.4} ({segments} segments)"
        );
    }
}

#[test]
fn multiple_coherence_does_not_depend_on_input_order_and_partials_do() {
    let data = system(20_000, 13);
    let g = matrix_of(1.0, &data, 128);
    let forward = Miso::analyse(&g, &[0, 1, 2], 3).unwrap();
    let backward = Miso::analyse(&g, &[2, 1, 0], 3).unwrap();
    let mut differs = false;
    for k in 0..g.bins() {
        assert!((forward.multiple[k] - backward.multiple[k]).abs() < 1e-9);
        assert!(
            (forward.partial_all_others[0][k] - backward.partial_all_others[2][k]).abs() < 1e-9
        );
        differs |= (forward.partial[0][k] - backward.partial[2][k]).abs() > 0.05;
    }
    assert!(
        differs,
        "ordered partial coherence should depend on the order for correlated inputs"
    );
}

#[test]
fn coherences_do_not_change_when_a_channel_is_scaled() {
    let data = system(20_000, 14);
    let base = Miso::analyse(&matrix_of(1.0, &data, 128), &[0, 1, 2], 3).unwrap();
    // Physical units spread channels over many decades (metres, newton-metres, watts).
    for (channel, factor) in [(1, 1e3), (3, 1e-4), (0, -2.5), (0, 1e-6), (3, 1e7)] {
        let mut changed = data.clone();
        changed[channel] = scaled(&changed[channel], factor);
        let other = Miso::analyse(&matrix_of(1.0, &changed, 128), &[0, 1, 2], 3).unwrap();
        for k in 0..base.frequencies.len() {
            for i in 0..3 {
                assert!((base.ordinary[i][k] - other.ordinary[i][k]).abs() < 1e-9);
                assert!((base.partial[i][k] - other.partial[i][k]).abs() < 1e-9);
                let all_others = (
                    base.partial_all_others[i][k],
                    other.partial_all_others[i][k],
                );
                assert!((all_others.0 - all_others.1).abs() < 1e-9, "{all_others:?}");
            }
            assert!((base.multiple[k] - other.multiple[k]).abs() < 1e-9);
        }
    }
}

#[test]
fn an_input_that_is_a_combination_of_earlier_ones_is_flagged_not_divided_by() {
    let mut data = system(8192, 15);
    let combination = add(&data[0], &scaled(&data[1], 2.0));
    data.insert(2, combination); // x1, x2, x1 + 2·x2, x3, y
    let g = matrix_of(1.0, &data, 128);
    let miso = Miso::analyse(&g, &[0, 1, 2, 3], 4).unwrap();
    let reference = Miso::analyse(&g, &[0, 1, 3], 4).unwrap();
    assert_eq!(miso.warnings.degenerate_input_bins[2], g.bins());
    assert_eq!(miso.warnings.degenerate_input_bins[..2], [0, 0]);
    for k in 0..g.bins() {
        assert!(miso.partial[2][k].is_nan());
        assert!(miso.partial_all_others[0][k].is_nan());
        assert_eq!(miso.coherent_output_psd[2][k], 0.0);
        assert!((miso.partial[3][k] - reference.partial[2][k]).abs() < 1e-6);
        assert!((miso.multiple[k] - reference.multiple[k]).abs() < 1e-6);
        for values in [&miso.ordinary, &miso.partial] {
            for v in values.iter().map(|v| v[k]) {
                assert!(v.is_nan() || (0.0..=1.0).contains(&v));
            }
        }
    }
}

#[test]
fn a_noise_free_output_is_reported_and_capped_at_one() {
    let data = system(4096, 16);
    let y = add(&data[0], &scaled(&data[1], -3.0));
    let g = matrix_of(1.0, &[data[0].clone(), data[1].clone(), y], 128);
    let miso = Miso::analyse(&g, &[0, 1], 2).unwrap();
    assert_eq!(miso.warnings.noise_free_output_bins, g.bins());
    assert!(miso.multiple.iter().all(|&m| m == 1.0));
    assert!(miso.noise_psd.iter().all(|&n| n == 0.0));
    assert!(miso
        .partial
        .iter()
        .flatten()
        .all(|v| v.is_nan() || (0.0..=1.0).contains(v)));
}

#[test]
fn bad_analyses_are_refused() {
    let data = system(2000, 17);
    let g = matrix_of(1.0, &data, 128);
    assert_eq!(
        Miso::analyse(&g, &[], 3).unwrap_err(),
        SpectralError::NoInputs
    );
    assert_eq!(
        Miso::analyse(&g, &[0, 0], 3).unwrap_err(),
        SpectralError::RepeatedChannel(0)
    );
    assert_eq!(
        Miso::analyse(&g, &[0, 7], 3).unwrap_err(),
        SpectralError::ChannelIndex {
            index: 7,
            channels: 4
        }
    );
    let short = matrix_of(
        1.0,
        &data.iter().map(|c| c[..256].to_vec()).collect::<Vec<_>>(),
        128,
    );
    assert_eq!(short.segments(), 3);
    assert_eq!(
        Miso::analyse(&short, &[0, 1, 2], 3).unwrap_err(),
        SpectralError::TooFewAverages {
            inputs: 3,
            needed: 4,
            got: 3
        }
    );
}

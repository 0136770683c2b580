//! Principal inputs: the Jacobi eigen-decomposition against its defining properties, the
//! identity Σ virtual coherence = multiple coherence against ordered conditioning and the
//! matrix inverse, and independence of the thread count.

#![allow(clippy::needless_range_loop)] // index loops read as the matrix formulas

use crate::common::{add, fir, in_pool, matrix_of, scaled, Rng};
use miso_spectral::eigen::hermitian_eigen;
use miso_spectral::{principal_bin, Complex64, InputScaling, Miso, Principal, SpectralError};

fn zero() -> Complex64 {
    Complex64::new(0.0, 0.0)
}

/// `B·Bᴴ + shift·I` for a random complex `n × n` `B` with columns of very different size.
fn random_hpd(rng: &mut Rng, n: usize, shift: f64, spread: f64) -> Vec<Complex64> {
    let b: Vec<Complex64> = (0..n * n)
        .map(|index| {
            let scale = spread.powf((index % n) as f64 / n.max(2) as f64);
            Complex64::new(rng.normal(), rng.normal()) * scale
        })
        .collect();
    let mut a = vec![zero(); n * n];
    for i in 0..n {
        for j in 0..n {
            a[i * n + j] = (0..n).map(|m| b[i * n + m] * b[j * n + m].conj()).sum();
        }
        a[i * n + i] += shift;
    }
    a
}

/// Largest |entry| of `U·Λ·Uᴴ − A` and of `Uᴴ·U − I`, relative to max |a_ij| and to 1.
fn decomposition_errors(a: &[Complex64], n: usize) -> (f64, f64, bool) {
    let eigen = hermitian_eigen(a, n);
    let u = &eigen.vectors;
    let scale = a.iter().map(|x| x.norm()).fold(0.0, f64::max);
    let (mut reconstruction, mut orthonormality) = (0.0f64, 0.0f64);
    for i in 0..n {
        for j in 0..n {
            let mut r = zero();
            let mut o = zero();
            for k in 0..n {
                r += u[i * n + k] * eigen.values[k] * u[j * n + k].conj();
                o += u[k * n + i].conj() * u[k * n + j];
            }
            reconstruction = reconstruction.max((r - a[i * n + j]).norm() / scale);
            let identity = if i == j { 1.0 } else { 0.0 };
            orthonormality = orthonormality.max((o - identity).norm());
        }
    }
    let sorted = eigen.values.windows(2).all(|w| w[0] >= w[1]);
    (reconstruction, orthonormality, sorted && eigen.converged)
}

#[test]
fn jacobi_reconstructs_random_hermitian_matrices_with_orthonormal_vectors() {
    let mut rng = Rng::new(5);
    let mut worst = (0.0f64, 0.0f64);
    for (n, trials) in [
        (1, 5),
        (2, 50),
        (3, 50),
        (4, 50),
        (6, 30),
        (10, 10),
        (24, 3),
        (64, 1),
    ] {
        for trial in 0..trials {
            // Positive definite (well and badly conditioned) and indefinite matrices.
            let mut a = random_hpd(&mut rng, n, 0.1, if trial % 2 == 0 { 1.0 } else { 1e3 });
            if trial % 3 == 2 {
                for i in 0..n {
                    a[i * n + i] -= 2.0 * n as f64;
                }
            }
            let (r, o, ok) = decomposition_errors(&a, n);
            assert!(ok, "n = {n}, trial {trial}: unsorted or unconverged");
            assert!(
                r < 1e-12 && o < 1e-12,
                "n = {n}, trial {trial}: {r:e}, {o:e}"
            );
            worst = (worst.0.max(r), worst.1.max(o));
        }
    }
    println!(
        "worst reconstruction {:e}, orthonormality {:e}",
        worst.0, worst.1
    );
}

#[test]
fn jacobi_eigenvalues_match_the_closed_form_of_2_by_2_matrices() {
    let mut rng = Rng::new(8);
    for _ in 0..200 {
        let (a, d) = (rng.normal(), rng.normal() * 10.0);
        let b = Complex64::new(rng.normal(), rng.normal()) * 0.01f64.powf(rng.uniform());
        let m = [Complex64::new(a, 0.0), b, b.conj(), Complex64::new(d, 0.0)];
        let eigen = hermitian_eigen(&m, 2);
        let mean = 0.5 * (a + d);
        let radius = (0.25 * (a - d) * (a - d) + b.norm_sqr()).sqrt();
        let scale = a.abs().max(d.abs()).max(b.norm());
        assert!((eigen.values[0] - (mean + radius)).abs() < 1e-14 * scale);
        assert!((eigen.values[1] - (mean - radius)).abs() < 1e-14 * scale);
    }
}

/// The multiple coherence `G_yx·G_xx⁻¹·G_xy / G_yy`, solving `G_xx·z = G_xy` by Gaussian
/// elimination with complete pivoting.
fn multiple_by_solve(gxx: &[Complex64], gxy: &[Complex64], gyy: f64) -> f64 {
    let q = gxy.len();
    let mut a: Vec<Vec<Complex64>> = (0..q)
        .map(|i| {
            let mut row = gxx[i * q..(i + 1) * q].to_vec();
            row.push(gxy[i]);
            row
        })
        .collect();
    let mut columns: Vec<usize> = (0..q).collect();
    for r in 0..q {
        let (mut pi, mut pj) = (r, r);
        for i in r..q {
            for j in r..q {
                if a[i][j].norm() > a[pi][pj].norm() {
                    (pi, pj) = (i, j);
                }
            }
        }
        a.swap(r, pi);
        for row in a.iter_mut() {
            row.swap(r, pj);
        }
        columns.swap(r, pj);
        for i in r + 1..q {
            let factor = a[i][r] / a[r][r];
            for j in r..=q {
                let value = a[r][j];
                a[i][j] -= factor * value;
            }
        }
    }
    let mut z = vec![zero(); q];
    for r in (0..q).rev() {
        let mut value = a[r][q];
        for j in r + 1..q {
            value -= a[r][j] * z[columns[j]];
        }
        z[columns[r]] = value / a[r][r];
    }
    let quadratic: Complex64 = (0..q).map(|i| gxy[i].conj() * z[i]).sum();
    quadratic.re / gyy
}

#[test]
fn virtual_coherences_of_random_positive_definite_matrices_sum_to_the_multiple_coherence() {
    let mut rng = Rng::new(21);
    let mut worst = 0.0f64;
    for q in 1..=5 {
        for trial in 0..200 {
            // A random (q+1) × (q+1) positive definite matrix: inputs, then the output.
            let n = q + 1;
            let full = random_hpd(&mut rng, n, 0.05, if trial % 2 == 0 { 1.0 } else { 30.0 });
            let gxx: Vec<Complex64> = (0..q * q).map(|i| full[(i / q) * n + i % q]).collect();
            let gxy: Vec<Complex64> = (0..q).map(|i| full[i * n + q]).collect();
            let gyy = full[q * n + q].re;
            let expected = multiple_by_solve(&gxx, &gxy, gyy);
            for scaling in [InputScaling::Raw, InputScaling::Normalised] {
                let bin = principal_bin(&gxx, &gxy, gyy, scaling);
                assert!(bin.degenerate.iter().all(|&d| !d));
                let error = (bin.virtual_multiple - expected).abs();
                assert!(
                    error < 1e-12,
                    "q = {q}, trial {trial}, {scaling:?}: {error:e}"
                );
                worst = worst.max(error);
                // The virtual inputs are uncorrelated with autospectra λ_k.
                for k in 0..q {
                    for l in 0..q {
                        let mut g = zero();
                        for i in 0..q {
                            for j in 0..q {
                                let (ui, uj) =
                                    (bin.eigen.vectors[i * q + k], bin.eigen.vectors[j * q + l]);
                                let entry = match scaling {
                                    InputScaling::Raw => gxx[i * q + j],
                                    InputScaling::Normalised => {
                                        gxx[i * q + j]
                                            / (gxx[i * q + i].re * gxx[j * q + j].re).sqrt()
                                    }
                                };
                                g += ui.conj() * entry * uj;
                            }
                        }
                        let expected = if k == l { bin.eigen.values[k] } else { 0.0 };
                        assert!((g - expected).norm() < 1e-12 * bin.eigen.values[0]);
                    }
                }
            }
        }
    }
    println!("worst |Σ virtual − multiple| {worst:e}");
}

/// `q` correlated inputs (each made of the earlier ones through short filters plus its own
/// noise, with gains spread over two decades) and a linear output with noise.
fn correlated_system(q: usize, len: usize, rng: &mut Rng) -> Vec<Vec<f64>> {
    let mut channels: Vec<Vec<f64>> = Vec::new();
    for i in 0..q {
        let mut x = scaled(&rng.white(len), 10f64.powf(i as f64 / 2.0 - 1.0));
        for (j, earlier) in channels.iter().enumerate() {
            let h = [rng.normal(), 0.5 * rng.normal(), 0.25 * rng.normal()];
            x = add(&x, &fir(&scaled(&h, 0.7 / (1 + i - j) as f64), earlier));
        }
        channels.push(x);
    }
    let mut y = scaled(&rng.white(len), 0.5);
    for x in &channels {
        let h = [rng.normal(), rng.normal(), 0.3 * rng.normal()];
        y = add(&y, &fir(&h, x));
    }
    channels.push(y);
    channels
}

#[test]
fn monte_carlo_virtual_coherences_sum_to_the_ordered_multiple_coherence() {
    let mut rng = Rng::new(2024);
    let mut worst = 0.0f64;
    for trial in 0..12 {
        let q = 2 + trial % 4;
        let data = correlated_system(q, 6000, &mut rng);
        let g = matrix_of(100.0, &data, 128);
        let inputs: Vec<usize> = (0..q).collect();
        let miso = Miso::analyse(&g, &inputs, q).unwrap();
        assert!(miso.warnings.is_empty(), "{:?}", miso.warnings);
        let reversed: Vec<usize> = inputs.iter().rev().copied().collect();
        let raw = Principal::analyse(&g, &inputs, q).unwrap();
        let normalised =
            Principal::analyse_scaled(&g, &reversed, q, InputScaling::Normalised).unwrap();
        for principal in [&raw, &normalised] {
            assert!(principal.warnings.is_empty(), "{:?}", principal.warnings);
            assert_eq!(principal.eigenvalues.len(), q);
            for k in 0..g.bins() {
                let sum: f64 = (0..q).map(|j| principal.virtual_coherence[j][k]).sum();
                assert_eq!(sum, principal.virtual_multiple[k]);
                let error = (sum - miso.multiple[k]).abs();
                assert!(error < 1e-12, "trial {trial}, bin {k}: {error:e}");
                worst = worst.max(error);
                for j in 1..q {
                    assert!(principal.eigenvalues[j - 1][k] >= principal.eigenvalues[j][k]);
                }
            }
        }
        // The raw eigenvalues are those of G_xx: their sum is its trace.
        for k in 0..g.bins() {
            let trace: f64 = inputs.iter().map(|&i| g.get(k, i, i).re).sum();
            let sum: f64 = (0..q).map(|j| raw.eigenvalues[j][k]).sum();
            assert!((sum - trace).abs() < 1e-12 * trace);
            let u0 = raw.eigenvector(k, 0);
            let cross: Complex64 = (0..q).map(|i| u0[i].conj() * g.get(k, i, q)).sum();
            assert!((cross - raw.virtual_cross[0][k]).norm() < 1e-12 * cross.norm().max(1e-300));
        }
    }
    println!("worst |Σ virtual − Miso multiple| {worst:e}");
}

#[test]
fn few_segment_matrices_agree_with_ordered_conditioning() {
    // q + 1 to q + 3 segments: random, often badly conditioned, positive definite matrices.
    let mut rng = Rng::new(99);
    let mut worst = 0.0f64;
    let mut compared = 0;
    for q in 2..=4 {
        for extra in 1..=3 {
            let segments = q + extra;
            let len = 32 * (segments + 1);
            let data = correlated_system(q, len, &mut rng);
            let g = matrix_of(100.0, &data, 64);
            assert_eq!(g.segments(), segments);
            let inputs: Vec<usize> = (0..q).collect();
            let miso = Miso::analyse(&g, &inputs, q).unwrap();
            let principal = Principal::analyse(&g, &inputs, q).unwrap();
            for k in 0..g.bins() {
                let degenerate = principal.eigenvalues[q - 1][k]
                    <= miso_spectral::EIGEN_DEGENERATE_RELATIVE * principal.eigenvalues[0][k];
                if miso.multiple[k].is_nan() || degenerate || miso.noise_psd[k] == 0.0 {
                    continue;
                }
                // Both routes lose accuracy with the condition number of the normalised
                // input matrix; compare at the precision it allows.
                let eigen = hermitian_eigen(
                    &(0..q * q)
                        .map(|i| {
                            let (a, b) = (i / q, i % q);
                            g.get(k, a, b) / (g.get(k, a, a).re * g.get(k, b, b).re).sqrt()
                        })
                        .collect::<Vec<_>>(),
                    q,
                );
                let condition = eigen.values[0] / eigen.values[q - 1];
                let error = (principal.virtual_multiple[k] - miso.multiple[k]).abs();
                assert!(
                    error < 1e-14 * condition.max(100.0),
                    "q = {q}, {segments} segments, bin {k}: {error:e}, condition {condition:e}"
                );
                if condition < 1e2 {
                    assert!(error < 1e-12);
                    worst = worst.max(error);
                    compared += 1;
                }
            }
        }
    }
    assert!(compared > 100);
    println!("{compared} well-conditioned bins, worst {worst:e}");
}

#[test]
fn linearly_dependent_inputs_are_flagged_not_divided_by() {
    let mut rng = Rng::new(4);
    let x1 = rng.white(4000);
    let x2 = rng.white(4000);
    let x3 = add(&scaled(&x1, 2.0), &scaled(&x2, -0.5));
    let y = add(&add(&x1, &x3), &scaled(&rng.white(4000), 0.1));
    let g = matrix_of(100.0, &[x1, x2, x3, y], 64);
    let principal = Principal::analyse(&g, &[0, 1, 2], 3).unwrap();
    let flagged = principal.warnings.degenerate_eigenvalue_bins.clone();
    assert_eq!(flagged, vec![0, 0, g.bins()], "{:?}", principal.warnings);
    for k in 0..g.bins() {
        assert!(principal.virtual_coherence[2][k].is_nan());
        let sum = principal.virtual_coherence[0][k] + principal.virtual_coherence[1][k];
        assert_eq!(principal.virtual_multiple[k], sum);
        assert!(sum > 0.95 && sum <= 1.0, "bin {k}: {sum}");
    }
}

#[test]
fn invalid_requests_are_refused() {
    let mut rng = Rng::new(1);
    let g = matrix_of(100.0, &[rng.white(512), rng.white(512)], 64);
    assert_eq!(
        Principal::analyse(&g, &[], 1).unwrap_err(),
        SpectralError::NoInputs
    );
    assert_eq!(
        Principal::analyse(&g, &[0], 0).unwrap_err(),
        SpectralError::RepeatedChannel(0)
    );
    assert_eq!(
        Principal::analyse(&g, &[2], 0).unwrap_err(),
        SpectralError::ChannelIndex {
            index: 2,
            channels: 2
        }
    );
    let short = matrix_of(100.0, &[rng.white(64), rng.white(64), rng.white(64)], 64);
    assert!(matches!(
        Principal::analyse(&short, &[0, 1], 2),
        Err(SpectralError::TooFewAverages { .. })
    ));
}

#[test]
fn results_are_bit_identical_for_1_and_3_threads() {
    let mut rng = Rng::new(77);
    let data = correlated_system(4, 20_000, &mut rng);
    let g = matrix_of(100.0, &data, 256);
    let run = |threads: usize, scaling: InputScaling| {
        in_pool(threads, || {
            Principal::analyse_scaled(&g, &[0, 1, 2, 3], 4, scaling).unwrap()
        })
    };
    for scaling in [InputScaling::Raw, InputScaling::Normalised] {
        let (one, three) = (run(1, scaling), run(3, scaling));
        let bits = |p: &Principal| -> Vec<u64> {
            let mut v: Vec<u64> = Vec::new();
            for k in 0..4 {
                v.extend(p.eigenvalues[k].iter().map(|x| x.to_bits()));
                v.extend(p.virtual_coherence[k].iter().map(|x| x.to_bits()));
                v.extend(
                    p.virtual_cross[k]
                        .iter()
                        .flat_map(|x| [x.re.to_bits(), x.im.to_bits()]),
                );
            }
            v.extend(p.virtual_multiple.iter().map(|x| x.to_bits()));
            for u in &p.eigenvectors {
                v.extend(u.iter().flat_map(|x| [x.re.to_bits(), x.im.to_bits()]));
            }
            v
        };
        assert_eq!(bits(&one), bits(&three), "{scaling:?}");
        assert_eq!(one.warnings, three.warnings);
    }
}

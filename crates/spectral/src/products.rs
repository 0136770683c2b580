//! The product stage of the Welch sums: for a panel of `k` consecutive segments, per bin `f`
//! the Hermitian rank-`k` update
//!
//! ```text
//! G_f += X_fᴴ·X_f        (X_f)_sc = X_c,s(f),  s < k segments,  c < p channels
//!                        (G_f)_ij = Σ_s conj(X_i,s(f))·X_j,s(f)
//! ```
//!
//! of the bin's totals, through faer's triangular matrix product (BLAS-3; multiplications
//! may be fused with additions), or as plain dot products for a shallow panel of few
//! channels (a record's last panel), where the call costs more than the arithmetic. Only
//! the lower triangle `i ≥ j` of each `p × p` total is kept and read; the upper one follows
//! from `G_ji = conj(G_ij)` (faer may use the strict upper triangle as scratch for small
//! blocks; nothing reads it).
//!
//! Layout, both column-major, bin-major: a panel of `count ≤ k` segments holds per bin the
//! `count × p` matrix `X_f` (`panel[(f·p + c)·count + s]`, packed whatever `count`), the
//! totals per bin the `p × p` matrix `G_f` (`totals[f·p² + i + j·p]`, lower triangle).
//!
//! Exactness: each bin's update is one sequential computation (no threads inside a bin) whose
//! order of operations depends only on the shape and on this CPU's instruction set, and the
//! panels are added in segment order. On one machine the totals are therefore the same bits
//! whatever the number of threads; across instruction sets or faer versions they agree to
//! round-off.

use crate::kernels::Kernels;
use faer::linalg::matmul::triangular::{matmul_with_conj, BlockStructure};
use faer::{Accum, Conj, MatMut, MatRef, Par};
use num_complex::Complex64;

/// Add one bin's panel product to its totals: `G += X_fᴴ·X_f` (lower triangle), `X_f` the
/// `count × p` column-major `panel` (`count` segments), `G` the `p × p` column-major
/// `totals`.
pub(crate) fn add_bin(
    kernels: Kernels,
    totals: &mut [Complex64],
    panel: &[Complex64],
    count: usize,
) {
    if count == 0 {
        return;
    }
    let p = panel.len() / count;
    debug_assert!(totals.len() == p * p && panel.len() == p * count);
    if direct(kernels, p, count) {
        add_bin_direct(kernels, totals, panel, count);
        return;
    }
    add_bin_faer(totals, panel, count);
}

/// [`add_bin`] through faer's triangular matrix product.
fn add_bin_faer(totals: &mut [Complex64], panel: &[Complex64], count: usize) {
    let p = panel.len() / count;
    let x = MatRef::from_column_major_slice(panel, count, p);
    let g = MatMut::from_column_major_slice_mut(totals, p, p);
    matmul_with_conj(
        g,
        BlockStructure::TriangularLower,
        Accum::Add,
        x.transpose(),
        BlockStructure::Rectangular,
        Conj::Yes,
        x,
        BlockStructure::Rectangular,
        Conj::No,
        Complex64::new(1.0, 0.0),
        Par::Seq,
    );
}

/// Whether a bin's panel of `p` channels and `count` segments is added by
/// [`add_bin_direct`] rather than by faer: for shallow panels of few channels (a record's
/// last panel, most of an rpm map's stretches, the few channels of a rig recording), where
/// the library call's set-up and packing cost more than the arithmetic.
///
/// On the portable path, `p·count ≤ 96`: where the two took the same time per bin on the
/// 2-vCPU AVX2 machine of docs/performance.md (p = 6: 222 against 394 ns at 9 segments, 429
/// against 423 at 16; p = 12: 1102 against 671 ns at 12 segments). With the vector dot
/// products, by channels whatever the depth, from times per bin on the AVX-512 machine of
/// docs/performance.md (`p·count` from 16 to 512, 8 to 32 segments): AVX-512F up to 10
/// channels (p = 10, 32 segments: 440 against 512 ns; p = 12: 648 against 562), AVX2 up to 6
/// (p = 6: 286 against 406 ns; p = 8 about even, p = 12: 1063 against 674).
fn direct(kernels: Kernels, p: usize, count: usize) -> bool {
    match kernels.lanes() {
        1 => p * count <= DIRECT_MAX,
        2 => p <= 6,
        _ => p <= 10,
    }
}

/// The portable path's bound on `p·count` for [`add_bin_direct`] (see [`direct`]).
const DIRECT_MAX: usize = 96;

/// [`add_bin`] as dot products, `G_ij += Σ_s conj(X_si)·X_sj` for `i ≥ j`, each by
/// [`Kernels::conj_dot`] (the segments summed in a fixed order): the same bits whatever the
/// thread count.
fn add_bin_direct(kernels: Kernels, totals: &mut [Complex64], panel: &[Complex64], count: usize) {
    let p = panel.len() / count;
    for j in 0..p {
        let xj = &panel[j * count..(j + 1) * count];
        for i in j..p {
            let xi = &panel[i * count..(i + 1) * count];
            totals[i + j * p] += kernels.conj_dot(xi, xj);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The update (faer's, or the direct one of shallow panels) agrees with the direct sum
    /// `Σ_s conj(X_is)·X_js`, formed here in plain scalar complex arithmetic, to round-off
    /// relative to the diagonal, for whole panels and partial ones (of fewer segments than
    /// `k = 32`) on both sides of each path's bound (see [`direct`]), on every path of this
    /// CPU, added twice to the same totals (as consecutive panels are).
    #[test]
    fn the_panel_update_is_the_direct_sum_to_round_off() {
        let mut random = miso_testkit::Lcg::new(0x9e37_79b9_7f4a_7c15);
        let shapes = [
            (1, 32),
            (3, 7),
            (6, 9),
            (6, 16),
            (6, 17),
            (17, 5),
            (12, 9),
            (5, 32),
            (17, 33),
            (8, 32),
            (10, 32),
            (64, 32),
        ];
        let cases = Kernels::available()
            .into_iter()
            .flat_map(|kernels| shapes.map(|shape| (kernels, shape)));
        for (kernels, (p, count)) in cases {
            let panel: Vec<Complex64> = random
                .centred_vec(2 * p * count)
                .chunks_exact(2)
                .map(|v| Complex64::new(v[0], v[1]))
                .collect();
            let sentinel = Complex64::new(7.0, -3.0);
            let mut totals = vec![sentinel; p * p];
            for j in 0..p {
                for i in j..p {
                    totals[i + j * p] = Complex64::new(0.0, 0.0);
                }
            }
            add_bin(kernels, &mut totals, &panel, count);
            add_bin(kernels, &mut totals, &panel, count);
            let x = |s: usize, c: usize| panel[c * count + s];
            let mut diagonal = vec![0.0; p];
            for (c, d) in diagonal.iter_mut().enumerate() {
                *d = 2.0 * (0..count).map(|s| x(s, c).norm_sqr()).sum::<f64>();
            }
            for j in 0..p {
                for i in 0..p {
                    if i < j {
                        // The strict upper triangle is scratch (faer may use it for small
                        // blocks); nothing reads it.
                        continue;
                    }
                    let got = totals[i + j * p];
                    let mut want = Complex64::new(0.0, 0.0);
                    for s in 0..count {
                        want += x(s, i).conj() * x(s, j);
                    }
                    want *= 2.0;
                    let scale = (diagonal[i] * diagonal[j]).sqrt();
                    assert!(
                        (got - want).norm() <= 1e-12 * scale,
                        "{kernels:?}, p = {p}, count = {count}, ({i}, {j}): {got} vs {want}"
                    );
                }
            }
        }
    }
}

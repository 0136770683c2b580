//! The product stage of the Welch sums: for a panel of `k` consecutive segments, per bin `f`
//! the Hermitian rank-`k` update
//!
//! ```text
//! G_f += X_fᴴ·X_f        (X_f)_sc = X_c,s(f),  s < k segments,  c < p channels
//!                        (G_f)_ij = Σ_s conj(X_i,s(f))·X_j,s(f)
//! ```
//!
//! of the bin's totals, through faer's triangular matrix product (BLAS-3; multiplications
//! may be fused with additions), or, for few channels (see [`direct`]), as products of whole
//! spectra taken a stripe of bins at a time, where faer's call and packing per bin cost more
//! than the arithmetic. Only the lower triangle `i ≥ j` of each `p × p` total is kept and
//! read; the upper one follows from `G_ji = conj(G_ij)` (faer may use the strict upper
//! triangle as scratch for small blocks; nothing reads it).
//!
//! Layout of the totals: per bin the `p × p` column-major matrix `G_f`
//! (`totals[f·p² + i + j·p]`, lower triangle). Of a panel of `count ≤ k` segments, for faer
//! bin-major: per bin the `count × p` column-major matrix `X_f`
//! (`panel[(f·p + c)·count + s]`, packed whatever `count`); for the direct products
//! channel-major, each segment's spectrum whole, as the transform writes it
//! (`panel[(c·count + s)·bins + f]`), so that nothing is transposed.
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

/// Add one bin's panel product to its totals through faer's triangular matrix product:
/// `G += X_fᴴ·X_f` (lower triangle), `X_f` the `count × p` column-major `panel` (`count`
/// segments of a bin-major panel), `G` the `p × p` column-major `totals`.
pub(crate) fn add_bin(totals: &mut [Complex64], panel: &[Complex64], count: usize) {
    if count == 0 {
        return;
    }
    let p = panel.len() / count;
    debug_assert!(totals.len() == p * p && panel.len() == p * count);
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

/// Whether a panel of `p` channels and `count` segments is laid out channel-major and added
/// by [`add_stripe`] rather than bin-major by faer ([`add_bin`]): for few channels (the few
/// channels of a rig recording, a record's last panel, most of an rpm map's stretches),
/// where the library call's set-up and packing per bin, and the transposition into the
/// bin-major panel, cost more than the arithmetic.
///
/// On the portable path, `p·count ≤ 96`: where the two took the same time per bin on the
/// 2-vCPU AVX2 machine of docs/performance.md (p = 6: 222 against 394 ns at 9 segments, 429
/// against 423 at 16; p = 12: 1102 against 671 ns at 12 segments). With AVX-512F up to 10
/// channels, from times per bin of the earlier dot-product kernel on the AVX-512 machine of
/// docs/performance.md (p = 10, 32 segments: 440 against 512 ns; p = 12: 648 against 562).
/// With AVX2 + FMA up to 12, from whole runs of `spectral coherence` on raw f64 (262144
/// samples, nperseg 4096, panels of 32 segments) with this stripe kernel against faer's
/// route on the AVX2 machine: 0.92 of the wall time at p = 8, 0.97 at 10, 0.98 at 12, 1.00
/// at 16.
pub(crate) fn direct(kernels: Kernels, p: usize, count: usize) -> bool {
    match kernels.lanes() {
        1 => p * count <= DIRECT_MAX,
        2 => p <= 12,
        _ => p <= 10,
    }
}

/// The portable path's bound on `p·count` for [`add_stripe`] (see [`direct`]).
const DIRECT_MAX: usize = 96;

/// Bins per stripe of [`add_stripe`] for a panel of `p` channels and `count` segments: the
/// stripe's spectra (`p·count·width` values of 16 bytes) take about 32 KB, a core's L1 data
/// cache, and whole 64-byte lines; 16 to 512 bins.
pub(crate) fn stripe_width(p: usize, count: usize) -> usize {
    ((2048 / (p * count).max(1)) / 8 * 8).clamp(16, 512)
}

/// Add the products of a channel-major panel of `p` channels and `count` segments
/// (`panel[(c·count + s)·bins + f]`, see the module's layout) to the totals of the stripe of
/// bins `first .. first + w` (`totals[(f − first)·p² + i + j·p]`, `w = totals.len() / p²`):
///
/// ```text
/// G_ij(f) += conj(X_i,s(f))·X_j,s(f)   for s = 0, 1, …, count − 1 in turn
/// ```
///
/// each pair's totals over the stripe by [`Kernels::conj_mul_sum`], the running sum of a bin
/// kept in a register through the panel's segments. A bin's total is the same sequence of
/// operations whatever the stripe it falls in and wherever the panels of a record begin and
/// end (the terms are added in segment order, one by one), so the totals are the same bits
/// however the bins are shared out.
pub(crate) fn add_stripe(
    kernels: Kernels,
    totals: &mut [Complex64],
    panel: &[Complex64],
    (p, count): (usize, usize),
    first: usize,
) {
    if count == 0 || p == 0 {
        return;
    }
    let width = totals.len() / (p * p);
    let bins = panel.len() / (p * count);
    debug_assert!(first + width <= bins);
    // Channel `c`'s rows (its segments), from bin `first`.
    let rows = |c: usize| &panel[c * count * bins + first..(c + 1) * count * bins];
    for j in 0..p {
        for i in j..p {
            let sums = (&mut totals[i + j * p..], p * p);
            kernels.conj_mul_sum(sums, width, (rows(i), rows(j)), (bins, count));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both updates, faer's on the bin-major panel and the direct one on the channel-major
    /// panel (stripes of bins), agree with the direct sum `Σ_s conj(X_is)·X_js`, formed here
    /// in plain scalar complex arithmetic, to round-off relative to the diagonal, for whole
    /// panels and partial ones (of fewer segments than `k = 32`) on both sides of each path's
    /// bound (see [`direct`]), on every path of this CPU, added twice to the same totals (as
    /// consecutive panels are). The direct update gives the same bits whatever the stripes
    /// the bins are cut into.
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
        let bins = 37;
        let cases = Kernels::available()
            .into_iter()
            .flat_map(|kernels| shapes.map(|shape| (kernels, shape)));
        for (kernels, (p, count)) in cases {
            // Channel-major: `(c·count + s)·bins + f`.
            let spectra: Vec<Complex64> = random
                .centred_vec(2 * p * count * bins)
                .chunks_exact(2)
                .map(|v| Complex64::new(v[0], v[1]))
                .collect();
            let x = |f: usize, s: usize, c: usize| spectra[(c * count + s) * bins + f];
            let mut bin_major = vec![Complex64::new(0.0, 0.0); spectra.len()];
            for f in 0..bins {
                for c in 0..p {
                    for s in 0..count {
                        bin_major[(f * p + c) * count + s] = x(f, s, c);
                    }
                }
            }
            let sentinel = Complex64::new(7.0, -3.0);
            let mut zeros = vec![sentinel; p * p * bins];
            for g in zeros.chunks_exact_mut(p * p) {
                for j in 0..p {
                    for i in j..p {
                        g[i + j * p] = Complex64::new(0.0, 0.0);
                    }
                }
            }
            let mut faer = zeros.clone();
            for (g, panel) in faer
                .chunks_exact_mut(p * p)
                .zip(bin_major.chunks_exact(p * count))
            {
                add_bin(g, panel, count);
                add_bin(g, panel, count);
            }
            let mut stripes = Vec::new();
            for width in [stripe_width(p, count), 5, bins] {
                let mut totals = zeros.clone();
                for _ in 0..2 {
                    for (stripe, g) in totals.chunks_mut(p * p * width).enumerate() {
                        add_stripe(kernels, g, &spectra, (p, count), stripe * width);
                    }
                }
                stripes.push(totals);
            }
            assert!(
                stripes.iter().all(|totals| *totals == stripes[0]),
                "{kernels:?}, p = {p}, count = {count}: the stripes change the bits"
            );
            for f in 0..bins {
                let diagonal: Vec<f64> = (0..p)
                    .map(|c| 2.0 * (0..count).map(|s| x(f, s, c).norm_sqr()).sum::<f64>())
                    .collect();
                for j in 0..p {
                    // The strict upper triangle is scratch (faer may use it for small
                    // blocks); nothing reads it.
                    for i in j..p {
                        let mut want = Complex64::new(0.0, 0.0);
                        for s in 0..count {
                            want += x(f, s, i).conj() * x(f, s, j);
                        }
                        want *= 2.0;
                        let scale = (diagonal[i] * diagonal[j]).sqrt();
                        for (route, totals) in [("faer", &faer), ("direct", &stripes[0])] {
                            let got = totals[f * p * p + i + j * p];
                            assert!(
                                (got - want).norm() <= 1e-12 * scale,
                                "{route}, {kernels:?}, p = {p}, count = {count}, bin {f}, \
                                 ({i}, {j}): {got} vs {want}"
                            );
                        }
                    }
                }
            }
        }
    }
}

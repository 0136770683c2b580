//! The per-bin arithmetic of the conditioning, for a stripe of [`LANES`] bins at a time.
//!
//! Each bin's `n × n` matrix is Gaussian-eliminated (the ordered conditioning) and, for the
//! order-free partial coherences, inverted by Gauss–Jordan elimination. Both are the same
//! sequence of operations for every bin, so a stripe of bins is held as a structure of
//! arrays: for every matrix element `(i, j)`, the real parts of the stripe's bins side by
//! side, then their imaginary parts ([`ELEMENT`] values). An operation on an element is then
//! one operation on `LANES` contiguous values: two AVX2 registers or one AVX-512 register for
//! the real parts. The inner loop of both eliminations (`x −= a·b` along a row) is written
//! with explicit vectors for AVX2 and AVX-512F (the compiler did not vectorise the plain
//! loop across the lanes); the rest, `O(n²)` per stripe, is plain code compiled with the
//! same instruction set, picked once per analysis.
//!
//! Every bin (lane) gets exactly the arithmetic of the one-bin-at-a-time elimination with
//! `num_complex` that this replaces, operation for operation:
//!
//! ```text
//! a·b       re = a.re·b.re − a.im·b.im,   im = a.re·b.im + a.im·b.re
//! a −= b    re = a.re − b.re,             im = a.im − b.im
//! a·s, a/s  re = a.re·s, im = a.im·s      (s real; likewise for /)
//! 1/a       re = a.re/|a|²,  im = −a.im/|a|²,   |a|² = a.re·a.re + a.im·a.im
//! ```
//!
//! No multiplication is fused with an addition and nothing is summed across lanes, so the
//! plain path and the AVX2 and AVX-512F ones give the same bits, and the same bits as the
//! scalar elimination. What differs per
//! lane (a degenerate pivot that is skipped, a zero factor, the pivot row of Gauss–Jordan)
//! is decided per lane in plain code; lanes that skip a step keep their values by a select.

use crate::products::Isa;
use num_complex::Complex64;

/// Relative size of a conditioned autospectrum below which it is taken as round-off.
pub const DEGENERATE_RELATIVE: f64 = 1e-10;

/// Bins per stripe.
pub(crate) const LANES: usize = 8;

/// `f64` values per matrix element of a stripe: the real parts of the stripe's bins, then
/// their imaginary parts.
const ELEMENT: usize = 2 * LANES;

/// One value per lane.
type Lanes<T> = [T; LANES];

/// The matrices of a stripe of bins, and what the elimination records of them.
pub(crate) struct Stripe {
    /// Matrix order `n = q + 1` (inputs, then the output).
    n: usize,
    /// The bins' matrices as loaded, `n × n` row-major elements of [`ELEMENT`] values.
    original: Vec<f64>,
    /// Work matrix: the conditioned matrix after [`Stripe::eliminate`], the inverse (with
    /// its columns in pivot order) after [`Stripe::invert`].
    work: Vec<f64>,
    /// One row of elements of scratch (the multipliers of an elimination step).
    row: Vec<f64>,
    /// Per elimination step `r`: the pivot `G_rr·(r−1)!` of each lane.
    pub(crate) pivot: Vec<Lanes<f64>>,
    /// Per step `r`: the output autospectrum `G_yy·(r−1)!` of each lane.
    pub(crate) remaining_output: Vec<Lanes<f64>>,
    /// Per step `r`: the cross-spectrum `G_ry·(r−1)!` of each lane.
    pub(crate) cross: Vec<Lanes<Complex64>>,
    /// Per step `r`: lanes whose pivot is degenerate (left out of step `r`).
    pub(crate) degenerate: Vec<Lanes<bool>>,
    /// `G_yy·q!` of each lane after the elimination.
    pub(crate) noise: Lanes<f64>,
    /// Per lane, for each column `j` of the inverse the column of `work` that holds it.
    column_of: Vec<Lanes<usize>>,
}

impl Stripe {
    /// Buffers for `n × n` matrices.
    pub(crate) fn new(n: usize) -> Self {
        let zero = Complex64::new(0.0, 0.0);
        Stripe {
            n,
            original: vec![0.0; n * n * ELEMENT],
            work: vec![0.0; n * n * ELEMENT],
            row: vec![0.0; n * ELEMENT],
            pivot: vec![[0.0; LANES]; n],
            remaining_output: vec![[0.0; LANES]; n],
            cross: vec![[zero; LANES]; n],
            degenerate: vec![[false; LANES]; n],
            noise: [0.0; LANES],
            column_of: vec![[0; LANES]; n],
        }
    }

    /// Load lane `lane` with the sub-matrix of `order` (inputs, then output) of the `p × p`
    /// row-major bin matrix `matrix`.
    pub(crate) fn load(&mut self, lane: usize, matrix: &[Complex64], p: usize, order: &[usize]) {
        let n = self.n;
        for (a, &i) in order.iter().enumerate() {
            for (b, &j) in order.iter().enumerate() {
                let value = matrix[i * p + j];
                let at = (a * n + b) * ELEMENT + lane;
                self.original[at] = value.re;
                self.original[at + LANES] = value.im;
            }
        }
    }

    /// Entry `(i, j)` of lane `lane` of the matrix as loaded.
    pub(crate) fn original(&self, i: usize, j: usize, lane: usize) -> Complex64 {
        get(&self.original, self.n, i, j, lane)
    }

    /// Entry `(i, j)` of lane `lane` of the inverse, after a successful [`Stripe::invert`].
    pub(crate) fn inverse(&self, i: usize, j: usize, lane: usize) -> Complex64 {
        get(&self.work, self.n, i, self.column_of[j][lane], lane)
    }

    /// Condition every lane on its inputs in order: for `r = 0 … n − 2`, record the pivot,
    /// the output autospectrum and the cross-spectrum `G_ry` of step `r`, and unless the
    /// pivot is at most [`DEGENERATE_RELATIVE`] of `G_rr` eliminate row and column `r`:
    ///
    /// ```text
    /// L_rj = G_rj · (1/G_rr)        G_ij −= L_rj · G_ir      i, j > r
    /// ```
    pub(crate) fn eliminate(&mut self, isa: Isa) {
        match isa {
            // SAFETY: the portable kernel runs on any CPU.
            Isa::Portable => unsafe { eliminate::<Portable>(self) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx2` is only made where the CPU has AVX2 (see `Isa::detect`).
            Isa::Avx2 => unsafe { x86::eliminate_avx2(self) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx512` is only made where the CPU has AVX-512F (`Isa::detect`).
            Isa::Avx512 => unsafe { x86::eliminate_avx512(self) },
        }
    }

    /// Invert every lane's diagonally normalised matrix `C = D⁻¹·G·D⁻¹`, `D = diag(√G_ii)`,
    /// by Gauss–Jordan elimination with partial pivoting; per lane, false when a diagonal
    /// entry is not positive or a pivot is at round-off level (see `Miso`'s inverse route).
    ///
    /// The inverse is built in place: at step `c`, column `c` (eliminated, never read again)
    /// takes the column of the inverse that the pivot row's unit vector becomes. Columns of
    /// the identity that no pivot row has touched yet stay unit vectors, so they are not
    /// stored or updated: `n³` complex multiply–subtracts instead of `1.5·n³` on `[C | I]`,
    /// with the same value in every entry that is computed (exact zeros can differ in sign).
    pub(crate) fn invert(&mut self, isa: Isa) -> Lanes<bool> {
        match isa {
            // SAFETY: the portable kernel runs on any CPU.
            Isa::Portable => unsafe { invert::<Portable>(self) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx2` is only made where the CPU has AVX2 (see `Isa::detect`).
            Isa::Avx2 => unsafe { x86::invert_avx2(self) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Isa::Avx512` is only made where the CPU has AVX-512F (`Isa::detect`).
            Isa::Avx512 => unsafe { x86::invert_avx512(self) },
        }
    }
}

/// Entry `(i, j)` of lane `lane` of the `n × n` structure-of-arrays matrix `m`.
fn get(m: &[f64], n: usize, i: usize, j: usize, lane: usize) -> Complex64 {
    let at = (i * n + j) * ELEMENT + lane;
    Complex64::new(m[at], m[at + LANES])
}

/// Set entry `(i, j)` of lane `lane` of the `n × n` structure-of-arrays matrix `m`.
fn set(m: &mut [f64], n: usize, i: usize, j: usize, lane: usize, value: Complex64) {
    let at = (i * n + j) * ELEMENT + lane;
    m[at] = value.re;
    m[at + LANES] = value.im;
}

/// The real and the imaginary parts of the element that `element` starts with.
#[inline(always)]
fn parts(element: &[f64]) -> (&Lanes<f64>, &Lanes<f64>) {
    let (re, im) = element[..ELEMENT].split_at(LANES);
    (
        re.try_into().expect("LANES values"),
        im.try_into().expect("LANES values"),
    )
}

/// The real and the imaginary parts of the element that `element` starts with. mutable.
#[inline(always)]
fn parts_mut(element: &mut [f64]) -> (&mut Lanes<f64>, &mut Lanes<f64>) {
    let (re, im) = element[..ELEMENT].split_at_mut(LANES);
    (
        re.try_into().expect("LANES values"),
        im.try_into().expect("LANES values"),
    )
}

/// `x[j] −= a[j] · b` for every element `j` of the rows `x` and `a` and the element `b`, in
/// every lane where `keep` is false; lanes where it is true keep their values (`keep = None`:
/// no lane does).
///
/// `b` is read from memory rather than passed in registers: the compiler then loads its
/// lanes as vectors and vectorises the loop across the lanes.
#[inline(always)]
fn multiply_subtract(x: &mut [f64], a: &[f64], b: &[f64], keep: Option<&Lanes<bool>>) {
    let (b_re, b_im) = parts(b);
    for (x, a) in x.chunks_exact_mut(ELEMENT).zip(a.chunks_exact(ELEMENT)) {
        let (x_re, x_im) = parts_mut(x);
        let (a_re, a_im) = parts(a);
        match keep {
            None => {
                for l in 0..LANES {
                    let re = a_re[l] * b_re[l] - a_im[l] * b_im[l];
                    let im = a_re[l] * b_im[l] + a_im[l] * b_re[l];
                    x_re[l] -= re;
                    x_im[l] -= im;
                }
            }
            Some(keep) => {
                for l in 0..LANES {
                    let re = a_re[l] * b_re[l] - a_im[l] * b_im[l];
                    let im = a_re[l] * b_im[l] + a_im[l] * b_re[l];
                    let (new_re, new_im) = (x_re[l] - re, x_im[l] - im);
                    x_re[l] = if keep[l] { x_re[l] } else { new_re };
                    x_im[l] = if keep[l] { x_im[l] } else { new_im };
                }
            }
        }
    }
}

/// The inner loop of both eliminations, [`multiply_subtract`], for one instruction set.
trait Kernel {
    /// [`multiply_subtract`], operation for operation.
    ///
    /// # Safety
    ///
    /// The CPU has the kernel's instruction set.
    unsafe fn multiply_subtract(x: &mut [f64], a: &[f64], b: &[f64], keep: Option<&Lanes<bool>>);
}

/// [`multiply_subtract`] as written, for any CPU.
struct Portable;

impl Kernel for Portable {
    #[inline(always)]
    unsafe fn multiply_subtract(x: &mut [f64], a: &[f64], b: &[f64], keep: Option<&Lanes<bool>>) {
        multiply_subtract(x, a, b, keep)
    }
}

/// The body of [`Stripe::eliminate`], inlined into each instruction set's copy.
///
/// # Safety
///
/// The CPU has `K`'s instruction set.
#[inline(always)]
unsafe fn eliminate<K: Kernel>(s: &mut Stripe) {
    let n = s.n;
    let q = n - 1;
    s.work.copy_from_slice(&s.original);
    for r in 0..q {
        let mut degenerate = [false; LANES];
        let mut inverse_pivot = [0.0; LANES];
        for l in 0..LANES {
            let pivot = get(&s.work, n, r, r, l).re;
            s.pivot[r][l] = pivot;
            s.remaining_output[r][l] = get(&s.work, n, q, q, l).re;
            s.cross[r][l] = get(&s.work, n, r, q, l);
            degenerate[l] = pivot <= DEGENERATE_RELATIVE * get(&s.original, n, r, r, l).re;
            inverse_pivot[l] = 1.0 / pivot;
        }
        s.degenerate[r] = degenerate;
        let keep = degenerate.iter().any(|&d| d).then_some(&degenerate);
        if degenerate.iter().all(|&d| d) {
            continue;
        }
        // L_rj for j > r: row r times the inverse pivot.
        let width = (n - r - 1) * ELEMENT;
        let (above, below) = s.work.split_at_mut((r + 1) * n * ELEMENT);
        let pivot_row = &above[(r * n + r + 1) * ELEMENT..];
        let multipliers = &mut s.row[..width];
        for (m, g) in multipliers
            .chunks_exact_mut(ELEMENT)
            .zip(pivot_row.chunks_exact(ELEMENT))
        {
            let (m_re, m_im) = parts_mut(m);
            let (g_re, g_im) = parts(g);
            for l in 0..LANES {
                m_re[l] = g_re[l] * inverse_pivot[l];
                m_im[l] = g_im[l] * inverse_pivot[l];
            }
        }
        // G_ij −= L_rj · G_ir, row by row.
        for row in below.chunks_exact_mut(n * ELEMENT) {
            let (head, tail) = row.split_at_mut((r + 1) * ELEMENT);
            // SAFETY: the caller runs this with `K`'s instruction set.
            unsafe { K::multiply_subtract(tail, multipliers, &head[r * ELEMENT..], keep) };
        }
    }
    for l in 0..LANES {
        s.noise[l] = get(&s.work, n, q, q, l).re;
    }
}

/// Swap rows `a` and `b` of lane `lane` of the `n × n` structure-of-arrays matrix `m`.
fn swap_rows(m: &mut [f64], n: usize, a: usize, b: usize, lane: usize) {
    for j in 0..n {
        for part in [0, LANES] {
            m.swap(
                (a * n + j) * ELEMENT + lane + part,
                (b * n + j) * ELEMENT + lane + part,
            );
        }
    }
}

/// Make lane `lane` of the `n × n` structure-of-arrays matrix `m` the identity.
fn identity(m: &mut [f64], n: usize, lane: usize) {
    for i in 0..n {
        for j in 0..n {
            let one = if i == j { 1.0 } else { 0.0 };
            set(m, n, i, j, lane, Complex64::new(one, 0.0));
        }
    }
}

/// The body of [`Stripe::invert`], inlined into each instruction set's copy.
///
/// # Safety
///
/// The CPU has `K`'s instruction set.
#[inline(always)]
unsafe fn invert<K: Kernel>(s: &mut Stripe) -> Lanes<bool> {
    let n = s.n;
    let mut ok = [true; LANES];
    // C = D⁻¹·G·D⁻¹.
    for i in 0..n {
        for j in 0..n {
            let (d_i, _) = parts(&s.original[(i * n + i) * ELEMENT..]);
            let (d_j, _) = parts(&s.original[(j * n + j) * ELEMENT..]);
            let mut norm = [0.0; LANES];
            for l in 0..LANES {
                norm[l] = (d_i[l] * d_j[l]).sqrt();
            }
            let at = (i * n + j) * ELEMENT;
            let (g_re, g_im) = parts(&s.original[at..]);
            let (g_re, g_im) = (*g_re, *g_im);
            let (c_re, c_im) = parts_mut(&mut s.work[at..]);
            for l in 0..LANES {
                c_re[l] = g_re[l] / norm[l];
                c_im[l] = g_im[l] / norm[l];
            }
        }
    }
    // Lanes that cannot be inverted are made the identity, which the steps below leave
    // alone; their result is not used.
    let mut largest_diagonal_squared = [0.0f64; LANES];
    for l in 0..LANES {
        if (0..n).any(|i| s.original(i, i, l).re <= 0.0) {
            ok[l] = false;
            identity(&mut s.work, n, l);
        }
        for i in 0..n {
            largest_diagonal_squared[l] =
                largest_diagonal_squared[l].max(get(&s.work, n, i, i, l).norm_sqr());
        }
    }
    // Position `i` of each lane holds its original row `original_row[i][lane]`.
    let mut original_row: Vec<Lanes<usize>> = (0..n).map(|i| [i; LANES]).collect();
    for c in 0..n {
        let mut inverse_pivot = [Complex64::new(0.0, 0.0); LANES];
        for l in 0..LANES {
            if !ok[l] {
                inverse_pivot[l] = Complex64::new(1.0, 0.0);
                continue;
            }
            let (pivot_row, pivot_squared) = (c..n)
                .map(|row| (row, get(&s.work, n, row, c, l).norm_sqr()))
                .fold(
                    (c, -1.0),
                    |best, item| if item.1 > best.1 { item } else { best },
                );
            if pivot_squared
                <= DEGENERATE_RELATIVE * DEGENERATE_RELATIVE * largest_diagonal_squared[l]
            {
                ok[l] = false;
                identity(&mut s.work, n, l);
                inverse_pivot[l] = Complex64::new(1.0, 0.0);
                continue;
            }
            if pivot_row != c {
                swap_rows(&mut s.work, n, c, pivot_row, l);
                let (a, b) = (original_row[c][l], original_row[pivot_row][l]);
                original_row[c][l] = b;
                original_row[pivot_row][l] = a;
            }
            inverse_pivot[l] = get(&s.work, n, c, c, l).inv();
        }
        let (ip_re, ip_im) = (inverse_pivot.map(|v| v.re), inverse_pivot.map(|v| v.im));
        // The pivot row, with column c the pivot row's unit entry, times the inverse pivot.
        let (above, rest) = s.work.split_at_mut(c * n * ELEMENT);
        let (pivot, below) = rest.split_at_mut(n * ELEMENT);
        let factor = &mut s.row[..ELEMENT];
        {
            let (one_re, one_im) = parts_mut(&mut pivot[c * ELEMENT..]);
            *one_re = [1.0; LANES];
            *one_im = [0.0; LANES];
        }
        for value in pivot.chunks_exact_mut(ELEMENT) {
            let (v_re, v_im) = parts_mut(value);
            for l in 0..LANES {
                let a = v_re[l];
                v_re[l] = v_re[l] * ip_re[l] - v_im[l] * ip_im[l];
                v_im[l] = v_im[l] * ip_re[l] + a * ip_im[l];
            }
        }
        // Every other row: row −= factor · pivot row, factor its entry in column c, whose
        // place takes the row's (zero) unit entry. Rows with a zero factor are left alone.
        for row in above
            .chunks_exact_mut(n * ELEMENT)
            .chain(below.chunks_exact_mut(n * ELEMENT))
        {
            let element = &mut row[c * ELEMENT..(c + 1) * ELEMENT];
            factor.copy_from_slice(element);
            let (f_re, f_im) = parts_mut(element);
            let mut zero = [false; LANES];
            for l in 0..LANES {
                zero[l] = f_re[l] == 0.0 && f_im[l] == 0.0;
                if !zero[l] {
                    f_re[l] = 0.0;
                    f_im[l] = 0.0;
                }
            }
            let keep = zero.iter().any(|&z| z).then_some(&zero);
            if zero.iter().all(|&z| z) {
                continue;
            }
            // SAFETY: the caller runs this with `K`'s instruction set.
            unsafe { K::multiply_subtract(row, pivot, factor, keep) };
        }
    }
    for (c, rows) in original_row.iter().enumerate() {
        for (l, &row) in rows.iter().enumerate() {
            s.column_of[row][l] = c;
        }
    }
    ok
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! [`super::multiply_subtract`] with AVX2 and AVX-512F vectors, and the eliminations
    //! compiled with those instruction sets around them. A lane of the stripe is a lane of
    //! the vectors: the eight real parts of an element are one AVX-512 register or two AVX2
    //! ones, and so are the imaginary parts; the same multiplications and subtractions, in
    //! the same order and unfused, as the portable loop.

    use super::{eliminate, invert, Kernel, Lanes, Stripe, ELEMENT, LANES};
    use std::arch::x86_64::*;

    /// The AVX2 kernel.
    pub(super) struct Avx2;

    /// The AVX-512F kernel.
    pub(super) struct Avx512;

    impl Kernel for Avx2 {
        #[inline(always)]
        unsafe fn multiply_subtract(
            x: &mut [f64],
            a: &[f64],
            b: &[f64],
            keep: Option<&Lanes<bool>>,
        ) {
            const HALF: usize = 4;
            let b = &b[..ELEMENT];
            let mask = |l: usize| -> __m256d {
                let bit = |i: usize| {
                    if keep.is_some_and(|k| k[l + i]) {
                        -1i64
                    } else {
                        0
                    }
                };
                // SAFETY: the caller guarantees AVX2 (and so AVX).
                unsafe { _mm256_castsi256_pd(_mm256_setr_epi64x(bit(0), bit(1), bit(2), bit(3))) }
            };
            let masks = [mask(0), mask(HALF)];
            // SAFETY: `b` holds ELEMENT = 2·LANES values; the caller guarantees AVX2.
            let (b_re, b_im) = unsafe {
                (
                    [
                        _mm256_loadu_pd(b.as_ptr()),
                        _mm256_loadu_pd(b.as_ptr().add(HALF)),
                    ],
                    [
                        _mm256_loadu_pd(b.as_ptr().add(LANES)),
                        _mm256_loadu_pd(b.as_ptr().add(LANES + HALF)),
                    ],
                )
            };
            for (x, a) in x.chunks_exact_mut(ELEMENT).zip(a.chunks_exact(ELEMENT)) {
                for h in 0..2 {
                    let (re_at, im_at) = (h * HALF, LANES + h * HALF);
                    // SAFETY: `x` and `a` hold ELEMENT values, so `re_at + 4` and
                    // `im_at + 4` are in bounds; the caller guarantees AVX2.
                    unsafe {
                        let x_re = _mm256_loadu_pd(x.as_ptr().add(re_at));
                        let x_im = _mm256_loadu_pd(x.as_ptr().add(im_at));
                        let a_re = _mm256_loadu_pd(a.as_ptr().add(re_at));
                        let a_im = _mm256_loadu_pd(a.as_ptr().add(im_at));
                        let re = _mm256_sub_pd(
                            _mm256_mul_pd(a_re, b_re[h]),
                            _mm256_mul_pd(a_im, b_im[h]),
                        );
                        let im = _mm256_add_pd(
                            _mm256_mul_pd(a_re, b_im[h]),
                            _mm256_mul_pd(a_im, b_re[h]),
                        );
                        let mut new_re = _mm256_sub_pd(x_re, re);
                        let mut new_im = _mm256_sub_pd(x_im, im);
                        if keep.is_some() {
                            new_re = _mm256_blendv_pd(new_re, x_re, masks[h]);
                            new_im = _mm256_blendv_pd(new_im, x_im, masks[h]);
                        }
                        _mm256_storeu_pd(x.as_mut_ptr().add(re_at), new_re);
                        _mm256_storeu_pd(x.as_mut_ptr().add(im_at), new_im);
                    }
                }
            }
        }
    }

    impl Kernel for Avx512 {
        #[inline(always)]
        unsafe fn multiply_subtract(
            x: &mut [f64],
            a: &[f64],
            b: &[f64],
            keep: Option<&Lanes<bool>>,
        ) {
            let b = &b[..ELEMENT];
            let mask = keep.map_or(0u8, |k| {
                (0..LANES).fold(0u8, |m, l| m | (u8::from(k[l]) << l))
            });
            // SAFETY: `b` holds ELEMENT = 2·LANES values; the caller guarantees AVX-512F.
            let (b_re, b_im) = unsafe {
                (
                    _mm512_loadu_pd(b.as_ptr()),
                    _mm512_loadu_pd(b.as_ptr().add(LANES)),
                )
            };
            for (x, a) in x.chunks_exact_mut(ELEMENT).zip(a.chunks_exact(ELEMENT)) {
                // SAFETY: `x` and `a` hold ELEMENT = 2·LANES values; the caller guarantees
                // AVX-512F.
                unsafe {
                    let x_re = _mm512_loadu_pd(x.as_ptr());
                    let x_im = _mm512_loadu_pd(x.as_ptr().add(LANES));
                    let a_re = _mm512_loadu_pd(a.as_ptr());
                    let a_im = _mm512_loadu_pd(a.as_ptr().add(LANES));
                    let re = _mm512_sub_pd(_mm512_mul_pd(a_re, b_re), _mm512_mul_pd(a_im, b_im));
                    let im = _mm512_add_pd(_mm512_mul_pd(a_re, b_im), _mm512_mul_pd(a_im, b_re));
                    // Lanes whose bit is set in `mask` take the old value.
                    let new_re = _mm512_mask_blend_pd(mask, _mm512_sub_pd(x_re, re), x_re);
                    let new_im = _mm512_mask_blend_pd(mask, _mm512_sub_pd(x_im, im), x_im);
                    _mm512_storeu_pd(x.as_mut_ptr(), new_re);
                    _mm512_storeu_pd(x.as_mut_ptr().add(LANES), new_im);
                }
            }
        }
    }

    /// [`super::eliminate`] with AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) fn eliminate_avx2(s: &mut Stripe) {
        // SAFETY: this function is compiled, and only called, with AVX2.
        unsafe { eliminate::<Avx2>(s) }
    }

    /// [`super::eliminate`] with AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub(super) fn eliminate_avx512(s: &mut Stripe) {
        // SAFETY: this function is compiled, and only called, with AVX-512F.
        unsafe { eliminate::<Avx512>(s) }
    }

    /// [`super::invert`] with AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) fn invert_avx2(s: &mut Stripe) -> Lanes<bool> {
        // SAFETY: this function is compiled, and only called, with AVX2.
        unsafe { invert::<Avx2>(s) }
    }

    /// [`super::invert`] with AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub(super) fn invert_avx512(s: &mut Stripe) -> Lanes<bool> {
        // SAFETY: this function is compiled, and only called, with AVX-512F.
        unsafe { invert::<Avx512>(s) }
    }
}

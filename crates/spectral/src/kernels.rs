//! Small complex vector kernels of the per-bin arithmetic, with the instruction set chosen
//! once per CPU:
//!
//! ```text
//! sub_scaled:  y_i −= a·x_i                 (the conditioning's elimination within a block)
//! conj_dot:    Σ_s conj(x_s)·y_s            (the products of a shallow panel)
//! ```
//!
//! Both run on vectors too short (at most the number of channels, or of a panel's segments)
//! for a library call to pay. The portable path is plain complex arithmetic in index order;
//! on x86-64 CPUs with FMA the vector paths (AVX2: two values per step, AVX-512F: four) fuse
//! each multiplication with its addition and sum a dot product in lanes, so their results
//! differ from the portable one by round-off. A path is chosen by [`Kernels::detect`] and
//! then used for every bin, so that on one machine the results are the same bits whatever
//! the thread count.

use num_complex::Complex64;

/// The kernels on the path chosen for this CPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Kernels {
    path: Path,
}

/// Which code runs the kernels. Only [`Kernels::detect`] (and, for the tests,
/// `Kernels::available`) chooses a vector path, after checking that the CPU has its
/// instruction set ([`Path::supported`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Path {
    Portable,
    #[cfg(target_arch = "x86_64")]
    Avx2Fma,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Path {
    /// The vector paths, widest first.
    #[cfg(target_arch = "x86_64")]
    const VECTOR: [Path; 2] = [Path::Avx512, Path::Avx2Fma];

    /// Whether this CPU has the instruction set of the path.
    fn supported(self) -> bool {
        match self {
            Path::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Path::Avx2Fma => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
        }
    }
}

impl Kernels {
    /// The widest path this CPU has.
    pub(crate) fn detect() -> Kernels {
        #[cfg(target_arch = "x86_64")]
        if let Some(path) = Path::VECTOR.into_iter().find(|path| path.supported()) {
            return Kernels { path };
        }
        Kernels::portable()
    }

    /// Plain complex arithmetic, on any CPU.
    pub(crate) fn portable() -> Kernels {
        Kernels {
            path: Path::Portable,
        }
    }

    /// Complex values per vector step: 1 (portable), 2 (AVX2) or 4 (AVX-512F).
    pub(crate) fn lanes(self) -> usize {
        match self.path {
            Path::Portable => 1,
            #[cfg(target_arch = "x86_64")]
            Path::Avx2Fma => 2,
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 => 4,
        }
    }

    /// The instruction set of the path: `"avx512f"`, `"avx2"` or `"portable"`.
    pub(crate) fn name(self) -> &'static str {
        match self.path {
            Path::Portable => "portable",
            #[cfg(target_arch = "x86_64")]
            Path::Avx2Fma => "avx2",
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 => "avx512f",
        }
    }

    /// The paths this CPU has, narrowest first (for the tests).
    #[cfg(test)]
    pub(crate) fn available() -> Vec<Kernels> {
        let mut paths = vec![Kernels::portable()];
        #[cfg(target_arch = "x86_64")]
        paths.extend(
            Path::VECTOR
                .into_iter()
                .rev()
                .filter(|path| path.supported())
                .map(|path| Kernels { path }),
        );
        paths
    }

    /// `y_i −= a·x_i` for `i < y.len()`; `x` is at least as long as `y`.
    #[inline]
    pub(crate) fn sub_scaled(self, y: &mut [Complex64], x: &[Complex64], a: Complex64) {
        let x = &x[..y.len()];
        match self.path {
            Path::Portable => {
                for (y, x) in y.iter_mut().zip(x) {
                    *y -= *x * a;
                }
            }
            // SAFETY: `detect` and `available` choose this path only on a CPU with AVX2 and
            // FMA; `x` and `y` have the same length.
            #[cfg(target_arch = "x86_64")]
            Path::Avx2Fma => unsafe { x86::sub_scaled_avx2(y, x, a) },
            // SAFETY: `detect` and `available` choose this path only on a CPU with
            // AVX-512F; `x` and `y` have the same length.
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 => unsafe { x86::sub_scaled_avx512(y, x, a) },
        }
    }

    /// `Σ_s conj(x_s)·y_s` over `s < x.len()`; `y` is at least as long as `x`.
    ///
    /// ```text
    /// Re = Σ Re x·Re y + Im x·Im y,   Im = Σ Re x·Im y − Im x·Re y
    /// ```
    ///
    /// The portable path sums in index order; the vector paths sum lanes and then the
    /// lanes' totals in a fixed order.
    #[inline]
    pub(crate) fn conj_dot(self, x: &[Complex64], y: &[Complex64]) -> Complex64 {
        let y = &y[..x.len()];
        match self.path {
            Path::Portable => {
                let (mut re, mut im) = (0.0, 0.0);
                for (a, b) in x.iter().zip(y) {
                    re += a.re * b.re + a.im * b.im;
                    im += a.re * b.im - a.im * b.re;
                }
                Complex64::new(re, im)
            }
            // SAFETY: as for `sub_scaled`; `x` and `y` have the same length.
            #[cfg(target_arch = "x86_64")]
            Path::Avx2Fma => unsafe { x86::conj_dot_avx2(x, y) },
            // SAFETY: as for `sub_scaled`; `x` and `y` have the same length.
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 => unsafe { x86::conj_dot_avx512(x, y) },
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use num_complex::Complex64;
    use std::arch::x86_64::*;

    /// One value, fused as the vector lanes are: `Re y + Im x·Im a − Re x·Re a`, then
    /// `Im y − Im x·Re a − Re x·Im a`, each a chain of two fused multiply-adds.
    #[inline(always)]
    fn one(y: &mut Complex64, x: Complex64, a: Complex64) {
        y.re = x.im.mul_add(a.im, (-x.re).mul_add(a.re, y.re));
        y.im = (-x.re).mul_add(a.im, (-x.im).mul_add(a.re, y.im));
    }

    /// [`super::Kernels::sub_scaled`] two values per 256-bit step: with `x = (xr, xi)` and its
    /// swap `(xi, xr)`, `y − x·Re a` then `+ swap·(Im a, −Im a)`.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; `x.len() == y.len()`.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn sub_scaled_avx2(y: &mut [Complex64], x: &[Complex64], a: Complex64) {
        debug_assert_eq!(x.len(), y.len());
        let n = y.len();
        let pairs = n / 2;
        let real = _mm256_set1_pd(a.re);
        let imag = _mm256_setr_pd(a.im, -a.im, a.im, -a.im);
        let yp = y.as_mut_ptr() as *mut f64;
        let xp = x.as_ptr() as *const f64;
        for k in 0..pairs {
            // SAFETY: values `2k, 2k + 1 < n` of both slices, four doubles from `4k`
            // (`Complex64` is two `f64`s, `repr(C)`); unaligned loads and stores.
            unsafe {
                let xv = _mm256_loadu_pd(xp.add(4 * k));
                let yv = _mm256_loadu_pd(yp.add(4 * k));
                let swapped = _mm256_permute_pd::<0b0101>(xv);
                let t = _mm256_fnmadd_pd(xv, real, yv);
                _mm256_storeu_pd(yp.add(4 * k), _mm256_fmadd_pd(swapped, imag, t));
            }
        }
        if n % 2 == 1 {
            one(&mut y[n - 1], x[n - 1], a);
        }
    }

    /// [`super::Kernels::sub_scaled`] four values per 512-bit step, as the AVX2 path, the last
    /// one to three values under a mask.
    ///
    /// # Safety
    /// The CPU has AVX-512F; `x.len() == y.len()`.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn sub_scaled_avx512(y: &mut [Complex64], x: &[Complex64], a: Complex64) {
        debug_assert_eq!(x.len(), y.len());
        let n = y.len();
        let real = _mm512_set1_pd(a.re);
        let imag = _mm512_setr_pd(a.im, -a.im, a.im, -a.im, a.im, -a.im, a.im, -a.im);
        let yp = y.as_mut_ptr() as *mut f64;
        let xp = x.as_ptr() as *const f64;
        let mut k = 0;
        while k + 4 <= n {
            // SAFETY: values `k .. k + 4 ≤ n` of both slices, eight doubles from `2k`;
            // unaligned loads and stores.
            unsafe {
                let xv = _mm512_loadu_pd(xp.add(2 * k));
                let yv = _mm512_loadu_pd(yp.add(2 * k));
                let swapped = _mm512_permute_pd::<0b0101_0101>(xv);
                let t = _mm512_fnmadd_pd(xv, real, yv);
                _mm512_storeu_pd(yp.add(2 * k), _mm512_fmadd_pd(swapped, imag, t));
            }
            k += 4;
        }
        if k < n {
            // The last `n − k < 4` values: two doubles each, the rest of the lanes masked off.
            let mask: __mmask8 = (1u8 << (2 * (n - k))) - 1;
            // SAFETY: the mask enables only the doubles of values `k .. n`, inside both
            // slices; masked-off lanes are neither read nor written.
            unsafe {
                let xv = _mm512_maskz_loadu_pd(mask, xp.add(2 * k));
                let yv = _mm512_maskz_loadu_pd(mask, yp.add(2 * k));
                let swapped = _mm512_permute_pd::<0b0101_0101>(xv);
                let t = _mm512_fnmadd_pd(xv, real, yv);
                _mm512_mask_storeu_pd(yp.add(2 * k), mask, _mm512_fmadd_pd(swapped, imag, t));
            }
        }
    }

    /// The lanes of a dot product's two accumulators as `(Re, Im)`: `p` holds `Re x·Re y`
    /// and `Im x·Im y` lane by lane, `q` `Re x·Im y` and `Im x·Re y`.
    #[inline(always)]
    fn lanes_avx2(p: __m256d, q: __m256d) -> Complex64 {
        let mut p_lanes = [0.0; 4];
        let mut q_lanes = [0.0; 4];
        // SAFETY: stores of four doubles into arrays of four; inlined into functions with
        // AVX2.
        unsafe {
            _mm256_storeu_pd(p_lanes.as_mut_ptr(), p);
            _mm256_storeu_pd(q_lanes.as_mut_ptr(), q);
        }
        Complex64::new(
            (p_lanes[0] + p_lanes[1]) + (p_lanes[2] + p_lanes[3]),
            (q_lanes[0] - q_lanes[1]) + (q_lanes[2] - q_lanes[3]),
        )
    }

    /// [`super::Kernels::conj_dot`] two values per 256-bit step in two pairs of
    /// accumulators: `p += x·y` and `q += x·swap(y)` lane by lane, then `Re = Σ p`,
    /// `Im = Σ` of `q`'s even lanes `−` its odd ones; an odd last value fused on its own.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; `x.len() == y.len()`.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn conj_dot_avx2(x: &[Complex64], y: &[Complex64]) -> Complex64 {
        debug_assert_eq!(x.len(), y.len());
        let n = x.len();
        let xp = x.as_ptr() as *const f64;
        let yp = y.as_ptr() as *const f64;
        let (mut p0, mut q0) = (_mm256_setzero_pd(), _mm256_setzero_pd());
        let (mut p1, mut q1) = (_mm256_setzero_pd(), _mm256_setzero_pd());
        let mut k = 0;
        while k + 4 <= n {
            // SAFETY: values `k .. k + 4 ≤ n` of both slices, eight doubles from `2k`;
            // unaligned loads.
            unsafe {
                let (a0, b0) = (
                    _mm256_loadu_pd(xp.add(2 * k)),
                    _mm256_loadu_pd(yp.add(2 * k)),
                );
                let (a1, b1) = (
                    _mm256_loadu_pd(xp.add(2 * k + 4)),
                    _mm256_loadu_pd(yp.add(2 * k + 4)),
                );
                p0 = _mm256_fmadd_pd(a0, b0, p0);
                q0 = _mm256_fmadd_pd(a0, _mm256_permute_pd::<0b0101>(b0), q0);
                p1 = _mm256_fmadd_pd(a1, b1, p1);
                q1 = _mm256_fmadd_pd(a1, _mm256_permute_pd::<0b0101>(b1), q1);
            }
            k += 4;
        }
        if k + 2 <= n {
            // SAFETY: values `k, k + 1 < n` of both slices.
            unsafe {
                let (a0, b0) = (
                    _mm256_loadu_pd(xp.add(2 * k)),
                    _mm256_loadu_pd(yp.add(2 * k)),
                );
                p0 = _mm256_fmadd_pd(a0, b0, p0);
                q0 = _mm256_fmadd_pd(a0, _mm256_permute_pd::<0b0101>(b0), q0);
            }
            k += 2;
        }
        let mut sum = lanes_avx2(_mm256_add_pd(p0, p1), _mm256_add_pd(q0, q1));
        if k < n {
            let (a, b) = (x[k], y[k]);
            sum.re = a.re.mul_add(b.re, a.im.mul_add(b.im, sum.re));
            sum.im = a.re.mul_add(b.im, (-a.im).mul_add(b.re, sum.im));
        }
        sum
    }

    /// [`super::Kernels::conj_dot`] four values per 512-bit step, as the AVX2 path, the last
    /// one to three values under a mask (its other lanes zero).
    ///
    /// # Safety
    /// The CPU has AVX-512F; `x.len() == y.len()`.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn conj_dot_avx512(x: &[Complex64], y: &[Complex64]) -> Complex64 {
        debug_assert_eq!(x.len(), y.len());
        let n = x.len();
        let xp = x.as_ptr() as *const f64;
        let yp = y.as_ptr() as *const f64;
        let (mut p0, mut q0) = (_mm512_setzero_pd(), _mm512_setzero_pd());
        let (mut p1, mut q1) = (_mm512_setzero_pd(), _mm512_setzero_pd());
        let mut k = 0;
        while k + 8 <= n {
            // SAFETY: values `k .. k + 8 ≤ n` of both slices, sixteen doubles from `2k`;
            // unaligned loads.
            unsafe {
                let (a0, b0) = (
                    _mm512_loadu_pd(xp.add(2 * k)),
                    _mm512_loadu_pd(yp.add(2 * k)),
                );
                let (a1, b1) = (
                    _mm512_loadu_pd(xp.add(2 * k + 8)),
                    _mm512_loadu_pd(yp.add(2 * k + 8)),
                );
                p0 = _mm512_fmadd_pd(a0, b0, p0);
                q0 = _mm512_fmadd_pd(a0, _mm512_permute_pd::<0b0101_0101>(b0), q0);
                p1 = _mm512_fmadd_pd(a1, b1, p1);
                q1 = _mm512_fmadd_pd(a1, _mm512_permute_pd::<0b0101_0101>(b1), q1);
            }
            k += 8;
        }
        if k + 4 <= n {
            // SAFETY: values `k .. k + 4 ≤ n` of both slices.
            unsafe {
                let (a0, b0) = (
                    _mm512_loadu_pd(xp.add(2 * k)),
                    _mm512_loadu_pd(yp.add(2 * k)),
                );
                p0 = _mm512_fmadd_pd(a0, b0, p0);
                q0 = _mm512_fmadd_pd(a0, _mm512_permute_pd::<0b0101_0101>(b0), q0);
            }
            k += 4;
        }
        if k < n {
            let mask: __mmask8 = (1u8 << (2 * (n - k))) - 1;
            // SAFETY: the mask enables only the doubles of values `k .. n`, inside both
            // slices; masked-off lanes are not read and load as zeros.
            unsafe {
                let a = _mm512_maskz_loadu_pd(mask, xp.add(2 * k));
                let b = _mm512_maskz_loadu_pd(mask, yp.add(2 * k));
                p1 = _mm512_fmadd_pd(a, b, p1);
                q1 = _mm512_fmadd_pd(a, _mm512_permute_pd::<0b0101_0101>(b), q1);
            }
        }
        let p = _mm512_add_pd(p0, p1);
        let q = _mm512_add_pd(q0, q1);
        let sign = _mm512_setr_pd(1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0);
        Complex64::new(
            _mm512_reduce_add_pd(p),
            _mm512_reduce_add_pd(_mm512_mul_pd(q, sign)),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every path this CPU has agrees with plain complex arithmetic, formed here directly, to
    /// round-off relative to the terms' size, for every length from 0 to 19 and offsets that
    /// leave the slices unaligned; the values past `y`'s length are untouched.
    #[test]
    fn every_path_is_plain_complex_arithmetic_to_round_off() {
        let mut random = miso_testkit::Lcg::new(0x5eed_a1b2_c3d4_e5f6);
        for axpy in Kernels::available() {
            for len in 0..20 {
                for offset in 0..2 {
                    let values = random.centred_vec(4 * (len + offset + 1) + 2);
                    let complex: Vec<Complex64> = values
                        .chunks_exact(2)
                        .map(|v| Complex64::new(v[0], v[1]))
                        .collect();
                    let (ys, xs) = complex.split_at(len + offset + 1);
                    let a = complex[complex.len() - 1];
                    let mut y = ys.to_vec();
                    let x = &xs[offset..];
                    let sentinel = y[offset + len];
                    axpy.sub_scaled(&mut y[offset..offset + len], x, a);
                    for i in 0..len {
                        let want = Complex64::new(
                            ys[offset + i].re - (x[i].re * a.re - x[i].im * a.im),
                            ys[offset + i].im - (x[i].re * a.im + x[i].im * a.re),
                        );
                        let size = ys[offset + i].norm() + x[i].norm() * a.norm();
                        assert!(
                            (y[offset + i] - want).norm() <= 4.0 * f64::EPSILON * size,
                            "{axpy:?}, length {len}, offset {offset}, value {i}"
                        );
                        if axpy == Kernels::portable() {
                            assert_eq!(y[offset + i], ys[offset + i] - x[i] * a);
                        }
                    }
                    assert_eq!(y[offset + len], sentinel, "{axpy:?}: past the end");
                    assert_eq!(&y[..offset], &ys[..offset], "{axpy:?}: before the start");
                }
            }
        }
    }

    /// Every path's conjugated dot product agrees with the plain sum, formed here in index
    /// order, to round-off relative to `Σ |x_s|·|y_s|`, for every length from 0 to 40 (every
    /// remainder of the vector steps) and unaligned starts; the portable path is that sum
    /// to the bit.
    #[test]
    fn every_dot_product_is_the_plain_sum_to_round_off() {
        let mut random = miso_testkit::Lcg::new(0x0dd_ba11_cafe_f00d);
        for kernels in Kernels::available() {
            for len in 0..41 {
                for offset in 0..2 {
                    let values = random.centred_vec(4 * (len + offset));
                    let complex: Vec<Complex64> = values
                        .chunks_exact(2)
                        .map(|v| Complex64::new(v[0], v[1]))
                        .collect();
                    let (xs, ys) = complex.split_at(len + offset);
                    let (x, y) = (&xs[offset..], &ys[offset..]);
                    let got = kernels.conj_dot(x, y);
                    let (mut re, mut im, mut size) = (0.0, 0.0, 0.0);
                    for (a, b) in x.iter().zip(y) {
                        re += a.re * b.re + a.im * b.im;
                        im += a.re * b.im - a.im * b.re;
                        size += a.norm() * b.norm();
                    }
                    let want = Complex64::new(re, im);
                    assert!(
                        (got - want).norm() <= 8.0 * f64::EPSILON * size.max(f64::MIN_POSITIVE),
                        "{kernels:?}, length {len}, offset {offset}: {got} vs {want}"
                    );
                    if kernels == Kernels::portable() {
                        assert_eq!(got, want, "length {len}");
                    }
                }
            }
        }
    }
}

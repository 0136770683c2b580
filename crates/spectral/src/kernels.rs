//! Small complex vector kernels of the per-bin arithmetic, with the instruction set chosen
//! once per CPU:
//!
//! ```text
//! sub_scaled:     y_i −= a·x_i              (the conditioning's elimination within a block)
//! conj_mul_sum:   z_f += Σ_s conj(x_s,f)·y_s,f  (the products of few channels, bins side by side)
//! ```
//!
//! Both run on vectors too short (at most the number of channels, or a stripe of bins) for
//! a library call to pay. The portable path is plain complex arithmetic; on x86-64 CPUs with
//! FMA the vector paths (AVX2: two values per step, AVX-512F: four) fuse each multiplication
//! with its addition, so their results differ from the portable one by round-off. Every
//! value is computed on its own, by the same operations in the same order whether it falls
//! in a vector step or in the remainder: where a slice starts or ends does not change a
//! value's bits. A path is chosen by [`Kernels::detect`] and then used for every bin, so that
//! on one machine the results are the same bits whatever the thread count.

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

    /// `z_f += Σ_s conj(x_s,f)·y_s,f` for `f < len`, the terms added to `z_f` one after the
    /// other for `s = 0, 1, …, count − 1`; `z_f = z[f·z_stride]` (`z = (values, z_stride)`),
    /// and row `s` of `x` and of `y` starts at `s·row_stride` (`x_s,f = x[s·row_stride + f]`;
    /// `rows = (row_stride, count)`).
    ///
    /// ```text
    /// Re z += Re x·Re y + Im x·Im y,   Im z += Re x·Im y − Im x·Re y
    /// ```
    ///
    /// The portable path adds each term's two products to the value in that order; the
    /// vector paths fuse them (`Re z`, then `+ Re x·Re y`, then `+ Im x·Im y`, each a fused
    /// multiply-add), the remainder as the vector steps. A value's sum stays in a register
    /// through all the rows.
    #[inline]
    pub(crate) fn conj_mul_sum(
        self,
        (z, z_stride): (&mut [Complex64], usize),
        len: usize,
        (x, y): (&[Complex64], &[Complex64]),
        (row_stride, count): (usize, usize),
    ) {
        if count == 0 || len == 0 {
            return;
        }
        let reach = (count - 1) * row_stride + len;
        assert!(x.len() >= reach && y.len() >= reach && row_stride >= len);
        assert!(z_stride >= 1 && z.len() > (len - 1) * z_stride);
        match self.path {
            Path::Portable => {
                for s in 0..count {
                    let rows = (&x[s * row_stride..][..len], &y[s * row_stride..]);
                    for (f, (a, b)) in rows.0.iter().zip(rows.1).enumerate() {
                        let z = &mut z[f * z_stride];
                        z.re += a.re * b.re + a.im * b.im;
                        z.im += a.re * b.im - a.im * b.re;
                    }
                }
            }
            #[cfg(target_arch = "x86_64")]
            vector => {
                let sums = x86::Sums {
                    z,
                    z_stride,
                    len,
                    x,
                    y,
                    row_stride,
                    count,
                };
                // SAFETY: as for `sub_scaled` (the path's instruction set); `x` and `y` hold
                // `count` rows of `len` values, `row_stride ≥ len` apart, and `z` the `len`
                // values `z_stride` apart (checked above).
                unsafe {
                    if vector == Path::Avx512 {
                        x86::conj_mul_sum_avx512(sums)
                    } else {
                        x86::conj_mul_sum_avx2(sums)
                    }
                }
            }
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

    /// One term of [`super::Kernels::conj_mul_sum`] on one value, fused as the vector lanes
    /// are: `Re z + Re x·Re y + Im x·Im y` and `Im z + Re x·Im y − Im x·Re y`, each a chain of
    /// two fused multiply-adds.
    #[inline(always)]
    fn one_conj(z: &mut Complex64, x: Complex64, y: Complex64) {
        z.re = x.im.mul_add(y.im, x.re.mul_add(y.re, z.re));
        z.im = (-x.im).mul_add(y.re, x.re.mul_add(y.im, z.im));
    }

    /// The operands of [`super::Kernels::conj_mul_sum`] on a vector path: `len` sums
    /// `z[f·z_stride]`, and `count` rows of `x` and `y`, `row_stride` values apart.
    pub(super) struct Sums<'a> {
        pub(super) z: &'a mut [Complex64],
        pub(super) z_stride: usize,
        pub(super) len: usize,
        pub(super) x: &'a [Complex64],
        pub(super) y: &'a [Complex64],
        pub(super) row_stride: usize,
        pub(super) count: usize,
    }

    impl Sums<'_> {
        /// The sums and the rows as pointers to their doubles (`Complex64` is two `f64`s,
        /// `repr(C)`).
        fn pointers(&mut self) -> (*mut f64, *const f64, *const f64) {
            let z = self.z.as_mut_ptr() as *mut f64;
            (
                z,
                self.x.as_ptr() as *const f64,
                self.y.as_ptr() as *const f64,
            )
        }

        /// The sums from `f` on that the vector steps have not taken, by [`one_conj`] (the
        /// same operations).
        #[inline(always)]
        fn remainder(self, f: usize) {
            for f in f..self.len {
                for s in 0..self.count {
                    let at = s * self.row_stride + f;
                    one_conj(&mut self.z[f * self.z_stride], self.x[at], self.y[at]);
                }
            }
        }
    }

    /// One term on two values (AVX2): with `x = (xr, xi)`, `t = z + (xr, xr)·y`, then
    /// `t + (xi, −xi)·swap(y)`.
    #[inline(always)]
    fn term_avx2(z: __m256d, x: __m256d, y: __m256d) -> __m256d {
        // SAFETY: inlined into functions compiled for AVX2 and FMA.
        unsafe {
            let sign = _mm256_setr_pd(0.0, -0.0, 0.0, -0.0);
            let t = _mm256_fmadd_pd(_mm256_movedup_pd(x), y, z);
            let imag = _mm256_xor_pd(_mm256_permute_pd::<0b1111>(x), sign);
            _mm256_fmadd_pd(imag, _mm256_permute_pd::<0b0101>(y), t)
        }
    }

    /// Values `f` and `f + 1` of `z`, `z_stride` values apart, as one 256-bit vector.
    ///
    /// # Safety
    /// The CPU has AVX2; `(f + 1)·z_stride < z.len()` (of the slice at `z`).
    #[inline(always)]
    unsafe fn load_pair(z: *const f64, f: usize, z_stride: usize) -> __m256d {
        // SAFETY: the caller's promise; unaligned loads.
        unsafe {
            _mm256_set_m128d(
                _mm_loadu_pd(z.add(2 * (f + 1) * z_stride)),
                _mm_loadu_pd(z.add(2 * f * z_stride)),
            )
        }
    }

    /// Store `v` as values `f` and `f + 1` of `z`, as [`load_pair`] loads them.
    ///
    /// # Safety
    /// As for [`load_pair`].
    #[inline(always)]
    unsafe fn store_pair(z: *mut f64, f: usize, z_stride: usize, v: __m256d) {
        // SAFETY: the caller's promise; unaligned stores.
        unsafe {
            _mm_storeu_pd(z.add(2 * f * z_stride), _mm256_castpd256_pd128(v));
            _mm_storeu_pd(z.add(2 * (f + 1) * z_stride), _mm256_extractf128_pd::<1>(v));
        }
    }

    /// [`super::Kernels::conj_mul_sum`] eight values at a time in four 256-bit sums (four
    /// chains of fused multiply-adds in flight), then two at a time, then one by one
    /// ([`Sums::remainder`]).
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA; `x` and `y` hold `count ≥ 1` rows of `len ≥ 1` values,
    /// `row_stride ≥ len` apart; `(len − 1)·z_stride < z.len()`.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn conj_mul_sum_avx2(mut sums: Sums<'_>) {
        let (zp, xp, yp) = sums.pointers();
        let (len, z_stride, row_stride, count) =
            (sums.len, sums.z_stride, sums.row_stride, sums.count);
        let mut f = 0;
        while f + 8 <= len {
            // SAFETY: values `f .. f + 8 ≤ len` of `z` (`(f + 7)·z_stride < z.len()`) and of
            // every row `s < count` of `x` and `y` (`s·row_stride + f + 8 ≤ (count − 1)·
            // row_stride + len`), as doubles (`Complex64` is two `f64`s, `repr(C)`);
            // unaligned loads and stores.
            unsafe {
                let mut running = [0, 2, 4, 6].map(|d| load_pair(zp, f + d, z_stride));
                for s in 0..count {
                    let at = 2 * (s * row_stride + f);
                    for (d, sum) in [0, 4, 8, 12].into_iter().zip(&mut running) {
                        let (xv, yv) = (xp.add(at + d), yp.add(at + d));
                        *sum = term_avx2(*sum, _mm256_loadu_pd(xv), _mm256_loadu_pd(yv));
                    }
                }
                for (d, sum) in [0, 2, 4, 6].into_iter().zip(running) {
                    store_pair(zp, f + d, z_stride, sum);
                }
            }
            f += 8;
        }
        while f + 2 <= len {
            // SAFETY: as above, values `f .. f + 2 ≤ len`.
            unsafe {
                let mut sum = load_pair(zp, f, z_stride);
                for s in 0..count {
                    let at = 2 * (s * row_stride + f);
                    sum = term_avx2(
                        sum,
                        _mm256_loadu_pd(xp.add(at)),
                        _mm256_loadu_pd(yp.add(at)),
                    );
                }
                store_pair(zp, f, z_stride, sum);
            }
            f += 2;
        }
        sums.remainder(f);
    }

    /// One term on four values (AVX-512F), as [`term_avx2`] (the sign flipped as bits:
    /// AVX-512F has no floating-point exclusive or).
    #[inline(always)]
    fn term_avx512(z: __m512d, x: __m512d, y: __m512d) -> __m512d {
        // SAFETY: inlined into functions compiled for AVX-512F.
        unsafe {
            let sign = _mm512_setr_epi64(0, i64::MIN, 0, i64::MIN, 0, i64::MIN, 0, i64::MIN);
            let t = _mm512_fmadd_pd(_mm512_movedup_pd(x), y, z);
            let imag = _mm512_castsi512_pd(_mm512_xor_si512(
                _mm512_castpd_si512(_mm512_permute_pd::<0b1111_1111>(x)),
                sign,
            ));
            _mm512_fmadd_pd(imag, _mm512_permute_pd::<0b0101_0101>(y), t)
        }
    }

    /// [`super::Kernels::conj_mul_sum`] sixteen values at a time in four 512-bit sums, then
    /// four at a time, then one by one ([`Sums::remainder`]); the values of `z` gathered and
    /// scattered two at a time as the AVX2 path does.
    ///
    /// # Safety
    /// The CPU has AVX-512F; otherwise as for the AVX2 path.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn conj_mul_sum_avx512(mut sums: Sums<'_>) {
        let (zp, xp, yp) = sums.pointers();
        let (len, z_stride) = (sums.len, sums.z_stride);
        let (row_stride, count) = (sums.row_stride, sums.count);
        // Values `f .. f + 4` of `z`, and back.
        // SAFETY: the blocks below call it with `(f + 3)·z_stride < z.len()`.
        let load = |f: usize| unsafe {
            let low = _mm512_castpd256_pd512(load_pair(zp, f, z_stride));
            _mm512_insertf64x4::<1>(low, load_pair(zp, f + 2, z_stride))
        };
        // SAFETY: as for `load`.
        let store = |f: usize, v: __m512d| unsafe {
            store_pair(zp, f, z_stride, _mm512_castpd512_pd256(v));
            store_pair(zp, f + 2, z_stride, _mm512_extractf64x4_pd::<1>(v));
        };
        let mut f = 0;
        while f + 16 <= len {
            // SAFETY: values `f .. f + 16 ≤ len` of `z` and of every row `s < count` of `x`
            // and `y`, as in the AVX2 path; unaligned loads.
            unsafe {
                let mut running = [0, 4, 8, 12].map(|d| load(f + d));
                for s in 0..count {
                    let at = 2 * (s * row_stride + f);
                    for (d, sum) in [0, 8, 16, 24].into_iter().zip(&mut running) {
                        let (xv, yv) = (xp.add(at + d), yp.add(at + d));
                        *sum = term_avx512(*sum, _mm512_loadu_pd(xv), _mm512_loadu_pd(yv));
                    }
                }
                for (d, sum) in [0, 4, 8, 12].into_iter().zip(running) {
                    store(f + d, sum);
                }
            }
            f += 16;
        }
        while f + 4 <= len {
            // SAFETY: as above, values `f .. f + 4 ≤ len`.
            unsafe {
                let mut sum = load(f);
                for s in 0..count {
                    let at = 2 * (s * row_stride + f);
                    let xv = _mm512_loadu_pd(xp.add(at));
                    sum = term_avx512(sum, xv, _mm512_loadu_pd(yp.add(at)));
                }
                store(f, sum);
            }
            f += 4;
        }
        sums.remainder(f);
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

    /// Every path's `z += Σ_s conj(x_s)·y_s` agrees with plain complex arithmetic, formed here
    /// directly row after row, to round-off relative to the terms' size, for every length
    /// from 0 to 19 (every remainder of the vector steps), 1 to 3 rows, unaligned starts and
    /// sums side by side or three values apart; the portable path is that arithmetic to the
    /// bit; a value's bits do not depend on where the slice starts (in a vector step or in
    /// the remainder); the values between and past the sums are untouched.
    #[test]
    fn every_conjugate_product_sum_is_plain_complex_arithmetic_to_round_off() {
        let mut random = miso_testkit::Lcg::new(0x0dd_ba11_cafe_f00d);
        let complex = |values: Vec<f64>| -> Vec<Complex64> {
            values
                .chunks_exact(2)
                .map(|v| Complex64::new(v[0], v[1]))
                .collect()
        };
        let row_stride = 23;
        for (kernels, z_stride) in Kernels::available()
            .into_iter()
            .flat_map(|kernels| [(kernels, 1), (kernels, 3)])
        {
            for count in 1..4 {
                let (x, y, z0) = (
                    complex(random.centred_vec(2 * count * row_stride)),
                    complex(random.centred_vec(2 * count * row_stride)),
                    complex(random.centred_vec(2 * row_stride * z_stride)),
                );
                let rows = (row_stride, count);
                // Every value's result as the only value of a slice (the remainder).
                let mut alone = z0.clone();
                for f in 0..row_stride {
                    let z = (&mut alone[f * z_stride..], z_stride);
                    kernels.conj_mul_sum(z, 1, (&x[f..], &y[f..]), rows);
                }
                for len in 0..20 {
                    for offset in 0..2 {
                        let mut z = z0.clone();
                        let at = |f: usize| (offset + f) * z_stride;
                        let sums = (&mut z[at(0)..], z_stride);
                        kernels.conj_mul_sum(sums, len, (&x[offset..], &y[offset..]), rows);
                        for (index, value) in z.iter().enumerate() {
                            let f = index / z_stride;
                            let summed =
                                index % z_stride == 0 && (offset..offset + len).contains(&f);
                            if !summed {
                                assert_eq!(*value, z0[index], "{kernels:?}: value {index} changed");
                                continue;
                            }
                            let (mut want, mut size) = (z0[index], z0[index].norm());
                            for s in 0..count {
                                let (a, b) = (x[s * row_stride + f], y[s * row_stride + f]);
                                want.re += a.re * b.re + a.im * b.im;
                                want.im += a.re * b.im - a.im * b.re;
                                size += a.norm() * b.norm();
                            }
                            assert!(
                                (*value - want).norm() <= 8.0 * f64::EPSILON * size,
                                "{kernels:?}, {count} rows, length {len}, offset {offset}, value {f}"
                            );
                            if kernels == Kernels::portable() {
                                assert_eq!(*value, want, "{count} rows, length {len}, value {f}");
                            }
                            assert_eq!(
                                *value, alone[index],
                                "{kernels:?}: value {f} depends on the slice"
                            );
                        }
                    }
                }
            }
        }
    }
}

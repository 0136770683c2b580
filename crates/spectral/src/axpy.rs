//! The complex AXPY of the per-bin elimination, `y_i −= a·x_i`, with the instruction set
//! chosen once per CPU.
//!
//! ```text
//! Re y_i −= Re x_i·Re a − Im x_i·Im a
//! Im y_i −= Re x_i·Im a + Im x_i·Re a
//! ```
//!
//! It is the inner loop of the conditioning's elimination within a block of columns
//! (`A_ij −= A_ir·conj(L_jr)`), where the columns are too short (at most the number of
//! channels) for a library call to pay. The portable path is plain complex arithmetic; on
//! x86-64 CPUs with FMA the vector paths (AVX2: two values per step, AVX-512F: four) fuse
//! each multiplication with its addition, so their results differ from the portable one by
//! round-off. A path is chosen by [`Axpy::detect`] and then used for every bin, so that on one
//! machine the results are the same bits whatever the thread count.

use num_complex::Complex64;

/// The complex AXPY on the path chosen for this CPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Axpy {
    path: Path,
}

/// Which code runs [`Axpy::sub_scaled`]. Only [`Axpy::detect`] chooses a vector path, after
/// checking that the CPU has its instruction set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Path {
    Portable,
    #[cfg(target_arch = "x86_64")]
    Avx2Fma,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Axpy {
    /// The widest path this CPU has.
    pub(crate) fn detect() -> Axpy {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Axpy { path: Path::Avx512 };
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Axpy {
                    path: Path::Avx2Fma,
                };
            }
        }
        Axpy::portable()
    }

    /// Plain complex arithmetic, on any CPU.
    pub(crate) fn portable() -> Axpy {
        Axpy {
            path: Path::Portable,
        }
    }

    /// The paths this CPU has, narrowest first (for the tests).
    #[cfg(test)]
    pub(crate) fn available() -> Vec<Axpy> {
        let mut paths = vec![Axpy::portable()];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                paths.push(Axpy {
                    path: Path::Avx2Fma,
                });
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                paths.push(Axpy { path: Path::Avx512 });
            }
        }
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

    /// [`super::Axpy::sub_scaled`] two values per 256-bit step: with `x = (xr, xi)` and its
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

    /// [`super::Axpy::sub_scaled`] four values per 512-bit step, as the AVX2 path, the last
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
        for axpy in Axpy::available() {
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
                        if axpy == Axpy::portable() {
                            assert_eq!(y[offset + i], ys[offset + i] - x[i] * a);
                        }
                    }
                    assert_eq!(y[offset + len], sentinel, "{axpy:?}: past the end");
                    assert_eq!(&y[..offset], &ys[..offset], "{axpy:?}: before the start");
                }
            }
        }
    }
}

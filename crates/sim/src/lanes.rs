//! Four `f64` lanes, one per mount: the vector type of the integration loop.
//!
//! The loop is written once, generic over [`Lanes`], and compiled twice: with [`F64x4`]
//! (plain arrays, any CPU) and, on x86-64 CPUs that have it, with [`avx2::Avx2F64x4`] (one
//! 256-bit register per quantity). Every operation is lane-wise IEEE arithmetic in the same
//! fixed order in both (no fused multiply-add, no reassociation; the lane sum and the
//! matrix-vector product are spelled out with the same parenthesisation), so both give the
//! same bits; a test checks this.
//!
//! Why intrinsics (and so `unsafe`): compiled for AVX2, the array version is split by the
//! compiler into 128-bit and scalar pieces with many spills (about 33 ms per 524288-step run,
//! ~430 instructions per step under callgrind); the explicit 256-bit type runs the same loop
//! in about 20 ms.

use std::ops::{Add, Mul, Sub};

/// Four `f64` lanes with lane-wise `+`, `−`, `×`.
pub(crate) trait Lanes:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self>
{
    /// All four lanes equal to `value`.
    fn splat(value: f64) -> Self;
    /// The lanes `values[0..4]`.
    fn from_array(values: [f64; 4]) -> Self;
    /// The four lanes.
    fn to_array(self) -> [f64; 4];
    /// Lane-wise `|x|` (clears the sign bit; no branch).
    fn abs(self) -> Self;
    /// Sum of the lanes in the fixed order `(x0 + x1) + (x2 + x3)`.
    fn sum(self) -> f64;
    /// Matrix-vector product `Σ_j column_j · x_j`, summed as `(c0x0 + c1x1) + (c2x2 + c3x3)`.
    fn times_columns(self, columns: &[Self; 4]) -> Self;
}

/// Four `f64` lanes as a plain (32-byte aligned) array: the portable implementation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C, align(32))]
pub(crate) struct F64x4(pub(crate) [f64; 4]);

macro_rules! lane_wise {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for F64x4 {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                let (a, b) = (self.0, other.0);
                Self([a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3]])
            }
        }
    };
}

lane_wise!(Add, add, +);
lane_wise!(Sub, sub, -);
lane_wise!(Mul, mul, *);

impl Lanes for F64x4 {
    #[inline(always)]
    fn splat(value: f64) -> Self {
        Self([value; 4])
    }

    #[inline(always)]
    fn from_array(values: [f64; 4]) -> Self {
        Self(values)
    }

    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        self.0
    }

    #[inline(always)]
    fn abs(self) -> Self {
        Self(self.0.map(f64::abs))
    }

    #[inline(always)]
    fn sum(self) -> f64 {
        let x = self.0;
        (x[0] + x[1]) + (x[2] + x[3])
    }

    #[inline(always)]
    fn times_columns(self, columns: &[Self; 4]) -> Self {
        let x = self.0;
        (columns[0] * Self::splat(x[0]) + columns[1] * Self::splat(x[1]))
            + (columns[2] * Self::splat(x[2]) + columns[3] * Self::splat(x[3]))
    }
}

/// The AVX2 implementation (x86-64 only).
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use super::Lanes;
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_andnot_pd, _mm256_castpd256_pd128, _mm256_extractf128_pd,
        _mm256_hadd_pd, _mm256_mul_pd, _mm256_permute4x64_pd, _mm256_set1_pd, _mm256_set_pd,
        _mm256_storeu_pd, _mm256_sub_pd, _mm_add_sd, _mm_cvtsd_f64,
    };
    use std::ops::{Add, Mul, Sub};

    /// Four `f64` lanes in one AVX register.
    ///
    /// Values of this type are created only inside code that runs after
    /// `is_x86_feature_detected!("avx2")` returned true (the crate-private
    /// `Simulation::run_avx2`); that is what makes the `unsafe` intrinsic calls below sound.
    /// The type is not visible outside the crate.
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct Avx2F64x4(__m256d);

    macro_rules! lane_wise {
        ($trait:ident, $method:ident, $intrinsic:ident) => {
            impl $trait for Avx2F64x4 {
                type Output = Self;
                #[inline(always)]
                fn $method(self, other: Self) -> Self {
                    // SAFETY: an `Avx2F64x4` exists only where AVX2 is available (see the
                    // type); the intrinsic has no other precondition.
                    Self(unsafe { $intrinsic(self.0, other.0) })
                }
            }
        };
    }

    lane_wise!(Add, add, _mm256_add_pd);
    lane_wise!(Sub, sub, _mm256_sub_pd);
    lane_wise!(Mul, mul, _mm256_mul_pd);

    impl Lanes for Avx2F64x4 {
        #[inline(always)]
        fn splat(value: f64) -> Self {
            // SAFETY: only called where AVX2 is available (see the type).
            Self(unsafe { _mm256_set1_pd(value) })
        }

        #[inline(always)]
        fn from_array(values: [f64; 4]) -> Self {
            // SAFETY: only called where AVX2 is available (see the type).
            Self(unsafe { _mm256_set_pd(values[3], values[2], values[1], values[0]) })
        }

        #[inline(always)]
        fn to_array(self) -> [f64; 4] {
            let mut values = [0.0; 4];
            // SAFETY: AVX2 is available (see the type) and `values` is 4 writable f64s, the
            // 32 bytes the unaligned store writes.
            unsafe { _mm256_storeu_pd(values.as_mut_ptr(), self.0) };
            values
        }

        #[inline(always)]
        fn abs(self) -> Self {
            // SAFETY: only called where AVX2 is available (see the type).
            Self(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
        }

        #[inline(always)]
        fn sum(self) -> f64 {
            // SAFETY: only called where AVX2 is available (see the type).
            unsafe {
                // [x0 + x1, x0 + x1, x2 + x3, x2 + x3], then (x0 + x1) + (x2 + x3).
                let pairs = _mm256_hadd_pd(self.0, self.0);
                let low = _mm256_castpd256_pd128(pairs);
                let high = _mm256_extractf128_pd::<1>(pairs);
                _mm_cvtsd_f64(_mm_add_sd(low, high))
            }
        }

        #[inline(always)]
        fn times_columns(self, columns: &[Self; 4]) -> Self {
            // SAFETY: only called where AVX2 is available (see the type).
            let lane = unsafe {
                [
                    _mm256_permute4x64_pd::<0x00>(self.0),
                    _mm256_permute4x64_pd::<0x55>(self.0),
                    _mm256_permute4x64_pd::<0xaa>(self.0),
                    _mm256_permute4x64_pd::<0xff>(self.0),
                ]
            };
            (columns[0] * Self(lane[0]) + columns[1] * Self(lane[1]))
                + (columns[2] * Self(lane[2]) + columns[3] * Self(lane[3]))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check<V: Lanes>() {
        let a = V::from_array([1.0, -2.0, 3.0, -4.0]);
        let b = V::from_array([0.5, 0.25, 2.0, 8.0]);
        assert_eq!((a + b).to_array(), [1.5, -1.75, 5.0, 4.0]);
        assert_eq!((a - b).to_array(), [0.5, -2.25, 1.0, -12.0]);
        assert_eq!((a * b).to_array(), [0.5, -0.5, 6.0, -32.0]);
        assert_eq!((V::splat(2.0) * a).to_array(), [2.0, -4.0, 6.0, -8.0]);
        assert_eq!(a.abs().to_array(), [1.0, 2.0, 3.0, 4.0]);
        assert_eq!(V::from_array([-0.0; 4]).abs().to_array()[0].to_bits(), 0);
        assert_eq!(a.sum(), -2.0);
        // Rounding order of the sum: (1 + 1e16) + (−1e16 + 1) = 1e16 − 1e16 = 0, where the
        // left-to-right order would give 1.
        assert_eq!(V::from_array([1.0, 1e16, -1e16, 1.0]).sum(), 0.0);
        let identity =
            [0, 1, 2, 3].map(|j| V::from_array([0, 1, 2, 3].map(|i| f64::from(u8::from(i == j)))));
        assert_eq!(a.times_columns(&identity).to_array(), a.to_array());
        let columns = [0, 1, 2, 3].map(|j| V::from_array([0, 1, 2, 3].map(|i| (i * 4 + j) as f64)));
        // Row i of the matrix [[0,1,2,3],[4,5,6,7],...] times (1,−2,3,−4).
        assert_eq!(
            a.times_columns(&columns).to_array(),
            [-8.0, -16.0, -24.0, -32.0]
        );
    }

    #[test]
    fn portable_lanes_are_lane_wise_and_ordered() {
        check::<F64x4>();
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_lanes_are_lane_wise_and_ordered() {
        if std::arch::is_x86_feature_detected!("avx2") {
            check::<avx2::Avx2F64x4>();
        }
    }
}

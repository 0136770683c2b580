//! Seeded, platform-independent random numbers: PCG32 streams (`rand_pcg`) seeded through
//! SplitMix64 (`rand_xoshiro`).
//!
//! Both generators are value-stable (their crates promise the same output for a seed across
//! releases and platforms) and are the reference algorithms: the tests below check them
//! against the outputs of the reference C implementations, so a seed gives the same
//! excitations as it always has.

use rand::{RngCore, SeedableRng};
pub use rand_pcg::Pcg32;
use rand_xoshiro::SplitMix64;

/// A uniform number on [0, 1) from 32 random bits: `next_u32 / 2^32`, exact in `f64`.
///
/// Not `rand`'s `f64` sampling (53 bits from `next_u64`): the model's streams have always
/// drawn one 32-bit output per number.
#[inline]
pub fn next_unit(rng: &mut Pcg32) -> f64 {
    f64::from(rng.next_u32()) * (1.0 / 4_294_967_296.0)
}

/// Identifiers of the independent random streams of the model.
///
/// Stream `k` is `Pcg32::new(s_k, k)` where `s_k` is the k-th output (1-based) of SplitMix64
/// seeded with `seed`: different initial states *and* different LCG increments.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Frame vertical displacement, eq. 11.
    FrameZ = 1,
    /// Frame roll angle (not given in the paper; docs/model.md).
    FrameRoll = 2,
    /// Random factor of the engine torque, eq. 10.
    EngineTorque = 3,
}

/// The generator of one excitation stream for a user seed.
pub fn stream(seed: u64, which: Stream) -> Pcg32 {
    let mut mixer = SplitMix64::seed_from_u64(seed);
    let mut initstate = 0;
    for _ in 0..(which as u64) {
        initstate = mixer.next_u64();
    }
    Pcg32::new(initstate, which as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pcg32_matches_the_reference_demo() {
        // pcg32-demo of the reference C library: pcg32_srandom_r(&rng, 42u, 54u), round 1.
        let mut rng = Pcg32::new(42, 54);
        let expected = [
            0xa15c_02b7u32,
            0x7b47_f409,
            0xba1d_3330,
            0x83d2_f293,
            0xbfa4_784b,
            0xcbed_606e,
        ];
        for value in expected {
            assert_eq!(rng.next_u32(), value);
        }
    }

    #[test]
    fn splitmix64_matches_the_reference_sequence() {
        // Vigna's splitmix64.c seeded with 1234567.
        let mut rng = SplitMix64::seed_from_u64(1_234_567);
        let expected = [
            6_457_827_717_110_365_317u64,
            3_203_168_211_198_807_973,
            9_817_491_932_198_370_423,
            4_593_380_528_125_082_431,
            16_408_922_859_458_223_821,
        ];
        for value in expected {
            assert_eq!(rng.next_u64(), value);
        }
    }

    #[test]
    fn unit_numbers_are_uniform_on_the_half_open_interval() {
        let mut rng = stream(7, Stream::FrameZ);
        let n = 200_000;
        let (mut sum, mut sum2) = (0.0, 0.0);
        for _ in 0..n {
            let u = next_unit(&mut rng);
            assert!((0.0..1.0).contains(&u));
            sum += u;
            sum2 += u * u;
        }
        let mean = sum / n as f64;
        let variance = sum2 / n as f64 - mean * mean;
        // Standard error of the mean is sqrt(1/12/n) = 6.5e-4.
        assert!((mean - 0.5).abs() < 4e-3, "mean {mean}");
        assert!((variance - 1.0 / 12.0).abs() < 2e-3, "variance {variance}");
    }

    #[test]
    fn streams_are_distinct_and_uncorrelated() {
        let n = 100_000;
        let mut a = stream(1, Stream::FrameZ);
        let mut b = stream(1, Stream::FrameRoll);
        let mut c = stream(1, Stream::EngineTorque);
        let (mut ab, mut ac, mut bc) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let (x, y, z) = (
                next_unit(&mut a) - 0.5,
                next_unit(&mut b) - 0.5,
                next_unit(&mut c) - 0.5,
            );
            ab += x * y;
            ac += x * z;
            bc += y * z;
        }
        // Correlation = 12 * E[xy]; its standard error is 1/sqrt(n) = 3.2e-3.
        for sum in [ab, ac, bc] {
            let correlation = 12.0 * sum / n as f64;
            assert!(correlation.abs() < 0.02, "correlation {correlation}");
        }
        let mut s1 = stream(1, Stream::FrameZ);
        let mut s2 = stream(2, Stream::FrameZ);
        let first: Vec<u32> = (0..8).map(|_| s1.next_u32()).collect();
        let second: Vec<u32> = (0..8).map(|_| s2.next_u32()).collect();
        assert_ne!(first, second);
    }
}

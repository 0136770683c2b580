//! Seeded, platform-independent random numbers: PCG32 streams seeded through SplitMix64.
//!
//! Both generators are defined by integer arithmetic only, so a seed gives the same bits on
//! every platform and with every compiler; nothing here depends on an external crate's
//! release.

/// SplitMix64 (Steele, Lea & Flood 2014; the seeding generator of Vigna's xoshiro family).
///
/// Used only to turn one user seed into well-mixed initial states for the excitation streams.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator whose first output is the mix of `seed + 0x9e3779b97f4a7c15`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64-bit output.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// PCG32: O'Neill's PCG-XSH-RR with 64-bit state and 32-bit output (`pcg32_random_r` of the
/// reference C implementation), with a selectable stream (the LCG increment).
#[derive(Debug, Clone)]
pub struct Pcg32 {
    state: u64,
    increment: u64,
}

const PCG_MULTIPLIER: u64 = 6_364_136_223_846_793_005;

impl Pcg32 {
    /// Seed like the reference `pcg32_srandom_r(initstate, initseq)`.
    pub fn new(initstate: u64, initseq: u64) -> Self {
        let mut rng = Self {
            state: 0,
            increment: (initseq << 1) | 1,
        };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(initstate);
        rng.next_u32();
        rng
    }

    /// The next 32-bit output.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old
            .wrapping_mul(PCG_MULTIPLIER)
            .wrapping_add(self.increment);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rotation = (old >> 59) as u32;
        xorshifted.rotate_right(rotation)
    }

    /// A uniform number on [0, 1) with 32 random bits (`next_u32 / 2^32`, exact in `f64`).
    #[inline]
    pub fn next_unit(&mut self) -> f64 {
        f64::from(self.next_u32()) * (1.0 / 4_294_967_296.0)
    }
}

/// Identifiers of the independent random streams of the model.
///
/// Stream `k` is `Pcg32::new(s_k, k)` where `s_k` is the k-th output (1-based) of
/// `SplitMix64::new(seed)`: different initial states *and* different LCG increments.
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
    let mut mixer = SplitMix64::new(seed);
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
        let mut rng = SplitMix64::new(1_234_567);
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
            let u = rng.next_unit();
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
                a.next_unit() - 0.5,
                b.next_unit() - 0.5,
                c.next_unit() - 0.5,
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

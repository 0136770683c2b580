//! Seeded test signals for the workspace's tests, doc examples and benches: two small, fully
//! specified generators, so that a test's data is the same on every platform and in every
//! release, and nothing depends on another crate's sampling code.
//!
//! - [`Lcg`]: Knuth's 64-bit MMIX linear congruential generator, the cheap source of
//!   roughly white noise.
//! - [`SplitMix`]: SplitMix64 (Steele, Lea & Flood), better mixed, with Box–Muller normals,
//!   for the statistical tests that compare estimates with theory.
//!
//! ```
//! use miso_testkit::{noise, Lcg};
//! let mut lcg = Lcg::new(1);
//! let u = lcg.centred();
//! assert!((-0.5..0.5).contains(&u));
//! let channels = noise(3, 100, 7);
//! assert_eq!((channels.len(), channels[2].len()), (3, 100));
//! ```
#![deny(missing_docs)]

/// Knuth's MMIX LCG: `state ← 6364136223846793005·state + 1442695040888963407 (mod 2⁶⁴)`,
/// each number from the state's top 53 bits.
#[derive(Debug, Clone)]
pub struct Lcg {
    state: u64,
}

impl Lcg {
    /// The generator whose first step is from `seed`.
    pub fn new(seed: u64) -> Self {
        Lcg { state: seed }
    }

    /// The next state.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self
            .state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        self.state
    }

    /// Uniform on [0, 1): the next state's top 53 bits over 2⁵³.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform on [−0.5, 0.5): [`uniform`](Self::uniform) − 0.5.
    pub fn centred(&mut self) -> f64 {
        self.uniform() - 0.5
    }

    /// `len` numbers of [`centred`](Self::centred).
    pub fn centred_vec(&mut self, len: usize) -> Vec<f64> {
        (0..len).map(|_| self.centred()).collect()
    }
}

/// `channels` channels of `len` samples of [`Lcg::centred`] noise from `seed`, one channel
/// after the other.
pub fn noise(channels: usize, len: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut lcg = Lcg::new(seed);
    (0..channels).map(|_| lcg.centred_vec(len)).collect()
}

/// SplitMix64: `state ← state + 0x9E3779B97F4A7C15`, then two xor-shift-multiply rounds.
#[derive(Debug, Clone)]
pub struct SplitMix {
    state: u64,
}

impl SplitMix {
    /// The generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix { state: seed }
    }

    /// The next 64-bit output.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform on [0, 1): the top 53 bits over 2⁵³.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal by Box–Muller (the cosine branch; two uniforms per number).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// `len` standard normals.
    pub fn white(&mut self, len: usize) -> Vec<f64> {
        (0..len).map(|_| self.normal()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_matches_the_reference_sequence() {
        // Vigna's splitmix64.c seeded with 1234567.
        let mut rng = SplitMix::new(1_234_567);
        assert_eq!(rng.next_u64(), 6_457_827_717_110_365_317);
        assert_eq!(rng.next_u64(), 3_203_168_211_198_807_973);
    }

    #[test]
    fn lcg_is_knuths_mmix() {
        let mut lcg = Lcg::new(0);
        assert_eq!(lcg.next_u64(), 1_442_695_040_888_963_407);
        assert_eq!(
            lcg.next_u64(),
            1_442_695_040_888_963_407u64
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407)
        );
    }

    #[test]
    fn normals_have_unit_variance() {
        let mut rng = SplitMix::new(3);
        let x = rng.white(100_000);
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let variance = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / x.len() as f64;
        // Standard errors: 1/sqrt(n) = 3.2e-3 for the mean, sqrt(2/n) = 4.5e-3 for the variance.
        assert!(mean.abs() < 0.015, "mean {mean}");
        assert!((variance - 1.0).abs() < 0.02, "variance {variance}");
    }
}

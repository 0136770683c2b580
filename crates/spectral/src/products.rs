//! The product stage of the Welch sums: for a block of segments, the partial sums of
//! `conj(X_i)·X_j` over its segments, for every channel pair and bin, added to the totals.
//!
//! ```text
//! conj(a)·b = (a.re·b.re + a.im·b.im) + i·(a.re·b.im − a.im·b.re)
//! ```
//!
//! Within a block, the four real sums `Σ a.re·b.re, Σ a.im·b.im` ("same") and
//! `Σ a.re·b.im, Σ a.im·b.re` ("crossed") are kept apart, in registers: with the spectra seen
//! as flat `[re, im, re, im, …]` rows, "same" is the element-wise product `a·b` and "crossed"
//! the element-wise product of `a` with `b` swapped pairwise, so the loop over the block's
//! segments is purely element-wise. At the end of the block they are combined into the
//! block's complex partial sum,
//!
//! ```text
//! re = Σ a.re·b.re + Σ a.im·b.im        im = Σ a.re·b.im − Σ a.im·b.re
//! ```
//!
//! which is added to the complex totals (flat `[re, im, …]`, as the spectra): half the
//! memory, and half the traffic per block, of keeping four totals.
//!
//! The loop exists for plain targets (any CPU), for AVX2 and for AVX-512F, and the widest
//! the CPU has is picked once at run time. None of them fuses a multiplication with an
//! addition, and each sum takes its terms in segment order starting from zero, so all three
//! give the same bits.

/// Bins per stripe, the unit of work of a thread: a stripe of every channel's spectra (a few
/// KB) stays in L1 while all the pairs use it.
pub(crate) const STRIPE: usize = 32;

/// `f64` values per stripe row (re and im of [`STRIPE`] bins).
const WIDTH: usize = 2 * STRIPE;

/// `f64` totals per pair in a stripe: re and im of [`STRIPE`] bins.
pub(crate) const PAIR_SUMS: usize = WIDTH;

/// Where bin `bin` of pair `pair` (of `pairs`) sits in the totals: its re, then its im.
///
/// The totals are per stripe of bins, per pair, the flat `[re, im, …]` of the stripe's bins
/// (what [`add_stripe`] adds to).
pub(crate) fn total_index(pairs: usize, pair: usize, bin: usize) -> usize {
    ((bin / STRIPE) * pairs + pair) * PAIR_SUMS + 2 * (bin % STRIPE)
}

/// The instruction set the product loop runs with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Isa {
    /// Plain Rust, whatever the target.
    Portable,
    /// AVX2 (checked at run time).
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// AVX-512F (checked at run time).
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Isa {
    /// The widest instruction set this CPU has.
    pub(crate) fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
        }
        Isa::Portable
    }

    /// Every instruction set this CPU can run, narrowest first (for tests that compare them).
    #[cfg(test)]
    pub(crate) fn available() -> Vec<Isa> {
        let mut all = vec![Isa::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                all.push(Isa::Avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                all.push(Isa::Avx512);
            }
        }
        all
    }
}

/// The spectra of one block: `count` segments × `channels` rows of `stride` flat values
/// (`[re, im, …]`, `stride/2` bins, a multiple of [`STRIPE`]), `[segment][channel]`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Block<'a> {
    /// The rows.
    pub spectra: &'a [f64],
    /// Segments in the block.
    pub count: usize,
    /// Channels per segment.
    pub channels: usize,
    /// Flat values per row.
    pub stride: usize,
}

impl Block<'_> {
    /// The values of stripe `stripe` in row `(segment, channel)`.
    #[inline(always)]
    fn stripe_row(&self, segment: usize, channel: usize, stripe: usize) -> &[f64; WIDTH] {
        let row = (segment * self.channels + channel) * self.stride;
        self.spectra[row + stripe * WIDTH..][..WIDTH]
            .try_into()
            .expect("WIDTH values")
    }
}

/// Add the block's partial sums for stripe `stripe` (bins `stripe·STRIPE ..`) to `totals`:
/// for each pair `(i, j ≥ i)` in row order, [`PAIR_SUMS`] values, the flat `[re, im, …]`
/// of `Σ conj(X_i)·X_j` over the block's segments for each bin of the stripe.
pub(crate) fn add_stripe(isa: Isa, block: &Block, stripe: usize, totals: &mut [f64]) {
    match isa {
        Isa::Portable => stripe_portable(block, stripe, totals),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Isa::Avx2` is only made where the CPU has AVX2 (see `Isa::detect`).
        Isa::Avx2 => unsafe { x86::stripe_avx2(block, stripe, totals) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Isa::Avx512` is only made where the CPU has AVX-512F (see `Isa::detect`).
        Isa::Avx512 => unsafe { x86::stripe_avx512(block, stripe, totals) },
    }
}

/// Each channel pair `(i, j ≥ i)` in row order, with its index, and its slice of `totals`.
fn pairs_of(
    channels: usize,
    totals: &mut [f64],
) -> impl Iterator<Item = (usize, usize, &mut [f64; PAIR_SUMS])> {
    let pairs = (0..channels).flat_map(move |i| (i..channels).map(move |j| (i, j)));
    pairs
        .zip(totals.chunks_exact_mut(PAIR_SUMS))
        .map(|((i, j), sums)| (i, j, sums.try_into().expect("PAIR_SUMS values")))
}

fn stripe_portable(block: &Block, stripe: usize, totals: &mut [f64]) {
    for (i, j, sums) in pairs_of(block.channels, totals) {
        let mut same = [0.0f64; WIDTH];
        let mut crossed = [0.0f64; WIDTH];
        for s in 0..block.count {
            let a = block.stripe_row(s, i, stripe);
            let b = block.stripe_row(s, j, stripe);
            for u in 0..WIDTH {
                same[u] += a[u] * b[u];
                crossed[u] += a[u] * b[u ^ 1];
            }
        }
        for (bin, total) in sums.chunks_exact_mut(2).enumerate() {
            let (u, v) = (2 * bin, 2 * bin + 1);
            total[0] += same[u] + same[v];
            total[1] += crossed[u] - crossed[v];
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! The same loop with explicit vectors: a stripe's 64 values are 8 AVX-512 or 16 AVX2
    //! registers per row; "same" and "crossed" take 16 AVX-512 accumulators, or 8 AVX2 ones
    //! for each quarter of the stripe, which stay in registers across the block's segments.
    //! At the end, `same + swap(same)` holds `re` in its even lanes and
    //! `swap(crossed) − crossed` holds `im` in its odd lanes; a blend takes both.

    use super::{pairs_of, Block, WIDTH};
    use std::arch::x86_64::*;

    /// One stripe loop per instruction set: `$lanes` values per register, the stripe in
    /// `$parts` parts so that the 2·(WIDTH/$parts/$lanes) accumulators fit the registers,
    /// and the set's load, store, add, subtract, multiply, in-pair swap and the blend that
    /// takes even lanes from its first and odd lanes from its second argument.
    macro_rules! stripe_loop {
        ($name:ident, $feature:literal, $what:literal, $lanes:expr, $parts:expr,
         $zero:ident, $load:ident, $store:ident, $add:ident, $sub:ident, $mul:ident,
         $swap:expr, $blend:expr) => {
            #[doc = concat!("[`super::stripe_portable`] with ", $what, ".")]
            #[target_feature(enable = $feature)]
            pub(super) fn $name(block: &Block, stripe: usize, totals: &mut [f64]) {
                const LANES: usize = $lanes;
                const PART: usize = WIDTH / $parts;
                const REGS: usize = PART / LANES;
                for (i, j, sums) in pairs_of(block.channels, totals) {
                    for part in 0..$parts {
                        let mut same = [$zero(); REGS];
                        let mut crossed = [$zero(); REGS];
                        for s in 0..block.count {
                            let a = &block.stripe_row(s, i, stripe)[part * PART..][..PART];
                            let b = &block.stripe_row(s, j, stripe)[part * PART..][..PART];
                            for r in 0..REGS {
                                // SAFETY: `a` and `b` hold PART = REGS·LANES values.
                                let (va, vb) = unsafe {
                                    (
                                        $load(a.as_ptr().add(r * LANES)),
                                        $load(b.as_ptr().add(r * LANES)),
                                    )
                                };
                                same[r] = $add(same[r], $mul(va, vb));
                                crossed[r] = $add(crossed[r], $mul(va, $swap(vb)));
                            }
                        }
                        for r in 0..REGS {
                            let at = part * PART + r * LANES;
                            let re = $add(same[r], $swap(same[r]));
                            let im = $sub($swap(crossed[r]), crossed[r]);
                            let total = &mut sums[at..at + LANES];
                            // SAFETY: `total` holds LANES values.
                            unsafe {
                                let sum = $add($load(total.as_ptr()), $blend(re, im));
                                $store(total.as_mut_ptr(), sum);
                            }
                        }
                    }
                }
            }
        };
    }

    // A quarter of a stripe at a time keeps the AVX2 accumulators within 16 registers.
    stripe_loop!(
        stripe_avx2,
        "avx2",
        "AVX2",
        4,
        4,
        _mm256_setzero_pd,
        _mm256_loadu_pd,
        _mm256_storeu_pd,
        _mm256_add_pd,
        _mm256_sub_pd,
        _mm256_mul_pd,
        _mm256_permute_pd::<0b0101>,
        _mm256_blend_pd::<0b1010>
    );
    stripe_loop!(
        stripe_avx512,
        "avx512f",
        "AVX-512F",
        8,
        1,
        _mm512_setzero_pd,
        _mm512_loadu_pd,
        _mm512_storeu_pd,
        _mm512_add_pd,
        _mm512_sub_pd,
        _mm512_mul_pd,
        _mm512_permute_pd::<0b0101_0101>,
        |even, odd| _mm512_mask_blend_pd(0b1010_1010, even, odd)
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every instruction set gives the same bits as a plain loop over the bins: four sums
    /// per bin over the block, then combined into re and im.
    #[test]
    fn every_instruction_set_matches_the_plain_loop_bit_for_bit() {
        let (count, channels, stripes) = (7, 3, 2);
        let stride = stripes * WIDTH;
        let spectra =
            miso_testkit::Lcg::new(0x9e37_79b9_7f4a_7c15).centred_vec(count * channels * stride);
        let block = Block {
            spectra: &spectra,
            count,
            channels,
            stride,
        };
        let pairs = channels * (channels + 1) / 2;
        let row = |s: usize, c: usize| &spectra[(s * channels + c) * stride..][..stride];
        // Two blocks' worth added to the same totals, as the accumulator does.
        let mut expected = vec![0.0f64; stripes * pairs * PAIR_SUMS];
        for _ in 0..2 {
            let mut pair = 0;
            for i in 0..channels {
                for j in i..channels {
                    for k in 0..stripes * STRIPE {
                        let mut parts = [0.0f64; 4];
                        for s in 0..count {
                            let (a, b) = (&row(s, i)[2 * k..], &row(s, j)[2 * k..]);
                            parts[0] += a[0] * b[0];
                            parts[1] += a[1] * b[1];
                            parts[2] += a[0] * b[1];
                            parts[3] += a[1] * b[0];
                        }
                        let base = total_index(pairs, pair, k);
                        expected[base] += parts[0] + parts[1];
                        expected[base + 1] += parts[2] - parts[3];
                    }
                    pair += 1;
                }
            }
        }
        let isas = Isa::available();
        assert!(isas.contains(&Isa::detect()));
        for isa in isas {
            let mut totals = vec![0.0f64; stripes * pairs * PAIR_SUMS];
            for _ in 0..2 {
                for (stripe, part) in totals.chunks_mut(pairs * PAIR_SUMS).enumerate() {
                    add_stripe(isa, &block, stripe, part);
                }
            }
            for (got, want) in totals.iter().zip(&expected) {
                assert_eq!(got.to_bits(), want.to_bits(), "{isa:?}");
            }
        }
    }
}

//! `w · 10^q` rounded to the nearest f64, for any 64-bit `w` and most `q`: the step of the
//! number reader for significands too long for Clinger's exact multiplication (16 to 19
//! digits, as `%.17g`, pandas and `repr` write arbitrary doubles).
//!
//! Eisel and Lemire's method: with `w` shifted so that its top bit is set and `T` the
//! 128-bit significand of `10^q` rounded down ([`POWERS_OF_TEN`]), the top 64 bits of
//! `w · T` hold the 53-bit result, one bit to round with, and 9 or 10 bits below. The table
//! value is low by less than one unit of its last bit, so the true product is at most one
//! unit above the computed one in the word below those 64 bits: only where every bit
//! between the rounding bit and that word is one could the error reach the result. Then a
//! second multiplication by `T`'s low half narrows the error to the word below that, and
//! where it is still undecided (or the product sits exactly half way between two doubles,
//! where the rounding to even depends on bits the table does not have) the answer is
//! `None` and the caller asks the standard parser. Subnormal results, overflow and
//! exponents outside the table are `None` too.
//!
//! The binary exponent of `10^q` is `⌊q · log2 10⌋ + 1`, taken as `(217706 · q) >> 16`
//! (`217706 / 2^16` is `log2 10` to 6 digits, exact for `|q| ≤ 1000` or so, well beyond the
//! table).

use super::powers::{LARGEST_POWER, POWERS_OF_TEN, SMALLEST_POWER};

/// The low nine bits of the product's top word: where all are ones, a carry from below may
/// reach the rounding bit.
const LOW_NINE: u64 = 0x1ff;

/// The f64 nearest to `w · 10^q` (ties to even), with the sign bit set if `negative`, or
/// `None` where this method cannot decide (see the module's text).
///
/// ```text
/// m, e = top 54 bits of (w << lz) · T[q],  exponent = ⌊q·log2 10⌋ + 64 + 1023 − lz − (1 − msb)
/// value = round_half_even(m / 2) · 2^(exponent − 1075)
/// ```
#[inline(always)]
pub(super) fn eisel_lemire(w: u64, q: i32, negative: bool) -> Option<f64> {
    let sign = u64::from(negative) << 63;
    if w == 0 {
        return Some(f64::from_bits(sign));
    }
    if !(SMALLEST_POWER..=LARGEST_POWER).contains(&q) {
        return None;
    }
    let (t_high, t_low) = POWERS_OF_TEN[(q - SMALLEST_POWER) as usize];
    let shift = w.leading_zeros();
    let w = w << shift;
    let product = u128::from(w) * u128::from(t_high);
    let mut high = (product >> 64) as u64;
    let mut low = product as u64;
    // The neglected `w · t_low` adds less than `w` to `low`: it can carry into `high` only
    // where `low + w` overflows, and that matters only where the carry runs up through the
    // low nine bits.
    if high & LOW_NINE == LOW_NINE && low.checked_add(w).is_none() {
        let second = u128::from(w) * u128::from(t_low);
        let (merged, carry) = low.overflowing_add((second >> 64) as u64);
        high += u64::from(carry);
        low = merged;
        // What is left unknown adds less than `2w` below `low`: a carry into `high` stays
        // possible only where `low` is all ones.
        if high & LOW_NINE == LOW_NINE
            && low == u64::MAX
            && (second as u64).checked_add(w).is_none()
        {
            return None;
        }
    }
    // The product's top bit is bit 127 or bit 126; keep 54 bits from it.
    let top = high >> 63;
    let mut mantissa = high >> (top + 9);
    // The biased exponent of the value `mantissa · 2^(…)` once it is 53 bits.
    let mut exponent =
        i64::from((217_706 * q) >> 16) + 64 + 1023 - i64::from(shift) - 1 + i64::from(top as u8);
    // Half way, as far as the product shows (no bits below the rounding bit, the rounding
    // bit set, an even result below it). Where the power is exact (`10^q` for `0 ≤ q ≤ 27`
    // has no low half) so is the product, and the tie goes to the even result; elsewhere the
    // table's missing bits decide: leave it.
    // (Above half way as shown, the true product, which is not below it, is above too.)
    let below_rounding_bit = (1u64 << (9 + top)) - 1;
    if low == 0 && high & below_rounding_bit == 0 && mantissa & 3 == 1 {
        if t_low != 0 {
            return None;
        }
        mantissa &= !1;
    }
    mantissa += mantissa & 1;
    mantissa >>= 1;
    if mantissa >> 53 != 0 {
        mantissa >>= 1;
        exponent += 1;
    }
    // Subnormal (or zero) and infinite results are left to the standard parser.
    if !(1..0x7ff).contains(&exponent) {
        return None;
    }
    let bits = (exponent as u64) << 52 | (mantissa & ((1 << 52) - 1));
    Some(f64::from_bits(bits | sign))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table against the definition, recomputed here with a small big-number product:
    /// `10^q` for `q ≥ 0` from repeated multiplication by ten, truncated to 128 bits.
    #[test]
    fn table_holds_the_truncated_powers_of_ten() {
        // Little-endian 64-bit limbs.
        let mut value: Vec<u64> = vec![1];
        for q in 0..=LARGEST_POWER {
            let bits = 64 * value.len() as u32 - value.last().unwrap().leading_zeros();
            // The top 128 bits of `value`.
            let mut top: u128 = 0;
            for bit in (bits.saturating_sub(128)..bits).rev() {
                let limb = value[(bit / 64) as usize];
                top = top << 1 | u128::from(limb >> (bit % 64) & 1);
            }
            let top = top << 128u32.saturating_sub(bits);
            let (high, low) = POWERS_OF_TEN[(q - SMALLEST_POWER) as usize];
            assert_eq!(top, u128::from(high) << 64 | u128::from(low), "1e{q}");
            let mut carry = 0u128;
            for limb in &mut value {
                let next = u128::from(*limb) * 10 + carry;
                *limb = next as u64;
                carry = next >> 64;
            }
            if carry != 0 {
                value.push(carry as u64);
            }
        }
    }

    #[test]
    fn agrees_with_the_standard_parser_or_declines() {
        let mut lcg = miso_testkit::SplitMix::new(11);
        let mut decided = 0;
        let mut cases = 0;
        for _ in 0..200_000 {
            let w = match lcg.next_u64() % 4 {
                0 => lcg.next_u64(),
                1 => lcg.next_u64() % 100_000_000_000_000_000,
                2 => lcg.next_u64() >> (lcg.next_u64() % 64),
                _ => (1 << 53) + lcg.next_u64() % 3 - 1,
            };
            let q = (lcg.next_u64() % 700) as i32 - 350;
            let negative = lcg.next_u64() & 1 == 1;
            let text = format!("{}{w}e{q}", if negative { "-" } else { "" });
            let standard: f64 = text.parse().unwrap();
            cases += 1;
            if let Some(value) = eisel_lemire(w, q, negative) {
                assert_eq!(value.to_bits(), standard.to_bits(), "{text}");
                decided += 1;
            }
        }
        // Exact ties between two doubles, `odd · 2^s` with a 54-bit odd `odd = 5^q · r`,
        // written as `r · 2^(s−q) · 10^q`: the tie goes to the even neighbour.
        let mut ties = 0;
        for q in 0..=6u32 {
            for k in 0..40u64 {
                let first = (1u64 << 53).div_ceil(5u64.pow(q)) | 1;
                let r = first + 2 * k;
                let odd = r * 5u64.pow(q);
                if odd >> 54 != 0 {
                    continue;
                }
                for s in q..q + 8 {
                    let Some(w) = r.checked_mul(1 << (s - q)) else {
                        continue;
                    };
                    let text = format!("{w}e{q}");
                    let standard: f64 = text.parse().unwrap();
                    let value = eisel_lemire(w, q as i32, false);
                    assert_eq!(value.map(f64::to_bits), Some(standard.to_bits()), "{text}");
                    ties += 1;
                }
            }
        }
        assert!(ties > 1000, "{ties} ties");
        // It decides nearly everything with a normal result.
        assert!(decided > cases / 2, "decided {decided} of {cases}");
    }
}

//! Numbers read with SSE4.1, sixteen bytes at a time, and the most common shape of a
//! full-precision double with AVX2, thirty-two at a time.

use super::eisel_lemire::eisel_lemire;
use super::number::{split_sign, EXACT_POWERS};
use std::arch::x86_64::*;

/// Shuffle controls that right-align the digits of a field: entry `[len − 1][point]` is
/// for a field of `len` bytes (after any sign) with its point at byte `point`
/// (`point = 16`: no point). Output byte `j` of 16 takes the field's digit that belongs
/// there, or zero (`0x80`) below the digits: leading zeros.
static ALIGN: [[[u8; 16]; 17]; 16] = align_table();

const fn align_table() -> [[[u8; 16]; 17]; 16] {
    let mut table = [[[0x80u8; 16]; 17]; 16];
    let mut len = 1;
    while len <= 16 {
        let mut point = 0;
        while point <= 16 {
            // Walk the field from its last byte, filling the output from its last byte.
            let mut source = len;
            let mut out = 16;
            while source > 0 {
                source -= 1;
                if source != point {
                    out -= 1;
                    table[len - 1][point][out] = source as u8;
                }
            }
            point += 1;
        }
        len += 1;
    }
    table
}

/// The number that is exactly `text[start..end]`, for the common shape only: an optional
/// sign, then digits with at most one point among them, at most 16 bytes and at most 15
/// digits after the sign, and 16 readable bytes after the sign; `None` for anything
/// else (which the general scanner then reads, or refuses).
///
/// The bytes are classified in one go (digit, point) into bit masks; a byte shuffle from
/// [`ALIGN`] then drops the point and moves the digits to the top of a 16-byte register
/// (the bytes below are zero: leading zeros), and three multiply-add steps turn 16
/// digits into two 8-digit numbers. With at most 15 digits the significand is below
/// 2^53 and `10^fraction_digits` is exact, so the one division is correctly rounded
/// (Clinger), as the standard parser's result is.
#[target_feature(enable = "sse4.1,popcnt")]
#[inline]
pub(super) fn field(text: &[u8], start: usize, end: usize) -> Option<f64> {
    let (negative, start) = split_sign(text, start)?;
    let len = end.checked_sub(start)?;
    if len == 0 || len > 16 {
        return None;
    }
    let window: &[u8; 16] = text.get(start..start + 16)?.try_into().ok()?;
    // SAFETY: `window` is 16 readable bytes; the load has no alignment requirement.
    let bytes = unsafe { _mm_loadu_si128(window.as_ptr().cast()) };
    let values = _mm_sub_epi8(bytes, _mm_set1_epi8(b'0' as i8));
    let digit_lanes = _mm_cmpeq_epi8(_mm_min_epu8(values, _mm_set1_epi8(9)), values);
    let field = (1u32 << len) - 1;
    let digits = _mm_movemask_epi8(digit_lanes) as u32 & field;
    let points = _mm_movemask_epi8(_mm_cmpeq_epi8(bytes, _mm_set1_epi8(b'.' as i8))) as u32 & field;
    // Digits and one point at most fill the field; 1 to 15 digits.
    let count = digits.count_ones();
    if digits | points != field
        || points & points.wrapping_sub(1) != 0
        || count.wrapping_sub(1) >= 15
    {
        return None;
    }
    // The point's byte, 16 without one.
    let point = (points | 1 << 16).trailing_zeros() as usize;
    let fraction_digits = if points != 0 { len - 1 - point } else { 0 };
    let index = ALIGN[len - 1][point];
    // SAFETY: `index` is 16 readable bytes; the load has no alignment requirement.
    let index = unsafe { _mm_loadu_si128(index.as_ptr().cast()) };
    // SAFETY: the CPU has SSE4.1, this function's feature.
    let significand = unsafe { sixteen_digits(_mm_shuffle_epi8(values, index)) };
    let value = significand as f64 / EXACT_POWERS[fraction_digits];
    Some(if negative { -value } else { value })
}

/// `10^n` for `n ≤ 19`, as integers.
const POWERS: [u64; 20] = {
    let mut table = [1u64; 20];
    let mut n = 1;
    while n < 20 {
        table[n] = table[n - 1] * 10;
        n += 1;
    }
    table
};

/// The number that is exactly `text[start..end]`, for the shape in which full-precision
/// doubles are written (`-0.004965368265851146`, `1.2345678901234567e-05`,
/// `0.00030000000000000003`): an optional sign, digits with at most one point among them
/// (at most 16 before it), at most 19 of them after the leading zeros, then optionally `e`
/// or `E`, an optional sign and 1 to 4 digits; at most 32 bytes after the sign, and at
/// least 64 bytes of `text` before `end`. `None` for anything else (which the general
/// scanner then reads, or refuses).
///
/// The 32 bytes that end at `end` are classified at once (digit, point, exponent
/// letter) into bit masks, the field in their top `len` bits. Each digit run (before
/// and after the point) is then read from the 16 bytes that end where it ends, the
/// bytes before the run masked to zero (leading zeros), and combined three
/// multiply-add steps at a time as [`field`] does; a run of 17 to 32 digits is two
/// such reads. With at most 19 digits after the leading zeros the significand is exact
/// in a `u64`, and
/// [`eisel_lemire`] rounds it as the standard parser does (or declines).
#[target_feature(enable = "sse4.1,popcnt")]
#[inline]
pub(super) fn long_field(text: &[u8], start: usize, end: usize) -> Option<f64> {
    let (negative, start) = split_sign(text, start)?;
    let len = end.checked_sub(start)?;
    if len == 0 || len > 32 || end < 64 || end > text.len() {
        return None;
    }
    let base = end - 32;
    // SAFETY: `base + 32 = end ≤ text.len()`: both 16-byte loads are in bounds; loads
    // have no alignment requirement.
    let (low, high) = unsafe {
        let window = text.as_ptr().add(base);
        (
            _mm_loadu_si128(window.cast()),
            _mm_loadu_si128(window.add(16).cast()),
        )
    };
    let mask_of = |bytes: __m128i, wanted: u8| {
        _mm_movemask_epi8(_mm_cmpeq_epi8(bytes, _mm_set1_epi8(wanted as i8))) as u32
    };
    let digit_mask = |bytes: __m128i| {
        let values = _mm_sub_epi8(bytes, _mm_set1_epi8(b'0' as i8));
        _mm_movemask_epi8(_mm_cmpeq_epi8(
            _mm_min_epu8(values, _mm_set1_epi8(9)),
            values,
        )) as u32
    };
    let lower_case = |bytes: __m128i| _mm_or_si128(bytes, _mm_set1_epi8(0x20));
    let field = u32::MAX << (32 - len);
    let digits = (digit_mask(low) | digit_mask(high) << 16) & field;
    let points = (mask_of(low, b'.') | mask_of(high, b'.') << 16) & field;
    let letters = (mask_of(lower_case(low), b'e') | mask_of(lower_case(high), b'e') << 16) & field;
    // The mantissa's lanes end at the exponent letter, or at the field's end.
    let (mantissa_end, exponent) = if letters == 0 {
        (32, 0)
    } else {
        if letters & letters.wrapping_sub(1) != 0 {
            return None;
        }
        let lane = letters.trailing_zeros() as usize;
        (lane, exponent_at(text, base + lane + 1, end)?)
    };
    let mantissa = field & ((1u64 << mantissa_end) - 1) as u32;
    let mantissa_digits = digits & mantissa;
    let count = mantissa_digits.count_ones() as usize;
    // The digits from the first that is not zero (a time stamp such as
    // `0.00030000000000000003` has 21 digits, 17 of them significant).
    let zeros = mask_of(low, b'0') | mask_of(high, b'0') << 16;
    let first_significant = (mantissa_digits & !zeros).trailing_zeros();
    let significant =
        (mantissa_digits & u32::MAX.checked_shl(first_significant).unwrap_or(0)).count_ones();
    if (digits | points) & mantissa != mantissa
        || points & mantissa & (points & mantissa).wrapping_sub(1) != 0
        || count == 0
        || significant > 19
    {
        return None;
    }
    // The point's lane, the mantissa's end without one.
    let point = (u64::from(points & mantissa) | 1 << mantissa_end).trailing_zeros() as usize;
    let integer_digits = point - (32 - len);
    let fraction_digits = count - integer_digits;
    if integer_digits > 16 {
        return None;
    }
    // Each run read from the 16 bytes that end where it ends; the fraction's digits
    // above its lower 16 from the 16 bytes before those, without a branch on the count
    // (16, 17 and 18 fraction digits are equally common in such files).
    let fraction_end = base + mantissa_end;
    // SAFETY: the CPU has SSE4.1 (this function's feature); both runs end within
    // `text[base..end]` and `base ≥ 32`, so the 16 bytes before each run's end, and the
    // 16 before those, are in `text`.
    let (integer, upper, lower) = unsafe {
        (
            sixteen(text, base + point, integer_digits),
            sixteen(text, fraction_end - 16, fraction_digits.saturating_sub(16)),
            sixteen(text, fraction_end, fraction_digits.min(16)),
        )
    };
    // At most 19 significant digits: with 19 or more fraction digits the integer part is
    // zero, and the fraction's leading digits are zeros.
    let fraction = upper * POWERS[16] + lower;
    let significand = integer * POWERS[fraction_digits.min(19)] + fraction;
    // Always Eisel–Lemire: whether a significand of 16 or 17 digits is above 2^53 (where
    // Clinger's path would not apply) is a coin toss no branch predictor gets right.
    // Where it declines (an exact short decimal can sit on its undecided edge), the
    // general scanner reads the field again.
    eisel_lemire(significand, exponent - fraction_digits as i32, negative)
}

/// The number that is exactly `text[start..end]` in the shape that most full-precision
/// doubles below ten in magnitude take (`1.3493524620271575`, `-0.004965368265851146`): an
/// optional sign, one digit, a point and 1 to 18 digits (19 after a zero), and at least 32
/// bytes of `text` before `end`; `None` for anything else, which [`long_field`] then reads
/// or declines.
///
/// ```text
/// significand = d · 10^f + (the f digits after the point),   value = significand · 10^−f
/// ```
///
/// One 32-byte load ending at `end` holds the fraction's digits in its top `f` lanes: they
/// are checked to be digits, the lanes below are masked to zero, and each 16-byte half is
/// combined by [`sixteen_digits`]. The significand has at most 19 digits, exact in a
/// `u64`; [`eisel_lemire`] rounds it as the standard parser does (or declines). No
/// classification of points, exponent letters and leading zeros, and one load and two
/// halves to convert instead of [`long_field`]'s two loads and three runs.
#[target_feature(enable = "avx2,popcnt")]
#[inline]
pub(super) fn unit_field(text: &[u8], start: usize, end: usize) -> Option<f64> {
    let (negative, start) = split_sign(text, start)?;
    let fraction_digits = end.checked_sub(start + 2)?;
    if fraction_digits.wrapping_sub(1) >= 19 || end < 32 || end > text.len() {
        return None;
    }
    // `start + 2 ≤ end ≤ text.len()`.
    let integer = text[start].wrapping_sub(b'0');
    if integer > 9 || text[start + 1] != b'.' || (fraction_digits == 19 && integer != 0) {
        return None;
    }
    // SAFETY: `32 ≤ end ≤ text.len()`: the load is in bounds, and `fraction_digits ≤ 19`,
    // so `TOP_LANES[fraction_digits..fraction_digits + 32]` is too; loads have no alignment
    // requirement.
    let (bytes, fraction) = unsafe {
        (
            _mm256_loadu_si256(text.as_ptr().add(end - 32).cast()),
            _mm256_loadu_si256(TOP_LANES.as_ptr().add(fraction_digits).cast()),
        )
    };
    let values = _mm256_sub_epi8(bytes, _mm256_set1_epi8(b'0' as i8));
    let digit_lanes = _mm256_cmpeq_epi8(_mm256_min_epu8(values, _mm256_set1_epi8(9)), values);
    // Every lane of the fraction (the top `fraction_digits`, 1 to 19, of 32) a digit.
    if _mm256_testc_si256(digit_lanes, fraction) == 0 {
        return None;
    }
    // SAFETY: the CPU has AVX2, this function's feature. The upper half holds at most 3
    // digits, the lower the last 16.
    let (upper, lower) = unsafe { two_sixteen_digits(_mm256_and_si256(values, fraction)) };
    let significand = u64::from(integer) * POWERS[fraction_digits] + upper * POWERS[16] + lower;
    eisel_lemire(significand, -(fraction_digits as i32), negative)
}

/// 32 zero bytes, then 32 bytes of ones: the 32 bytes from `TOP_LANES[n]` select the top
/// `n` lanes of a 32-byte register.
static TOP_LANES: [u8; 64] = {
    let mut table = [0u8; 64];
    let mut i = 32;
    while i < 64 {
        table[i] = 0xff;
        i += 1;
    }
    table
};

/// The exponent written at `text[start..end]`: an optional sign and 1 to 4 digits.
#[inline(always)]
fn exponent_at(text: &[u8], start: usize, end: usize) -> Option<i32> {
    let digits = text.get(start..end)?;
    let (negative, digits) = match digits {
        [b'-', rest @ ..] => (true, rest),
        [b'+', rest @ ..] => (false, rest),
        _ => (false, digits),
    };
    if digits.is_empty() || digits.len() > 4 {
        return None;
    }
    let mut value = 0i32;
    for &digit in digits {
        let digit = digit.wrapping_sub(b'0');
        if digit > 9 {
            return None;
        }
        value = value * 10 + i32::from(digit);
    }
    Some(if negative { -value } else { value })
}

/// The value of the `count` (at most 16) decimal digits that end just before
/// `text[end]`.
///
/// Always inlined into its callers, which have SSE4.1, rather than compiled for the
/// feature itself: a function of its own was not inlined into the large row parser.
///
/// # Safety
/// The CPU has SSE4.1; `16 ≤ end ≤ text.len()`.
#[inline(always)]
unsafe fn sixteen(text: &[u8], end: usize, count: usize) -> u64 {
    debug_assert!(16 <= end && end <= text.len() && count <= 16);
    // SAFETY: the CPU has SSE4.1, as the caller promises; `text[end − 16..end]` is in
    // bounds (the caller's promise too), and the load has no alignment requirement.
    unsafe {
        let bytes = _mm_loadu_si128(text.as_ptr().add(end - 16).cast());
        let values = _mm_sub_epi8(bytes, _mm_set1_epi8(b'0' as i8));
        // Lanes `16 − count` and above are the run's digits; those below become zeros.
        let lanes = _mm_setr_epi8(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
        let keep = _mm_cmpgt_epi8(lanes, _mm_set1_epi8(15 - count as i8));
        sixteen_digits(_mm_and_si128(values, keep))
    }
}

/// [`sixteen_digits`] of each 16-byte half of `digits` (the first 16 bytes' number, then the
/// last 16 bytes'), both halves combined in the same instructions.
///
/// # Safety
/// The CPU has AVX2 (inlined, as [`sixteen`] is, into callers that have it).
#[inline(always)]
unsafe fn two_sixteen_digits(digits: __m256i) -> (u64, u64) {
    // SAFETY: the CPU has AVX2, as the caller promises.
    unsafe {
        let pairs = _mm256_maddubs_epi16(digits, _mm256_set1_epi16(0x010a));
        let quads = _mm256_madd_epi16(pairs, _mm256_set1_epi32(0x0001_0064));
        let packed = _mm256_packus_epi32(quads, quads);
        let octets = _mm256_madd_epi16(packed, _mm256_set1_epi32(0x0001_2710));
        let low_half = _mm256_castsi256_si128(octets);
        let high_half = _mm256_extracti128_si256::<1>(octets);
        let join = |half: __m128i| {
            let high = _mm_cvtsi128_si32(half) as u32;
            let low = _mm_extract_epi32::<1>(half) as u32;
            u64::from(high) * 100_000_000 + u64::from(low)
        };
        (join(low_half), join(high_half))
    }
}

/// The 16-digit number whose digits (values 0 to 9, the most significant first) are the
/// bytes of `digits`: pairs, then fours, then eights combined by multiply-adds, and the
/// two eights joined.
///
/// # Safety
/// The CPU has SSE4.1 (inlined, as [`sixteen`] is, into callers that have it).
#[inline(always)]
unsafe fn sixteen_digits(digits: __m128i) -> u64 {
    // SAFETY: the CPU has SSSE3 and SSE4.1, as the caller promises.
    unsafe {
        let pairs = _mm_maddubs_epi16(digits, _mm_set1_epi16(0x010a));
        let quads = _mm_madd_epi16(pairs, _mm_set1_epi32(0x0001_0064));
        let packed = _mm_packus_epi32(quads, quads);
        let octets = _mm_madd_epi16(packed, _mm_set1_epi32(0x0001_2710));
        let high = _mm_cvtsi128_si32(octets) as u32;
        let low = _mm_extract_epi32::<1>(octets) as u32;
        u64::from(high) * 100_000_000 + u64::from(low)
    }
}

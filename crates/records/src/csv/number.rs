//! The numbers of the cells, exactly as `str::parse::<f64>` reads them: the common decimal
//! shapes by one scan of their digits (Clinger's fast path, else Eisel–Lemire), anything
//! else by `str::parse` itself.

use super::eisel_lemire::eisel_lemire;

/// A cell without surrounding white space and quotes.
pub(super) fn unquote(field: &[u8]) -> &[u8] {
    let field = field.trim_ascii();
    match field {
        [b'"', inner @ .., b'"'] => inner.trim_ascii(),
        _ => field,
    }
}

/// Powers of ten that are exact in an f64.
pub(super) const EXACT_POWERS: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The common case of a decimal number, exactly as `str::parse::<f64>` would give it, or
/// `None` to let the general parser decide.
pub(super) fn parse_fast(field: &[u8]) -> Option<f64> {
    match scan_number_at(field, 0) {
        Some((value, end)) if end == field.len() => Some(value),
        _ => None,
    }
}

/// A decimal number starting at `bytes[start]` and the index just after it, exactly as
/// `str::parse::<f64>` would read it, or `None` to let the general parser decide.
///
/// With at most 19 significant digits the significand `m` is an exact integer. Clinger's
/// fast path: when `m ≤ 2^53` and the power of ten `10^e` (|e| ≤ 22) is exact too, the one
/// multiplication or division `m·10^e` is correctly rounded, which is what the standard
/// parser returns. Otherwise (16 to 19 digits, as `%.17g` writes arbitrary doubles, or a
/// larger exponent) [`eisel_lemire`] rounds `m·10^e` from a 128-bit power of ten, or
/// declines the rare cases it cannot decide.
#[inline(always)]
pub(super) fn scan_number_at(bytes: &[u8], start: usize) -> Option<(f64, usize)> {
    let (negative, mut i) = split_sign(bytes, start)?;
    // Digits before and after the point, accumulated with wrapping arithmetic: more than 19
    // digits in all are left to the general parser below, so an overflow is never used.
    let mut significand: u64 = 0;
    let integer_start = i;
    i = scan_digits(bytes, i, &mut significand);
    let integer_digits = i - integer_start;
    let mut fraction_digits = 0;
    if bytes.get(i) == Some(&b'.') {
        let fraction_start = i + 1;
        i = scan_digits(bytes, fraction_start, &mut significand);
        fraction_digits = i - fraction_start;
    }
    let digits = integer_digits + fraction_digits;
    // No digits at all, or more than 19 significant ones: the wrapped significand is then
    // not the number's (leading zeros do not count: `0.00012345678901234567`).
    if digits == 0 || (digits > 19 && significant_digits(&bytes[integer_start..i]) > 19) {
        return None;
    }
    let mut exponent = 0i32;
    if matches!(bytes.get(i), Some(b'e' | b'E')) {
        i += 1;
        let negative_exponent = match bytes.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let mut value = 0u64;
        let exponent_start = i;
        i = scan_digits(bytes, i, &mut value);
        if i == exponent_start || i - exponent_start > 4 {
            return None;
        }
        exponent = if negative_exponent {
            -(value as i32)
        } else {
            value as i32
        };
    }
    // Far outside the table of powers (a field of a million leading zeros) is left to the
    // standard parser too.
    let power = i32::try_from(i64::from(exponent) - fraction_digits as i64).ok()?;
    round_decimal(significand, power, negative).map(|value| (value, i))
}

/// `±significand · 10^power` correctly rounded, as `str::parse::<f64>` gives it, or `None`
/// for the rare cases left to the standard parser.
///
/// Clinger's fast path where `significand ≤ 2^53` and `10^|power|` is exact (`|power| ≤
/// 22`): the one multiplication or division of two exact values is correctly rounded.
/// Otherwise [`eisel_lemire`].
#[inline(always)]
fn round_decimal(significand: u64, power: i32, negative: bool) -> Option<f64> {
    if significand > 1 << 53 || !(-22..=22).contains(&power) {
        return eisel_lemire(significand, power, negative);
    }
    let m = significand as f64;
    let value = if power >= 0 {
        m * EXACT_POWERS[power as usize]
    } else {
        m / EXACT_POWERS[(-power) as usize]
    };
    let sign = u64::from(negative) << 63;
    Some(f64::from_bits(value.to_bits() | sign))
}

/// The digits of `number` (digits and at most one point) after its leading zeros.
#[cold]
fn significant_digits(number: &[u8]) -> usize {
    let digits = number.iter().filter(|b| b.is_ascii_digit());
    let leading = digits.clone().take_while(|&&b| b == b'0').count();
    digits.count() - leading
}

/// Whether the number at `bytes[start]` is negative, and where it goes on after its optional
/// `-` or `+`; `None` at the end of `bytes`.
///
/// Without a branch: in measured data the sign is a coin toss, which no branch predictor
/// gets right.
#[inline(always)]
pub(super) fn split_sign(bytes: &[u8], start: usize) -> Option<(bool, usize)> {
    let first = *bytes.get(start)?;
    let negative = first == b'-';
    Some((negative, start + usize::from(negative | (first == b'+'))))
}

/// `10^n` for `n ≤ 8`, as integers.
const DIGIT_SCALES: [u64; 9] = [
    1,
    10,
    100,
    1_000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
];

/// Append the run of decimal digits at `bytes[start..]` to `significand` (wrapping) and
/// return the index after it, eight bytes at a time (see [`digit_run`]): no branch per digit.
#[inline]
fn scan_digits(bytes: &[u8], start: usize, significand: &mut u64) -> usize {
    let mut i = start;
    loop {
        let (value, count) = digit_run(eight_bytes(bytes, i));
        *significand = significand
            .wrapping_mul(DIGIT_SCALES[count])
            .wrapping_add(value);
        i += count;
        if count < 8 {
            return i;
        }
    }
}

/// The eight bytes at `bytes[i..]`, little-endian, padded with zero bytes (not digits) past
/// the end.
#[inline]
pub(super) fn eight_bytes(bytes: &[u8], i: usize) -> u64 {
    match bytes.get(i..i + 8) {
        Some(chunk) => u64::from_le_bytes(chunk.try_into().expect("eight bytes")),
        None => {
            let mut padded = [0u8; 8];
            let rest = bytes.get(i..).unwrap_or_default();
            padded[..rest.len()].copy_from_slice(rest);
            u64::from_le_bytes(padded)
        }
    }
}

/// The leading run of ASCII digits in `word` (eight bytes, first in the lowest byte): its
/// value and its length (0 to 8).
///
/// A byte is a digit exactly when neither `byte − 0x30` (below `'0'`: borrow, top bit set;
/// `≥ 0xb0`: top bit set) nor `byte + 0x46` (`≥ 0x3a`, above `'9'`, up to `0xb9`: top bit
/// set) has its top bit set. A carry or borrow only moves up from a byte that is itself
/// refused, so the lowest refused byte is exactly the first non-digit. The run's digits are
/// shifted to the top bytes (the bytes below become leading zeros) and combined pairwise,
/// 8 × 1 → 4 × 2 → 2 × 4 → 1 × 8, each step multiplying the lower (earlier, more
/// significant) half by 10, 100 or 10⁴.
#[inline]
pub(super) fn digit_run(word: u64) -> (u64, usize) {
    let digits = word.wrapping_sub(0x3030_3030_3030_3030);
    let above_nine = word.wrapping_add(0x4646_4646_4646_4646);
    let refused = (digits | above_nine) & 0x8080_8080_8080_8080;
    let count = (refused.trailing_zeros() / 8) as usize;
    let run = digits.checked_shl(64 - 8 * count as u32).unwrap_or(0);
    let pairs = (run.wrapping_mul(10) + (run >> 8)) & 0x00ff_00ff_00ff_00ff;
    let quads = (pairs.wrapping_mul(100) + (pairs >> 16)) & 0x0000_ffff_0000_ffff;
    let value = (quads.wrapping_mul(10_000) + (quads >> 32)) & 0xffff_ffff;
    (value, count)
}

/// Parse one finite number, or say what is wrong with the cell.
pub(super) fn parse_number(field: &[u8]) -> std::result::Result<f64, String> {
    if let Some(value) = parse_fast(field) {
        return Ok(value);
    }
    if field.is_empty() {
        return Err("empty cell".into());
    }
    let text = std::str::from_utf8(field).map_err(|_| "cell is not valid UTF-8".to_string())?;
    match text.parse::<f64>() {
        Ok(value) if value.is_finite() => Ok(value),
        Ok(_) => Err(format!(
            "value '{text}' is not finite (NaN and Inf are not data)"
        )),
        Err(_) if text.contains(',') => Err(format!(
            "cannot read '{text}' as a number (a decimal comma, where the file's first data line has points)"
        )),
        Err(_) => Err(format!("cannot read '{text}' as a number")),
    }
}

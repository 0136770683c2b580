//! Where the fields end: every delimiter and line end of a stretch, found before its
//! numbers are read.

use super::number::eight_bytes;

/// The positions of every `delimiter` and line end (`\n`) in `text`, in order, and
/// `text.len()` at the end when the text does not end with a line end, into
/// `marks[..count]`; returns `count`.
///
/// 32 bytes at a time with AVX2 where the CPU has it, eight at a time otherwise; the
/// positions of a block's marks are written without a branch per mark. `marks` is a buffer
/// that keeps its length from one call to the next, so that it is not filled with zeros
/// again for every stretch.
pub(super) fn find_marks(text: &[u8], delimiter: u8, marks: &mut Vec<u32>) -> usize {
    #[cfg(target_arch = "x86_64")]
    let wide = has_avx2_bit_ops();
    #[cfg(not(target_arch = "x86_64"))]
    let wide = false;
    find_marks_with(text, delimiter, marks, wide)
}

/// Whether the CPU has AVX2, POPCNT, BMI1, BMI2 and LZCNT (Intel's since Haswell and AMD's
/// since Excavator have all five): the features of the widest paths of the field and row
/// readers.
#[cfg(target_arch = "x86_64")]
pub(super) fn has_avx2_bit_ops() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("popcnt")
        && std::arch::is_x86_feature_detected!("bmi1")
        && std::arch::is_x86_feature_detected!("bmi2")
        && std::arch::is_x86_feature_detected!("lzcnt")
}

/// [`find_marks`], with AVX2 only when `avx2` (then the CPU must have what
/// [`has_avx2_bit_ops`] asks for).
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables, unused_mut))]
pub(super) fn find_marks_with(
    text: &[u8],
    delimiter: u8,
    marks: &mut Vec<u32>,
    avx2: bool,
) -> usize {
    let mut count = 0;
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: `avx2` is only true where the CPU has AVX2, POPCNT, BMI1, BMI2 and LZCNT
        // (see `has_avx2_bit_ops`), the features the function is compiled for.
        done = unsafe { find_marks_avx2(text, delimiter, marks, &mut count) };
    }
    for (index, chunk) in text[done..].chunks(8).enumerate() {
        let word = eight_bytes(chunk, 0);
        let bits = bytes_equal(word, delimiter) | bytes_equal(word, b'\n');
        // Bit 8·i + 7 stands for byte i; a short last chunk is padded with zero bytes,
        // which are neither.
        mark_positions(marks, &mut count, done + 8 * index, bits, 3);
    }
    if text.last().is_some_and(|&b| b != b'\n') {
        if marks.len() == count {
            marks.push(0);
        }
        marks[count] = text.len() as u32;
        count += 1;
    }
    count
}

/// Find the marks of the whole 32-byte blocks of `text` (see [`find_marks`]); returns the
/// bytes done.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt,bmi1,bmi2,lzcnt")]
fn find_marks_avx2(text: &[u8], delimiter: u8, marks: &mut Vec<u32>, count: &mut usize) -> usize {
    use std::arch::x86_64::*;
    let delimiters = _mm256_set1_epi8(delimiter as i8);
    let newlines = _mm256_set1_epi8(b'\n' as i8);
    let blocks = text.len() / 32;
    for (index, block) in text.chunks_exact(32).enumerate() {
        // SAFETY: `block` is 32 readable bytes; the load has no alignment requirement.
        let bytes = unsafe { _mm256_loadu_si256(block.as_ptr().cast()) };
        let hits = _mm256_or_si256(
            _mm256_cmpeq_epi8(bytes, delimiters),
            _mm256_cmpeq_epi8(bytes, newlines),
        );
        let bits = _mm256_movemask_epi8(hits) as u32;
        mark_positions(marks, count, 32 * index, u64::from(bits), 0);
    }
    32 * blocks
}

/// Append `base + (bit index >> shift)` for every set bit of `bits` to `marks[..*count]`.
///
/// `marks` is used as a buffer beyond `count`: the first four positions are written whatever
/// `bits` holds (unused slots are overwritten later), and only a block with more marks than
/// that loops, so the usual block costs no mispredicted branch.
#[inline(always)]
fn mark_positions(marks: &mut Vec<u32>, count: &mut usize, base: usize, bits: u64, shift: u32) {
    if marks.len() < *count + 64 {
        marks.resize(2 * marks.len() + 64, 0);
    }
    let base = base as u32;
    let slots: &mut [u32; 4] = (&mut marks[*count..*count + 4])
        .try_into()
        .expect("four slots");
    let mut rest = bits;
    for slot in slots.iter_mut() {
        *slot = base + (rest.trailing_zeros() >> shift);
        rest &= rest.wrapping_sub(1);
    }
    let mut at = *count + 4;
    while rest != 0 {
        marks[at] = base + (rest.trailing_zeros() >> shift);
        rest &= rest - 1;
        at += 1;
    }
    *count += bits.count_ones() as usize;
}

/// The bytes of `word` equal to `byte`, as their top bits (`0x80` in each such byte).
///
/// Exact for every byte, with no false positives above a match (unlike the shorter
/// `(v − 0x01…) & !v` test): `(v & 0x7f) + 0x7f` sets the top bit of every byte whose low
/// seven bits are not all zero, without a carry into the next byte.
#[inline(always)]
fn bytes_equal(word: u64, byte: u8) -> u64 {
    let v = word ^ u64::from_ne_bytes([byte; 8]);
    let low7 = 0x7f7f_7f7f_7f7f_7f7f;
    !(((v & low7) + low7) | v | low7)
}

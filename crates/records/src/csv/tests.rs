//! Unit tests of the CSV reader's parts.

use super::eisel_lemire::eisel_lemire;
use super::marks::{find_marks, find_marks_with};
use super::number::{digit_run, parse_fast, parse_number, unquote};
use super::read_ahead::READ_AHEAD_BYTES;
use super::rows::{parse_piece_with, StretchParser};
use super::*;

#[test]
fn delimiters_and_comments_parse() {
    assert_eq!(parse_delimiter("tab"), Ok(b'\t'));
    assert_eq!(parse_delimiter("\\t"), Ok(b'\t'));
    assert_eq!(parse_delimiter("\t"), Ok(b'\t'));
    assert_eq!(parse_delimiter(";"), Ok(b';'));
    assert!(parse_delimiter(".").is_err());
    assert_eq!(parse_comment("#"), Ok(b'#'));
    assert!(parse_comment("-").is_err());
    assert!(parse_comment("ab").is_err());
}

#[test]
fn fast_parser_agrees_with_the_standard_one_bit_for_bit() {
    let mut lcg = miso_testkit::Lcg::new(1);
    let mut next = move || lcg.next_u64() >> 11;
    let mut cases: Vec<String> = [
        "0",
        "-0",
        "+1",
        "1.",
        ".5",
        "0.1",
        "1e22",
        "1e23",
        "9007199254740993",
        "1e-22",
        "123456789012345678901",
        "4.9e-324",
        "-1.5E+3",
        "00012.50",
        "1e",
        ".",
        "-",
        "1x",
        "inf",
        "NaN",
        "1e0001",
        "52.4287",
        "0.205110164",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for _ in 0..100_000 {
        let bits = next();
        let value = f64::from_bits(bits << 11 | next() & 0x7ff) % 1e6;
        let digits = (next() % 18) as usize + 1;
        cases.push(format!("{value:.digits$e}"));
        cases.push(format!("{:.*}", (next() % 12) as usize, value));
        cases.push(format!("{}", (next() % 100_000) as f64 / 10_000.0));
    }
    let mut taken = 0;
    #[cfg(target_arch = "x86_64")]
    let sse41 = std::arch::is_x86_feature_detected!("sse4.1")
        && std::arch::is_x86_feature_detected!("popcnt");
    #[cfg(target_arch = "x86_64")]
    let avx2 = sse41 && std::arch::is_x86_feature_detected!("avx2");
    #[cfg(target_arch = "x86_64")]
    let (mut taken_simd, mut taken_long, mut taken_unit) = (0, 0, 0);
    for case in &cases {
        let fast = parse_fast(case.as_bytes());
        let standard = case.parse::<f64>().ok();
        if let Some(fast) = fast {
            assert_eq!(Some(fast.to_bits()), standard.map(f64::to_bits), "{case}");
            taken += 1;
        }
        #[cfg(target_arch = "x86_64")]
        if sse41 {
            // The field followed by a delimiter and other text, as in a file.
            let text = format!("{case},9876543210.5,\n");
            // SAFETY: the CPU has SSE4.1 and POPCNT.
            if let Some(simd) = unsafe { simd::field(text.as_bytes(), 0, case.len()) } {
                assert_eq!(Some(simd.to_bits()), standard.map(f64::to_bits), "{case}");
                taken_simd += 1;
            }
            // After a line of other text, as the long-field reader needs.
            let text = format!("{LONG_FIELD_PREFIX}{case},9876543210.5,\n");
            let start = LONG_FIELD_PREFIX.len();
            // SAFETY: the CPU has SSE4.1 and POPCNT.
            let long = unsafe { simd::long_field(text.as_bytes(), start, start + case.len()) };
            if let Some(long) = long {
                assert_eq!(Some(long.to_bits()), standard.map(f64::to_bits), "{case}");
                taken_long += 1;
            }
            if avx2 {
                // SAFETY: the CPU has AVX2 and POPCNT.
                let unit = unsafe { simd::unit_field(text.as_bytes(), start, start + case.len()) };
                if let Some(unit) = unit {
                    assert_eq!(Some(unit.to_bits()), standard.map(f64::to_bits), "{case}");
                    taken_unit += 1;
                }
            }
        }
    }
    #[cfg(target_arch = "x86_64")]
    if sse41 {
        assert!(
            taken_simd > cases.len() / 3,
            "SSE4.1 path took {taken_simd}"
        );
        assert!(
            taken_long > cases.len() / 2,
            "long-field path took {taken_long}"
        );
    }
    // A fifth of the cases are `d.ddd…` with up to 18 digits after the point.
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        assert!(
            taken_unit > cases.len() / 8,
            "unit-field path took {taken_unit}"
        );
    }
    // The fast path must be the common path, not a parser that declines everything.
    assert!(
        taken > cases.len() / 2,
        "fast path took {taken} of {}",
        cases.len()
    );
    for short in [
        "0.0001",
        "52.4287",
        "-0.205110164",
        "1.25e-7",
        "123456789.5",
    ] {
        assert!(parse_fast(short.as_bytes()).is_some(), "{short}");
    }
}

/// `value` as C's `%.17g` writes it (numpy's `savetxt(fmt="%.17g")`): 17 significant
/// digits, positional for decimal exponents −5 to 16, trailing zeros dropped.
fn percent_17g(value: f64) -> String {
    let scientific = format!("{value:.16e}");
    let (digits, exponent) = scientific.split_once('e').unwrap();
    let exponent: i32 = exponent.parse().unwrap();
    let trim = |text: &str| {
        if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            text.to_string()
        }
    };
    if (-5..17).contains(&exponent) {
        trim(&format!("{value:.*}", (16 - exponent) as usize))
    } else {
        format!(
            "{}e{}{:02}",
            trim(digits),
            if exponent < 0 { '-' } else { '+' },
            exponent.abs()
        )
    }
}

/// Arbitrary doubles (random bit patterns: every exponent, subnormals included) as
/// Rust's `{}` and `{:e}` (shortest round trip, as pandas' `to_csv` and Python's `repr`
/// write them) and as `%.17g` write them: read exactly as `str::parse` reads them, and
/// nearly all of them on the fast path, which a 17-digit significand no longer leaves.
#[test]
fn full_precision_doubles_are_read_exactly_on_the_fast_path() {
    let mut random = miso_testkit::SplitMix::new(17);
    let mut cases = Vec::new();
    let mut others = Vec::new();
    for _ in 0..100_000 {
        let value = f64::from_bits(random.next_u64());
        if !value.is_finite() {
            continue;
        }
        // Data-like magnitudes too: most measured values lie within 1e-6..1e6.
        let scaled = (random.uniform() - 0.5) * 10f64.powi((random.next_u64() % 13) as i32 - 6);
        for v in [value, scaled] {
            cases.push(format!("{v:e}"));
            cases.push(percent_17g(v));
        }
        cases.push(format!("{scaled}"));
        // Positional, every digit written out (`1e300` as 301 digits): exact, though
        // more than 19 significant digits leave the fast path.
        others.push(format!("{value}"));
    }
    let edges = [
        "9007199254740991",
        "9007199254740992",
        "9007199254740993",
        "9007199254740994",
        "9007199254740995",
        "18446744073709551615",
        "18446744073709551616",
        "9999999999999999999",
        "99999999999999999999",
        "12345678901234567890",
        "0.00012345678901234567",
        "-0.000000000000000000012345678901234567",
        "2.2250738585072011e-308",
        "2.2250738585072014e-308",
        "4.9406564584124654e-324",
        "2.4703282292062327e-324",
        "1.7976931348623157e308",
        "1.7976931348623159e308",
        "1e308",
        "1e-308",
        "1e-400",
        "1e400",
        "-0",
        "-0.0",
        "-0e9999",
        "0e-9999",
        "1e9999",
        "9.109383701528e-31",
        "0.30000000000000004",
        "123456789012345678e-10",
        "7.2057594037927933e16",
        "1.00000000000000011102230246251565404236316680908203125",
        "1.0000000000000001110223024625156540423631668090820312",
        "1.00000000000000011102230246251565404236316680908203124",
        "2.0000000000000004440892098500626161694526672363281250",
    ];
    cases.extend(edges.iter().map(|s| s.to_string()));
    let mut taken = 0;
    for (index, case) in cases.iter().chain(&others).enumerate() {
        let standard = case.parse::<f64>().ok().filter(|v| v.is_finite());
        if let Some(fast) = parse_fast(case.as_bytes()) {
            assert_eq!(Some(fast.to_bits()), standard.map(f64::to_bits), "{case}");
            taken += usize::from(index < cases.len());
        }
        // What the reader as a whole returns, whichever path reads it.
        let read = parse_number(case.as_bytes()).ok();
        assert_eq!(read.map(f64::to_bits), standard.map(f64::to_bits), "{case}");
    }
    assert!(
        taken as f64 > 0.99 * cases.len() as f64,
        "fast path took {taken} of {}",
        cases.len()
    );
    for edge in ["9007199254740993", "0.30000000000000004", "-0", "1e308"] {
        assert!(parse_fast(edge.as_bytes()).is_some(), "{edge}");
    }
}

/// Every field of the fuzz corpus's CSV files, read by the fast path, is what
/// `str::parse` reads.
#[test]
fn fuzz_corpus_fields_read_as_the_standard_parser_reads_them() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/csv");
    let Ok(entries) = std::fs::read_dir(&corpus) else {
        return;
    };
    let mut fields = 0;
    for entry in entries {
        let bytes = std::fs::read(entry.unwrap().path()).unwrap();
        for field in bytes[1.min(bytes.len())..]
            .split(|&b| matches!(b, b',' | b';' | b'\t' | b'\n' | b'\r' | b' '))
        {
            let standard = std::str::from_utf8(field)
                .ok()
                .and_then(|text| text.parse::<f64>().ok())
                .filter(|v| v.is_finite());
            if let Some(fast) = parse_fast(field) {
                assert_eq!(
                    Some(fast.to_bits()),
                    standard.map(f64::to_bits),
                    "{field:?}"
                );
                fields += 1;
            }
        }
    }
    assert!(fields > 0, "no numbers in {}", corpus.display());
}

/// Every shape the SSE4.1 reader takes (sign, 1 to 16 bytes, the point anywhere or
/// nowhere) is read, and read as `str::parse` reads it; longer fields are declined.
#[cfg(target_arch = "x86_64")]
#[test]
fn sse41_fields_of_every_length_and_point_position() {
    if !(std::arch::is_x86_feature_detected!("sse4.1")
        && std::arch::is_x86_feature_detected!("popcnt"))
    {
        return;
    }
    for sign in ["", "-", "+"] {
        for len in 1..=17usize {
            for point in (0..len).map(Some).chain([None]) {
                for seed in 0..7u32 {
                    let body: String = (0..len)
                        .map(|i| match point {
                            Some(p) if p == i => '.',
                            _ => char::from(b'0' + ((i as u32 * 7 + seed * 3) % 10) as u8),
                        })
                        .collect();
                    let case = format!("{sign}{body}");
                    let text = format!("{case},98765432109876543,\n");
                    let digits = len - usize::from(point.is_some());
                    // SAFETY: the CPU has SSE4.1 and POPCNT.
                    let got = unsafe { simd::field(text.as_bytes(), 0, case.len()) };
                    let standard = case.parse::<f64>().ok();
                    if len <= 16 && (1..=15).contains(&digits) {
                        assert_eq!(got.map(f64::to_bits), standard.map(f64::to_bits), "{case}");
                    } else {
                        assert_eq!(got, None, "{case}");
                    }
                }
            }
        }
    }
}

/// What comes before a field in the long-field reader's tests: 64 bytes of other rows.
#[cfg(target_arch = "x86_64")]
const LONG_FIELD_PREFIX: &str =
    "0.25,1e3,-7\n0.25,1e3,-7\n0.25,1e3,-7\n0.25,1e3,-7\n0.25,1e3,-7\n0.2\n";

/// Whether the digits of `body` (digits and at most one point) fit the long-field reader:
/// 1 to 19 digits after the leading zeros, however many those are.
#[cfg(target_arch = "x86_64")]
fn long_field_takes(body: &str) -> bool {
    let digits = body.chars().filter(char::is_ascii_digit);
    let significant = digits.clone().skip_while(|&c| c == '0').count();
    digits.count() >= 1 && significant <= 19
}

/// Every shape the long-field reader takes (sign, 1 to 19 digits after any leading zeros,
/// the point anywhere or nowhere, with and without an exponent, up to 32 bytes) is read,
/// and read as `str::parse` reads it; anything else is declined.
#[cfg(target_arch = "x86_64")]
#[test]
fn sse41_long_fields_of_every_shape() {
    if !(std::arch::is_x86_feature_detected!("sse4.1")
        && std::arch::is_x86_feature_detected!("popcnt"))
    {
        return;
    }
    assert_eq!(LONG_FIELD_PREFIX.len(), 64);
    let mut read = 0;
    for sign in ["", "-", "+"] {
        for len in 1..=34usize {
            for point in (0..len).map(Some).chain([None]) {
                for exponent in ["", "e-05", "E+17", "e3", "e-100", "e+0200"] {
                    for seed in 0..3u32 {
                        let body: String = (0..len)
                            .map(|i| match point {
                                Some(p) if p == i => '.',
                                _ => char::from(b'0' + ((i as u32 * 7 + seed * 3 + 1) % 10) as u8),
                            })
                            .collect();
                        let case = format!("{sign}{body}{exponent}");
                        let text = format!("{LONG_FIELD_PREFIX}{case},98765432109876543,\n");
                        let start = LONG_FIELD_PREFIX.len();
                        // SAFETY: the CPU has SSE4.1 and POPCNT.
                        let got =
                            unsafe { simd::long_field(text.as_bytes(), start, start + case.len()) };
                        let standard = case.parse::<f64>().ok();
                        let bytes = len + exponent.len();
                        let integer_digits = point.unwrap_or(len);
                        if bytes <= 32 && long_field_takes(&body) && integer_digits <= 16 {
                            // The decimal taken apart here, and rounded by the
                            // method the reader uses, which declines the products it
                            // cannot decide (tested against `str::parse` on its own).
                            let mantissa: String = body
                                .chars()
                                .filter(char::is_ascii_digit)
                                .skip_while(|&c| c == '0')
                                .collect();
                            let mantissa = if mantissa.is_empty() {
                                "0".into()
                            } else {
                                mantissa
                            };
                            let fraction = point.map_or(0, |p| len - 1 - p) as i32;
                            let power = exponent
                                .get(1..)
                                .map_or(0, |e| e.parse::<i32>().expect("the test's exponents"));
                            let rounded = eisel_lemire(
                                mantissa.parse().expect("at most 19 digits"),
                                power - fraction,
                                sign == "-",
                            );
                            assert_eq!(got.map(f64::to_bits), rounded.map(f64::to_bits), "{case}");
                            if let Some(got) = got {
                                assert_eq!(Some(got.to_bits()), standard.map(f64::to_bits));
                                read += 1;
                            }
                        } else {
                            assert_eq!(got, None, "{case}");
                        }
                    }
                }
            }
        }
    }
    assert!(read > 10_000, "{read} shapes read");
    // Leading zeros, as in the time stamps of a sampled record (`0.00030000000000000003`):
    // read when at most 19 digits follow them, whatever the field's digit count.
    let (mut leading, mut in_shape) = (0, 0);
    for sign in ["", "-"] {
        for zeros in 0..=30usize {
            for significant in 1..=21usize {
                for exponent in ["", "e-05"] {
                    let digits: String = (0..significant)
                        .map(|i| char::from(b'1' + (i * 7 % 9) as u8))
                        .collect();
                    let body = format!("0.{}{digits}", "0".repeat(zeros));
                    let case = format!("{sign}{body}{exponent}");
                    let text = format!("{LONG_FIELD_PREFIX}{case},7,\n");
                    let start = LONG_FIELD_PREFIX.len();
                    // SAFETY: the CPU has SSE4.1 and POPCNT.
                    let got =
                        unsafe { simd::long_field(text.as_bytes(), start, start + case.len()) };
                    let standard = case.parse::<f64>().expect("a number");
                    if body.len() + exponent.len() > 32 || significant > 19 {
                        assert_eq!(got, None, "{case}");
                    } else {
                        in_shape += 1;
                        if let Some(got) = got {
                            assert_eq!(got.to_bits(), standard.to_bits(), "{case}");
                            leading += 1;
                        }
                    }
                }
            }
        }
    }
    // Eisel–Lemire declines only the rare undecided products.
    assert!(
        leading * 100 >= in_shape * 99 && in_shape > 500,
        "{leading} of {in_shape} fields with leading zeros read"
    );
    // Not numbers, or not in the reader's shape: declined, whatever `str::parse` says.
    for case in [
        ".",
        "-",
        "1.2.3",
        "1e5e5",
        "1-2",
        "1e",
        "e5",
        "1e+",
        "1e12345",
        "--1",
        "1,5",
        "0.12345678901234567890",
        "1 .5",
        "1e5.0",
    ] {
        let text = format!("{LONG_FIELD_PREFIX}{case}\n");
        let start = LONG_FIELD_PREFIX.len();
        // SAFETY: the CPU has SSE4.1 and POPCNT.
        let got = unsafe { simd::long_field(text.as_bytes(), start, start + case.len()) };
        assert_eq!(got, None, "{case}");
    }
    // Too close to the start of the text for the loads before the field.
    let case = "0.33231932078346726";
    // SAFETY: the CPU has SSE4.1 and POPCNT.
    let got = unsafe { simd::long_field(case.as_bytes(), 0, case.len()) };
    assert_eq!(got, None);
}

/// Every field of the AVX2 unit-field reader's shape (sign, one digit, a point, 1 to 18
/// digits, or 19 after a zero) is read as `str::parse` reads it, or declined where
/// Eisel–Lemire cannot decide; every field out of it is declined: other digit counts,
/// a second point, an exponent, any other byte in any place, too near the text's start.
#[cfg(target_arch = "x86_64")]
#[test]
fn avx2_unit_fields_of_every_shape() {
    if !(std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("popcnt"))
    {
        return;
    }
    let read = |case: &str| {
        let text = format!("{LONG_FIELD_PREFIX}{case},98765432109876543,\n");
        let start = LONG_FIELD_PREFIX.len();
        // SAFETY: the CPU has AVX2 and POPCNT.
        unsafe { simd::unit_field(text.as_bytes(), start, start + case.len()) }
    };
    let (mut read_count, mut in_shape) = (0, 0);
    for sign in ["", "-", "+"] {
        for integer in 0..=9u32 {
            for fraction_digits in 0..=22usize {
                for seed in 0..4u32 {
                    let fraction: String = (0..fraction_digits)
                        .map(|i| {
                            let digit = match seed {
                                0 => 9,
                                1 => 0,
                                _ => (i as u32 * 7 + seed * 3 + integer) % 10,
                            };
                            char::from(b'0' + digit as u8)
                        })
                        .collect();
                    let case = format!("{sign}{integer}.{fraction}");
                    let got = read(&case);
                    let fits = (1..=18).contains(&fraction_digits)
                        || (fraction_digits == 19 && integer == 0);
                    if !fits {
                        assert_eq!(got, None, "{case}");
                        continue;
                    }
                    // Digits as a float formatter writes them (a run of zeros or nines,
                    // or one digit, is an exact short decimal such as `6.5`, which
                    // Eisel–Lemire may leave undecided: the short-field reader takes
                    // those in a file).
                    let mixed = seed >= 2 && fraction_digits >= 2;
                    in_shape += usize::from(mixed);
                    let significand: u64 = format!("{integer}{fraction}").parse().unwrap();
                    let rounded = eisel_lemire(significand, -(fraction_digits as i32), sign == "-");
                    assert_eq!(got.map(f64::to_bits), rounded.map(f64::to_bits), "{case}");
                    if let Some(got) = got {
                        let standard: f64 = case.parse().unwrap();
                        assert_eq!(got.to_bits(), standard.to_bits(), "{case}");
                        read_count += usize::from(mixed);
                    }
                    // Any byte of the field but the sign replaced by one that is not a
                    // digit (a second point, an exponent letter, a space, a quote, a
                    // delimiter) takes the field out of the shape.
                    let body = case.len() - sign.len();
                    for place in 0..body {
                        for other in [b'.', b'e', b' ', b'"', b';', b'/', b':'] {
                            let mut bytes = case.clone().into_bytes();
                            let at = sign.len() + place;
                            if bytes[at] == other {
                                continue;
                            }
                            bytes[at] = other;
                            let changed = String::from_utf8(bytes).unwrap();
                            assert_eq!(read(&changed), None, "{changed}");
                        }
                    }
                }
            }
        }
    }
    assert!(
        read_count * 100 >= in_shape * 99 && in_shape > 500,
        "{read_count} of {in_shape} read"
    );
    for case in [
        "",
        "-",
        "1",
        "12.5",
        "1.5e-7",
        "-1.2345678901234567e-05",
        "--1.5",
        ".5",
    ] {
        assert_eq!(read(case), None, "{case}");
    }
    // Too close to the start of the text for the 32-byte load.
    let case = "0.3323193207834672";
    // SAFETY: the CPU has AVX2 and POPCNT.
    let got = unsafe { simd::unit_field(case.as_bytes(), 0, case.len()) };
    assert_eq!(got, None);
}

#[test]
fn digit_runs_of_every_length_and_any_stop_byte() {
    for count in 0..=8 {
        for stop in [b',', b'.', b'e', b'\n', b'/', b':', 0u8, 0xff] {
            let mut bytes = [stop; 8];
            let mut expected = 0u64;
            for (i, byte) in bytes.iter_mut().take(count).enumerate() {
                let digit = (i * 7 + count) % 10;
                *byte = b'0' + digit as u8;
                expected = expected * 10 + digit as u64;
            }
            let run = digit_run(u64::from_le_bytes(bytes));
            assert_eq!(run, (expected, count), "{count} digits then {stop:#x}");
        }
    }
}

/// Marks found in blocks agree with a byte-by-byte search, for every length around the
/// block sizes, with blocks full of marks, and with and without a final line end.
#[test]
fn marks_are_every_delimiter_and_line_end() {
    let mut lcg = miso_testkit::Lcg::new(5);
    let mut marks = Vec::new();
    for len in (0..100).chain([255, 256, 257, 1000]) {
        for density in [3u64, 16] {
            let text: Vec<u8> = (0..len)
                .map(|_| {
                    let state = lcg.next_u64();
                    match (state >> 33) % density {
                        0 => b',',
                        1 => b'\n',
                        2 => b';',
                        _ => b'0' + ((state >> 40) % 10) as u8,
                    }
                })
                .collect();
            let mut expected: Vec<u32> = (0..len as u32)
                .filter(|&i| matches!(text[i as usize], b',' | b'\n'))
                .collect();
            if text.last().is_some_and(|&b| b != b'\n') {
                expected.push(len as u32);
            }
            // The buffer is used again, as a stream does, at every length.
            let count = find_marks(&text, b',', &mut marks);
            assert_eq!(marks[..count], expected, "length {len}, density {density}");
            let count = find_marks_with(&text, b',', &mut marks, false);
            assert_eq!(
                marks[..count],
                expected,
                "eight bytes at a time, length {len}"
            );
        }
    }
}

/// The stretch parser against a plain reference (split lines, split fields, the general
/// number parser) on text that mixes fast rows with every kind of row the fast path
/// refuses: a comment holding delimiters, quotes, blank lines, CRLF, spaces, exponents,
/// long numbers; with and without a final line end.
#[test]
fn stretches_parse_like_a_plain_line_by_line_reader() {
    let lines = [
        "0.5,-12345678901,3e2",
        "# a comment, with delimiters,,",
        "\"1.5\",2,3",
        "",
        "1.25,2,3\r",
        " 4 ,5, 6",
        "-0.000123456789,1234567890123456789,+7.",
        "\r",
        ".5,0,-0",
        "1.5e-7,2E+3,123456789012.345",
        "0.33231932078346726,-1.3394327521524954,-0.004965368265851146",
        "1.2105524836393655,-0.0012345678901234567,9.999999999999998",
        "0.3540396841506309,1.3493524620271575e-05,-0.28397617240829426\r",
    ];
    let layout = Layout {
        columns: 3,
        delimiter: b',',
        comment: Some(b'#'),
        index_column: false,
        trailing_delimiter: false,
    };
    let mut expected: Vec<Vec<u64>> = vec![Vec::new(); 3];
    let mut expected_lines = Vec::new();
    for (number, line) in lines.iter().enumerate() {
        let row = line.strip_suffix('\r').unwrap_or(line);
        if row.is_empty() || row.starts_with('#') {
            continue;
        }
        for (column, field) in expected.iter_mut().zip(row.split(',')) {
            column.push(parse_number(unquote(field.as_bytes())).unwrap().to_bits());
        }
        expected_lines.push(number as u64);
    }
    let mut piece = Piece::default();
    // The plain path, the SSE4.1 path where the CPU has it, and whatever `parse_piece`
    // picks on this CPU (AVX2 where it has that).
    let mut parsers: Vec<StretchParser> =
        vec![parse_piece_with::<{ super::rows::PORTABLE }>, parse_piece];
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("sse4.1")
        && std::arch::is_x86_feature_detected!("popcnt")
    {
        fn sse41(
            text: &[u8],
            layout: Layout,
            piece: &mut Piece,
        ) -> std::result::Result<(), (u64, RowError)> {
            // SAFETY: only chosen where the CPU has SSE4.1 and POPCNT.
            unsafe { super::rows::parse_piece_sse41(text, layout, piece) }
        }
        parsers.push(sse41);
    }
    for (final_line_end, parse) in [true, false]
        .into_iter()
        .flat_map(|end| parsers.iter().map(move |&p| (end, p)))
    {
        let mut text = lines.join("\n");
        if final_line_end {
            text.push('\n');
        }
        parse(text.as_bytes(), layout, &mut piece)
            .map_err(|(line, _)| line)
            .unwrap();
        for (c, column) in piece.columns.iter().enumerate() {
            let got: Vec<u64> = column.iter().map(|v| v.to_bits()).collect();
            assert_eq!(got, expected[c], "column {c}");
        }
        assert_eq!(piece.lines, expected_lines);
        assert_eq!(piece.newlines, lines.len() as u64);
    }
    // A ragged row after fast ones is reported at its own line.
    let text = b"1,2,3\n4,5,6\n7,8\n9,10,11\n";
    match parse_piece(text, layout, &mut piece) {
        Err((2, RowError::Ragged { fields: 2 })) => {}
        Err((line, _)) => panic!("error at line {line}"),
        Ok(()) => panic!("a ragged row was accepted"),
    }
}

/// A reader that hands out its text in reads of varying, mostly small, sizes.
struct Trickle {
    text: Vec<u8>,
    at: usize,
    read: usize,
}

impl Read for Trickle {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        self.read += 1;
        let size = [1, 7, 4096, 65_536, 300_000][self.read % 5];
        let n = size.min(out.len()).min(self.text.len() - self.at);
        out[..n].copy_from_slice(&self.text[self.at..self.at + n]);
        self.at += n;
        Ok(n)
    }
}

/// Every row and its file line, batch by batch through [`CsvStream`], or the error.
fn stream_rows(text: &[u8]) -> Result<(Vec<Vec<u64>>, Vec<u64>)> {
    let reader = Trickle {
        text: text.to_vec(),
        at: 0,
        read: 0,
    };
    let source = Source::new(Path::new("chunks.csv"));
    let stream = CsvStream::from_reader_with(source, Box::new(reader), CsvOptions::default())?;
    all_rows(stream)
}

/// Every row of `stream` (as bits) and its file line, batch by batch, or the error.
fn all_rows(mut stream: CsvStream) -> Result<(Vec<Vec<u64>>, Vec<u64>)> {
    let mut columns: Vec<Vec<u64>> = vec![Vec::new(); stream.names().len()];
    let mut lines = Vec::new();
    while let Some(pieces) = stream.next_batch()? {
        for piece in pieces {
            for (column, part) in columns.iter_mut().zip(&piece.columns) {
                column.extend(part.iter().map(|v| v.to_bits()));
            }
            lines.extend_from_slice(&piece.lines);
        }
    }
    Ok((columns, lines))
}

#[test]
fn read_ahead_chunks_cut_at_line_ends_lose_and_repeat_nothing() {
    // About 3.4 MB of rows of varying length, so that reads and chunks end anywhere in a
    // line, and one row longer than a chunk (1.2 MB of leading zeros).
    let mut text = String::from("t,a,b\n");
    let mut expected: Vec<Vec<u64>> = vec![Vec::new(); 3];
    let mut expected_lines = Vec::new();
    for n in 0..120_000u64 {
        let row = if n == 70_000 {
            format!("{n},{}1.5,-2", "0".repeat(1_200_000))
        } else {
            format!("{n},{},{}", (n as f64 * 0.37).sin(), n % 1000)
        };
        for (column, field) in expected.iter_mut().zip(row.split(',')) {
            column.push(field.parse::<f64>().unwrap().to_bits());
        }
        // The header is line 1.
        expected_lines.push(n + 2);
        text.push_str(&row);
        text.push('\n');
    }
    assert!(text.len() > 4 * READ_AHEAD_BYTES);
    let (columns, lines) = stream_rows(text.as_bytes()).unwrap();
    assert_eq!(lines, expected_lines);
    assert!(columns == expected, "values differ");
    // Without a final line end, the last row is still read.
    text.pop();
    let (columns, lines) = stream_rows(text.as_bytes()).unwrap();
    assert_eq!(lines, expected_lines);
    assert!(
        columns == expected,
        "values differ without a final line end"
    );
    // A bad cell far past the first chunks is reported at its own line and column.
    let bad_line = 100_002;
    let mut rows: Vec<&str> = text.split('\n').collect();
    let broken = rows[bad_line - 1].replacen(',', ",x", 1);
    rows[bad_line - 1] = &broken;
    let message = format!("{:#}", stream_rows(rows.join("\n").as_bytes()).unwrap_err());
    assert!(
        message.starts_with(&format!("chunks.csv:{bad_line}:2 (column 'a')")),
        "{message}"
    );
}

/// The rows of `text` written to a file and read through a memory mapping, or the error
/// (its message with the file's name only).
fn mapped_rows(text: &[u8], options: CsvOptions) -> Result<(Vec<Vec<u64>>, Vec<u64>)> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("chunks.csv");
    std::fs::write(&path, text).unwrap();
    let options = CsvOptions {
        memory_map: true,
        ..options
    };
    let stream = CsvStream::open_with(&path, options)?;
    assert!(matches!(stream.reader, Input::Mapped(_)), "not mapped");
    all_rows(stream)
}

#[test]
fn a_mapped_file_reads_as_the_same_file_read_in_chunks() {
    // About 12 MB (above `MAP_BYTES`) of rows of varying length, with one row longer than a
    // batch, so that batches end anywhere; the header's text runs into the rows.
    let mut text = String::from("t,a,b\n");
    for n in 0..400_000u64 {
        if n == 300_000 {
            text.push_str(&format!("{n},{}1.5,-2\n", "0".repeat(1_200_000)));
        } else {
            text.push_str(&format!(
                "{n},{},{}\n",
                (n as f64 * 0.37 + 0.5).sin(),
                n % 1000
            ));
        }
    }
    assert!(text.len() as u64 > MAP_BYTES);
    let (columns, lines) = stream_rows(text.as_bytes()).unwrap();
    assert_eq!(lines.len(), 400_000);
    let mapped = mapped_rows(text.as_bytes(), CsvOptions::default()).unwrap();
    assert_eq!(mapped.1, lines);
    assert!(mapped.0 == columns, "values differ");
    // Without a final line end, the last row is still read.
    text.pop();
    let mapped = mapped_rows(text.as_bytes(), CsvOptions::default()).unwrap();
    assert_eq!(mapped.1, lines);
    assert!(
        mapped.0 == columns,
        "values differ without a final line end"
    );
    // A bad cell far into the mapping is reported at its own line and column.
    let bad_line = 350_002;
    let mut rows: Vec<&str> = text.split('\n').collect();
    let broken = rows[bad_line - 1].replacen(',', ",x", 1);
    rows[bad_line - 1] = &broken;
    let error = mapped_rows(rows.join("\n").as_bytes(), CsvOptions::default()).unwrap_err();
    let message = format!("{error:#}");
    let at = format!("chunks.csv:{bad_line}:2 (column 'a')");
    assert!(message.contains(&at), "{message}");
    // A file with decimal commas (rewritten as points, so not parsed where it lies) reads as
    // the same numbers with points.
    let commas = text.replace(',', ";").replace('.', ",");
    let mapped = mapped_rows(commas.as_bytes(), CsvOptions::default()).unwrap();
    assert_eq!(mapped.1, lines);
    assert!(mapped.0 == columns, "values differ with decimal commas");
}

#[test]
fn a_small_file_is_read_not_mapped() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("small.csv");
    std::fs::write(&path, "t,a\n0,1\n1,2\n").unwrap();
    let options = CsvOptions {
        memory_map: true,
        ..CsvOptions::default()
    };
    let stream = CsvStream::open_with(&path, options).unwrap();
    assert!(matches!(stream.reader, Input::ReadAhead(_)));
    let (columns, lines) = all_rows(stream).unwrap();
    assert_eq!(lines, [2, 3]);
    assert_eq!(columns[1], [1.0f64.to_bits(), 2.0f64.to_bits()]);
}

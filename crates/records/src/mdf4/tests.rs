//! Unit tests of the MDF 4 reader's parts.

use super::*;

#[test]
fn start_time_forms() {
    let ns = 1_715_938_215_000_000_000; // 2024-05-17T09:30:15Z
    assert_eq!(format_start_time(ns, 0, 0), "2024-05-17T09:30:15Z");
    assert_eq!(format_start_time(ns, 2, 0), "2024-05-17T09:30:15Z");
    assert_eq!(format_start_time(ns, 2, 120), "2024-05-17T11:30:15+02:00");
    assert_eq!(
        format_start_time(ns + 250_000_000, 1, 0),
        "2024-05-17T09:30:15.25 (local time)"
    );
}

#[test]
fn md_text_and_properties() {
    let xml = "<HDcomment>\n<TX>a &lt;b&gt; &amp; c&#x21;</TX>\n<common_properties>\n\
               <e name=\"author\">rig</e><e name=\"empty\"/><e type=\"x\" name='project'>miso</e>\n\
               </common_properties></HDcomment>";
    assert_eq!(md_text(xml), "a <b> & c!");
    assert_eq!(
        xml_properties(xml),
        vec![
            ("author".to_string(), "rig".to_string()),
            ("project".to_string(), "miso".to_string())
        ]
    );
    assert_eq!(md_text("<CNunit><TX/></CNunit>"), "");
    assert_eq!(md_text("plain"), "plain");
    assert_eq!(xml_element("<TXT>no</TXT><TX>yes</TX>", "TX"), Some("yes"));
    assert_eq!(xml_unescape("a & b &bogus; &#65;"), "a & b &bogus; A");
}

#[test]
fn bit_packed_and_big_endian_integers() {
    // 12-bit unsigned at bit 4 of byte 1: bytes [.., 0xB0, 0x5A] hold 0x5AB.
    let l = Layout::new(0, 4, 1, 12, 0).unwrap();
    assert_eq!(l.decode(&[0xFF, 0xB0, 0x5A]), f64::from(0x5AB));
    // Signed 12-bit 0xFFF is -1.
    let s = Layout::new(2, 4, 1, 12, 0).unwrap();
    assert_eq!(s.decode(&[0x00, 0xF0, 0xFF]), -1.0);
    // Big-endian i16 after a 1-byte record ID.
    let b = Layout::new(3, 0, 0, 16, 1).unwrap();
    assert_eq!(b.decode(&[7, 0xFF, 0xFE]), -2.0);
    assert_eq!(b.type_name(true), "i16 BE (scaled)");
    // f32 big-endian.
    let f = Layout::new(5, 0, 0, 32, 0).unwrap();
    assert_eq!(f.decode(&1.5f32.to_be_bytes()), 1.5);
    // u64 full width.
    let u = Layout::new(0, 0, 0, 64, 0).unwrap();
    assert_eq!(u.decode(&u64::MAX.to_le_bytes()), u64::MAX as f64);
    assert!(Layout::new(1, 3, 0, 5, 0).is_err());
    assert!(Layout::new(4, 0, 0, 16, 0).is_err());
    assert!(Layout::new(7, 0, 0, 8, 0).is_err());
}

#[test]
fn transposition_is_undone_with_the_remainder_as_is() {
    // Three rows of 2 bytes (ab, cd, ef) then a remainder byte z.
    let z = [b'a', b'c', b'e', b'b', b'd', b'f', b'z'];
    let mut out = vec![b'#'];
    untranspose(&z, 2, &mut out);
    assert_eq!(out, b"#abcdefz");
}

#[test]
fn rates_lose_only_rounding_noise() {
    assert_eq!(significant(999.9999999999999, RATE_DIGITS), 1000.0);
    assert_eq!(significant(500.00000000000006, RATE_DIGITS), 500.0);
    assert_eq!(significant(1000.0000001, RATE_DIGITS), 1000.0000001);
    assert_eq!(short(0.0014999999999999458), 0.0015);
    assert_eq!(significant(0.0, 3), 0.0);
}

#[test]
fn conversions() {
    let lin = Conversion::Linear {
        offset: -3.5,
        factor: 0.125,
    };
    assert_eq!(lin.apply(8.0), -2.5);
    let rat = Conversion::Rational([1.0, 0.0, 0.0, 0.0, 0.0, 2.0]);
    assert_eq!(rat.apply(3.0), 4.5);
    let ranges = |float_raw| Conversion::Ranges {
        lower: vec![0.0, 10.0],
        upper: vec![10.0, 20.0],
        values: vec![1.0, 2.0],
        default: -1.0,
        float_raw,
    };
    // Integer raw values include the upper bound (the first range wins), floats do not.
    assert_eq!(ranges(false).apply(10.0), 1.0);
    assert_eq!(ranges(true).apply(10.0), 2.0);
    assert_eq!(ranges(true).apply(20.0), -1.0);
    assert_eq!(ranges(false).apply(20.0), 2.0);
    assert_eq!(ranges(false).apply(-0.5), -1.0);
    let keys = vec![0.0, 10.0, 20.0];
    let values = vec![0.0, 100.0, 50.0];
    let table = Conversion::Interpolated {
        keys: keys.clone(),
        values: values.clone(),
    };
    assert_eq!(table.apply(2.5), 25.0);
    assert_eq!(table.apply(15.0), 75.0);
    assert_eq!(table.apply(-3.0), 0.0);
    assert_eq!(table.apply(30.0), 50.0);
    let nearest = Conversion::Nearest { keys, values };
    assert_eq!(nearest.apply(5.0), 0.0);
    assert_eq!(nearest.apply(5.5), 100.0);
    assert_eq!(nearest.apply(99.0), 50.0);
}

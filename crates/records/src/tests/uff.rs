//! The UFF dataset 58/58b reader against the pyuff fixtures in tests/data/rig/uff and their
//! CSV twins, the corrupt fixtures, and small files written here for the cases pyuff does
//! not write (big-endian f32 58b, touching numbers, uneven abscissa, FRF only).

use crate::uff::BLOCK_VALUES;
use crate::{ErrorKind, Position, ReadError, ReadOptions, Recording};
use std::path::{Path, PathBuf};

/// The UFF reader as the crate opens it: through [`crate::rig::open_recording`].
mod reader {
    use crate::{Format, ReadOptions, Recording, Result};
    use std::path::Path;

    pub type Reader = Box<dyn Recording>;

    pub fn open(path: &Path, options: &ReadOptions) -> Result<Reader> {
        crate::open_recording(path, Format::Uff, options)
    }
}

fn fixture(name: &str) -> PathBuf {
    super::common::rig_fixture("uff", name)
}

/// Names and columns of a CSV twin (time_s left out).
fn twin(name: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    super::common::read_twin(&fixture(name))
}

/// Every sample of `channels`, through next_block.
fn read_all(reader: &mut reader::Reader, channels: &[usize]) -> Result<Vec<Vec<f64>>, ReadError> {
    let mut out = vec![Vec::new(); channels.len()];
    let mut calls = 0;
    while reader.next_block(channels, &mut out)? {
        calls += 1;
        assert!(calls < 10_000, "next_block does not end");
    }
    // Once at the end, it stays there and appends nothing.
    let lens: Vec<usize> = out.iter().map(Vec::len).collect();
    assert!(!reader.next_block(channels, &mut out)?);
    assert_eq!(lens, out.iter().map(Vec::len).collect::<Vec<_>>());
    Ok(out)
}

fn open(path: &Path) -> Result<reader::Reader, ReadError> {
    reader::open(path, &ReadOptions::default())
}

fn open_truncated(path: &Path) -> Result<reader::Reader, ReadError> {
    reader::open(
        path,
        &ReadOptions {
            allow_truncated: true,
            ..ReadOptions::default()
        },
    )
}

const NAMES: [&str; 5] = ["engine_n", "road_m", "roll_rad", "torque_nm", "response_m"];
const UNITS: [&str; 5] = ["N", "m", "rad", "N m", "m"];

fn check_main(file: &str, csv: &str, format: &str, samples: u64, types: [&str; 5]) {
    let mut reader = open(&fixture(file)).unwrap();
    let info = reader.info().clone();
    assert_eq!(info.format, format);
    assert_eq!(info.channels.len(), 5);
    for (k, ch) in info.channels.iter().enumerate() {
        assert_eq!(ch.group, "");
        assert_eq!(ch.name, NAMES[k]);
        assert_eq!(ch.unit, UNITS[k]);
        assert_eq!(ch.sample_rate_hz, Some(1000.0));
        assert_eq!(ch.samples, Some(samples));
        assert_eq!(ch.data_type, types[k], "channel {k}");
    }
    let (names, cols) = twin(csv);
    assert_eq!(names, NAMES);
    let all: Vec<usize> = (0..5).collect();
    let got = read_all(&mut reader, &all).unwrap();
    for k in 0..5 {
        assert_eq!(got[k].len() as u64, samples);
        assert_eq!(got[k], cols[k], "channel {}", NAMES[k]);
    }
}

#[test]
fn rig_ascii_equals_its_twin() {
    check_main(
        "rig_ascii.uff",
        "rig_ascii.csv",
        "UFF 58",
        4096,
        ["f64 (text)"; 5],
    );
    let reader = open(&fixture("rig_ascii.uff")).unwrap();
    // ID lines 2-4 of the first record; ID line 5 is NONE.
    assert_eq!(
        reader.info().metadata,
        vec![
            (
                "ID line 2".to_string(),
                "rig run 7, road profile B".to_string()
            ),
            ("ID line 3".to_string(), "14-Mar-24 09:30:00".to_string()),
            ("ID line 4".to_string(), "load case 3".to_string()),
        ]
    );
    // Datasets 151 and 164 are skipped without a word.
    assert!(reader.warnings().is_empty(), "{:?}", reader.warnings());
}

#[test]
fn rig_binary_equals_its_twin() {
    check_main(
        "rig_binary.uff",
        "rig_binary.csv",
        "UFF 58b",
        4096,
        ["f64"; 5],
    );
}

#[test]
fn rig_mixed_equals_its_twin_and_skips_the_frf() {
    let t = ["f32 (text)", "f64", "f32 (text)", "f64", "f32 (text)"];
    check_main("rig_mixed.uff", "rig_mixed.csv", "UFF 58/58b", 1024, t);
    let reader = open(&fixture("rig_mixed.uff")).unwrap();
    let warnings = reader.warnings();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(
        warnings[0].contains("H engine_n/response_m")
            && warnings[0].contains("function type 4 (frequency response function)")
            && warnings[0].contains("skipped"),
        "{}",
        warnings[0]
    );
}

#[test]
fn a_subset_in_another_order() {
    for (file, csv) in [
        ("rig_mixed.uff", "rig_mixed.csv"),
        ("rig_ascii.uff", "rig_ascii.csv"),
        ("rig_binary.uff", "rig_binary.csv"),
    ] {
        let (_, cols) = twin(csv);
        let mut reader = open(&fixture(file)).unwrap();
        let pick = [4, 1, 3, 1];
        let got = read_all(&mut reader, &pick).unwrap();
        for (i, &c) in pick.iter().enumerate() {
            assert_eq!(got[i], cols[c], "{file}: position {i}, channel {c}");
        }
        // Channels not read yet still start at their beginning.
        let got = read_all(&mut reader, &[0, 2]).unwrap();
        assert_eq!(got[0], cols[0]);
        assert_eq!(got[1], cols[2]);
    }
}

fn message(err: &ReadError) -> String {
    err.to_string()
}

#[test]
fn bad_magic() {
    let path = fixture("bad_magic.uff");
    let err = open(&path).err().unwrap();
    assert!(matches!(err.kind, ErrorKind::BadMagic { .. }), "{err}");
    assert_eq!(err.position, Position::byte(0));
    let msg = message(&err);
    assert!(
        msg.contains("bad_magic.uff") && msg.contains("byte 0"),
        "{msg}"
    );
}

#[test]
fn truncated_ascii() {
    let path = fixture("truncated_ascii.uff");
    let len = std::fs::metadata(&path).unwrap().len();
    let err = open(&path).err().unwrap();
    assert!(
        matches!(
            err.kind,
            ErrorKind::Truncated {
                complete_samples: 48
            }
        ),
        "{err}"
    );
    let msg = message(&err);
    assert!(
        msg.contains("truncated_ascii.uff") && msg.contains(&format!("byte {len}")),
        "{msg}"
    );
    assert!(msg.contains("channel 2 (road_m)"), "{msg}");

    let mut reader = open_truncated(&path).unwrap();
    assert_eq!(reader.info().channels.len(), 2);
    assert!(reader.info().channels.iter().all(|c| c.samples == Some(48)));
    let warnings = reader.warnings();
    assert_eq!(warnings.len(), 1);
    assert!(
        warnings[0].contains("48 complete samples"),
        "{}",
        warnings[0]
    );
    let got = read_all(&mut reader, &[0, 1]).unwrap();
    let (_, cols) = twin("rig_ascii.csv");
    assert_eq!(got[0], cols[0][..48]);
    assert_eq!(got[1], cols[1][..48]);
}

#[test]
fn truncated_binary() {
    let path = fixture("truncated_binary.uff");
    let len = std::fs::metadata(&path).unwrap().len();
    let err = open(&path).err().unwrap();
    assert!(
        matches!(
            err.kind,
            ErrorKind::Truncated {
                complete_samples: 20
            }
        ),
        "{err}"
    );
    assert!(message(&err).contains(&format!("byte {len}")), "{err}");

    let mut reader = open_truncated(&path).unwrap();
    assert!(reader.info().channels.iter().all(|c| c.samples == Some(20)));
    assert_eq!(reader.warnings().len(), 1);
    let got = read_all(&mut reader, &[1, 0]).unwrap();
    let (_, cols) = twin("rig_binary.csv");
    assert_eq!(got[0], cols[1][..20]);
    assert_eq!(got[1], cols[0][..20]);
}

#[test]
fn not_a_number_names_line_and_channel() {
    let err = open(&fixture("not_a_number.uff")).err().unwrap();
    match &err.kind {
        ErrorKind::NotANumber { text } => assert_eq!(text, "1.2345six7e-1"),
        other => panic!("{other:?}"),
    }
    // Line 1 '-1', 2 '58', 3-13 records 1-11, data from line 14: its 5th line.
    match &err.position {
        Position::Text { line, column } => {
            assert_eq!(*line, 18);
            let column = column.as_ref().unwrap();
            assert_eq!((column.index, column.name.as_str()), (0, "engine_n"));
        }
        other => panic!("{other:?}"),
    }
    assert!(
        message(&err).starts_with(&format!(
            "{}:18:1 (column 'engine_n'): '1.2345six7e-1' is not a number",
            fixture("not_a_number.uff").display()
        )),
        "{err}"
    );
}

#[test]
fn a_record_that_claims_more_values_than_it_holds() {
    let err = open(&fixture("short_record.uff")).err().unwrap();
    match &err.kind {
        ErrorKind::Corrupt(what) => assert!(
            what.contains("declares 60 values, the data holds 50"),
            "{what}"
        ),
        other => panic!("{other:?}"),
    }
    // The second record's closing '-1', line 54, stands where values 51-60 should.
    assert!(
        matches!(&err.position, Position::Text { line: 54, column: Some(c) } if c.name == "road_m"),
        "{:?}",
        err.position
    );
    assert!(
        message(&err).contains("short_record.uff:54:2 (column 'road_m')"),
        "{err}"
    );

    let err = open(&fixture("short_record_binary.uff")).err().unwrap();
    match &err.kind {
        ErrorKind::Corrupt(what) => assert!(what.contains("400 data bytes"), "{what}"),
        other => panic!("{other:?}"),
    }
    let msg = message(&err);
    assert!(
        msg.contains("short_record_binary.uff: byte ") && msg.contains("channel 1 (engine_n)"),
        "{msg}"
    );
}

#[test]
fn nan_is_not_finite_with_channel_and_sample() {
    let mut reader = open(&fixture("nan_value.uff")).unwrap();
    // The first channel is fine.
    assert_eq!(read_all(&mut reader, &[0]).unwrap()[0].len(), 50);
    let err = read_all(&mut reader, &[1]).unwrap_err();
    assert!(
        matches!(err.kind, ErrorKind::NotFinite { value } if value.is_nan()),
        "{err}"
    );
    match &err.position {
        Position::Binary {
            channel: Some(c),
            sample: Some(7),
            ..
        } => assert_eq!(c.name, "road_m"),
        other => panic!("{other:?}"),
    }
    let msg = message(&err);
    assert!(
        msg.contains("nan_value.uff: sample 7 (byte ") && msg.contains("channel 2 (road_m)"),
        "{msg}"
    );
}

// ---- Files written here, for what pyuff does not write. ----

struct Temp(PathBuf);

impl Temp {
    fn new(name: &str, bytes: &[u8]) -> Temp {
        let dir = std::env::temp_dir().join(format!("miso-records-uff-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        Temp(path)
    }
}

impl Drop for Temp {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Dataset id line (`58` or a 58b line) and records 1-11 of a dataset 58 of function type
/// `func` and ordinate data type `ord`.
fn header(
    id: &str,
    name: &str,
    (func, ord): (u32, u32),
    n: u64,
    even: u32,
    inc: &str,
    unit: &str,
) -> String {
    let mut s = String::new();
    s.push_str("    -1\n");
    s.push_str(&format!("{id:<80}\n"));
    s.push_str(&format!("{name:<80}\n"));
    s.push_str(&format!("{:<80}\n", "second id line"));
    s.push_str(&format!("{:<80}\n", "NONE"));
    s.push_str(&format!("{:<80}\n", "NONE"));
    s.push_str(&format!("{:<80}\n", "NONE"));
    s.push_str(&format!(
        "{func:5}{:10}{:5}{:10} {:>10}{:10}{:4} {:>10}{:10}{:4}\n",
        1, 0, 0, "NONE", 1, 3, "NONE", 0, 0
    ));
    s.push_str(&format!(
        "{ord:10}{n:10}{even:10}{:>13}{inc:>13}{:>13}\n",
        "0.00000E+00", "0.00000E+00"
    ));
    for (kind, lab, units) in [
        (17, "Time", "s"),
        (1, name, unit),
        (0, "NONE", "NONE"),
        (0, "NONE", "NONE"),
    ] {
        s.push_str(&format!(
            "{kind:10}{:5}{:5}{:5} {lab:<20} {units:<20}\n",
            0, 0, 0
        ));
    }
    s
}

#[test]
fn big_endian_f32_58b_and_touching_text_numbers() {
    let values = [1.5f32, -2.25, 3.0e-3, -4.0e6, 0.125];
    let mut bytes = Vec::new();
    let id = format!(
        "    58b{:6}{:6}{:12}{:12}{:6}{:6}{:12}{:12}",
        2,
        2,
        11,
        4 * values.len(),
        0,
        0,
        0,
        0
    );
    bytes.extend(
        header(
            &id,
            "be",
            (1, 2),
            values.len() as u64,
            1,
            "5.00000E-04",
            "V",
        )
        .into_bytes(),
    );
    for v in values {
        bytes.extend(v.to_be_bytes());
    }
    bytes.extend(b"    -1\n");
    // Fortran-style text: numbers that touch, a D exponent, CRLF line ends.
    bytes.extend(header("    58", "touch", (1, 2), 7, 1, "2.08333E-05", "NONE").into_bytes());
    bytes.extend(b"-1.00000E+00-2.00000E+00 3.00000E+00  0.25000D+01\r\n");
    bytes.extend(b" -1.2500000E-01-5.0000000E+02\r\n");
    bytes.extend(b"      7.00000\r\n    -1\r\n");
    let file = Temp::new("be.uff", &bytes);
    let mut reader = open(&file.0).unwrap();
    let info = reader.info().clone();
    assert_eq!(info.format, "UFF 58/58b");
    assert_eq!(info.channels[0].data_type, "f32 (big-endian)");
    assert_eq!(info.channels[0].sample_rate_hz, Some(2000.0));
    assert_eq!(info.channels[0].unit, "V");
    assert_eq!(info.channels[1].unit, "");
    // 48 kHz, its increment kept to 6 digits: the whole rate it stands for.
    assert_eq!(info.channels[1].sample_rate_hz, Some(48000.0));
    assert_eq!(
        info.metadata,
        vec![("ID line 2".to_string(), "second id line".to_string())]
    );
    let got = read_all(&mut reader, &[1, 0]).unwrap();
    assert_eq!(got[1], values.map(f64::from));
    assert_eq!(got[0], [-1.0, -2.0, 3.0, 2.5, -0.125, -500.0, 7.0]);
}

#[test]
fn a_number_with_a_dropped_exponent_letter_is_refused_not_split() {
    // Fortran writes 0.12345E+100 as '0.12345+100': no reader can tell it from two cells.
    let mut text = header("    58", "x", (1, 2), 2, 1, "1.00000E-03", "m");
    text.push_str("  0.12345+100  1.00000E+00\n    -1\n");
    let file = Temp::new("exp.uff", text.as_bytes());
    let err = open(&file.0).err().unwrap();
    assert!(
        matches!(&err.kind, ErrorKind::NotANumber { text } if text == "0.12345+100"),
        "{err}"
    );
}

#[test]
fn uneven_abscissa_is_listed_and_refused_when_selected() {
    let mut text = header("    58", "even", (1, 4), 2, 1, "3.00000E-03", "m");
    text.push_str("   1.00000000000e+00   2.00000000000e+00\n    -1\n");
    text.push_str(&header("    58", "", (1, 4), 2, 0, "0.00000E+00", "m"));
    text.push_str("  0.00000e+00   1.00000000000e+00  1.00000e-02   2.00000000000e+00\n    -1\n");
    let file = Temp::new("uneven.uff", text.as_bytes());
    let mut reader = open(&file.0).unwrap();
    let info = reader.info().clone();
    assert_eq!(info.channels.len(), 2);
    // No whole rate has this increment: 1 / increment.
    assert_eq!(info.channels[0].sample_rate_hz, Some(1.0 / 0.003));
    assert_eq!(info.channels[1].name, "record2");
    assert_eq!(info.channels[1].sample_rate_hz, None);
    let err = read_all(&mut reader, &[0, 1]).unwrap_err();
    assert!(matches!(err.kind, ErrorKind::NonUniform(_)), "{err}");
    assert_eq!(read_all(&mut reader, &[0]).unwrap()[0], [1.0, 2.0]);
}

#[test]
fn only_frfs_is_unsupported_and_no_dataset_58_too() {
    let mut text = header("    58", "H11", (4, 6), 1, 1, "1.00000E+00", "NONE");
    text.push_str("   1.00000000000e+00   2.00000000000e+00\n    -1\n");
    let file = Temp::new("frf.uff", text.as_bytes());
    let err = open(&file.0).err().unwrap();
    match &err.kind {
        ErrorKind::Unsupported(what) => assert!(what.contains("function type 4"), "{what}"),
        other => panic!("{other:?}"),
    }
    let file = Temp::new("units.uff", b"    -1\n   164\n         1  SI  2\n    -1\n");
    let err = open(&file.0).err().unwrap();
    assert!(
        matches!(&err.kind, ErrorKind::Unsupported(w) if w.contains("164")),
        "{err}"
    );
    let file = Temp::new("blank.uff", b"\n  \n");
    assert!(matches!(
        open(&file.0).err().unwrap().kind,
        ErrorKind::Empty
    ));
}

#[test]
fn blocks_are_bounded_and_channels_interleave() {
    // Two channels, longer than one block: binary f64 and text f32.
    let n = BLOCK_VALUES + 1000;
    let a: Vec<f64> = (0..n).map(|i| i as f64 * 0.5).collect();
    let b: Vec<f64> = (0..n).map(|i| (i % 1000) as f64 - 500.0).collect();
    let mut bytes = Vec::new();
    let id = format!(
        "    58b{:6}{:6}{:12}{:12}{:6}{:6}{:12}{:12}",
        1,
        2,
        11,
        8 * n,
        0,
        0,
        0,
        0
    );
    bytes.extend(header(&id, "a", (1, 4), n as u64, 1, "1.00000E-03", "N").into_bytes());
    for v in &a {
        bytes.extend(v.to_le_bytes());
    }
    bytes.extend(b"    -1\n");
    bytes.extend(header("    58", "b", (1, 2), n as u64, 1, "1.00000E-03", "m").into_bytes());
    for chunk in b.chunks(6) {
        for v in chunk {
            bytes.extend(format!("{v:13.5e}").into_bytes());
        }
        bytes.push(b'\n');
    }
    bytes.extend(b"    -1\n");
    let file = Temp::new("long.uff", &bytes);
    let mut reader = open(&file.0).unwrap();
    let mut out = vec![Vec::new(), Vec::new()];
    assert!(reader.next_block(&[0, 1], &mut out).unwrap());
    assert_eq!(out[0].len(), BLOCK_VALUES);
    // Text blocks end at a line end: at most a line (6 values) more.
    assert!(out[1].len() >= BLOCK_VALUES && out[1].len() < BLOCK_VALUES + 6);
    while reader.next_block(&[0, 1], &mut out).unwrap() {}
    assert_eq!(out[0], a);
    assert_eq!(out[1], b);
}

#[test]
fn no_panic_on_any_cut_or_flipped_byte() {
    for name in ["not_a_number.uff", "truncated_binary.uff", "nan_value.uff"] {
        let good = std::fs::read(fixture(name)).unwrap();
        for cut in 0..good.len() {
            // The file cut at every byte, and with every byte flipped.
            let mut flipped = good.clone();
            flipped[cut] ^= 0x5a;
            for bytes in [good[..cut].to_vec(), flipped] {
                let file = Temp::new("fuzz.uff", &bytes);
                for allow in [false, true] {
                    let options = ReadOptions {
                        allow_truncated: allow,
                        ..ReadOptions::default()
                    };
                    if let Ok(mut reader) = reader::open(&file.0, &options) {
                        let all: Vec<usize> = (0..reader.info().channels.len()).collect();
                        let _ = read_all(&mut reader, &all);
                    }
                }
            }
        }
    }
}

#[test]
fn a_cut_outside_the_data_keeps_the_complete_channels() {
    let good = std::fs::read(fixture("rig_ascii.uff")).unwrap();
    let (_, cols) = twin("rig_ascii.csv");
    // Inside the header of the third channel (its ID line 2).
    let third = good.windows(9).position(|w| w == b"roll_rad ").unwrap();
    let file = Temp::new("cut_header.uff", &good[..third + 30]);
    let err = open(&file.0).err().unwrap();
    assert!(
        matches!(
            err.kind,
            ErrorKind::Truncated {
                complete_samples: 4096
            }
        ),
        "{err}"
    );
    let mut reader = open_truncated(&file.0).unwrap();
    assert_eq!(reader.info().channels.len(), 2);
    assert!(reader.warnings()[0].contains("the header of dataset 58"));
    let got = read_all(&mut reader, &[0, 1]).unwrap();
    assert_eq!(got, cols[..2]);

    // After the last values, before the closing '-1': complete.
    let end = good.len() - "    -1\n".len();
    let file = Temp::new("no_closing.uff", &good[..end]);
    let mut reader = open(&file.0).unwrap();
    assert!(reader.warnings().is_empty());
    assert_eq!(read_all(&mut reader, &[4]).unwrap()[0], cols[4]);
}

#[test]
fn a_record_that_holds_more_values_than_it_claims() {
    let bytes = std::fs::read(fixture("short_record.uff")).unwrap();
    let at = bytes.windows(10).position(|w| w == b"        60").unwrap();
    let mut bytes = bytes.clone();
    bytes[at..at + 10].copy_from_slice(b"        47");
    let file = Temp::new("long_record.uff", &bytes);
    let err = open(&file.0).err().unwrap();
    match &err.kind {
        ErrorKind::Corrupt(what) => {
            assert!(
                what.contains("declares 47 values, the data holds more"),
                "{what}"
            )
        }
        other => panic!("{other:?}"),
    }
    assert!(message(&err).contains("long_record.uff: byte "), "{err}");
}

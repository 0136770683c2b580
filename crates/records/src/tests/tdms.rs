//! The TDMS reader against the fixtures in tests/data/rig/tdms (written by nptdms, or built
//! byte by byte and checked with nptdms, see generate_tdms.py) and against files built here.

use crate::{ErrorKind, ReadError, ReadOptions, Recording};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The TDMS reader as the crate opens it: through [`crate::rig::open_recording`].
mod reader {
    use crate::{Format, ReadOptions, Recording, Result};
    use std::path::Path;

    pub type Reader = Box<dyn Recording>;

    pub fn open(path: &Path, options: &ReadOptions) -> Result<Reader> {
        crate::open_recording(path, Format::Tdms, options)
    }
}

fn fixture(name: &str) -> PathBuf {
    super::common::rig_fixture("tdms", name)
}

/// The CSV twin: column names (without time_s) and columns.
fn csv(name: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    super::common::read_twin(&fixture(name))
}

fn open(path: &Path) -> reader::Reader {
    reader::open(path, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// Every block of `channels`; also the number of blocks.
fn read_all(reader: &mut dyn Recording, channels: &[usize]) -> (Vec<Vec<f64>>, usize) {
    let mut out = vec![Vec::new(); channels.len()];
    let mut blocks = 0;
    while reader.next_block(channels, &mut out).unwrap() {
        blocks += 1;
    }
    assert!(!reader.next_block(channels, &mut out).unwrap());
    (out, blocks)
}

fn all(reader: &mut reader::Reader) -> Vec<Vec<f64>> {
    let n: Vec<usize> = (0..reader.info().channels.len()).collect();
    read_all(reader, &n).0
}

fn names(reader: &reader::Reader) -> Vec<String> {
    reader
        .info()
        .channels
        .iter()
        .map(|c| c.name.clone())
        .collect()
}

fn meta<'a>(reader: &'a reader::Reader, key: &str) -> Option<&'a str> {
    reader
        .info()
        .metadata
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}

/// Bit-exact equality (so -0.0 and 0.0 differ, as they would in the twin).
fn assert_same(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(g.to_bits(), w.to_bits(), "{what}: sample {k}: {g} != {w}");
    }
}

fn open_err(path: &Path, options: &ReadOptions) -> ReadError {
    match reader::open(path, options) {
        Ok(_) => panic!("{} opened", path.display()),
        Err(e) => e,
    }
}

#[test]
fn rig_channels_units_rates_metadata_and_samples() {
    let path = fixture("rig.tdms");
    let mut reader = open(&path);
    let info = reader.info().clone();
    assert_eq!(info.format, "TDMS");
    assert_eq!(
        names(&reader),
        ["engine_n", "road_m", "roll_rad", "torque_nm", "response_m"]
    );
    let units: Vec<&str> = info.channels.iter().map(|c| c.unit.as_str()).collect();
    assert_eq!(units, ["N", "m", "rad", "N m", "m"]);
    for c in &info.channels {
        assert_eq!(c.group, "rig");
        assert_eq!(c.sample_rate_hz, Some(1.0 / 0.001));
        assert_eq!(c.samples, Some(4096));
        assert_eq!(c.data_type, "f64");
    }
    assert_eq!(meta(&reader, "name"), Some("rig run 11"));
    assert_eq!(meta(&reader, "author"), Some("miso test fixtures"));
    assert_eq!(
        meta(&reader, "datetime"),
        Some("2024-05-17T09:30:00.250000Z")
    );
    assert_eq!(
        meta(&reader, "rig/description"),
        Some("five rig channels at 1000 Hz")
    );
    assert_eq!(
        meta(&reader, "rig/engine_n/wf_start_time"),
        Some("2024-05-17T09:30:00.250000Z")
    );
    let (csv_names, want) = csv("rig.csv");
    assert_eq!(csv_names, names(&reader));
    let (got, blocks) = read_all(&mut reader, &[0, 1, 2, 3, 4]);
    assert_eq!(blocks, 3, "one block per segment");
    for k in 0..5 {
        assert_same(&got[k], &want[k], &csv_names[k]);
    }
    assert!(reader.warnings().is_empty());
}

#[test]
fn subset_in_another_order_and_twice() {
    let (_, want) = csv("rig.csv");
    let mut reader = open(&fixture("rig.tdms"));
    let (got, _) = read_all(&mut reader, &[4, 0, 2, 0]);
    assert_same(&got[0], &want[4], "response_m");
    assert_same(&got[1], &want[0], "engine_n");
    assert_same(&got[2], &want[2], "roll_rad");
    assert_same(&got[3], &want[0], "engine_n again");

    let mut reader = open(&fixture("mixed.tdms"));
    let (_, want) = csv("mixed.csv");
    let (got, _) = read_all(&mut reader, &[3, 2]);
    assert_same(&got[0], &want[3], "roll_rad");
    assert_same(&got[1], &want[2], "road_m");
}

#[test]
fn bad_channel_selection_is_an_option_error() {
    let mut reader = open(&fixture("rig.tdms"));
    let mut out = vec![Vec::new()];
    let err = reader.next_block(&[5], &mut out).unwrap_err();
    assert!(matches!(err.kind, ErrorKind::Channel(_)), "{err}");
    let err = reader.next_block(&[0, 1], &mut out).unwrap_err();
    assert!(matches!(err.kind, ErrorKind::Option(_)), "{err}");
}

#[test]
fn two_groups_scaled_i16_and_f32() {
    let mut reader = open(&fixture("mixed.tdms"));
    let info = reader.info().clone();
    let groups: Vec<&str> = info.channels.iter().map(|c| c.group.as_str()).collect();
    assert_eq!(groups, ["bench", "bench", "daq", "daq"]);
    let types: Vec<&str> = info.channels.iter().map(|c| c.data_type.as_str()).collect();
    assert_eq!(types, ["f64", "f64", "i16 (scaled)", "f32"]);
    let units: Vec<&str> = info.channels.iter().map(|c| c.unit.as_str()).collect();
    assert_eq!(units, ["N", "N m", "m", "rad"]);
    assert_eq!(meta(&reader, "daq/description"), Some("i16 scaled and f32"));
    assert_eq!(meta(&reader, "bench/description"), Some("f64 channels"));
    let (csv_names, want) = csv("mixed.csv");
    assert_eq!(csv_names, names(&reader));
    let got = all(&mut reader);
    for k in 0..4 {
        assert_eq!(info.channels[k].samples, Some(4096));
        assert_same(&got[k], &want[k], &csv_names[k]);
    }
}

#[test]
fn groups_of_two_rates() {
    let mut reader = open(&fixture("rates.tdms"));
    let info = reader.info().clone();
    assert_eq!(names(&reader), ["engine_n", "response_m", "road_m"]);
    let rates: Vec<Option<f64>> = info.channels.iter().map(|c| c.sample_rate_hz).collect();
    assert_eq!(
        rates,
        [Some(1.0 / 0.001), Some(1.0 / 0.001), Some(1.0 / 0.002)]
    );
    assert_eq!(rates[2], Some(500.0));
    let samples: Vec<Option<u64>> = info.channels.iter().map(|c| c.samples).collect();
    assert_eq!(samples, [Some(4096), Some(4096), Some(2048)]);
    let got = all(&mut reader);
    let (_, fast) = csv("rates_fast.csv");
    let (_, slow) = csv("rates_slow.csv");
    assert_same(&got[0], &fast[0], "engine_n");
    assert_same(&got[1], &fast[1], "response_m");
    assert_same(&got[2], &slow[0], "road_m");
}

#[test]
fn every_integer_and_float_type_both_endians() {
    let (csv_names, want) = csv("types.csv");
    for file in ["types.tdms", "types_be.tdms"] {
        let mut reader = open(&fixture(file));
        assert_eq!(names(&reader), csv_names, "{file}");
        let types: Vec<String> = reader
            .info()
            .channels
            .iter()
            .map(|c| c.data_type.clone())
            .collect();
        assert_eq!(
            types, csv_names,
            "{file}: each channel is named after its type"
        );
        let got = all(&mut reader);
        for k in 0..csv_names.len() {
            assert_same(&got[k], &want[k], &format!("{file} {}", csv_names[k]));
        }
    }
}

#[test]
fn interleaved_rows_several_chunks_and_reused_metadata() {
    let mut reader = open(&fixture("interleaved.tdms"));
    let info = reader.info().clone();
    let (csv_names, want) = csv("interleaved.csv");
    assert_eq!(names(&reader), csv_names);
    let types: Vec<&str> = info.channels.iter().map(|c| c.data_type.as_str()).collect();
    assert_eq!(types, ["f64", "i16 (scaled)", "f32"]);
    for c in &info.channels {
        assert_eq!(c.group, "inter");
        assert_eq!(c.samples, Some(3072));
        assert_eq!(c.sample_rate_hz, Some(1.0 / 0.001));
    }
    assert_eq!(meta(&reader, "name"), Some("interleaved rows"));
    let (got, blocks) = read_all(&mut reader, &[0, 1, 2]);
    assert_eq!(blocks, 6, "2 + 3 + 1 chunks");
    for k in 0..3 {
        assert_same(&got[k], &want[k], &csv_names[k]);
    }
    // One channel alone reads the same samples.
    let mut reader = open(&fixture("interleaved.tdms"));
    let (got, _) = read_all(&mut reader, &[1]);
    assert_same(&got[0], &want[1], "road_m alone");
}

#[test]
fn index_reuse_no_data_and_carried_object_list() {
    let mut reader = open(&fixture("reuse.tdms"));
    let info = reader.info().clone();
    let (csv_names, want) = csv("reuse.csv");
    assert_eq!(names(&reader), csv_names);
    let units: Vec<&str> = info.channels.iter().map(|c| c.unit.as_str()).collect();
    assert_eq!(units, ["N m", "um", "count"]);
    let types: Vec<&str> = info.channels.iter().map(|c| c.data_type.as_str()).collect();
    assert_eq!(types, ["f64", "i32", "u16"]);
    for c in &info.channels {
        assert_eq!(c.samples, Some(400));
    }
    let got = all(&mut reader);
    for k in 0..3 {
        assert_same(&got[k], &want[k], &csv_names[k]);
    }
}

#[test]
fn wrong_magic() {
    let path = fixture("bad_magic.tdms");
    let err = open_err(&path, &ReadOptions::default());
    assert!(matches!(err.kind, ErrorKind::BadMagic { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("bad_magic.tdms") && msg.contains("byte 0"),
        "{msg}"
    );
}

#[test]
fn truncated_inside_the_last_segment() {
    let path = fixture("truncated.tdms");
    let err = open_err(&path, &ReadOptions::default());
    assert!(
        matches!(
            err.kind,
            ErrorKind::Truncated {
                complete_samples: 3000
            }
        ),
        "{err}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("truncated.tdms") && msg.contains("byte "),
        "{msg}"
    );

    let options = ReadOptions {
        allow_truncated: true,
        ..ReadOptions::default()
    };
    let mut reader = reader::open(&path, &options).unwrap();
    assert!(reader
        .info()
        .channels
        .iter()
        .all(|c| c.samples == Some(3000)));
    let (_, want) = csv("rig.csv");
    let got = all(&mut reader);
    for k in 0..5 {
        assert_same(&got[k], &want[k][..3000], "truncated");
    }
    let warnings = reader.warnings();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("3000"), "{warnings:?}");
}

#[test]
fn raw_data_offset_past_the_segment_end() {
    let path = fixture("bad_length.tdms");
    let err = open_err(&path, &ReadOptions::default());
    assert!(matches!(err.kind, ErrorKind::Corrupt(_)), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("bad_length.tdms") && msg.contains("byte 20"),
        "{msg}"
    );
}

#[test]
fn daqmx_raw_data_is_refused() {
    let path = fixture("daqmx.tdms");
    let err = open_err(&path, &ReadOptions::default());
    assert!(matches!(err.kind, ErrorKind::Unsupported(_)), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("daqmx.tdms") && msg.contains("DAQmx raw data"),
        "{msg}"
    );

    // The DAQmx index without the segment flag is refused too.
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[4] &= !(1 << 7);
    let path = temp_file("daqmx_index", &bytes);
    let err = open_err(&path, &ReadOptions::default());
    assert!(
        matches!(&err.kind, ErrorKind::Unsupported(m) if m.contains("DAQmx")),
        "{err}"
    );
}

// --- files built here ----------------------------------------------------------------------

static COUNTER: AtomicUsize = AtomicUsize::new(0);

fn temp_file(stem: &str, bytes: &[u8]) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let path =
        std::env::temp_dir().join(format!("miso-tdms-{}-{n}-{stem}.tdms", std::process::id()));
    std::fs::write(&path, bytes).unwrap();
    path
}

const META: u32 = 1 << 1;
const NEW_LIST: u32 = 1 << 2;
const RAW: u32 = 1 << 3;
const INTERLEAVED: u32 = 1 << 5;

fn string(s: &str) -> Vec<u8> {
    let mut v = (s.len() as u32).to_le_bytes().to_vec();
    v.extend_from_slice(s.as_bytes());
    v
}

enum Prop<'a> {
    Text(&'a str, &'a str),
    Float(&'a str, f64),
    Int(&'a str, i32),
}

/// A metadata object: path, raw-data index (`None`: no data) and properties.
fn object(path: &str, index: Option<(u32, u64)>, props: &[Prop]) -> Vec<u8> {
    let mut v = string(path);
    match index {
        None => v.extend_from_slice(&u32::MAX.to_le_bytes()),
        Some((code, count)) => {
            v.extend_from_slice(&20u32.to_le_bytes());
            v.extend_from_slice(&code.to_le_bytes());
            v.extend_from_slice(&1u32.to_le_bytes());
            v.extend_from_slice(&count.to_le_bytes());
        }
    }
    v.extend_from_slice(&(props.len() as u32).to_le_bytes());
    for p in props {
        match p {
            Prop::Text(name, value) => {
                v.extend(string(name));
                v.extend_from_slice(&0x20u32.to_le_bytes());
                v.extend(string(value));
            }
            Prop::Float(name, value) => {
                v.extend(string(name));
                v.extend_from_slice(&10u32.to_le_bytes());
                v.extend_from_slice(&value.to_le_bytes());
            }
            Prop::Int(name, value) => {
                v.extend(string(name));
                v.extend_from_slice(&3u32.to_le_bytes());
                v.extend_from_slice(&value.to_le_bytes());
            }
        }
    }
    v
}

/// A little-endian segment of `objects` (none: no metadata) and `raw` bytes.
fn segment(toc: u32, objects: Option<&[Vec<u8>]>, raw: &[u8]) -> Vec<u8> {
    let mut meta = Vec::new();
    if let Some(objects) = objects {
        meta.extend_from_slice(&(objects.len() as u32).to_le_bytes());
        for o in objects {
            meta.extend_from_slice(o);
        }
    }
    let mut v = b"TDSm".to_vec();
    v.extend_from_slice(&toc.to_le_bytes());
    v.extend_from_slice(&4713u32.to_le_bytes());
    v.extend_from_slice(&((meta.len() + raw.len()) as u64).to_le_bytes());
    v.extend_from_slice(&(meta.len() as u64).to_le_bytes());
    v.extend(meta);
    v.extend_from_slice(raw);
    v
}

fn f64s(values: impl IntoIterator<Item = f64>) -> Vec<u8> {
    values.into_iter().flat_map(f64::to_le_bytes).collect()
}

#[test]
fn chunks_larger_than_one_block() {
    // Two channels of 300 000 f64 values a chunk, two chunks: each chunk is read in pieces.
    let n = 300_000u64;
    let a = |k: u64| k as f64 * 0.5;
    let b = |k: u64| -(k as f64) - 0.25;
    let objects = [
        object(
            "/'g'/'a'",
            Some((10, n)),
            &[Prop::Float("wf_increment", 0.01)],
        ),
        object("/'g'/'b'", Some((10, n)), &[]),
    ];
    let mut raw = Vec::new();
    for chunk in 0..2 {
        raw.extend(f64s((chunk * n..(chunk + 1) * n).map(a)));
        raw.extend(f64s((chunk * n..(chunk + 1) * n).map(b)));
    }
    let path = temp_file("big", &segment(META | NEW_LIST | RAW, Some(&objects), &raw));
    let mut reader = open(&path);
    assert_eq!(reader.info().channels[0].sample_rate_hz, Some(100.0));
    assert_eq!(reader.info().channels[1].sample_rate_hz, None);
    let (got, blocks) = read_all(&mut reader, &[1, 0]);
    assert!(blocks > 2, "{blocks} blocks");
    let want_a: Vec<f64> = (0..2 * n).map(a).collect();
    let want_b: Vec<f64> = (0..2 * n).map(b).collect();
    assert_same(&got[1], &want_a, "a");
    assert_same(&got[0], &want_b, "b");
    // The rate from the options where the file has none.
    let options = ReadOptions {
        fs: Some(100.0),
        ..ReadOptions::default()
    };
    let reader = reader::open(&path, &options).unwrap();
    assert_eq!(reader.info().channels[1].sample_rate_hz, Some(100.0));
    std::fs::remove_file(path).unwrap();
}

#[test]
fn interrupted_writer_is_truncated() {
    // The last segment's next-segment offset is 0xFFFFFFFFFFFFFFFF.
    let objects = [object("/'g'/'a'", Some((10, 100)), &[])];
    let mut bytes = segment(
        META | NEW_LIST | RAW,
        Some(&objects),
        &f64s((0..100).map(f64::from)),
    );
    let second = bytes.len();
    let raw: Vec<u8> = f64s((100..350).map(f64::from));
    bytes.extend(segment(RAW, None, &raw));
    bytes[second + 12..second + 20].copy_from_slice(&u64::MAX.to_le_bytes());
    let path = temp_file("interrupted", &bytes);
    let err = open_err(&path, &ReadOptions::default());
    assert!(
        matches!(
            err.kind,
            ErrorKind::Truncated {
                complete_samples: 300
            }
        ),
        "{err}"
    );
    let cut = second as u64 + 28 + 200 * 8;
    assert!(err.to_string().contains(&format!("byte {cut}")), "{err}");
    let options = ReadOptions {
        allow_truncated: true,
        ..ReadOptions::default()
    };
    let mut reader = reader::open(&path, &options).unwrap();
    let (got, _) = read_all(&mut reader, &[0]);
    assert_same(&got[0], &(0..300).map(f64::from).collect::<Vec<_>>(), "a");
    assert_eq!(reader.warnings().len(), 1);
}

#[test]
fn every_cut_of_a_file_is_truncated_unless_at_a_segment_boundary() {
    let bytes = std::fs::read(fixture("interleaved.tdms")).unwrap();
    let mut boundaries = vec![0usize];
    let mut pos = 0;
    while pos < bytes.len() {
        let next = u64::from_le_bytes(bytes[pos + 12..pos + 20].try_into().unwrap());
        pos += 28 + next as usize;
        boundaries.push(pos);
    }
    let path = temp_file("cut", &bytes);
    // Every cut in the first lead-in and metadata, a spread of cuts through the data, and
    // each side of every segment boundary.
    let lengths = (0..160)
        .chain((160..bytes.len()).step_by(97))
        .chain(
            boundaries
                .iter()
                .flat_map(|&b| [b.saturating_sub(1), b, b + 1]),
        )
        .filter(|&len| len <= bytes.len());
    for len in lengths {
        std::fs::write(&path, &bytes[..len]).unwrap();
        let result = reader::open(&path, &ReadOptions::default());
        match (len, boundaries.contains(&len), result) {
            (0, _, Err(e)) => assert!(matches!(e.kind, ErrorKind::Empty), "{e}"),
            (_, true, Ok(mut r)) => {
                all(&mut r);
            }
            (_, false, Err(e)) => {
                assert!(
                    matches!(e.kind, ErrorKind::Truncated { .. }),
                    "at {len}: {e}"
                )
            }
            (_, _, Ok(_)) => panic!("a cut at {len} opened"),
            (_, _, Err(e)) => panic!("a cut at {len}: {e}"),
        }
    }
    std::fs::remove_file(path).unwrap();
}

#[test]
fn damaged_bytes_never_panic() {
    // Flip bytes of the metadata-rich fixtures; every outcome must be a value or a ReadError.
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let mut errors = 0;
    for file in [
        "reuse.tdms",
        "interleaved.tdms",
        "types_be.tdms",
        "mixed.tdms",
    ] {
        let good = std::fs::read(fixture(file)).unwrap();
        // Damage the first 600 bytes (lead-in and metadata) most of the time.
        let path = temp_file("damaged", &good);
        for _ in 0..150 {
            let mut bytes = good.clone();
            for _ in 0..1 + next() % 3 {
                let span = if next() % 4 == 0 {
                    bytes.len()
                } else {
                    600.min(bytes.len())
                };
                let at = (next() % span as u64) as usize;
                bytes[at] = next() as u8;
            }
            std::fs::write(&path, &bytes).unwrap();
            let outcome = reader::open(&path, &ReadOptions::default()).and_then(|mut r| {
                let n: Vec<usize> = (0..r.info().channels.len()).collect();
                let mut out = vec![Vec::new(); n.len()];
                while r.next_block(&n, &mut out)? {}
                Ok(())
            });
            if let Err(e) = outcome {
                errors += 1;
                assert!(e.to_string().contains("damaged"), "{e}");
            }
        }
        std::fs::remove_file(path).unwrap();
    }
    assert!(errors > 0, "some damage must be noticed");
}

#[test]
fn huge_counts_are_corrupt_not_allocated() {
    // An object count of 4 billion, then a path length of 4 billion.
    let mut meta = u32::MAX.to_le_bytes().to_vec();
    meta.extend_from_slice(&u32::MAX.to_le_bytes());
    let mut bytes = b"TDSm".to_vec();
    bytes.extend_from_slice(&(META | NEW_LIST | RAW).to_le_bytes());
    bytes.extend_from_slice(&4713u32.to_le_bytes());
    bytes.extend_from_slice(&(meta.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&(meta.len() as u64).to_le_bytes());
    bytes.extend(meta);
    let path = temp_file("huge", &bytes);
    let err = open_err(&path, &ReadOptions::default());
    assert!(matches!(err.kind, ErrorKind::Corrupt(_)), "{err}");
    assert!(err.to_string().contains("byte 36"), "{err}");
}

#[test]
fn structural_contradictions_are_corrupt() {
    let data = f64s((0..10).map(f64::from));
    let a = |index| object("/'g'/'a'", index, &[]);
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("first segment without metadata", segment(RAW, None, &data)),
        (
            "index reused before it was given",
            [segment(META | NEW_LIST | RAW, Some(&[a(None)]), &[]), {
                let mut o = string("/'g'/'a'");
                o.extend_from_slice(&0u32.to_le_bytes());
                o.extend_from_slice(&0u32.to_le_bytes());
                segment(META | RAW, Some(&[o]), &data)
            }]
            .concat(),
        ),
        (
            "raw data not a whole number of chunks",
            segment(META | NEW_LIST | RAW, Some(&[a(Some((10, 3)))]), &data),
        ),
        (
            "interleaved channels of unequal length",
            segment(
                META | NEW_LIST | RAW | INTERLEAVED,
                Some(&[a(Some((10, 5))), object("/'g'/'b'", Some((10, 4)), &[])]),
                &f64s((0..9).map(f64::from)),
            ),
        ),
        (
            "not an object path",
            segment(
                META | NEW_LIST | RAW,
                Some(&[object("g/a", Some((10, 10)), &[])]),
                &data,
            ),
        ),
    ];
    for (what, bytes) in cases {
        let path = temp_file("contradiction", &bytes);
        let err = open_err(&path, &ReadOptions::default());
        assert!(matches!(err.kind, ErrorKind::Corrupt(_)), "{what}: {err}");
        assert!(err.to_string().contains("byte "), "{what}: {err}");
        std::fs::remove_file(path).unwrap();
    }
}

#[test]
fn unsupported_types_and_scales_name_the_channel() {
    let strings = segment(
        META | NEW_LIST | RAW,
        Some(&[{
            let mut o = string("/'g'/'label'");
            o.extend_from_slice(&28u32.to_le_bytes());
            o.extend_from_slice(&0x20u32.to_le_bytes());
            o.extend_from_slice(&1u32.to_le_bytes());
            o.extend_from_slice(&1u64.to_le_bytes());
            o.extend_from_slice(&5u64.to_le_bytes());
            o.extend_from_slice(&0u32.to_le_bytes());
            o
        }]),
        &[5, 0, 0, 0, b'h', b'e', b'l', b'l', b'o'],
    );
    let polynomial = segment(
        META | NEW_LIST | RAW,
        Some(&[object(
            "/'g'/'p'",
            Some((2, 2)),
            &[
                Prop::Text("NI_Scaling_Status", "unscaled"),
                Prop::Int("NI_Number_Of_Scales", 1),
                Prop::Text("NI_Scale[0]_Scale_Type", "Polynomial"),
            ],
        )]),
        &[1, 0, 2, 0],
    );
    for (bytes, channel, what) in [
        (strings, "g/label", "string"),
        (polynomial, "g/p", "Polynomial"),
    ] {
        let path = temp_file("unsupported", &bytes);
        let err = open_err(&path, &ReadOptions::default());
        assert!(matches!(err.kind, ErrorKind::Unsupported(_)), "{err}");
        let msg = err.to_string();
        assert!(msg.contains(channel) && msg.contains(what), "{msg}");
        std::fs::remove_file(path).unwrap();
    }
}

#[test]
fn scale_chains_follow_their_input_sources() {
    // Scale 1 takes scale 0's output: (raw * 2 + 1) * 10 - 3.
    let bytes = segment(
        META | NEW_LIST | RAW,
        Some(&[object(
            "/'g'/'s'",
            Some((1, 3)),
            &[
                Prop::Int("NI_Number_Of_Scales", 2),
                Prop::Text("NI_Scale[0]_Scale_Type", "Linear"),
                Prop::Float("NI_Scale[0]_Linear_Slope", 2.0),
                Prop::Float("NI_Scale[0]_Linear_Y_Intercept", 1.0),
                Prop::Text("NI_Scale[1]_Scale_Type", "Linear"),
                Prop::Float("NI_Scale[1]_Linear_Slope", 10.0),
                Prop::Float("NI_Scale[1]_Linear_Y_Intercept", -3.0),
                Prop::Int("NI_Scale[1]_Linear_Input_Source", 0),
            ],
        )]),
        &[0, 1, 0xFF],
    );
    let path = temp_file("chain", &bytes);
    let mut reader = open(&path);
    assert_eq!(reader.info().channels[0].data_type, "i8 (scaled)");
    let got = all(&mut reader);
    assert_eq!(got[0], [7.0, 27.0, -13.0]);
    std::fs::remove_file(path).unwrap();
}

#[test]
fn non_finite_samples_name_channel_and_sample() {
    let objects = [
        object("/'g'/'ok'", Some((10, 4)), &[]),
        object("/'g'/'bad'", Some((10, 4)), &[]),
    ];
    let mut raw = f64s([1.0, 2.0, 3.0, 4.0]);
    raw.extend(f64s([1.0, 2.0, 3.0, 4.0]));
    raw.extend(f64s([5.0, 6.0, 7.0, 8.0]));
    raw.extend(f64s([5.0, f64::INFINITY, 7.0, 8.0]));
    let bytes = segment(META | NEW_LIST | RAW, Some(&objects), &raw);
    let data = (bytes.len() - raw.len()) as u64;
    let path = temp_file("nan", &bytes);
    let mut reader = open(&path);
    let mut out = vec![Vec::new(), Vec::new()];
    assert!(reader.next_block(&[0, 1], &mut out).unwrap());
    let err = reader.next_block(&[0, 1], &mut out).unwrap_err();
    assert!(matches!(err.kind, ErrorKind::NotFinite { .. }), "{err}");
    let byte = data + 64 + 32 + 8;
    assert_eq!(
        err.to_string(),
        format!(
            "{}: sample 5 (byte {byte}), channel 2 (g/bad): value inf is not finite (NaN and Inf are not data)",
            path.display()
        )
    );
    std::fs::remove_file(path).unwrap();
}

/// Not a test: the read speed of a ~20 MB f64 file. Run with
/// `cargo test --release -p miso-records --test tdms -- --ignored --nocapture`.
#[test]
#[ignore]
fn read_speed() {
    let channels = 5u64;
    let per_segment = 8192u64;
    let segments = 64u64;
    let mut bytes = Vec::new();
    for s in 0..segments {
        let objects: Vec<Vec<u8>> = (0..channels)
            .map(|c| object(&format!("/'rig'/'c{c}'"), Some((10, per_segment)), &[]))
            .collect();
        let mut raw = Vec::new();
        for c in 0..channels {
            raw.extend(f64s(
                (0..per_segment).map(|k| ((s * per_segment + k) * (c + 1)) as f64 * 1e-3),
            ));
        }
        bytes.extend(segment(META | NEW_LIST | RAW, Some(&objects), &raw));
    }
    let path = temp_file("speed", &bytes);
    let mb = bytes.len() as f64 / 1e6;
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let start = std::time::Instant::now();
        let mut reader = open(&path);
        let n: Vec<usize> = (0..channels as usize).collect();
        let mut out = vec![Vec::new(); n.len()];
        while reader.next_block(&n, &mut out).unwrap() {
            for o in &mut out {
                o.clear();
            }
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    println!(
        "read {mb:.1} MB in {:.2} ms: {:.0} MB/s",
        best * 1e3,
        mb / best
    );
    std::fs::remove_file(path).unwrap();
}

//! The MDF 4 reader against the asammdf fixtures in tests/data/rig/mdf4 and their CSV twins.

use crate::{ErrorKind, Position, ReadError, ReadOptions, Recording};
use std::path::{Path, PathBuf};

/// The MDF 4 reader as the crate opens it: through [`crate::rig::open_recording`].
mod reader {
    use crate::{Format, ReadOptions, Recording, Result};
    use std::path::Path;

    pub type Reader = Box<dyn Recording>;

    pub fn open(path: &Path, options: &ReadOptions) -> Result<Reader> {
        crate::open_recording(path, Format::Mdf4, options)
    }
}

const NAMES: [&str; 5] = ["engine_n", "road_m", "roll_rad", "torque_nm", "response_m"];
const UNITS: [&str; 5] = ["N", "m", "rad", "N m", "m"];

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/rig/mdf4")
        .join(name)
}

/// A CSV twin: the column names after `time_s`, and the columns (time first).
fn twin(name: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(fixture(name)).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    assert_eq!(header[0], "time_s");
    let mut columns = vec![Vec::new(); header.len()];
    for line in lines {
        for (k, cell) in line.split(',').enumerate() {
            columns[k].push(cell.parse::<f64>().unwrap());
        }
    }
    (header[1..].to_vec(), columns)
}

fn open(path: &Path) -> reader::Reader {
    reader::open(path, &ReadOptions::default()).unwrap()
}

fn open_err(path: &Path) -> ReadError {
    match reader::open(path, &ReadOptions::default()) {
        Ok(_) => panic!("{} opened", path.display()),
        Err(e) => e,
    }
}

/// Every block of `channels`; also the largest count one call appended to one channel.
fn read_all(reader: &mut dyn Recording, channels: &[usize]) -> (Vec<Vec<f64>>, usize) {
    let mut out = vec![Vec::new(); channels.len()];
    let mut largest = 0;
    loop {
        let before: Vec<usize> = out.iter().map(Vec::len).collect();
        if !reader.next_block(channels, &mut out).unwrap() {
            break;
        }
        for (o, b) in out.iter().zip(&before) {
            largest = largest.max(o.len() - b);
        }
    }
    // At the end, nothing more is appended.
    let lens: Vec<usize> = out.iter().map(Vec::len).collect();
    assert!(!reader.next_block(channels, &mut out).unwrap());
    assert_eq!(lens, out.iter().map(Vec::len).collect::<Vec<_>>());
    (out, largest)
}

fn byte_of(err: &ReadError) -> u64 {
    match err.position {
        Position::Binary { byte, .. } => byte,
        ref p => panic!("no byte offset in {p:?} ({err})"),
    }
}

fn temp(name: &str, bytes: &[u8]) -> PathBuf {
    let path = std::env::temp_dir().join(format!("miso-mdf4-{}-{name}", std::process::id()));
    std::fs::write(&path, bytes).unwrap();
    path
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

fn link(b: &[u8], block: usize, i: usize) -> usize {
    u64_at(b, block + 24 + 8 * i) as usize
}

/// The address of the first DG's data link (the field), and the data block it points to.
fn first_data_link(b: &[u8]) -> (usize, usize) {
    let dg = link(b, 64, 0);
    let field = dg + 24 + 16;
    (field, u64_at(b, field) as usize)
}

fn check_rig(file: &str) {
    let path = fixture(file);
    let mut reader = open(&path);
    let info = reader.info().clone();
    assert_eq!(info.format, "MDF 4.10");
    assert_eq!(info.channels.len(), 5);
    for (k, ch) in info.channels.iter().enumerate() {
        assert_eq!(ch.group, "group1");
        assert_eq!(ch.name, NAMES[k]);
        assert_eq!(ch.unit, UNITS[k]);
        assert_eq!(ch.sample_rate_hz, Some(1000.0));
        assert_eq!(ch.samples, Some(4096));
        assert_eq!(ch.data_type, "f64");
    }
    let meta = |key: &str| {
        info.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    };
    assert_eq!(meta("start_time"), Some("2024-05-17T09:30:15Z"));
    assert_eq!(
        meta("comment"),
        Some("Rig run 17: five channels at 1000 Hz")
    );
    assert_eq!(meta("author"), Some("rig bench 3"));
    assert_eq!(meta("project"), Some("miso"));
    assert!(meta("tool").unwrap().starts_with("asammdf"));
    let (names, columns) = twin("rig.csv");
    assert_eq!(names, NAMES);
    let (got, largest) = read_all(&mut reader, &[0, 1, 2, 3, 4]);
    for k in 0..5 {
        assert_eq!(got[k], columns[k + 1], "{file}: {}", NAMES[k]);
    }
    // asammdf wrote four data blocks of at most 1365 records: one call reads one block.
    assert!(largest <= 1365, "{file}: a block of {largest} samples");
    assert!(reader.warnings().is_empty());
}

#[test]
fn uncompressed_rig_equals_its_twin() {
    check_rig("rig_uncompressed.mf4");
}

#[test]
fn deflate_rig_equals_its_twin() {
    check_rig("rig_deflate.mf4");
}

#[test]
fn transposed_deflate_rig_equals_its_twin() {
    check_rig("rig_transposed.mf4");
}

#[test]
fn fixtures_hold_several_blocks_under_lists() {
    let kinds = |file: &str| {
        let b = std::fs::read(fixture(file)).unwrap();
        let (_, mut at) = first_data_link(&b);
        let mut chain = Vec::new();
        if &b[at..at + 4] == b"##HL" {
            chain.push("HL".to_string());
            at = link(&b, at, 0);
        }
        assert_eq!(&b[at..at + 4], b"##DL");
        chain.push("DL".to_string());
        let count = u32::from_le_bytes(
            b[at + 24 + 8 * 5 + 4..at + 24 + 8 * 5 + 8]
                .try_into()
                .unwrap(),
        );
        assert_eq!(count, 4);
        for i in 1..=4 {
            let d = link(&b, at, i);
            chain.push(String::from_utf8_lossy(&b[d + 2..d + 4]).into_owned());
        }
        chain.join(" ")
    };
    assert_eq!(kinds("rig_uncompressed.mf4"), "DL DT DT DT DT");
    assert_eq!(kinds("rig_deflate.mf4"), "HL DL DZ DZ DZ DZ");
    assert_eq!(kinds("rig_transposed.mf4"), "HL DL DZ DZ DZ DZ");
}

#[test]
fn small_files_equal_their_twin() {
    let (_, columns) = twin("small.csv");
    for file in ["small_uncompressed.mf4", "small_deflate.mf4"] {
        let mut reader = open(&fixture(file));
        assert_eq!(reader.info().channels[0].samples, Some(512));
        let (got, _) = read_all(&mut reader, &[0, 1, 2, 3, 4]);
        for k in 0..5 {
            assert_eq!(got[k], columns[k + 1], "{file}: {}", NAMES[k]);
        }
    }
}

#[test]
fn a_subset_in_another_order() {
    let (_, columns) = twin("rig.csv");
    for file in ["rig_uncompressed.mf4", "rig_transposed.mf4"] {
        let mut reader = open(&fixture(file));
        let (got, _) = read_all(&mut reader, &[4, 0, 2]);
        assert_eq!(got[0], columns[5]);
        assert_eq!(got[1], columns[1]);
        assert_eq!(got[2], columns[3]);
    }
}

#[test]
fn linear_conversion_of_i16() {
    let mut reader = open(&fixture("linear.mf4"));
    let ch = reader.info().channels.clone();
    assert_eq!(ch.len(), 1);
    assert_eq!(
        (ch[0].name.as_str(), ch[0].unit.as_str()),
        ("strain", "um/m")
    );
    assert_eq!(ch[0].data_type, "i16 (scaled)");
    assert_eq!(ch[0].sample_rate_hz, Some(1000.0));
    let (names, columns) = twin("linear.csv");
    assert_eq!(names, ["strain"]);
    let (got, _) = read_all(&mut reader, &[0]);
    assert_eq!(got[0], columns[1]);
    // The values are scaled counts, not the raw ones.
    assert!(got[0].iter().all(|v| ((v + 3.5) / 0.125).fract() == 0.0));
    assert!(got[0].iter().any(|v| v.fract() != 0.0));
}

#[test]
fn rational_conversion_of_u16() {
    let mut reader = open(&fixture("rational.mf4"));
    let ch = reader.info().channels.clone();
    assert_eq!(
        (ch[0].name.as_str(), ch[0].unit.as_str()),
        ("pressure", "bar")
    );
    assert_eq!(ch[0].data_type, "u16 (scaled)");
    let (_, columns) = twin("rational.csv");
    let (got, _) = read_all(&mut reader, &[0]);
    assert_eq!(got[0], columns[1]);
}

#[test]
fn two_groups_at_two_rates() {
    let mut reader = open(&fixture("two_rates.mf4"));
    let ch = reader.info().channels.clone();
    let listed: Vec<(&str, &str, &str, Option<u64>)> = ch
        .iter()
        .map(|c| {
            (
                c.group.as_str(),
                c.name.as_str(),
                c.unit.as_str(),
                c.samples,
            )
        })
        .collect();
    assert_eq!(
        listed,
        [
            ("fast", "engine_n", "N", Some(2048)),
            ("fast", "response_m", "m", Some(2048)),
            ("slow", "road_m", "m", Some(1024)),
        ]
    );
    assert_eq!(ch[0].sample_rate_hz, Some(1000.0));
    assert_eq!(ch[1].sample_rate_hz, Some(1000.0));
    assert_eq!(ch[2].sample_rate_hz, Some(500.0));
    assert_eq!(ch[2].qualified_name(), "slow/road_m");
    let (_, fast) = twin("two_rates_fast.csv");
    let (_, slow) = twin("two_rates_slow.csv");
    let (got, _) = read_all(&mut reader, &[2, 0, 1]);
    assert_eq!(got[0], slow[1]);
    assert_eq!(got[1], fast[1]);
    assert_eq!(got[2], fast[2]);
}

#[test]
fn nonuniform_time_is_refused_naming_the_worst_step() {
    let path = fixture("nonuniform.mf4");
    let err = open_err(&path);
    assert!(matches!(err.kind, ErrorKind::NonUniform(_)), "{err}");
    match err.position {
        Position::Binary { sample, .. } => assert_eq!(sample, Some(599)),
        ref p => panic!("{p:?}"),
    }
    let msg = err.to_string();
    assert!(msg.starts_with(&path.display().to_string()), "{msg}");
    assert!(
        msg.contains("'group1'") && msg.contains("sample 599"),
        "{msg}"
    );
    assert!(msg.contains("'time'") && msg.contains("0.0015"), "{msg}");
}

#[test]
fn wrong_magic() {
    let path = fixture("bad_magic.mf4");
    let err = open_err(&path);
    assert!(matches!(err.kind, ErrorKind::BadMagic { .. }), "{err}");
    let msg = err.to_string();
    assert!(msg.starts_with(&path.display().to_string()), "{msg}");
    assert!(msg.contains("byte 0") && msg.contains("MDF"), "{msg}");
}

#[test]
fn truncated_inside_the_data_block() {
    let path = fixture("truncated.mf4");
    let err = open_err(&path);
    assert!(
        matches!(
            err.kind,
            ErrorKind::Truncated {
                complete_samples: 300
            }
        ),
        "{err}"
    );
    // The position is the DT block the end of the file cuts.
    let bytes = std::fs::read(&path).unwrap();
    let (_, dt) = first_data_link(&bytes);
    assert_eq!(&bytes[dt..dt + 4], b"##DT");
    assert_eq!(byte_of(&err), dt as u64);
    let msg = err.to_string();
    assert!(msg.starts_with(&path.display().to_string()) && msg.contains(&format!("byte {dt}")));

    let options = ReadOptions {
        allow_truncated: true,
        ..ReadOptions::default()
    };
    let mut reader = reader::open(&path, &options).unwrap();
    assert!(reader
        .info()
        .channels
        .iter()
        .all(|c| c.samples == Some(300)));
    let (_, columns) = twin("small.csv");
    let (got, _) = read_all(&mut reader, &[0, 1, 2, 3, 4]);
    for k in 0..5 {
        assert_eq!(got[k], columns[k + 1][..300]);
    }
    let warnings = reader.warnings();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("300 of 512"), "{warnings:?}");
}

#[test]
fn broken_dz_block() {
    let path = fixture("broken_dz.mf4");
    let bytes = std::fs::read(&path).unwrap();
    let (_, hl) = first_data_link(&bytes);
    let dl = link(&bytes, hl, 0);
    let second_dz = link(&bytes, dl, 2) as u64;
    // The master scan at open inflates every block, so open already fails.
    let err = open_err(&path);
    assert!(matches!(err.kind, ErrorKind::Corrupt(_)), "{err}");
    assert_eq!(byte_of(&err), second_dz);
    let msg = err.to_string();
    assert!(msg.starts_with(&path.display().to_string()), "{msg}");
    assert!(
        msg.contains("DZ") && msg.contains(&format!("byte {second_dz}")),
        "{msg}"
    );
}

#[test]
fn link_past_the_end_of_the_file() {
    let path = fixture("link_past_eof.mf4");
    let err = open_err(&path);
    assert!(matches!(err.kind, ErrorKind::Corrupt(_)), "{err}");
    let bytes = std::fs::read(&path).unwrap();
    let cg = link(&bytes, link(&bytes, 64, 0), 1);
    let cn = link(&bytes, cg, 1);
    // The position is the link field itself: the CN's name link.
    assert_eq!(byte_of(&err), (cn + 24 + 16) as u64);
    let msg = err.to_string();
    assert!(
        msg.contains("outside the file") && msg.contains("channel name"),
        "{msg}"
    );
}

#[test]
fn mdf3_and_empty_files_are_refused() {
    let mut bytes = std::fs::read(fixture("small_uncompressed.mf4")).unwrap();
    bytes[8..16].copy_from_slice(b"3.30    ");
    let path = temp("v3.mdf", &bytes);
    let err = open_err(&path);
    std::fs::remove_file(&path).unwrap();
    assert!(matches!(err.kind, ErrorKind::Unsupported(_)), "{err}");
    assert!(err.to_string().contains("MDF 3.30"), "{err}");

    let path = temp("empty.mf4", &[]);
    let err = open_err(&path);
    std::fs::remove_file(&path).unwrap();
    assert!(matches!(err.kind, ErrorKind::Empty), "{err}");

    let path = temp("short.mf4", b"MDF     4.1");
    let err = open_err(&path);
    std::fs::remove_file(&path).unwrap();
    assert!(matches!(err.kind, ErrorKind::Corrupt(_)), "{err}");
}

#[test]
fn a_nan_sample_names_channel_sample_and_byte() {
    let mut bytes = std::fs::read(fixture("rig_uncompressed.mf4")).unwrap();
    let (_, dl) = first_data_link(&bytes);
    let dt = link(&bytes, dl, 1);
    // Record 10 of the first DT block: time at byte 0, engine_n at byte 8 (asammdf's order).
    let at = dt + 24 + 10 * 48 + 8;
    bytes[at..at + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    let path = temp("nan.mf4", &bytes);
    let mut reader = open(&path);
    let mut out = vec![Vec::new()];
    let err = reader.next_block(&[0], &mut out).unwrap_err();
    std::fs::remove_file(&path).unwrap();
    assert!(matches!(err.kind, ErrorKind::NotFinite { .. }), "{err}");
    match &err.position {
        Position::Binary {
            byte,
            channel,
            sample,
        } => {
            assert_eq!(*byte, at as u64);
            assert_eq!(channel.as_ref().unwrap().name, "engine_n");
            assert_eq!(channel.as_ref().unwrap().index, 0);
            assert_eq!(*sample, Some(10));
        }
        p => panic!("{p:?}"),
    }
}

/// Rewrites the file's one DL block as a chain of DL blocks of two data blocks each
/// (appended to the file), as writers that add a DL per few blocks leave it.
fn split_dl(bytes: &mut Vec<u8>) {
    let (mut field, mut at) = first_data_link(bytes);
    if &bytes[at..at + 4] == b"##HL" {
        field = at + 24;
        at = link(bytes, at, 0);
    }
    assert_eq!(&bytes[at..at + 4], b"##DL");
    let blocks: Vec<u64> = (1..=4).map(|i| link(bytes, at, i) as u64).collect();
    let sizes: Vec<u64> = blocks
        .iter()
        .map(|&b| {
            let b = b as usize;
            if &bytes[b..b + 4] == b"##DZ" {
                u64_at(bytes, b + 32)
            } else {
                u64_at(bytes, b + 8) - 24
            }
        })
        .collect();
    bytes.resize(bytes.len().next_multiple_of(8), 0);
    let first = bytes.len();
    // Each DL: header, next + 2 data links, flags/count, 2 offsets (no equal length).
    let dl_len = 24 + 3 * 8 + 8 + 2 * 8;
    let mut offset = 0u64;
    for pair in 0..2 {
        let next = if pair == 0 {
            (first + dl_len) as u64
        } else {
            0
        };
        bytes.extend_from_slice(b"##DL\0\0\0\0");
        bytes.extend_from_slice(&(dl_len as u64).to_le_bytes());
        bytes.extend_from_slice(&3u64.to_le_bytes());
        bytes.extend_from_slice(&next.to_le_bytes());
        bytes.extend_from_slice(&blocks[2 * pair].to_le_bytes());
        bytes.extend_from_slice(&blocks[2 * pair + 1].to_le_bytes());
        bytes.extend_from_slice(&[0, 0, 0, 0]);
        bytes.extend_from_slice(&2u32.to_le_bytes());
        for k in 0..2 {
            bytes.extend_from_slice(&offset.to_le_bytes());
            offset += sizes[2 * pair + k];
        }
    }
    bytes[field..field + 8].copy_from_slice(&(first as u64).to_le_bytes());
}

#[test]
fn a_chain_of_dl_blocks() {
    let (_, columns) = twin("rig.csv");
    for file in ["rig_uncompressed.mf4", "rig_transposed.mf4"] {
        let mut bytes = std::fs::read(fixture(file)).unwrap();
        split_dl(&mut bytes);
        let path = temp(&format!("chain-{file}"), &bytes);
        let mut reader = open(&path);
        let (got, _) = read_all(&mut reader, &[0, 1, 2, 3, 4]);
        std::fs::remove_file(&path).unwrap();
        for k in 0..5 {
            assert_eq!(got[k], columns[k + 1], "{file}: {}", NAMES[k]);
        }
    }
}

#[test]
fn a_looping_dl_chain_is_corrupt() {
    let mut bytes = std::fs::read(fixture("rig_uncompressed.mf4")).unwrap();
    split_dl(&mut bytes);
    // Point the second DL's next link back at the first.
    let (_, first) = first_data_link(&bytes);
    let second = link(&bytes, first, 0);
    bytes[second + 24..second + 32].copy_from_slice(&(first as u64).to_le_bytes());
    let path = temp("loop.mf4", &bytes);
    let err = open_err(&path);
    std::fs::remove_file(&path).unwrap();
    assert!(matches!(err.kind, ErrorKind::Corrupt(_)), "{err}");
    assert!(err.to_string().contains("loops"), "{err}");
}

#[test]
fn any_cut_or_flipped_byte_gives_an_error_or_data_never_a_panic() {
    let good = std::fs::read(fixture("small_deflate.mf4")).unwrap();
    let mut cases = Vec::new();
    for cut in (0..good.len()).step_by(97) {
        cases.push(good[..cut].to_vec());
    }
    for at in (0..good.len()).step_by(61) {
        let mut b = good.clone();
        b[at] ^= 0xA5;
        cases.push(b);
    }
    let path = temp("fuzz.mf4", &[]);
    let (mut read, mut refused) = (0, 0);
    for bytes in cases {
        std::fs::write(&path, &bytes).unwrap();
        match reader::open(&path, &ReadOptions::default()) {
            Ok(mut reader) => {
                let all: Vec<usize> = (0..reader.info().channels.len()).collect();
                let mut out = vec![Vec::new(); all.len()];
                loop {
                    match reader.next_block(&all, &mut out) {
                        Ok(true) => {}
                        Ok(false) => {
                            read += 1;
                            break;
                        }
                        Err(e) => {
                            assert!(matches!(e.position, Position::Binary { .. }), "{e}");
                            refused += 1;
                            break;
                        }
                    }
                }
            }
            Err(e) => {
                assert!(e.to_string().starts_with(&path.display().to_string()));
                refused += 1;
            }
        }
    }
    std::fs::remove_file(&path).unwrap();
    // Both outcomes occur: flips inside sample bytes read as other values.
    assert!(read > 0 && refused > 0, "{read} read, {refused} refused");
}

/// Appends `blocks` (DT blocks of the given data) under a new DL at the end of `bytes` and
/// points the first DG's data link at that DL.
fn relink_as_dts(bytes: &mut Vec<u8>, blocks: &[Vec<u8>]) {
    let mut addresses = Vec::new();
    for data in blocks {
        bytes.resize(bytes.len().next_multiple_of(8), 0);
        addresses.push(bytes.len() as u64);
        bytes.extend_from_slice(b"##DT\0\0\0\0");
        bytes.extend_from_slice(&(24 + data.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&0u64.to_le_bytes());
        bytes.extend_from_slice(data);
    }
    bytes.resize(bytes.len().next_multiple_of(8), 0);
    let dl = bytes.len() as u64;
    let n = blocks.len();
    bytes.extend_from_slice(b"##DL\0\0\0\0");
    bytes.extend_from_slice(&((24 + 8 * (n + 1) + 8 + 8 * n) as u64).to_le_bytes());
    bytes.extend_from_slice(&((n + 1) as u64).to_le_bytes());
    bytes.extend_from_slice(&0u64.to_le_bytes());
    for a in &addresses {
        bytes.extend_from_slice(&a.to_le_bytes());
    }
    bytes.extend_from_slice(&[0, 0, 0, 0]);
    bytes.extend_from_slice(&(n as u32).to_le_bytes());
    let mut offset = 0u64;
    for data in blocks {
        bytes.extend_from_slice(&offset.to_le_bytes());
        offset += data.len() as u64;
    }
    let (field, _) = first_data_link(bytes);
    bytes[field..field + 8].copy_from_slice(&dl.to_le_bytes());
}

/// The record bytes of small_uncompressed.mf4 (one DT block), and the file.
fn small_records() -> (Vec<u8>, Vec<u8>) {
    let bytes = std::fs::read(fixture("small_uncompressed.mf4")).unwrap();
    let (_, dt) = first_data_link(&bytes);
    assert_eq!(&bytes[dt..dt + 4], b"##DT");
    let len = u64_at(&bytes, dt + 8) as usize;
    (bytes[dt + 24..dt + len].to_vec(), bytes)
}

#[test]
fn records_straddling_data_blocks() {
    let (records, mut bytes) = small_records();
    assert_eq!(records.len(), 512 * 48);
    // Cuts inside records: 1000 = 20 records + 40 bytes, then 7 bytes, then the rest.
    let blocks = vec![
        records[..1000].to_vec(),
        records[1000..1007].to_vec(),
        records[1007..].to_vec(),
    ];
    relink_as_dts(&mut bytes, &blocks);
    let path = temp("straddle.mf4", &bytes);
    let mut reader = open(&path);
    let (got, _) = read_all(&mut reader, &[0, 1, 2, 3, 4]);
    std::fs::remove_file(&path).unwrap();
    let (_, columns) = twin("small.csv");
    for k in 0..5 {
        assert_eq!(got[k], columns[k + 1], "{}", NAMES[k]);
    }
}

#[test]
fn records_with_a_record_id_byte() {
    let (records, mut bytes) = small_records();
    let mut with_id = Vec::new();
    for record in records.chunks_exact(48) {
        with_id.push(1u8);
        with_id.extend_from_slice(record);
    }
    relink_as_dts(&mut bytes, &[with_id]);
    let dg = link(&bytes, 64, 0);
    bytes[dg + 24 + 4 * 8] = 1; // dg_rec_id_size
    let path = temp("record-id.mf4", &bytes);
    let mut reader = open(&path);
    assert_eq!(reader.info().channels[0].sample_rate_hz, Some(1000.0));
    let (got, _) = read_all(&mut reader, &[3, 1]);
    std::fs::remove_file(&path).unwrap();
    let (_, columns) = twin("small.csv");
    assert_eq!(got[0], columns[4]);
    assert_eq!(got[1], columns[2]);
}

#[test]
fn an_unsorted_data_group_is_refused() {
    let mut bytes = std::fs::read(fixture("two_rates.mf4")).unwrap();
    let dg1 = link(&bytes, 64, 0);
    let dg2 = link(&bytes, dg1, 0);
    let cg1 = link(&bytes, dg1, 1);
    let cg2 = link(&bytes, dg2, 1);
    // Both channel groups in the first data group, with 1-byte record IDs.
    bytes[cg1 + 24..cg1 + 32].copy_from_slice(&(cg2 as u64).to_le_bytes());
    bytes[dg1 + 24 + 4 * 8] = 1;
    let path = temp("unsorted.mf4", &bytes);
    let err = open_err(&path);
    std::fs::remove_file(&path).unwrap();
    assert!(matches!(err.kind, ErrorKind::Unsupported(_)), "{err}");
    assert_eq!(byte_of(&err), dg1 as u64);
    assert!(err.to_string().contains("unsorted"), "{err}");
}

#[test]
fn table_conversions_equal_asammdf_and_text_ones_say_why_they_are_skipped() {
    let mut reader = open(&fixture("conversions.mf4"));
    let info = reader.info().clone();
    let names: Vec<&str> = info.channels.iter().map(|c| c.name.as_str()).collect();
    let (twin_names, columns) = twin("conversions.csv");
    assert_eq!(names, twin_names);
    assert_eq!(names, ["x", "tabi_c", "tab_gear", "rtab_f", "rtab_i"]);
    let (got, _) = read_all(&mut reader, &[0, 1, 2, 3, 4]);
    for (k, name) in names.iter().enumerate() {
        assert_eq!(got[k].len(), 240, "{name}");
        for (n, (g, w)) in got[k].iter().zip(&columns[k + 1]).enumerate() {
            assert_eq!(g.to_bits(), w.to_bits(), "{name}[{n}]: {g} vs {w}");
        }
    }
    // The tables' ends and ties: clamped ends, a tie to the lower key, gaps to the default.
    assert_eq!(got[1][0], -40.0);
    assert_eq!(got[1][239], 150.0);
    assert_eq!(got[2][5], 1.0, "raw 5 lies half-way between keys 0 and 10");
    assert_eq!(got[2][31], 5.0, "raw 31 is nearer key 40");
    assert!(got[3].contains(&99.0) && got[4].contains(&-7.0));
    let skipped: Vec<&str> = info
        .metadata
        .iter()
        .filter(|(k, _)| k == "skipped channel")
        .map(|(_, v)| v.as_str())
        .collect();
    assert_eq!(skipped.len(), 3, "{skipped:?}");
    assert!(skipped[0].starts_with("conv/state: value-to-text conversion"));
    assert!(skipped[1].starts_with("conv/band: value-range-to-text conversion"));
    assert!(skipped[2].starts_with("conv/alg: algebraic conversion"));
}

#[test]
fn a_skipped_channel_asked_for_is_refused_with_its_reason() {
    let options = crate::OpenOptions::default();
    let record = crate::open(&fixture("conversions.mf4"), &options).unwrap();
    for key in ["state", "conv/state"] {
        let err = record.column(key).unwrap_err();
        assert!(
            matches!(&err.kind, ErrorKind::Skipped { channel, reason }
                if &**channel == key && reason.starts_with("value-to-text conversion")),
            "{err}"
        );
        assert!(
            err.to_string().contains("is skipped: value-to-text"),
            "{err}"
        );
    }
    let err = record.column("nope").unwrap_err();
    assert!(matches!(err.kind, ErrorKind::Channel(_)), "{err}");
    assert_eq!(record.column("rtab_i").unwrap(), 4);
}

#[test]
fn group_start_times_are_the_time_masters_first_stamps() {
    let reader = open(&fixture("offsets.mf4"));
    let starts: Vec<Option<f64>> = (0..3).map(|c| reader.start_time_s(c)).collect();
    // asammdf's own time stamps, as the fixture script wrote and checked them.
    assert_eq!(starts, [Some(0.0), Some(0.05e-3), Some(0.28e-3)]);
}

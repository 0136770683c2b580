//! The seeking readers over bytes in memory: the same info, the same samples bit for bit and
//! the same errors as over the file.

use crate::common::rig_fixture;
use miso_records::{Format, OpenOptions, ReadOptions, Recording};
use std::io::Cursor;

/// Every sample of every channel, block by block, or the first error's message.
fn drain(recording: &mut dyn Recording) -> Result<Vec<Vec<u64>>, String> {
    let channels: Vec<usize> = (0..recording.info().channels.len()).collect();
    let mut out = vec![Vec::new(); channels.len()];
    while recording
        .next_block(&channels, &mut out)
        .map_err(|e| e.to_string())?
    {}
    Ok(out
        .iter()
        .map(|c| c.iter().map(|v| v.to_bits()).collect())
        .collect())
}

#[test]
fn bytes_read_as_the_file_does() {
    let files = [
        ("tdms", "rig.tdms", Format::Tdms),
        ("tdms", "interleaved.tdms", Format::Tdms),
        ("tdms", "types_be.tdms", Format::Tdms),
        ("tdms", "truncated.tdms", Format::Tdms),
        ("tdms", "bad_magic.tdms", Format::Tdms),
        ("mdf4", "rig_deflate.mf4", Format::Mdf4),
        ("mdf4", "conversions.mf4", Format::Mdf4),
        ("mdf4", "broken_dz.mf4", Format::Mdf4),
        ("uff", "rig_ascii.uff", Format::Uff),
        ("uff", "rig_binary.uff", Format::Uff),
        ("uff", "not_a_number.uff", Format::Uff),
    ];
    for (dir, name, format) in files {
        let path = rig_fixture(dir, name);
        let bytes = std::fs::read(&path).unwrap();
        let options = ReadOptions::default();
        let from_file = miso_records::open_recording(&path, format, &options);
        let from_bytes = miso_records::read_recording(&path, Cursor::new(bytes), format, &options);
        match (from_file, from_bytes) {
            (Ok(mut file), Ok(mut bytes)) => {
                assert_eq!(file.info(), bytes.info(), "{name}");
                assert_eq!(drain(&mut file), drain(&mut bytes), "{name}");
                assert_eq!(file.warnings(), bytes.warnings(), "{name}");
            }
            (Err(file), Err(bytes)) => assert_eq!(file.to_string(), bytes.to_string(), "{name}"),
            (file, bytes) => panic!("{name}: {:?} vs {:?}", file.is_ok(), bytes.is_ok()),
        }
    }
}

#[test]
fn a_record_from_bytes_is_the_record_from_the_file() {
    let path = rig_fixture("mdf4", "offsets.mf4");
    let options = OpenOptions::default();
    let mut file = miso_records::open(&path, &options).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let mut memory = miso_records::read(&path, Cursor::new(bytes), &options).unwrap();
    assert_eq!(file.info().names, memory.info().names);
    loop {
        // Debug shows every f64 in its shortest round-trip form: equal text, equal bits.
        let a = file.next_batch().unwrap().map(|b| format!("{b:?}"));
        let b = memory.next_batch().unwrap().map(|b| format!("{b:?}"));
        assert_eq!(a, b);
        if a.is_none() {
            break;
        }
    }
    assert_eq!(file.warnings(), memory.warnings());
    // A MATLAB file is read from its path only.
    let mat = rig_fixture("mat", "nan.mat");
    let err = miso_records::read_recording(
        &mat,
        Cursor::new(Vec::new()),
        Format::Mat,
        &ReadOptions::default(),
    )
    .err()
    .unwrap();
    assert!(
        err.to_string().contains("not supported: reading a"),
        "{err}"
    );
}

/// Every batch of `record` in Debug form (each f64 in its shortest round-trip text: equal
/// text, equal bits), or the first error's message.
fn batches(record: &mut dyn miso_records::RecordSource) -> Result<Vec<String>, String> {
    let mut all = Vec::new();
    while let Some(batch) = record.next_batch().map_err(|e| e.to_string())? {
        all.push(format!("{batch:?}"));
    }
    Ok(all)
}

#[test]
fn wav_and_raw_bytes_read_as_the_file_does() {
    let dir = tempfile::tempdir().unwrap();
    let samples: Vec<f64> = (0..3000).map(|k| (k as f64 * 0.37).sin()).collect();
    let f32_bytes: Vec<u8> = samples
        .iter()
        .flat_map(|&v| (v as f32).to_le_bytes())
        .collect();
    let f64_bytes: Vec<u8> = samples.iter().flat_map(|&v| v.to_le_bytes()).collect();
    let mut cut = f64_bytes.clone();
    cut.truncate(cut.len() - 5);
    let mut not_finite = f64_bytes.clone();
    not_finite[8 * 1001..8 * 1002].copy_from_slice(&f64::NAN.to_le_bytes());
    let raw = |format, channels| OpenOptions {
        format: Some(format),
        channels: Some(channels),
        read: ReadOptions {
            fs: Some(500.0),
            ..ReadOptions::default()
        },
        ..OpenOptions::default()
    };
    let mut cases: Vec<(String, Vec<u8>, OpenOptions)> = vec![
        ("a.f32".into(), f32_bytes, raw(Format::F32, 3)),
        ("a.f64".into(), f64_bytes.clone(), raw(Format::F64, 2)),
        ("wrong_count.f64".into(), f64_bytes, raw(Format::F64, 7)),
        ("cut.f64".into(), cut, raw(Format::F64, 2)),
        ("nan.f64".into(), not_finite, raw(Format::F64, 2)),
        ("empty.f64".into(), Vec::new(), raw(Format::F64, 2)),
    ];
    for name in ["scipy_f64.wav", "scipy_i16.wav", "sf_f32_ext.wav"] {
        let bytes = std::fs::read(rig_fixture("wav", name)).unwrap();
        cases.push((name.into(), bytes.clone(), OpenOptions::default()));
        let mut short = bytes;
        short.truncate(short.len() / 2);
        cases.push((format!("short_{name}"), short, OpenOptions::default()));
    }
    let mut read = Vec::new();
    for (name, bytes, options) in cases {
        let path = dir.path().join(&name);
        std::fs::write(&path, &bytes).unwrap();
        let from_file = miso_records::open(&path, &options);
        let from_bytes = miso_records::read(&path, Cursor::new(bytes), &options);
        match (from_file, from_bytes) {
            (Ok(mut file), Ok(mut memory)) => {
                assert_eq!(file.file_info(), memory.file_info(), "{name}");
                assert_eq!(batches(&mut *file), batches(&mut *memory), "{name}");
                assert_eq!(file.warnings(), memory.warnings(), "{name}");
                read.push(name);
            }
            (Err(file), Err(memory)) => {
                assert_eq!(file.to_string(), memory.to_string(), "{name}")
            }
            (file, memory) => panic!("{name}: {:?} vs {:?}", file.is_ok(), memory.is_ok()),
        }
    }
    // The readable ones were read (the others refused alike, each with its message).
    assert_eq!(
        read,
        [
            "a.f32",
            "a.f64",
            "nan.f64",
            "scipy_f64.wav",
            "scipy_i16.wav",
            "sf_f32_ext.wav"
        ]
    );
}

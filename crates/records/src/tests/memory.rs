//! The seeking readers over bytes in memory: the same info, the same samples bit for bit and
//! the same errors as over the file.

use super::common::rig_fixture;
use crate::{Format, OpenOptions, ReadOptions, Recording};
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
        ("mat", "rig_v5.mat", Format::Mat),
        ("mat", "rig_v5_compressed.mat", Format::Mat),
        ("mat", "rig_single_be.mat", Format::Mat),
        ("mat", "rig_v73.mat", Format::Mat),
        ("mat", "rig_v73_matrix.mat", Format::Mat),
        ("mat", "rate_v73_locale.mat", Format::Mat),
        ("mat", "truncated_v5_compressed.mat", Format::Mat),
        ("mat", "truncated_v73.mat", Format::Mat),
        ("mat", "broken_zlib.mat", Format::Mat),
        ("mat", "bad_header.mat", Format::Mat),
    ];
    for (dir, name, format) in files {
        let path = rig_fixture(dir, name);
        let bytes = std::fs::read(&path).unwrap();
        let options = ReadOptions::default();
        let from_file = crate::open_recording(&path, format, &options);
        let from_bytes = crate::read_recording(&path, Cursor::new(bytes), format, &options);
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
    let mut file = crate::open(&path, &options).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let mut memory = crate::read(&path, Cursor::new(bytes), &options).unwrap();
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
}

/// Every batch of `record` in Debug form (each f64 in its shortest round-trip text: equal
/// text, equal bits), or the first error's message.
fn batches(record: &mut dyn crate::RecordSource) -> Result<Vec<String>, String> {
    let mut all = Vec::new();
    while let Some(batch) = record.next_batch().map_err(|e| e.to_string())? {
        all.push(format!("{batch:?}"));
    }
    Ok(all)
}

#[test]
fn wav_raw_and_csv_bytes_read_as_the_file_does() {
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
    let csv = |text: &str| text.as_bytes().to_vec();
    let csv_cases = [
        ("plain.csv", csv("x,y\n1,2\n3,4.5\n-6e-3,7\n")),
        ("timed.csv", csv("time_s,x\n0,1\n0.01,2\n0.02,3\n")),
        ("units.csv", csv("x,y\nV,N\n1,2\n3,4\n")),
        ("comma.csv", csv("x;y\n1,5;2\n3;-0,25\n")),
        ("bad.csv", csv("x,y\n1,2\n3,oops\n")),
        ("header_only.csv", csv("x,y\n")),
    ];
    for (name, bytes) in csv_cases {
        cases.push((name.into(), bytes, OpenOptions::default()));
    }
    let mut read = Vec::new();
    for (name, bytes, options) in cases {
        let path = dir.path().join(&name);
        std::fs::write(&path, &bytes).unwrap();
        let from_file = crate::open(&path, &options);
        let from_bytes = crate::read(&path, Cursor::new(bytes), &options);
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
    // The readable ones were opened (the others refused alike, each with its message; a
    // bad value or a header without rows fails at its batch, alike too).
    assert_eq!(
        read,
        [
            "a.f32",
            "a.f64",
            "nan.f64",
            "scipy_f64.wav",
            "scipy_i16.wav",
            "sf_f32_ext.wav",
            "plain.csv",
            "timed.csv",
            "units.csv",
            "comma.csv",
            "bad.csv",
            "header_only.csv"
        ]
    );
}

#[test]
fn columns_in_memory_stream_as_the_same_columns_in_a_csv_file() {
    use crate::{ErrorKind, Frames, MemorySource, RecordSource};
    let rows = 70_000; // more than one batch
    let names: Vec<String> = ["time_s", "a_m", "b_n"].map(String::from).to_vec();
    let columns: Vec<Vec<f64>> = vec![
        (0..rows).map(|k| k as f64 / 8.0).collect(),
        (0..rows).map(|k| (k as f64 * 0.1).sin()).collect(),
        (0..rows).map(|k| (k % 13) as f64 - 6.5).collect(),
    ];
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("same.csv");
    let mut text = names.join(",") + "\n";
    for k in 0..rows {
        // Debug gives each f64's shortest round-trip text: the CSV holds the same values.
        let row: Vec<String> = columns.iter().map(|c| format!("{:?}", c[k])).collect();
        text.push_str(&(row.join(",") + "\n"));
    }
    std::fs::write(&path, text).unwrap();
    let mut file = crate::open(&path, &OpenOptions::default()).unwrap();
    let mut memory = MemorySource::new("<data>", names.clone(), columns.clone()).unwrap();
    assert_eq!(memory.time_column(), Some(0));
    assert_eq!(file.time_column(), memory.time_column());
    let gather = |record: &mut dyn RecordSource| {
        let mut all = vec![Vec::new(); 3];
        while let Some(pieces) = record.next_batch().unwrap() {
            for piece in pieces {
                for (column, values) in all.iter_mut().zip(&piece.columns) {
                    column.extend_from_slice(values);
                }
            }
        }
        all
    };
    let from_file = gather(&mut *file);
    assert_eq!(from_file, columns);
    assert_eq!(gather(&mut memory), from_file);
    // The same columns as the rows of a C-ordered array, in batches and whole.
    let frames: Vec<f64> = (0..rows)
        .flat_map(|k| columns.iter().map(move |c| c[k]))
        .collect();
    let width = names.len();
    let held = Frames { frames, width };
    let mut of_frames = MemorySource::new("<array>", names.clone(), held.clone()).unwrap();
    assert_eq!(of_frames.time_column(), Some(0));
    assert_eq!(gather(&mut of_frames), from_file);
    let mut whole = MemorySource::new("<array>", names.clone(), held).unwrap();
    match whole.take_held() {
        Some(crate::Held::Frames { frames, width: 3 }) => {
            assert_eq!(frames.len(), 3 * rows);
            assert_eq!(frames[3 * 69_999 + 1], columns[1][69_999]);
        }
        other => panic!("not the frames held: {other:?}"),
    }
    assert!(whole.take_held().is_none(), "taken once");
    assert!(
        whole.next_batch().unwrap().is_none(),
        "taken whole, counted as read"
    );
    assert_eq!(memory.info().rows, rows);
    assert_eq!(memory.info().names, file.info().names);
    // Renamed, at a stated rate, with no time column.
    let mut renamed = MemorySource::new("<data>", names.clone(), columns.clone())
        .unwrap()
        .with_time_column(None)
        .with_rate(8.0);
    let new: Vec<String> = ["t0", "x", "y"].map(String::from).to_vec();
    renamed.rename(&new).unwrap();
    assert_eq!(renamed.info().names, new);
    assert_eq!(renamed.time_column(), None);
    assert_eq!(renamed.file_info().channels.len(), 3);
    assert_eq!(renamed.file_info().channels[2].sample_rate_hz, Some(8.0));
    let err = renamed.rename(&new[..2]).unwrap_err();
    assert!(
        matches!(
            err.kind,
            ErrorKind::NameCount {
                given: 2,
                found: 3,
                ..
            }
        ),
        "{err}"
    );
    // Refused: names not one per column, columns of different lengths, no rows.
    let err = MemorySource::new("<data>", names[..2].to_vec(), columns.clone())
        .err()
        .unwrap();
    assert!(matches!(err.kind, ErrorKind::NameCount { .. }), "{err}");
    let mut short = columns.clone();
    short[2].pop();
    let err = MemorySource::new("<data>", names.clone(), short)
        .err()
        .unwrap();
    assert_eq!(
        err.to_string(),
        format!(
            "<data>: column 'b_n' has {} rows, the first column {rows}",
            rows - 1
        )
    );
    let mut empty = MemorySource::new("<data>", names, vec![Vec::new(); 3]).unwrap();
    let err = empty.next_batch().err().unwrap();
    assert!(matches!(err.kind, ErrorKind::Empty), "{err}");
}

//! The MATLAB reader against files written by scipy.io.savemat and h5py
//! (tests/data/rig/generate_mat.py), and their CSV twins.

use crate::{ErrorKind, Position, ReadError, ReadOptions, Recording};
use std::path::{Path, PathBuf};

/// The MATLAB reader as the crate opens it: through [`crate::rig::open_recording`].
mod reader {
    use crate::{Format, ReadOptions, Recording, Result};
    use std::path::Path;

    pub type Reader = Box<dyn Recording>;

    pub fn open(path: &Path, options: &ReadOptions) -> Result<Reader> {
        crate::open_recording(path, Format::Mat, options)
    }
}

fn fixture(name: &str) -> PathBuf {
    super::common::rig_fixture("mat", name)
}

/// Header names (without time_s) and columns of a CSV twin.
fn twin(name: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    super::common::read_twin(&fixture(name))
}

fn open(name: &str) -> reader::Reader {
    reader::open(&fixture(name), &ReadOptions::default()).unwrap()
}

fn open_err(name: &str, options: &ReadOptions) -> ReadError {
    match reader::open(&fixture(name), options) {
        Ok(_) => panic!("{name} opened"),
        Err(e) => e,
    }
}

/// Every sample of `channels`, block by block.
fn read_all(r: &mut dyn Recording, channels: &[usize]) -> Result<Vec<Vec<f64>>, ReadError> {
    let mut out = vec![Vec::new(); channels.len()];
    let mut calls = 0;
    while r.next_block(channels, &mut out)? {
        calls += 1;
        assert!(calls < 100_000, "next_block does not end");
    }
    let before: Vec<usize> = out.iter().map(Vec::len).collect();
    assert!(!r.next_block(channels, &mut out)?, "data after the end");
    assert_eq!(before, out.iter().map(Vec::len).collect::<Vec<_>>());
    Ok(out)
}

fn index_of(r: &reader::Reader, name: &str) -> usize {
    r.info()
        .channels
        .iter()
        .position(|c| c.name == name)
        .unwrap_or_else(|| panic!("no channel {name}"))
}

fn meta<'a>(r: &'a reader::Reader, key: &str) -> Vec<&'a str> {
    r.info()
        .metadata
        .iter()
        .filter(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
        .collect()
}

/// The file's channels are the twin's (by name, any order) and hold its values exactly.
fn assert_matches_twin(
    file: &str,
    twin_name: &str,
    format: &str,
    types: &[&str],
) -> reader::Reader {
    let mut r = open(file);
    let (names, cols) = twin(twin_name);
    let info = r.info().clone();
    assert_eq!(info.format, format);
    assert_eq!(info.channels.len(), names.len(), "{file}: channels");
    let mut got_names: Vec<&str> = info.channels.iter().map(|c| c.name.as_str()).collect();
    let mut want_names: Vec<&str> = names.iter().map(String::as_str).collect();
    got_names.sort();
    want_names.sort();
    assert_eq!(got_names, want_names);
    for (k, c) in info.channels.iter().enumerate() {
        assert_eq!(c.group, "");
        assert_eq!(c.unit, "");
        assert_eq!(c.sample_rate_hz, Some(1000.0), "{file}: {}", c.name);
        assert_eq!(c.samples, Some(cols[0].len() as u64));
        let want = types.get(k).or(types.first()).unwrap();
        assert_eq!(c.data_type, *want, "{file}: {}", c.name);
    }
    let all: Vec<usize> = (0..info.channels.len()).collect();
    let got = read_all(&mut r, &all).unwrap();
    for (k, c) in info.channels.iter().enumerate() {
        let t = names.iter().position(|n| *n == c.name).unwrap();
        assert!(
            got[k] == cols[t],
            "{file}: channel {} differs from the twin",
            c.name
        );
    }
    assert!(r.warnings().is_empty());
    let header = meta(&r, "header");
    assert_eq!(header.len(), 1);
    assert!(
        header[0].starts_with(&format!("MATLAB {}", &format[5..])),
        "{header:?}"
    );
    r
}

#[test]
fn v5_vectors_equal_their_twin() {
    let r = assert_matches_twin("rig_v5.mat", "rig.csv", "MAT v5", &["f64"]);
    let names: Vec<&str> = r.info().channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        ["engine_n", "road_m", "roll_rad", "torque_nm", "response_m"]
    );
    assert_eq!(meta(&r, "fs"), ["1000"]);
    assert_eq!(meta(&r, "skipped"), ["comment (char)", "notes (cell)"]);
}

#[test]
fn v5_compressed_vectors_equal_their_twin() {
    let r = assert_matches_twin("rig_v5_compressed.mat", "rig.csv", "MAT v5", &["f64"]);
    assert_eq!(meta(&r, "skipped"), ["z (complex double)", "meta (struct)"]);
}

#[test]
fn v5_matrix_columns_are_channels() {
    let r = assert_matches_twin("rig_matrix.mat", "rig_matrix.csv", "MAT v5", &["f64"]);
    assert_eq!(r.info().channels[0].name, "X_1");
    assert_eq!(r.info().channels[4].name, "X_5");
}

#[test]
fn v5_compressed_wide_matrix_rows_are_channels() {
    let r = assert_matches_twin("rig_matrix_rows.mat", "rig_matrix.csv", "MAT v5", &["f64"]);
    assert_eq!(r.info().channels[2].name, "X_3");
}

#[test]
fn v5_single_and_integer_classes() {
    let r = assert_matches_twin(
        "rig_single.mat",
        "rig_single.csv",
        "MAT v5",
        &["f32", "i16"],
    );
    assert_eq!(meta(&r, "Fs"), ["1000"]);
}

#[test]
fn v5_big_endian() {
    let r = assert_matches_twin(
        "rig_single_be.mat",
        "rig_single.csv",
        "MAT v5",
        &["f32", "i16"],
    );
    assert_eq!(meta(&r, "Fs"), ["1000"]);
}

#[test]
fn v73_vectors_equal_their_twin() {
    let r = assert_matches_twin("rig_v73.mat", "rig.csv", "MAT v7.3", &["f64"]);
    assert_eq!(meta(&r, "skipped"), ["comment (char)"]);
    assert_eq!(meta(&r, "fs"), ["1000"]);
}

#[test]
fn v73_chunked_matrix_equals_its_twin() {
    assert_matches_twin("rig_v73_matrix.mat", "rig_matrix.csv", "MAT v7.3", &["f64"]);
}

#[test]
fn a_subset_in_another_order() {
    for (file, twin_name, pick) in [
        (
            "rig_v5.mat",
            "rig.csv",
            ["response_m", "engine_n", "roll_rad"],
        ),
        (
            "rig_v5_compressed.mat",
            "rig.csv",
            ["torque_nm", "road_m", "engine_n"],
        ),
        ("rig_matrix.mat", "rig_matrix.csv", ["X_4", "X_2", "X_5"]),
        (
            "rig_matrix_rows.mat",
            "rig_matrix.csv",
            ["X_5", "X_1", "X_3"],
        ),
        (
            "rig_v73.mat",
            "rig.csv",
            ["torque_nm", "engine_n", "roll_rad"],
        ),
        (
            "rig_v73_matrix.mat",
            "rig_matrix.csv",
            ["X_5", "X_2", "X_1"],
        ),
    ] {
        let mut r = open(file);
        let (names, cols) = twin(twin_name);
        let idx: Vec<usize> = pick.iter().map(|n| index_of(&r, n)).collect();
        let got = read_all(&mut r, &idx).unwrap();
        for (k, n) in pick.iter().enumerate() {
            let t = names.iter().position(|x| x == n).unwrap();
            assert!(got[k] == cols[t], "{file}: {n}");
        }
    }
}

#[test]
fn blocks_are_bounded_and_the_same_channel_twice_gets_the_same_samples() {
    let mut r = open("rig_v5_compressed.mat");
    let e = index_of(&r, "engine_n");
    let mut out = vec![Vec::new(), Vec::new()];
    let mut blocks = 0;
    while r.next_block(&[e, e], &mut out).unwrap() {
        blocks += 1;
    }
    assert!(blocks >= 1);
    assert_eq!(out[0].len(), 4096);
    assert_eq!(out[0], out[1]);
    // A chunked dataset hands out a chunk's worth at a time.
    let mut r = open("rig_v73.mat");
    let roll = index_of(&r, "roll_rad");
    let mut out = vec![Vec::new()];
    assert!(r.next_block(&[roll], &mut out).unwrap());
    assert_eq!(out[0].len(), 1024);
}

#[test]
fn the_rate_option() {
    let path = fixture("rig_v5.mat");
    let given = ReadOptions {
        fs: Some(1000.5),
        ..Default::default()
    };
    let r = reader::open(&path, &given).unwrap();
    assert_eq!(r.info().channels[0].sample_rate_hz, Some(1000.5));
    let far = ReadOptions {
        fs: Some(2000.0),
        ..Default::default()
    };
    let err = open_err("rig_v5.mat", &far);
    assert!(matches!(err.kind, ErrorKind::Option(_)), "{err}");
    assert!(err.to_string().contains("rig_v5.mat"), "{err}");
    // No fs variable: no rate unless given.
    let x = reader::open(&fixture("nan.mat"), &ReadOptions::default()).unwrap();
    assert_eq!(x.info().channels[0].sample_rate_hz, None);
    let x = reader::open(&fixture("nan.mat"), &far).unwrap();
    assert_eq!(x.info().channels[0].sample_rate_hz, Some(2000.0));
}

#[test]
fn a_wrong_header_is_bad_magic() {
    let err = open_err("bad_header.mat", &ReadOptions::default());
    assert!(matches!(err.kind, ErrorKind::BadMagic { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("bad_header.mat") && msg.contains("byte 0"),
        "{msg}"
    );
}

/// The first `n` samples of the twin's channel `name`.
fn twin_prefix(twin_name: &str, name: &str, n: usize) -> Vec<f64> {
    let (names, cols) = twin(twin_name);
    let t = names.iter().position(|x| x == name).unwrap();
    cols[t][..n].to_vec()
}

fn check_truncated(file: &str, expect: Option<u64>, names: &[&str]) {
    let err = open_err(file, &ReadOptions::default());
    let ErrorKind::Truncated { complete_samples } = err.kind else {
        panic!("{file}: {err}");
    };
    if let Some(n) = expect {
        assert_eq!(complete_samples, n, "{file}");
    }
    assert!(
        complete_samples > 0 && complete_samples < 256,
        "{file}: {complete_samples}"
    );
    let len = std::fs::metadata(fixture(file)).unwrap().len();
    let msg = err.to_string();
    assert!(
        msg.contains(file) && msg.contains(&format!("byte {len}")),
        "{msg}"
    );
    let Position::Binary { channel, .. } = &err.position else {
        panic!("{file}: position {:?}", err.position);
    };
    assert_eq!(channel.as_ref().unwrap().name, *names.last().unwrap());

    let options = ReadOptions {
        allow_truncated: true,
        ..Default::default()
    };
    let mut r = reader::open(&fixture(file), &options).unwrap();
    let got_names: Vec<&str> = r.info().channels.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(got_names, names, "{file}");
    for c in &r.info().channels {
        assert_eq!(c.samples, Some(complete_samples));
    }
    let all: Vec<usize> = (0..names.len()).collect();
    let got = read_all(&mut r, &all).unwrap();
    for (k, n) in names.iter().enumerate() {
        assert!(
            got[k] == twin_prefix("rig.csv", n, complete_samples as usize),
            "{file}: {n}"
        );
    }
    let warnings = r.warnings();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains(&format!("{complete_samples} complete samples")));
}

#[test]
fn truncated_v5_data() {
    check_truncated(
        "truncated_v5.mat",
        Some(100),
        &["engine_n", "road_m", "roll_rad"],
    );
}

#[test]
fn truncated_v5_compressed_data() {
    check_truncated(
        "truncated_v5_compressed.mat",
        None,
        &["engine_n", "road_m", "roll_rad"],
    );
}

#[test]
fn truncated_v73_data() {
    // The datasets come in name order: engine_n, road_m (the cut one).
    check_truncated("truncated_v73.mat", Some(100), &["engine_n", "road_m"]);
}

#[test]
fn a_broken_zlib_stream_is_corrupt() {
    let path = fixture("broken_zlib.mat");
    let err = match reader::open(&path, &ReadOptions::default()) {
        Err(e) => e,
        Ok(mut r) => {
            let all: Vec<usize> = (0..r.info().channels.len()).collect();
            read_all(&mut r, &all).expect_err("the broken stream reads")
        }
    };
    assert!(matches!(err.kind, ErrorKind::Corrupt(_)), "{err}");
    let Position::Binary { byte, .. } = err.position else {
        panic!("{err}");
    };
    // road_m's stream is the third element (after fs and engine_n).
    assert!(
        byte > 128 && byte < std::fs::metadata(&path).unwrap().len(),
        "{err}"
    );
    assert!(err.to_string().contains("broken_zlib.mat"), "{err}");
}

#[test]
fn an_element_size_past_the_end_is_corrupt() {
    let err = open_err("size_past_end.mat", &ReadOptions::default());
    assert!(matches!(err.kind, ErrorKind::Corrupt(_)), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("size_past_end.mat") && msg.contains("past the end"),
        "{msg}"
    );
    let Position::Binary { byte, .. } = err.position else {
        panic!("{err}");
    };
    // The tag of road_m: after the header, fs (64 bytes with its name) and engine_n.
    let bytes = std::fs::read(fixture("size_past_end.mat")).unwrap();
    assert_eq!(
        &bytes[byte as usize + 4..byte as usize + 8],
        &0x7fff_fff0u32.to_le_bytes()
    );
}

#[test]
fn a_nan_sample_names_channel_and_sample() {
    let mut r = open("nan.mat");
    let err = read_all(&mut r, &[0]).unwrap_err();
    assert!(matches!(err.kind, ErrorKind::NotFinite { .. }), "{err}");
    let Position::Binary {
        channel, sample, ..
    } = &err.position
    else {
        panic!("{err}");
    };
    assert_eq!(channel.as_ref().unwrap().name, "x");
    assert_eq!(*sample, Some(17));
}

#[test]
fn channel_indices_are_checked() {
    let mut r = open("rig_v5.mat");
    let mut out = vec![Vec::new()];
    let err = r.next_block(&[5], &mut out).unwrap_err();
    assert!(matches!(err.kind, ErrorKind::Channel(_)), "{err}");
}

/// Open and read everything; any error is fine, a panic or a hang is not.
fn survive(path: &Path) {
    let options = ReadOptions {
        allow_truncated: true,
        ..Default::default()
    };
    if let Ok(mut r) = reader::open(path, &options) {
        let all: Vec<usize> = (0..r.info().channels.len()).collect();
        let _ = read_all(&mut r, &all);
    }
}

#[test]
fn cut_and_damaged_files_never_panic() {
    const ROUNDS: usize = 150;
    let dir = std::env::temp_dir().join(format!("miso-mat-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let tmp = dir.join("x.mat");
    for file in [
        "truncated_v5.mat",
        "truncated_v5_compressed.mat",
        "nan.mat",
        "rig_single.mat",
        "truncated_v73.mat",
        "rig_v73.mat",
        "rig_v5_compressed.mat",
    ] {
        let good = std::fs::read(fixture(file)).unwrap();
        let step = (good.len() / 150).max(1);
        for cut in (0..good.len()).step_by(step) {
            std::fs::write(&tmp, &good[..cut]).unwrap();
            survive(&tmp);
        }
        let mut state = 0x2545_f491_u32;
        for _ in 0..ROUNDS {
            let mut bad = good.clone();
            for _ in 0..3 {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                let at = 128 + state as usize % (bad.len() - 128);
                bad[at] = (state >> 8) as u8;
            }
            std::fs::write(&tmp, &bad).unwrap();
            survive(&tmp);
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_rate_comes_from_a_rate_scalar_or_a_time_vector_and_info_says_which() {
    let (names, columns) = twin("rate.csv");
    for (file, from) in [
        (
            "rate_sample_rate.mat",
            "1000 Hz from the scalar variable 'sample_rate'",
        ),
        (
            "rate_time_vector.mat",
            "1000 Hz from the time vector 't' (1024 samples)",
        ),
        (
            "rate_v73_locale.mat",
            "1000 Hz from the scalar variable 'SampleRate'",
        ),
    ] {
        let mut r = open(file);
        let info = r.info().clone();
        let listed: Vec<&str> = info.channels.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(listed, names, "{file}: the time vector is no channel");
        assert!(
            info.channels
                .iter()
                .all(|c| c.sample_rate_hz == Some(1000.0)),
            "{file}"
        );
        let said = info
            .metadata
            .iter()
            .find(|(k, _)| k == "sample rate")
            .map(|(_, v)| v.as_str());
        assert_eq!(said, Some(from), "{file}");
        let got = read_all(&mut r, &[0, 1]).unwrap();
        assert_eq!(got, columns, "{file}");
    }
    // A given rate that disagrees with the scalar names the scalar.
    let options = ReadOptions {
        fs: Some(900.0),
        ..ReadOptions::default()
    };
    let err = open_err("rate_sample_rate.mat", &options);
    assert!(
        err.to_string().contains("file's sample_rate = 1000 Hz"),
        "{err}"
    );
    // A header in another locale (Windows-1252) is shown lossily, not as mojibake.
    let info = open("rate_v73_locale.mat").info().clone();
    let header = &info.metadata.iter().find(|(k, _)| k == "header").unwrap().1;
    assert!(
        header.contains("Erstellt am: M\u{FFFD}r 5") && header.contains("Pr\u{FFFD}fstand"),
        "{header}"
    );
    assert!(!header.contains('Ã'), "{header}");
}

//! The default channels (none named) of files whose channels have their own lengths and
//! rates: the largest set of one length and one rate is analysed, the others are named in
//! the summary, and an error that follows from the default choice names it. The MATLAB
//! files are written here by a level-5 writer of the format's documented layout; the
//! analysis is checked against the same samples as a CSV.

use crate::common::{assert_refusal, data, read_csv, spectral, stderr};
use std::path::Path;

/// One level-5 element: tag (type, bytes), the bytes, padding to 8.
fn element(out: &mut Vec<u8>, kind: u32, bytes: &[u8]) {
    out.extend_from_slice(&kind.to_le_bytes());
    out.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(bytes);
    out.resize(out.len().next_multiple_of(8), 0);
}

/// A MATLAB level-5 file (uncompressed, little-endian) of `double` column vectors (a
/// 1-element one is a scalar), in order, as MATLAB's `save -v6` lays them out: the
/// 128-byte header, then one `miMATRIX` per variable (array flags, dimensions, name, real
/// part).
fn write_mat(path: &Path, variables: &[(&str, &[f64])]) {
    const MI_INT8: u32 = 1;
    const MI_INT32: u32 = 5;
    const MI_UINT32: u32 = 6;
    const MI_DOUBLE: u32 = 9;
    const MI_MATRIX: u32 = 14;
    const MX_DOUBLE_CLASS: u32 = 6;
    let mut file = b"MATLAB 5.0 MAT-file, written by the miso tests".to_vec();
    file.resize(116, b' ');
    file.extend_from_slice(&[0; 8]);
    file.extend_from_slice(&0x0100u16.to_le_bytes());
    file.extend_from_slice(b"IM");
    for (name, values) in variables {
        let mut matrix = Vec::new();
        let flags = [MX_DOUBLE_CLASS.to_le_bytes(), [0; 4]].concat();
        element(&mut matrix, MI_UINT32, &flags);
        let dims = [(values.len() as i32).to_le_bytes(), 1i32.to_le_bytes()].concat();
        element(&mut matrix, MI_INT32, &dims);
        element(&mut matrix, MI_INT8, name.as_bytes());
        let real: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        element(&mut matrix, MI_DOUBLE, &real);
        element(&mut file, MI_MATRIX, &matrix);
    }
    std::fs::write(path, file).unwrap();
}

/// Three channels of `n` samples: inputs `a`, `b` (white noise) and the output `c = a + b/2 +
/// noise/10`.
fn three(n: usize) -> [Vec<f64>; 3] {
    let x = miso_testkit::noise(3, n, 23);
    let c = (0..n)
        .map(|k| x[0][k] + 0.5 * x[1][k] + 0.1 * x[2][k])
        .collect();
    [x[0].clone(), x[1].clone(), c]
}

/// A CSV of `columns` named `names`, every value with the digits that give it back exactly.
fn write_csv(path: &Path, names: &[&str], columns: &[&[f64]]) {
    let mut text = names.join(",");
    text.push('\n');
    for k in 0..columns[0].len() {
        let row: Vec<String> = columns.iter().map(|c| format!("{:?}", c[k])).collect();
        text.push_str(&row.join(","));
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

/// The stray variable beside the three channels, and the file.
fn stray_file(dir: &Path) -> (std::path::PathBuf, [Vec<f64>; 3]) {
    let [a, b, c] = three(120_000);
    let stray = miso_testkit::noise(1, 10_000, 5).remove(0);
    let path = dir.join("stray.mat");
    write_mat(
        &path,
        &[
            ("fs", &[1000.0]),
            ("a", &a),
            ("stray", &stray),
            ("b", &b),
            ("c", &c),
        ],
    );
    (path, [a, b, c])
}

#[test]
fn a_stray_short_variable_is_left_out_of_the_default_channels_and_named() {
    let dir = tempfile::tempdir().unwrap();
    let (mat, [a, b, c]) = stray_file(dir.path());
    let out = dir.path().join("mat.csv");
    let run = spectral(
        &[
            "coherence",
            mat.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
    let summary = String::from_utf8_lossy(&run.stdout);
    let line = "left out of the default choice: stray (10000 samples, the others 120000)";
    assert_eq!(summary.matches(line).count(), 1, "{summary}");
    // The same three channels as a CSV: the same analysis, value for value.
    let twin = dir.path().join("twin.csv");
    write_csv(&twin, &["a", "b", "c"], &[&a, &b, &c]);
    let twin_out = dir.path().join("twin_out.csv");
    let run = spectral(
        &[
            "coherence",
            twin.to_str().unwrap(),
            "--fs",
            "1000",
            "-o",
            twin_out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(!String::from_utf8_lossy(&run.stdout).contains("left out"));
    let (header, rows) = read_csv(&out);
    assert_eq!((header, rows), read_csv(&twin_out));

    // spectra too: three columns, the stray one named.
    let spectra = dir.path().join("spectra.csv");
    let run = spectral(
        &[
            "spectra",
            mat.to_str().unwrap(),
            "-o",
            spectra.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
    let summary = String::from_utf8_lossy(&run.stdout);
    assert!(summary.contains("3 columns"), "{summary}");
    assert!(summary.contains(line), "{summary}");
    let (header, _) = read_csv(&spectra);
    assert_eq!(&header[..4], ["frequency_hz", "psd_a", "psd_b", "psd_c"]);

    // accumulate: the state holds the three, the summary names the stray one.
    let state = dir.path().join("stray.state");
    let run = spectral(
        &[
            "accumulate",
            mat.to_str().unwrap(),
            "-o",
            state.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
    let summary = String::from_utf8_lossy(&run.stdout);
    assert!(summary.contains("3 channels"), "{summary}");
    assert!(summary.contains(line), "{summary}");
}

#[test]
fn the_stray_variable_named_as_an_input_is_honoured_and_the_error_names_the_lengths() {
    let dir = tempfile::tempdir().unwrap();
    let (mat, _) = stray_file(dir.path());
    let out = dir.path().join("out.csv");
    let run = spectral(
        &[
            "coherence",
            mat.to_str().unwrap(),
            "--inputs",
            "a,stray,b",
            "--output",
            "c",
            "-o",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert_refusal(
        "explicit stray",
        &run,
        &[
            "stray.mat: too few averages: 3 inputs need at least 4 segments, got 3",
            "the channels used differ in length: a 120000 samples, stray 10000, b 120000, c 120000",
            "analysed over the shortest",
        ],
    );
    assert!(!stderr(&run).contains("default"), "{}", stderr(&run));
    assert!(!out.exists());
}

#[test]
fn an_error_that_follows_from_the_default_channels_names_them() {
    let dir = tempfile::tempdir().unwrap();
    // 8000 samples: two 4096-sample segments, too few for two inputs.
    let [a, b, c] = three(8000);
    let csv = dir.path().join("short.csv");
    write_csv(&csv, &["a", "b", "c"], &[&a, &b, &c]);
    let run = spectral(
        &["coherence", csv.to_str().unwrap(), "--fs", "1000"],
        dir.path(),
    );
    assert_refusal(
        "default too few averages",
        &run,
        &["short.csv: with the default channels a, b, c (no --inputs given): too few averages: 2 inputs need at least 3 segments, got 2"],
    );
    // Named, the same channels fail without the note.
    let run = spectral(
        &[
            "coherence",
            csv.to_str().unwrap(),
            "--fs",
            "1000",
            "--inputs",
            "a,b",
            "--output",
            "c",
        ],
        dir.path(),
    );
    assert_refusal(
        "named too few averages",
        &run,
        &["short.csv: too few averages: 2 inputs need at least 3 segments, got 2"],
    );
    assert!(!stderr(&run).contains("default"), "{}", stderr(&run));
    // A MATLAB file with the stray variable: the note says what was left out.
    let stray = miso_testkit::noise(1, 1000, 5).remove(0);
    let mat = dir.path().join("short.mat");
    write_mat(
        &mat,
        &[
            ("fs", &[1000.0]),
            ("a", &a),
            ("b", &b),
            ("stray", &stray),
            ("c", &c),
        ],
    );
    let run = spectral(&["coherence", mat.to_str().unwrap()], dir.path());
    assert_refusal(
        "default with a channel left out",
        &run,
        &["short.mat: with the default channels a, b, c (no --inputs given; left out: stray (1000 samples, the others 8000)): too few averages"],
    );
}

#[test]
fn channel_groups_at_two_rates_default_to_the_larger_group() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "rig/mdf4/two_rates.mf4",
            "rig/mdf4/two_rates_fast.csv",
            "road_m (1024 samples at 500 Hz, the others 2048 at 1000 Hz)",
        ),
        (
            "rig/tdms/rates.tdms",
            "rig/tdms/rates_fast.csv",
            "road_m (2048 samples at 500 Hz, the others 4096 at 1000 Hz)",
        ),
    ];
    for (file, twin, left_out) in cases {
        let out = dir.path().join("fast.csv");
        let run = spectral(
            &[
                "coherence",
                data(file).to_str().unwrap(),
                "--nperseg",
                "128",
                "-o",
                out.to_str().unwrap(),
            ],
            dir.path(),
        );
        assert!(run.status.success(), "{file}: {}", stderr(&run));
        let summary = String::from_utf8_lossy(&run.stdout);
        let line = format!("left out of the default choice: {left_out}");
        assert!(summary.contains(&line), "{file}: {summary}");
        // The fast group's twin (the samples read back by the format's own library, with
        // their time column).
        let twin_out = dir.path().join("twin.csv");
        let run = spectral(
            &[
                "coherence",
                data(twin).to_str().unwrap(),
                "--nperseg",
                "128",
                "-o",
                twin_out.to_str().unwrap(),
            ],
            dir.path(),
        );
        assert!(run.status.success(), "{twin}: {}", stderr(&run));
        let ((h1, r1), (h2, r2)) = (read_csv(&out), read_csv(&twin_out));
        assert_eq!(h1, h2, "{file}");
        assert_eq!(r1.len(), r2.len(), "{file}");
        for (x, y) in r1.iter().flatten().zip(r2.iter().flatten()) {
            assert!(
                (x - y).abs() <= 1e-9 * x.abs().max(y.abs()) || (x.is_nan() && y.is_nan()),
                "{file}: {x} vs {y}"
            );
        }
    }
}

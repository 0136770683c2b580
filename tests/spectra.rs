//! End-to-end tests of `spectral spectra`: the real binary in temporary directories, against
//! scipy.signal.welch / csd references made by `tests/data/spectra_scipy.py`.

use crate::common::{data, read_csv, spectral, stderr};

use std::path::Path;

/// Every value of `ours` equals the reference to `tolerance` relative to the column's largest
/// magnitude (cross-spectra pass through zero, so a per-value relative test would be unfair).
fn assert_matches(ours: &Path, reference: &Path, tolerance: f64) {
    let (header, rows) = read_csv(ours);
    let (ref_header, ref_rows) = read_csv(reference);
    assert_eq!(header, ref_header);
    assert_eq!(rows.len(), ref_rows.len());
    for c in 0..header.len() {
        let scale = ref_rows
            .iter()
            .map(|r| r[c].abs())
            .fold(0.0_f64, f64::max)
            .max(f64::MIN_POSITIVE);
        for (k, (a, b)) in rows.iter().zip(&ref_rows).enumerate() {
            let error = (a[c] - b[c]).abs() / scale;
            assert!(
                error < tolerance,
                "{} bin {k}: ours {} scipy {} (relative {error:e})",
                header[c],
                a[c],
                b[c]
            );
        }
    }
}

#[test]
fn defaults_match_scipy_welch_and_csd() {
    let dir = tempfile::tempdir().unwrap();
    let input = data("miso_small.csv");
    let out = spectral(
        &[
            "spectra",
            input.to_str().unwrap(),
            "--nperseg",
            "256",
            "-o",
            "spectra.csv",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("22 segments of 256"), "{stdout}");
    assert_matches(
        &dir.path().join("spectra.csv"),
        &data("spectra_small_scipy_default.csv"),
        1e-10,
    );
}

#[test]
fn every_welch_option_matches_scipy() {
    let dir = tempfile::tempdir().unwrap();
    let input = data("miso_small.csv");
    let out = spectral(
        &[
            "spectra",
            input.to_str().unwrap(),
            "--window",
            "hamming",
            "--nperseg",
            "200",
            "--noverlap",
            "50",
            "--nfft",
            "256",
            "--detrend",
            "linear",
            "--scaling",
            "spectrum",
            "-o",
            "spectra.csv",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    assert_matches(
        &dir.path().join("spectra.csv"),
        &data("spectra_small_scipy_options.csv"),
        1e-10,
    );
}

#[test]
fn columns_by_name_and_index_in_the_given_order() {
    let dir = tempfile::tempdir().unwrap();
    let input = data("miso_small.csv");
    // Column 3 is road_m (1-based, the time column counts).
    let out = spectral(
        &[
            "spectra",
            input.to_str().unwrap(),
            "--nperseg",
            "256",
            "--columns",
            "response_m,3",
            "-o",
            "spectra.csv",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let (header, rows) = read_csv(&dir.path().join("spectra.csv"));
    assert_eq!(
        header,
        [
            "frequency_hz",
            "psd_response_m",
            "psd_road_m",
            "csd_response_m_road_m_re",
            "csd_response_m_road_m_im"
        ]
    );
    // Same numbers as the full run, with the cross-spectrum conjugated (order reversed).
    let (ref_header, ref_rows) = read_csv(&data("spectra_small_scipy_default.csv"));
    let col = |name: &str| ref_header.iter().position(|h| h == name).unwrap();
    let scale = ref_rows
        .iter()
        .map(|r| r[col("csd_road_m_response_m_im")].abs())
        .fold(0.0, f64::max);
    for (ours, reference) in rows.iter().zip(&ref_rows) {
        assert!((ours[1] - reference[col("psd_response_m")]).abs() <= 1e-10 * ours[1].abs());
        assert!(
            (ours[4] + reference[col("csd_road_m_response_m_im")]).abs() <= 1e-10 * scale,
            "imaginary part is not conjugated"
        );
    }
}

#[test]
fn writes_to_stdout_with_dash() {
    let dir = tempfile::tempdir().unwrap();
    let input = data("miso_small.csv");
    let out = spectral(
        &[
            "spectra",
            input.to_str().unwrap(),
            "--nperseg",
            "256",
            "--columns",
            "engine_n",
            "-o",
            "-",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("frequency_hz,psd_engine_n"));
    assert_eq!(lines.count(), 129);
    // The summary goes to stderr so stdout stays a clean CSV.
    assert!(stderr(&out).contains("1 columns"));
}

/// Runs `spectra` with `args` and asserts the error rules: exit 2, one line naming `expect`,
/// no output file left in the directory.
fn assert_rejected(dir: &Path, args: &[&str], expect: &str) {
    let out = spectral(args, dir);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
    let message = stderr(&out);
    assert_eq!(message.trim_end().lines().count(), 1, "{message}");
    assert!(message.starts_with("spectral: error: "), "{message}");
    assert!(message.contains(expect), "{args:?}: {message}");
    assert!(!message.contains("panicked"), "{message}");
    let left: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|name| name != "bad.csv")
        .collect();
    assert!(left.is_empty(), "{args:?} left {left:?}");
}

#[test]
fn bad_inputs_exit_2_with_one_line_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let input = data("miso_small.csv");
    let input = input.to_str().unwrap();
    assert_rejected(
        d,
        &["spectra", input, "--columns", "nope", "-o", "out.csv"],
        "nope",
    );
    assert_rejected(
        d,
        &[
            "spectra",
            input,
            "--columns",
            "road_m,road_m",
            "--nperseg",
            "256",
            "-o",
            "out.csv",
        ],
        "twice",
    );
    assert_rejected(
        d,
        &["spectra", input, "--columns", "time_s", "-o", "out.csv"],
        "time column",
    );
    assert_rejected(
        d,
        &["spectra", input, "--nperseg", "4096", "-o", "out.csv"],
        "not enough samples: one segment needs 4096",
    );
    assert_rejected(
        d,
        &[
            "spectra",
            input,
            "--nperseg",
            "256",
            "--nfft",
            "100",
            "-o",
            "out.csv",
        ],
        "",
    );
    assert_rejected(
        d,
        &["spectra", input, "--window", "nonsense", "-o", "out.csv"],
        "--window",
    );
    assert_rejected(
        d,
        &["spectra", "missing.csv", "-o", "out.csv"],
        "missing.csv",
    );
    assert_rejected(
        d,
        &[
            "spectra",
            input,
            "--nperseg",
            "256",
            "-o",
            "no/such/dir/out.csv",
        ],
        "does not exist",
    );
    // A file whose third data row has a non-numeric cell: named by line and column.
    std::fs::write(d.join("bad.csv"), "time_s,a,b\n0.0,1,2\n0.1,1,2\n0.2,x,2\n").unwrap();
    assert_rejected(d, &["spectra", "bad.csv", "-o", "out.csv"], "bad.csv:4:2");
    // No output option at all is a usage error.
    assert_rejected(d, &["spectra", input], "required");
}

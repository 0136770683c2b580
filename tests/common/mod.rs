//! Helpers shared by the end-to-end tests: run the real binary, find fixtures, read CSVs.
#![allow(dead_code)] // each test binary uses its own subset

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Run `spectral ARGS` in `dir` and collect its output.
pub fn spectral(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spectral"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the binary runs")
}

/// A committed fixture under `tests/data`.
pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// The process's stderr as text.
pub fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// A numeric CSV with a header row (lines starting with `#` skipped): header and rows.
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

/// The error rules of the command line (docs/cli.md) on one run: exit status 2, exactly one stderr line that
/// starts `spectral: error: ` and contains every `expected` part, and no panic.
pub fn assert_refusal(what: &str, out: &Output, expected: &[&str]) {
    let message = stderr(out);
    assert_eq!(out.status.code(), Some(2), "{what}: {message}");
    assert_eq!(
        message.trim_end().lines().count(),
        1,
        "{what}: not one line: {message}"
    );
    assert!(
        message.starts_with("spectral: error: "),
        "{what}: {message}"
    );
    assert!(!message.contains("panicked"), "{what}: {message}");
    for part in expected {
        assert!(message.contains(part), "{what}: '{part}' not in: {message}");
    }
}

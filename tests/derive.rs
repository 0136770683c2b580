//! Derived channels end to end: `spectral coherence --derive` on a record equals the same
//! analysis of a CSV in which numpy computed the derived columns (tests/data/derive, written
//! by its generate.py), byte for byte; expression errors are one line naming the expression
//! and the position.

use crate::common::{assert_refusal, data, spectral, stderr};
use std::path::Path;

/// `time_s,x,y,z` of the record, then the numpy columns `extra` of the reference, as CSV text.
fn joined_csv(extra: &[&str]) -> String {
    let input = std::fs::read_to_string(data("derive/input.csv")).unwrap();
    let reference = std::fs::read_to_string(data("derive/reference.csv")).unwrap();
    let header: Vec<&str> = reference.lines().next().unwrap().split(',').collect();
    let wanted: Vec<usize> = extra
        .iter()
        .map(|name| header.iter().position(|h| h == name).unwrap())
        .collect();
    let mut text = String::new();
    for (row, (a, b)) in input.lines().zip(reference.lines()).enumerate() {
        let a: Vec<&str> = a.split(',').take(4).collect();
        let b: Vec<&str> = b.split(',').collect();
        let mut cells = a;
        cells.extend(wanted.iter().map(|&c| b[c]));
        text.push_str(&cells.join(","));
        text.push('\n');
        assert!(row > 0 || cells[..4] == ["time_s", "x", "y", "z"]);
    }
    text
}

fn run_coherence(file: &Path, dir: &Path, out: &str, extra: &[&str]) -> Vec<u8> {
    let out = dir.join(out);
    let mut args = vec![
        "coherence",
        file.to_str().unwrap(),
        "--fs",
        "500",
        "--nperseg",
        "128",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let run = spectral(&args, dir);
    assert!(run.status.success(), "{}", stderr(&run));
    std::fs::read(out).unwrap()
}

#[test]
fn derived_channels_equal_numpys_columns_in_a_csv() {
    let dir = tempfile::tempdir().unwrap();
    let joined = dir.path().join("joined.csv");
    std::fs::write(&joined, joined_csv(&["dx", "gx", "ix", "x2", "ddx"])).unwrap();
    let selection = ["--inputs", "x,dx,gx,x2,ddx", "--output", "ix"];
    let want = run_coherence(&joined, dir.path(), "numpy.csv", &selection);
    let mut derived = vec![
        "--derive",
        "dx=diff(x)",
        "--derive",
        "gx=gradient(x)",
        "--derive",
        "ix=integral(x)",
        "--derive",
        "x2=x^2",
        "--derive",
        "ddx=diff(diff(x))",
    ];
    derived.extend_from_slice(&selection);
    let got = run_coherence(
        &data("derive/input.csv"),
        dir.path(),
        "derived.csv",
        &derived,
    );
    assert!(
        got == want,
        "the derived analysis differs from numpy's columns"
    );
    // --nonlinear is a shorthand for the same definitions.
    let shorthand = run_coherence(
        &data("derive/input.csv"),
        dir.path(),
        "nonlinear.csv",
        &[
            "--nonlinear",
            "x:square",
            "--inputs",
            "x,x_square",
            "--output",
            "y",
        ],
    );
    let spelled = run_coherence(
        &data("derive/input.csv"),
        dir.path(),
        "spelled.csv",
        &[
            "--derive",
            "x_square=x^2",
            "--inputs",
            "x,x_square",
            "--output",
            "y",
        ],
    );
    assert_eq!(shorthand, spelled);
}

#[test]
fn a_time_column_gives_the_rate_of_the_derived_channels() {
    // Without --fs the time column's rate (read in a first pass) drives diff().
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.json");
    let run = spectral(
        &[
            "coherence",
            data("derive/input.csv").to_str().unwrap(),
            "--nperseg",
            "128",
            "--derive",
            "dx=diff(x)",
            "--inputs",
            "x",
            "--output",
            "dx",
            "--json",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
    let value: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(value["settings"]["derived"][0], "dx=diff(x)");
    let summary = String::from_utf8_lossy(&run.stdout);
    assert!(summary.contains("derived: dx=diff(x)"), "{summary}");
}

#[test]
fn expression_errors_name_the_expression_and_the_position() {
    let dir = tempfile::tempdir().unwrap();
    let input = data("derive/input.csv");
    for (expression, expected) in [
        ("v=(x*", &["--derive v=(x*", "position 6"][..]),
        ("v=nope(x)", &["unknown function", "nope"]),
        ("v=x^1.5", &["position 5", "whole number"]),
        ("v=w+1", &["unknown channel", "w"]),
        ("x=y", &["x", "already"]),
    ] {
        let run = spectral(
            &[
                "coherence",
                input.to_str().unwrap(),
                "--fs",
                "500",
                "--derive",
                expression,
            ],
            dir.path(),
        );
        let mut parts = vec![input.to_str().unwrap()];
        parts.extend_from_slice(expected);
        assert_refusal(expression, &run, &parts);
    }
}

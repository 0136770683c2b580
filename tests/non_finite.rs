//! `--non-finite`: a NaN or infinite sample is refused with its position by default; with
//! `drop-segments` the segments that hold one are left out and counted, and the rest of the
//! record gives what the record without the bad stretch gives.

use crate::common::{spectral, stderr};
use std::path::Path;

/// Three channels of raw f64 (x1, x2 and y = x1 + x2/2 + noise), interleaved.
fn write_raw(path: &Path, rows: usize, bad: &[(usize, usize, f64)]) {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut frames = Vec::with_capacity(rows * 3);
    for _ in 0..rows {
        let (x1, x2) = (next(), next());
        frames.extend([x1, x2, x1 + 0.5 * x2 + 0.1 * next()]);
    }
    for &(row, channel, value) in bad {
        frames[row * 3 + channel] = value;
    }
    let bytes: Vec<u8> = frames.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap();
}

fn coherence(dir: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "coherence",
        "rec.f64",
        "--format",
        "f64",
        "--channels",
        "3",
        "--fs",
        "100",
        "--nperseg",
        "64",
        "-o",
        "out.csv",
        "--json",
        "out.json",
    ];
    args.extend_from_slice(extra);
    spectral(&args, dir)
}

#[test]
fn a_non_finite_sample_is_refused_by_default_with_its_position() {
    let dir = tempfile::tempdir().unwrap();
    write_raw(
        &dir.path().join("rec.f64"),
        4000,
        &[(1234, 1, f64::NEG_INFINITY)],
    );
    let out = coherence(dir.path(), &[]);
    assert_eq!(out.status.code(), Some(2));
    let message = stderr(&out);
    assert_eq!(message.lines().count(), 1, "{message}");
    assert!(
        message.contains("1234") && message.contains("inf"),
        "{message}"
    );
    assert!(!dir.path().join("out.csv").exists());
}

#[test]
fn drop_segments_leaves_out_the_segments_that_hold_one_and_counts_them() {
    let dir = tempfile::tempdir().unwrap();
    // Rows 1000 and 1001: the segments of 64 at step 32 starting at 960 and 992 hold them.
    write_raw(
        &dir.path().join("rec.f64"),
        4000,
        &[(1000, 0, f64::NAN), (1001, 2, f64::INFINITY)],
    );
    let out = coherence(dir.path(), &["--non-finite", "drop-segments"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let summary = String::from_utf8_lossy(&out.stdout).into_owned() + &stderr(&out);
    assert!(
        summary.contains("2 Welch segments left out: they hold a non-finite sample"),
        "{summary}"
    );
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("out.json")).unwrap()).unwrap();
    let all = (4000 - 64) / 32 + 1;
    assert_eq!(json["segments"].as_u64(), Some(all as u64 - 2), "{json}");
    let messages = json["warnings"]["messages"].to_string();
    assert!(messages.contains("2 Welch segments left out"), "{messages}");
}

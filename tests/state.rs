//! `spectral accumulate` and `spectral merge` end to end: a state analysed like a
//! recording, merging in steps equal to accumulating at once, and the refusals.

use crate::common::{assert_refusal, data, read_csv, spectral, stderr};
use std::path::Path;

fn run_ok(args: &[&str], dir: &Path) -> String {
    let run = spectral(args, dir);
    assert!(run.status.success(), "{args:?}: {}", stderr(&run));
    String::from_utf8_lossy(&run.stdout).into_owned()
}

#[test]
fn a_state_of_one_file_is_analysed_as_the_file_itself() {
    let dir = tempfile::tempdir().unwrap();
    let file = data("miso_small.csv");
    let file = file.to_str().unwrap();
    run_ok(
        &["accumulate", file, "--nperseg", "256", "-o", "one.state"],
        dir.path(),
    );
    run_ok(
        &["coherence", file, "--nperseg", "256", "-o", "direct.csv"],
        dir.path(),
    );
    run_ok(
        &[
            "coherence",
            "one.state",
            "-o",
            "state.csv",
            "--level",
            "0.95",
        ],
        dir.path(),
    );
    let direct = std::fs::read(dir.path().join("direct.csv")).unwrap();
    let state = std::fs::read(dir.path().join("state.csv")).unwrap();
    assert!(
        direct == state,
        "the state's analysis differs from the file's"
    );
    // Inputs and output are chosen from the state as from a recording (the state's sums of
    // three channels may round differently from a run of two, hence the tolerance).
    run_ok(
        &[
            "coherence",
            file,
            "--nperseg",
            "256",
            "--inputs",
            "road_m",
            "--output",
            "engine_n",
            "-o",
            "d2.csv",
        ],
        dir.path(),
    );
    run_ok(
        &[
            "coherence",
            "one.state",
            "--inputs",
            "road_m",
            "--output",
            "engine_n",
            "-o",
            "s2.csv",
        ],
        dir.path(),
    );
    let (header_d, rows_d) = read_csv(&dir.path().join("d2.csv"));
    let (header_s, rows_s) = read_csv(&dir.path().join("s2.csv"));
    assert_eq!(header_d, header_s);
    for (a, b) in rows_d.iter().flatten().zip(rows_s.iter().flatten()) {
        let close = (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-12 * a.abs().max(1e-300);
        assert!(close, "{a} vs {b}");
    }
    run_ok(
        &["spectra", file, "--nperseg", "256", "-o", "sd.csv"],
        dir.path(),
    );
    run_ok(&["spectra", "one.state", "-o", "ss.csv"], dir.path());
    let spectra_direct = std::fs::read(dir.path().join("sd.csv")).unwrap();
    let spectra_state = std::fs::read(dir.path().join("ss.csv")).unwrap();
    assert!(
        spectra_direct == spectra_state,
        "the state's spectra differ"
    );
}

#[test]
fn merging_states_equals_accumulating_the_files_together() {
    let dir = tempfile::tempdir().unwrap();
    let a = data("rig/tdms/rig.tdms");
    let b = data("rig/mdf4/rig_deflate.mf4");
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    let summary = run_ok(
        &["accumulate", a, b, "--nperseg", "512", "-o", "ab.state"],
        dir.path(),
    );
    assert!(
        summary.contains("2 files, 5 channels, 30 segments"),
        "{summary}"
    );
    run_ok(
        &["accumulate", a, "--nperseg", "512", "-o", "a.state"],
        dir.path(),
    );
    run_ok(
        &["accumulate", b, "--nperseg", "512", "-o", "b.state"],
        dir.path(),
    );
    run_ok(
        &["merge", "a.state", "b.state", "-o", "m.state"],
        dir.path(),
    );
    let at_once = std::fs::read(dir.path().join("ab.state")).unwrap();
    let in_steps = std::fs::read(dir.path().join("m.state")).unwrap();
    assert!(at_once == in_steps, "merging in steps gives other bytes");
    let summary = run_ok(&["coherence", "m.state"], dir.path());
    assert!(summary.contains("nperseg 512"), "{summary}");
}

#[test]
fn states_refuse_what_does_not_fit() {
    let dir = tempfile::tempdir().unwrap();
    let small = data("miso_small.csv");
    let small = small.to_str().unwrap();
    let rig = data("rig/tdms/rig.tdms");
    let rig = rig.to_str().unwrap();
    run_ok(
        &["accumulate", small, "--nperseg", "256", "-o", "s.state"],
        dir.path(),
    );
    let out = spectral(&["coherence", "s.state", "--nperseg", "512"], dir.path());
    assert_refusal(
        "other nperseg",
        &out,
        &["s.state", "--nperseg 512 (the state's is 256)"],
    );
    let out = spectral(
        &[
            "accumulate",
            small,
            rig,
            "--nperseg",
            "256",
            "-o",
            "x.state",
        ],
        dir.path(),
    );
    assert_refusal(
        "other columns",
        &out,
        &["rig.tdms", "differ from the first file's"],
    );
    assert!(!dir.path().join("x.state").exists());
    run_ok(
        &["accumulate", rig, "--nperseg", "512", "-o", "r.state"],
        dir.path(),
    );
    let out = spectral(
        &["merge", "s.state", "r.state", "-o", "y.state"],
        dir.path(),
    );
    assert_refusal(
        "other channels",
        &out,
        &["r.state", "differ from the first state's"],
    );
    // A damaged state is one line naming the file.
    let mut bytes = std::fs::read(dir.path().join("s.state")).unwrap();
    bytes.truncate(bytes.len() / 2);
    std::fs::write(dir.path().join("cut.state"), &bytes).unwrap();
    let out = spectral(&["coherence", "cut.state"], dir.path());
    assert_refusal("cut state", &out, &["cut.state", "corrupt state"]);
    let out = spectral(&["accumulate", small, "-o", small], dir.path());
    assert_refusal("output is an input", &out, &["same file as the input"]);
}

//! `spectral coherence --outputs Y1,Y2 -o DIR`: DIR receives one CSV per output whether or
//! not it exists yet; in an existing one the outputs' files are replaced whole and nothing
//! else is touched. A DIR that is a file is refused before anything is read.

use crate::common::{assert_refusal, data, spectral, stderr};
use std::path::Path;

const OUTPUTS: [&str; 2] = ["roll_rad", "torque_nm"];

/// `spectral coherence` of the rig recording on two inputs, with `extra` options.
fn coherence(dir: &Path, extra: &[&str]) -> std::process::Output {
    let file = data("rig/tdms/rig.tdms");
    let mut args = vec![
        "coherence",
        file.to_str().unwrap(),
        "--nperseg",
        "512",
        "--inputs",
        "engine_n,road_m",
    ];
    args.extend_from_slice(extra);
    spectral(&args, dir)
}

/// The names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn an_existing_directory_receives_the_outputs_and_keeps_its_other_files() {
    let work = tempfile::tempdir().unwrap();
    let each = work.path().join("each");
    std::fs::create_dir(&each).unwrap();
    // A stale result of one output (longer than the new one, so a write that does not
    // truncate would show), and files that are none of the outputs'.
    let stale = "frequency_hz\n".repeat(100_000);
    std::fs::write(each.join("roll_rad.csv"), &stale).unwrap();
    std::fs::write(each.join("notes.txt"), "kept\n").unwrap();
    std::fs::create_dir(each.join("sub")).unwrap();
    std::fs::write(each.join("sub").join("torque_nm.csv"), "kept too\n").unwrap();

    let run = coherence(
        work.path(),
        &["--outputs", &OUTPUTS.join(","), "-o", "each"],
    );
    assert!(run.status.success(), "{}", stderr(&run));
    assert_eq!(
        listing(&each),
        ["notes.txt", "roll_rad.csv", "sub", "torque_nm.csv"],
        "no temporary file may be left"
    );
    assert_eq!(
        std::fs::read_to_string(each.join("notes.txt")).unwrap(),
        "kept\n"
    );
    assert_eq!(
        std::fs::read_to_string(each.join("sub").join("torque_nm.csv")).unwrap(),
        "kept too\n"
    );
    // Each file is what a run with --output alone writes (into a directory made afresh).
    for output in OUTPUTS {
        let single = work.path().join(format!("{output}.single.csv"));
        let run = coherence(
            work.path(),
            &["--output", output, "-o", single.to_str().unwrap()],
        );
        assert!(run.status.success(), "{}", stderr(&run));
        let one = std::fs::read(&single).unwrap();
        let many = std::fs::read(each.join(format!("{output}.csv"))).unwrap();
        assert!(one.starts_with(b"frequency_hz,"), "{output}: not a result");
        assert!(one == many, "{output}: the file in the directory differs");
    }

    // A second run into the same directory: the same bytes again, the other files kept.
    let before = std::fs::read(each.join("roll_rad.csv")).unwrap();
    let run = coherence(
        work.path(),
        &["--outputs", &OUTPUTS.join(","), "-o", "each"],
    );
    assert!(run.status.success(), "{}", stderr(&run));
    assert_eq!(std::fs::read(each.join("roll_rad.csv")).unwrap(), before);
    assert_eq!(
        listing(&each),
        ["notes.txt", "roll_rad.csv", "sub", "torque_nm.csv"]
    );
}

#[test]
fn a_missing_directory_is_made_and_a_file_in_its_place_is_refused() {
    let work = tempfile::tempdir().unwrap();
    let run = coherence(
        work.path(),
        &["--outputs", &OUTPUTS.join(","), "-o", "new/deeper"],
    );
    assert!(run.status.success(), "{}", stderr(&run));
    assert_eq!(
        listing(&work.path().join("new/deeper")),
        ["roll_rad.csv", "torque_nm.csv"]
    );

    std::fs::write(work.path().join("a_file"), "untouched\n").unwrap();
    let run = coherence(
        work.path(),
        &["--outputs", &OUTPUTS.join(","), "-o", "a_file"],
    );
    assert_refusal("-o a file", &run, &["a_file", "not a directory"]);
    assert_eq!(
        std::fs::read_to_string(work.path().join("a_file")).unwrap(),
        "untouched\n"
    );
    assert_eq!(listing(work.path()), ["a_file", "new"]);
}

//! Naming the chosen channels: `--names` for as many channels as chosen, `--rename OLD=NEW`,
//! and `spectral accumulate`'s advice when the files name their channels differently.

use crate::common::{assert_refusal, data, spectral, stderr};
use std::path::Path;

fn run_ok(args: &[&str], dir: &Path) {
    let run = spectral(args, dir);
    assert!(run.status.success(), "{args:?}: {}", stderr(&run));
}

/// The header line and the rest of a CSV file.
fn split(path: &Path) -> (String, Vec<u8>) {
    let bytes = std::fs::read(path).unwrap();
    let end = bytes.iter().position(|&b| b == b'\n').unwrap();
    (
        String::from_utf8(bytes[..end].to_vec()).unwrap(),
        bytes[end..].to_vec(),
    )
}

#[test]
fn names_and_renames_label_the_chosen_channels_and_change_no_value() {
    let dir = tempfile::tempdir().unwrap();
    let file = data("miso_small.csv");
    let file = file.to_str().unwrap();
    let base = [
        "spectra",
        file,
        "--nperseg",
        "256",
        "--columns",
        "road_m,engine_n",
    ];
    run_ok(&[&base[..], &["-o", "plain.csv"]].concat(), dir.path());
    run_ok(
        &[&base[..], &["--names", "r,e", "-o", "named.csv"]].concat(),
        dir.path(),
    );
    run_ok(
        &[&base[..], &["--rename", "engine_n=e", "-o", "renamed.csv"]].concat(),
        dir.path(),
    );
    let (plain_header, plain) = split(&dir.path().join("plain.csv"));
    let (named_header, named) = split(&dir.path().join("named.csv"));
    let (renamed_header, renamed) = split(&dir.path().join("renamed.csv"));
    assert_eq!(
        plain_header,
        "frequency_hz,psd_road_m,psd_engine_n,csd_road_m_engine_n_re,csd_road_m_engine_n_im"
    );
    assert_eq!(
        named_header,
        "frequency_hz,psd_r,psd_e,csd_r_e_re,csd_r_e_im"
    );
    assert_eq!(
        renamed_header,
        "frequency_hz,psd_road_m,psd_e,csd_road_m_e_re,csd_road_m_e_im"
    );
    assert!(plain == named && plain == renamed, "names changed values");

    // Coherence: the chosen inputs and output renamed, in the CSV and the summary.
    let coherence = [
        "coherence",
        file,
        "--nperseg",
        "256",
        "--inputs",
        "road_m",
        "--output",
        "response_m",
    ];
    run_ok(&[&coherence[..], &["-o", "c.csv"]].concat(), dir.path());
    let run = spectral(
        &[&coherence[..], &["--names", "road,y", "-o", "cn.csv"]].concat(),
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
    let summary = String::from_utf8_lossy(&run.stdout);
    assert!(
        summary.contains("output y; inputs in conditioning order: road"),
        "{summary}"
    );
    let (header, values) = split(&dir.path().join("c.csv"));
    let (named_header, named_values) = split(&dir.path().join("cn.csv"));
    assert!(named_header.starts_with("frequency_hz,output_psd,ordinary_road,partial_road,multiple"));
    assert_eq!(named_header, header.replace("road_m", "road"));
    assert!(values == named_values);
}

#[test]
fn names_that_fit_neither_the_file_nor_the_choice_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = data("miso_small.csv");
    let file = file.to_str().unwrap();
    let out = spectral(
        &[
            "spectra",
            file,
            "--nperseg",
            "256",
            "--columns",
            "road_m,engine_n",
            "--names",
            "a,b,c",
            "-o",
            "x.csv",
        ],
        dir.path(),
    );
    assert_refusal(
        "three names for two chosen of four",
        &out,
        &["--names gives 3 names", "for 2 chosen channels"],
    );
    let out = spectral(
        &[
            "spectra",
            file,
            "--nperseg",
            "256",
            "--rename",
            "nope=x",
            "-o",
            "x.csv",
        ],
        dir.path(),
    );
    assert_refusal(
        "unknown old name",
        &out,
        &["--rename nope=", "not a chosen channel"],
    );
    let out = spectral(
        &[
            "spectra",
            file,
            "--nperseg",
            "256",
            "--rename",
            "road_m=engine_n",
            "-o",
            "x.csv",
        ],
        dir.path(),
    );
    assert_refusal("two channels under one name", &out, &["named 'engine_n'"]);
}

#[test]
fn accumulate_says_what_differs_between_the_files_and_how_to_map_it() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(data("miso_small.csv")).unwrap();
    std::fs::write(dir.path().join("a.csv"), &text).unwrap();
    let other = text.replacen("time_s,engine_n,road_m,", "time_s,engine_n,road,", 1);
    std::fs::write(dir.path().join("b.csv"), other).unwrap();
    let args = ["accumulate", "a.csv", "b.csv", "--nperseg", "256"];
    let out = spectral(&[&args[..], &["-o", "ab.state"]].concat(), dir.path());
    assert_refusal(
        "another name in the second file",
        &out,
        &[
            "b.csv: columns engine_n, road, response_m differ",
            "'road' here is 'road_m' there",
            "--rename road=road_m",
        ],
    );
    let chosen = [
        &args[..],
        &["--columns", "engine_n,road_m", "-o", "x.state"],
    ]
    .concat();
    let out = spectral(&chosen, dir.path());
    assert_refusal(
        "a chosen channel missing",
        &out,
        &["b.csv", "unknown column 'road_m'"],
    );
    // The advice followed: the same sums as two files that name the channel alike.
    run_ok(
        &[
            &args[..],
            &["--rename", "road=road_m", "-o", "mapped.state"],
        ]
        .concat(),
        dir.path(),
    );
    run_ok(
        &[
            "accumulate",
            "a.csv",
            "a.csv",
            "--nperseg",
            "256",
            "-o",
            "same.state",
        ],
        dir.path(),
    );
    run_ok(&["spectra", "mapped.state", "-o", "mapped.csv"], dir.path());
    run_ok(&["spectra", "same.state", "-o", "same.csv"], dir.path());
    let mapped = std::fs::read(dir.path().join("mapped.csv")).unwrap();
    let same = std::fs::read(dir.path().join("same.csv")).unwrap();
    assert!(mapped == same, "the mapped files give other sums");
}

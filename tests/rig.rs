//! Rig recordings end to end: each format's fixture (written by the format's own
//! third-party writer, see tests/data/rig/generate.py) analysed by `spectral coherence`
//! equals the analysis of its CSV twin (the same samples as text), and every corrupt class
//! is refused with one line naming the file and the byte offset, leaving no output.

use crate::common::{assert_refusal, data, read_csv, spectral, stderr};
use std::path::Path;

/// `spectral coherence FILE` with the five fixture channels, as CSV in `dir/name`.
fn coherence(file: &Path, dir: &Path, name: &str, extra: &[&str]) -> (Vec<String>, Vec<Vec<f64>>) {
    let out = dir.join(name);
    let mut args = vec![
        "coherence",
        file.to_str().unwrap(),
        "--nperseg",
        "512",
        "--inputs",
        "engine_n,road_m,roll_rad,torque_nm",
        "--output",
        "response_m",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let run = spectral(&args, dir);
    assert!(run.status.success(), "{}: {}", file.display(), stderr(&run));
    read_csv(&out)
}

/// Every value of `got` within 1e-12 relative (NaN where NaN) of `want`.
fn assert_same_analysis(
    what: &str,
    got: &(Vec<String>, Vec<Vec<f64>>),
    want: &(Vec<String>, Vec<Vec<f64>>),
) {
    assert_eq!(got.0, want.0, "{what}: columns");
    assert_eq!(got.1.len(), want.1.len(), "{what}: rows");
    for (row, (a, b)) in got.1.iter().zip(&want.1).enumerate() {
        for (column, (x, y)) in a.iter().zip(b).enumerate() {
            let close = (x.is_nan() && y.is_nan()) || (x - y).abs() <= 1e-12 * y.abs().max(1e-300);
            assert!(
                close,
                "{what}: row {row}, column {}: {x} vs {y}",
                got.0[column]
            );
        }
    }
}

#[test]
fn every_rig_format_gives_the_analysis_of_its_csv_twin() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("tdms/rig.tdms", "tdms/rig.csv"),
        ("mdf4/rig_uncompressed.mf4", "mdf4/rig.csv"),
        ("mdf4/rig_deflate.mf4", "mdf4/rig.csv"),
        ("mdf4/rig_transposed.mf4", "mdf4/rig.csv"),
        ("uff/rig_ascii.uff", "uff/rig_ascii.csv"),
        ("uff/rig_binary.uff", "uff/rig_binary.csv"),
        ("mat/rig_v5.mat", "mat/rig.csv"),
        ("mat/rig_v5_compressed.mat", "mat/rig.csv"),
        ("mat/rig_v73.mat", "mat/rig.csv"),
    ];
    for (index, (rig, twin)) in cases.iter().enumerate() {
        let got = coherence(
            &data(&format!("rig/{rig}")),
            dir.path(),
            &format!("rig{index}.csv"),
            &[],
        );
        let want = coherence(
            &data(&format!("rig/{twin}")),
            dir.path(),
            &format!("twin{index}.csv"),
            &[],
        );
        assert_eq!(got.1.len(), 257, "{rig}: one row per bin of nperseg 512");
        assert_same_analysis(rig, &got, &want);
    }
}

#[test]
fn matrix_columns_and_group_names_select_channels() {
    let dir = tempfile::tempdir().unwrap();
    // A MATLAB matrix X gives channels X_1..X_5; the twin names them so.
    let out = dir.path().join("x.csv");
    let run = spectral(
        &[
            "coherence",
            data("rig/mat/rig_matrix.mat").to_str().unwrap(),
            "--nperseg",
            "512",
            "--inputs",
            "X_1,X_2",
            "--output",
            "X_5",
            "-o",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
    let (header, _) = read_csv(&out);
    assert_eq!(
        &header[..5],
        [
            "frequency_hz",
            "output_psd",
            "ordinary_X_1",
            "ordinary_X_2",
            "partial_X_1"
        ]
    );
    // A TDMS channel chosen as group/channel gives the same as its bare name.
    let bare = coherence(&data("rig/tdms/rig.tdms"), dir.path(), "bare.csv", &[]);
    let out = dir.path().join("grouped.csv");
    let run = spectral(
        &[
            "coherence",
            data("rig/tdms/rig.tdms").to_str().unwrap(),
            "--nperseg",
            "512",
            "--inputs",
            "rig/engine_n,rig/road_m,roll_rad,torque_nm",
            "--output",
            "rig/response_m",
            "-o",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
    assert_eq!(read_csv(&out), bare);
}

#[test]
fn several_rates_are_refused_naming_each_rate() {
    let dir = tempfile::tempdir().unwrap();
    for file in ["rig/mdf4/two_rates.mf4", "rig/tdms/rates.tdms"] {
        // Named: refused (the default leaves the slow channel out, see tests/defaults.rs).
        let out = spectral(
            &[
                "coherence",
                data(file).to_str().unwrap(),
                "--nperseg",
                "128",
                "--inputs",
                "engine_n,road_m",
                "--output",
                "response_m",
            ],
            dir.path(),
        );
        assert_refusal(
            file,
            &out,
            &[
                "different sampling rates",
                "1000 Hz",
                "500 Hz",
                "--resample",
            ],
        );
    }
}

#[test]
fn corrupt_files_are_refused_with_the_byte_offset_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[&str]); 20] = [
        ("tdms/bad_magic.tdms", &["byte 0", "TDMS signature"]),
        (
            "tdms/truncated.tdms",
            &["byte 121621", "3000 complete samples", "--allow-truncated"],
        ),
        ("tdms/bad_length.tdms", &["byte 20", "corrupt"]),
        ("tdms/daqmx.tdms", &["DAQmx raw data", "not supported"]),
        ("mdf4/bad_magic.mf4", &["byte 0", "MDF signature"]),
        (
            "mdf4/truncated.mf4",
            &["byte", "300 complete samples", "--allow-truncated"],
        ),
        ("mdf4/broken_dz.mf4", &["byte", "DZ block", "corrupt"]),
        ("mdf4/link_past_eof.mf4", &["byte", "outside the file"]),
        (
            "mdf4/nonuniform.mf4",
            &["sample 599", "not uniformly sampled"],
        ),
        ("uff/bad_magic.uff", &["byte 0", "signature"]),
        ("uff/truncated_ascii.uff", &["byte", "48 complete samples"]),
        ("uff/truncated_binary.uff", &["byte", "20 complete samples"]),
        (
            "uff/not_a_number.uff",
            &["not_a_number.uff:18:1", "is not a number"],
        ),
        ("uff/short_record.uff", &["declares 60 values", "corrupt"]),
        ("mat/bad_header.mat", &["byte 0", "signature"]),
        ("mat/truncated_v5.mat", &["byte", "100 complete samples"]),
        (
            "mat/truncated_v5_compressed.mat",
            &["byte", "120 complete samples"],
        ),
        ("mat/truncated_v73.mat", &["byte", "100 complete samples"]),
        ("mat/broken_zlib.mat", &["byte", "zlib"]),
        ("mat/size_past_end.mat", &["byte", "past the end"]),
    ];
    for (file, expected) in cases {
        let path = data(&format!("rig/{file}"));
        let out_file = dir.path().join("out.csv");
        let run = spectral(
            &[
                "coherence",
                path.to_str().unwrap(),
                "--nperseg",
                "64",
                "--fs",
                "1000",
                "-o",
                out_file.to_str().unwrap(),
            ],
            dir.path(),
        );
        let mut parts = vec![path.to_str().unwrap()];
        parts.extend_from_slice(expected);
        assert_refusal(file, &run, &parts);
        assert!(!out_file.exists(), "{file}: an output was left behind");
    }
    let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(leftovers.is_empty(), "files left behind: {leftovers:?}");
}

#[test]
fn non_finite_samples_name_channel_and_sample() {
    let dir = tempfile::tempdir().unwrap();
    for (file, expected) in [
        ("uff/nan_value.uff", ["sample 7", "channel 2 (road_m)"]),
        ("mat/nan.mat", ["sample 17 (byte 320)", "channel 1 (x)"]),
    ] {
        let out = dir.path().join("s.csv");
        let run = spectral(
            &[
                "spectra",
                data(&format!("rig/{file}")).to_str().unwrap(),
                "--nperseg",
                "16",
                "--fs",
                "1000",
                "-o",
                out.to_str().unwrap(),
            ],
            dir.path(),
        );
        assert_refusal(file, &run, &["not finite", expected[0], expected[1]]);
    }
}

#[test]
fn allow_truncated_analyses_the_complete_samples_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("out.json");
    let run = spectral(
        &[
            "coherence",
            data("rig/tdms/truncated.tdms").to_str().unwrap(),
            "--nperseg",
            "512",
            "--allow-truncated",
            "--json",
            json.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
    let summary = String::from_utf8_lossy(&run.stdout);
    assert!(summary.contains("3000 samples at 1000 Hz"), "{summary}");
    assert!(
        summary.contains("warning:") && summary.contains("3000 complete samples"),
        "{summary}"
    );
    let value: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let messages = value["warnings"]["messages"].as_array().unwrap();
    assert!(
        messages
            .iter()
            .any(|m| m.as_str().unwrap().contains("3000 complete samples")),
        "{messages:?}"
    );
}

#[test]
fn info_lists_channels_rates_units_and_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let run = spectral(
        &[
            "info",
            data("rig/mdf4/two_rates.mf4").to_str().unwrap(),
            "--json",
        ],
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
    let value: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(value["format"], "MDF 4.10");
    let channels = value["channels"].as_array().unwrap();
    let slow = channels.iter().find(|c| c["name"] == "road_m").unwrap();
    assert_eq!(slow["group"], "slow");
    assert_eq!(slow["sample_rate_hz"], 500.0);
    assert_eq!(slow["unit"], "m");
    assert_eq!(slow["samples"], 1024);
    let metadata = value["metadata"].as_array().unwrap();
    assert!(
        metadata.iter().any(|pair| pair[0] == "start_time"),
        "{metadata:?}"
    );
    // The table names every channel with its group.
    let run = spectral(
        &["info", data("rig/tdms/mixed.tdms").to_str().unwrap()],
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
    let table = String::from_utf8_lossy(&run.stdout);
    assert!(
        table.starts_with(&format!(
            "{}: TDMS, 4 channels",
            data("rig/tdms/mixed.tdms").display()
        )),
        "{table}"
    );
    assert!(
        table
            .lines()
            .any(|l| l.contains("daq") && l.contains("road_m") && l.contains("i16 (scaled)")),
        "{table}"
    );
    // A CSV's rate comes from its time column.
    let run = spectral(
        &["info", data("miso_small.csv").to_str().unwrap(), "--json"],
        dir.path(),
    );
    let value: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(value["channels"][0]["sample_rate_hz"], 500.0);
    assert_eq!(value["channels"][0]["samples"], 3000);
}

/// The band-mean ordinary coherence of the first input, from `spectral coherence --json`.
fn band_coherence(json: &Path) -> (f64, f64) {
    let value: serde_json::Value = serde_json::from_slice(&std::fs::read(json).unwrap()).unwrap();
    let bins = &value["bins"];
    let frequencies = bins["frequency_hz"].as_array().unwrap();
    let coherence = bins["ordinary_force_n"].as_array().unwrap();
    let inside: Vec<f64> = frequencies
        .iter()
        .zip(coherence)
        .filter(|(f, _)| (5.0..=140.0).contains(&f.as_f64().unwrap()))
        .map(|(_, c)| c.as_f64().unwrap())
        .collect();
    let least = inside.iter().copied().fold(f64::INFINITY, f64::min);
    (least, inside.iter().sum::<f64>() / inside.len() as f64)
}

#[test]
fn resampling_brings_two_rates_together_and_keeps_a_linear_systems_coherence() {
    let dir = tempfile::tempdir().unwrap();
    let file = data("rig/resample/two_rates_linear.mf4");
    // Without --resample: refused, naming both rates.
    let run = spectral(&["coherence", file.to_str().unwrap()], dir.path());
    assert_refusal("two rates", &run, &["force_n 1000 Hz", "response_m 500 Hz"]);
    // The force (1000 Hz) and the response (500 Hz) of a linear system below 150 Hz keep
    // their coherence through the resampler, for a target at either rate or between them.
    for rate in ["500", "400", "1000"] {
        let json = dir.path().join(format!("r{rate}.json"));
        let run = spectral(
            &[
                "coherence",
                file.to_str().unwrap(),
                "--resample",
                rate,
                "--nperseg",
                "512",
                "--json",
                json.to_str().unwrap(),
            ],
            dir.path(),
        );
        assert!(run.status.success(), "{}", stderr(&run));
        let summary = String::from_utf8_lossy(&run.stdout);
        assert!(summary.contains(&format!("at {rate} Hz")), "{summary}");
        let (least, mean) = band_coherence(&json);
        assert!(
            least >= 0.9,
            "--resample {rate}: coherence {least} in the passband"
        );
        assert!(mean >= 0.99, "--resample {rate}: mean coherence {mean}");
    }
}

#[test]
fn several_outputs_from_one_pass_equal_single_output_runs() {
    let dir = tempfile::tempdir().unwrap();
    let file = data("rig/tdms/rig.tdms");
    let file = file.to_str().unwrap();
    let outputs = ["roll_rad", "torque_nm", "response_m"];
    let run = spectral(
        &[
            "coherence",
            file,
            "--nperseg",
            "512",
            "--inputs",
            "engine_n,road_m",
            "--outputs",
            &outputs.join(","),
            "-o",
            "each",
            "--json",
            "all.json",
        ],
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
    let summary = String::from_utf8_lossy(&run.stdout);
    assert_eq!(
        summary.matches("spectral coherence:").count(),
        3,
        "{summary}"
    );
    let value: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("all.json")).unwrap()).unwrap();
    let listed: Vec<&str> = value["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["output"].as_str().unwrap())
        .collect();
    assert_eq!(listed, outputs);
    for output in outputs {
        let single = dir.path().join(format!("{output}.single.csv"));
        let run = spectral(
            &[
                "coherence",
                file,
                "--nperseg",
                "512",
                "--inputs",
                "engine_n,road_m",
                "--output",
                output,
                "-o",
                single.to_str().unwrap(),
            ],
            dir.path(),
        );
        assert!(run.status.success(), "{}", stderr(&run));
        let one = std::fs::read(&single).unwrap();
        let many = std::fs::read(dir.path().join("each").join(format!("{output}.csv"))).unwrap();
        assert!(one == many, "{output}: --outputs differs from --output");
    }
    let run = spectral(
        &[
            "coherence",
            file,
            "--outputs",
            "road_m",
            "--output",
            "roll_rad",
        ],
        dir.path(),
    );
    assert_eq!(run.status.code(), Some(2));
}

#[test]
fn mdf4_table_conversions_are_analysed_and_text_channels_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let file = data("rig/mdf4/conversions.mf4");
    let file = file.to_str().unwrap();
    let run = spectral(&["info", file], dir.path());
    assert!(run.status.success(), "{}", stderr(&run));
    let table = String::from_utf8_lossy(&run.stdout);
    assert!(table.contains("5 channels"), "{table}");
    assert!(
        table.contains("skipped channel: conv/state: value-to-text conversion"),
        "{table}"
    );
    for key in ["state", "conv/band"] {
        let run = spectral(
            &[
                "spectra",
                file,
                "--columns",
                &format!("x,{key}"),
                "-o",
                "s.csv",
            ],
            dir.path(),
        );
        assert_refusal(
            key,
            &run,
            &[
                &format!("channel '{key}' is skipped: value-"),
                "to-text conversion",
            ],
        );
        assert!(!dir.path().join("s.csv").exists());
    }
    let run = spectral(
        &[
            "spectra",
            file,
            "--columns",
            "x,tabi_c,rtab_f",
            "--nperseg",
            "64",
            "-o",
            "s.csv",
        ],
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
}

#[test]
fn channels_that_start_apart_are_aligned_and_the_frf_phase_is_the_delays() {
    // asammdf groups and nptdms channels whose first samples are 0.28 ms (0.28 samples at
    // 1 kHz) apart: the FRF of c against a is the delay, e^{-i 2 pi f 0.28 ms}, in the
    // interpolation's passband, where sample by sample its phase would be 0.
    let dir = tempfile::tempdir().unwrap();
    for file in ["rig/mdf4/offsets.mf4", "rig/tdms/offsets.tdms"] {
        let out = dir.path().join("frf.csv");
        let run = spectral(
            &[
                "frf",
                data(file).to_str().unwrap(),
                "--inputs",
                "a",
                "--outputs",
                "c",
                "--nperseg",
                "128",
                "--output-file",
                out.to_str().unwrap(),
            ],
            dir.path(),
        );
        assert!(run.status.success(), "{file}: {}", stderr(&run));
        let summary = String::from_utf8_lossy(&run.stdout);
        assert!(
            summary.contains("warning: ") && summary.contains("aligned onto the time grid of 'a'"),
            "{file}: {summary}"
        );
        let (names, rows) = read_csv(&out);
        let phase = names.iter().position(|n| n == "c/a_phase_rad").unwrap();
        let mut checked = 0;
        for row in rows.iter().filter(|row| row[0] > 0.0 && row[0] <= 400.0) {
            let truth = -2.0 * std::f64::consts::PI * row[0] * 0.28e-3;
            assert!(
                (row[phase] - truth).abs() < 0.01,
                "{file} at {} Hz: phase {} rad, the delay's {truth}",
                row[0],
                row[phase]
            );
            checked += 1;
        }
        assert_eq!(checked, 51);

        let refused = spectral(
            &[
                "frf",
                data(file).to_str().unwrap(),
                "--inputs",
                "a",
                "--outputs",
                "c",
                "--nperseg",
                "128",
                "--start-times",
                "refuse",
                "--output-file",
                dir.path().join("refused.csv").to_str().unwrap(),
            ],
            dir.path(),
        );
        assert_refusal(
            file,
            &refused,
            &[
                "channel 'c' starts 0.00028 s (0.280 samples) after 'a'",
                "give --start-times align",
            ],
        );
        assert!(!dir.path().join("refused.csv").exists());
    }
}

#[test]
fn a_rig_files_units_reach_the_uff_of_its_frfs() {
    let dir = tempfile::tempdir().unwrap();
    let file = data("rig/mdf4/rig_uncompressed.mf4");
    let run = spectral(
        &[
            "frf",
            file.to_str().unwrap(),
            "--inputs",
            "engine_n",
            "--outputs",
            "response_m",
            "--nperseg",
            "512",
            "-o",
            "frf.uff",
        ],
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
    let uff = std::fs::read_to_string(dir.path().join("frf.uff")).unwrap();
    // ID line 5 is the FRF's unit, output over input, as the MDF file states them.
    assert!(uff.lines().any(|l| l.trim() == "m/N"), "{uff:.2000}");
}

//! End-to-end tests of `spectral coherence`: the real binary in temporary directories.

use crate::common::{assert_refusal, data, read_csv, spectral, stderr};

use std::process::Command;

#[test]
fn matches_scipy_on_a_committed_file_with_no_options_but_nperseg() {
    let dir = tempfile::tempdir().unwrap();
    let input = data("miso_small.csv");
    let out = spectral(
        &[
            "coherence",
            input.to_str().unwrap(),
            "--nperseg",
            "256",
            "-o",
            "out.csv",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let (header, rows) = read_csv(&dir.path().join("out.csv"));
    assert_eq!(
        header[..7],
        [
            "frequency_hz",
            "output_psd",
            "ordinary_engine_n",
            "ordinary_road_m",
            "partial_engine_n",
            "partial_road_m",
            "multiple"
        ]
    );
    let (_, reference) = read_csv(&data("miso_small_scipy.csv"));
    assert_eq!(rows.len(), reference.len());
    for (row, expected) in rows.iter().zip(&reference) {
        assert!((row[0] - expected[0]).abs() < 1e-12);
        assert!(
            (row[1] / expected[1] - 1.0).abs() < 1e-10,
            "psd at {} Hz",
            row[0]
        );
        assert!(
            (row[2] - expected[2]).abs() < 1e-12,
            "engine coherence at {} Hz",
            row[0]
        );
        assert!(
            (row[3] - expected[3]).abs() < 1e-12,
            "road coherence at {} Hz",
            row[0]
        );
        // partial of the first input is its ordinary coherence
        assert_eq!(row[4], row[2]);
    }
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(
        summary.contains("engine_n") && summary.contains("multiple"),
        "{summary}"
    );
    assert!(summary.contains("22 segments"), "{summary}");
}

#[test]
fn inputs_output_by_name_or_index_and_stdin_and_stdout() {
    let dir = tempfile::tempdir().unwrap();
    let input = data("miso_small.csv");
    let text = std::fs::read(&input).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_spectral"))
        .args([
            "coherence",
            "-",
            "--nperseg",
            "256",
            "--inputs",
            "3,engine_n",
            "--output",
            "response_m",
            "-o",
            "-",
        ])
        .current_dir(dir.path())
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child.stdin.take().unwrap().write_all(&text).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let csv = String::from_utf8(out.stdout.clone()).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.starts_with("frequency_hz,output_psd,ordinary_road_m,ordinary_engine_n,partial_road_m,partial_engine_n,multiple"), "{header}");
    // the summary went to stderr, out of the CSV's way
    assert!(stderr(&out).contains("road_m, engine_n"));
}

#[test]
fn fs_option_without_time_column() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("a,b\n");
    for n in 0..600 {
        let a = ((n * 7919) % 101) as f64 / 101.0 - 0.5;
        let b = ((n * 104_729) % 97) as f64 / 97.0 - 0.5 + a;
        text.push_str(&format!("{a},{b}\n"));
    }
    std::fs::write(dir.path().join("in.csv"), &text).unwrap();
    let missing = spectral(&["coherence", "in.csv", "--nperseg", "64"], dir.path());
    assert_eq!(missing.status.code(), Some(2));
    assert!(stderr(&missing).contains("--fs"), "{}", stderr(&missing));
    let ok = spectral(
        &[
            "coherence",
            "in.csv",
            "--nperseg",
            "64",
            "--fs",
            "100",
            "-o",
            "o.csv",
        ],
        dir.path(),
    );
    assert!(ok.status.success(), "{}", stderr(&ok));
    let (header, rows) = read_csv(&dir.path().join("o.csv"));
    assert_eq!(
        header[..5],
        [
            "frequency_hz",
            "output_psd",
            "ordinary_a",
            "partial_a",
            "multiple"
        ]
    );
    assert_eq!(rows.len(), 33);
    assert_eq!(rows[32][0], 50.0);
}

/// Each bad input: exit status 2, one line on stderr naming what it must, no output file.
fn assert_refused(name: &str, contents: &[u8], extra: &[&str], expected: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("in.csv"), contents).unwrap();
    let mut args = vec!["coherence", "in.csv", "--nperseg", "8", "-o", "out.csv"];
    args.extend_from_slice(extra);
    let out = spectral(&args, dir.path());
    assert_refusal(name, &out, expected);
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, ["in.csv"], "{name}: files left behind");
}

fn good_rows(rows: usize) -> String {
    let mut text = String::from("time_s,x,y\n");
    for n in 0..rows {
        text.push_str(&format!(
            "{},{},{}\n",
            n as f64 * 0.01,
            (n % 5) as f64,
            (n % 3) as f64
        ));
    }
    text
}

#[test]
fn every_bad_input_class_is_one_line_exit_2_and_no_file() {
    let good = good_rows(40);
    let replace_line = |line: usize, with: &str| {
        let mut lines: Vec<String> = good.lines().map(str::to_string).collect();
        lines[line - 1] = with.to_string();
        lines.join("\n") + "\n"
    };
    assert_refused("empty file", b"", &[], &["in.csv", "empty"]);
    assert_refused(
        "header only",
        b"time_s,x,y\n",
        &[],
        &["in.csv", "no data rows"],
    );
    assert_refused(
        "ragged row",
        replace_line(5, "0.04,1").as_bytes(),
        &[],
        &["in.csv:5", "2 fields", "header has 3"],
    );
    assert_refused(
        "non-numeric cell",
        replace_line(7, "0.06,abc,1").as_bytes(),
        &[],
        &["in.csv:7:2", "'x'", "abc"],
    );
    assert_refused(
        "empty cell",
        replace_line(7, "0.06,,1").as_bytes(),
        &[],
        &["in.csv:7:2", "empty cell"],
    );
    assert_refused(
        "NaN",
        replace_line(9, "0.08,1,NaN").as_bytes(),
        &[],
        &["in.csv:9:3", "'y'", "not finite"],
    );
    assert_refused(
        "Inf",
        replace_line(9, "0.08,-inf,1").as_bytes(),
        &[],
        &["in.csv:9:2", "not finite"],
    );
    assert_refused(
        "non-monotonic time",
        replace_line(10, "0.05,1,1").as_bytes(),
        &[],
        &["in.csv:10:1", "time_s", "increase"],
    );
    assert_refused(
        "non-uniform time",
        replace_line(10, "0.0805,1,1").as_bytes(),
        &[],
        &["in.csv:10:1", "uniform"],
    );
    assert_refused(
        "duplicate column",
        good.replacen("time_s,x,y", "time_s,x,x", 1).as_bytes(),
        &[],
        &["in.csv:1:3", "duplicate", "'x'"],
    );
    let non_utf8: Vec<u8> = replace_line(6, "0.05,Q,1")
        .bytes()
        .map(|b| if b == b'Q' { 0xff } else { b })
        .collect();
    assert_refused("non-UTF-8 cell", &non_utf8, &[], &["in.csv:6:2", "UTF-8"]);
    assert_refused(
        "unknown column",
        good.as_bytes(),
        &["--inputs", "x,z"],
        &["in.csv", "unknown column 'z'", "time_s, x, y"],
    );
    assert_refused(
        "column index out of range",
        good.as_bytes(),
        &["--output", "9"],
        &["in.csv", "column 9"],
    );
    assert_refused(
        "fewer samples than nperseg",
        good_rows(5).as_bytes(),
        &[],
        &["in.csv", "not enough samples: one segment needs 8, got 5"],
    );
    assert_refused(
        "too few averages",
        good_rows(9).as_bytes(),
        &["--inputs", "x", "--noverlap", "0"],
        &["in.csv", "1 inputs need at least 2 segments, got 1"],
    );
    assert_refused(
        "bad window",
        good.as_bytes(),
        &["--window", "gauss"],
        &["window", "gauss"],
    );
    assert_refused(
        "bad overlap",
        good.as_bytes(),
        &["--overlap", "1.0"],
        &["overlap"],
    );
    assert_refused("bad band", good.as_bytes(), &["--band", "10"], &["--band"]);
    assert_refused(
        "usage error",
        good.as_bytes(),
        &["--fs", "many"],
        &["many", "--fs"],
    );
    assert_refused(
        "input equals output",
        good.as_bytes(),
        &["--inputs", "y", "--output", "y"],
        &["'y'", "twice"],
    );
}

#[test]
fn unreadable_file_and_missing_output_directory() {
    let dir = tempfile::tempdir().unwrap();
    let out = spectral(&["coherence", "nope.csv"], dir.path());
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("nope.csv: cannot open"),
        "{}",
        stderr(&out)
    );
    std::fs::write(dir.path().join("in.csv"), good_rows(40)).unwrap();
    let out = spectral(
        &[
            "coherence",
            "in.csv",
            "--nperseg",
            "8",
            "-o",
            "missing/out.csv",
        ],
        dir.path(),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("does not exist"), "{}", stderr(&out));
    std::fs::write(dir.path().join("file"), "").unwrap();
    let out = spectral(
        &[
            "coherence",
            "in.csv",
            "--nperseg",
            "8",
            "-o",
            "file/out.csv",
        ],
        dir.path(),
    );
    assert_refusal("output under a file", &out, &["file is not a directory"]);
}

#[test]
fn help_lists_every_option() {
    let dir = tempfile::tempdir().unwrap();
    let out = spectral(&["coherence", "--help"], dir.path());
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for option in [
        "--inputs",
        "--output",
        "--fs",
        "--nperseg",
        "--overlap",
        "--noverlap",
        "--nfft",
        "--window",
        "--detrend",
        "--scaling",
        "--band",
        "--output-file",
    ] {
        assert!(help.contains(option), "{option} missing from help");
    }
}

#[test]
fn statistics_columns_intervals_and_significance_follow_the_contract_columns() {
    let dir = tempfile::tempdir().unwrap();
    let input = data("miso_small.csv");
    let out = spectral(
        &[
            "coherence",
            input.to_str().unwrap(),
            "--nperseg",
            "256",
            "-o",
            "out.csv",
            "--json",
            "out.json",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let (header, rows) = read_csv(&dir.path().join("out.csv"));
    let column = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    // Contract columns first, statistics after them.
    assert!(column("ordinary_engine_n_lo") > column("multiple"));
    // Welch's n_d for a periodic Hann window at 50 % overlap is 18·n²/(19·n − 1) (the window
    // correlation at half a segment is exactly 1/6), so the ordinary coherence's 95 %
    // significance level is 1 − 0.05^(1/(n_d − 1)).
    let segments = 22.0;
    let n_d = 18.0 * segments * segments / (19.0 * segments - 1.0);
    let expected_significance = 1.0 - 0.05f64.powf(1.0 / (n_d - 1.0));
    for row in &rows[1..rows.len() - 1] {
        assert!((row[column("averages")] - n_d).abs() < 1e-9);
        assert!((row[column("significance_ordinary")] - expected_significance).abs() < 1e-12);
        // the first input's partial is conditioned on nothing: same level as ordinary
        assert!((row[column("significance_engine_n")] - expected_significance).abs() < 1e-12);
        // the second is conditioned on one input: a higher level
        assert!(row[column("significance_road_m")] > expected_significance);
        for name in [
            "ordinary_engine_n",
            "ordinary_road_m",
            "partial_engine_n",
            "partial_road_m",
            "multiple",
        ] {
            let (lo, value, hi) = (
                row[column(&format!("{name}_lo"))],
                row[column(name)],
                row[column(&format!("{name}_hi"))],
            );
            assert!(
                (0.0..=1.0).contains(&lo) && lo <= value && value <= hi && hi <= 1.0,
                "{name}: {lo} {value} {hi}"
            );
        }
    }
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(summary.contains("n_s = 22 segments"), "{summary}");
    assert!(summary.contains(&format!("n_d = {n_d:.1}")), "{summary}");
    assert!(summary.contains("of 128 bins"), "{summary}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("out.json")).unwrap())
            .unwrap();
    assert_eq!(json["segments"], 22);
    assert!((json["equivalent_averages"].as_f64().unwrap() - n_d).abs() < 1e-9);
    assert_eq!(json["inputs"][1], "road_m");
    let bins = json["bins"].as_object().unwrap();
    assert_eq!(
        bins.keys().take(7).collect::<Vec<_>>(),
        header.iter().take(7).collect::<Vec<_>>()
    );
    assert_eq!(bins["partial_road_m"].as_array().unwrap().len(), rows.len());
}

#[test]
fn a_bad_plot_path_is_refused_before_any_file_is_written_and_outputs_are_readable() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let input = data("miso_small.csv");
    let input = input.to_str().unwrap();
    let out = spectral(
        &[
            "coherence",
            input,
            "--nperseg",
            "256",
            "-o",
            "out.csv",
            "--plot",
            "plot.png",
        ],
        dir.path(),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("plot.png"), "{}", stderr(&out));
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "a file was left behind"
    );
    let out = spectral(
        &[
            "coherence",
            input,
            "--nperseg",
            "256",
            "-o",
            "out.csv",
            "--plot",
            "plot.svg",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let svg = std::fs::read_to_string(dir.path().join("plot.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("road_m"),
        "plot lacks the series"
    );
    let mode = std::fs::metadata(dir.path().join("out.csv"))
        .unwrap()
        .permissions()
        .mode();
    assert_ne!(
        mode & 0o044,
        0,
        "output mode {mode:o} is not readable by others"
    );
}

#[test]
fn a_pure_tone_input_has_no_power_where_its_spectrum_is_at_round_off() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("time_s,tone,noise,y\n");
    let mut lcg = miso_testkit::Lcg::new(7);
    for n in 0..40960 {
        let noise = lcg.centred();
        let tone = (2.0 * std::f64::consts::PI * 43.3 * n as f64 / 10_000.0).cos();
        let t = n as f64 / 10_000.0;
        text.push_str(&format!("{t},{tone},{noise},{}\n", tone + noise));
    }
    std::fs::write(dir.path().join("in.csv"), text).unwrap();
    // At 10 kHz and nperseg 4096 the Hann leakage of a 43.3 Hz tone falls below 1e-20 of
    // its peak in the upper part of the band.
    let out = spectral(&["coherence", "in.csv", "--nperseg", "4096"], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(
        summary.contains("warning: no power in tone at "),
        "{summary}"
    );
    assert!(!summary.contains("no power in noise"), "{summary}");
    assert!(!summary.contains("inputs before it"), "{summary}");
}

/// A band-limited input (cosines at whole bins: under the periodic Hann window their power
/// is in those bins and their neighbours only) and a channel of zeros: where they have no
/// power their coherences are NaN, they count in no significance test, and the warning
/// says so instead of calling them linear functions of the inputs before them.
#[test]
fn inputs_without_power_at_some_bins_are_named_and_left_out() {
    let dir = tempfile::tempdir().unwrap();
    let (nperseg, fs) = (256usize, 1000.0);
    let mut lcg = miso_testkit::Lcg::new(21);
    let phases: Vec<f64> = (0..31)
        .map(|_| std::f64::consts::TAU * lcg.centred())
        .collect();
    let mut text = String::from("time_s,zero,band,noise,y\n");
    let rows = 64 * nperseg;
    for n in 0..rows {
        let band: f64 = (10..41)
            .zip(&phases)
            .map(|(k, phase)| {
                (2.0 * std::f64::consts::PI * (k * n) as f64 / nperseg as f64 + phase).cos()
            })
            .sum();
        let noise = lcg.centred();
        let y = 0.5 * band + noise + 0.1 * lcg.centred();
        text.push_str(&format!("{},0,{band},{noise},{y}\n", n as f64 / fs));
    }
    std::fs::write(dir.path().join("in.csv"), text).unwrap();
    let out = spectral(
        &["coherence", "in.csv", "--nperseg", "256", "-o", "out.csv"],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let summary = String::from_utf8_lossy(&out.stdout);
    // 129 bins; the band's power is in bins 9 ..= 41.
    assert!(
        summary.contains("warning: no power in zero at 129 of 129 bins"),
        "{summary}"
    );
    assert!(
        summary.contains("warning: no power in band at 96 of 129 bins"),
        "{summary}"
    );
    assert!(!summary.contains("linear function"), "{summary}");
    assert!(!summary.contains("no power in noise"), "{summary}");
    // The summary's band leaves out the DC bin.
    let line = |name: &str| {
        summary
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{name} ")) && !l.contains(" Hz"))
            .unwrap_or_else(|| panic!("no row for {name}: {summary}"))
            .to_string()
    };
    assert!(line("zero").ends_with(" 0 of 128 bins"), "{summary}");
    let band = line("band");
    let significant: usize = band
        .rsplit(" of ")
        .nth(1)
        .and_then(|s| s.split_whitespace().last())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{band}"));
    assert!(significant <= 33, "{band}");
    // The CSV: the band's coherences NaN outside its bins, numbers inside.
    let csv = std::fs::read_to_string(dir.path().join("out.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no {name} in {header:?}"))
    };
    let (partial, ordinary) = (column("partial_band"), column("ordinary_band"));
    for (k, row) in lines.enumerate() {
        let fields: Vec<&str> = row.split(',').collect();
        let inside = (9..=41).contains(&k);
        for c in [partial, ordinary] {
            let value: f64 = fields[c].parse().unwrap_or(f64::NAN);
            assert_eq!(value.is_nan(), !inside, "bin {k}: {row}");
        }
    }
}

/// An existing output is replaced by a run that succeeds and left exactly as it was by one
/// that fails; no temporary file stays behind either way.
#[test]
fn an_existing_output_is_replaced_whole_or_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("in.csv"), good_rows(40)).unwrap();
    std::fs::write(dir.path().join("out.csv"), "old contents\n").unwrap();
    let run = |input: &str| {
        spectral(
            &["coherence", input, "--nperseg", "8", "-o", "out.csv"],
            dir.path(),
        )
    };
    let first = run("in.csv");
    assert_eq!(first.status.code(), Some(0), "{}", stderr(&first));
    let written = std::fs::read_to_string(dir.path().join("out.csv")).unwrap();
    assert!(written.starts_with("frequency_hz,"), "{written}");
    std::fs::write(
        dir.path().join("bad.csv"),
        "time_s,x,y\n0,1,2\n0.01,1,oops\n",
    )
    .unwrap();
    let failed = run("bad.csv");
    assert_refusal("bad cell", &failed, &["bad.csv:3:3"]);
    assert_eq!(
        std::fs::read_to_string(dir.path().join("out.csv")).unwrap(),
        written
    );
    let mut left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    left.sort();
    assert_eq!(left, ["bad.csv", "in.csv", "out.csv"]);
}

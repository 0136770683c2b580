//! CSV files in the shapes users' exports come in, through the real binary: the same
//! coherences as the clean file, what `spectral info` says of them, and the refusal of a
//! file whose decimal mark stays ambiguous, naming the option that decides.

use crate::common::{assert_refusal, spectral, stderr};

/// The clean file: `time_s,a,b,y` at 1 kHz, full-precision values.
fn clean() -> String {
    let mut lcg = miso_testkit::Lcg::new(3);
    let mut text = String::from("time_s,a,b,y\n");
    for n in 0..2000 {
        let a = lcg.centred();
        let b = 0.5 * a + lcg.centred();
        let y = 0.8 * a - 0.3 * b + 0.1 * lcg.centred();
        text.push_str(&format!("{},{a},{b},{y}\n", n as f64 / 1000.0));
    }
    text
}

/// `spectral coherence FILE` with the inputs a, b and output y: the output CSV's bytes.
fn coherence(dir: &std::path::Path, file: &str) -> Vec<u8> {
    let out = format!("{file}.out.csv");
    let run = spectral(
        &[
            "coherence",
            file,
            "--inputs",
            "a,b",
            "--output",
            "y",
            "--nperseg",
            "128",
            "-o",
            &out,
        ],
        dir,
    );
    assert!(run.status.success(), "{file}: {}", stderr(&run));
    std::fs::read(dir.join(out)).unwrap()
}

#[test]
fn pandas_index_units_row_and_metadata_block_give_the_clean_files_coherences() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("clean.csv"), clean()).unwrap();
    // pandas' index column, a units row, a `#` block, a trailing delimiter.
    let mut shaped = String::from("# exported 2026-12-23\n# operator: A\n,time_s,a,b,y,\n");
    shaped.push_str(",s,m/s2,N,W,\n");
    for (n, line) in clean().lines().skip(1).enumerate() {
        shaped.push_str(&format!("{n},{line},\n"));
    }
    std::fs::write(dir.path().join("shaped.csv"), shaped).unwrap();
    // Semicolons and decimal commas.
    let european: String = clean()
        .lines()
        .map(|l| l.replace(',', ";").replace('.', ",") + "\n")
        .collect();
    std::fs::write(dir.path().join("european.csv"), european).unwrap();
    let expected = coherence(dir.path(), "clean.csv");
    assert_eq!(coherence(dir.path(), "shaped.csv"), expected);
    assert_eq!(coherence(dir.path(), "european.csv"), expected);

    let run = spectral(&["info", "shaped.csv", "--json"], dir.path());
    assert!(run.status.success(), "{}", stderr(&run));
    let value: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let channels = value["channels"].as_array().unwrap();
    let units: Vec<&str> = channels
        .iter()
        .map(|c| c["unit"].as_str().unwrap())
        .collect();
    assert_eq!(units, ["m/s2", "N", "W"]);
    assert_eq!(channels[0]["sample_rate_hz"], 1000.0);
    let metadata = value["metadata"].as_array().unwrap();
    for what in ["index column", "trailing delimiter", "units row"] {
        assert!(
            metadata.iter().any(|pair| pair[0] == what),
            "{what}: {metadata:?}"
        );
    }
    // The table shows the units and the notes too.
    let run = spectral(&["info", "shaped.csv"], dir.path());
    let table = String::from_utf8_lossy(&run.stdout);
    assert!(
        table
            .lines()
            .any(|l| l.contains(" a ") && l.contains("m/s2")),
        "{table}"
    );
    assert!(table.contains("index column: "), "{table}");
}

#[test]
fn metadata_rate_and_millisecond_time_columns() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("clean.csv"), clean()).unwrap();
    let expected = coherence(dir.path(), "clean.csv");
    // No time column; the rate from the block.
    let block: String = String::from("# Sample rate: 1000 Hz\n")
        + &clean()
            .lines()
            .map(|l| l.split_once(',').unwrap().1.to_string() + "\n")
            .collect::<String>();
    std::fs::write(dir.path().join("block.csv"), block).unwrap();
    assert_eq!(coherence(dir.path(), "block.csv"), expected);
    let run = spectral(&["info", "block.csv"], dir.path());
    let table = String::from_utf8_lossy(&run.stdout);
    assert!(
        table.contains("sample rate: 1000 Hz, from line 1"),
        "{table}"
    );
    // Times in milliseconds, units in the header, blanks after the delimiters.
    let mut ms = String::from("Time [ms], a [m/s2], b (N), y [W]\n");
    for (n, line) in clean().lines().skip(1).enumerate() {
        let rest = line.split_once(',').unwrap().1.replace(',', ", ");
        ms.push_str(&format!("{n}, {rest}\n"));
    }
    std::fs::write(dir.path().join("ms.csv"), ms).unwrap();
    // `n · 10⁻³` s is not always `n / 1000` to the last bit: the rate, and with it the
    // frequencies and densities, agree to rounding.
    let got = coherence(dir.path(), "ms.csv");
    let numbers = |bytes: &[u8]| -> Vec<f64> {
        String::from_utf8_lossy(bytes)
            .lines()
            .skip(1)
            .flat_map(|l| {
                l.split(',')
                    .map(|v| v.parse::<f64>().unwrap())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let (got, expected) = (numbers(&got), numbers(&expected));
    assert_eq!(got.len(), expected.len());
    for (v, v0) in got.iter().zip(&expected) {
        assert!((v - v0).abs() <= 1e-9 * v0.abs(), "{v} against {v0}");
    }
}

#[test]
fn ambiguous_decimal_mark_is_refused_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let text = "t;a;y\n0;1.234,5;2\n0,001;2.345,5;3\n";
    std::fs::write(dir.path().join("both.csv"), text).unwrap();
    let run = spectral(&["spectra", "both.csv", "-o", "out.csv"], dir.path());
    assert_refusal(
        "both marks",
        &run,
        &["both.csv:2", "ambiguous", "--decimal"],
    );
    assert!(!dir.path().join("out.csv").exists());
    // `--decimal` with a comma delimiter is refused too.
    std::fs::write(dir.path().join("clean.csv"), clean()).unwrap();
    let run = spectral(
        &["spectra", "clean.csv", "--decimal", ",", "-o", "out.csv"],
        dir.path(),
    );
    assert_refusal("comma twice", &run, &["clean.csv", "decimal mark"]);
}

#[test]
fn units_of_a_csv_header_reach_the_uff_of_its_frfs() {
    let dir = tempfile::tempdir().unwrap();
    let text = clean().replacen("time_s,a,b,y", "Time [s], a [N], b [N], y (m/s2)", 1);
    std::fs::write(dir.path().join("units.csv"), text).unwrap();
    let run = spectral(
        &[
            "frf",
            "units.csv",
            "--inputs",
            "a",
            "--outputs",
            "y",
            "--nperseg",
            "128",
            "-o",
            "frf.uff",
        ],
        dir.path(),
    );
    assert!(run.status.success(), "{}", stderr(&run));
    let uff = std::fs::read_to_string(dir.path().join("frf.uff")).unwrap();
    // ID line 5 is the FRF's unit, output over input.
    assert!(uff.lines().any(|l| l.trim() == "m/s2/N"), "{uff:.2000}");
}

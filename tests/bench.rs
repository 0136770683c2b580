//! `spectral bench`: the table, JSON and CSV outputs on a short run, and the refusal of bad
//! options before any work. No speed is asserted.

use crate::common::{assert_refusal, spectral, stderr};
use std::time::{Duration, Instant};

/// A short run: two sizes, two runs per measure, no time budget.
const QUICK: [&str; 6] = ["--sizes", "256,1024", "--repeats", "2", "--budget", "0"];

fn quick(extra: &[&str]) -> std::process::Output {
    let dir = tempfile::tempdir().unwrap();
    let args: Vec<&str> = ["bench"]
        .iter()
        .chain(QUICK.iter())
        .chain(extra)
        .copied()
        .collect();
    let out = spectral(&args, dir.path());
    assert!(out.status.success(), "{args:?}: {}", stderr(&out));
    out
}

const MEASURES: [&str; 10] = [
    "fft",
    "segment",
    "welch",
    "products",
    "products_rate",
    "peak",
    "products/peak",
    "conditioning",
    "conditioning_rate",
    "conditioning/peak",
];

#[test]
fn a_short_run_prints_the_header_and_a_row_per_measure_and_size() {
    let start = Instant::now();
    let out = quick(&[]);
    assert!(start.elapsed() < Duration::from_secs(20));
    let text = String::from_utf8(out.stdout.clone()).unwrap();
    let first = text.lines().next().unwrap();
    assert_eq!(
        first,
        format!("spectral bench {}", env!("CARGO_PKG_VERSION"))
    );
    for key in ["cpu:", "simd:", "threads:", "runs:"] {
        assert!(
            text.lines().any(|l| l.starts_with(key)),
            "{key} missing:\n{text}"
        );
    }
    let header = text
        .lines()
        .find(|l| l.starts_with("measure"))
        .expect("a column header");
    for column in [
        "size", "channels", "threads", "median", "min", "max", "unit",
    ] {
        assert!(header.contains(column), "{column} not in {header}");
    }
    for measure in MEASURES {
        for size in ["256", "1024"] {
            assert!(
                text.lines().any(|l| {
                    let cells: Vec<&str> = l.split_whitespace().collect();
                    cells.len() > 2 && cells[0] == measure && cells[1] == size
                }),
                "no row for {measure} {size}:\n{text}"
            );
        }
    }
    assert!(out.stderr.is_empty(), "{}", stderr(&out));
}

#[test]
fn json_has_the_machine_the_sizes_and_positive_fft_rates() {
    let out = quick(&["--json", "--threads", "1", "--channels", "3"]);
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["sizes"], serde_json::json!([256, 1024]));
    assert_eq!(doc["threads"], 1);
    assert_eq!(doc["channels"], 3);
    assert_eq!(doc["version"], env!("CARGO_PKG_VERSION"));
    assert!(!doc["cpu"].as_str().unwrap().is_empty());
    let simd = doc["simd"].as_str().unwrap();
    assert!(["avx512f", "avx2", "portable"].contains(&simd), "{simd}");
    let measures = doc["measures"].as_array().unwrap();
    assert_eq!(measures.len(), MEASURES.len() * 2);
    for measure in measures {
        for field in ["median", "q1", "q3", "min", "max"] {
            assert!(measure[field].is_f64(), "{field} in {measure}");
        }
        assert!(measure["runs"].as_u64().unwrap() >= 2, "{measure}");
        assert!(measure["batch"].as_u64().unwrap() >= 1, "{measure}");
    }
    for size in [256, 1024] {
        let fft = measures
            .iter()
            .find(|m| m["measure"] == "fft" && m["size"] == size)
            .expect("an fft measure per size");
        assert_eq!(fft["unit"], "GFLOP/s");
        assert_eq!(fft["threads"], 1);
        assert!(fft["median"].as_f64().unwrap() > 0.0, "{fft}");
        assert!(fft["min"].as_f64().unwrap() <= fft["max"].as_f64().unwrap());
        for name in [
            "segment",
            "welch",
            "conditioning",
            "peak",
            "conditioning_rate",
        ] {
            let m = measures
                .iter()
                .find(|m| m["measure"] == name && m["size"] == size)
                .unwrap();
            assert_eq!(m["channels"], 3);
            assert!(m["median"].as_f64().unwrap() > 0.0, "{m}");
        }
    }
}

#[test]
fn the_peak_ratios_are_the_rates_divided() {
    let out = quick(&["--json", "--threads", "2", "--channels", "4"]);
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let measures = doc["measures"].as_array().unwrap();
    let get = |name: &str, size: u64, field: &str| {
        measures
            .iter()
            .find(|m| m["measure"] == name && m["size"] == size)
            .unwrap_or_else(|| panic!("no {name} {size}"))[field]
            .as_f64()
            .unwrap()
    };
    for size in [256, 1024] {
        assert_eq!(
            measures
                .iter()
                .find(|m| m["measure"] == "peak" && m["size"] == size)
                .unwrap()["unit"],
            "GFLOP/s"
        );
        let peak = get("peak", size, "median");
        assert!(peak > 0.0);
        // conditioning/peak is each run's rate over the median peak.
        let ratio = get("conditioning/peak", size, "median");
        let rate = get("conditioning_rate", size, "median");
        assert!(
            (ratio - rate / peak).abs() <= 1e-9 * ratio.abs(),
            "{ratio} {rate} {peak}"
        );
        // products/peak is per run: its range lies within the ranges of the quotients.
        let low = get("products_rate", size, "min") / get("peak", size, "max");
        let high = get("products_rate", size, "max") / get("peak", size, "min");
        let median = get("products/peak", size, "median");
        assert!(low <= median * (1.0 + 1e-12) && median <= high * (1.0 + 1e-12));
    }
}

#[test]
fn csv_goes_to_the_output_file() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "bench",
        "--sizes",
        "512",
        "--repeats",
        "2",
        "--budget",
        "0",
        "--csv",
        "-o",
        "bench.csv",
    ];
    let out = spectral(&args, dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(out.stdout.is_empty());
    let text = std::fs::read_to_string(dir.path().join("bench.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("measure,size,channels,threads,unit,median,"));
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), MEASURES.len());
    for (row, measure) in rows.iter().zip(MEASURES) {
        assert!(row.starts_with(&format!("{measure},512,")), "{row}");
    }
}

#[test]
fn one_channel_has_no_conditioning() {
    let out = quick(&["--channels", "1", "--json"]);
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let measures = doc["measures"].as_array().unwrap();
    assert!(measures
        .iter()
        .all(|m| !m["measure"].as_str().unwrap().starts_with("conditioning")));
    assert_eq!(measures.len(), 7 * 2);
}

#[test]
fn bad_options_are_refused_in_one_line_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&[&str], &[&str]); 15] = [
        (&["--sizes", "8"], &["--sizes", "8"]),
        (&["--sizes", "256,1023"], &["1023", "even"]),
        (&["--sizes", "0"], &["--sizes"]),
        (&["--sizes", "16777218"], &["16777218"]),
        (&["--sizes", "abc"], &["abc"]),
        (&["--channels", "0"], &["--channels"]),
        (&["--channels", "257"], &["--channels", "257"]),
        (&["--threads", "0"], &["--threads"]),
        (&["--repeats", "0"], &["--repeats"]),
        (&["--budget", "-1"], &["--budget"]),
        (&["--budget", "nan"], &["--budget"]),
        (&["--json", "--csv"], &["--csv"]),
        (&["--sizes", "16777216"], &["GiB", "16777216"]),
        (&["--sizes", "65536", "--channels", "256"], &["GiB"]),
        (&["-o", "missing/bench.txt"], &["missing/bench.txt"]),
    ];
    for (args, expected) in cases {
        let mut all = vec!["bench"];
        all.extend(args);
        let start = Instant::now();
        let out = spectral(&all, dir.path());
        assert_refusal(&format!("{args:?}"), &out, expected);
        assert!(out.stdout.is_empty(), "{args:?}");
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "{args:?} took {:?}",
            start.elapsed()
        );
    }
}

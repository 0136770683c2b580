//! CSV in the shapes users' files come in (pandas' index column, a delimiter ending every
//! line, units under or in the header, a `#` metadata block, decimal commas), each read
//! without options to the same samples as the clean file, and what stays ambiguous refused.
//!
//! The files are written here, line by line, as the writers named in each test write them;
//! the samples are arbitrary doubles in full precision (Rust's shortest round trip, which is
//! what pandas' `to_csv()` and Python's `repr` write).

use miso_records::{describe, open, ErrorKind, OpenOptions, ReadError};
use std::path::{Path, PathBuf};

const ROWS: usize = 3000;
const FS: f64 = 1000.0;
const NAMES: [&str; 3] = ["x1", "x2", "y"];

/// The samples: `ROWS` rows of three channels, values of every magnitude.
fn samples() -> Vec<[f64; 3]> {
    let mut random = miso_testkit::SplitMix::new(23);
    (0..ROWS)
        .map(|_| {
            [(); 3]
                .map(|_| (random.uniform() - 0.5) * 10f64.powi((random.next_u64() % 9) as i32 - 4))
        })
        .collect()
}

/// The time of row `n`, in seconds.
fn time(n: usize) -> f64 {
    n as f64 / FS
}

/// A file of `text` in a fresh directory (kept alive by the returned guard).
fn file(name: &str, text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    (dir, path)
}

/// The clean file: `time_s,x1,x2,y`, comma-separated.
fn clean() -> String {
    let mut text = format!("time_s,{}\n", NAMES.join(","));
    for (n, row) in samples().iter().enumerate() {
        text.push_str(&format!("{},{},{},{}\n", time(n), row[0], row[1], row[2]));
    }
    text
}

/// What a reader hands out: names, the time column, the rate stated, every column's
/// samples as bits.
#[derive(Debug, PartialEq)]
struct Read {
    names: Vec<String>,
    time: Option<usize>,
    stated_rate: Option<f64>,
    columns: Vec<Vec<u64>>,
}

fn read_with(path: &Path, options: &OpenOptions) -> miso_records::Result<Read> {
    let mut record = open(path, options)?;
    let info = record.info();
    let mut columns = vec![Vec::new(); info.names.len()];
    while let Some(pieces) = record.next_batch()? {
        for piece in pieces {
            for (column, part) in columns.iter_mut().zip(&piece.columns) {
                column.extend(part.iter().map(|v| v.to_bits()));
            }
        }
    }
    Ok(Read {
        names: info.names,
        time: record.time_column(),
        stated_rate: record.stated_rate().map(|(rate, _)| rate),
        columns,
    })
}

fn read(path: &Path) -> Read {
    read_with(path, &OpenOptions::default()).unwrap()
}

/// The clean file's samples, and its rate as `describe` tells it.
fn reference() -> (Read, f64) {
    let (_dir, path) = file("clean.csv", &clean());
    let read = read(&path);
    let info = describe(&path, &OpenOptions::default()).unwrap();
    assert_eq!(info.channels.len(), 3);
    let rate = info.channels[0].sample_rate_hz.unwrap();
    assert!((rate - FS).abs() < 1e-6 * FS, "{rate}");
    // The samples are the text's, bit for bit, as `str::parse` reads them.
    let expected: Vec<u64> = samples().iter().map(|row| row[1].to_bits()).collect();
    assert_eq!(read.columns[2], expected);
    (read, rate)
}

/// The note `describe` gives about `what`, if any.
fn note(path: &Path, what: &str) -> Option<String> {
    describe(path, &OpenOptions::default())
        .unwrap()
        .metadata
        .into_iter()
        .find_map(|(key, value)| (key == what).then_some(value))
}

#[test]
fn pandas_index_column_is_skipped_and_said() {
    // `DataFrame.to_csv()` with its default `index=True`: an unnamed first column of row
    // numbers.
    let mut text = format!(",time_s,{}\n", NAMES.join(","));
    for (n, line) in clean().lines().skip(1).enumerate() {
        text.push_str(&format!("{n},{line}\n"));
    }
    let (_dir, path) = file("indexed.csv", &text);
    let (expected, rate) = reference();
    assert_eq!(read(&path), expected);
    let info = describe(&path, &OpenOptions::default()).unwrap();
    assert_eq!(info.channels[0].sample_rate_hz, Some(rate));
    let said = note(&path, "index column").expect("a note on the index column");
    assert!(said.contains("skipped"), "{said}");
    // A bad cell in the index column is reported as that column.
    let broken = text.replacen("\n7,", "\nseven,", 1);
    let (_dir, path) = file("broken.csv", &broken);
    let message = format!(
        "{:#}",
        read_with(&path, &OpenOptions::default()).unwrap_err()
    );
    assert!(message.contains(":9:1 (column '(index)')"), "{message}");
}

#[test]
fn trailing_delimiter_on_every_line_is_ignored() {
    for line_end in ["\n", "\r\n"] {
        let text: String = clean()
            .lines()
            .map(|line| format!("{line},{line_end}"))
            .collect();
        let (_dir, path) = file("trailing.csv", &text);
        let (expected, _) = reference();
        assert_eq!(read(&path), expected, "line end {line_end:?}");
        assert!(note(&path, "trailing delimiter").is_some());
    }
    // A value in that last column is refused at its line.
    let mut text: String = clean().lines().map(|line| format!("{line},\n")).collect();
    let at = text.match_indices('\n').nth(5).unwrap().0;
    text.insert(at, '9');
    let (_dir, path) = file("filled.csv", &text);
    let message = format!(
        "{:#}",
        read_with(&path, &OpenOptions::default()).unwrap_err()
    );
    assert!(message.contains(":6:5 "), "{message}");
    assert!(message.contains("'9' in the last column"), "{message}");
}

#[test]
fn units_row_under_the_header_gives_the_units() {
    // DIAdem, Dewesoft and LabVIEW exports: a line of units right under the names.
    let mut lines: Vec<String> = clean().lines().map(String::from).collect();
    lines.insert(1, "s,m/s2,m/s2,N".to_string());
    let (_dir, path) = file("units.csv", &(lines.join("\n") + "\n"));
    let (expected, _) = reference();
    assert_eq!(read(&path), expected);
    let info = describe(&path, &OpenOptions::default()).unwrap();
    let units: Vec<&str> = info.channels.iter().map(|c| c.unit.as_str()).collect();
    assert_eq!(units, ["m/s2", "m/s2", "N"]);
    // A second line that is neither numbers nor units stays an error at line 2.
    lines[1] = "s,m/s2,0.5,N".to_string();
    let (_dir, path) = file("mixed.csv", &(lines.join("\n") + "\n"));
    let message = format!(
        "{:#}",
        read_with(&path, &OpenOptions::default()).unwrap_err()
    );
    assert!(message.contains(":2:1 "), "{message}");
}

#[test]
fn units_in_the_header_with_spaces_after_the_delimiters() {
    let (expected, rate) = reference();
    for (time_name, scale) in [("Time [s]", 1.0), ("Time [ms]", 1e3), ("time_ms", 1e3)] {
        let mut text = format!("{time_name}, x1 [m/s^2], x2 (m/s^2), y [N]\n");
        for (n, row) in samples().iter().enumerate() {
            // Times in ms written from integers, as a logger writes them.
            let t = if scale == 1.0 {
                time(n).to_string()
            } else {
                n.to_string()
            };
            text.push_str(&format!("{t}, {}, {}, {}\n", row[0], row[1], row[2]));
        }
        let (_dir, path) = file("header_units.csv", &text);
        let got = read(&path);
        let bare = time_name.split(' ').next().unwrap();
        assert_eq!(got.names, [bare, "x1", "x2", "y"], "{time_name}");
        assert_eq!(got.time, Some(0), "{time_name}");
        assert_eq!(got.columns[1..], expected.columns[1..], "{time_name}");
        let info = describe(&path, &OpenOptions::default()).unwrap();
        let units: Vec<&str> = info.channels.iter().map(|c| c.unit.as_str()).collect();
        assert_eq!(units, ["m/s^2", "m/s^2", "N"], "{time_name}");
        let measured = info.channels[0].sample_rate_hz.unwrap();
        assert!(
            (measured - rate).abs() < 1e-9 * rate,
            "{time_name}: {measured}"
        );
    }
}

#[test]
fn metadata_block_is_skipped_and_its_rate_used() {
    let (expected, _) = reference();
    // Without a time column: the rate from the block.
    for rate_line in [
        "# Sample rate: 1000 Hz",
        "# fs = 1000",
        "# sampling rate = 1 kHz",
    ] {
        let mut text = format!("# exported by the rig\n{rate_line}\n# operator: A. N. Other\n");
        text.push_str(&NAMES.join(","));
        text.push('\n');
        for row in samples() {
            text.push_str(&format!("{},{},{}\n", row[0], row[1], row[2]));
        }
        let (_dir, path) = file("block.csv", &text);
        let got = read(&path);
        assert_eq!(got.names, NAMES, "{rate_line}");
        assert_eq!(got.columns, expected.columns[1..], "{rate_line}");
        assert_eq!(got.stated_rate, Some(FS), "{rate_line}");
        let info = describe(&path, &OpenOptions::default()).unwrap();
        assert_eq!(info.channels[0].sample_rate_hz, Some(FS), "{rate_line}");
        let said = note(&path, "sample rate").expect("a note on the rate");
        assert!(said.contains("1000 Hz, from line 2"), "{said}");
    }
    // With the time column too, the times give the rate; the block is only skipped.
    let text = format!("# Sample rate: 1000 Hz\n# rig 4\n{}", clean());
    let (_dir, path) = file("block_time.csv", &text);
    assert_eq!(read(&path), expected);
    // numpy.savetxt(header=…) writes the names as the last `#` line.
    let mut text = format!("# time_s,{}\n", NAMES.join(","));
    text.push_str(clean().split_once('\n').unwrap().1);
    let (_dir, path) = file("savetxt.csv", &text);
    assert_eq!(read(&path), expected);
}

#[test]
fn semicolons_with_decimal_commas() {
    let (expected, _) = reference();
    let text: String = clean()
        .lines()
        .map(|line| line.replace(',', ";").replace('.', ",") + "\r\n")
        .collect();
    assert!(text.contains("-0,0"));
    let (_dir, path) = file("european.csv", &text);
    assert_eq!(read(&path), expected);
    // A first data line of decimal commas only is data, not a units row.
    let no_time: String = text
        .lines()
        .enumerate()
        .filter(|&(n, _)| n != 1)
        .map(|(_, line)| line.split_once(';').unwrap().1.to_string() + "\n")
        .collect();
    let (_no_time_dir, no_time_path) = file("european_no_time.csv", &no_time);
    let got = read(&no_time_path);
    for (column, reference) in got.columns.iter().zip(&expected.columns[1..]) {
        assert_eq!(column[..], reference[1..]);
    }
    assert!(note(&no_time_path, "units row").is_none());
    // Told, with `decimal` given; the same.
    let told = OpenOptions {
        decimal: Some(b','),
        ..OpenOptions::default()
    };
    assert_eq!(read_with(&path, &told).unwrap(), expected);
    // Both marks in the numbers: refused as ambiguous, unless told.
    let text = "a;b\n1.234,5;2\n2.345,5;3\n";
    let (_dir, path) = file("both.csv", text);
    let error: ReadError = read_with(&path, &OpenOptions::default()).unwrap_err();
    assert!(
        matches!(error.kind, ErrorKind::AmbiguousDecimal),
        "{error:#}"
    );
    assert!(format!("{error:#}").contains(":2"), "{error:#}");
}

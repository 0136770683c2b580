//! `spectral coherence` streams its input: the same numbers in one pass over a file or a pipe,
//! whatever the thread count; errors in late rows still name their line; the time column's
//! rate, known only at the end, is applied exactly.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};

fn spectral(args: &[&str], dir: &Path, threads: &str, stdin: Option<&[u8]>) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_spectral"))
        .args(args)
        .current_dir(dir)
        .env("RAYON_NUM_THREADS", threads)
        .stdin(if stdin.is_some() {
            Stdio::piped()
        } else {
            Stdio::null()
        })
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    if let Some(bytes) = stdin {
        child.stdin.take().unwrap().write_all(bytes).unwrap();
    }
    child.wait_with_output().unwrap()
}

/// Rows enough for several batches of the reader (each a few MB): ~13 MB.
fn long_record(rows: usize) -> String {
    let mut text = String::with_capacity(rows * 60);
    text.push_str("time_s,a,b,y\n");
    let mut lcg = miso_testkit::Lcg::new(3);
    let mut next = move || lcg.centred();
    for n in 0..rows {
        let a = next();
        let b = 0.5 * a + next();
        let y = a - b + 0.1 * next();
        text.push_str(&format!("{},{a},{b},{y}\n", n as f64 / 2048.0));
    }
    text
}

#[test]
fn file_and_pipe_and_thread_counts_give_identical_output() {
    let dir = tempfile::tempdir().unwrap();
    let text = long_record(200_000);
    std::fs::write(dir.path().join("in.csv"), &text).unwrap();
    let args = |out: &'static str| ["coherence", "in.csv", "--nperseg", "1024", "-o", out];
    let one = spectral(&args("one.csv"), dir.path(), "1", None);
    assert!(
        one.status.success(),
        "{}",
        String::from_utf8_lossy(&one.stderr)
    );
    let two = spectral(&args("two.csv"), dir.path(), "2", None);
    assert!(two.status.success());
    let three = spectral(&args("three.csv"), dir.path(), "3", None);
    assert!(three.status.success());
    let piped = spectral(
        &["coherence", "-", "--nperseg", "1024", "-o", "piped.csv"],
        dir.path(),
        "2",
        Some(text.as_bytes()),
    );
    assert!(piped.status.success());
    let read = |name: &str| std::fs::read(dir.path().join(name)).unwrap();
    let reference = read("one.csv");
    assert!(reference.len() > 1000);
    for name in ["two.csv", "three.csv", "piped.csv"] {
        assert!(read(name) == reference, "{name} differs from one.csv");
    }
    let summary = String::from_utf8_lossy(&one.stdout);
    assert!(summary.contains("200000 samples at 2048 Hz"), "{summary}");
}

#[test]
fn a_bad_row_late_in_a_long_file_names_its_line_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let mut lines: Vec<String> = long_record(150_000).lines().map(String::from).collect();
    lines[140_000] = "68.359375,1,oops,2".into();
    std::fs::write(dir.path().join("in.csv"), lines.join("\n") + "\n").unwrap();
    let out = spectral(
        &["coherence", "in.csv", "--nperseg", "1024", "-o", "out.csv"],
        dir.path(),
        "2",
        None,
    );
    let message = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(message.contains("in.csv:140001:3"), "{message}");
    assert!(message.contains("'oops'"), "{message}");
    assert!(!dir.path().join("out.csv").exists());
    // A dropped sample late in the record: refused at its row.
    let mut lines: Vec<String> = long_record(150_000).lines().map(String::from).collect();
    lines.remove(120_000);
    std::fs::write(dir.path().join("in.csv"), lines.join("\n") + "\n").unwrap();
    let out = spectral(
        &["coherence", "in.csv", "--nperseg", "1024", "-o", "out.csv"],
        dir.path(),
        "2",
        None,
    );
    let message = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        message.contains("in.csv:120001:1") && message.contains("uniform"),
        "{message}"
    );
}

#[test]
fn a_slightly_uneven_step_is_caught_at_the_end_at_its_row() {
    // 0.5 % off: within the immediate 1 % test, outside the 0.1 % rule on the mean step.
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("t,x,y\n");
    for n in 0..4000 {
        let t = if n >= 3000 {
            n as f64 + 0.005
        } else {
            n as f64
        };
        text.push_str(&format!("{t},{},{}\n", (n % 7) as f64, (n % 5) as f64));
    }
    std::fs::write(dir.path().join("in.csv"), &text).unwrap();
    let out = spectral(
        &["coherence", "in.csv", "--nperseg", "256", "-o", "out.csv"],
        dir.path(),
        "2",
        None,
    );
    let message = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{message}");
    // Row 3000 is file line 3002.
    assert!(
        message.contains("in.csv:3002:1") && message.contains("mean step"),
        "{message}"
    );
    assert!(!dir.path().join("out.csv").exists());
}

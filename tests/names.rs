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

/// `--names` for every channel of a file whose channels are chosen by key: the file is
/// opened once (the opened record tells whether the names fit), so a file that can be read
/// only once, a named pipe, is analysed as the same bytes in a regular file are.
#[cfg(unix)]
#[test]
fn names_for_every_channel_with_a_keyed_choice_open_the_file_once() {
    use std::io::Write;
    use std::os::unix::ffi::OsStrExt;
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("time_s,a,b\n");
    for k in 0..2048 {
        let t = k as f64 / 100.0;
        text.push_str(&format!("{t},{},{}\n", (0.3 * k as f64).sin(), k % 7));
    }
    std::fs::write(dir.path().join("plain.csv"), &text).unwrap();
    let fifo = dir.path().join("pipe.csv");
    let c_path = std::ffi::CString::new(fifo.as_os_str().as_bytes()).unwrap();
    // SAFETY: `c_path` is a NUL-terminated path that lives across the call.
    assert_eq!(unsafe { libc::mkfifo(c_path.as_ptr(), 0o600) }, 0, "mkfifo");
    let writer = {
        let fifo = fifo.clone();
        std::thread::spawn(move || {
            // Opening blocks until the reader opens the pipe; a reader that gives up early
            // ends the write with a broken pipe, which is not this thread's failure.
            let mut pipe = std::fs::OpenOptions::new().write(true).open(fifo).unwrap();
            let _ = pipe.write_all(text.as_bytes());
        })
    };
    let args = |input: &str, out: &str| {
        [
            "spectra",
            input,
            "--nperseg",
            "256",
            "--columns",
            "x,y",
            "--names",
            "t,x,y",
            "-o",
            out,
        ]
        .map(String::from)
    };
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_spectral"))
        .args(args("pipe.csv", "piped.csv"))
        .current_dir(dir.path())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // A second open of the pipe would wait for a writer that is gone: give it a minute.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if std::time::Instant::now() > deadline {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("the named pipe was opened a second time: the read never ended");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let mut message = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut message).unwrap();
    assert!(status.success(), "{message}");
    writer.join().unwrap();
    let plain: Vec<String> = args("plain.csv", "regular.csv").to_vec();
    let plain: Vec<&str> = plain.iter().map(String::as_str).collect();
    run_ok(&plain, dir.path());
    let piped = std::fs::read(dir.path().join("piped.csv")).unwrap();
    let regular = std::fs::read(dir.path().join("regular.csv")).unwrap();
    assert!(piped.starts_with(b"frequency_hz,psd_x,psd_y,csd_x_y_re"));
    assert_eq!(piped, regular);
}

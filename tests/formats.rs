//! End-to-end tests of the input formats besides comma-separated CSV — WAV (float and 8/16/
//! 24/32-bit integer), raw little-endian f32/f64, CSV with `;` or tab delimiters, preamble,
//! units and comment lines — and of bad input in every reader, for both `spectral spectra`
//! and `spectral coherence`: the real binary in temporary directories.
//!
//! Round trips: samples written in a format (WAV with hound, raw by hand) and as CSV of the
//! very same values (for integer WAV, the quantised values `q/2^(bits−1)`) give the same
//! spectra and coherences; the largest relative difference is printed and must be ≤ 1e-12
//! (it is 0: the same f64 samples go through the same streaming accumulator).

use crate::common::{assert_refusal, read_csv, spectral, stderr};

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};

/// Frames in the test records.
const FRAMES: usize = 2000;
/// Sampling rate of the test records.
const RATE: u32 = 1000;
/// Welch segment for the test records (31 segments at 50 % overlap).
const NPERSEG: &str = "128";
/// Channel names of the test records.
const NAMES: [&str; 3] = ["a", "b", "y"];

/// Three correlated channels in (−1, 1): inputs `a`, `b` (partly `a`), output `y`.
fn samples() -> [Vec<f64>; 3] {
    let mut lcg = miso_testkit::Lcg::new(11);
    let mut next = move || lcg.centred();
    let mut channels = [Vec::new(), Vec::new(), Vec::new()];
    for _ in 0..FRAMES {
        let a = next();
        let b = 0.5 * a + 0.4 * next();
        let y = 0.6 * a - 0.5 * b + 0.1 * next();
        channels[0].push(a);
        channels[1].push(b);
        channels[2].push(y);
    }
    channels
}

/// A CSV of `channels` with header `names`, fields separated by `delimiter`, values in
/// shortest round-trip form (so they read back exactly), after `preamble` lines.
fn csv_text(names: &[&str], channels: &[Vec<f64>], delimiter: &str, preamble: &str) -> String {
    let mut text = String::from(preamble);
    text.push_str(&names.join(delimiter));
    text.push('\n');
    for n in 0..channels[0].len() {
        let row: Vec<String> = channels.iter().map(|c| format!("{}", c[n])).collect();
        text.push_str(&row.join(delimiter));
        text.push('\n');
    }
    text
}

/// Little-endian interleaved samples, 4 or 8 bytes each.
fn raw_bytes(channels: &[Vec<f64>], width: usize) -> Vec<u8> {
    let mut bytes = Vec::new();
    for n in 0..channels[0].len() {
        for channel in channels {
            if width == 4 {
                bytes.extend_from_slice(&(channel[n] as f32).to_le_bytes());
            } else {
                bytes.extend_from_slice(&channel[n].to_le_bytes());
            }
        }
    }
    bytes
}

/// A float WAV of `channels` (as f32) at `RATE`.
fn write_float_wav(path: &Path, channels: &[Vec<f64>]) {
    let spec = hound::WavSpec {
        channels: channels.len() as u16,
        sample_rate: RATE,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    let mut writer = hound::WavWriter::create(path, spec).unwrap();
    for n in 0..channels[0].len() {
        for channel in channels {
            writer.write_sample(channel[n] as f32).unwrap();
        }
    }
    writer.finalize().unwrap();
}

/// An integer WAV of `channels` quantised to `bits` at `RATE`; returns the values as read
/// back, `q/2^(bits−1)`.
fn write_int_wav(path: &Path, channels: &[Vec<f64>], bits: u16) -> Vec<Vec<f64>> {
    let spec = hound::WavSpec {
        channels: channels.len() as u16,
        sample_rate: RATE,
        bits_per_sample: bits,
        sample_format: hound::SampleFormat::Int,
    };
    let full = (1u64 << (bits - 1)) as f64;
    let mut writer = hound::WavWriter::create(path, spec).unwrap();
    let mut quantised = vec![Vec::new(); channels.len()];
    for n in 0..channels[0].len() {
        for (channel, out) in channels.iter().zip(&mut quantised) {
            let q = (channel[n] * (full - 1.0)).round() as i64;
            match bits {
                8 => writer.write_sample(q as i8).unwrap(),
                16 => writer.write_sample(q as i16).unwrap(),
                _ => writer.write_sample(q as i32).unwrap(),
            }
            out.push(q as f64 / full);
        }
    }
    writer.finalize().unwrap();
    quantised
}

/// Run `spectral ARGS` in `dir` with `input` on its stdin.
fn spectral_stdin(args: &[&str], dir: &Path, input: &[u8]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_spectral"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    // The binary may refuse the input before reading all of it.
    let _ = child.stdin.take().unwrap().write_all(input);
    child.wait_with_output().unwrap()
}

/// Run `spectral ARGS` in `dir`, assert success, return the CSV it wrote to `out`.
fn run_ok(args: &[&str], dir: &Path, out: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let output = spectral(args, dir);
    assert!(output.status.success(), "{args:?}: {}", stderr(&output));
    read_csv(&dir.join(out))
}

/// The largest difference between two CSV tables relative to each column's largest
/// magnitude (NaN matching NaN); the headers must be equal.
fn max_relative_difference(
    (header, rows): &(Vec<String>, Vec<Vec<f64>>),
    (ref_header, ref_rows): &(Vec<String>, Vec<Vec<f64>>),
) -> f64 {
    assert_eq!(header, ref_header);
    assert_eq!(rows.len(), ref_rows.len());
    let mut worst = 0.0_f64;
    for c in 0..header.len() {
        let scale = ref_rows
            .iter()
            .map(|r| r[c].abs())
            .filter(|v| v.is_finite())
            .fold(0.0_f64, f64::max)
            .max(f64::MIN_POSITIVE);
        for (a, b) in rows.iter().zip(ref_rows) {
            if a[c].is_nan() && b[c].is_nan() {
                continue;
            }
            assert!(a[c].is_finite() == b[c].is_finite(), "{}", header[c]);
            worst = worst.max((a[c] - b[c]).abs() / scale);
        }
    }
    worst
}

/// `spectra` and `coherence` of `file` (with `extra` options) against the same of the
/// comma CSV `reference` at `RATE`: the largest relative difference of either.
fn compare_with_csv(dir: &Path, file: &str, extra: &[&str], reference: &str) -> f64 {
    let rate = RATE.to_string();
    let mut worst = 0.0_f64;
    for command in ["spectra", "coherence"] {
        let mut args = vec![command, file, "--nperseg", NPERSEG, "-o", "format.csv"];
        args.extend_from_slice(extra);
        let ours = run_ok(&args, dir, "format.csv");
        let csv = run_ok(
            &[
                command,
                reference,
                "--nperseg",
                NPERSEG,
                "--fs",
                &rate,
                "-o",
                "reference.csv",
            ],
            dir,
            "reference.csv",
        );
        assert!(
            ours.1.len() == 65,
            "{command} {file}: {} bins",
            ours.1.len()
        );
        worst = worst.max(max_relative_difference(&ours, &csv));
    }
    worst
}

#[test]
fn wav_and_raw_round_trips_give_the_csv_spectra() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let channels = samples();
    let names = "a,b,y";
    let mut report = Vec::new();

    // Float WAV: the f32 values, exactly.
    let as_f32: Vec<Vec<f64>> = channels
        .iter()
        .map(|c| c.iter().map(|&v| f64::from(v as f32)).collect())
        .collect();
    write_float_wav(&d.join("float.wav"), &channels);
    std::fs::write(d.join("float.csv"), csv_text(&NAMES, &as_f32, ",", "")).unwrap();
    let worst = compare_with_csv(d, "float.wav", &["--names", names], "float.csv");
    report.push(("float WAV", worst));

    // Integer WAVs: q/2^(bits−1).
    for bits in [8u16, 16, 24, 32] {
        let wav = format!("int{bits}.wav");
        let quantised = write_int_wav(&d.join(&wav), &channels, bits);
        let csv = format!("int{bits}.csv");
        std::fs::write(d.join(&csv), csv_text(&NAMES, &quantised, ",", "")).unwrap();
        let worst = compare_with_csv(d, &wav, &["--names", names], &csv);
        report.push((
            ["8-bit WAV", "16-bit WAV", "24-bit WAV", "32-bit WAV"][bits as usize / 8 - 1],
            worst,
        ));
    }

    // Raw f32 and f64.
    std::fs::write(d.join("rig.f32"), raw_bytes(&channels, 4)).unwrap();
    let worst = compare_with_csv(
        d,
        "rig.f32",
        &[
            "--format",
            "f32",
            "--channels",
            "3",
            "--fs",
            "1000",
            "--names",
            names,
        ],
        "float.csv",
    );
    report.push(("raw f32", worst));
    std::fs::write(d.join("rig.f64"), raw_bytes(&channels, 8)).unwrap();
    std::fs::write(d.join("exact.csv"), csv_text(&NAMES, &channels, ",", "")).unwrap();
    let worst = compare_with_csv(
        d,
        "rig.f64",
        &[
            "--format",
            "f64",
            "--channels",
            "3",
            "--fs",
            "1000",
            "--names",
            names,
        ],
        "exact.csv",
    );
    report.push(("raw f64", worst));

    for (what, worst) in &report {
        eprintln!("round trip {what}: largest relative difference from the CSV path {worst:e}");
        assert!(*worst <= 1e-12, "{what}: {worst:e}");
    }
}

#[test]
fn wav_from_stdin_and_default_names_and_channels_by_index() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let channels = samples();
    write_float_wav(&d.join("rig.wav"), &channels);
    let bytes = std::fs::read(d.join("rig.wav")).unwrap();
    let out = spectral_stdin(
        &[
            "spectra",
            "-",
            "--format",
            "wav",
            "--nperseg",
            NPERSEG,
            "-o",
            "piped.csv",
        ],
        d,
        &bytes,
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let file = run_ok(
        &["spectra", "rig.wav", "--nperseg", NPERSEG, "-o", "file.csv"],
        d,
        "file.csv",
    );
    assert_eq!(
        std::fs::read(d.join("piped.csv")).unwrap(),
        std::fs::read(d.join("file.csv")).unwrap()
    );
    assert_eq!(
        file.0[..4],
        ["frequency_hz", "psd_ch1", "psd_ch2", "psd_ch3"]
    );
    // The rate comes from the header: 1000 Hz, 128-sample segments.
    assert_eq!(file.1[64][0], 500.0);
    // Inputs by 1-based index and by default name, output by name; --fs that agrees.
    let (header, _) = run_ok(
        &[
            "coherence",
            "rig.wav",
            "--nperseg",
            NPERSEG,
            "--inputs",
            "2,ch1",
            "--output",
            "ch3",
            "--fs",
            "1000",
            "-o",
            "c.csv",
        ],
        d,
        "c.csv",
    );
    assert_eq!(header[2..4], ["ordinary_ch2", "ordinary_ch1"]);
}

#[test]
fn csv_with_semicolons_tabs_preamble_units_and_comments_reads_like_plain_csv() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let channels = samples();
    std::fs::write(d.join("plain.csv"), csv_text(&NAMES, &channels, ",", "")).unwrap();
    // A rig export: title and units lines before the header (one not even UTF-8), `;`.
    let mut semicolon = b"Rig 3 export \xff\xfe 2024\nunits;g;g;N\n".to_vec();
    semicolon.extend_from_slice(csv_text(&NAMES, &channels, ";", "").as_bytes());
    std::fs::write(d.join("rig.csv"), &semicolon).unwrap();
    // Tab-delimited, a units row after the header, comment lines anywhere.
    let mut tab = csv_text(&NAMES, &channels, "\t", "# exported by the rig\n");
    let units = tab.find('\n').unwrap() + 1;
    let units = units + tab[units..].find('\n').unwrap() + 1;
    tab.insert_str(units, "g\tg\tN\n# calibration 2024-03\n");
    std::fs::write(d.join("rig.tsv"), &tab).unwrap();
    let rate = RATE.to_string();
    for command in ["spectra", "coherence"] {
        let run = |file: &str, extra: &[&str]| {
            let mut args = vec![
                command,
                file,
                "--nperseg",
                NPERSEG,
                "--fs",
                &rate,
                "-o",
                "o.csv",
            ];
            args.extend_from_slice(extra);
            run_ok(&args, d, "o.csv")
        };
        let plain = run("plain.csv", &[]);
        for (file, extra) in [
            ("rig.csv", &["--skip-rows", "2", "--delimiter", ";"][..]),
            ("rig.csv", &["--skip-rows", "2"][..]),
            (
                "rig.tsv",
                &["--delimiter", "tab", "--header-rows", "2", "--comment", "#"][..],
            ),
            ("rig.tsv", &["--header-rows", "2", "--comment", "#"][..]),
        ] {
            let ours = run(file, extra);
            assert_eq!(
                max_relative_difference(&ours, &plain),
                0.0,
                "{command} {file} {extra:?}"
            );
        }
    }
}

/// Each bad input: exit status 2, exactly one stderr line starting `spectral: error: `,
/// containing every `expected` part, no panic, and nothing left in the directory but the
/// `files` written before.
fn assert_refused(what: &str, files: &[(&str, &[u8])], args: &[&str], expected: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    for (name, contents) in files {
        std::fs::write(dir.path().join(name), contents).unwrap();
    }
    let out = spectral(args, dir.path());
    assert_refusal(what, &out, expected);
    let mut left: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    let mut written: Vec<String> = files.iter().map(|(name, _)| name.to_string()).collect();
    written.sort();
    assert_eq!(left, written, "{what}: files left behind");
}

/// `spectral COMMAND FILE --nperseg 128 -o out.csv EXTRA…`.
fn args<'a>(command: &'a str, file: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![command, file, "--nperseg", NPERSEG, "-o", "out.csv"];
    args.extend_from_slice(extra);
    args
}

#[test]
fn bad_wav_input_is_refused_by_both_subcommands() {
    let dir = tempfile::tempdir().unwrap();
    let channels = samples();
    write_int_wav(&dir.path().join("rig.wav"), &channels, 16);
    let wav = std::fs::read(dir.path().join("rig.wav")).unwrap();
    // 16-bit, 3 channels: 6 bytes a frame after the header.
    let header = wav.len() - 6 * FRAMES;
    let truncated = &wav[..header + 6 * 1500 + 2];
    let mut nan = channels.clone();
    nan[1][1203] = f64::NAN;
    write_float_wav(&dir.path().join("nan.wav"), &nan);
    let nan = std::fs::read(dir.path().join("nan.wav")).unwrap();
    let mut inf = channels.clone();
    inf[2][7] = f64::INFINITY;
    write_float_wav(&dir.path().join("inf.wav"), &inf);
    let inf = std::fs::read(dir.path().join("inf.wav")).unwrap();
    let empty: Vec<Vec<f64>> = vec![Vec::new(); 3];
    write_float_wav(&dir.path().join("header.wav"), &empty);
    let header_only = std::fs::read(dir.path().join("header.wav")).unwrap();
    for command in ["spectra", "coherence"] {
        let c = |what: &str| format!("{command}: {what}");
        assert_refused(
            &c("truncated WAV"),
            &[("rig.wav", truncated)],
            &args(command, "rig.wav", &[]),
            &["rig.wav", "truncated", "2000 frames", "9002 bytes"],
        );
        // From a pipe the size is unknown: found where the data ends.
        let out = spectral_stdin(
            &args(command, "-", &["--format", "wav"]),
            dir.path(),
            truncated,
        );
        assert_refusal(
            &c("truncated WAV on stdin"),
            &out,
            &[
                "<stdin>",
                "truncated",
                "frame 1500, channel 2 (ch2)",
                "2000 frames",
            ],
        );
        assert_refused(
            &c("empty WAV"),
            &[("rig.wav", b"")],
            &args(command, "rig.wav", &[]),
            &["rig.wav", "empty"],
        );
        assert_refused(
            &c("WAV header only"),
            &[("rig.wav", &header_only)],
            &args(command, "rig.wav", &[]),
            &["rig.wav", "0 frames"],
        );
        assert_refused(
            &c("not a WAV"),
            &[("rig.wav", b"time_s,x\n0,1\n")],
            &args(command, "rig.wav", &[]),
            &["rig.wav", "not a readable WAV file"],
        );
        assert_refused(
            &c("NaN in a float WAV"),
            &[("rig.wav", &nan)],
            &args(command, "rig.wav", &[]),
            &["rig.wav: sample 1203 (byte 14508), channel 2 (ch2): value NaN is not finite"],
        );
        assert_refused(
            &c("Inf in a float WAV"),
            &[("rig.wav", &inf)],
            &args(command, "rig.wav", &["--names", "x,z,out"]),
            &["rig.wav: sample 7 (byte 160), channel 3 (out): value inf is not finite"],
        );
        assert_refused(
            &c("duplicate names"),
            &[("rig.wav", &wav)],
            &args(command, "rig.wav", &["--names", "a,b,a"]),
            &["--names", "'a'", "twice"],
        );
        assert_refused(
            &c("too few names"),
            &[("rig.wav", &wav)],
            &args(command, "rig.wav", &["--names", "a,b"]),
            &["rig.wav", "2 names", "3 channels"],
        );
        assert_refused(
            &c("wrong --channels"),
            &[("rig.wav", &wav)],
            &args(command, "rig.wav", &["--channels", "2"]),
            &["rig.wav", "--channels 2", "3 channels"],
        );
        assert_refused(
            &c("--fs disagrees with the header"),
            &[("rig.wav", &wav)],
            &args(command, "rig.wav", &["--fs", "900"]),
            &["rig.wav", "--fs 900", "WAV header (1000 Hz)"],
        );
        assert_refused(
            &c("CSV option on a WAV"),
            &[("rig.wav", &wav)],
            &args(command, "rig.wav", &["--delimiter", ";"]),
            &["--delimiter", "CSV input only"],
        );
        let (flag, key) = if command == "spectra" {
            ("--columns", "ch1,nope")
        } else {
            ("--inputs", "ch1,nope")
        };
        assert_refused(
            &c("unknown channel"),
            &[("rig.wav", &wav)],
            &args(command, "rig.wav", &[flag, key]),
            &["rig.wav", "unknown column 'nope'", "ch1, ch2, ch3"],
        );
        assert_refused(
            &c("channel index out of range"),
            &[("rig.wav", &wav)],
            &args(command, "rig.wav", &[flag, "1,4"]),
            &["rig.wav", "column 4 does not exist", "3 columns"],
        );
        assert_refused(
            &c("output in a missing directory"),
            &[("rig.wav", &wav)],
            &[
                command,
                "rig.wav",
                "--nperseg",
                NPERSEG,
                "-o",
                "missing/out.csv",
            ],
            &["missing/out.csv", "does not exist"],
        );
    }
}

#[test]
fn bad_raw_input_is_refused_by_both_subcommands() {
    let channels = samples();
    let f32s = raw_bytes(&channels, 4);
    let mut nan = channels.clone();
    nan[1][1203] = f64::NAN;
    let nan = raw_bytes(&nan, 4);
    let mut nan64 = channels.clone();
    nan64[0][3] = f64::NEG_INFINITY;
    let nan64 = raw_bytes(&nan64, 8);
    let raw = ["--format", "f32", "--channels", "3", "--fs", "1000"];
    for command in ["spectra", "coherence"] {
        let c = |what: &str| format!("{command}: {what}");
        assert_refused(
            &c("size not a multiple of the frame"),
            &[("rig.f32", &f32s)],
            &args(
                command,
                "rig.f32",
                &["--format", "f32", "--channels", "7", "--fs", "1000"],
            ),
            &[
                "rig.f32",
                "24000 bytes",
                "not a whole number of frames of 7 channels × 4 bytes",
                "--channels",
            ],
        );
        let dir = tempfile::tempdir().unwrap();
        let out = spectral_stdin(
            &args(
                command,
                "-",
                &["--format", "f32", "--channels", "7", "--fs", "1000"],
            ),
            dir.path(),
            &f32s,
        );
        assert_refusal(
            &c("partial frame on stdin"),
            &out,
            &["<stdin>", "ends inside frame 857", "7 channels"],
        );
        assert_refused(
            &c("f64 read as f32"),
            &[("rig.raw", &nan64[..8 * 3 * 1000])],
            &args(command, "rig.raw", &raw),
            &["rig.raw", "not finite"],
        );
        assert_refused(
            &c("NaN in a raw f32 file"),
            &[("rig.f32", &nan)],
            &args(command, "rig.f32", &raw),
            &["rig.f32: sample 1203 (byte 14440), channel 2 (ch2): value NaN is not finite"],
        );
        assert_refused(
            &c("-inf in a raw f64 file"),
            &[("rig.f64", &nan64)],
            &args(
                command,
                "rig.f64",
                &["--format", "f64", "--channels", "3", "--fs", "1000"],
            ),
            &["rig.f64: sample 3 (byte 72), channel 1 (ch1): value -inf is not finite"],
        );
        assert_refused(
            &c("empty raw file"),
            &[("rig.f32", b"")],
            &args(command, "rig.f32", &raw),
            &["rig.f32", "empty"],
        );
        assert_refused(
            &c("raw without --format"),
            &[("rig.f32", &f32s)],
            &args(command, "rig.f32", &[]),
            &["rig.f32", "--format f32|f64"],
        );
        assert_refused(
            &c("raw without --channels"),
            &[("rig.f32", &f32s)],
            &args(command, "rig.f32", &["--format", "f32", "--fs", "1000"]),
            &["rig.f32", "--channels N"],
        );
        assert_refused(
            &c("raw without --fs"),
            &[("rig.f32", &f32s)],
            &args(command, "rig.f32", &["--format", "f32", "--channels", "3"]),
            &["rig.f32", "no sampling rate", "--fs"],
        );
        assert_refused(
            &c("raw shorter than a segment"),
            &[("rig.f32", &f32s[..12 * 100])],
            &args(command, "rig.f32", &raw),
            &["rig.f32", "one segment needs 128, got 100"],
        );
        assert_refused(
            &c("unknown channel by name"),
            &[("rig.f32", &f32s)],
            &args(
                command,
                "rig.f32",
                &[
                    &raw[..],
                    &[
                        "--names",
                        "x,z,y",
                        if command == "spectra" {
                            "--columns"
                        } else {
                            "--output"
                        },
                        "w",
                    ],
                ]
                .concat(),
            ),
            &["rig.f32", "unknown column 'w'", "x, z, y"],
        );
    }
}

/// A bad-input case: what it is, the file, extra options, the parts the message must name.
type Case<'a> = (&'a str, Vec<u8>, Vec<&'a str>, Vec<&'a str>);

#[test]
fn bad_csv_input_is_refused_by_both_subcommands() {
    let channels = samples();
    let good = csv_text(&NAMES, &channels, ",", "");
    let semicolon = csv_text(&NAMES, &channels, ";", "title\nunits;g;g;N\n");
    let tab = csv_text(&NAMES, &channels, "\t", "");
    let replace = |text: &str, line: usize, with: &str| {
        let mut lines: Vec<&str> = text.lines().collect();
        lines[line - 1] = with;
        lines.join("\n") + "\n"
    };
    let fs = ["--fs", "1000"];
    let mut non_utf8_header = b"a,\xffb,y\n".to_vec();
    non_utf8_header.extend_from_slice(good.split_once('\n').unwrap().1.as_bytes());
    let non_utf8_cell = replace(&semicolon, 10, "0.1;Q;0.2").replace('Q', "\u{1}");
    let non_utf8_cell: Vec<u8> = non_utf8_cell
        .bytes()
        .map(|b| if b == 1 { 0xff } else { b })
        .collect();
    for command in ["spectra", "coherence"] {
        let c = |what: &str| format!("{command}: {what}");
        let cases: Vec<Case> = vec![
            ("empty file", b"".to_vec(), vec![], vec!["in.csv", "empty"]),
            (
                "header only",
                b"a;b;y\n".to_vec(),
                vec![],
                vec!["in.csv", "no data rows"],
            ),
            (
                "header only after --skip-rows",
                b"title\nunits\na;b;y\n".to_vec(),
                vec!["--skip-rows", "2"],
                vec!["in.csv", "no data rows"],
            ),
            (
                "fewer lines than --skip-rows",
                b"title\n".to_vec(),
                vec!["--skip-rows", "3"],
                vec!["in.csv", "--skip-rows 3"],
            ),
            (
                "duplicate column names",
                good.replacen("a,b,y", "a,b,a", 1).into_bytes(),
                vec![],
                vec!["in.csv:1:3", "duplicate column name 'a'"],
            ),
            (
                "duplicate column names after a preamble",
                semicolon.replacen("a;b;y", "y;b;y", 1).into_bytes(),
                vec!["--skip-rows", "2"],
                vec!["in.csv:3:3", "duplicate column name 'y'"],
            ),
            (
                "unknown column",
                good.clone().into_bytes(),
                vec![
                    if command == "spectra" {
                        "--columns"
                    } else {
                        "--inputs"
                    },
                    "a,c",
                ],
                vec!["in.csv", "unknown column 'c'", "a, b, y"],
            ),
            (
                "non-UTF-8 column name",
                non_utf8_header.clone(),
                vec![],
                vec!["in.csv:1:2", "not valid UTF-8"],
            ),
            (
                "non-UTF-8 cell in a ;-delimited file with a preamble",
                non_utf8_cell.clone(),
                vec!["--skip-rows", "2"],
                vec!["in.csv:10:2", "column 'b'", "UTF-8"],
            ),
            (
                "bad cell in a ;-delimited file with a units row skipped",
                replace(&semicolon, 8, "0.1;0.2;x").into_bytes(),
                vec!["--skip-rows", "2", "--delimiter", ";"],
                vec!["in.csv:8:3", "column 'y'", "cannot read 'x'"],
            ),
            (
                "decimal comma in a ;-delimited file",
                replace(&semicolon, 8, "0,1;0,2;0,3").into_bytes(),
                vec!["--skip-rows", "2"],
                vec!["in.csv:8:1", "decimal comma"],
            ),
            (
                "ragged row in a tab-delimited file",
                replace(&tab, 6, "0.1\t0.2").into_bytes(),
                vec![],
                vec!["in.csv:6", "2 fields", "header has 3", "delimiter tab"],
            ),
            (
                "NaN in a tab-delimited file after comment lines",
                ("# rig\n# export\n".to_string() + &replace(&tab, 4, "0.1\tNaN\t0.2")).into_bytes(),
                vec!["--comment", "#", "--delimiter", "\\t"],
                vec!["in.csv:6:2", "column 'b'", "not finite"],
            ),
            (
                "ambiguous delimiter",
                b"a;b\tc\n1;2\t3\n".to_vec(),
                vec![],
                vec!["in.csv:1", "ambiguous", "--delimiter"],
            ),
            (
                "--names count for a CSV",
                good.clone().into_bytes(),
                vec!["--names", "p,q"],
                vec!["in.csv", "2 names", "3 columns"],
            ),
            (
                "--channels for a CSV",
                good.clone().into_bytes(),
                vec!["--channels", "3"],
                vec!["--channels", "WAV and raw"],
            ),
            (
                "a bad --delimiter",
                good.clone().into_bytes(),
                vec!["--delimiter", "."],
                vec!["--delimiter", "not a delimiter"],
            ),
        ];
        for (what, contents, extra, expected) in &cases {
            let mut all = fs.to_vec();
            all.extend_from_slice(extra);
            assert_refused(
                &c(what),
                &[("in.csv", contents)],
                &args(command, "in.csv", &all),
                expected,
            );
        }
        assert_refused(
            &c("output in a missing directory"),
            &[("in.csv", good.as_bytes())],
            &[
                command,
                "in.csv",
                "--fs",
                "1000",
                "--nperseg",
                NPERSEG,
                "-o",
                "missing/out.csv",
            ],
            &["missing/out.csv", "does not exist"],
        );
    }
}

/// A read-only output. Tests run as root here, where file permissions are not enforced, so
/// the portable case is a directory the kernel refuses to create files in whoever asks:
/// `/proc`. The permission case (an existing output in a directory without write
/// permission) runs too, and is skipped with a message when the test process itself can
/// write there (root).
#[test]
fn a_read_only_output_is_refused_and_the_existing_file_kept() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_float_wav(&d.join("rig.wav"), &samples());
    for command in ["spectra", "coherence"] {
        let out = spectral(
            &[
                command,
                "rig.wav",
                "--nperseg",
                NPERSEG,
                "-o",
                "/proc/spectral-out.csv",
            ],
            d,
        );
        assert_refusal(
            &format!("{command}: output under /proc"),
            &out,
            &["/proc/spectral-out.csv", "cannot create output file"],
        );
        assert!(!Path::new("/proc/spectral-out.csv").exists());
    }
    let locked = d.join("locked");
    std::fs::create_dir(&locked).unwrap();
    std::fs::write(locked.join("out.csv"), "old contents\n").unwrap();
    std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o555)).unwrap();
    let probe = locked.join(".probe");
    if std::fs::write(&probe, "").is_ok() {
        let _ = std::fs::remove_file(&probe);
        eprintln!(
            "skipped the read-only-directory case: this process can write to a 0555 directory (running as root), so permissions are not enforced; the /proc case above ran"
        );
    } else {
        for command in ["spectra", "coherence"] {
            let out = spectral(
                &[
                    command,
                    "rig.wav",
                    "--nperseg",
                    NPERSEG,
                    "-o",
                    "locked/out.csv",
                ],
                d,
            );
            assert_refusal(
                &format!("{command}: output in a read-only directory"),
                &out,
                &["locked/out.csv", "cannot"],
            );
            assert_eq!(
                std::fs::read_to_string(locked.join("out.csv")).unwrap(),
                "old contents\n"
            );
            assert_eq!(
                std::fs::read_dir(&locked).unwrap().count(),
                1,
                "a file was left behind"
            );
        }
    }
    std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o755)).unwrap();
}

#[test]
fn wav_info_reads_the_header_only_and_names_the_sample_type() {
    let dir = tempfile::tempdir().unwrap();
    let mut channels = samples();
    // A NaN the analysis refuses: `info` does not decode the samples, so it never sees it.
    channels[1][1203] = f64::NAN;
    write_float_wav(&dir.path().join("nan.wav"), &channels);
    let out = spectral(&["info", "nan.wav", "--json"], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let listed = info["channels"].as_array().unwrap();
    assert_eq!(listed.len(), 3);
    for channel in listed {
        assert_eq!(channel["data_type"], "f32");
        assert_eq!(channel["samples"], FRAMES as u64);
        assert_eq!(channel["sample_rate_hz"], f64::from(RATE));
    }
    let out = spectral(&["spectra", "nan.wav", "-o", "s.csv"], dir.path());
    assert_refusal("NaN WAV", &out, &["nan.wav", "sample 1203", "not finite"]);
    // 64-bit float WAV as scipy.io.wavfile.write writes float64 arrays.
    let scipy = crate::common::data("rig/wav/scipy_f64.wav");
    let out = spectral(&["info", scipy.to_str().unwrap()], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("WAV, 3 channels"), "{text}");
    assert_eq!(text.matches(" f64\n").count(), 3, "{text}");
}

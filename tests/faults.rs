//! Faults around the outputs: devices and FIFOs, full and closed standard streams, signals
//! while writing, an output that is an input or another output, and a full disk. Each
//! failure is one line on stderr, exit status 2, no panic, and nothing left behind.

use crate::common::{assert_refusal, data, spectral, stderr};
use std::ffi::CString;
use std::io::Read;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::FileTypeExt;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    names
}

fn binary() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spectral"))
}

/// `command` with SIGINT, SIGTERM and SIGHUP at their default action in the child: a test
/// run from a background job inherits SIGINT ignored, and `spectral` rightly leaves an
/// ignored signal ignored, which is not what these tests are about.
fn with_default_signals(mut command: Command) -> Command {
    use std::os::unix::process::CommandExt;
    // SAFETY: between fork and exec the closure only calls `signal`, which is
    // async-signal-safe, and allocates nothing.
    unsafe {
        command.pre_exec(|| {
            for signal in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
                libc::signal(signal, libc::SIG_DFL);
            }
            Ok(())
        });
    }
    command
}

fn c_path(path: &Path) -> CString {
    CString::new(path.as_os_str().as_bytes()).unwrap()
}

/// A simulated record to analyse, `in.csv` in `dir`.
fn record(dir: &Path) -> PathBuf {
    let out = spectral(&["simulate", "--steps", "20000", "-o", "in.csv"], dir);
    assert!(out.status.success(), "{}", stderr(&out));
    dir.join("in.csv")
}

#[test]
fn devices_are_written_through_and_a_full_one_is_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = spectral(&["simulate", "--steps", "1000", "-o", "/dev/null"], d);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(std::fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
    let out = spectral(&["simulate", "--steps", "1000", "-o", "/dev/full"], d);
    assert_refusal(
        "/dev/full",
        &out,
        &["/dev/full: cannot write: No space left on device"],
    );
    assert!(listing(d).is_empty(), "{:?}", listing(d));

    // Device nodes of our own in the output directory: written through, never replaced.
    let null = d.join("null");
    let full = d.join("full");
    // SAFETY: the paths are NUL-terminated strings that outlive the calls.
    let made = unsafe {
        libc::mknod(
            c_path(&null).as_ptr(),
            libc::S_IFCHR | 0o666,
            libc::makedev(1, 3),
        ) == 0
            && libc::mknod(
                c_path(&full).as_ptr(),
                libc::S_IFCHR | 0o666,
                libc::makedev(1, 7),
            ) == 0
    };
    if !made {
        println!(
            "skipped the mknod part: cannot create device nodes here ({})",
            std::io::Error::last_os_error()
        );
        return;
    }
    let out = spectral(&["simulate", "--steps", "1000", "-o", "null"], d);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = spectral(&["simulate", "--steps", "1000", "-o", "full"], d);
    assert_refusal(
        "full device node",
        &out,
        &["full: cannot write: No space left on device"],
    );
    for node in [&null, &full] {
        let kind = std::fs::symlink_metadata(node).unwrap().file_type();
        assert!(kind.is_char_device(), "{node:?} was replaced");
    }
    assert_eq!(listing(d), ["full", "null"]);
}

#[test]
fn a_fifo_is_written_through_to_its_reader() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe");
    // SAFETY: the path is a NUL-terminated string that outlives the call.
    assert_eq!(unsafe { libc::mkfifo(c_path(&fifo).as_ptr(), 0o600) }, 0);
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap())
    };
    let out = spectral(&["simulate", "--steps", "1000", "-o", "pipe"], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let text = reader.join().unwrap();
    assert!(text.starts_with("time_s,frame_z_m,"), "{text:.100}");
    assert_eq!(text.lines().count(), 1001);
    assert!(std::fs::symlink_metadata(&fifo)
        .unwrap()
        .file_type()
        .is_fifo());
    assert_eq!(listing(dir.path()), ["pipe"]);
}

#[test]
fn dev_stdout_is_written_through_and_the_summary_moves_to_stderr() {
    let dir = tempfile::tempdir().unwrap();
    let out = spectral(
        &["simulate", "--steps", "1000", "-o", "/dev/stdout"],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let data = String::from_utf8(out.stdout.clone()).unwrap();
    assert!(data.starts_with("time_s,"), "{data:.100}");
    assert_eq!(data.lines().count(), 1001);
    assert!(
        stderr(&out).contains("spectral simulate:"),
        "{}",
        stderr(&out)
    );
    assert!(listing(dir.path()).is_empty());
}

#[test]
fn a_full_stdout_or_stderr_is_one_line_exit_2_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let full = || {
        std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap()
    };
    // The summary to a full stdout, then the data.
    for args in [
        &["simulate", "--steps", "1000"][..],
        &["simulate", "--steps", "1000", "-o", "-"][..],
    ] {
        let out = binary()
            .args(args)
            .current_dir(dir.path())
            .stdout(full())
            .output()
            .unwrap();
        assert_refusal(
            &format!("{args:?} > /dev/full"),
            &out,
            &["<stdout>: cannot write: No space left on device"],
        );
        assert_eq!(
            stderr(&out).trim_end(),
            "spectral: error: <stdout>: cannot write: No space left on device"
        );
    }
    // The summary to a full stderr: its message is lost, the status is not.
    let out = binary()
        .args(["simulate", "--steps", "1000", "-o", "-"])
        .current_dir(dir.path())
        .stdout(Stdio::null())
        .stderr(full())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(listing(dir.path()).is_empty());
}

/// Run `args` with stdout piped, read `keep` bytes of it, close it, and return the exit
/// status and stderr.
fn run_and_close_stdout(
    args: &[&str],
    keep: usize,
    dir: &Path,
) -> (std::process::ExitStatus, String) {
    let mut child = binary()
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let mut head = vec![0; keep];
    stdout.read_exact(&mut head).unwrap();
    drop(stdout);
    let mut message = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut message)
        .unwrap();
    (child.wait().unwrap(), message)
}

#[test]
fn a_reader_that_closes_stdout_early_ends_the_run_quietly_with_status_0() {
    let dir = tempfile::tempdir().unwrap();
    // Data: `spectral simulate -o - | head -c 100`.
    let (status, message) = run_and_close_stdout(
        &["simulate", "--steps", "300000", "-o", "-"],
        100,
        dir.path(),
    );
    assert_eq!(status.code(), Some(0), "{message}");
    assert_eq!(message, "");
    // Summary only, its reader gone before it is written.
    let (status, message) = run_and_close_stdout(&["simulate", "--steps", "1000"], 0, dir.path());
    assert_eq!(status.code(), Some(0), "{message}");
    assert_eq!(message, "");
    assert!(listing(dir.path()).is_empty());
}

/// Bytes written so far by process `pid` (`wchar` of /proc/PID/io).
fn written(pid: u32) -> u64 {
    let text = std::fs::read_to_string(format!("/proc/{pid}/io")).unwrap_or_default();
    text.lines()
        .find_map(|l| l.strip_prefix("wchar: "))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(0)
}

#[test]
fn a_signal_while_writing_leaves_no_file_behind() {
    for signal in [libc::SIGKILL, libc::SIGINT, libc::SIGTERM] {
        let dir = tempfile::tempdir().unwrap();
        let mut child = with_default_signals(binary())
            .args(["simulate", "--steps", "3000000", "-o", "big.csv"])
            .current_dir(dir.path())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // Wait until it is well into writing (about 300 MB in all): at least 4 MB, and a
        // second or 40 MB, whichever comes first.
        let started = Instant::now();
        let writing = |bytes: u64| {
            bytes >= 40 << 20 || (bytes >= 4 << 20 && started.elapsed() >= Duration::from_secs(1))
        };
        while !writing(written(child.id())) {
            assert!(
                started.elapsed() < Duration::from_secs(60),
                "signal {signal}: the run did not start writing"
            );
            assert!(child.try_wait().unwrap().is_none(), "finished too early");
            std::thread::sleep(Duration::from_millis(20));
        }
        let bytes = written(child.id());
        // While it writes, the output has no name in the directory.
        assert!(listing(dir.path()).is_empty(), "{:?}", listing(dir.path()));
        // SAFETY: kill only sends a signal to our own child, which is still running.
        assert_eq!(unsafe { libc::kill(child.id() as i32, signal) }, 0);
        let status = child.wait().unwrap();
        assert_eq!(status.signal(), Some(signal), "{status:?}");
        println!(
            "signal {signal} after {:.2} s and {:.1} MB written: directory {:?}",
            started.elapsed().as_secs_f64(),
            bytes as f64 / 1e6,
            listing(dir.path())
        );
        assert!(listing(dir.path()).is_empty(), "{:?}", listing(dir.path()));
    }
}

#[test]
fn an_output_that_is_an_input_or_another_output_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let input = record(d);
    let original = std::fs::read(&input).unwrap();
    std::os::unix::fs::symlink("in.csv", d.join("link.csv")).unwrap();
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("data/fap1314.toml"),
        d.join("p.toml"),
    )
    .unwrap();
    std::fs::write(d.join("old.csv"), "old\n").unwrap();
    let cases: [(&[&str], &[&str]); 9] = [
        (
            &["coherence", "in.csv", "-o", "in.csv"],
            &["-o in.csv", "input in.csv"],
        ),
        (
            &["coherence", "in.csv", "-o", "./in.csv"],
            &["-o ./in.csv", "input in.csv"],
        ),
        (
            &["coherence", "in.csv", "-o", "link.csv"],
            &["-o link.csv", "input in.csv"],
        ),
        (
            &["coherence", "./link.csv", "--json", "in.csv"],
            &["--json in.csv", "input ./link.csv"],
        ),
        (
            &["coherence", "in.csv", "-o", "x.csv", "--json", "./x.csv"],
            &["-o x.csv", "--json ./x.csv", "same file"],
        ),
        (
            &["coherence", "in.csv", "-o", "p.svg", "--plot", "./p.svg"],
            &["-o p.svg", "--plot ./p.svg"],
        ),
        (
            &["coherence", "in.csv", "-o", "-", "--json", "-"],
            &["-o and --json", "stdout"],
        ),
        (
            &["spectra", "in.csv", "-o", "in.csv"],
            &["-o in.csv", "input in.csv"],
        ),
        (
            &["simulate", "--params", "p.toml", "-o", "./p.toml"],
            &["-o ./p.toml", "--params p.toml"],
        ),
    ];
    for (args, expected) in cases {
        let before = listing(d);
        let out = spectral(args, d);
        assert_refusal(&format!("{args:?}"), &out, expected);
        assert_eq!(listing(d), before, "{args:?}");
    }
    let out = spectral(
        &[
            "coherence",
            "in.csv",
            "-o",
            "old.csv",
            "--plot",
            "./old.svg",
            "--json",
            "old.csv",
        ],
        d,
    );
    assert_refusal("-o and --json", &out, &["-o old.csv", "--json old.csv"]);
    let out = spectral(&["coherence", "-", "-o", "in.csv"], d);
    assert_refusal("stdin", &out, &[]);
    assert_eq!(std::fs::read(&input).unwrap(), original);
    assert_eq!(std::fs::read_to_string(d.join("old.csv")).unwrap(), "old\n");
}

/// A 1 MB tmpfs mounted on a fresh directory, unmounted when dropped; `None` (after saying
/// so) where mounting is not permitted.
struct SmallDisk {
    dir: tempfile::TempDir,
}

impl SmallDisk {
    fn mount() -> Option<Self> {
        let dir = tempfile::tempdir().unwrap();
        let mounted = Command::new("mount")
            .args(["-t", "tmpfs", "-o", "size=1m", "tmpfs"])
            .arg(dir.path())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !mounted {
            println!("skipped: cannot mount a 1 MB tmpfs here (needs root)");
            return None;
        }
        Some(SmallDisk { dir })
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

#[test]
fn a_full_disk_fails_naming_the_file_and_leaves_nothing() {
    let Some(disk) = SmallDisk::mount() else {
        return;
    };
    let work = tempfile::tempdir().unwrap();
    record(work.path());
    let target = disk.path().join("out.csv");
    let target_text = target.display().to_string();
    let out = spectral(
        &[
            "coherence",
            "in.csv",
            "--nperseg",
            "4096",
            "-o",
            &target_text,
        ],
        work.path(),
    );
    assert_refusal(
        "coherence to a full disk",
        &out,
        &[&format!(
            "{target_text}: cannot write: No space left on device"
        )],
    );
    assert!(
        listing(disk.path()).is_empty(),
        "{:?}",
        listing(disk.path())
    );

    // reproduce writes its set into a staging directory: a failure leaves none of it.
    let rep = disk.path().join("rep");
    let rep_text = rep.display().to_string();
    let out = spectral(
        &[
            "reproduce",
            "--quiet",
            "--out",
            &rep_text,
            "--steps",
            "40000",
            "--nperseg",
            "1024",
        ],
        work.path(),
    );
    assert_refusal(
        "reproduce to a full disk",
        &out,
        &[&format!("{rep_text}/"), "No space left on device"],
    );
    assert!(!stderr(&out).contains(".spectral-"), "{}", stderr(&out));
    assert!(
        listing(disk.path()).is_empty(),
        "{:?}",
        listing(disk.path())
    );
}

#[test]
fn reproduce_replaces_its_own_directory_whole_and_refuses_one_with_other_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run = |seed: &str| {
        spectral(
            &[
                "reproduce",
                "--quiet",
                "--out",
                "rep",
                "--steps",
                "40000",
                "--nperseg",
                "1024",
                "--seed",
                seed,
            ],
            d,
        )
    };
    let first = run("1");
    assert!(first.status.success(), "{}", stderr(&first));
    let files = listing(&d.join("rep"));
    let table = std::fs::read_to_string(d.join("rep/table5.csv")).unwrap();
    let second = run("2");
    assert!(second.status.success(), "{}", stderr(&second));
    assert_eq!(listing(&d.join("rep")), files);
    assert_ne!(
        std::fs::read_to_string(d.join("rep/table5.csv")).unwrap(),
        table
    );
    assert_eq!(listing(d), ["rep"]);

    std::fs::write(d.join("rep/notes.txt"), "mine\n").unwrap();
    let refused = run("3");
    assert_refusal("foreign file", &refused, &["rep", "notes.txt"]);
    assert_eq!(
        std::fs::read_to_string(d.join("rep/notes.txt")).unwrap(),
        "mine\n"
    );
    assert_eq!(listing(d), ["rep"]);
}

#[test]
fn reproduce_interrupted_while_writing_its_files_leaves_nothing() {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let mut child = with_default_signals(binary())
            .args(["reproduce", "--quiet", "--out", "rep", "--steps", "40000"])
            .args(["--nperseg", "1024"])
            .current_dir(d)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // The staging directory exists only while the files are written (about 0.1 s):
        // signal once it holds a few of them.
        let caught = loop {
            if child.try_wait().unwrap().is_some() {
                break false;
            }
            let staging = listing(d).into_iter().find(|n| n.ends_with(".dir"));
            let filled = staging.is_some_and(|s| {
                std::fs::read_dir(d.join(s)).is_ok_and(|entries| entries.count() >= 2)
            });
            if filled {
                // SAFETY: kill only sends a signal to our own child, which is still running.
                assert_eq!(unsafe { libc::kill(child.id() as i32, signal) }, 0);
                break true;
            }
        };
        let status = child.wait().unwrap();
        if !caught {
            println!("signal {signal}: the run finished before its files were being written");
            continue;
        }
        assert_eq!(status.signal(), Some(signal), "{status:?}");
        assert!(listing(d).is_empty(), "signal {signal}: {:?}", listing(d));
    }
}

#[test]
fn sizes_from_options_are_refused_before_anything_is_allocated() {
    let dir = tempfile::tempdir().unwrap();
    let small = data("miso_small.csv");
    let small = small.to_str().unwrap();
    std::fs::write(dir.path().join("x.raw"), [0u8; 16]).unwrap();
    let cases: [(&[&str], &[&str]); 6] = [
        (
            &["coherence", small, "--nperseg", "1000000000"],
            &["needs", "GB"],
        ),
        (
            &["coherence", small, "--nperseg", "9223372036854775808"],
            &["largest supported FFT length 2^30"],
        ),
        (
            &[
                "coherence",
                small,
                "--nperseg",
                "256",
                "--nfft",
                "1099511627776",
            ],
            &["nfft 1099511627776", "2^30"],
        ),
        (
            &[
                "coherence",
                "x.raw",
                "--format",
                "f32",
                "--fs",
                "1000",
                "--channels",
                "4294967296",
            ],
            &["--channels 4294967296", "65536"],
        ),
        (
            &[
                "simulate",
                "--steps",
                "18446744073709551615",
                "-o",
                "big.csv",
            ],
            &["--steps", "TB"],
        ),
        (
            &["coherence", small, "--skip-rows", "18446744073709551615"],
            &["--skip-rows"],
        ),
    ];
    for (args, expected) in cases {
        let start = std::time::Instant::now();
        let out = spectral(args, dir.path());
        assert_refusal(&args.join(" "), &out, expected);
        assert!(
            start.elapsed().as_secs() < 10,
            "{args:?} took {:?}",
            start.elapsed()
        );
    }
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, ["x.raw"], "files left behind");
}

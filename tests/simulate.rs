//! End-to-end tests of `spectral simulate` (the real binary).

use crate::common::{assert_refusal, spectral};
use std::process::Output;

const HEADER: &str =
    "time_s,frame_z_m,frame_roll_rad,inertial_force_n,engine_torque_nm,heat_flux_w";

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The value of a labelled summary line, as a number.
fn summary_value(summary: &str, label: &str) -> f64 {
    let line = summary
        .lines()
        .find(|line| line.trim_start().starts_with(label))
        .unwrap_or_else(|| panic!("no `{label}` in summary:\n{summary}"));
    line.split_whitespace().last().unwrap().parse().unwrap()
}

fn assert_usage_error(output: &Output, needle: &str) {
    assert_refusal("simulate", output, &[needle]);
}

#[test]
fn writes_the_contract_columns_and_a_labelled_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = spectral(
        &["simulate", "--steps", "2000", "-o", "run.csv"],
        dir.path(),
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let csv = std::fs::read_to_string(dir.path().join("run.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some(HEADER));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2000);
    assert!(rows.iter().all(|r| r.len() == 6));
    // time_s = n·dt with the default dt of 1e-4 s.
    for (n, row) in rows.iter().enumerate() {
        assert_eq!(row[0], n as f64 * 1e-4);
        assert!(row[1].abs() <= 0.005 && row[2].abs() <= 0.0125);
    }
    let summary = text(&out.stdout);
    assert_eq!(summary_value(&summary, "steps"), 2000.0);
    assert!((summary_value(&summary, "duration_s") - 0.2).abs() < 1e-12);
    // The summary's mean is the mean of the written heat-flux column.
    let mean = rows.iter().map(|r| r[5]).sum::<f64>() / rows.len() as f64;
    let reported = summary_value(&summary, "mean_heat_flux_w");
    assert!(
        (reported - mean).abs() < 1e-5 * mean,
        "{reported} vs {mean}"
    );
    for label in ["heat_energy_j", "std_heat_flux_w", "rms_heat_flux_w"] {
        assert!(summary_value(&summary, label) > 0.0);
    }
}

#[test]
fn default_run_reproduces_the_paper_classic_numbers() {
    // Full default run (524288 steps of 1e-4 s), summary only: paper Fig. 5 / Table 5.
    let dir = tempfile::tempdir().unwrap();
    let out = spectral(&["simulate"], dir.path());
    assert!(out.status.success(), "{}", text(&out.stderr));
    let summary = text(&out.stdout);
    let energy = summary_value(&summary, "heat_energy_j");
    let effective = summary_value(&summary, "std_heat_flux_w");
    assert!((energy / 4.85e8 - 1.0).abs() < 0.03, "A(T) {energy}");
    assert!(
        (effective / 8.261e6 - 1.0).abs() < 0.03,
        "std P {effective}"
    );
    assert!(
        std::fs::read_dir(dir.path()).unwrap().next().is_none(),
        "no file without -o"
    );
}

#[test]
fn same_seed_gives_identical_bytes_and_other_seeds_differ() {
    let dir = tempfile::tempdir().unwrap();
    for (name, seed) in [("a.csv", "7"), ("b.csv", "7"), ("c.csv", "8")] {
        let out = spectral(
            &[
                "simulate",
                "--steps",
                "3000",
                "--seed",
                seed,
                "--extra-channels",
                "-o",
                name,
            ],
            dir.path(),
        );
        assert!(out.status.success(), "{}", text(&out.stderr));
    }
    let read = |name| std::fs::read(dir.path().join(name)).unwrap();
    assert_eq!(read("a.csv"), read("b.csv"));
    let frame = |name| -> Vec<String> {
        text(&read(name))
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(1).unwrap().to_string())
            .collect()
    };
    let (a, c) = (frame("a.csv"), frame("c.csv"));
    assert_eq!(a.len(), 3000);
    assert!(a.iter().zip(&c).filter(|(x, y)| x != y).count() > 2990);
}

#[test]
fn extra_channels_follow_the_contract_columns() {
    let dir = tempfile::tempdir().unwrap();
    let out = spectral(
        &[
            "simulate",
            "--mounts",
            "hydraulic",
            "--steps",
            "500",
            "--extra-channels",
            "-o",
            "x.csv",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let csv = std::fs::read_to_string(dir.path().join("x.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(header[..6].join(","), HEADER);
    assert_eq!(header[6..8], ["body_z_m", "body_roll_rad"]);
    assert_eq!(header[8], "mount1_deformation_m");
    assert_eq!(header[12], "mount1_force_n");
    assert_eq!(header[16], "mount1_heat_flux_w");
    assert_eq!(header[20], "heat_energy_j");
    assert_eq!(header.len(), 21);
    // Per-mount fluxes add up to the total, and the last cumulative heat is A(T).
    let mut last = Vec::new();
    for line in csv.lines().skip(1) {
        let row: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        let mounts: f64 = row[16..20].iter().sum();
        assert!((mounts - row[5]).abs() <= 1e-9 * row[5].abs() + 1e-6);
        last = row;
    }
    let energy = summary_value(&text(&out.stdout), "heat_energy_j");
    assert!((last[20] / energy - 1.0).abs() < 2e-6); // summary prints 7 digits
}

#[test]
fn csv_to_stdout_moves_the_summary_to_stderr() {
    let dir = tempfile::tempdir().unwrap();
    let out = spectral(&["simulate", "--steps", "10", "-o", "-"], dir.path());
    assert!(out.status.success());
    let stdout = text(&out.stdout);
    assert_eq!(stdout.lines().next(), Some(HEADER));
    assert_eq!(stdout.lines().count(), 11);
    assert!(text(&out.stderr).contains("heat_energy_j"));
}

#[test]
fn hydraulic_mount_list_selects_mounts() {
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        let mut all = vec!["simulate", "--steps", "20000"];
        all.extend_from_slice(args);
        let out = spectral(&all, dir.path());
        assert!(out.status.success(), "{}", text(&out.stderr));
        summary_value(&text(&out.stdout), "heat_energy_j")
    };
    let classic = run(&[]);
    let all_four = run(&["--mounts", "hydraulic"]);
    let two = run(&["--hydraulic-mounts", "1,2"]);
    // Damping ratio 100 on all four mounts, (2·100 + 2·1)/4 = 50.5 on two.
    assert!((all_four / classic / 100.0 - 1.0).abs() < 0.05);
    assert!((two / classic / 50.5 - 1.0).abs() < 0.05);
}

#[test]
fn bad_input_is_one_line_exit_2_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let default = include_str!("../data/fap1314.toml");
    std::fs::write(
        dir.path().join("unknown.toml"),
        default.replace("gamma_rad = 0.0", "gamma_rad = 0.0\ngama_rad = 0.1"),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("missing.toml"),
        default.replace("speed_rpm = 1300.0", ""),
    )
    .unwrap();
    std::fs::write(dir.path().join("broken.toml"), "[powertrain\n").unwrap();
    let cases: [(&[&str], &str); 9] = [
        (&["--params", "unknown.toml"], "gama_rad"),
        (&["--params", "missing.toml"], "speed_rpm"),
        (&["--params", "broken.toml"], "broken.toml"),
        (&["--params", "absent.toml"], "absent.toml"),
        (&["--dt=0"], "--dt"),
        (&["--dt=-1e-4"], "--dt"),
        (&["--steps", "0"], "--steps"),
        (&["--hydraulic-mounts", "1,5"], "--hydraulic-mounts"),
        (
            &["--mounts", "classic", "--hydraulic-mounts", "1"],
            "--hydraulic-mounts",
        ),
    ];
    for (args, needle) in cases {
        let mut all = vec!["simulate", "-o", "out.csv"];
        all.extend_from_slice(args);
        let out = spectral(&all, dir.path());
        assert_usage_error(&out, needle);
        assert!(!dir.path().join("out.csv").exists(), "{args:?} left a file");
    }
    let out = spectral(&["simulate", "-o", "no/such/dir/run.csv"], dir.path());
    assert_usage_error(&out, "does not exist");
    // A diverging run is an error too, not a file of NaN.
    let out = spectral(
        &["simulate", "--dt", "1", "--steps", "200", "-o", "out.csv"],
        dir.path(),
    );
    assert_usage_error(&out, "diverged");
    assert!(!dir.path().join("out.csv").exists());
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|name| !name.ends_with(".toml"))
        .collect();
    assert!(leftovers.is_empty(), "left behind: {leftovers:?}");
}

#[test]
fn coherence_reads_the_simulation_output_with_no_options() {
    let dir = tempfile::tempdir().unwrap();
    let out = spectral(
        &["simulate", "--steps", "65536", "-o", "run.csv"],
        dir.path(),
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = spectral(&["coherence", "run.csv"], dir.path());
    assert!(
        out.status.success(),
        "coherence failed: {}",
        text(&out.stderr)
    );
    let summary = text(&out.stdout);
    for input in [
        "frame_z_m",
        "frame_roll_rad",
        "inertial_force_n",
        "engine_torque_nm",
    ] {
        assert!(summary.contains(input), "{input} missing from:\n{summary}");
    }
}

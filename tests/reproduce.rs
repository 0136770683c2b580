//! End-to-end tests of `spectral reproduce`: a short run, the full default run (the paper's
//! 524288 steps, a few seconds in the test profile) and its bad inputs.

use crate::common::{spectral, stderr};

use std::collections::HashMap;
use std::path::Path;

/// Split a CSV line, honouring double quotes (the quantity names of table5.csv).
fn fields(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    for c in line.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut field)),
            _ => field.push(c),
        }
    }
    out.push(field);
    out
}

/// Rows of a CSV as maps from column name to text.
/// Two printed values equal to round-off (1e-12 relative), as two routes through the Welch
/// products (the study in memory, the command on a file) are, since the products may fuse
/// multiplies with adds; NaN equals NaN.
fn assert_round_off(ours: &str, theirs: &str, what: &str) {
    let (a, b): (f64, f64) = (ours.parse().unwrap(), theirs.parse().unwrap());
    assert_round_off_of(ours, theirs, a.abs().max(b.abs()), what);
}

/// Two printed values equal to round-off relative to `scale`: for the parts of the output's
/// spectrum (noise, coherent outputs), the output's own spectrum in the bin, the diagonal
/// entry they are differences of; NaN equals NaN.
fn assert_round_off_of(ours: &str, theirs: &str, scale: f64, what: &str) {
    let (a, b): (f64, f64) = (ours.parse().unwrap(), theirs.parse().unwrap());
    let close = (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-12 * scale;
    assert!(close, "{what}: {ours} against {theirs} (scale {scale})");
}

fn rows(path: &Path) -> Vec<HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = fields(lines.next().unwrap());
    lines
        .map(|line| header.iter().cloned().zip(fields(line)).collect())
        .collect()
}

fn number(row: &HashMap<String, String>, key: &str) -> f64 {
    row[key]
        .parse()
        .unwrap_or_else(|_| panic!("{key} = '{}' is not a number", row[key]))
}

/// table5.csv's `ours` by quantity.
fn table5(dir: &Path) -> HashMap<String, (Option<f64>, f64)> {
    rows(&dir.join("table5.csv"))
        .into_iter()
        .map(|r| {
            let paper = r["paper"].parse().ok();
            (r["quantity"].clone(), (paper, number(&r, "ours")))
        })
        .collect()
}

/// partial_coherence_tables.csv rows for one run and output.
fn coherence_rows<'a>(
    all: &'a [HashMap<String, String>],
    mounts: &str,
    output: &str,
) -> Vec<&'a HashMap<String, String>> {
    let rows: Vec<_> = all
        .iter()
        .filter(|r| r["mounts"] == mounts && r["output"] == output)
        .collect();
    assert_eq!(rows.len(), 4, "{mounts} {output}");
    rows
}

#[test]
fn short_run_writes_every_file_with_sound_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let out = spectral(
        &[
            "reproduce",
            "--out",
            "out",
            "--steps",
            "40000",
            "--nperseg",
            "1024",
            "--seed",
            "3",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    // stderr is not a terminal here: no progress bar, nothing else.
    assert_eq!(stderr(&out), "");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("Table 5 (paper vs ours)"), "{stdout}");
    assert!(stdout.contains("wrote out/report.md"), "{stdout}");
    let out_dir = dir.path().join("out");
    let mut files: Vec<String> = std::fs::read_dir(&out_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut expected = vec![
        "fig5_heat_amount.svg".to_string(),
        "partial_coherence_tables.csv".to_string(),
        "report.md".to_string(),
        "sources_heat_flux_shares.csv".to_string(),
        "table5.csv".to_string(),
    ];
    for name in [
        "runup_map.csv",
        "runup_order2.csv",
        "runup_deformation.svg",
        "runup_rpm_map.svg",
        "runup_order2.svg",
        "runup_order2_shares.svg",
    ] {
        expected.push(name.to_string());
    }
    for mounts in ["classic", "hydraulic"] {
        expected.push(format!("heat_{mounts}_envelope.csv"));
        expected.push(format!("fig6_heat_flux_{mounts}.svg"));
        expected.push(format!("sources_heat_flux_{mounts}.csv"));
        expected.push(format!("sources_heat_flux_{mounts}.svg"));
        for output in ["heat_flux_w", "mount1_deformation_m", "mount1_force_n"] {
            expected.push(format!("coherence_{mounts}_{output}.csv"));
            expected.push(format!("fig9_coherence_{mounts}_{output}.svg"));
        }
    }
    expected.sort();
    assert_eq!(files, expected, "no temporary file may be left either");

    // Table 5: a 4 s run has no value at 52 s, but the effective flux and the ratios settle
    // within seconds (docs/model.md: classic std ≈ 8.35e6 W, ratio ≈ 100, two mounts ≈ 50).
    let t = table5(&out_dir);
    assert!(t["classic: heat amount A at 52 s"].1.is_nan());
    assert_eq!(t["classic: heat amount A at 52 s"].0, Some(4.85e8));
    let classic_std = t["classic: effective heat flux (std of P)"].1;
    assert!((classic_std / 8.35e6 - 1.0).abs() < 0.03, "{classic_std}");
    let ratio = t["hydraulic / classic effective heat flux"].1;
    assert!((95.0..105.0).contains(&ratio), "{ratio}");
    let two = t["hydraulic on mounts 1, 2 only: A(T) / classic A(T)"].1;
    assert!((45.0..56.0).contains(&two), "{two}");
    // The mean flux is the analytic damping power of the frame velocity.
    for mounts in ["classic", "hydraulic"] {
        let mean = t[&format!("{mounts}: mean heat flux A(T)/T")].1;
        let analytic = t[&format!("{mounts}: analytic mean heat flux (docs/model.md)")].1;
        assert!(
            (mean / analytic - 1.0).abs() < 0.02,
            "{mounts}: {mean} vs {analytic}"
        );
    }

    // Tables 6/7: the heat flux is not linearly coherent with any input; the mount
    // deformation is, with the frame inputs B and C.
    let all = rows(&out_dir.join("partial_coherence_tables.csv"));
    for mounts in ["classic", "hydraulic"] {
        for row in coherence_rows(&all, mounts, "heat_flux_w") {
            let max = number(row, "partial_max");
            assert!(max < 0.2, "{mounts} heat {}: {max}", row["input"]);
            assert!(number(row, "paper_partial_min") > 0.2);
            // About α of the bins exceed the per-bin level by chance, not most of them.
            let significant = number(row, "significant_bins");
            let defined = number(row, "defined_bins");
            assert!(significant < 0.15 * defined, "{significant} of {defined}");
        }
        let deformation = coherence_rows(&all, mounts, "mount1_deformation_m");
        for row in &deformation[..2] {
            assert!(number(row, "partial_max") > 0.5, "{:?}", row);
            assert!(number(row, "significant_bins") > 0.9 * number(row, "bins"));
        }
        assert!(coherence_rows(&all, mounts, "mount1_force_n")[0]["paper_partial_min"].is_empty());
        // n_d of 77 Hann segments at 50 % overlap: 77/1.056 ≈ 73.
        let n_d = number(deformation[0], "n_d");
        assert!((n_d - 73.0).abs() < 1.0, "{n_d}");
    }

    // The per-bin CSV has the columns of `spectral coherence -o`.
    let bins = std::fs::read_to_string(out_dir.join("coherence_classic_heat_flux_w.csv")).unwrap();
    assert!(bins.starts_with(
        "frequency_hz,output_psd,ordinary_frame_z_m,ordinary_frame_roll_rad,\
         ordinary_inertial_force_n,ordinary_engine_torque_nm,partial_frame_z_m"
    ));
    assert_eq!(bins.lines().count(), 1 + 513);

    // The report reads top to bottom.
    let report = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    let mut position = 0;
    for heading in [
        "# FAP 1314 powertrain mounts",
        "## What was run",
        "## Table 5",
        "**What matches.**",
        "**What does not.**",
        "## Tables 6 and 7",
        "### classic mounts (paper: Table 6)",
        "### hydraulic mounts (paper: Table 7)",
        "**What does not match, and why.**",
        "## What drives the heat: the heat flux on nonlinear frame-velocity inputs",
        "**The derivative.** u_z and u_φ are *forward* differences",
        "| noise (not explained) |",
        "**What drives the heat, classic mounts.** The frame's vertical and roll velocities, \
         through the damping, supply",
        "](sources_heat_flux_classic.svg)",
        "**What drives the heat, hydraulic mounts.**",
        "](sources_heat_flux_hydraulic.svg)",
        "## The same analysis on linear responses",
        "## Run-up: which excitation drives mount 1 at each speed",
        "](runup_rpm_map.svg)",
        "## Figures",
        "## Files",
    ] {
        let found = report[position..]
            .find(heading)
            .unwrap_or_else(|| panic!("'{heading}' missing or out of order"));
        position += found;
    }
    assert!(report.contains("--seed 3 --steps 40000 --nperseg 1024"));
    assert!(report.contains("not comparable"), "short run must say so");
    assert!(report.contains("](fig9_coherence_classic_heat_flux_w.svg)"));
    // The report names nothing outside the repository.
    for outside in ["shared/", "MODEL.md"] {
        assert!(!report.contains(outside), "{outside}");
    }
    assert!(report.contains("docs/model.md in the miso repository"));

    check_sources(&out_dir, 1024);
    check_runup(&out_dir, &report);
}

/// The run-up of a short study: 48828 steps (40000 of 524288 of the 640000 of the full
/// run-up), 94 segments of 1024: bins of 150 rpm so that each holds eight or more.
fn check_runup(out_dir: &Path, report: &str) {
    let cut = rows(&out_dir.join("runup_order2.csv"));
    let rpm: Vec<f64> = cut.iter().map(|r| number(r, "rpm")).collect();
    let expected: Vec<f64> = (6..=16).map(|b| 150.0 * b as f64).collect();
    assert_eq!(rpm, expected);
    // The order-2 cut against 4·m_r·r·λ·ω²/√2 with the parameters read from
    // data/fap1314.toml, away from the sweep's ends.
    let params = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/fap1314.toml"),
    )
    .unwrap();
    let value = |key: &str| -> f64 {
        let line = params
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{key} ")))
            .unwrap_or_else(|| panic!("{key}"));
        line.split('=')
            .nth(1)
            .unwrap()
            .split('#')
            .next()
            .unwrap()
            .trim()
            .parse()
            .unwrap()
    };
    let factor = 4.0 * value("reduced_mass_kg") * value("crank_radius_m") * value("crank_ratio");
    for row in &cut[1..cut.len() - 1] {
        let omega = number(row, "rpm") * std::f64::consts::PI / 30.0;
        let centre = factor * omega * omega / 2f64.sqrt();
        // The bin's power mean of ω² lies within the ω² of its edges.
        let known = number(row, "inertial_force_order_2_known_rms_n");
        let spread = 2.0 * 75.0 / number(row, "rpm") + 1e-3;
        assert!((known / centre - 1.0).abs() < spread, "{known} vs {centre}");
        let ours = number(row, "inertial_force_order_2_rms_n");
        // A 4.9 s sweep: three to eight blocks of 4 revolutions a bin.
        assert!((ours / known - 1.0).abs() < 0.05, "{ours} vs {known}");
        assert!(number(row, "blocks") >= 1.0);
    }
    // The shares of each excitation and the noise add up to the response spectrum.
    let mut dominant = Vec::new();
    for row in &cut {
        let shares: Vec<f64> = [
            "share_frame_z_m",
            "share_frame_roll_rad",
            "share_inertial_force_n",
            "share_engine_torque_nm",
            "share_noise",
        ]
        .iter()
        .map(|k| number(row, k))
        .collect();
        if shares[0].is_nan() {
            continue;
        }
        let total: f64 = shares.iter().sum();
        assert!((total - 1.0).abs() < 1e-6, "{shares:?}");
        let order2 = number(row, "order_2_frequency_hz");
        assert!((order2 - 2.0 * number(row, "rpm") / 60.0).abs() <= 10000.0 / 1024.0 / 2.0);
        if shares[2] > 0.5 {
            dominant.push(number(row, "rpm"));
        }
    }
    // The sentence of the report follows the shares.
    if dominant.is_empty() {
        assert!(
            report.contains("dominates the mount-1 deformation at the second order at no speed")
        );
    } else {
        let first = format!("{:.0}", dominant[0]);
        assert!(
            report.contains(&format!("at the second order from {first}"))
                || report.contains(&format!("at the second order at {first}"))
        );
    }
    // The map: 11 bins of 513 frequencies, with the columns of `spectral rpm-map -o`.
    let map = std::fs::read_to_string(out_dir.join("runup_map.csv")).unwrap();
    assert!(map.starts_with("rpm,frequency_hz,averages,output_psd,ordinary_frame_z_m,"));
    assert_eq!(map.lines().count(), 1 + 11 * 513);
    let svg = std::fs::read_to_string(out_dir.join("runup_rpm_map.svg")).unwrap();
    assert_eq!(
        svg.matches("partial coherence of mount1_deformation_m with")
            .count(),
        4
    );
}

/// Mean over the bins above 0 Hz of a per-bin column.
fn band_mean(rows: &[Vec<f64>], column: usize) -> f64 {
    rows[1..].iter().map(|r| r[column]).sum::<f64>() / (rows.len() - 1) as f64
}

/// The heat flux on the frame-velocity terms: forward differences explain it, central ones
/// do not; the coherent output spectra and the noise add up to the heat-flux spectrum, per
/// bin and integrated; the figure and the CSVs are written.
fn check_sources(out_dir: &Path, nperseg: usize) {
    let shares = rows(&out_dir.join("sources_heat_flux_shares.csv"));
    assert_eq!(shares.len(), 2 * 6);
    for mounts in ["classic", "hydraulic"] {
        let (header, bins) =
            crate::common::read_csv(&out_dir.join(format!("sources_heat_flux_{mounts}.csv")));
        assert_eq!(
            header,
            [
                "frequency_hz",
                "output_psd",
                "coherent_output_psd_frame_z_rate_sq",
                "coherent_output_psd_frame_roll_rate_sq",
                "coherent_output_psd_frame_rate_cube_sum",
                "coherent_output_psd_inertial_force_n",
                "coherent_output_psd_engine_torque_nm",
                "noise_psd",
                "multiple",
                "multiple_central",
            ]
        );
        assert_eq!(bins.len(), nperseg / 2 + 1);
        let forward = band_mean(&bins, 8);
        let central = band_mean(&bins, 9);
        assert!(forward > 0.98, "{mounts}: forward differences {forward}");
        assert!(central < 0.3, "{mounts}: central differences {central}");
        // Σ coherent output spectra + noise = output spectrum, at every bin.
        for row in &bins[1..] {
            let sum: f64 = row[2..8].iter().sum();
            assert!((sum / row[1] - 1.0).abs() < 1e-9, "{row:?}");
        }
        // The shares are those spectra integrated over the bins above 0 Hz, and add up to 1.
        let mine: Vec<_> = shares.iter().filter(|r| r["mounts"] == mounts).collect();
        assert_eq!(mine.len(), 6);
        assert_eq!(mine[5]["input"], "noise");
        let total: f64 = bins[1..].iter().map(|r| r[1]).sum();
        for (i, row) in mine.iter().enumerate() {
            let integrated = bins[1..].iter().map(|r| r[2 + i]).sum::<f64>() / total;
            let share = number(row, "share");
            assert!(
                (share - integrated).abs() < 1e-12,
                "{mounts} {}",
                row["input"]
            );
            assert!((number(row, "multiple_mean") - forward).abs() < 1e-12);
            assert!((number(row, "multiple_central_mean") - central).abs() < 1e-12);
        }
        let sum: f64 = mine.iter().map(|r| number(r, "share")).sum();
        assert!((sum - 1.0).abs() < 1e-9, "{mounts}: shares add up to {sum}");
        let sum: f64 = mine.iter().map(|r| number(r, "share_central")).sum();
        assert!(
            (sum - 1.0).abs() < 1e-9,
            "{mounts}: central shares add up to {sum}"
        );
        // The frame velocity supplies the heat; D and E next to nothing.
        let frame: f64 = mine[..3].iter().map(|r| number(r, "share")).sum();
        assert!(frame > 0.98, "{mounts}: {frame}");
        for row in &mine[3..5] {
            assert!(number(row, "share") < 0.01, "{mounts}: {row:?}");
        }
        let figure =
            std::fs::read_to_string(out_dir.join(format!("sources_heat_flux_{mounts}.svg")))
                .unwrap();
        assert!(figure.starts_with("<svg"), "{mounts}");
        for text in [
            "coherent output spectra",
            "coherent output of frame_z_rate_sq",
            "noise spectrum",
            "multiple coherence, central differences",
        ] {
            assert!(
                figure.contains(text),
                "{mounts}: '{text}' missing from the figure"
            );
        }
    }
}

#[test]
fn full_default_run_reproduces_the_classic_numbers_of_table_5() {
    let dir = tempfile::tempdir().unwrap();
    let started = std::time::Instant::now();
    let out = spectral(&["reproduce", "--quiet"], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    eprintln!("spectral reproduce (default) took {:?}", started.elapsed());
    let out_dir = dir.path().join("reproduce-out");
    let t = table5(&out_dir);
    // docs/model.md: classic within 1-2 % of the paper; hydraulic about 2× the paper; ratio ≈ 100.
    let (paper, ours) = t["classic: heat amount A at 52 s"];
    assert!((ours / paper.unwrap() - 1.0).abs() < 0.03, "{ours}");
    let (paper, ours) = t["classic: effective heat flux (std of P)"];
    assert!((ours / paper.unwrap() - 1.0).abs() < 0.03, "{ours}");
    let (_, ours) = t["hydraulic: heat amount A at 52 s"];
    assert!((ours / 4.95e10 - 1.0).abs() < 0.02, "{ours}");
    let (paper, ratio) = t["hydraulic / classic heat amount"];
    assert!((paper.unwrap() - 48.87).abs() < 0.01);
    assert!((97.0..103.0).contains(&ratio), "{ratio}");
    // The paper's 52.43 s run: 255 Hann segments of 4096 → n_d ≈ 241.6; with 2048 bins the
    // largest heat-flux partial coherence stays below ≈ 0.06.
    let all = rows(&out_dir.join("partial_coherence_tables.csv"));
    for mounts in ["classic", "hydraulic"] {
        for row in coherence_rows(&all, mounts, "heat_flux_w") {
            assert!((number(row, "n_d") - 241.6).abs() < 0.5);
            assert!(number(row, "partial_max") < 0.06, "{:?}", row);
        }
    }
    let report = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    assert!(report.contains("| classic: heat amount A at 52 s | J | 4.850e8 |"));
    check_sources(&out_dir, 4096);
}

/// The nonlinear inputs that `reproduce` forms in memory are those of `spectral coherence
/// --derive` on the simulated record: forward differences with `diff()`, central ones with
/// `gradient()`; the per-bin results agree to the last digit.
#[test]
fn sources_equal_the_coherence_command_on_the_simulated_record() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (steps, nperseg) = ("20000", "1024");
    let out = spectral(
        &[
            "reproduce",
            "--out",
            "out",
            "--steps",
            steps,
            "--nperseg",
            nperseg,
            "--seed",
            "3",
        ],
        d,
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let out = spectral(
        &["simulate", "--seed", "3", "--steps", steps, "-o", "run.csv"],
        d,
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let ours = rows(&d.join("out/sources_heat_flux_classic.csv"));
    let shares = rows(&d.join("out/sources_heat_flux_shares.csv"));
    for (derivative, column) in [("diff", "multiple"), ("gradient", "multiple_central")] {
        let rate = |x: &str| format!("{derivative}({x})");
        let (z, roll) = (rate("frame_z_m"), rate("frame_roll_rad"));
        let cube = format!(
            "abs({z} - 0.4*{roll})^3 + abs({z} + 0.4*{roll})^3 + abs({z} - 0.4*{roll})^3 + abs({z} + 0.4*{roll})^3"
        );
        // The definitions as the report and the shares file state them (forward differences).
        if derivative == "diff" {
            let stated: Vec<&str> = shares[..3]
                .iter()
                .map(|r| r["definition"].as_str())
                .collect();
            assert_eq!(
                stated,
                [format!("{z}^2"), format!("{roll}^2"), cube.clone()]
            );
        }
        let out = spectral(
            &[
                "coherence",
                "run.csv",
                "--fs",
                "10000",
                "--nperseg",
                nperseg,
                "--derive",
                &format!("frame_z_rate_sq={z}^2"),
                "--derive",
                &format!("frame_roll_rate_sq={roll}^2"),
                "--derive",
                &format!("frame_rate_cube_sum={cube}"),
                "--inputs",
                "frame_z_rate_sq,frame_roll_rate_sq,frame_rate_cube_sum,inertial_force_n,engine_torque_nm",
                "--output",
                "heat_flux_w",
                "-o",
                &format!("{derivative}.csv"),
            ],
            d,
        );
        assert!(out.status.success(), "{}", stderr(&out));
        let theirs = rows(&d.join(format!("{derivative}.csv")));
        assert_eq!(theirs.len(), ours.len());
        for (a, b) in ours.iter().zip(&theirs) {
            assert_round_off(
                &a[column],
                &b["multiple"],
                &format!("{derivative} at {} Hz", a["frequency_hz"]),
            );
            if derivative == "diff" {
                for key in ["frequency_hz", "output_psd"] {
                    assert_round_off(
                        &a[key],
                        &b[key],
                        &format!("{key} at {} Hz", a["frequency_hz"]),
                    );
                }
                let output_psd = number(a, "output_psd");
                assert_round_off_of(
                    &a["noise_psd"],
                    &b["noise_psd"],
                    output_psd,
                    &format!("noise_psd at {} Hz", a["frequency_hz"]),
                );
                for name in [
                    "frame_z_rate_sq",
                    "frame_roll_rate_sq",
                    "frame_rate_cube_sum",
                    "inertial_force_n",
                    "engine_torque_nm",
                ] {
                    let key = format!("coherent_output_psd_{name}");
                    assert_round_off_of(
                        &a[&key],
                        &b[&key],
                        output_psd,
                        &format!("{key} at {} Hz", a["frequency_hz"]),
                    );
                }
            }
        }
    }
}

#[test]
fn bad_inputs_exit_2_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("a_file"), "x").unwrap();
    std::fs::write(d.join("bad.toml"), "[vehicle]\nunknown_key = 1\n").unwrap();
    for (args, expect) in [
        (vec!["reproduce", "--out", "a_file"], "not a directory"),
        (
            vec!["reproduce", "--steps", "100"],
            "--steps 100 with --nperseg 4096: not enough samples",
        ),
        (
            vec!["reproduce", "--steps", "5000", "--nperseg", "2048"],
            "4 inputs need at least 5 segments, got 3",
        ),
        (
            vec!["reproduce", "--params", "missing.toml"],
            "missing.toml",
        ),
        (vec!["reproduce", "--params", "bad.toml"], "bad.toml"),
        (vec!["reproduce", "--level", "1.5"], "--level"),
    ] {
        let out = spectral(&args, d);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        let message = stderr(&out);
        assert_eq!(message.trim_end().lines().count(), 1, "{message}");
        assert!(message.starts_with("spectral: error: "), "{message}");
        assert!(message.contains(expect), "{args:?}: {message}");
    }
    // None of them created the default output directory.
    assert!(!d.join("reproduce-out").exists());
}

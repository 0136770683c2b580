//! End-to-end tests of the run-up tools: `spectral simulate --run-up`, `spectral rpm-map`
//! and `spectral orders`.

use crate::common::{assert_refusal, read_csv, spectral, stderr};
use std::path::Path;

const INPUTS: &str = "frame_z_m,frame_roll_rad,inertial_force_n,engine_torque_nm";

fn column(header: &[String], rows: &[Vec<f64>], name: &str) -> Vec<f64> {
    let c = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    rows.iter().map(|r| r[c]).collect()
}

fn run_ok(args: &[&str], dir: &Path) {
    let out = spectral(args, dir);
    assert!(out.status.success(), "{args:?}: {}", stderr(&out));
}

#[test]
fn constant_speed_map_equals_coherence() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A run "up" from 1300 to 1300 rpm: the constant speed, with its speed column.
    run_ok(
        &[
            "simulate",
            "--run-up",
            "1300:1300",
            "--steps",
            "30000",
            "-o",
            "run.csv",
        ],
        d,
    );
    let welch = ["--nperseg", "1024"];
    let mut map_args = vec![
        "rpm-map",
        "run.csv",
        "--rpm",
        "engine_speed_rpm",
        "--inputs",
        INPUTS,
        "--output",
        "heat_flux_w",
        "--rpm-step",
        "50",
        "--rpm-range",
        "1250:1350",
        "-o",
        "map.csv",
    ];
    map_args.extend(welch);
    run_ok(&map_args, d);
    let mut coherence_args = vec![
        "coherence",
        "run.csv",
        "--inputs",
        INPUTS,
        "--output",
        "heat_flux_w",
        "-o",
        "coh.csv",
    ];
    coherence_args.extend(welch);
    run_ok(&coherence_args, d);
    let (map_header, map_rows) = read_csv(&d.join("map.csv"));
    let (coh_header, coh_rows) = read_csv(&d.join("coh.csv"));
    let rpm = column(&map_header, &map_rows, "rpm");
    let bins = coh_rows.len();
    assert_eq!(rpm.len(), 3 * bins);
    assert!(rpm[..bins].iter().all(|&r| r == 1250.0));
    assert!(rpm[bins..2 * bins].iter().all(|&r| r == 1300.0));
    // The empty bins: written, with 0 averages and NaN.
    let averages = column(&map_header, &map_rows, "averages");
    let multiple = column(&map_header, &map_rows, "multiple");
    assert!(averages[..bins].iter().all(|&a| a == 0.0));
    assert!(multiple[..bins].iter().all(|m| m.is_nan()));
    assert!(multiple[2 * bins..].iter().all(|m| m.is_nan()));
    let mut compared = 0;
    for name in &coh_header {
        if !map_header.contains(name) {
            continue;
        }
        let expected = column(&coh_header, &coh_rows, name);
        let got = column(&map_header, &map_rows, name);
        for (k, (&e, &g)) in expected.iter().zip(&got[bins..2 * bins]).enumerate() {
            let same = (e.is_nan() && g.is_nan()) || (e - g).abs() <= 1e-12 * e.abs().max(1e-300);
            assert!(same, "{name} at bin {k}: coherence {e}, rpm map {g}");
        }
        compared += 1;
    }
    // frequency_hz, averages, output_psd, 4 ordinary, 4 partial, multiple, significance
    // of ordinary, 4 partial and multiple: 18.
    assert_eq!(compared, 18);
}

#[test]
fn run_up_map_from_the_tacho_covers_the_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run_ok(
        &[
            "simulate",
            "--run-up",
            "1000:1400",
            "--steps",
            "40000",
            "-o",
            "run.csv",
        ],
        d,
    );
    let (header, rows) = read_csv(&d.join("run.csv"));
    assert_eq!(header.last().map(String::as_str), Some("tacho_v"));
    assert_eq!(header[header.len() - 2], "engine_speed_rpm");
    run_ok(
        &[
            "rpm-map",
            "run.csv",
            "--tacho",
            "tacho_v",
            "--pulses-per-rev",
            "1",
            "--inputs",
            INPUTS,
            "--output",
            "heat_flux_w",
            "--rpm-step",
            "100",
            "--nperseg",
            "1024",
            "-o",
            "map.csv",
            "--plot",
            "map.svg",
            "--order-lines",
            "2,4",
            "--plot-max-frequency",
            "200",
        ],
        d,
    );
    // Colour maps: the autospectrum and the four partial coherences, five rpm bins, the
    // 21 frequency bins up to 200 Hz (fs 10 kHz, 1024 per segment: 9.77 Hz apart).
    let svg = std::fs::read_to_string(d.join("map.svg")).unwrap();
    check_map_svg(&svg, 5, 5 * 21, 2, "frequency (Hz)");
    for name in INPUTS.split(',').skip(1) {
        assert!(svg.contains(&format!("with {name} · ")), "{name}");
    }
    let (map_header, map_rows) = read_csv(&d.join("map.csv"));
    let mut rpm = column(&map_header, &map_rows, "rpm");
    rpm.dedup();
    assert_eq!(rpm, [1000.0, 1100.0, 1200.0, 1300.0, 1400.0]);
    // Every segment is in one bin: 40000 samples, 1024 per segment, hop 512: 77.
    let segments = column(&map_header, &map_rows, "segments");
    let bins = 513;
    let total: f64 = (0..5).map(|b| segments[b * bins]).sum();
    assert_eq!(total, 77.0);
    assert_eq!(rows.len(), 40000);

    // The file is streamed (segments to their bins as they arrive, the tacho in passes of
    // its own); stdin, read once, is held whole and mapped by the whole-record route. Both
    // give the same map, bit for bit; so does the level given rather than found.
    let map_args = |file: &'static str, extra: &[&'static str]| {
        let mut args = vec![
            "rpm-map",
            file,
            "--tacho",
            "tacho_v",
            "--pulses-per-rev",
            "1",
            "--inputs",
            INPUTS,
            "--output",
            "heat_flux_w",
            "--rpm-step",
            "100",
            "--nperseg",
            "1024",
            "-o",
            "other.csv",
        ];
        args.extend_from_slice(extra);
        args
    };
    let whole = std::process::Command::new(env!("CARGO_BIN_EXE_spectral"))
        .args(map_args("-", &["--format", "csv"]))
        .current_dir(d)
        .stdin(std::fs::File::open(d.join("run.csv")).unwrap())
        .output()
        .unwrap();
    assert!(whole.status.success(), "{}", stderr(&whole));
    let streamed = std::fs::read(d.join("map.csv")).unwrap();
    assert_eq!(std::fs::read(d.join("other.csv")).unwrap(), streamed);
    // Halfway between 0 and 5 V, as the default finds it.
    run_ok(&map_args("run.csv", &["--tacho-level", "2.5"]), d);
    assert_eq!(std::fs::read(d.join("other.csv")).unwrap(), streamed);
}

/// Parse an rpm-map SVG: `panels` colour maps with their titles, axis labels and colour bars,
/// `cells` cells in each, `lines` order lines over each.
fn check_map_svg(svg: &str, panels: usize, cells: usize, lines: usize, y_label: &str) {
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert!(!svg.contains("NaN"));
    let elements = |tag: &str| -> Vec<&str> {
        svg.split(&format!("<{tag} "))
            .skip(1)
            .map(|e| &e[..e.find('>').unwrap()])
            .collect()
    };
    let texts: Vec<&str> = svg
        .split("<text")
        .skip(1)
        .map(|t| {
            let t = &t[t.find('>').unwrap() + 1..];
            t[..t.find("</text>").unwrap()].trim()
        })
        .collect();
    let count = |wanted: &str| texts.iter().filter(|t| **t == wanted).count();
    assert_eq!(count("engine speed (rpm)"), panels, "{texts:?}");
    assert_eq!(count(y_label), panels);
    assert_eq!(
        texts
            .iter()
            .filter(|t| t.starts_with("autospectrum of heat_flux_w"))
            .count(),
        1
    );
    assert_eq!(
        texts
            .iter()
            .filter(|t| t.starts_with("partial coherence of heat_flux_w with"))
            .count(),
        panels - 1
    );
    assert_eq!(count("partial coherence γ² (-)"), panels - 1);
    assert_eq!(
        texts
            .iter()
            .filter(|t| t.starts_with("G_yy (dB re 1 unit²/"))
            .count(),
        1
    );
    for order in ["order 2", "order 4"].iter().take(lines) {
        assert_eq!(count(order), panels, "{order}");
    }
    // Order lines: white polylines, one per order and panel.
    let white = elements("polyline")
        .into_iter()
        .filter(|p| p.contains("stroke=\"#FFFFFF\""))
        .count();
    assert_eq!(white, lines * panels);
    // Cells and colour bars (64 steps each): filled rectangles other than the white page.
    let filled = elements("rect")
        .into_iter()
        .filter(|r| !r.contains("fill=\"#FFFFFF\""))
        .count();
    assert_eq!(filled, panels * (cells + 64));
}

#[test]
fn bad_order_lines_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("r.csv"), "x,y,rpm\n1,2,1000\n").unwrap();
    for bad in ["2,x", "0", "-1", "nan", "inf", ""] {
        let out = spectral(
            &[
                "rpm-map",
                "r.csv",
                "--rpm",
                "rpm",
                "--inputs",
                "x",
                "--output",
                "y",
                "--rpm-step",
                "50",
                "--plot",
                "m.svg",
                &format!("--order-lines={bad}"),
            ],
            d,
        );
        assert_refusal(&format!("--order-lines {bad}"), &out, &["--order-lines"]);
    }
    assert!(!d.join("m.svg").exists());
}

#[test]
fn bad_speeds_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut csv = String::from("time_s,x,y,tacho,rpm\n");
    for n in 0..5000 {
        let t = n as f64 / 1000.0;
        let rpm = if n == 3000 { -5.0 } else { 1000.0 };
        csv.push_str(&format!(
            "{t},{},{},1.0,{rpm}\n",
            (n % 7) as f64,
            (n % 5) as f64
        ));
    }
    std::fs::write(d.join("bad.csv"), csv).unwrap();
    let base = ["rpm-map", "bad.csv", "--inputs", "x", "--output", "y"];
    let with = |extra: &[&str]| {
        let mut args = base.to_vec();
        args.extend(extra);
        spectral(&args, d)
    };
    let out = with(&[
        "--tacho",
        "tacho",
        "--pulses-per-rev",
        "1",
        "--rpm-step",
        "50",
        "-o",
        "m.csv",
    ]);
    assert_refusal("constant tacho", &out, &["bad.csv", "tacho", "constant"]);
    let out = with(&["--rpm", "rpm", "--rpm-step", "50", "-o", "m.csv"]);
    assert_refusal(
        "negative speed",
        &out,
        &["bad.csv", "sample 3000", "-5 rpm"],
    );
    let out = with(&["--rpm", "rpm", "--rpm-step", "0"]);
    assert_refusal("zero step", &out, &["--rpm-step"]);
    let out = with(&["--tacho", "tacho", "--rpm-step", "50"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(!d.join("m.csv").exists());
}

#[test]
fn orders_csv_writes_blocks_as_integers() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run_ok(
        &[
            "simulate",
            "--run-up",
            "1000:1400",
            "--steps",
            "40000",
            "-o",
            "run.csv",
        ],
        d,
    );
    for spectrum in [false, true] {
        let mut args = vec![
            "orders",
            "run.csv",
            "--tacho",
            "tacho_v",
            "--pulses-per-rev",
            "1",
            "--columns",
            "inertial_force_n,frame_z_m",
            "--orders",
            "2,4",
            "--rpm-step",
            "100",
            "--revolutions",
            "4",
            "-o",
            "cuts.csv",
        ];
        if spectrum {
            args.push("--spectrum");
        }
        run_ok(&args, d);
        let text = std::fs::read_to_string(d.join("cuts.csv")).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(header.last(), Some(&"blocks"));
        if !spectrum {
            assert_eq!(
                header,
                [
                    "rpm",
                    "inertial_force_n_order_2",
                    "inertial_force_n_order_4",
                    "frame_z_m_order_2",
                    "frame_z_m_order_4",
                    "blocks"
                ]
            );
        }
        let mut total = 0;
        for line in lines {
            let blocks = line.rsplit(',').next().unwrap();
            let count: usize = blocks
                .parse()
                .unwrap_or_else(|_| panic!("blocks '{blocks}' is not an integer: {line}"));
            total += count;
        }
        assert!(total > 0);
    }
}

//! End-to-end tests of the plots: `spectral coherence --plot` and the figures of
//! `spectral reproduce`, checked as SVG text (series, legends, axis labels, size).

use crate::common::{data, spectral, stderr};

use std::path::Path;

/// The text of every `<text>` element of an SVG.
fn texts(svg: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = svg;
    while let Some(start) = rest.find("<text") {
        rest = &rest[start..];
        let open_end = rest.find('>').unwrap() + 1;
        let close = rest.find("</text>").unwrap();
        let text = rest[open_end..close].trim();
        out.push(
            text.replace("&apos;", "'")
                .replace("&quot;", "\"")
                .replace("&lt;", "<")
                .replace("&gt;", ">")
                .replace("&amp;", "&"),
        );
        rest = &rest[close + 7..];
    }
    out
}

fn assert_svg(path: &Path) -> String {
    let svg = std::fs::read_to_string(path).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..svg.len().min(80)]);
    assert!(svg.trim_end().ends_with("</svg>"));
    assert!(!svg.contains("NaN"), "non-finite coordinates written");
    svg
}

#[test]
fn coherence_plot_has_every_series_legend_and_axis_label() {
    let dir = tempfile::tempdir().unwrap();
    let input = data("miso_small.csv");
    let out = spectral(
        &[
            "coherence",
            input.to_str().unwrap(),
            "--nperseg",
            "256",
            "--plot",
            "coherence.svg",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let svg = assert_svg(&dir.path().join("coherence.svg"));
    let texts = texts(&svg);
    for expected in [
        "ordinary engine_n",
        "ordinary road_m",
        "partial engine_n",
        "partial road_m · 1!",
        "multiple",
        "frequency (Hz)",
        "ordinary coherence γ² (-)",
        "partial / multiple coherence γ² (-)",
        "output response_m: ordinary coherence",
    ] {
        assert!(
            texts.iter().any(|t| t == expected),
            "no text '{expected}' in {texts:?}"
        );
    }
    // 2 ordinary + 2 partial + multiple lines, plus the legend samples.
    assert!(svg.matches("<polyline").count() >= 5);
    // Linear frequency axis from 0 Hz.
    assert!(texts.iter().any(|t| t == "0"));
    assert!(svg.len() < 200_000, "{} bytes", svg.len());
}

#[test]
fn log_frequency_axis_leaves_out_dc_and_labels_decades() {
    let dir = tempfile::tempdir().unwrap();
    let input = data("miso_small.csv");
    let out = spectral(
        &[
            "coherence",
            input.to_str().unwrap(),
            "--nperseg",
            "256",
            "--plot",
            "log.svg",
            "--log-frequency",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let svg = assert_svg(&dir.path().join("log.svg"));
    let texts = texts(&svg);
    assert!(texts.iter().any(|t| t == "10"), "{texts:?}");
    assert!(texts.iter().any(|t| t == "100"), "{texts:?}");
}

#[test]
fn degenerate_input_breaks_the_line_instead_of_writing_nan() {
    let dir = tempfile::tempdir().unwrap();
    // b is exactly 2·a: its conditioned spectrum is round-off, its partial coherence NaN.
    let mut csv = String::from("time_s,a,b,y\n");
    let mut lcg = miso_testkit::Lcg::new(12345);
    for n in 0..4096 {
        let a = lcg.centred();
        let y = a + 0.1 * ((n % 7) as f64 - 3.0);
        csv.push_str(&format!("{},{a},{},{y}\n", n as f64 * 0.001, 2.0 * a));
    }
    std::fs::write(dir.path().join("degenerate.csv"), csv).unwrap();
    let out = spectral(
        &[
            "coherence",
            "degenerate.csv",
            "--nperseg",
            "256",
            "--plot",
            "degenerate.svg",
            "-o",
            "degenerate_out.csv",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let table = std::fs::read_to_string(dir.path().join("degenerate_out.csv")).unwrap();
    assert!(table.contains("NaN"), "the case is not degenerate");
    let svg = assert_svg(&dir.path().join("degenerate.svg"));
    // The legend still names every series.
    assert!(texts(&svg).iter().any(|t| t == "ordinary b"));
}

#[test]
fn png_and_unknown_extensions_are_refused_without_leaving_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let input = data("miso_small.csv");
    for (name, expect) in [("plot.png", "write .svg"), ("plot.pdf", ".svg or .png")] {
        let out = spectral(
            &[
                "coherence",
                input.to_str().unwrap(),
                "--nperseg",
                "256",
                "--plot",
                name,
            ],
            dir.path(),
        );
        assert_eq!(out.status.code(), Some(2));
        let message = stderr(&out);
        assert_eq!(message.trim_end().lines().count(), 1, "{message}");
        assert!(
            message.contains(name) && message.contains(expect),
            "{message}"
        );
        assert!(!dir.path().join(name).exists());
    }
    let out = spectral(
        &[
            "coherence",
            input.to_str().unwrap(),
            "--nperseg",
            "256",
            "--plot",
            "missing/plot.svg",
        ],
        dir.path(),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("does not exist"), "{}", stderr(&out));
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn reproduce_figures_have_their_series_and_stay_small() {
    let dir = tempfile::tempdir().unwrap();
    let out = spectral(
        &[
            "reproduce",
            "--out",
            "figs",
            "--quiet",
            "--steps",
            "30000",
            "--nperseg",
            "1024",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let figs = dir.path().join("figs");

    let svg = assert_svg(&figs.join("fig5_heat_amount.svg"));
    let t = texts(&svg);
    for expected in [
        "classic mounts",
        "hydraulic mounts",
        "time t (s)",
        "heat amount A (J), log scale",
    ] {
        assert!(
            t.iter().any(|x| x == expected),
            "fig5: no '{expected}' in {t:?}"
        );
    }
    // Log axis: decade labels in scientific notation.
    assert!(
        t.iter().any(|x| x.ends_with("e8") || x.ends_with("e7")),
        "{t:?}"
    );

    for mounts in ["classic", "hydraulic"] {
        let svg = assert_svg(&figs.join(format!("fig6_heat_flux_{mounts}.svg")));
        let t = texts(&svg);
        assert!(t.iter().any(|x| x == "heat flux P (W)"), "{t:?}");
        assert!(
            t.iter()
                .any(|x| x == &format!("P = Σ F_i·Δ'_i, {mounts} mounts")),
            "{t:?}"
        );
        // 30000 samples reduced to an envelope.
        assert!(svg.len() < 100_000, "{} bytes", svg.len());
        for output in ["heat_flux_w", "mount1_deformation_m", "mount1_force_n"] {
            let svg = assert_svg(&figs.join(format!("fig9_coherence_{mounts}_{output}.svg")));
            let t = texts(&svg);
            for expected in [
                "partial frame_z_m",
                "partial frame_roll_rad · 1!",
                "partial inertial_force_n · 2!",
                "partial engine_torque_nm · 3!",
                "ordinary engine_torque_nm",
                "multiple",
            ] {
                assert!(
                    t.iter().any(|x| x == expected),
                    "{mounts} {output}: no '{expected}'"
                );
            }
            assert!(t.iter().any(|x| x.contains("significance level (n_d = ")));
            assert!(svg.len() < 250_000, "{} bytes", svg.len());
        }
    }
}

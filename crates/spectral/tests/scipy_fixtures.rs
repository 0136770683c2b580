//! Welch, CSD, coherence and windows against scipy.signal.
//!
//! Expected values come from `tests/fixtures/scipy_welch.json`, written by
//! `tests/fixtures/generate.py` (the file records the numpy and scipy versions; scipy 1.17.1
//! at the time of writing). Tolerances: 1e-10 relative per bin for spectra, with a floor of
//! 1e-13 of the spectrum's maximum for bins at round-off level (e.g. DC after constant
//! detrending with a boxcar window); 1e-12 absolute for coherence where both autospectra are
//! above that floor.

#![allow(clippy::needless_range_loop)] // bin loops index several parallel arrays

use miso_spectral::{Detrend, Scaling, Symmetry, Welch, WelchConfig, Window};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixtures {
    scipy: String,
    fs: f64,
    x: Vec<f64>,
    y: Vec<f64>,
    cases: Vec<Case>,
    windows: Vec<WindowCase>,
}

#[derive(Deserialize)]
struct Case {
    window: String,
    symmetric: bool,
    nperseg: usize,
    noverlap: usize,
    nfft: usize,
    detrend: String,
    scaling: String,
    length: usize,
    frequencies: Vec<f64>,
    pxx: Vec<f64>,
    pyy: Vec<f64>,
    pxy_re: Vec<f64>,
    pxy_im: Vec<f64>,
    coherence: Vec<f64>,
}

#[derive(Deserialize)]
struct WindowCase {
    window: String,
    length: usize,
    symmetric: bool,
    samples: Vec<f64>,
}

fn fixtures() -> Fixtures {
    let text = include_str!("fixtures/scipy_welch.json");
    serde_json::from_str(text).expect("fixture file parses")
}

fn symmetry(symmetric: bool) -> Symmetry {
    if symmetric {
        Symmetry::Symmetric
    } else {
        Symmetry::Periodic
    }
}

fn plan(case: &Case, fs: f64) -> Welch {
    let detrend = match case.detrend.as_str() {
        "none" => Detrend::None,
        "constant" => Detrend::Constant,
        "linear" => Detrend::Linear,
        other => panic!("unknown detrend {other}"),
    };
    let scaling = match case.scaling.as_str() {
        "density" => Scaling::Density,
        "spectrum" => Scaling::Spectrum,
        other => panic!("unknown scaling {other}"),
    };
    WelchConfig::new(fs, case.nperseg)
        .window(case.window.parse().unwrap())
        .symmetry(symmetry(case.symmetric))
        .noverlap(case.noverlap)
        .nfft(case.nfft)
        .detrend(detrend)
        .scaling(scaling)
        .build()
        .unwrap()
}

fn describe(case: &Case) -> String {
    format!(
        "{} sym={} nperseg={} noverlap={} nfft={} detrend={} scaling={} n={}",
        case.window,
        case.symmetric,
        case.nperseg,
        case.noverlap,
        case.nfft,
        case.detrend,
        case.scaling,
        case.length
    )
}

/// Largest per-bin error relative to `max(|expected_k|, 1e-13·max_k |expected_k|)`.
fn worst_relative(actual: &[(f64, f64)], expected: &[(f64, f64)]) -> f64 {
    assert_eq!(actual.len(), expected.len(), "bin count");
    let magnitude = |(re, im): (f64, f64)| re.hypot(im);
    let peak = expected.iter().copied().map(magnitude).fold(0.0, f64::max);
    actual
        .iter()
        .zip(expected)
        .map(|(&a, &e)| {
            let error = (a.0 - e.0).hypot(a.1 - e.1);
            error / magnitude(e).max(1e-13 * peak)
        })
        .fold(0.0, f64::max)
}

fn real(values: &[f64]) -> Vec<(f64, f64)> {
    values.iter().map(|&v| (v, 0.0)).collect()
}

#[test]
fn fixture_file_records_its_origin() {
    let f = fixtures();
    assert!(!f.scipy.is_empty());
    assert!(f.cases.len() >= 40, "{} cases", f.cases.len());
}

#[test]
fn welch_csd_and_coherence_match_scipy() {
    let f = fixtures();
    let mut failures = Vec::new();
    for case in &f.cases {
        let welch = plan(case, f.fs);
        let x = &f.x[..case.length];
        let y = &f.y[..case.length];
        let g = welch.spectral_matrix(&[x, y]).unwrap();
        assert_eq!(
            g.frequencies().len(),
            case.frequencies.len(),
            "{}",
            describe(case)
        );
        for (a, e) in g.frequencies().iter().zip(&case.frequencies) {
            assert!(
                (a - e).abs() <= 1e-12 * e.abs().max(1.0),
                "{}",
                describe(case)
            );
        }
        let pxy: Vec<(f64, f64)> = g.cross(0, 1).iter().map(|c| (c.re, c.im)).collect();
        let expected_pxy: Vec<(f64, f64)> = case
            .pxy_re
            .iter()
            .zip(&case.pxy_im)
            .map(|(&re, &im)| (re, im))
            .collect();
        let errors = [
            ("pxx", worst_relative(&real(&g.auto(0)), &real(&case.pxx))),
            ("pyy", worst_relative(&real(&g.auto(1)), &real(&case.pyy))),
            ("pxy", worst_relative(&pxy, &expected_pxy)),
        ];
        for (name, error) in errors {
            if error > 1e-10 {
                failures.push(format!("{name}: {error:.3e} for {}", describe(case)));
            }
        }
        let peak_x = case.pxx.iter().copied().fold(0.0, f64::max);
        let peak_y = case.pyy.iter().copied().fold(0.0, f64::max);
        let coherence = g.coherence(0, 1);
        for k in 0..coherence.len() {
            if case.pxx[k] < 1e-13 * peak_x || case.pyy[k] < 1e-13 * peak_y {
                continue; // round-off level: the ratio is noise in any implementation
            }
            let error = (coherence[k] - case.coherence[k]).abs();
            if error > 1e-12 {
                failures.push(format!(
                    "coherence bin {k}: {error:.3e} for {}",
                    describe(case)
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} mismatches:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn windows_match_scipy_get_window() {
    let f = fixtures();
    for case in &f.windows {
        let window: Window = case.window.parse().unwrap();
        let samples = window
            .samples(case.length, symmetry(case.symmetric))
            .unwrap();
        assert_eq!(samples.len(), case.samples.len());
        for (n, (a, e)) in samples.iter().zip(&case.samples).enumerate() {
            assert!(
                (a - e).abs() <= 1e-14 * e.abs().max(1.0),
                "{} len {} sym {} sample {n}: {a} vs {e}",
                case.window,
                case.length,
                case.symmetric
            );
        }
    }
}

//! Conditioned reverse path on a simulated Duffing oscillator
//! `m·ẍ + c·ẋ + k·x + k3·x³ = f(t)`: with the response `x` and its cube as inputs and the
//! force as output, ordered nonlinear term first, the conditioned FRF of `x` recovers the
//! dynamic stiffness `B(ω) = k − ω²m + iωc` of the underlying linear system, while the
//! ordinary estimate `G_xf/G_xx` absorbs the cubic stiffness and misses it.

#![allow(clippy::needless_range_loop)] // the shared helpers index their matrices

use crate::common::Rng;
use miso_spectral::{Complex64, Miso, WelchConfig};
use std::f64::consts::PI;

const M: f64 = 1.0;
/// Natural frequency of the linear part, Hz.
const FN: f64 = 10.0;
const ZETA: f64 = 0.05;
/// Sampling rate of the analysed records, Hz, and the integration steps per sample.
const FS: f64 = 256.0;
const SUBSTEPS: usize = 4;

fn stiffness() -> f64 {
    M * (2.0 * PI * FN).powi(2)
}

fn damping() -> f64 {
    2.0 * ZETA * (stiffness() * M).sqrt()
}

/// Low-pass windowed-sinc FIR (Hann), cutoff `fc` at rate `fs`, `taps` odd.
fn low_pass(fc: f64, fs: f64, taps: usize) -> Vec<f64> {
    let middle = (taps / 2) as f64;
    let h: Vec<f64> = (0..taps)
        .map(|n| {
            let t = n as f64 - middle;
            let sinc = if t == 0.0 {
                2.0 * fc / fs
            } else {
                (2.0 * PI * fc / fs * t).sin() / (PI * t)
            };
            let window = 0.5 - 0.5 * (2.0 * PI * n as f64 / (taps - 1) as f64).cos();
            sinc * window
        })
        .collect();
    let gain: f64 = h.iter().sum();
    h.iter().map(|v| v / gain).collect()
}

/// Force and response sampled at `FS`: RK4 at `FS·SUBSTEPS` with the force linear between
/// its values at the integration steps.
fn simulate(samples: usize, k3: f64, force_rms: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Rng::new(seed);
    let fine = samples * SUBSTEPS + 1;
    let rate = FS * SUBSTEPS as f64;
    let h = low_pass(35.0, rate, 161);
    let white = rng.white(fine + h.len());
    let mut force: Vec<f64> = (0..fine)
        .map(|n| h.iter().zip(&white[n..]).map(|(a, b)| a * b).sum())
        .collect();
    let rms = (force.iter().map(|v| v * v).sum::<f64>() / fine as f64).sqrt();
    for v in &mut force {
        *v *= force_rms / rms;
    }
    let (k, c) = (stiffness(), damping());
    let acceleration = |x: f64, v: f64, f: f64| (f - c * v - k * x - k3 * x * x * x) / M;
    let dt = 1.0 / rate;
    let (mut x, mut v) = (0.0, 0.0);
    let mut xs = Vec::with_capacity(samples);
    let mut fs = Vec::with_capacity(samples);
    for n in 0..fine - 1 {
        if n % SUBSTEPS == 0 {
            xs.push(x);
            fs.push(force[n]);
        }
        let (f0, f1) = (force[n], force[n + 1]);
        let fm = 0.5 * (f0 + f1);
        let (k1x, k1v) = (v, acceleration(x, v, f0));
        let (k2x, k2v) = (
            v + 0.5 * dt * k1v,
            acceleration(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v, fm),
        );
        let (k3x, k3v) = (
            v + 0.5 * dt * k2v,
            acceleration(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v, fm),
        );
        let (k4x, k4v) = (v + dt * k3v, acceleration(x + dt * k3x, v + dt * k3v, f1));
        x += dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        v += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
    (fs, xs)
}

#[test]
fn conditioned_reverse_path_recovers_the_linear_dynamic_stiffness() {
    let k = stiffness();
    // Cubic stiffness k3 = k per unit displacement², and a force that gives an RMS
    // displacement of about 0.5: at the RMS displacement the cubic term adds a quarter to the
    // stiffness (three quarters to the equivalent linear stiffness k + 3·k3·σ²), at the peaks
    // several times k.
    let k3 = k;
    let (force, x) = simulate(1 << 18, k3, 0.3 * k, 12);
    let rms = |s: &[f64]| (s.iter().map(|v| v * v).sum::<f64>() / s.len() as f64).sqrt();
    let x_rms = rms(&x);
    assert!((0.4..0.6).contains(&x_rms), "RMS displacement {x_rms}");
    let cube: Vec<f64> = x.iter().map(|v| v * v * v).collect();
    // A little measurement noise on the force.
    let mut rng = Rng::new(99);
    let noise = 0.01 * rms(&force);
    let measured: Vec<f64> = force.iter().map(|f| f + noise * rng.normal()).collect();
    // Channels: 0 = x, 1 = x³, 2 = f. 2048 samples per segment are 0.125 Hz per bin, fine
    // beside the 1 Hz half-power bandwidth of the linear resonance.
    let welch = WelchConfig::new(FS, 2048).build().unwrap();
    let g = welch.spectral_matrix(&[&x, &cube, &measured]).unwrap();
    // Reverse path: the nonlinear term first, then the linear input; output the force.
    let miso = Miso::analyse(&g, &[1, 0], 2).unwrap();
    assert!(miso.warnings.is_empty(), "{:?}", miso.warnings);
    // The other order leaves the cubic coefficient as the conditioned FRF of x³.
    let cubic_last = Miso::analyse(&g, &[0, 1], 2).unwrap();
    let exact = |f: f64| {
        let w = 2.0 * PI * f;
        Complex64::new(k - w * w * M, w * damping())
    };
    let band = 3.0..=25.0;
    let (mut conditioned_worst, mut ordinary_worst, mut cubic_worst) =
        ((0.0f64, 0.0), (0.0f64, 0.0), 0.0f64);
    let mut ordinary_best = f64::INFINITY;
    for bin in 0..g.bins() {
        let f = g.frequencies()[bin];
        if !band.contains(&f) {
            continue;
        }
        // The band is one of high multiple coherence: x and x³ explain the force.
        assert!(miso.multiple[bin] > 0.99, "{f} Hz: {}", miso.multiple[bin]);
        let b = exact(f);
        let conditioned = (miso.conditioned_frf[1][bin] - b).norm() / b.norm();
        let ordinary = (g.get(bin, 0, 2) / g.get(bin, 0, 0).re - b).norm() / b.norm();
        if conditioned > conditioned_worst.0 {
            conditioned_worst = (conditioned, f);
        }
        if ordinary > ordinary_worst.0 {
            ordinary_worst = (ordinary, f);
        }
        ordinary_best = ordinary_best.min(ordinary);
        let cubic = (cubic_last.conditioned_frf[1][bin] - k3).norm() / k3;
        cubic_worst = cubic_worst.max(cubic);
    }
    println!(
        "over {band:?} Hz: conditioned L_xf·x³ worst relative error {:.4} at {} Hz; \
         ordinary G_xf/G_xx worst {:.3} at {} Hz, best {:.3}; cubic coefficient worst {:.4}",
        conditioned_worst.0,
        conditioned_worst.1,
        ordinary_worst.0,
        ordinary_worst.1,
        ordinary_best,
        cubic_worst
    );
    assert!(conditioned_worst.0 < 0.05, "{conditioned_worst:?}");
    assert!(ordinary_worst.0 > 0.2, "{ordinary_worst:?}");
    assert!(cubic_worst < 0.05, "{cubic_worst}");
}

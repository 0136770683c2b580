//! Monte Carlo proof of the reliability statistics of `miso_spectral::stats`.
//!
//! Every record is drawn from a seeded SplitMix64 generator with Box–Muller normals; the
//! seeds and numbers of records are stated in each test and printed with the measured
//! values (`cargo test -p spectral --test stats_monte_carlo -- --nocapture`). Data: zero-mean
//! white Gaussian sources through short FIR filters; Welch with a periodic Hann window at
//! 50 % overlap, nperseg 128, no detrending (the sources have zero mean, and detrending
//! would change the low bins' statistics), so every record has 63 complex-valued bins
//! (1 … 63) and the two real-valued bins DC and Nyquist, which are checked separately.
//!
//! The "true" spectral matrix of the correlated system is the *expected* Welch matrix,
//! `E[G_ij(f)] ∝ Σ_l R_ij(l)·A(l)·e^{−iωl}` with `R_ij` the exact cross-covariance of the
//! filtered sources and `A(l) = Σ_n w[n]·w[n+l]` the window's autocorrelation, so window
//! leakage is part of the truth rather than an error; the true ordinary, partial and multiple
//! coherences, FRFs and coherent outputs come from conditioning it here, independently of
//! the library's code.

#![allow(clippy::needless_range_loop)] // bin loops index several parallel arrays

use miso_spectral::stats::*;
use miso_spectral::{Complex64, Detrend, Miso, Symmetry, WelchConfig, WelchSettings, Window};

const NPERSEG: usize = 128;
/// Complex-valued bins used: 1 ..= 63 (DC 0 and Nyquist 64 are real-valued).
const BINS: std::ops::Range<usize> = 1..NPERSEG / 2;

/// SplitMix64 with Box–Muller normals.
use miso_testkit::SplitMix as Rng;

/// Channels `c = Σ_s filters[c][s] ∗ source_s` of white unit-variance sources.
struct System {
    filters: Vec<Vec<Vec<f64>>>,
    sources: usize,
}

impl System {
    fn generate(&self, rng: &mut Rng, len: usize) -> Vec<Vec<f64>> {
        let warm = 16;
        let src: Vec<Vec<f64>> = (0..self.sources)
            .map(|_| (0..len + warm).map(|_| rng.normal()).collect())
            .collect();
        self.filters
            .iter()
            .map(|per_source| {
                let mut out = vec![0.0; len];
                for (s, h) in per_source.iter().enumerate() {
                    for n in 0..len {
                        let t = n + warm;
                        let mut acc = 0.0;
                        for (m, c) in h.iter().enumerate() {
                            acc += c * src[s][t - m];
                        }
                        out[n] += acc;
                    }
                }
                out
            })
            .collect()
    }

    /// Expected Welch matrix at each bin (up to a common scale).
    fn expected(&self, window: &[f64], nfft: usize) -> Vec<Vec<Complex64>> {
        let c = self.filters.len();
        let n = window.len();
        let a: Vec<f64> = (0..n)
            .map(|l| (0..n - l).map(|i| window[i] * window[i + l]).sum())
            .collect();
        let maxlag = 32i64;
        let r = |i: usize, j: usize, l: i64| -> f64 {
            let mut acc = 0.0;
            for s in 0..self.sources {
                let hi = &self.filters[i][s];
                let hj = &self.filters[j][s];
                for (m, x) in hi.iter().enumerate() {
                    let idx = m as i64 + l;
                    if idx >= 0 && (idx as usize) < hj.len() {
                        acc += x * hj[idx as usize];
                    }
                }
            }
            acc
        };
        (0..nfft / 2 + 1)
            .map(|k| {
                let w = 2.0 * std::f64::consts::PI * k as f64 / nfft as f64;
                let mut g = vec![Complex64::new(0.0, 0.0); c * c];
                for i in 0..c {
                    for j in 0..c {
                        let mut acc = Complex64::new(0.0, 0.0);
                        for l in -maxlag..=maxlag {
                            let al = a[l.unsigned_abs() as usize];
                            acc += Complex64::from_polar(r(i, j, l) * al, -w * l as f64);
                        }
                        g[i * c + j] = acc;
                    }
                }
                g
            })
            .collect()
    }
}

/// Exact quantities of one bin.
struct Truth {
    ordinary: Vec<f64>,
    all_others: Vec<f64>,
    partial: Vec<f64>,
    multiple: f64,
    frf: Vec<Complex64>,
    coherent: Vec<f64>,
    output: f64,
}

/// Gauss–Jordan inverse (no pivoting: the true matrices are positive definite).
fn inverse(g: &[Complex64], n: usize) -> Vec<Complex64> {
    let mut a = g.to_vec();
    let mut inv: Vec<Complex64> = (0..n * n)
        .map(|k| Complex64::new(if k / n == k % n { 1.0 } else { 0.0 }, 0.0))
        .collect();
    for c in 0..n {
        let p = a[c * n + c].inv();
        for j in 0..n {
            a[c * n + j] *= p;
            inv[c * n + j] *= p;
        }
        for r in 0..n {
            if r != c {
                let f = a[r * n + c];
                for j in 0..n {
                    let (x, y) = (a[c * n + j], inv[c * n + j]);
                    a[r * n + j] -= f * x;
                    inv[r * n + j] -= f * y;
                }
            }
        }
    }
    inv
}

/// Ordered conditioning of an `n × n` matrix: inputs `0 … n−2` in order, output `n − 1`.
fn condition(g: &[Complex64], n: usize) -> Truth {
    let q = n - 1;
    let mut a = g.to_vec();
    let output = g[q * n + q].re;
    let ordinary = (0..q)
        .map(|i| g[i * n + q].norm_sqr() / (g[i * n + i].re * output))
        .collect();
    let mut partial = vec![0.0; q];
    let mut frf = vec![Complex64::new(0.0, 0.0); q];
    let mut coherent = vec![0.0; q];
    for r in 0..q {
        let p = a[r * n + r].re;
        let cross = a[r * n + q];
        partial[r] = cross.norm_sqr() / (p * a[q * n + q].re);
        frf[r] = cross / p;
        coherent[r] = cross.norm_sqr() / p;
        let mut next = a.clone();
        for i in r + 1..n {
            for j in r + 1..n {
                next[i * n + j] = a[i * n + j] - a[i * n + r] * a[r * n + j] / p;
            }
        }
        a = next;
    }
    let noise = a[q * n + q].re;
    let inv = inverse(g, n);
    let all_others = (0..q)
        .map(|i| inv[i * n + q].norm_sqr() / (inv[i * n + i].re * inv[q * n + q].re))
        .collect();
    Truth {
        ordinary,
        all_others,
        partial,
        multiple: 1.0 - noise / output,
        frf,
        coherent,
        output,
    }
}

/// The correlated 3-input system: sources e1, e2, e3 (inputs' own parts) and en (noise).
///
/// ```text
/// x1 = a1∗e1
/// x2 = b21∗e1 + e2
/// x3 = b31∗e1 + b32∗e2 + e3
/// y  = h1∗x1 + h2∗x2 + h3∗x3 + g∗en
/// ```
///
/// True coherences over bins 1..63: ordinary 0.02–0.65, partial 0.006–0.84, multiple
/// 0.23–0.96.
fn miso_system() -> System {
    let a1 = vec![1.0, 0.5];
    let b21 = vec![0.6, -0.3];
    let b31 = vec![0.3, 0.2];
    let b32 = vec![0.5, 0.4];
    let h1 = vec![0.5, 0.3, -0.2];
    let h2 = vec![0.2, -0.4];
    let h3 = vec![0.3, 0.3, 0.1];
    let g = vec![0.8, -0.5];
    fn conv(a: &[f64], b: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; a.len() + b.len() - 1];
        for (i, x) in a.iter().enumerate() {
            for (j, y) in b.iter().enumerate() {
                out[i + j] += x * y;
            }
        }
        out
    }
    fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; a.len().max(b.len())];
        for (i, x) in a.iter().enumerate() {
            out[i] += x;
        }
        for (i, x) in b.iter().enumerate() {
            out[i] += x;
        }
        out
    }
    let y_e1 = add(&add(&conv(&h1, &a1), &conv(&h2, &b21)), &conv(&h3, &b31));
    let y_e2 = add(&h2, &conv(&h3, &b32));
    let y_e3 = h3.clone();
    System {
        sources: 4,
        filters: vec![
            vec![a1, vec![], vec![], vec![]],
            vec![b21, vec![1.0], vec![], vec![]],
            vec![b31, b32, vec![1.0], vec![]],
            vec![y_e1, y_e2, y_e3, g],
        ],
    }
}

/// Welch plan of the tests: periodic Hann, 50 %, nperseg 128, no detrending.
fn hann_welch() -> miso_spectral::Welch {
    WelchConfig::new(1.0, NPERSEG)
        .detrend(Detrend::None)
        .build()
        .unwrap()
}

/// Samples that give exactly `segments` segments of the plan.
fn record_length(settings: &WelchSettings, segments: usize) -> usize {
    (segments - 1) * settings.step() + settings.nperseg
}

/// One record's analysis: spectral matrix of all channels, inputs 0..q, output q.
fn analyse(welch: &miso_spectral::Welch, channels: &[Vec<f64>]) -> Miso {
    let refs: Vec<&[f64]> = channels.iter().map(|c| c.as_slice()).collect();
    let g = welch.spectral_matrix(&refs).unwrap();
    let q = channels.len() - 1;
    Miso::analyse(&g, &(0..q).collect::<Vec<_>>(), q).unwrap()
}

/// Counts of hits over trials.
#[derive(Default, Clone, Copy)]
struct Rate {
    hits: usize,
    trials: usize,
}

impl Rate {
    fn add(&mut self, hit: bool) {
        self.hits += hit as usize;
        self.trials += 1;
    }
    fn value(&self) -> f64 {
        self.hits as f64 / self.trials as f64
    }
}

#[test]
fn equivalent_averages_closed_forms() {
    // Periodic Hann, even nperseg ≥ 4, 50 %: c(1) = Σ sin²cos² / Σ sin⁴ = (N/16)/(3N/8) = 1/6
    // exactly, only the neighbour overlaps, so n_d = n_s / (1 + 2(1 − 1/n_s)/36)
    // = 18·n_s² / (19·n_s − 1).
    for &nperseg in &[8usize, 128, 4096] {
        let w = Window::Hann.samples(nperseg, Symmetry::Periodic).unwrap();
        for &n_s in &[1usize, 2, 7, 17, 68, 255, 1000] {
            let n = n_s as f64;
            let expected = 18.0 * n * n / (19.0 * n - 1.0);
            let got = equivalent_averages(&w, nperseg, nperseg / 2, n_s);
            assert!(
                ((got - expected) / expected).abs() < 1e-12,
                "hann {nperseg} n_s {n_s}: {got} vs {expected}"
            );
        }
    }
    // Large n_s: n_s/n_d → 19/18 = 1.0556 (the "≈ 1.06").
    let w = Window::Hann.samples(256, Symmetry::Periodic).unwrap();
    let ratio = 100_000.0 / equivalent_averages(&w, 256, 128, 100_000);
    assert!((ratio - 19.0 / 18.0).abs() < 1e-5, "{ratio}");
    // Boxcar (and any window) without overlap: n_d = n_s.
    for window in [Window::Boxcar, Window::Hann, Window::Blackman] {
        let w = window.samples(64, Symmetry::Periodic).unwrap();
        for &n_s in &[1usize, 16, 255] {
            assert_eq!(equivalent_averages(&w, 64, 0, n_s), n_s as f64);
        }
    }
    // Hann 75 %: three neighbours overlap. Continuous-window values of the overlap
    // correlation at shift s: c(s) = (2/3)·[(1 − s)(1 + cos(2πs)/2) + 3·sin(2πs)/(4π)]
    // (c(1/4) = 0.6592, c(1/2) = 1/6, c(3/4) = 0.0075), matched by nperseg 4096 to 1e-6.
    let c = |s: f64| {
        let t = 2.0 * std::f64::consts::PI * s;
        2.0 / 3.0
            * ((1.0 - s) * (1.0 + 0.5 * t.cos()) + 3.0 * t.sin() / (4.0 * std::f64::consts::PI))
    };
    assert!((c(0.5) - 1.0 / 6.0).abs() < 1e-15);
    let w = Window::Hann.samples(4096, Symmetry::Periodic).unwrap();
    let n_s = 500.0;
    let sum: f64 = (1..=3)
        .map(|j| (1.0 - j as f64 / n_s) * c(j as f64 / 4.0).powi(2))
        .sum();
    let expected = n_s / (1.0 + 2.0 * sum);
    let got = equivalent_averages(&w, 4096, 3072, 500);
    assert!(
        ((got - expected) / expected).abs() < 1e-6,
        "{got} vs {expected}"
    );
    eprintln!("Hann 75 %: n_s/n_d = {:.4} for n_s = 500", n_s / got);
}

/// Independent white inputs and output: the fraction of bins whose coherence exceeds its
/// 95 % significance level is the false-alarm rate, 5 %.
#[test]
fn significance_false_alarm_white() {
    // (window, noverlap, segments, records, seed)
    let cases = [
        (Window::Hann, NPERSEG / 2, 17usize, 300usize, 0x5151_0017u64),
        (Window::Hann, NPERSEG / 2, 68, 100, 0x5151_0068),
        (Window::Boxcar, 0, 16, 300, 0x5151_b016),
    ];
    for (window, noverlap, segments, records, seed) in cases {
        let welch = WelchConfig::new(1.0, NPERSEG)
            .window(window)
            .noverlap(noverlap)
            .detrend(Detrend::None)
            .build()
            .unwrap();
        let settings = welch.settings().clone();
        let len = record_length(&settings, segments);
        let mut rng = Rng::new(seed);
        let mut ordinary = Rate::default();
        let mut partial = [Rate::default(); 3];
        let mut all_others = Rate::default();
        let mut multiple = Rate::default();
        let mut via_api = (0usize, 0usize);
        for _ in 0..records {
            let channels: Vec<Vec<f64>> = (0..4)
                .map(|_| (0..len).map(|_| rng.normal()).collect())
                .collect();
            let m = analyse(&welch, &channels);
            let r = Reliability::compute(&m, &settings, 0.95).unwrap();
            assert_eq!(r.segments, segments);
            for b in BINS {
                for i in 0..3 {
                    ordinary.add(m.ordinary[i][b] > r.ordinary_significance[b]);
                    partial[i].add(m.partial[i][b] > r.partial_significance[i][b]);
                    all_others
                        .add(m.partial_all_others[i][b] > r.partial_all_others_significance[b]);
                }
                multiple.add(m.multiple[b] > r.multiple_significance[b]);
            }
            let band = 1.0 / NPERSEG as f64..=63.0 / NPERSEG as f64;
            let (above, total) = r.significant_bins(&m, 2, band);
            assert_eq!(total, 63);
            via_api.0 += above;
            via_api.1 += total;
        }
        let n_d = equivalent_averages(&settings.window, NPERSEG, noverlap, segments);
        eprintln!(
            "false alarms, {window} {noverlap}/{NPERSEG}, n_s {segments}, n_d {n_d:.2}, {records} records, seed {seed:#x}: \
             ordinary {:.4} partial {:.4} {:.4} {:.4} all-others {:.4} multiple {:.4} (bins {})",
            ordinary.value(),
            partial[0].value(),
            partial[1].value(),
            partial[2].value(),
            all_others.value(),
            multiple.value(),
            multiple.trials
        );
        assert_eq!(via_api.0, partial[2].hits);
        for (name, rate) in [
            ("ordinary", ordinary),
            ("partial 1", partial[0]),
            ("partial 2", partial[1]),
            ("partial 3", partial[2]),
            ("all others", all_others),
            ("multiple", multiple),
        ] {
            assert!(
                (rate.value() - 0.05).abs() <= 0.015,
                "{name}: false-alarm rate {} (n_s {segments})",
                rate.value()
            );
        }
    }
}

/// Coverage of the 95 % intervals of the correlated 3-input system, n_d ≈ 16, 64, 255.
#[test]
fn coverage_correlated_miso() {
    let system = miso_system();
    let welch = hann_welch();
    let settings = welch.settings().clone();
    let expected = system.expected(&settings.window, NPERSEG);
    let truth: Vec<Truth> = expected.iter().map(|g| condition(g, 4)).collect();
    // (segments, records, seed): n_d = 16.16, 64.47, 255.84.
    for (segments, records, seed) in [
        (17usize, 400usize, 0xC0_0017u64),
        (68, 200, 0xC0_0068),
        (270, 100, 0xC0_0270),
    ] {
        let len = record_length(&settings, segments);
        let mut rng = Rng::new(seed);
        let mut ordinary = Rate::default();
        let mut partial = Rate::default();
        let mut all_others = Rate::default();
        let mut multiple = Rate::default();
        let mut multiple_constant_bias = Rate::default();
        let mut ordinary_with_n_s = Rate::default();
        let mut z_bias = 0.0;
        let mut n_d = 0.0;
        for _ in 0..records {
            let m = analyse(&welch, &system.generate(&mut rng, len));
            let r = Reliability::compute(&m, &settings, 0.95).unwrap();
            n_d = r.equivalent_averages;
            for b in BINS {
                let t = &truth[b];
                let inside = |lo: f64, hi: f64, v: f64| lo <= v && v <= hi;
                for i in 0..3 {
                    ordinary.add(inside(
                        r.ordinary_lo[i][b],
                        r.ordinary_hi[i][b],
                        t.ordinary[i],
                    ));
                    partial.add(inside(r.partial_lo[i][b], r.partial_hi[i][b], t.partial[i]));
                    all_others.add(inside(
                        r.partial_all_others_lo[i][b],
                        r.partial_all_others_hi[i][b],
                        t.all_others[i],
                    ));
                    let (lo, hi) = coherence_interval(m.ordinary[i][b], segments as f64, 0, 0.95);
                    ordinary_with_n_s.add(inside(lo, hi, t.ordinary[i]));
                }
                multiple.add(inside(r.multiple_lo[b], r.multiple_hi[b], t.multiple));
                let (lo, hi) = coherence_interval(m.multiple[b], n_d, 0, 0.95);
                multiple_constant_bias.add(inside(lo, hi, t.multiple));
                z_bias += m.multiple[b].sqrt().atanh() - t.multiple.sqrt().atanh();
            }
        }
        // Mean z bias of the multiple coherence against the first-order law.
        let law: f64 = BINS
            .map(|b| {
                let u = truth[b].multiple;
                (5.0 + u) / (4.0 * u.sqrt() * n_d)
            })
            .sum::<f64>()
            / BINS.len() as f64;
        let z_bias = z_bias / multiple.trials as f64;
        eprintln!(
            "coverage, n_s {segments}, n_d {n_d:.2}, {records} records × 63 bins, seed {seed:#x}: \
             ordinary {:.4} partial {:.4} all-others {:.4} multiple {:.4} | multiple with B&P's \
             constant bias {:.4}, ordinary with n_s {:.4} | multiple z bias {z_bias:.4} vs law {law:.4}",
            ordinary.value(),
            partial.value(),
            all_others.value(),
            multiple.value(),
            multiple_constant_bias.value(),
            ordinary_with_n_s.value(),
        );
        for (name, rate) in [
            ("ordinary", ordinary),
            ("partial", partial),
            ("partial on all others", all_others),
            ("multiple", multiple),
        ] {
            assert!(
                (rate.value() - 0.95).abs() <= 0.02,
                "{name}: coverage {} at n_d {n_d}",
                rate.value()
            );
        }
        // The q-dependent bias is real: within 15 % of the law, and B&P's constant bias
        // undercovers the 3-input multiple coherence at few averages.
        assert!(
            (z_bias / law - 1.0).abs() < 0.15,
            "z bias {z_bias} vs {law}"
        );
        if segments == 17 {
            assert!(multiple_constant_bias.value() < 0.93);
        }
    }
}

/// Running sums of one quantity at one bin over records.
#[derive(Default, Clone, Copy)]
struct Moments {
    n: f64,
    sum: f64,
    sum2: f64,
}

impl Moments {
    fn add(&mut self, x: f64) {
        self.n += 1.0;
        self.sum += x;
        self.sum2 += x * x;
    }
    fn mean(&self) -> f64 {
        self.sum / self.n
    }
    /// Root-mean-square deviation from `centre`.
    fn rms_about(&self, centre: f64) -> f64 {
        ((self.sum2 - 2.0 * centre * self.sum + self.n * centre * centre) / self.n).sqrt()
    }
    fn std(&self) -> f64 {
        let mean = self.mean();
        ((self.sum2 / self.n - mean * mean) * self.n / (self.n - 1.0)).sqrt()
    }
}

/// Pooled ratio `√(Σ observed² / Σ predicted²)` over bins with a small predicted error.
struct Pool {
    observed2: f64,
    predicted2: f64,
    bins: usize,
    worst: f64,
}

impl Default for Pool {
    fn default() -> Self {
        Pool {
            observed2: 0.0,
            predicted2: 0.0,
            bins: 0,
            worst: 1.0,
        }
    }
}

impl Pool {
    /// B&P's first-order formulas are for small errors; bins with a predicted normalised
    /// error above this are left out of the comparison.
    const VALID: f64 = 0.2;

    fn add(&mut self, observed: f64, predicted: f64) {
        if predicted <= Self::VALID {
            self.observed2 += observed * observed;
            self.predicted2 += predicted * predicted;
            self.bins += 1;
            let ratio = observed / predicted;
            if (ratio - 1.0).abs() > (self.worst - 1.0).abs() {
                self.worst = ratio;
            }
        }
    }
    fn ratio(&self) -> f64 {
        (self.observed2 / self.predicted2).sqrt()
    }
}

/// Random-error formulas against the spread of estimates over many records, at the true
/// values; bias correction against the mean of the estimates.
#[test]
fn random_errors_match_spread() {
    let system = miso_system();
    let welch = hann_welch();
    let settings = welch.settings().clone();
    let expected = system.expected(&settings.window, NPERSEG);
    let truth: Vec<Truth> = expected.iter().map(|g| condition(g, 4)).collect();
    // One-sided density scale of the expected matrix at complex-valued bins.
    let energy: f64 = settings.window.iter().map(|w| w * w).sum();
    let density = 2.0 / energy;
    let (segments, records, seed) = (68usize, 400usize, 0xE77_0068u64);
    let n_d = equivalent_averages(&settings.window, NPERSEG, NPERSEG / 2, segments);
    let len = record_length(&settings, segments);
    let mut rng = Rng::new(seed);
    let bins = NPERSEG / 2 + 1;
    let zero = Moments::default();
    let mut ordinary = vec![[zero; 3]; bins];
    let mut partial = vec![[zero; 3]; bins];
    let mut partial_corrected = vec![[zero; 3]; bins];
    let mut magnitude = vec![[zero; 3]; bins];
    let mut phase = vec![[zero; 3]; bins];
    let mut coherent = vec![[zero; 3]; bins];
    let mut multiple = vec![zero; bins];
    let mut multiple_corrected = vec![zero; bins];
    let mut output = vec![zero; bins];
    let mut noise = vec![zero; bins];
    for _ in 0..records {
        let m = analyse(&welch, &system.generate(&mut rng, len));
        let r = Reliability::compute(&m, &settings, 0.95).unwrap();
        for b in 0..bins {
            for i in 0..3 {
                ordinary[b][i].add(m.ordinary[i][b]);
                partial[b][i].add(m.partial[i][b]);
                partial_corrected[b][i].add(r.partial_bias_corrected[i][b]);
                let l = m.conditioned_frf[i][b];
                magnitude[b][i].add(l.norm());
                phase[b][i].add((l * truth[b].frf[i].conj()).arg());
                coherent[b][i].add(m.coherent_output_psd[i][b]);
            }
            multiple[b].add(m.multiple[b]);
            multiple_corrected[b].add(r.multiple_bias_corrected[b]);
            output[b].add(m.output_psd[b]);
            noise[b].add(m.noise_psd[b]);
        }
    }
    let mut p_coherence = Pool::default();
    let mut p_partial = Pool::default();
    let mut p_multiple = Pool::default();
    let mut p_magnitude = Pool::default();
    let mut p_phase = Pool::default();
    let mut p_coherent = Pool::default();
    let mut p_output = Pool::default();
    let mut p_output_n_s = Pool::default();
    let mut p_noise = Pool::default();
    let mut output_mean_error: f64 = 0.0;
    let (mut raw_bias, mut corrected_bias) = (0.0, 0.0);
    let (mut raw_multiple_bias, mut corrected_multiple_bias) = (0.0, 0.0);
    for b in BINS {
        let t = &truth[b];
        for i in 0..3 {
            p_coherence.add(
                ordinary[b][i].rms_about(t.ordinary[i]) / t.ordinary[i],
                coherence_random_error(t.ordinary[i], n_d, 0),
            );
            p_partial.add(
                partial[b][i].rms_about(t.partial[i]) / t.partial[i],
                coherence_random_error(t.partial[i], n_d, i),
            );
            let l = t.frf[i].norm();
            p_magnitude.add(
                magnitude[b][i].rms_about(l) / l,
                frf_magnitude_random_error(t.partial[i], n_d, i),
            );
            p_phase.add(
                phase[b][i].rms_about(0.0),
                frf_phase_random_error(t.partial[i], n_d, i),
            );
            let g = t.coherent[i] * density;
            p_coherent.add(
                coherent[b][i].rms_about(g) / g,
                coherent_output_random_error(t.partial[i], n_d, i),
            );
            if t.partial[i] >= 0.1 {
                raw_bias += partial[b][i].mean() - t.partial[i];
                corrected_bias += partial_corrected[b][i].mean() - t.partial[i];
            }
        }
        p_multiple.add(
            multiple[b].rms_about(t.multiple) / t.multiple,
            multiple_coherence_random_error(t.multiple, n_d, 3),
        );
        raw_multiple_bias += multiple[b].mean() - t.multiple;
        corrected_multiple_bias += multiple_corrected[b].mean() - t.multiple;
        // Spectra: spread about the records' mean (the noise spectrum's mean is
        // (n − q)/n of the truth), relative to that mean.
        p_output.add(
            output[b].std() / output[b].mean(),
            autospectrum_random_error(n_d, 0),
        );
        p_output_n_s.add(
            output[b].std() / output[b].mean(),
            autospectrum_random_error(segments as f64, 0),
        );
        p_noise.add(
            noise[b].std() / noise[b].mean(),
            autospectrum_random_error(n_d, 3),
        );
        output_mean_error =
            output_mean_error.max((output[b].mean() / (t.output * density) - 1.0).abs());
    }
    let report = |name: &str, pool: &Pool| {
        eprintln!(
            "  {name:22} observed/predicted {:.3} over {} bins (worst bin {:.3})",
            pool.ratio(),
            pool.bins,
            pool.worst
        );
    };
    eprintln!(
        "random errors, n_s {segments}, n_d {n_d:.2}, {records} records, seed {seed:#x}, \
         bins with predicted error ≤ {}:",
        Pool::VALID
    );
    report("ordinary coherence", &p_coherence);
    report("partial coherence", &p_partial);
    report("multiple coherence", &p_multiple);
    report("|L_iy|", &p_magnitude);
    report("phase L_iy (rad)", &p_phase);
    report("coherent output", &p_coherent);
    report("output PSD (n_d)", &p_output);
    report("output PSD (n_s)", &p_output_n_s);
    report("noise PSD (n_d − q)", &p_noise);
    eprintln!(
        "  output PSD mean vs expected Welch matrix: worst {output_mean_error:.4}; \
         summed bias Σ(mean − true): partial {raw_bias:.4} → {corrected_bias:.4} corrected, \
         multiple {raw_multiple_bias:.4} → {corrected_multiple_bias:.4}"
    );
    // The truth is right: the mean output PSD matches the expected Welch matrix.
    assert!(output_mean_error < 0.03, "{output_mean_error}");
    for (name, pool, minimum_bins) in [
        ("ordinary coherence", &p_coherence, 40),
        ("partial coherence", &p_partial, 40),
        ("multiple coherence", &p_multiple, 30),
        ("|L_iy|", &p_magnitude, 80),
        ("phase", &p_phase, 80),
        ("coherent output", &p_coherent, 30),
        ("noise PSD", &p_noise, 63),
        ("output PSD", &p_output, 63),
    ] {
        assert!(pool.bins >= minimum_bins, "{name}: only {} bins", pool.bins);
        assert!(
            (pool.ratio() - 1.0).abs() <= 0.15,
            "{name}: observed/predicted {}",
            pool.ratio()
        );
    }
    // n_d, not n_s, is the count of the autospectrum (a 2.7 % difference here, measured to
    // about 0.5 %).
    assert!(
        (p_output.ratio() - 1.0).abs() < 0.012,
        "{}",
        p_output.ratio()
    );
    assert!(p_output_n_s.ratio() > 1.015, "{}", p_output_n_s.ratio());
    // The estimates are biased upwards; the correction removes most of it (the rest is
    // within the sampling noise of the means, ≈ 0.03 here).
    assert!(raw_bias > 0.3 && raw_multiple_bias > 0.3);
    assert!(corrected_bias.abs() < 0.15 * raw_bias, "{corrected_bias}");
    assert!(corrected_multiple_bias.abs() < 0.15 * raw_multiple_bias);

    // DC and Nyquist are real-valued bins: n_d/2 averages.
    let mut real_bins = Pool::default();
    for b in [0, NPERSEG / 2] {
        real_bins.add(
            output[b].std() / output[b].mean(),
            autospectrum_random_error(n_d / 2.0, 0),
        );
    }
    eprintln!(
        "  DC + Nyquist output PSD: observed/predicted with n_d/2 {:.3}",
        real_bins.ratio()
    );
    assert_eq!(real_bins.bins, 2);
    assert!(
        (real_bins.ratio() - 1.0).abs() < 0.1,
        "{}",
        real_bins.ratio()
    );
}

//! Statistical reliability of Welch spectra and of the quantities of an ordered-conditioning
//! MISO analysis: degrees of freedom, random errors, confidence intervals, significance levels
//! and a bias-corrected coherence.
//!
//! References: J. S. Bendat & A. G. Piersol, *Random Data*, 4th ed. (Wiley, 2010), ch. 9
//! ("B&P" below); P. D. Welch, IEEE Trans. Audio Electroacoust. AU-15 (1967) 70–73; N. R.
//! Goodman, Ann. Math. Stat. 34 (1963) 152–177 (distribution of complex sample coherences);
//! L. D. Enochson & N. R. Goodman, AFFDL TR-65-57 (1965) (Fisher z for coherence).
//!
//! # Averages
//!
//! `n_s` segments overlapped by `noverlap` samples are not independent. Welch's formula
//! ([`equivalent_averages`]) gives the number `n_d` of independent averages with the same
//! variance of the autospectrum estimate; every formula below takes that `n_d` (B&P's
//! "number of averages", their `n_d`). The Monte Carlo test `random_errors_match_spread`
//! shows it is the honest count: for Hann at 50 % with 68 segments the observed spread of
//! the autospectrum is `1/√n_d` to 0.1 %, while `1/√n_s` is 2.8 % too small. For coherence
//! intervals the difference is within the Monte Carlo noise (coverage ≈ 95.5 % with `n_d`,
//! ≈ 95.0 % with `n_s`).
//!
//! The DC bin and, for even `nfft`, the Nyquist bin of real data are real-valued: each segment
//! contributes one real degree of freedom instead of a complex one, so those bins carry
//! `n_d / 2` complex-equivalent averages (the autospectrum there is `χ²` with `n_d` instead
//! of `2·n_d` degrees of freedom; its random error `1/√(n_d/2)` is exact). [`Reliability`]
//! uses `n_d / 2` at those bins in all formulas; for coherences this is an approximation
//! (the exact null distribution of a real squared correlation is `Beta(1/2, (m−1)/2)`); the
//! Fisher-z variance it gives, `1/(n_d − 2)`, is the usual one of a real correlation of `n_d`
//! samples, and the significance level it gives is conservative (about 1.5 times the exact
//! one for large `n_d`).
//!
//! # Conditioning and the count `n_d − k`
//!
//! A quantity conditioned on `k` inputs is computed from residual records from which `k`
//! linear combinations have been removed; each removal costs one complex degree of freedom
//! (Goodman 1963: a partial coherence conditioned on `k` inputs has exactly the distribution
//! of an ordinary coherence of `n − k` independent averages). B&P (ch. 9, multiple-input
//! random errors) therefore replace `n_d` by `n_d − k`. Every function here takes that `k` as
//! `conditioned_on`:
//!
//! ```text
//! ordinary coherence, FRF, coherent output of input 1, G_yy      k = 0
//! ordered partial coherence of input i (0-based), L_iy, |L_iy|²·G_ii·(i−1)!   k = i
//! partial coherence conditioned on all other inputs (q inputs)  k = q − 1
//! noise spectrum G_yy·q!                                        k = q
//! multiple coherence of q inputs                               n_d (and q), see below
//! ```
//!
//! The multiple coherence is not a conditioned quantity of one input but the coherence of the
//! output with the best linear combination of all `q` inputs. It takes the full `n_d`, with
//! `q` where its statistics depend on the number of fitted inputs: its null distribution is
//! `Beta(q, n_d − q)` (Goodman 1963), inverted exactly by [`multiple_coherence_significance`];
//! its random error is the ordinary-coherence formula with `n_d`
//! ([`multiple_coherence_random_error`], the leading-order variance does not depend on `q`);
//! its confidence interval adds the `q`-dependent bias ([`multiple_coherence_interval`]).
//!
//! # Degenerate values
//!
//! Every function returns NaN (never panics) for a NaN argument, for a coherence outside
//! `[0, 1]`, for a probability outside `(0, 1)`, and when the count of averages left after
//! conditioning is too small for the formula (`n_d − k ≤ 0` for random errors,
//! `n_d − k − 1 ≤ 0` for significance levels and intervals).

use std::f64::consts::{PI, SQRT_2};

mod reliability;
pub use reliability::{Reliability, Significance};

// ---------------------------------------------------------------------------------------------
// Normal distribution
// ---------------------------------------------------------------------------------------------

/// Below this |x| erfc is computed from the series of erf, above from the continued fraction.
const ERFC_SWITCH: f64 = 1.0;

/// Complementary error function `erfc(x) = 2/√π ∫_x^∞ e^{−t²} dt`, to about 1e-14 relative.
///
/// ```text
/// |x| < 1:    erf(x) = (2x/√π)·e^{−x²} · Σ_{n≥0} (2x²)^n / (1·3·5···(2n+1))   (A&S 7.1.6)
///             erfc(x) = 1 − erf(x)
/// x ≥ 1:      erfc(x) = e^{−x²}/√π · 1/(x + (1/2)/(x + 1/(x + (3/2)/(x + 2/(x + …)))))
///                                                                           (A&S 7.1.14)
/// x ≤ −1:     erfc(x) = 2 − erfc(−x)
/// ```
///
/// The series has positive terms only; the continued fraction is evaluated by the modified
/// Lentz method.
pub fn erfc(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x <= -ERFC_SWITCH {
        return 2.0 - erfc(-x);
    }
    if x < ERFC_SWITCH {
        let two_x2 = 2.0 * x * x;
        let mut term = 1.0;
        let mut sum = 1.0;
        let mut n = 0.0;
        loop {
            n += 1.0;
            term *= two_x2 / (2.0 * n + 1.0);
            sum += term;
            if term <= sum * 1e-17 {
                break;
            }
        }
        let erf = 2.0 * x / PI.sqrt() * (-x * x).exp() * sum;
        return 1.0 - erf;
    }
    if x > 27.3 {
        return 0.0;
    }
    // Modified Lentz for f = x + a1/(x + a2/(x + …)), a_k = k/2.
    let tiny = 1e-300;
    let mut f = x;
    let mut c = x;
    let mut d = 0.0;
    for k in 1..5000 {
        let a = k as f64 / 2.0;
        d = x + a * d;
        if d.abs() < tiny {
            d = tiny;
        }
        d = 1.0 / d;
        c = x + a / c;
        if c.abs() < tiny {
            c = tiny;
        }
        let delta = c * d;
        f *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    (-x * x).exp() / PI.sqrt() / f
}

/// Standard normal cumulative distribution `Φ(x) = erfc(−x/√2)/2`.
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / SQRT_2)
}

/// Inverse of the standard normal cumulative distribution, `Φ⁻¹(p)`, to a few ulp.
///
/// P. J. Acklam's rational approximations (relative error below 1.2e-9) refined by one
/// Halley step on `Φ(x) − p` with [`erfc`]:
///
/// ```text
/// e = Φ(x) − p,   u = e·√(2π)·e^{x²/2},   x ← x − u / (1 + x·u/2)
/// ```
///
/// The lower half `p ≤ 1/2` is computed directly and the upper half by symmetry,
/// `Φ⁻¹(p) = −Φ⁻¹(1 − p)` (`1 − p` is exact there). `p = 0` gives −∞, `p = 1` gives +∞,
/// anything outside `[0, 1]` or NaN gives NaN.
///
/// ```
/// use miso_spectral::stats::inverse_normal_cdf;
/// assert!((inverse_normal_cdf(0.975) - 1.959_963_984_540_054).abs() < 1e-14);
/// ```
pub fn inverse_normal_cdf(p: f64) -> f64 {
    if !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p > 0.5 {
        return -inverse_normal_cdf(1.0 - p);
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.02425;
    let mut x = if p < P_LOW {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    let e = normal_cdf(x) - p;
    let u = e * (2.0 * PI).sqrt() * (0.5 * x * x).exp();
    if u.is_finite() {
        x -= u / (1.0 + 0.5 * x * u);
    }
    x
}

// ---------------------------------------------------------------------------------------------
// Degrees of freedom
// ---------------------------------------------------------------------------------------------

/// Welch's equivalent number of independent averages `n_d` of `segments` segments of
/// `nperseg` samples, overlapped by `noverlap`, tapered by `window` (Welch 1967, eq. 8;
/// B&P ch. 11 on overlapped processing).
///
/// ```text
/// D      = nperseg − noverlap                         (hop)
/// c(j)   = Σ_n w[n]·w[n + j·D] / Σ_n w[n]²            (window overlap correlation)
/// ρ(j)   = c(j)²                                       (correlation of |X_s|², |X_{s+j}|²)
/// n_d    = n_s / (1 + 2·Σ_{j=1}^{n_s−1} (1 − j/n_s)·ρ(j))
/// ```
///
/// `Var[Ĝ]/G² = 1/n_d` for Gaussian data whose spectrum is smooth over the window's
/// bandwidth. With no overlap `n_d = n_s` for every window. Periodic Hann at 50 % has
/// `c(1) = 1/6` exactly, so `n_d = 18·n_s² / (19·n_s − 1) → n_s/1.056`. Zero padding
/// (`nfft > nperseg`) does not change `n_d`. Returns 0 for no segment and NaN for a window
/// of zero energy or a `window` shorter than `nperseg`.
///
/// ```
/// use miso_spectral::{stats::equivalent_averages, Symmetry, Window};
/// let w = Window::Hann.samples(256, Symmetry::Periodic).unwrap();
/// let n_d = equivalent_averages(&w, 256, 128, 100);
/// assert!((n_d - 18.0 * 100.0 * 100.0 / (19.0 * 100.0 - 1.0)).abs() < 1e-9);
/// ```
pub fn equivalent_averages(
    window: &[f64],
    nperseg: usize,
    noverlap: usize,
    segments: usize,
) -> f64 {
    if segments == 0 {
        return 0.0;
    }
    if window.len() < nperseg || noverlap >= nperseg {
        return f64::NAN;
    }
    let w = &window[..nperseg];
    let energy: f64 = w.iter().map(|v| v * v).sum();
    if !positive(energy) {
        return f64::NAN;
    }
    let step = nperseg - noverlap;
    let n_s = segments as f64;
    let mut sum = 0.0;
    let mut j = 1;
    while j < segments && j * step < nperseg {
        let lag = j * step;
        let c: f64 = w[..nperseg - lag]
            .iter()
            .zip(&w[lag..])
            .map(|(a, b)| a * b)
            .sum::<f64>()
            / energy;
        sum += (1.0 - j as f64 / n_s) * c * c;
        j += 1;
    }
    n_s / (1.0 + 2.0 * sum)
}

/// `n_d` per frequency bin of a Welch estimate with `settings` whose equivalent averages are
/// `n_d` ([`equivalent_averages`]): `n_d` at every bin but DC and, for even `nfft`, Nyquist,
/// which are real-valued (one real degree of freedom per segment) and carry `n_d / 2`.
///
/// ```
/// use miso_spectral::{stats::averages_per_bin, WelchConfig};
/// let welch = WelchConfig::new(1.0, 8).build().unwrap();
/// let n = averages_per_bin(welch.settings(), 9.0);
/// assert_eq!(n, [4.5, 9.0, 9.0, 9.0, 4.5]);
/// ```
pub fn averages_per_bin(settings: &crate::WelchSettings, n_d: f64) -> Vec<f64> {
    let nyquist = settings.nfft.is_multiple_of(2).then_some(settings.nfft / 2);
    (0..settings.bins())
        .map(|k| {
            if k == 0 || Some(k) == nyquist {
                0.5 * n_d
            } else {
                n_d
            }
        })
        .collect()
}

/// `x > 0`, false for NaN.
fn positive(x: f64) -> bool {
    x > 0.0
}

/// `p ∈ (0, 1)`, false for NaN.
fn probability(p: f64) -> bool {
    p > 0.0 && p < 1.0
}

/// Complex-equivalent averages left after conditioning on `k` inputs, `n − k`; NaN when not
/// positive.
fn conditioned(n_d: f64, conditioned_on: usize) -> f64 {
    let m = n_d - conditioned_on as f64;
    if m > 0.0 {
        m
    } else {
        f64::NAN
    }
}

/// `|γ|` of a squared coherence in `[0, 1]`, NaN otherwise.
fn magnitude(gamma2: f64) -> f64 {
    if (0.0..=1.0).contains(&gamma2) {
        gamma2.sqrt()
    } else {
        f64::NAN
    }
}

// ---------------------------------------------------------------------------------------------
// Significance
// ---------------------------------------------------------------------------------------------

/// Level below which an ordinary (`conditioned_on = 0`) or partial coherence conditioned on
/// `k` inputs is indistinguishable from zero at false-alarm probability `alpha`.
///
/// For true coherence 0 and `m = n_d − k` independent averages the estimate is
/// `Beta(1, m − 1)` distributed, `P(γ̂² > x) = (1 − x)^{m−1}` (Goodman 1963; B&P ch. 9
/// coherence estimates, with `n_d − k` for conditioned coherences), so
///
/// ```text
/// γ²_α = 1 − α^{1/(n_d − k − 1)}
/// ```
///
/// NaN when `n_d − k − 1 ≤ 0` or `alpha ∉ (0, 1)`.
///
/// ```
/// use miso_spectral::stats::coherence_significance;
/// // 255 averages: a coherence below ≈ 0.0118 is not significant at 5 %.
/// assert!((coherence_significance(255.0, 0, 0.05) - 0.011_725).abs() < 1e-5);
/// ```
pub fn coherence_significance(n_d: f64, conditioned_on: usize, alpha: f64) -> f64 {
    let m = n_d - conditioned_on as f64;
    if !positive(m - 1.0) || !probability(alpha) {
        return f64::NAN;
    }
    -(alpha.ln() / (m - 1.0)).exp_m1()
}

/// Level below which the multiple coherence of `inputs = q` inputs is indistinguishable from
/// zero at false-alarm probability `alpha`.
///
/// Under the null hypothesis (output independent of all inputs) the estimated multiple
/// coherence of `n` independent averages is `Beta(q, n − q)` (Goodman 1963), whose upper
/// tail for integer `q` is the finite sum
///
/// ```text
/// P(γ̂²_y:x > x) = (1 − x)^b · Σ_{j=0}^{q−1} (b)_j · x^j / j!,   b = n_d − q,
/// (b)_j = b(b+1)…(b+j−1)
/// ```
///
/// solved for `P = α` by bisection. For `q = 1` this is [`coherence_significance`] with
/// `k = 0`. NaN when `q = 0`, `n_d − q ≤ 0` or `alpha ∉ (0, 1)`.
pub fn multiple_coherence_significance(n_d: f64, inputs: usize, alpha: f64) -> f64 {
    if inputs == 0 || !probability(alpha) {
        return f64::NAN;
    }
    let b = n_d - inputs as f64;
    if !positive(b) {
        return f64::NAN;
    }
    if inputs == 1 {
        return coherence_significance(n_d, 0, alpha);
    }
    let tail = |x: f64| -> f64 {
        let mut term = 1.0;
        let mut sum = 1.0;
        for j in 1..inputs {
            term *= (b + (j - 1) as f64) * x / j as f64;
            sum += term;
        }
        (b * (-x).ln_1p() + sum.ln()).exp()
    };
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if tail(mid) > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

// ---------------------------------------------------------------------------------------------
// Confidence intervals
// ---------------------------------------------------------------------------------------------

/// The two-sided normal quantile `Φ⁻¹((1 + level)/2)` of a confidence level (NaN outside
/// (0, 1)).
fn two_sided_quantile(level: f64) -> f64 {
    if probability(level) {
        inverse_normal_cdf(0.5 + 0.5 * level)
    } else {
        f64::NAN
    }
}

/// The two-sided interval from the Fisher z transform with a constant bias and variance in z,
/// `quantile` being [`two_sided_quantile`] of the level,
///
/// ```text
/// z = atanh|γ|,   limits  tanh(max(z − bias ∓ h, 0))²,   h = quantile·√variance,
/// ```
///
/// needs besides the estimate only `(tanh(−bias − h), tanh(−bias + h))`, which this returns;
/// [`fisher_limits`] then gives the limits. `None` when the variance or the quantile is not
/// positive.
fn fisher_shifts(bias: f64, variance: f64, quantile: f64) -> Option<(f64, f64)> {
    if !positive(variance) || !positive(quantile) {
        return None;
    }
    let half = quantile * variance.sqrt();
    Some(((-bias - half).tanh(), (-bias + half).tanh()))
}

/// The limits of the Fisher interval of `gamma2` from its [`fisher_shifts`], without a transcendental
/// function: by the addition theorem `tanh(atanh g + s) = (g + tanh s)/(1 + g·tanh s)`, and
/// `atanh g + s ≤ 0` exactly when `g + tanh s ≤ 0`.
fn fisher_limits(gamma2: f64, (lower, upper): (f64, f64)) -> (f64, f64) {
    let g = magnitude(gamma2);
    if g.is_nan() {
        return (f64::NAN, f64::NAN);
    }
    let back = |t: f64| {
        let sum = g + t;
        if sum <= 0.0 {
            return 0.0;
        }
        let r = sum / (1.0 + g * t);
        r * r
    };
    (back(lower), back(upper))
}

/// [`fisher_shifts`] of a 1-input coherence of `m` averages: bias and variance
/// `1/(2(m − 1))`; `None` when `m ≤ 1`.
fn single_input_shifts(m: f64, quantile: f64) -> Option<(f64, f64)> {
    if !positive(m - 1.0) {
        return None;
    }
    let variance = 1.0 / (2.0 * (m - 1.0));
    fisher_shifts(variance, variance, quantile)
}

/// Fisher-z interval of a `q`-input coherence of `m` averages (see
/// [`multiple_coherence_interval`]); for `q = 1` B&P's constant-bias interval. `quantile`
/// is [`two_sided_quantile`] of the level, computed once by the caller.
fn fisher_interval_inputs(gamma2: f64, m: f64, q: usize, quantile: f64) -> (f64, f64) {
    let g = magnitude(gamma2);
    if g.is_nan() || q == 0 || !positive(m - 1.0) || !positive(quantile) {
        return (f64::NAN, f64::NAN);
    }
    if q == 1 {
        return match single_input_shifts(m, quantile) {
            Some(shifts) => fisher_limits(gamma2, shifts),
            None => (f64::NAN, f64::NAN),
        };
    }
    let variance = 1.0 / (2.0 * (m - 1.0));
    if gamma2 == 1.0 {
        return (1.0, 1.0);
    }
    let extra = (q - 1) as f64 / (2.0 * m);
    let half = quantile * variance.sqrt();
    let mean = |u: f64| {
        let r = u.sqrt();
        r.atanh() + variance + extra / r
    };
    // d/du of the mean is zero at u = (q − 1)/(2m + q − 1); below it the expansion is not
    // valid and the mean is taken as constant.
    let u_min = (q - 1) as f64 / (2.0 * m + (q - 1) as f64);
    let floor = mean(u_min);
    // Solve mean(r²) = target for r = |γ| by Newton's method. In r the mean
    // atanh(r) + variance + extra/r is increasing and convex on [√u_min, 1), and the start
    // r₀ = tanh(target − variance) lies right of the root (mean(r₀²) − target = extra/r₀ > 0),
    // so the iterates decrease monotonically onto it.
    let r_min = u_min.sqrt();
    let solve = |target: f64| -> Option<f64> {
        if !positive(target - floor) {
            return None;
        }
        let mut r = (target - variance).tanh().max(r_min);
        if r >= 1.0 {
            return Some(1.0);
        }
        for _ in 0..60 {
            let excess = r.atanh() + variance + extra / r - target;
            let slope = 1.0 / (1.0 - r * r) - extra / (r * r);
            if excess <= 0.0 || slope.is_nan() || slope <= 0.0 {
                break;
            }
            let next = (r - excess / slope).max(r_min);
            let converged = r - next <= 4.0 * f64::EPSILON * r;
            r = next;
            if converged {
                break;
            }
        }
        Some(r * r)
    };
    let z = g.atanh();
    let lo = solve(z - half).unwrap_or(0.0);
    let hi = solve(z + half).unwrap_or(u_min);
    (lo, hi.max(lo))
}

/// Confidence interval `(lo, hi)` at `level` (e.g. 0.95) for the true ordinary
/// (`conditioned_on = 0`) or partial coherence conditioned on `k` inputs, from an estimate
/// `gamma2` of `n_d` averages.
///
/// Fisher z transform (B&P ch. 9, the sampling distribution of coherence estimates, after
/// Enochson & Goodman 1965), with `m = n_d − k`: `z = atanh|γ̂|` is nearly normal with
///
/// ```text
/// E[z] = atanh|γ| + 1/(2(m − 1)),   Var[z] = 1/(2(m − 1))
/// z_lo,hi  = atanh|γ̂| − 1/(2(m − 1)) ∓ Φ⁻¹((1 + level)/2) / √(2(m − 1))
/// (lo, hi) = (tanh²(max(z_lo, 0)), tanh²(max(z_hi, 0)))
/// ```
///
/// Why Fisher z rather than inverting the exact (Goodman) distribution: no hypergeometric
/// series per bin (their length grows as `m/(1 − γ²)`), and the Monte Carlo test
/// `coverage_correlated_miso` measures coverage within 95 % ± 2 % for `n_d` ≈ 16, 64 and
/// 255 and true coherences from about 0.006 to 0.84 (slightly conservative, ≈ 96 %, at
/// `n_d` ≈ 16). A lower limit 0 means the estimate is compatible with no coherence.
/// `lo ≤ hi`, both in `[0, 1]`; `γ̂² = 1` gives `(1, 1)`. NaN for a NaN or out-of-range
/// `gamma2`, `level ∉ (0, 1)` or `n_d − k − 1 ≤ 0`.
///
/// ```
/// use miso_spectral::stats::coherence_interval;
/// let (lo, hi) = coherence_interval(0.5, 64.0, 0, 0.95);
/// assert!(lo < 0.5 && 0.5 < hi && hi - lo < 0.4);
/// ```
pub fn coherence_interval(gamma2: f64, n_d: f64, conditioned_on: usize, level: f64) -> (f64, f64) {
    fisher_interval_inputs(
        gamma2,
        n_d - conditioned_on as f64,
        1,
        two_sided_quantile(level),
    )
}

/// Confidence interval `(lo, hi)` at `level` for the true multiple coherence of `inputs = q`
/// inputs, from an estimate of `n_d` averages.
///
/// The Fisher z interval of [`coherence_interval`] with `m = n_d` and a bias that grows with
/// the number of fitted inputs. To first order in `1/n` the estimate has
/// `E[γ̂²] ≈ γ² + (1 − γ²)(q − γ²)/n` (its null mean is exactly `q/n`; for `q = 1` this is
/// B&P's `b[γ̂²] = (1 − γ²)²/n_d`) and `Var[γ̂²] ≈ 2γ²(1 − γ²)²/n`, so by the delta method
/// `E[z] − atanh|γ| ≈ (2q − 1 + γ²)/(4|γ|n)`, which exceeds the `q = 1` value by
/// `(q − 1)/(2|γ|n)`. Keeping B&P's `q = 1` form and adding that excess:
///
/// ```text
/// E[z](γ²) = atanh|γ| + 1/(2(n_d − 1)) + (q − 1)/(2|γ|·n_d),   Var[z] = 1/(2(n_d − 1))
/// interval = {γ² : |atanh|γ̂| − E[z](γ²)| ≤ Φ⁻¹((1 + level)/2)·√Var[z]}
/// ```
///
/// solved for `γ²` by bisection on the branch where `E[z]` increases
/// (`γ² ≥ (q − 1)/(2n_d + q − 1)`; below it the lower limit is 0). For `q = 1` this is
/// exactly [`coherence_interval`]. Why not B&P's constant bias with some count: the Monte
/// Carlo test `coverage_correlated_miso` measures the mean of `z − atanh|γ|` for `q = 3`
/// and finds the `(2q − 1 + γ²)/(4|γ|n)` law (3 to 5 times B&P's `1/(2(n − 1))`); with
/// the constant bias the 95 % intervals of a 3-input multiple coherence cover only
/// ≈ 91 % at `n_d` ≈ 16, with this one ≈ 95 % at `n_d` ≈ 16, 64 and 255. NaN when `q = 0`
/// or as for [`coherence_interval`].
pub fn multiple_coherence_interval(gamma2: f64, n_d: f64, inputs: usize, level: f64) -> (f64, f64) {
    fisher_interval_inputs(gamma2, n_d, inputs, two_sided_quantile(level))
}

// ---------------------------------------------------------------------------------------------
// Random errors
// ---------------------------------------------------------------------------------------------

/// Normalised random error (standard deviation / true value) of an autospectrum estimate
/// conditioned on `k` inputs (`k = 0` for an ordinary autospectrum, `k = q` for the noise
/// spectrum `G_yy·q!`); B&P ch. 9, autospectral density estimates, with `n_d − k` for
/// conditioned spectra:
///
/// ```text
/// ε[Ĝ_yy·k!] = 1 / √(n_d − k)
/// ```
///
/// Exact for Gaussian data and independent averages (`(n_d − k)·Ĝ/G` is `χ²` with
/// `2(n_d − k)` degrees of freedom, divided by 2). NaN when `n_d − k ≤ 0`.
pub fn autospectrum_random_error(n_d: f64, conditioned_on: usize) -> f64 {
    1.0 / conditioned(n_d, conditioned_on).sqrt()
}

/// Normalised random error (standard deviation / value) of an ordinary (`k = 0`) or partial
/// coherence estimate conditioned on `k` inputs; B&P ch. 9, coherence function estimates,
/// with `n_d − k` for conditioned coherences:
///
/// ```text
/// ε[γ̂²] = √2·(1 − γ²) / (|γ|·√(n_d − k))
/// ```
///
/// A first-order (small-error) result: it is evaluated at the true coherence in the Monte
/// Carlo tests; evaluated at an estimate it is itself an estimate. `γ² = 0` gives +∞ (the
/// error is not small relative to zero). NaN when `n_d − k ≤ 0` or `gamma2 ∉ [0, 1]`.
pub fn coherence_random_error(gamma2: f64, n_d: f64, conditioned_on: usize) -> f64 {
    let g = magnitude(gamma2);
    SQRT_2 * (1.0 - gamma2) / (g * conditioned(n_d, conditioned_on).sqrt())
}

/// Normalised random error of the multiple coherence of `inputs = q` inputs, B&P's
/// coherence formula (ch. 9; multiple coherence) with the full `n_d`:
///
/// ```text
/// ε[γ̂²_y:x] = √2·(1 − γ²_y:x) / (|γ_y:x|·√n_d)
/// ```
///
/// To leading order `Var[γ̂²_y:x] = 2γ²(1 − γ²)²/n_d` whatever `q`; the `q` fitted
/// coefficients show in the bias (see [`multiple_coherence_interval`]), not in the spread.
/// The Monte Carlo test `random_errors_match_spread` checks this for `q = 3`. NaN when
/// `q = 0` or as for [`coherence_random_error`].
pub fn multiple_coherence_random_error(gamma2: f64, n_d: f64, inputs: usize) -> f64 {
    if inputs == 0 {
        return f64::NAN;
    }
    coherence_random_error(gamma2, n_d, 0)
}

/// Normalised random error of the magnitude of an FRF estimate: for the conditioned FRF
/// `L_iy` of the `(i+1)`-th input use its partial coherence `γ²_iy·i!` and `k = i`
/// (B&P ch. 9, frequency response function estimates; multiple-input case with `n_d − k`):
///
/// ```text
/// ε[|Ĥ|] = √(1 − γ²) / (|γ|·√(2(n_d − k)))
/// ```
///
/// NaN when `n_d − k ≤ 0` or `gamma2 ∉ [0, 1]`; +∞ for `γ² = 0`.
pub fn frf_magnitude_random_error(gamma2: f64, n_d: f64, conditioned_on: usize) -> f64 {
    let g = magnitude(gamma2);
    (1.0 - gamma2).sqrt() / (g * (2.0 * conditioned(n_d, conditioned_on)).sqrt())
}

/// Standard deviation, in radians, of the phase of an FRF estimate (B&P ch. 9, same
/// section and counts as [`frf_magnitude_random_error`]):
///
/// ```text
/// σ[φ̂] = √(1 − γ²) / (|γ|·√(2(n_d − k)))   rad
/// ```
///
/// First-order: meaningful while it is well below 1 rad. NaN as for
/// [`frf_magnitude_random_error`].
pub fn frf_phase_random_error(gamma2: f64, n_d: f64, conditioned_on: usize) -> f64 {
    frf_magnitude_random_error(gamma2, n_d, conditioned_on)
}

/// Normalised random error of a coherent output spectrum: for `|L_iy|²·G_ii·(i−1)!` of the
/// `(i+1)`-th input use its partial coherence and `k = i` (B&P ch. 9, coherent output
/// spectrum estimates; multiple-input case with `n_d − k`):
///
/// ```text
/// ε[Ĝ_vv] = √(2 − γ²) / (|γ|·√(n_d − k))
/// ```
///
/// NaN when `n_d − k ≤ 0` or `gamma2 ∉ [0, 1]`; +∞ for `γ² = 0`.
pub fn coherent_output_random_error(gamma2: f64, n_d: f64, conditioned_on: usize) -> f64 {
    let g = magnitude(gamma2);
    (2.0 - gamma2).sqrt() / (g * conditioned(n_d, conditioned_on).sqrt())
}

// ---------------------------------------------------------------------------------------------
// Bias
// ---------------------------------------------------------------------------------------------

/// Coherence estimate with its first-order bias removed, for an ordinary (`k = 0`) or partial
/// coherence conditioned on `k` inputs, clamped to `[0, 1]`.
///
/// B&P (ch. 9, bias of coherence estimates) give `b[γ̂²] ≈ (1 − γ²)²/n_d`; with `n_d − k`
/// for a conditioned coherence and the estimate in place of the true value:
///
/// ```text
/// γ̃² = clamp(γ̂² − (1 − γ̂²)² / (n_d − k), 0, 1)
/// ```
///
/// Without the clamp the mean of `γ̃²` is the true coherence to `O(1/n²)`: at zero true
/// coherence (`γ̂² ~ Beta(1, m − 1)`, `m = n_d − k`) it is `2/(m(m + 1))` instead of `1/m`.
/// The clamp (a coherence is not negative) leaves a small positive bias where the true
/// coherence is within a few `1/m` of zero. NaN for a NaN or out-of-range `gamma2` or
/// `n_d − k ≤ 0`.
pub fn bias_corrected_coherence(gamma2: f64, n_d: f64, conditioned_on: usize) -> f64 {
    let m = conditioned(n_d, conditioned_on);
    if magnitude(gamma2).is_nan() || m.is_nan() {
        return f64::NAN;
    }
    let rest = 1.0 - gamma2;
    (gamma2 - rest * rest / m).clamp(0.0, 1.0)
}

/// Multiple coherence of `inputs = q` inputs with its first-order bias removed, clamped to
/// `[0, 1]`:
///
/// ```text
/// γ̃²_y:x = clamp(γ̂² − (1 − γ̂²)(q − γ̂²)/n_d, 0, 1)
/// ```
///
/// from `E[γ̂²_y:x] ≈ γ² + (1 − γ²)(q − γ²)/n_d` (see [`multiple_coherence_interval`]; for
/// `q = 1` it is [`bias_corrected_coherence`] with `k = 0`). At zero true coherence the
/// unclamped mean is `O(1/n²)` instead of `q/n_d`. NaN when `q = 0`, `n_d ≤ 0` or for a NaN
/// or out-of-range `gamma2`.
pub fn bias_corrected_multiple_coherence(gamma2: f64, n_d: f64, inputs: usize) -> f64 {
    if inputs == 0 || magnitude(gamma2).is_nan() || !positive(n_d) {
        return f64::NAN;
    }
    let q = inputs as f64;
    (gamma2 - (1.0 - gamma2) * (q - gamma2) / n_d).clamp(0.0, 1.0)
}

// ---------------------------------------------------------------------------------------------
// Per-analysis result
// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erfc_known_values() {
        // Abramowitz & Stegun table 7.1 / closed forms to 16 digits.
        let cases = [
            (0.0, 1.0),
            (0.5, 0.479_500_122_186_953_5),
            (1.0, 0.157_299_207_050_285_1),
            (2.0, 4.677_734_981_047_266e-3),
            (3.0, 2.209_049_699_858_544e-5),
            (5.0, 1.537_459_794_428_035e-12),
            (-1.0, 1.842_700_792_949_715),
        ];
        for (x, expected) in cases {
            let got = erfc(x);
            assert!(
                ((got - expected) / expected).abs() < 1e-13,
                "erfc({x}) = {got}, expected {expected}"
            );
        }
        // Continuity across the switch from series to continued fraction.
        let below = erfc(ERFC_SWITCH - 1e-12);
        let above = erfc(ERFC_SWITCH);
        assert!(((below - above) / above).abs() < 1e-11);
        assert!(erfc(f64::NAN).is_nan());
        assert_eq!(erfc(40.0), 0.0);
    }

    #[test]
    fn inverse_normal_known_quantiles() {
        let cases = [
            (0.5, 0.0),
            (0.975, 1.959_963_984_540_054),
            (0.995, 2.575_829_303_548_900_4),
            (0.9, 1.281_551_565_544_600_4),
            (0.05, -1.644_853_626_951_472_2),
            (0.001, -3.090_232_306_167_813_5),
            (1e-10, -6.361_340_902_404_056),
            (0.841_344_746_068_542_9, 1.0),
        ];
        for (p, expected) in cases {
            let got = inverse_normal_cdf(p);
            assert!(
                (got - expected).abs() < 2e-14 * (1.0 + expected.abs()),
                "Φ⁻¹({p}) = {got}, expected {expected}"
            );
        }
        for i in 1..1000 {
            let p = i as f64 / 1000.0;
            let x = inverse_normal_cdf(p);
            assert!(((normal_cdf(x) - p) / p).abs() < 1e-13, "round trip at {p}");
        }
        assert_eq!(inverse_normal_cdf(0.0), f64::NEG_INFINITY);
        assert_eq!(inverse_normal_cdf(1.0), f64::INFINITY);
        assert!(inverse_normal_cdf(-0.1).is_nan());
        assert!(inverse_normal_cdf(f64::NAN).is_nan());
        assert!(inverse_normal_cdf(1e-300) < -37.0);
    }

    #[test]
    fn significance_closed_forms() {
        // (1 − x)^{m−1} = α at the level.
        let level = coherence_significance(17.0, 0, 0.05);
        assert!(((1.0 - level).powf(16.0) - 0.05).abs() < 1e-14);
        // Conditioning on k inputs is the ordinary level of n − k averages.
        assert_eq!(
            coherence_significance(20.0, 3, 0.05),
            coherence_significance(17.0, 0, 0.05)
        );
        assert!(coherence_significance(2.0, 1, 0.05).is_nan());
        assert!(coherence_significance(10.0, 0, 1.0).is_nan());
        assert!(coherence_significance(f64::NAN, 0, 0.05).is_nan());
        // Multiple coherence: q = 1 reduces to the ordinary level; q = 2 against the
        // closed-form tail (1 − x)^b (1 + b·x).
        assert_eq!(
            multiple_coherence_significance(30.0, 1, 0.01),
            coherence_significance(30.0, 0, 0.01)
        );
        let x = multiple_coherence_significance(30.0, 2, 0.05);
        let b = 28.0;
        assert!(((1.0 - x).powf(b) * (1.0 + b * x) - 0.05).abs() < 1e-12);
        // More inputs, higher level at the same n_d.
        assert!(multiple_coherence_significance(30.0, 3, 0.05) > x);
        assert!(multiple_coherence_significance(3.0, 3, 0.05).is_nan());
    }

    #[test]
    fn fisher_limits_equal_the_transform_and_back() {
        // The addition theorem against tanh(max(atanh|γ| + s, 0))², directly, over the
        // whole range of γ² and of averages.
        for m in [2.5f64, 8.0, 60.2, 255.0, 5000.0] {
            let variance = 1.0 / (2.0 * (m - 1.0));
            let quantile = two_sided_quantile(0.95);
            let half = quantile * variance.sqrt();
            let shifts = fisher_shifts(variance, variance, quantile).unwrap();
            for step in 0..=1000 {
                let gamma2 = step as f64 / 1000.0;
                let direct = |s: f64| {
                    let t = (gamma2.sqrt().atanh() + s).max(0.0).tanh();
                    t * t
                };
                let (lo, hi) = fisher_limits(gamma2, shifts);
                for (got, want) in [
                    (lo, direct(-variance - half)),
                    (hi, direct(-variance + half)),
                ] {
                    // Near the clamp both routes cancel (z + s, or g + tanh s): an absolute
                    // term for that.
                    assert!(
                        (got - want).abs() <= 1e-14 * want + 1e-16,
                        "m {m}, γ² {gamma2}: {got} against {want}"
                    );
                }
            }
        }
        assert!(fisher_limits(f64::NAN, (0.1, 0.2)).0.is_nan());
        assert!(fisher_limits(1.5, (0.1, 0.2)).1.is_nan());
        assert!(fisher_shifts(0.1, 0.0, 1.96).is_none());
    }

    #[test]
    fn intervals_are_ordered_and_bounded() {
        for &n in &[3.0, 16.0, 64.0, 255.0] {
            for k in 0..2 {
                for i in 0..=100 {
                    let g = i as f64 / 100.0;
                    let (lo, hi) = coherence_interval(g, n, k, 0.95);
                    assert!((0.0..=1.0).contains(&lo) && (0.0..=1.0).contains(&hi));
                    assert!(lo <= hi, "n {n} k {k} γ² {g}: {lo} > {hi}");
                    assert!(lo <= g.max(1e-300) || g == 0.0);
                }
            }
        }
        assert_eq!(coherence_interval(1.0, 16.0, 0, 0.95), (1.0, 1.0));
        assert!(coherence_interval(f64::NAN, 16.0, 0, 0.95).0.is_nan());
        assert!(coherence_interval(0.5, 2.0, 1, 0.95).1.is_nan());
        assert!(coherence_interval(1.5, 16.0, 0, 0.95).0.is_nan());
        assert!(coherence_interval(0.5, 16.0, 0, 1.0).0.is_nan());
        // Wider at a higher level and with fewer averages.
        let (lo90, hi90) = coherence_interval(0.5, 32.0, 0, 0.90);
        let (lo99, hi99) = coherence_interval(0.5, 32.0, 0, 0.99);
        assert!(lo99 < lo90 && hi90 < hi99);
        let (lo_few, hi_few) = coherence_interval(0.5, 32.0, 10, 0.95);
        let (lo_many, hi_many) = coherence_interval(0.5, 32.0, 0, 0.95);
        assert!(lo_few < lo_many && hi_many < hi_few);
    }

    #[test]
    fn multiple_intervals() {
        for &n in &[16.0, 64.0, 255.0] {
            for i in 0..=100 {
                let g = i as f64 / 100.0;
                assert_eq!(
                    multiple_coherence_interval(g, n, 1, 0.95),
                    coherence_interval(g, n, 0, 0.95)
                );
                let (lo, hi) = multiple_coherence_interval(g, n, 3, 0.95);
                assert!(
                    0.0 <= lo && lo <= hi && hi <= 1.0,
                    "n {n} γ² {g}: {lo} {hi}"
                );
                // The larger bias of three inputs moves the interval down.
                let (lo1, hi1) = coherence_interval(g, n, 0, 0.95);
                assert!(lo <= lo1 && hi <= hi1 + 1e-12, "n {n} γ² {g}");
            }
        }
        // The interval is the set where |z − E[z](γ²)| ≤ 1.96σ: its ends solve the equation.
        let (n, q, g) = (40.0, 3usize, 0.6f64);
        let (lo, hi) = multiple_coherence_interval(g, n, q, 0.95);
        let mean = |u: f64| u.sqrt().atanh() + 1.0 / (2.0 * (n - 1.0)) + 2.0 / (2.0 * u.sqrt() * n);
        let half = inverse_normal_cdf(0.975) / (2.0 * (n - 1.0)).sqrt();
        let z = g.sqrt().atanh();
        assert!((mean(lo) - (z - half)).abs() < 1e-12);
        assert!((mean(hi) - (z + half)).abs() < 1e-12);
        assert_eq!(multiple_coherence_interval(1.0, n, q, 0.95), (1.0, 1.0));
        assert!(multiple_coherence_interval(0.5, n, 0, 0.95).0.is_nan());
        assert!(multiple_coherence_interval(f64::NAN, n, 2, 0.95).1.is_nan());
        assert_eq!(
            bias_corrected_multiple_coherence(0.5, 20.0, 1),
            bias_corrected_coherence(0.5, 20.0, 0)
        );
        assert!(multiple_coherence_random_error(0.5, 20.0, 0).is_nan());
    }

    #[test]
    fn random_errors_closed_forms() {
        assert_eq!(autospectrum_random_error(100.0, 0), 0.1);
        assert_eq!(autospectrum_random_error(104.0, 4), 0.1);
        assert!(autospectrum_random_error(3.0, 3).is_nan());
        let e = coherence_random_error(0.5, 100.0, 0);
        assert!((e - SQRT_2 * 0.5 / (0.5f64.sqrt() * 10.0)).abs() < 1e-15);
        assert_eq!(coherence_random_error(0.0, 100.0, 0), f64::INFINITY);
        assert!(coherence_random_error(f64::NAN, 100.0, 0).is_nan());
        assert!(coherence_random_error(0.5, 1.0, 1).is_nan());
        let m = frf_magnitude_random_error(0.8, 50.0, 0);
        assert!((m - (0.2f64 / (0.8 * 100.0)).sqrt()).abs() < 1e-15);
        assert_eq!(frf_phase_random_error(0.8, 50.0, 0), m);
        let c = coherent_output_random_error(0.8, 50.0, 0);
        assert!((c - (1.2f64 / (0.8 * 50.0)).sqrt()).abs() < 1e-15);
        assert_eq!(
            coherent_output_random_error(1.0, 50.0, 0),
            1.0 / 50f64.sqrt()
        );
    }

    #[test]
    fn bias_correction() {
        assert_eq!(bias_corrected_coherence(1.0, 10.0, 0), 1.0);
        assert_eq!(bias_corrected_coherence(0.01, 10.0, 0), 0.0);
        let g = bias_corrected_coherence(0.5, 26.0, 1);
        assert!((g - (0.5 - 0.25 / 25.0)).abs() < 1e-15);
        assert!(bias_corrected_coherence(f64::NAN, 10.0, 0).is_nan());
        assert!(bias_corrected_coherence(0.5, 2.0, 2).is_nan());
    }

    #[test]
    fn equivalent_averages_edge_cases() {
        let boxcar = vec![1.0; 64];
        assert_eq!(equivalent_averages(&boxcar, 64, 0, 10), 10.0);
        assert_eq!(equivalent_averages(&boxcar, 64, 0, 0), 0.0);
        assert_eq!(equivalent_averages(&boxcar, 64, 32, 1), 1.0);
        // Boxcar at 50 %: c(1) = 1/2, n_d = 2·n_s²/(3·n_s − 1).
        let n_d = equivalent_averages(&boxcar, 64, 32, 10);
        assert!((n_d - 200.0 / 29.0).abs() < 1e-12);
        assert!(equivalent_averages(&[0.0; 8], 8, 0, 3).is_nan());
        assert!(equivalent_averages(&boxcar, 65, 0, 3).is_nan());
    }
}

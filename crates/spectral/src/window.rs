//! Data windows with the semantics of `scipy.signal.get_window`.
//!
//! Every window is computed as scipy computes it: cosine-sum windows on the grid
//! `linspace(−π, π, M)`, and a *periodic* window of length `M` is the symmetric window of
//! length `M + 1` with its last sample dropped (scipy's `fftbins=True`, the default for
//! spectral estimation). A window of length 1 is `[1.0]`.

use crate::SpectralError;
use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

/// A window shape and its parameter.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Window {
    /// Hann: `0.5 + 0.5·cos(x)`, `x ∈ [−π, π]`.
    Hann,
    /// Hamming: `0.54 + 0.46·cos(x)`.
    Hamming,
    /// Blackman: `0.42 + 0.5·cos(x) + 0.08·cos(2x)`.
    Blackman,
    /// Rectangular window of ones.
    Boxcar,
    /// scipy's five-term flat-top window (for amplitude accuracy of tones).
    Flattop,
    /// Tukey (tapered cosine) with taper fraction `alpha ∈ [0, 1]`; 0 is boxcar, 1 is Hann.
    Tukey {
        /// Fraction of the window inside the cosine tapers.
        alpha: f64,
    },
    /// Kaiser with shape parameter `beta ≥ 0`: `I0(β·√(1 − (2n/(M−1) − 1)²)) / I0(β)`.
    Kaiser {
        /// Shape parameter (0 is boxcar; 8.6 resembles Blackman).
        beta: f64,
    },
}

/// Symmetric (filter design) or periodic (spectral analysis, scipy's default) sampling.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Symmetry {
    /// Length `M + 1` symmetric window truncated to `M` (scipy `sym=False`, `fftbins=True`).
    #[default]
    Periodic,
    /// Symmetric window of length `M` (scipy `sym=True`).
    Symmetric,
}

const FLATTOP: [f64; 5] = [
    0.21557895,
    0.41663158,
    0.277263158,
    0.083578947,
    0.006947368,
];
/// Largest Kaiser β accepted: `I0(β)` stays finite in f64 up to about 713.
const KAISER_BETA_MAX: f64 = 700.0;

impl Window {
    /// Check the window's parameter.
    pub fn validate(&self) -> Result<(), SpectralError> {
        match *self {
            Window::Tukey { alpha } if !(0.0..=1.0).contains(&alpha) => {
                Err(SpectralError::WindowParameter {
                    window: "tukey",
                    reason: format!("alpha must be in [0, 1], got {alpha}"),
                })
            }
            Window::Kaiser { beta } if !(0.0..=KAISER_BETA_MAX).contains(&beta) => {
                Err(SpectralError::WindowParameter {
                    window: "kaiser",
                    reason: format!("beta must be in [0, {KAISER_BETA_MAX}], got {beta}"),
                })
            }
            _ => Ok(()),
        }
    }

    /// The window's `len` samples.
    ///
    /// ```
    /// use miso_spectral::{Window, Symmetry};
    /// let w = Window::Hann.samples(4, Symmetry::Periodic).unwrap();
    /// let expected = [0.0, 0.5, 1.0, 0.5];
    /// for (a, b) in w.iter().zip(expected) {
    ///     assert!((a - b).abs() < 1e-15);
    /// }
    /// ```
    pub fn samples(&self, len: usize, symmetry: Symmetry) -> Result<Vec<f64>, SpectralError> {
        self.validate()?;
        if len <= 1 {
            return Ok(vec![1.0; len]);
        }
        // The length comes from outside: ask for the memory, and say so when there is none.
        let out_of_memory = SpectralError::OutOfMemory {
            what: "window",
            bytes: len
                .saturating_add(1)
                .saturating_mul(std::mem::size_of::<f64>()),
        };
        let full = match symmetry {
            Symmetry::Periodic => len.checked_add(1).ok_or(out_of_memory.clone())?,
            Symmetry::Symmetric => len,
        };
        let mut w = Vec::new();
        w.try_reserve_exact(full).map_err(|_| out_of_memory)?;
        self.symmetric(full, &mut w);
        w.truncate(len);
        Ok(w)
    }

    /// Symmetric window of `m ≥ 2` samples, appended to `w` (which has room for them).
    fn symmetric(&self, m: usize, w: &mut Vec<f64>) {
        match *self {
            Window::Hann => cosine_sum(m, &[0.5, 0.5], w),
            Window::Hamming => cosine_sum(m, &[0.54, 0.46], w),
            Window::Blackman => cosine_sum(m, &[0.42, 0.50, 0.08], w),
            Window::Flattop => cosine_sum(m, &FLATTOP, w),
            Window::Boxcar => w.resize(m, 1.0),
            Window::Tukey { alpha } => tukey(m, alpha, w),
            Window::Kaiser { beta } => kaiser(m, beta, w),
        }
    }

    /// The name used on the command line (`hann`, `tukey:0.5`, …).
    pub fn name(&self) -> String {
        self.to_string()
    }
}

impl fmt::Display for Window {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Window::Hann => f.write_str("hann"),
            Window::Hamming => f.write_str("hamming"),
            Window::Blackman => f.write_str("blackman"),
            Window::Boxcar => f.write_str("boxcar"),
            Window::Flattop => f.write_str("flattop"),
            Window::Tukey { alpha } => write!(f, "tukey:{alpha}"),
            Window::Kaiser { beta } => write!(f, "kaiser:{beta}"),
        }
    }
}

impl FromStr for Window {
    type Err = SpectralError;

    /// Parse `hann`, `hamming`, `blackman`, `boxcar`, `flattop`, `tukey[:ALPHA]` (default 0.5)
    /// or `kaiser:BETA`.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let lower = text.trim().to_ascii_lowercase();
        let (name, parameter) = match lower.split_once(':') {
            Some((name, parameter)) => (name, Some(parameter)),
            None => (lower.as_str(), None),
        };
        let parse_parameter = |window: &'static str| -> Result<f64, SpectralError> {
            let value = parameter.ok_or_else(|| SpectralError::WindowParameter {
                window,
                reason: "needs a parameter, e.g. kaiser:8.6".into(),
            })?;
            value
                .parse::<f64>()
                .map_err(|_| SpectralError::WindowParameter {
                    window,
                    reason: format!("parameter '{value}' is not a number"),
                })
        };
        let window = match (name, parameter) {
            ("hann" | "hanning", None) => Window::Hann,
            ("hamming", None) => Window::Hamming,
            ("blackman", None) => Window::Blackman,
            ("boxcar" | "rectangular" | "rect" | "uniform", None) => Window::Boxcar,
            ("flattop" | "flat-top", None) => Window::Flattop,
            ("tukey", None) => Window::Tukey { alpha: 0.5 },
            ("tukey", Some(_)) => Window::Tukey {
                alpha: parse_parameter("tukey")?,
            },
            ("kaiser", _) => Window::Kaiser {
                beta: parse_parameter("kaiser")?,
            },
            _ => return Err(SpectralError::UnknownWindow(text.to_string())),
        };
        window.validate()?;
        Ok(window)
    }
}

/// `Σ_k a_k·cos(k·x)` on `x = linspace(−π, π, m)`, scipy's `general_cosine`.
fn cosine_sum(m: usize, coefficients: &[f64], w: &mut Vec<f64>) {
    let step = 2.0 * PI / (m - 1) as f64;
    w.extend((0..m).map(|n| {
        let x = if n == m - 1 {
            PI
        } else {
            -PI + n as f64 * step
        };
        coefficients
            .iter()
            .enumerate()
            .map(|(k, a)| a * (k as f64 * x).cos())
            .sum::<f64>()
    }));
}

/// Tukey window of `m` samples, scipy's piecewise definition.
fn tukey(m: usize, alpha: f64, w: &mut Vec<f64>) {
    if alpha <= 0.0 {
        return w.resize(m, 1.0);
    }
    if alpha >= 1.0 {
        return cosine_sum(m, &[0.5, 0.5], w);
    }
    let last = (m - 1) as f64;
    let width = (alpha * last / 2.0).floor() as usize;
    w.extend((0..m).map(|n| {
        let nf = n as f64;
        if n <= width {
            0.5 * (1.0 + (PI * (-1.0 + 2.0 * nf / alpha / last)).cos())
        } else if n < m - width - 1 {
            1.0
        } else {
            0.5 * (1.0 + (PI * (-2.0 / alpha + 1.0 + 2.0 * nf / alpha / last)).cos())
        }
    }));
}

/// Kaiser window of `m` samples.
fn kaiser(m: usize, beta: f64, w: &mut Vec<f64>) {
    let centre = (m - 1) as f64 / 2.0;
    let denominator = bessel_i0(beta);
    w.extend((0..m).map(|n| {
        let r = (n as f64 - centre) / centre;
        bessel_i0(beta * (1.0 - r * r).max(0.0).sqrt()) / denominator
    }));
}

/// Modified Bessel function of the first kind, order 0, by its power series
///
/// ```text
/// I0(x) = Σ_{k≥0} ((x/2)^k / k!)²
/// ```
///
/// All terms are positive, so the sum is accurate to a few ulp for the range used here.
pub(crate) fn bessel_i0(x: f64) -> f64 {
    let quarter_square = x * x / 4.0;
    let mut term = 1.0;
    let mut sum = 1.0;
    let mut k = 1.0;
    loop {
        term *= quarter_square / (k * k);
        sum += term;
        if term <= sum * 1e-17 {
            return sum;
        }
        k += 1.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bessel_i0_known_values() {
        // Abramowitz & Stegun table 9.8 / closed forms.
        assert_eq!(bessel_i0(0.0), 1.0);
        assert!((bessel_i0(1.0) - 1.266_065_877_752_008_4).abs() < 1e-15);
        assert!((bessel_i0(10.0) / 2_815.716_628_466_254 - 1.0).abs() < 1e-14);
    }

    #[test]
    fn parse_round_trip() {
        for text in [
            "hann",
            "hamming",
            "blackman",
            "boxcar",
            "flattop",
            "tukey:0.25",
            "kaiser:8.6",
        ] {
            let window: Window = text.parse().unwrap();
            assert_eq!(window.to_string(), text);
        }
        assert!("kaiser".parse::<Window>().is_err());
        assert!("tukey:1.5".parse::<Window>().is_err());
        assert!("gauss".parse::<Window>().is_err());
    }

    #[test]
    fn tukey_limits() {
        let one = Window::Tukey { alpha: 1.0 }
            .samples(9, Symmetry::Symmetric)
            .unwrap();
        let hann = Window::Hann.samples(9, Symmetry::Symmetric).unwrap();
        assert_eq!(one, hann);
        let zero = Window::Tukey { alpha: 0.0 }
            .samples(9, Symmetry::Symmetric)
            .unwrap();
        assert!(zero.iter().all(|&w| w == 1.0));
    }
}

//! System frequency response functions H1, H2 and Hv of one or several inputs and outputs,
//! with their random errors and confidence bounds (Bendat & Piersol, *Random Data*, 4th ed.,
//! ch. 6, 7 and 9).
//!
//! With `x` the `q` inputs and `y` the `r` outputs of a linear system `Y(f) = Hᵀ(f)·X(f)`,
//! `G_xx` the `q × q` input matrix, `G_xy` the `q × r` input/output matrix and `G_yy` the
//! `r × r` output matrix (entry `(i, j)` is `G_ij = E[conj(X_i)·X_j]`, as in
//! [`SpectralMatrix`]), `H` is `q × r`: column `j` holds the FRFs from every input to output
//! `j`.
//!
//! ```text
//! H1 = G_xx⁻¹·G_xy                                noise on the outputs (least squares)
//! H2 = G_yy / G_yx                 (q = 1)         noise on the input
//! H2 = (G_yxᴴ·G_yx)⁻¹·G_yxᴴ·G_yy   (q > 1, r ≥ q)  the same, least squares over the outputs
//! Hv = (G_xx − λ_min·I)⁻¹·G_xy  per output         noise on both (total least squares)
//! ```
//!
//! * **H1**, for one input `G_xy / G_xx`, is the optimum (least-squares) system of B&P ch. 7,
//!   which does not depend on the order of the inputs; noise on the inputs biases it low.
//! * **H2** follows from `G_yy = G_yx·H` (true for noise-free inputs); for one input it is
//!   `G_yy / G_yx` output by output. With several inputs it needs at least as many outputs
//!   as inputs; with `r = q` it is `G_yx⁻¹·G_yy` (Allemang & Brown's MIMO H2), with `r > q`
//!   the least-squares solution over the outputs. Noise on the outputs biases it high.
//! * **Hv** (Leuridan, Allemang & Brown; the total-least-squares estimate): for each output
//!   `y` the eigenvector `v = (v_x, v_y)` of the smallest eigenvalue `λ_min` of the
//!   `(q+1) × (q+1)` matrix `[[G_xx, G_xy], [G_yx, G_yy]]`, scaled to unit output
//!   component: `H = −v_x / v_y`, which the first block row of `M·v = λ_min·v` turns into the
//!   formula above. For one input it is the closed form
//!   `(G_yy − G_xx + √((G_xx − G_yy)² + 4|G_xy|²)) / (2·G_yx)`, the geometric mean of H1 and
//!   H2 in phase and between them in magnitude.
//!
//! The **multiple coherence** of output `y` (ordinary coherence for one input) is
//! `γ²_y:x = G_xyᴴ·G_xx⁻¹·G_xy / G_yy`.
//!
//! **Random errors** (B&P ch. 9, frequency response function estimates, with `n_d − k` for
//! an FRF conditioned on `k` other inputs): for the FRF of input `i` to output `y`,
//!
//! ```text
//! γ²_i        = |H1_i|² / (|H1_i|² + G_nn·[G_xx⁻¹]_ii)       partial coherence on all other inputs
//! G_nn        = G_yy·(1 − γ²_y:x)                          the residual (noise) spectrum
//! ε[|Ĥ|]      = √(1 − γ²_i) / (|γ_i|·√(2(n_d − q + 1)))       normalised random error of |H|
//! σ[φ̂]        = ε[|Ĥ|]   rad                                 standard deviation of the phase
//! |H| bounds  = |Ĥ|·(1 ∓ z·ε[|Ĥ|]),   z = Φ⁻¹((1 + P)/2)      lower bound at least 0
//! ```
//!
//! (for one input `γ²_i` is the ordinary coherence and `n_d − q + 1 = n_d`), evaluated at the
//! estimates. They are the errors of the least-squares estimate H1; for H2 and Hv they are
//! the same to first order (where the errors are small the three estimates agree), which is
//! how they are given for every estimator. `n_d` is the equivalent number of averages
//! ([`crate::stats::equivalent_averages`]), halved at 0 Hz and at Nyquist.
//!
//! A bin where `G_xx` (or for H2 `G_yxᴴ·G_yx`, for Hv `G_xx − λ_min·I`) is singular — an
//! `LDLᴴ` pivot at most [`DEGENERATE_RELATIVE`] of its diagonal entry — has NaN FRFs and is
//! counted in [`FrfWarnings`]; nothing is divided by a vanishing number.
//!
//! ```
//! use miso_spectral::{frf::{Estimator, Frf}, WelchConfig};
//! // y = 2·x + a little noise: H1 ≈ 2 at every bin.
//! let mut lcg = miso_testkit::Lcg::new(3);
//! let mut noise = move || lcg.centred();
//! let x: Vec<f64> = (0..16384).map(|_| noise()).collect();
//! let y: Vec<f64> = x.iter().map(|v| 2.0 * v + 0.01 * noise()).collect();
//! let g = WelchConfig::new(1.0, 256).build().unwrap().spectral_matrix(&[&x, &y]).unwrap();
//! let frf = Frf::estimate(&g, &[0], &[1], Estimator::H1, 0.95).unwrap();
//! let h = frf.frf(0, 0);
//! assert!((h[20].re - 2.0).abs() < 1e-3 && h[20].im.abs() < 1e-3);
//! assert!(frf.coherence[0][20] > 0.999);
//! assert!(frf.magnitude_lower[0][0][20] < h[20].norm() && h[20].norm() < frf.magnitude_upper[0][0][20]);
//! ```

pub use crate::miso::DEGENERATE_RELATIVE;
use crate::stats::{frf_magnitude_random_error, inverse_normal_cdf};
use crate::{SpectralError, SpectralMatrix};
use num_complex::Complex64;

/// Which FRF estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Estimator {
    /// `G_xx⁻¹·G_xy`: noise on the outputs.
    H1,
    /// `G_yy / G_yx` (MIMO: least squares over the outputs): noise on the inputs.
    H2,
    /// Total least squares: noise on inputs and outputs.
    Hv,
}

impl Estimator {
    /// The lower-case name: `h1`, `h2` or `hv`.
    pub fn name(self) -> &'static str {
        match self {
            Estimator::H1 => "h1",
            Estimator::H2 => "h2",
            Estimator::Hv => "hv",
        }
    }
}

/// Counts of bins where an FRF is undefined (NaN).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct FrfWarnings {
    /// Bins where the input matrix `G_xx` is singular: every FRF (and the multiple coherence)
    /// is NaN there.
    pub singular_input_bins: usize,
    /// Bins where the matrix the estimator solves besides `G_xx` (`G_yxᴴ·G_yx` for H2,
    /// `G_xx − λ_min·I` for Hv) is singular, counted once per output for Hv.
    pub singular_estimator_bins: usize,
    /// Bins, counted per output, where the output autospectrum is zero (coherence NaN).
    pub zero_output_bins: usize,
}

impl FrfWarnings {
    /// True when nothing was flagged.
    pub fn is_empty(&self) -> bool {
        *self == FrfWarnings::default()
    }
}

/// FRFs from every input to every output, with their random errors, per bin.
///
/// Vectors indexed `[output][input][bin]` follow the order of the outputs and inputs given to
/// [`Frf::estimate`].
#[derive(Debug, Clone)]
pub struct Frf {
    /// Bin frequencies, Hz.
    pub frequencies: Vec<f64>,
    /// Channel indices of the inputs in the spectral matrix.
    pub input_channels: Vec<usize>,
    /// Channel indices of the outputs.
    pub output_channels: Vec<usize>,
    /// The estimator.
    pub estimator: Estimator,
    /// Averaged segments `n_s`.
    pub segments: usize,
    /// Equivalent averages `n_d` of an interior bin (half of it at 0 Hz and Nyquist).
    pub equivalent_averages: f64,
    /// Confidence level of the bounds.
    pub level: f64,
    /// `H[output][input][bin]` (output units per input unit).
    pub h: Vec<Vec<Vec<Complex64>>>,
    /// Multiple coherence `γ²_y:x` of each output (ordinary coherence for one input),
    /// `[output][bin]`.
    pub coherence: Vec<Vec<f64>>,
    /// Partial coherence of each input with the output conditioned on all other inputs
    /// (the ordinary coherence for one input), the one the random errors use.
    pub input_coherence: Vec<Vec<Vec<f64>>>,
    /// Normalised random error of `|H|`.
    pub magnitude_random_error: Vec<Vec<Vec<f64>>>,
    /// Standard deviation of the phase of `H`, radians.
    pub phase_sd_rad: Vec<Vec<Vec<f64>>>,
    /// Lower confidence bound of `|H|` at [`level`](Self::level).
    pub magnitude_lower: Vec<Vec<Vec<f64>>>,
    /// Upper confidence bound of `|H|`.
    pub magnitude_upper: Vec<Vec<Vec<f64>>>,
    /// What was undefined.
    pub warnings: FrfWarnings,
}

impl Frf {
    /// The FRFs of `matrix` from the `inputs` to the `outputs` (channel indices) by
    /// `estimator`, with `|H|` bounds at confidence `level`.
    ///
    /// Fails when there is no input or no output, an index is out of range or repeated, fewer
    /// than `q + 1` segments were averaged, `level ∉ (0, 1)`, or H2 is asked of fewer outputs
    /// than inputs ([`SpectralError::TooFewOutputs`]).
    pub fn estimate(
        matrix: &SpectralMatrix,
        inputs: &[usize],
        outputs: &[usize],
        estimator: Estimator,
        level: f64,
    ) -> Result<Frf, SpectralError> {
        let (q, r) = (inputs.len(), outputs.len());
        if q == 0 {
            return Err(SpectralError::NoInputs);
        }
        if r == 0 {
            return Err(SpectralError::NoOutputs);
        }
        let p = matrix.channels();
        let mut used = vec![false; p];
        for &index in inputs.iter().chain(outputs) {
            if index >= p {
                return Err(SpectralError::ChannelIndex { index, channels: p });
            }
            if used[index] {
                return Err(SpectralError::RepeatedChannel(index));
            }
            used[index] = true;
        }
        crate::welch::require_averages(matrix.segments(), q)?;
        let valid = level > 0.0 && level < 1.0;
        if !valid {
            return Err(SpectralError::Probability {
                what: "confidence level",
                value: level,
            });
        }
        if estimator == Estimator::H2 && q > 1 && r < q {
            return Err(SpectralError::TooFewOutputs {
                inputs: q,
                outputs: r,
            });
        }
        let settings = matrix.settings();
        let n_d = settings.equivalent_averages(matrix.segments());
        let nyquist = settings.nfft.is_multiple_of(2).then_some(settings.nfft / 2);
        let z = inverse_normal_cdf(0.5 + 0.5 * level);
        let bins = matrix.bins();
        let per = |value: f64| vec![vec![vec![value; bins]; q]; r];
        let mut frf = Frf {
            frequencies: matrix.frequencies().to_vec(),
            input_channels: inputs.to_vec(),
            output_channels: outputs.to_vec(),
            estimator,
            segments: matrix.segments(),
            equivalent_averages: n_d,
            level,
            h: vec![vec![vec![Complex64::new(f64::NAN, f64::NAN); bins]; q]; r],
            coherence: vec![vec![f64::NAN; bins]; r],
            input_coherence: per(f64::NAN),
            magnitude_random_error: per(f64::NAN),
            phase_sd_rad: per(f64::NAN),
            magnitude_lower: per(f64::NAN),
            magnitude_upper: per(f64::NAN),
            warnings: FrfWarnings::default(),
        };
        for k in 0..bins {
            let averages = if k == 0 || Some(k) == nyquist {
                0.5 * n_d
            } else {
                n_d
            };
            frf.bin(matrix, k, averages, z);
        }
        Ok(frf)
    }

    /// `H` from input `input` to output `output` (positions in the lists given), per bin.
    pub fn frf(&self, output: usize, input: usize) -> &[Complex64] {
        &self.h[output][input]
    }

    /// Number of inputs `q`.
    pub fn inputs(&self) -> usize {
        self.input_channels.len()
    }

    /// Number of outputs `r`.
    pub fn outputs(&self) -> usize {
        self.output_channels.len()
    }

    /// Everything at bin `k` with `averages` equivalent averages and the normal quantile `z`.
    fn bin(&mut self, matrix: &SpectralMatrix, k: usize, averages: f64, z: f64) {
        let (q, r) = (self.inputs(), self.outputs());
        let g = |i: usize, j: usize| matrix.get(k, i, j);
        let (xs, ys) = (&self.input_channels, &self.output_channels);
        let gxx: Vec<Complex64> = (0..q * q).map(|n| g(xs[n / q], xs[n % q])).collect();
        let Some(ldl) = Ldl::factor(&gxx, q) else {
            self.warnings.singular_input_bins += 1;
            return;
        };
        let inverse_diagonal = ldl.inverse_diagonal();
        // H1 and the coherences, output by output.
        let mut h1 = vec![vec![Complex64::default(); q]; r];
        for (j, &y) in ys.iter().enumerate() {
            let gxy: Vec<Complex64> = xs.iter().map(|&x| g(x, y)).collect();
            h1[j] = ldl.solve(&gxy);
            let gyy = g(y, y).re;
            if gyy <= 0.0 {
                self.warnings.zero_output_bins += 1;
                continue;
            }
            let explained: f64 = gxy.iter().zip(&h1[j]).map(|(a, h)| (a.conj() * h).re).sum();
            let multiple = (explained / gyy).clamp(0.0, 1.0);
            self.coherence[j][k] = multiple;
            let noise = gyy * (1.0 - multiple);
            for i in 0..q {
                let power = h1[j][i].norm_sqr();
                let gamma2 = if power + noise > 0.0 {
                    power / (power + noise * inverse_diagonal[i])
                } else {
                    f64::NAN
                };
                self.input_coherence[j][i][k] = gamma2;
                let error = frf_magnitude_random_error(gamma2, averages, q - 1);
                self.magnitude_random_error[j][i][k] = error;
                self.phase_sd_rad[j][i][k] = error;
            }
        }
        let h = match self.estimator {
            Estimator::H1 => Some(h1),
            Estimator::H2 => self.h2(&g),
            Estimator::Hv => Some(self.hv(&g, &gxx)),
        };
        let Some(h) = h else {
            self.warnings.singular_estimator_bins += 1;
            return;
        };
        for (j, row) in h.into_iter().enumerate() {
            for (i, value) in row.into_iter().enumerate() {
                self.h[j][i][k] = value;
                let magnitude = value.norm();
                let error = self.magnitude_random_error[j][i][k];
                self.magnitude_lower[j][i][k] = (magnitude * (1.0 - z * error)).max(0.0);
                self.magnitude_upper[j][i][k] = magnitude * (1.0 + z * error);
            }
        }
    }

    /// H2 at a bin (`g(i, j)` its spectral matrix), `[output][input]`; `None` when singular.
    fn h2(&self, g: &dyn Fn(usize, usize) -> Complex64) -> Option<Vec<Vec<Complex64>>> {
        let (xs, ys) = (&self.input_channels, &self.output_channels);
        let (q, r) = (xs.len(), ys.len());
        if q == 1 {
            // Output by output: G_yy / G_yx.
            return Some(
                ys.iter()
                    .map(|&y| {
                        let gyx = g(y, xs[0]);
                        let value = if gyx.norm_sqr() > 0.0 {
                            g(y, y) / gyx
                        } else {
                            Complex64::new(f64::NAN, f64::NAN)
                        };
                        vec![value]
                    })
                    .collect(),
            );
        }
        // (G_yxᴴ G_yx) H = G_yxᴴ G_yy, G_yx r × q.
        let gyx = |a: usize, i: usize| g(ys[a], xs[i]);
        let normal: Vec<Complex64> = (0..q * q)
            .map(|n| {
                let (i, l) = (n / q, n % q);
                (0..r).map(|a| gyx(a, i).conj() * gyx(a, l)).sum()
            })
            .collect();
        let ldl = Ldl::factor(&normal, q)?;
        Some(
            (0..r)
                .map(|j| {
                    let rhs: Vec<Complex64> = (0..q)
                        .map(|i| (0..r).map(|a| gyx(a, i).conj() * g(ys[a], ys[j])).sum())
                        .collect();
                    ldl.solve(&rhs)
                })
                .collect(),
        )
    }

    /// Hv at a bin, `[output][input]`; an output whose `G_xx − λ_min·I` is singular gets NaN
    /// (and is counted).
    fn hv(
        &mut self,
        g: &dyn Fn(usize, usize) -> Complex64,
        gxx: &[Complex64],
    ) -> Vec<Vec<Complex64>> {
        let q = self.inputs();
        let n = q + 1;
        let ys = self.output_channels.clone();
        ys.iter()
            .map(|&y| {
                let gxy: Vec<Complex64> = self.input_channels.iter().map(|&x| g(x, y)).collect();
                let mut m = vec![Complex64::default(); n * n];
                for i in 0..q {
                    for l in 0..q {
                        m[i * n + l] = gxx[i * q + l];
                    }
                    m[i * n + q] = gxy[i];
                    m[q * n + i] = gxy[i].conj();
                }
                m[q * n + q] = g(y, y);
                let eigen = crate::eigen::hermitian_eigen(&m, n);
                let v = eigen.vector(q);
                if v[q].norm_sqr() > 0.0 {
                    // −v_x / v_y: the eigenvector scaled to unit output component.
                    v[..q].iter().map(|vx| -vx / v[q]).collect()
                } else {
                    self.warnings.singular_estimator_bins += 1;
                    vec![Complex64::new(f64::NAN, f64::NAN); q]
                }
            })
            .collect()
    }
}

/// `A = L·D·Lᴴ` of a Hermitian positive semi-definite `n × n` matrix (row-major), `L` unit
/// lower triangular; refused when a pivot is at most [`DEGENERATE_RELATIVE`] of its diagonal
/// entry (the matrix is singular to working precision there).
struct Ldl {
    n: usize,
    l: Vec<Complex64>,
    d: Vec<f64>,
}

impl Ldl {
    fn factor(a: &[Complex64], n: usize) -> Option<Ldl> {
        let mut l = vec![Complex64::default(); n * n];
        let mut d = vec![0.0; n];
        for j in 0..n {
            let mut pivot = a[j * n + j].re;
            for m in 0..j {
                pivot -= l[j * n + m].norm_sqr() * d[m];
            }
            let diagonal = a[j * n + j].re;
            let accepted = diagonal > 0.0 && pivot > DEGENERATE_RELATIVE * diagonal;
            if !accepted {
                return None;
            }
            d[j] = pivot;
            l[j * n + j] = Complex64::new(1.0, 0.0);
            for i in j + 1..n {
                let mut sum = a[i * n + j];
                for m in 0..j {
                    sum -= l[i * n + m] * l[j * n + m].conj() * d[m];
                }
                l[i * n + j] = sum / pivot;
            }
        }
        Some(Ldl { n, l, d })
    }

    /// `x` with `A·x = b`.
    fn solve(&self, b: &[Complex64]) -> Vec<Complex64> {
        let n = self.n;
        let mut x = b.to_vec();
        for i in 0..n {
            for m in 0..i {
                let t = self.l[i * n + m] * x[m];
                x[i] -= t;
            }
        }
        for (value, d) in x.iter_mut().zip(&self.d) {
            *value /= d;
        }
        for i in (0..n).rev() {
            for m in i + 1..n {
                let t = self.l[m * n + i].conj() * x[m];
                x[i] -= t;
            }
        }
        x
    }

    /// The diagonal of `A⁻¹` (real).
    fn inverse_diagonal(&self) -> Vec<f64> {
        (0..self.n)
            .map(|i| {
                let mut e = vec![Complex64::default(); self.n];
                e[i] = Complex64::new(1.0, 0.0);
                self.solve(&e)[i].re
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::WelchConfig;
    use miso_testkit::Lcg;

    fn noise(seed: u64, n: usize) -> Vec<f64> {
        let mut lcg = Lcg::new(seed);
        (0..n).map(|_| lcg.centred()).collect()
    }

    /// Two-tap filter `a·x[n] + b·x[n − 1]`.
    fn filter(x: &[f64], a: f64, b: f64) -> Vec<f64> {
        (0..x.len())
            .map(|n| a * x[n] + if n > 0 { b * x[n - 1] } else { 0.0 })
            .collect()
    }

    /// A record with two correlated inputs and two outputs, each a different filter of both.
    fn mimo_record(seed: u64, n: usize) -> Vec<Vec<f64>> {
        let x1 = noise(seed, n);
        let x2: Vec<f64> = noise(seed + 1, n)
            .iter()
            .zip(&x1)
            .map(|(a, b)| a + 0.6 * b)
            .collect();
        let e1 = noise(seed + 2, n);
        let e2 = noise(seed + 3, n);
        let y1: Vec<f64> = (0..n)
            .map(|t| filter(&x1, 1.0, 0.5)[t] + filter(&x2, -0.3, 0.2)[t] + 0.3 * e1[t])
            .collect();
        let y2: Vec<f64> = (0..n)
            .map(|t| filter(&x1, 0.2, -0.7)[t] + filter(&x2, 0.9, 0.1)[t] + 0.3 * e2[t])
            .collect();
        vec![x1, x2, y1, y2]
    }

    fn matrix_of(channels: &[Vec<f64>], nperseg: usize) -> SpectralMatrix {
        let refs: Vec<&[f64]> = channels.iter().map(|c| c.as_slice()).collect();
        WelchConfig::new(1.0, nperseg)
            .build()
            .unwrap()
            .spectral_matrix(&refs)
            .unwrap()
    }

    fn close(a: Complex64, b: Complex64, tolerance: f64) -> bool {
        (a - b).norm() <= tolerance * b.norm().max(1e-300)
    }

    /// 2 × 2 complex inverse by the adjugate: the independent route for `G_xx⁻¹`.
    fn inverse2(m: [Complex64; 4]) -> [Complex64; 4] {
        let det = m[0] * m[3] - m[1] * m[2];
        [m[3] / det, -m[1] / det, -m[2] / det, m[0] / det]
    }

    #[test]
    fn single_input_estimators_are_the_textbook_formulas() {
        let data = mimo_record(5, 1 << 14);
        let g = matrix_of(&data, 128);
        let (x, y) = (0, 2);
        let h1 = Frf::estimate(&g, &[x], &[y], Estimator::H1, 0.9).unwrap();
        let h2 = Frf::estimate(&g, &[x], &[y], Estimator::H2, 0.9).unwrap();
        let hv = Frf::estimate(&g, &[x], &[y], Estimator::Hv, 0.9).unwrap();
        // Interior bins (n_d is halved at 0 Hz and Nyquist).
        for k in 1..g.bins() - 1 {
            let (gxx, gyy, gxy) = (g.get(k, x, x).re, g.get(k, y, y).re, g.get(k, x, y));
            assert!(close(h1.frf(0, 0)[k], gxy / gxx, 1e-13));
            assert!(close(h2.frf(0, 0)[k], gyy / gxy.conj(), 1e-13));
            let s = ((gxx - gyy).powi(2) + 4.0 * gxy.norm_sqr()).sqrt();
            let closed = (gyy - gxx + s) / (2.0 * gxy.conj());
            assert!(close(hv.frf(0, 0)[k], closed, 1e-11), "bin {k}");
            let gamma2 = gxy.norm_sqr() / (gxx * gyy);
            assert!((h1.coherence[0][k] - gamma2).abs() < 1e-13);
            // |H1| ≤ |Hv| ≤ |H2|.
            let (a, b, c) = (
                h1.frf(0, 0)[k].norm(),
                hv.frf(0, 0)[k].norm(),
                h2.frf(0, 0)[k].norm(),
            );
            assert!(a <= b * (1.0 + 1e-12) && b <= c * (1.0 + 1e-12));
            let error =
                (1.0 - gamma2).sqrt() / (gamma2.sqrt() * (2.0 * h1.equivalent_averages).sqrt());
            let stated = h1.magnitude_random_error[0][0][k];
            assert!((stated - error).abs() < 1e-12 * error, "bin {k}");
        }
    }

    #[test]
    fn mimo_h1_is_the_inverse_input_matrix_times_the_cross_spectra() {
        let data = mimo_record(9, 1 << 14);
        let g = matrix_of(&data, 64);
        let frf = Frf::estimate(&g, &[0, 1], &[2, 3], Estimator::H1, 0.95).unwrap();
        for k in 1..g.bins() {
            let inv = inverse2([
                g.get(k, 0, 0),
                g.get(k, 0, 1),
                g.get(k, 1, 0),
                g.get(k, 1, 1),
            ]);
            for (j, y) in [2, 3].into_iter().enumerate() {
                let (a, b) = (g.get(k, 0, y), g.get(k, 1, y));
                let h = [inv[0] * a + inv[1] * b, inv[2] * a + inv[3] * b];
                for (i, &expected) in h.iter().enumerate() {
                    assert!(close(frf.frf(j, i)[k], expected, 1e-12), "bin {k}");
                }
                // Multiple coherence = 1 − G_yy·2!/G_yy via the 3 × 3 determinant ratio.
                let gyy = g.get(k, y, y).re;
                let explained = (a.conj() * h[0] + b.conj() * h[1]).re;
                assert!((frf.coherence[j][k] - explained / gyy).abs() < 1e-12);
            }
        }
        // MIMO H2 with as many outputs as inputs: G_yx⁻¹·G_yy.
        let h2 = Frf::estimate(&g, &[0, 1], &[2, 3], Estimator::H2, 0.95).unwrap();
        for k in 1..g.bins() {
            let inv = inverse2([
                g.get(k, 2, 0),
                g.get(k, 2, 1),
                g.get(k, 3, 0),
                g.get(k, 3, 1),
            ]);
            for (j, y) in [2, 3].into_iter().enumerate() {
                let (a, b) = (g.get(k, 2, y), g.get(k, 3, y));
                let h = [inv[0] * a + inv[1] * b, inv[2] * a + inv[3] * b];
                for (i, &expected) in h.iter().enumerate() {
                    assert!(close(h2.frf(j, i)[k], expected, 1e-10), "H2 bin {k}");
                }
            }
        }
        // The errors use the partial coherence on the other input with n_d − 1.
        let miso = crate::Miso::analyse(&g, &[0, 1], 2).unwrap();
        for k in 1..g.bins() - 1 {
            let gamma2 = miso.partial_all_others[1][k];
            assert!(
                (frf.input_coherence[0][1][k] - gamma2).abs() < 1e-10,
                "bin {k}"
            );
            let error = frf_magnitude_random_error(gamma2, frf.equivalent_averages, 1);
            assert!((frf.magnitude_random_error[0][1][k] - error).abs() < 1e-9 * error);
        }
    }

    #[test]
    fn every_estimator_is_exact_for_a_noise_free_system() {
        let mut data = mimo_record(13, 1 << 13);
        // Outputs without noise, pure gains (a filter would leak at the segments' edges, so
        // that each segment's output would not be exactly H times its input).
        let (x1, x2) = (data[0].clone(), data[1].clone());
        data[2] = (0..x1.len()).map(|t| 1.0 * x1[t] - 0.3 * x2[t]).collect();
        data[3] = (0..x1.len()).map(|t| 0.2 * x1[t] + 0.9 * x2[t]).collect();
        let g = matrix_of(&data, 64);
        let h1 = Frf::estimate(&g, &[0, 1], &[2, 3], Estimator::H1, 0.95).unwrap();
        let h2 = Frf::estimate(&g, &[0, 1], &[2, 3], Estimator::H2, 0.95).unwrap();
        let hv = Frf::estimate(&g, &[0, 1], &[2, 3], Estimator::Hv, 0.95).unwrap();
        for k in 1..g.bins() {
            for j in 0..2 {
                for i in 0..2 {
                    let reference = h1.frf(j, i)[k];
                    let exact = [[1.0, -0.3], [0.2, 0.9]][j][i];
                    assert!(
                        close(reference, Complex64::new(exact, 0.0), 1e-10),
                        "H1 bin {k}"
                    );
                    assert!(close(h2.frf(j, i)[k], reference, 1e-10), "H2 bin {k}");
                    assert!(close(hv.frf(j, i)[k], reference, 1e-8), "Hv bin {k}");
                }
            }
        }
        // H2 with two inputs needs two outputs.
        assert_eq!(
            Frf::estimate(&g, &[0, 1], &[2], Estimator::H2, 0.95).unwrap_err(),
            SpectralError::TooFewOutputs {
                inputs: 2,
                outputs: 1
            }
        );
    }

    #[test]
    fn noise_on_the_input_biases_h1_low_and_not_h2() {
        // y = x[n] + 0.5·x[n − 1], H(f) = 1 + 0.5·e^{−2πif/fs}; the measured input carries
        // white noise of 1/4 the power of the white x.
        let n = 1 << 16;
        let x = noise(21, n);
        let m = noise(22, n);
        let measured: Vec<f64> = x.iter().zip(&m).map(|(a, b)| a + 0.5 * b).collect();
        let y = filter(&x, 1.0, 0.5);
        let g = matrix_of(&[measured, y], 256);
        let estimate = |estimator| Frf::estimate(&g, &[0], &[1], estimator, 0.95).unwrap();
        let (h1, h2, hv) = (
            estimate(Estimator::H1),
            estimate(Estimator::H2),
            estimate(Estimator::Hv),
        );
        let band = 5..120;
        let count = band.len() as f64;
        // Mean ratio to the exact FRF over the band.
        let ratio = |f: &Frf| {
            band.clone()
                .map(|k| {
                    let w = std::f64::consts::TAU * g.frequencies()[k];
                    f.frf(0, 0)[k] / (1.0 + 0.5 * Complex64::new(0.0, -w).exp())
                })
                .sum::<Complex64>()
                / count
        };
        // Theory: H1 = H·G_xx/(G_xx + G_mm) = 0.8·H; H2 = H; Hv between them.
        let (r1, r2, rv) = (ratio(&h1), ratio(&h2), ratio(&hv));
        assert!((r1 - 0.8).norm() < 0.02, "H1/H {r1}");
        assert!((r2 - 1.0).norm() < 0.02, "H2/H {r2}");
        assert!(
            rv.re > 0.82 && rv.re < 0.98 && rv.im.abs() < 0.02,
            "Hv/H {rv}"
        );
    }

    /// Over many records, the stated `|H|` bounds at 90 % cover the true gain in about 90 %
    /// of the bins, for one input and for two correlated inputs.
    #[test]
    fn magnitude_bounds_cover_the_true_value_at_the_stated_level() {
        let (records, n, nperseg) = (150, 2048, 64);
        let mut single = (0, 0);
        let mut double = (0, 0);
        for record in 0..records {
            let seed = 1000 + 10 * record as u64;
            let x1 = noise(seed, n);
            let x2: Vec<f64> = noise(seed + 1, n)
                .iter()
                .zip(&x1)
                .map(|(a, b)| a + 0.5 * b)
                .collect();
            let e = noise(seed + 2, n);
            // Pure gains: the FRF is exact at every bin (no leakage).
            let y: Vec<f64> = (0..n)
                .map(|t| 0.8 * x1[t] - 0.5 * x2[t] + 0.4 * e[t])
                .collect();
            let y1: Vec<f64> = (0..n).map(|t| 0.8 * x1[t] + 0.4 * e[t]).collect();
            let g = matrix_of(&[x1, x2, y, y1], nperseg);
            let one = Frf::estimate(&g, &[0], &[3], Estimator::H1, 0.9).unwrap();
            let two = Frf::estimate(&g, &[0, 1], &[2], Estimator::H1, 0.9).unwrap();
            for k in 1..g.bins() - 1 {
                let covered = |f: &Frf, i: usize, truth: f64| {
                    (f.magnitude_lower[0][i][k] <= truth && truth <= f.magnitude_upper[0][i][k])
                        as usize
                };
                single.0 += covered(&one, 0, 0.8);
                single.1 += 1;
                double.0 += covered(&two, 0, 0.8) + covered(&two, 1, 0.5);
                double.1 += 2;
            }
        }
        let single = single.0 as f64 / single.1 as f64;
        let double = double.0 as f64 / double.1 as f64;
        assert!((single - 0.9).abs() < 0.025, "one input: {single}");
        assert!((double - 0.9).abs() < 0.025, "two inputs: {double}");
    }

    #[test]
    fn a_singular_input_matrix_gives_nan_and_a_count() {
        let x = noise(31, 4096);
        let twice: Vec<f64> = x.iter().map(|v| 2.0 * v).collect();
        let y: Vec<f64> = x.iter().zip(&noise(32, 4096)).map(|(a, b)| a + b).collect();
        let g = matrix_of(&[x, twice, y], 64);
        let frf = Frf::estimate(&g, &[0, 1], &[2], Estimator::H1, 0.95).unwrap();
        assert_eq!(frf.warnings.singular_input_bins, g.bins());
        assert!(frf.h[0].iter().flatten().all(|h| h.re.is_nan()));
        assert!(frf.coherence[0].iter().all(|c| c.is_nan()));
    }

    #[test]
    fn bad_arguments_are_typed_errors() {
        let data = mimo_record(1, 1024);
        let g = matrix_of(&data, 64);
        let e = |inputs: &[usize], outputs: &[usize], level| {
            Frf::estimate(&g, inputs, outputs, Estimator::H1, level).unwrap_err()
        };
        assert_eq!(e(&[], &[1], 0.9), SpectralError::NoInputs);
        assert_eq!(e(&[0], &[], 0.9), SpectralError::NoOutputs);
        assert_eq!(e(&[0], &[0], 0.9), SpectralError::RepeatedChannel(0));
        assert_eq!(
            e(&[0], &[7], 0.9),
            SpectralError::ChannelIndex {
                index: 7,
                channels: 4
            }
        );
        assert!(matches!(
            e(&[0], &[1], 1.0),
            SpectralError::Probability { .. }
        ));
    }
}

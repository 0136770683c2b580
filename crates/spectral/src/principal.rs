//! Principal (virtual) inputs: uncorrelated combinations of correlated inputs, for when no
//! conditioning order can be argued.
//!
//! At every bin the `q × q` Hermitian input spectral matrix is decomposed,
//!
//! ```text
//! G_xx = U·Λ·Uᴴ,   Λ = diag(λ_1 ≥ λ_2 ≥ … ≥ λ_q),   U = [u_1 … u_q] unitary
//! ```
//!
//! (by faer's self-adjoint eigen-solver, [`crate::eigen::hermitian_eigen_faer`]; the Jacobi
//! method of [`crate::eigen`] is the tests' reference). With the library's convention
//! `G_ij = E[conj(X_i)·X_j]`, the virtual input `V_k = Σ_i u_ik·X_i` has autospectrum
//! `u_kᴴ·G_xx·u_k = λ_k`, the virtual inputs are mutually uncorrelated (`u_jᴴ·G_xx·u_k = 0`),
//! and
//!
//! ```text
//! virtual cross-spectrum   G_{v_k y} = u_kᴴ·G_xy
//! virtual coherence        γ²_{v_k y} = |G_{v_k y}|² / (λ_k·G_yy)
//! ```
//!
//! Because `G_xx⁻¹ = U·Λ⁻¹·Uᴴ`, the multiple coherence splits into the virtual coherences:
//!
//! ```text
//! γ²_y:x = G_yx·G_xx⁻¹·G_xy / G_yy = Σ_k |u_kᴴ·G_xy|² / (λ_k·G_yy) = Σ_k γ²_{v_k y}
//! ```
//!
//! whatever the correlation of the inputs: the sum is order-free, unlike the ordered partial
//! coherences of [`crate::Miso`], and equals the multiple coherence that ordered conditioning
//! gives for any order. For example, two inputs of autospectra 2 and correlated by
//! `G_12 = 1` have `λ = 3, 1` with `u_1 = (1, 1)/√2`, `u_2 = (1, −1)/√2`; an output
//! `y = x_1 + x_2` (no noise) has `G_xy = (3, 3)`, `G_yy = 6`, hence `G_{v_1 y} = 6/√2`,
//! `γ²_{v_1 y} = 18/(3·6) = 1` and `G_{v_2 y} = 0`: all of the output is in the first
//! principal input.
//!
//! ```
//! use miso_spectral::{Principal, WelchConfig};
//! // Seeded white noise in [-0.5, 0.5) (the workspace's test signals).
//! let mut lcg = miso_testkit::Lcg::new(7);
//! let mut noise = move || lcg.centred();
//! let x1: Vec<f64> = (0..8192).map(|_| noise()).collect();
//! let x2: Vec<f64> = x1.iter().map(|v| 0.8 * v + 0.3 * noise()).collect();
//! let y: Vec<f64> = x1.iter().zip(&x2).map(|(a, b)| a - b + 0.05 * noise()).collect();
//! let welch = WelchConfig::new(1.0, 256).build().unwrap();
//! let g = welch.spectral_matrix(&[&x1, &x2, &y]).unwrap();
//! let principal = Principal::analyse(&g, &[0, 1], 2).unwrap();
//! let k = 40;
//! // The output lies mostly along the weak (second) principal input here.
//! assert!(principal.virtual_coherence[1][k] > principal.virtual_coherence[0][k]);
//! let sum = principal.virtual_coherence[0][k] + principal.virtual_coherence[1][k];
//! assert!((sum - principal.virtual_multiple[k]).abs() < 1e-15);
//! ```
//!
//! The decomposition depends on the units of the inputs (a rescaled input changes `U` and
//! `Λ`; the sum does not change). [`InputScaling::Normalised`] decomposes the inputs scaled
//! to unit autospectrum at each bin (the matrix of complex coherence functions
//! `G_ij/√(G_ii·G_jj)`) instead, which is unit-free.
//!
//! An eigenvalue `λ_k ≤` [`EIGEN_DEGENERATE_RELATIVE`]`·λ_1` (or any, when `λ_1 ≤ 0`) is
//! round-off, not a virtual input: the inputs are linearly dependent at that bin. Its virtual
//! coherence is NaN, it is left out of the sum, and the bin is counted in
//! [`PrincipalWarnings::degenerate_eigenvalue_bins`].

use crate::eigen::{hermitian_eigen_faer, HermitianEigen};
use crate::{SpectralError, SpectralMatrix};
use num_complex::Complex64;
use rayon::prelude::*;

/// Relative size, against the largest eigenvalue of the bin, at or below which an eigenvalue
/// is taken as zero.
///
/// A backward-stable eigen-solver (faer's, or the Jacobi rotations) leaves an absolute error
/// of order `q·ε·λ_1` in every eigenvalue
/// (`ε ≈ 2.2·10⁻¹⁶`; about `1.4·10⁻¹⁴·λ_1` for 64 inputs), so an eigenvalue below
/// `10⁻¹²·λ_1` is not known to better than a few per cent, and its virtual coherence,
/// divided by it, is not known at all.
pub const EIGEN_DEGENERATE_RELATIVE: f64 = 1e-12;

/// Which matrix is decomposed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InputScaling {
    /// The input spectral matrix `G_xx` as it is (the classical virtual inputs, in the
    /// inputs' units).
    #[default]
    Raw,
    /// The inputs scaled to unit autospectrum at each bin, `D⁻¹·G_xx·D⁻¹` with
    /// `D = diag(√G_ii)` (the cross-spectra with the output become `D⁻¹·G_xy`). The
    /// eigenvalues are dimensionless and sum to the number of inputs; an input with zero
    /// autospectrum at a bin is left unscaled there (and gives a zero eigenvalue).
    Normalised,
}

/// Counts of bins where a quantity is undefined or was set by a rule rather than computed.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct PrincipalWarnings {
    /// Per principal input `k` (in descending order of eigenvalue): bins where `λ_k` is at
    /// round-off level (virtual coherence NaN, left out of the sum).
    pub degenerate_eigenvalue_bins: Vec<usize>,
    /// Bins where the output autospectrum is zero: the virtual coherences and their sum are
    /// NaN.
    pub zero_output_bins: usize,
    /// Virtual coherences, or sums of them, that exceeded 1 by round-off and were set to 1.
    pub rounded_to_one: usize,
    /// Bins where faer's eigen-solver reported no convergence and the Jacobi iteration, used
    /// instead, stopped at [`crate::eigen::MAX_SWEEPS`] sweeps or was not needed (not seen in
    /// practice).
    pub unconverged_bins: usize,
}

impl PrincipalWarnings {
    /// True when nothing was flagged.
    pub fn is_empty(&self) -> bool {
        self.degenerate_eigenvalue_bins.iter().all(|&n| n == 0)
            && self.zero_output_bins == 0
            && self.rounded_to_one == 0
            && self.unconverged_bins == 0
    }
}

/// The principal-input decomposition of one bin.
#[derive(Debug, Clone, PartialEq)]
pub struct PrincipalBin {
    /// Eigen-decomposition of the (possibly normalised) input matrix; eigenvalues descending.
    pub eigen: HermitianEigen,
    /// `G_{v_k y} = u_kᴴ·G_xy` (with `D⁻¹·G_xy` when normalised).
    pub virtual_cross: Vec<Complex64>,
    /// `γ²_{v_k y}`; NaN for a degenerate eigenvalue or a zero output autospectrum.
    pub virtual_coherence: Vec<f64>,
    /// `Σ_k γ²_{v_k y}` over the eigenvalues that are not degenerate (NaN for a zero output
    /// autospectrum).
    pub virtual_multiple: f64,
    /// Per principal input: whether its eigenvalue is degenerate.
    pub degenerate: Vec<bool>,
    /// Values set to 1 from just above it.
    pub rounded_to_one: usize,
}

/// Decompose one bin: `gxx` the `q × q` row-major input matrix, `gxy` the `q` cross-spectra
/// `G_iy`, `gyy` the output autospectrum.
///
/// # Panics
///
/// When `gxx` does not hold `q²` values for `q = gxy.len()`.
pub fn principal_bin(
    gxx: &[Complex64],
    gxy: &[Complex64],
    gyy: f64,
    scaling: InputScaling,
) -> PrincipalBin {
    let q = gxy.len();
    assert_eq!(gxx.len(), q * q, "{q} inputs need a {q} × {q} input matrix");
    let (eigen, cross_in) = match scaling {
        InputScaling::Raw => (hermitian_eigen_faer(gxx, q), gxy.to_vec()),
        InputScaling::Normalised => {
            let scale: Vec<f64> = (0..q)
                .map(|i| {
                    let auto = gxx[i * q + i].re;
                    if auto > 0.0 {
                        1.0 / auto.sqrt()
                    } else {
                        1.0
                    }
                })
                .collect();
            let normalised: Vec<Complex64> = (0..q * q)
                .map(|index| gxx[index] * (scale[index / q] * scale[index % q]))
                .collect();
            let cross: Vec<Complex64> = gxy.iter().zip(&scale).map(|(g, s)| g * s).collect();
            (hermitian_eigen_faer(&normalised, q), cross)
        }
    };
    let largest = eigen.values.first().copied().unwrap_or(0.0);
    let mut rounded_to_one = 0;
    let mut degenerate = vec![false; q];
    let mut virtual_cross = vec![Complex64::new(0.0, 0.0); q];
    let mut virtual_coherence = vec![f64::NAN; q];
    let mut sum = 0.0;
    for k in 0..q {
        // u_kᴴ·G_xy
        virtual_cross[k] = (0..q)
            .map(|i| eigen.vectors[i * q + k].conj() * cross_in[i])
            .sum();
        let lambda = eigen.values[k];
        if largest <= 0.0 || lambda <= EIGEN_DEGENERATE_RELATIVE * largest {
            degenerate[k] = true;
            continue;
        }
        if gyy > 0.0 {
            let mut value = virtual_cross[k].norm_sqr() / (lambda * gyy);
            if value > 1.0 {
                rounded_to_one += 1;
                value = 1.0;
            }
            virtual_coherence[k] = value;
            sum += value;
        }
    }
    let virtual_multiple = if gyy > 0.0 {
        if sum > 1.0 {
            rounded_to_one += 1;
            1.0
        } else {
            sum
        }
    } else {
        f64::NAN
    };
    PrincipalBin {
        eigen,
        virtual_cross,
        virtual_coherence,
        virtual_multiple,
        degenerate,
        rounded_to_one,
    }
}

/// The principal-input decomposition at every bin.
///
/// Vectors indexed `[k][bin]` run over the principal inputs in descending order of
/// eigenvalue at each bin (so principal input `k` at one bin and at the next need not be the
/// same combination of the inputs).
#[derive(Debug, Clone)]
pub struct Principal {
    /// Bin frequencies, Hz.
    pub frequencies: Vec<f64>,
    /// Channel indices of the inputs in the spectral matrix (their order does not matter to
    /// the results other than through the rows of the eigenvectors).
    pub input_channels: Vec<usize>,
    /// Channel index of the output.
    pub output_channel: usize,
    /// Number of averaged segments.
    pub segments: usize,
    /// Which matrix was decomposed.
    pub scaling: InputScaling,
    /// Output autospectrum `G_yy`.
    pub output_psd: Vec<f64>,
    /// `λ_k`: autospectrum of the `k`-th principal input, descending in `k` at every bin.
    pub eigenvalues: Vec<Vec<f64>>,
    /// `G_{v_k y} = u_kᴴ·G_xy`.
    pub virtual_cross: Vec<Vec<Complex64>>,
    /// Virtual coherence `γ²_{v_k y}`; NaN where `λ_k` is degenerate or `G_yy = 0`.
    pub virtual_coherence: Vec<Vec<f64>>,
    /// `Σ_k γ²_{v_k y}`, the multiple coherence of the output on the inputs.
    pub virtual_multiple: Vec<f64>,
    /// Per bin, `U` row-major `q × q`: column `k` is `u_k`, row `i` belongs to input
    /// `input_channels[i]`.
    pub eigenvectors: Vec<Vec<Complex64>>,
    /// What was undefined or set by rule.
    pub warnings: PrincipalWarnings,
}

impl Principal {
    /// Principal inputs of the raw input matrix ([`InputScaling::Raw`]).
    ///
    /// Fails when an index is out of range or repeated, when there is no input, or when fewer
    /// segments than `inputs + 1` were averaged (as [`crate::Miso::analyse`]).
    pub fn analyse(
        matrix: &SpectralMatrix,
        inputs: &[usize],
        output: usize,
    ) -> Result<Principal, SpectralError> {
        Principal::analyse_scaled(matrix, inputs, output, InputScaling::Raw)
    }

    /// Principal inputs of the input matrix scaled as `scaling` says.
    ///
    /// Bins are decomposed in parallel; each bin's arithmetic does not depend on the thread
    /// count, so neither do the results, to the bit.
    pub fn analyse_scaled(
        matrix: &SpectralMatrix,
        inputs: &[usize],
        output: usize,
        scaling: InputScaling,
    ) -> Result<Principal, SpectralError> {
        crate::miso::check_selection(matrix, inputs, output)?;
        let q = inputs.len();
        let p = matrix.channels();
        let bins: Vec<PrincipalBin> = (0..matrix.bins())
            .into_par_iter()
            .map(|k| {
                let g = matrix.matrix(k);
                let gxx: Vec<Complex64> = (0..q * q)
                    .map(|index| g[inputs[index / q] * p + inputs[index % q]])
                    .collect();
                let gxy: Vec<Complex64> = inputs.iter().map(|&i| g[i * p + output]).collect();
                principal_bin(&gxx, &gxy, g[output * p + output].re, scaling)
            })
            .collect();
        let mut warnings = PrincipalWarnings {
            degenerate_eigenvalue_bins: vec![0; q],
            ..PrincipalWarnings::default()
        };
        let per_k = |f: &dyn Fn(&PrincipalBin, usize) -> f64| -> Vec<Vec<f64>> {
            (0..q)
                .map(|k| bins.iter().map(|b| f(b, k)).collect())
                .collect()
        };
        let eigenvalues = per_k(&|b, k| b.eigen.values[k]);
        let virtual_coherence = per_k(&|b, k| b.virtual_coherence[k]);
        let virtual_cross = (0..q)
            .map(|k| bins.iter().map(|b| b.virtual_cross[k]).collect())
            .collect();
        for (k, bin) in bins.iter().enumerate() {
            for (count, &flag) in warnings
                .degenerate_eigenvalue_bins
                .iter_mut()
                .zip(&bin.degenerate)
            {
                *count += usize::from(flag);
            }
            if matrix.get(k, output, output).re <= 0.0 {
                warnings.zero_output_bins += 1;
            }
            warnings.rounded_to_one += bin.rounded_to_one;
            warnings.unconverged_bins += usize::from(!bin.eigen.converged);
        }
        let virtual_multiple = bins.iter().map(|b| b.virtual_multiple).collect();
        let eigenvectors = bins.into_iter().map(|b| b.eigen.vectors).collect();
        Ok(Principal {
            frequencies: matrix.frequencies().to_vec(),
            input_channels: inputs.to_vec(),
            output_channel: output,
            segments: matrix.segments(),
            scaling,
            output_psd: matrix.auto(output),
            eigenvalues,
            virtual_cross,
            virtual_coherence,
            virtual_multiple,
            eigenvectors,
            warnings,
        })
    }

    /// Number of inputs `q`.
    pub fn inputs(&self) -> usize {
        self.input_channels.len()
    }

    /// `u_k` at `bin`: the weights of the inputs (in the order of
    /// [`Principal::input_channels`]) in the `k`-th principal input.
    pub fn eigenvector(&self, bin: usize, k: usize) -> Vec<Complex64> {
        let q = self.inputs();
        (0..q).map(|i| self.eigenvectors[bin][i * q + k]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(re: f64) -> Complex64 {
        Complex64::new(re, 0.0)
    }

    #[test]
    fn the_worked_example_of_the_module_documentation() {
        let gxx = [c(2.0), c(1.0), c(1.0), c(2.0)];
        let bin = principal_bin(&gxx, &[c(3.0), c(3.0)], 6.0, InputScaling::Raw);
        assert!((bin.eigen.values[0] - 3.0).abs() < 1e-15);
        assert!((bin.eigen.values[1] - 1.0).abs() < 1e-15);
        assert!((bin.virtual_cross[0].norm() - 6.0 / 2f64.sqrt()).abs() < 1e-14);
        assert!((bin.virtual_coherence[0] - 1.0).abs() < 1e-15);
        assert!(bin.virtual_coherence[1].abs() < 1e-30);
    }

    #[test]
    fn dependent_inputs_and_a_silent_output_are_flagged() {
        // x2 = 2·x1: rank one.
        let gxx = [c(1.0), c(2.0), c(2.0), c(4.0)];
        let bin = principal_bin(&gxx, &[c(1.0), c(2.0)], 1.0, InputScaling::Raw);
        assert_eq!(bin.degenerate, vec![false, true]);
        assert!(bin.virtual_coherence[1].is_nan());
        assert!((bin.virtual_multiple - 1.0).abs() < 1e-15);
        let silent = principal_bin(&gxx, &[c(0.0), c(0.0)], 0.0, InputScaling::Normalised);
        assert!(silent.virtual_multiple.is_nan());
        assert!(silent.virtual_coherence.iter().all(|v| v.is_nan()));
        let zero = principal_bin(&[c(0.0)], &[c(0.0)], 1.0, InputScaling::Normalised);
        assert_eq!(zero.degenerate, vec![true]);
        assert_eq!(zero.virtual_multiple, 0.0);
    }
}

//! The finished one-sided cross-spectral matrix.

use super::*;

/// The one-sided cross-spectral matrix `G(f)` of `p` channels, `p × p` Hermitian per bin.
#[derive(Debug, Clone)]
pub struct SpectralMatrix {
    pub(super) frequencies: Vec<f64>,
    pub(super) channels: usize,
    pub(super) segments: usize,
    pub(super) samples: usize,
    /// Row-major `p × p` per bin, bins consecutive.
    pub(super) matrices: Vec<Complex64>,
    pub(super) settings: Arc<WelchSettings>,
}

impl SpectralMatrix {
    /// Bin frequencies, Hz.
    pub fn frequencies(&self) -> &[f64] {
        &self.frequencies
    }

    /// Number of bins.
    pub fn bins(&self) -> usize {
        self.frequencies.len()
    }

    /// Number of channels `p`.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Number of averaged segments `n_s`.
    pub fn segments(&self) -> usize {
        self.segments
    }

    /// Samples per channel in the record.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// The Welch settings the estimate was made with.
    pub fn settings(&self) -> &WelchSettings {
        &self.settings
    }

    /// The `p × p` matrix of bin `k`, row-major: entry `(i, j)` is `G_ij = E[conj(X_i)·X_j]`.
    pub fn matrix(&self, k: usize) -> &[Complex64] {
        let size = self.channels * self.channels;
        &self.matrices[k * size..(k + 1) * size]
    }

    /// The matrices as an `ndarray` view of shape `(bins, p, p)` over their storage (no
    /// copy): `view[[k, i, j]]` is [`get(k, i, j)`](Self::get).
    ///
    /// ```
    /// use miso_spectral::WelchConfig;
    /// let x: Vec<f64> = (0..512).map(|n| (0.3 * n as f64).sin()).collect();
    /// let y: Vec<f64> = x.iter().map(|v| 2.0 * v).collect();
    /// let matrix = WelchConfig::new(1.0, 64).build().unwrap().spectral_matrix(&[&x, &y]).unwrap();
    /// let view = matrix.view();
    /// assert_eq!(view.shape(), &[33, 2, 2]);
    /// assert_eq!(view[[5, 0, 1]], matrix.get(5, 0, 1));
    /// // G_yy = 4 G_xx for y = 2x.
    /// assert!((view[[5, 1, 1]].re - 4.0 * view[[5, 0, 0]].re).abs() < 1e-12 * view[[5, 1, 1]].re);
    /// ```
    pub fn view(&self) -> ndarray::ArrayView3<'_, Complex64> {
        let p = self.channels;
        ndarray::ArrayView3::from_shape((self.bins(), p, p), &self.matrices)
            .expect("bins × p × p values, row-major")
    }

    /// The matrices as an owned `(bins, p, p)` array, their storage moved (no copy).
    pub fn into_array(self) -> ndarray::Array3<Complex64> {
        let (bins, p) = (self.bins(), self.channels);
        ndarray::Array3::from_shape_vec((bins, p, p), self.matrices)
            .expect("bins × p × p values, row-major")
    }

    /// `G_ij` at bin `k`.
    pub fn get(&self, k: usize, i: usize, j: usize) -> Complex64 {
        self.matrix(k)[i * self.channels + j]
    }

    /// Autospectrum `G_ii` of channel `i` (real, non-negative), per bin.
    pub fn auto(&self, i: usize) -> Vec<f64> {
        (0..self.bins()).map(|k| self.get(k, i, i).re).collect()
    }

    /// Cross-spectrum `G_ij`, per bin (`scipy.signal.csd(x_i, x_j)`).
    pub fn cross(&self, i: usize, j: usize) -> Vec<Complex64> {
        (0..self.bins()).map(|k| self.get(k, i, j)).collect()
    }

    /// Ordinary coherence `|G_ij|² / (G_ii·G_jj)` per bin (`scipy.signal.coherence`);
    /// NaN where an autospectrum is zero.
    pub fn coherence(&self, i: usize, j: usize) -> Vec<f64> {
        (0..self.bins())
            .map(|k| {
                let denominator = self.get(k, i, i).re * self.get(k, j, j).re;
                if denominator > 0.0 {
                    self.get(k, i, j).norm_sqr() / denominator
                } else {
                    f64::NAN
                }
            })
            .collect()
    }
}

//! The reliability of a whole analysis: every statistic of the module, per input and bin.

use super::{
    autospectrum_random_error, averages_per_bin, bias_corrected_coherence,
    bias_corrected_multiple_coherence, coherence_random_error, coherence_significance,
    coherent_output_random_error, fisher_interval_inputs, fisher_limits,
    frf_magnitude_random_error, frf_phase_random_error, multiple_coherence_random_error,
    multiple_coherence_significance, probability, single_input_shifts, two_sided_quantile,
};
use crate::{Miso, SpectralError, WelchSettings};
use rayon::prelude::*;
use std::ops::RangeInclusive;

/// Reliability of every quantity of a [`Miso`] analysis, per bin; vectors indexed
/// `[input][bin]` (conditioning order) or `[bin]`.
///
/// All values use the per-bin count `n_b` = [`Reliability::averages_per_bin`] and the
/// conditioning counts of the module documentation: `k = 0` for ordinary quantities and the
/// output spectrum, `k = i` for the ordered partial quantities of input `i` (0-based),
/// `k = q − 1` for the partial coherence on all other inputs, `q` for the noise spectrum.
/// Random errors are evaluated at the estimates (the true values are unknown). NaN in the
/// analysis (degenerate bins) gives NaN here.
#[derive(Debug, Clone, PartialEq)]
pub struct Reliability {
    /// Confidence level of the intervals, e.g. 0.95.
    pub level: f64,
    /// False-alarm probability of the significance levels, `1 − level`.
    pub alpha: f64,
    /// Number of averaged segments `n_s`.
    pub segments: usize,
    /// Welch's equivalent independent averages `n_d` ([`equivalent_averages`](super::equivalent_averages)) of a
    /// complex-valued bin.
    pub equivalent_averages: f64,
    /// `n_d` per bin: `n_d/2` at DC and at Nyquist (even `nfft`), which are real-valued bins
    /// (one real degree of freedom per segment), `n_d` elsewhere.
    pub averages_per_bin: Vec<f64>,
    /// Lower confidence limit of the ordinary coherence ([`coherence_interval`](super::coherence_interval), `k = 0`).
    pub ordinary_lo: Vec<Vec<f64>>,
    /// Upper confidence limit of the ordinary coherence.
    pub ordinary_hi: Vec<Vec<f64>>,
    /// Lower confidence limit of the ordered partial coherence (`k = i`).
    pub partial_lo: Vec<Vec<f64>>,
    /// Upper confidence limit of the ordered partial coherence.
    pub partial_hi: Vec<Vec<f64>>,
    /// Lower confidence limit of the partial coherence on all other inputs (`k = q − 1`).
    pub partial_all_others_lo: Vec<Vec<f64>>,
    /// Upper confidence limit of the partial coherence on all other inputs.
    pub partial_all_others_hi: Vec<Vec<f64>>,
    /// Lower confidence limit of the multiple coherence ([`multiple_coherence_interval`](super::multiple_coherence_interval)).
    pub multiple_lo: Vec<f64>,
    /// Upper confidence limit of the multiple coherence.
    pub multiple_hi: Vec<f64>,
    /// Significance level of the ordinary coherence per bin ([`coherence_significance`],
    /// `k = 0`).
    pub ordinary_significance: Vec<f64>,
    /// Significance level of the ordered partial coherence of each input (`k = i`).
    pub partial_significance: Vec<Vec<f64>>,
    /// Significance level of the partial coherences on all other inputs (`k = q − 1`).
    pub partial_all_others_significance: Vec<f64>,
    /// Significance level of the multiple coherence ([`multiple_coherence_significance`]).
    pub multiple_significance: Vec<f64>,
    /// Normalised random error of the ordinary coherence ([`coherence_random_error`]).
    pub ordinary_error: Vec<Vec<f64>>,
    /// Normalised random error of the ordered partial coherence (`k = i`).
    pub partial_error: Vec<Vec<f64>>,
    /// Normalised random error of the multiple coherence
    /// ([`multiple_coherence_random_error`]).
    pub multiple_error: Vec<f64>,
    /// Normalised random error of the output autospectrum (`k = 0`).
    pub output_psd_error: Vec<f64>,
    /// Normalised random error of the noise spectrum `G_yy·q!` (`k = q`).
    pub noise_psd_error: Vec<f64>,
    /// Normalised random error of `|L_iy|` ([`frf_magnitude_random_error`] with the partial
    /// coherence, `k = i`).
    pub frf_magnitude_error: Vec<Vec<f64>>,
    /// Standard deviation of the phase of `L_iy`, radians ([`frf_phase_random_error`]).
    pub frf_phase_error_rad: Vec<Vec<f64>>,
    /// Normalised random error of the coherent output spectra
    /// ([`coherent_output_random_error`] with the partial coherence, `k = i`).
    pub coherent_output_error: Vec<Vec<f64>>,
    /// Bias-corrected ordinary coherence ([`bias_corrected_coherence`], `k = 0`).
    pub ordinary_bias_corrected: Vec<Vec<f64>>,
    /// Bias-corrected ordered partial coherence (`k = i`).
    pub partial_bias_corrected: Vec<Vec<f64>>,
    /// Bias-corrected multiple coherence ([`bias_corrected_multiple_coherence`]).
    pub multiple_bias_corrected: Vec<f64>,
}

/// `f(n_d)` at the interior bins and `f(n_d / 2)` at DC and Nyquist: a statistic that
/// depends on the bin only through its `n_b` (`n` as [`averages_per_bin`]).
fn per_averages(n: &[f64], n_d: f64, f: &dyn Fn(f64) -> f64) -> Vec<f64> {
    let (interior, edge) = (f(n_d), f(0.5 * n_d));
    n.iter()
        .map(|&m| if m == n_d { interior } else { edge })
        .collect()
}

/// [`SpectralError::Probability`] unless the confidence `level` lies in (0, 1).
fn check_level(level: f64) -> Result<(), SpectralError> {
    if probability(level) {
        Ok(())
    } else {
        Err(SpectralError::Probability {
            what: "confidence level",
            value: level,
        })
    }
}

/// The significance levels of a `q`-input analysis per bin, the part of [`Reliability`]
/// that depends on the averages alone (not on the estimates): the values a coherence must
/// exceed to differ from zero with false-alarm probability `alpha = 1 − level`, for the
/// ordinary coherence ([`coherence_significance`], `k = 0`), the ordered partial coherence
/// of each input (`k = i`), the partial coherence on all other inputs (`k = q − 1`) and the
/// multiple coherence ([`multiple_coherence_significance`]). What an rpm map writes beside
/// its coherences, per rpm bin, without the intervals and errors it does not.
///
/// ```
/// use miso_spectral::stats::{Reliability, Significance};
/// use miso_spectral::{Miso, WelchConfig};
/// let x: Vec<f64> = (0..4096).map(|n| ((n * 7919) % 1000) as f64).collect();
/// let y: Vec<f64> = x.iter().enumerate().map(|(n, v)| v + (n % 7) as f64).collect();
/// let welch = WelchConfig::new(100.0, 256).build().unwrap();
/// let g = welch.spectral_matrix(&[&x, &y]).unwrap();
/// let reliability = Reliability::compute(&Miso::analyse(&g, &[0], 1).unwrap(), g.settings(), 0.95).unwrap();
/// let significance = Significance::compute(g.settings(), g.segments(), 1, 0.95).unwrap();
/// assert_eq!(significance.ordinary, reliability.ordinary_significance);
/// assert_eq!(significance.multiple, reliability.multiple_significance);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Significance {
    /// False-alarm probability, `1 − level`.
    pub alpha: f64,
    /// Of the ordinary coherence, per bin.
    pub ordinary: Vec<f64>,
    /// Of the ordered partial coherence of each input, `[input][bin]`.
    pub partial: Vec<Vec<f64>>,
    /// Of the partial coherence on all other inputs, per bin.
    pub partial_all_others: Vec<f64>,
    /// Of the multiple coherence, per bin.
    pub multiple: Vec<f64>,
}

impl Significance {
    /// The significance levels of a `q`-input analysis of `segments` segments estimated
    /// with `settings`, at confidence `level` ([`SpectralError::Probability`] when
    /// `level ∉ (0, 1)`).
    pub fn compute(
        settings: &WelchSettings,
        segments: usize,
        q: usize,
        level: f64,
    ) -> Result<Significance, SpectralError> {
        let n_d = settings.equivalent_averages(segments);
        Self::at_averages(&averages_per_bin(settings, n_d), n_d, q, level)
    }

    /// [`compute`](Self::compute) for averages already known: `averages` per bin (as
    /// [`averages_per_bin`]) of interior value `n_d`.
    pub fn at_averages(
        averages: &[f64],
        n_d: f64,
        q: usize,
        level: f64,
    ) -> Result<Significance, SpectralError> {
        check_level(level)?;
        Ok(Self::of_averages(averages, n_d, q, 1.0 - level))
    }

    /// The levels at `alpha` for the per-bin averages `n` of interior value `n_d`.
    fn of_averages(n: &[f64], n_d: f64, q: usize, alpha: f64) -> Significance {
        let at = |f: &dyn Fn(f64) -> f64| per_averages(n, n_d, f);
        Significance {
            alpha,
            ordinary: at(&|m| coherence_significance(m, 0, alpha)),
            partial: (0..q)
                .map(|i| at(&|m| coherence_significance(m, i, alpha)))
                .collect(),
            partial_all_others: at(&|m| coherence_significance(m, q.saturating_sub(1), alpha)),
            multiple: at(&|m| multiple_coherence_significance(m, q, alpha)),
        }
    }
}

impl Reliability {
    /// Reliability of `miso`, estimated with `settings`, at confidence `level`; the
    /// significance levels use `alpha = 1 − level`.
    ///
    /// Fails with [`SpectralError::Probability`] when `level ∉ (0, 1)` and with
    /// [`SpectralError::SettingsMismatch`] when `settings` has a different number of bins
    /// than the analysis.
    ///
    /// ```
    /// use miso_spectral::{stats::Reliability, Miso, WelchConfig};
    /// // Seeded white noise in [-0.5, 0.5) (the workspace's test signals).
    /// let mut lcg = miso_testkit::Lcg::new(7);
    /// let mut noise = move || lcg.centred();
    /// let x: Vec<f64> = (0..8192).map(|_| noise()).collect();
    /// let y: Vec<f64> = x.iter().map(|v| v + noise()).collect();
    /// let welch = WelchConfig::new(1.0, 256).build().unwrap();
    /// let g = welch.spectral_matrix(&[&x, &y]).unwrap();
    /// let miso = Miso::analyse(&g, &[0], 1).unwrap();
    /// let r = Reliability::compute(&miso, g.settings(), 0.95).unwrap();
    /// assert_eq!(r.segments, 63);
    /// assert!((r.equivalent_averages - 63.0 / 1.056).abs() < 1.0);
    /// let (significant, bins) = r.significant_bins(&miso, 0, 0.05..=0.45);
    /// assert_eq!(significant, bins);
    /// ```
    pub fn compute(
        miso: &Miso,
        settings: &WelchSettings,
        level: f64,
    ) -> Result<Reliability, SpectralError> {
        check_level(level)?;
        let bins = miso.frequencies.len();
        if settings.bins() != bins {
            return Err(SpectralError::SettingsMismatch {
                settings_bins: settings.bins(),
                analysis_bins: bins,
            });
        }
        let alpha = 1.0 - level;
        let q = miso.inputs();
        let n_d = settings.equivalent_averages(miso.segments);
        let averages_per_bin = averages_per_bin(settings, n_d);
        let n = &averages_per_bin;
        // Everything below depends on the level only through this quantile, and on the bin
        // only through its estimate and n_d, which takes two values (interior, DC/Nyquist).
        let quantile = two_sided_quantile(level);
        let Significance {
            ordinary: ordinary_significance,
            partial: partial_significance,
            partial_all_others: partial_all_others_significance,
            multiple: multiple_significance,
            ..
        } = Significance::of_averages(n, n_d, q, alpha);
        // Per input and bin, over the bins in parallel (each value on its own, so the result
        // does not depend on the thread count).
        let per_input = |f: &(dyn Fn(usize, usize) -> f64 + Sync)| -> Vec<Vec<f64>> {
            (0..q)
                .map(|i| (0..bins).into_par_iter().map(|k| f(i, k)).collect())
                .collect()
        };
        let CoherenceIntervals {
            ordinary: (ordinary_lo, ordinary_hi),
            partial: (partial_lo, partial_hi),
            partial_all_others: (partial_all_others_lo, partial_all_others_hi),
            multiple: (multiple_lo, multiple_hi),
        } = coherence_intervals(miso, n, n_d, quantile);
        Ok(Reliability {
            level,
            alpha,
            segments: miso.segments,
            equivalent_averages: n_d,
            ordinary_lo,
            ordinary_hi,
            partial_lo,
            partial_hi,
            partial_all_others_lo,
            partial_all_others_hi,
            multiple_lo,
            multiple_hi,
            ordinary_significance,
            partial_significance,
            partial_all_others_significance,
            multiple_significance,
            ordinary_error: per_input(&|i, b| coherence_random_error(miso.ordinary[i][b], n[b], 0)),
            partial_error: per_input(&|i, b| coherence_random_error(miso.partial[i][b], n[b], i)),
            multiple_error: (0..bins)
                .into_par_iter()
                .map(|b| multiple_coherence_random_error(miso.multiple[b], n[b], q))
                .collect(),
            output_psd_error: n.iter().map(|&m| autospectrum_random_error(m, 0)).collect(),
            noise_psd_error: n.iter().map(|&m| autospectrum_random_error(m, q)).collect(),
            frf_magnitude_error: per_input(&|i, b| {
                frf_magnitude_random_error(miso.partial[i][b], n[b], i)
            }),
            frf_phase_error_rad: per_input(&|i, b| {
                frf_phase_random_error(miso.partial[i][b], n[b], i)
            }),
            coherent_output_error: per_input(&|i, b| {
                coherent_output_random_error(miso.partial[i][b], n[b], i)
            }),
            ordinary_bias_corrected: per_input(&|i, b| {
                bias_corrected_coherence(miso.ordinary[i][b], n[b], 0)
            }),
            partial_bias_corrected: per_input(&|i, b| {
                bias_corrected_coherence(miso.partial[i][b], n[b], i)
            }),
            multiple_bias_corrected: (0..bins)
                .into_par_iter()
                .map(|b| bias_corrected_multiple_coherence(miso.multiple[b], n[b], q))
                .collect(),
            averages_per_bin,
        })
    }

    /// `(significant, total)`: of the `total` bins whose frequency lies in `band` (Hz), the
    /// number where the ordered partial coherence of `input` exceeds its significance level.
    /// NaN coherences count as not significant; an `input` out of range gives `(0, total)`.
    pub fn significant_bins(
        &self,
        miso: &Miso,
        input: usize,
        band: RangeInclusive<f64>,
    ) -> (usize, usize) {
        let mut significant = 0;
        let mut total = 0;
        for (b, f) in miso.frequencies.iter().enumerate() {
            if !band.contains(f) {
                continue;
            }
            total += 1;
            let above = miso
                .partial
                .get(input)
                .zip(self.partial_significance.get(input))
                .is_some_and(|(p, s)| p[b] > s[b]);
            if above {
                significant += 1;
            }
        }
        (significant, total)
    }
}

/// Lower and upper confidence limits of the four coherence families of [`Reliability`].
struct CoherenceIntervals {
    ordinary: (Vec<Vec<f64>>, Vec<Vec<f64>>),
    partial: (Vec<Vec<f64>>, Vec<Vec<f64>>),
    partial_all_others: (Vec<Vec<f64>>, Vec<Vec<f64>>),
    multiple: (Vec<f64>, Vec<f64>),
}

/// The confidence limits of the ordinary (`k = 0`), ordered partial (`k = i`), all-others
/// partial (`k = q − 1`) and multiple coherences of `miso`, with `n` the averages per bin,
/// which take two values: `n_d` inside, `n_d / 2` at DC and Nyquist.
fn coherence_intervals(miso: &Miso, n: &[f64], n_d: f64, quantile: f64) -> CoherenceIntervals {
    let (q, bins) = (miso.inputs(), n.len());
    type Bounds = (Vec<f64>, Vec<f64>);
    // As `fisher_interval_inputs(value, n[b] − k, 1, quantile)`, with the shifts, which
    // depend on the bin only through n_d, computed once for each of its two values.
    let intervals = |values: &[Vec<f64>], k_of: &(dyn Fn(usize) -> usize + Sync)| {
        let (lo, hi): (Vec<Vec<f64>>, Vec<Vec<f64>>) = (0..q)
            .map(|i| -> Bounds {
                let k = k_of(i) as f64;
                let interior = single_input_shifts(n_d - k, quantile);
                let edge = single_input_shifts(0.5 * n_d - k, quantile);
                (0..bins)
                    .into_par_iter()
                    .map(|b| {
                        let shifts = if n[b] == n_d { interior } else { edge };
                        match shifts {
                            Some(shifts) => fisher_limits(values[i][b], shifts),
                            None => (f64::NAN, f64::NAN),
                        }
                    })
                    .unzip()
            })
            .unzip();
        (lo, hi)
    };
    // The four families of intervals at the same time (each over the bins in parallel):
    // one small loop after another left the second thread idle between them.
    let ((ordinary, partial), (partial_all_others, multiple)) = rayon::join(
        || {
            rayon::join(
                || intervals(&miso.ordinary, &|_| 0),
                || intervals(&miso.partial, &|i| i),
            )
        },
        || {
            rayon::join(
                || intervals(&miso.partial_all_others, &|_| q - 1),
                || -> Bounds {
                    (0..bins)
                        .into_par_iter()
                        .map(|b| fisher_interval_inputs(miso.multiple[b], n[b], q, quantile))
                        .unzip()
                },
            )
        },
    );
    CoherenceIntervals {
        ordinary,
        partial,
        partial_all_others,
        multiple,
    }
}

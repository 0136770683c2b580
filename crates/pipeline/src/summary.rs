//! The per-input summary of a coherence analysis over a band: what `spectral coherence`
//! prints and `CoherenceResult.summary()` returns, computed once here, and the band
//! itself (`LO:HI` as both front ends take it).

use miso_spectral::stats::Reliability;
use miso_spectral::Miso;

/// Minimum, mean and maximum of a quantity over a band's bins, NaN bins left out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// Smallest finite value (NaN when every bin is NaN).
    pub min: f64,
    /// Mean of the values that are not NaN, `Σ v / n`.
    pub mean: f64,
    /// Largest value.
    pub max: f64,
    /// Bins left out because the value there is NaN.
    pub nan_bins: usize,
}

impl Spread {
    /// The spread of `values` at `bins`.
    ///
    /// ```
    /// use miso_pipeline::summary::Spread;
    /// let s = Spread::of(&[0.5, f64::NAN, 0.1, 0.3], &[0, 1, 2]);
    /// assert_eq!((s.min, s.max, s.nan_bins), (0.1, 0.5, 1));
    /// assert!((s.mean - 0.3).abs() < 1e-15);
    /// ```
    pub fn of(values: &[f64], bins: &[usize]) -> Spread {
        let (mut min, mut max, mut sum, mut count, mut nan_bins) =
            (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize, 0usize);
        for &k in bins {
            let v = values[k];
            if v.is_nan() {
                nan_bins += 1;
                continue;
            }
            min = min.min(v);
            max = max.max(v);
            sum += v;
            count += 1;
        }
        if count == 0 {
            return Spread {
                min: f64::NAN,
                mean: f64::NAN,
                max: f64::NAN,
                nan_bins,
            };
        }
        Spread {
            min,
            mean: sum / count as f64,
            max,
            nan_bins,
        }
    }
}

/// One input's line of the summary.
#[derive(Debug, Clone, PartialEq)]
pub struct InputSummary {
    /// The input's name.
    pub name: String,
    /// Ordinary coherence with the output over the band.
    pub ordinary: Spread,
    /// Ordered partial coherence over the band.
    pub partial: Spread,
    /// The partial coherence's significance level at an interior bin (one with the full
    /// `n_d`).
    pub significance_level: f64,
    /// Bins of the band where the partial coherence exceeds its significance level (NaN
    /// never does).
    pub significant_bins: usize,
}

/// The summary of one output's analysis over the band `[lo, hi]` Hz.
#[derive(Debug, Clone, PartialEq)]
pub struct BandSummary {
    /// The bins whose frequency lies in the band.
    pub bins: Vec<usize>,
    /// The first and last bin's frequencies, Hz (NaN for an empty band).
    pub first_hz: f64,
    /// See [`first_hz`](Self::first_hz).
    pub last_hz: f64,
    /// The bin whose significance levels are quoted: the first of the band with the full
    /// equivalent averages (0 when there is none).
    pub interior: usize,
    /// Per input, in conditioning order.
    pub inputs: Vec<InputSummary>,
    /// The multiple coherence over the band.
    pub multiple: Spread,
    /// Its significance level at [`interior`](Self::interior).
    pub multiple_significance_level: f64,
    /// Bins where the multiple coherence exceeds its significance level.
    pub multiple_significant_bins: usize,
    /// The ordinary coherence's significance level at [`interior`](Self::interior).
    pub ordinary_significance_level: f64,
}

/// How many of `bins` have `values` above `levels` (NaN is not above).
fn count_above(values: &[f64], levels: &[f64], bins: &[usize]) -> usize {
    bins.iter().filter(|&&k| values[k] > levels[k]).count()
}

impl BandSummary {
    /// The summary of `miso` (inputs named `names`, in conditioning order) with its
    /// statistics `reliability`, over the bins with `lo ≤ f ≤ hi` Hz.
    pub fn new(miso: &Miso, reliability: &Reliability, names: &[String], band: (f64, f64)) -> Self {
        let frequencies = &miso.frequencies;
        let bins: Vec<usize> = (0..frequencies.len())
            .filter(|&k| frequencies[k] >= band.0 && frequencies[k] <= band.1)
            .collect();
        let r = reliability;
        let interior = bins
            .iter()
            .copied()
            .find(|&k| r.averages_per_bin[k] == r.equivalent_averages)
            .unwrap_or(0);
        let (first_hz, last_hz) = match (bins.first(), bins.last()) {
            (Some(&a), Some(&b)) => (frequencies[a], frequencies[b]),
            _ => (f64::NAN, f64::NAN),
        };
        let inputs = names
            .iter()
            .enumerate()
            .map(|(i, name)| InputSummary {
                name: name.clone(),
                ordinary: Spread::of(&miso.ordinary[i], &bins),
                partial: Spread::of(&miso.partial[i], &bins),
                significance_level: r.partial_significance[i][interior],
                significant_bins: count_above(&miso.partial[i], &r.partial_significance[i], &bins),
            })
            .collect();
        BandSummary {
            multiple: Spread::of(&miso.multiple, &bins),
            multiple_significance_level: r.multiple_significance[interior],
            multiple_significant_bins: count_above(&miso.multiple, &r.multiple_significance, &bins),
            ordinary_significance_level: r.ordinary_significance[interior],
            first_hz,
            last_hz,
            interior,
            inputs,
            bins,
        }
    }
}

/// Why a summary band does not parse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BandReason {
    /// No `:` between the two sides.
    #[error("expected LO:HI in Hz, e.g. 10:500")]
    NoColon,
    /// A side that is not a number.
    #[error("'{0}' is not a number")]
    NotANumber(String),
    /// A side that is negative or not finite.
    #[error("{0} is not a frequency in Hz")]
    NotAFrequency(String),
    /// The low side above the high one.
    #[error("LO is above HI")]
    Reversed,
}

/// A summary band that does not parse, with the text given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("'{text}': {reason}")]
pub struct BandError {
    /// The band as given.
    pub text: String,
    /// What is wrong with it.
    pub reason: BandReason,
}

/// The band of a summary, `LO:HI` in Hz with either side open; by default every bin above
/// 0 Hz.
///
/// ```
/// use miso_pipeline::summary::Band;
/// let band = Band::parse(Some("10:")).unwrap();
/// assert_eq!(band.range(1000.0).unwrap(), (10.0, 500.0));
/// assert_eq!(Band::parse(None).unwrap().range(1000.0).unwrap(), (f64::MIN_POSITIVE, 500.0));
/// assert!(Band::parse(Some("500:10")).is_err());
/// ```
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Band {
    /// The text given (for messages), `None` for the default band.
    pub text: Option<String>,
    /// Low edge, Hz (`None`: 0 Hz, or above 0 Hz by default).
    pub lo: Option<f64>,
    /// High edge, Hz (`None`: Nyquist).
    pub hi: Option<f64>,
}

impl Band {
    /// `LO:HI` (either side may be empty), or the default band for `None`.
    pub fn parse(text: Option<&str>) -> Result<Band, BandError> {
        let Some(text) = text else {
            return Ok(Band::default());
        };
        let fail = |reason| BandError {
            text: text.to_string(),
            reason,
        };
        let (lo, hi) = text
            .split_once(':')
            .ok_or_else(|| fail(BandReason::NoColon))?;
        let side = |value: &str| -> Result<Option<f64>, BandError> {
            if value.trim().is_empty() {
                return Ok(None);
            }
            let number: f64 = value
                .trim()
                .parse()
                .map_err(|_| fail(BandReason::NotANumber(value.to_string())))?;
            if !number.is_finite() || number < 0.0 {
                return Err(fail(BandReason::NotAFrequency(value.to_string())));
            }
            Ok(Some(number))
        };
        let band = Band {
            text: Some(text.to_string()),
            lo: side(lo)?,
            hi: side(hi)?,
        };
        band.range(f64::INFINITY)?;
        Ok(band)
    }

    /// The band `[lo, hi]` in Hz at sampling rate `fs`.
    pub fn range(&self, fs: f64) -> Result<(f64, f64), BandError> {
        let nyquist = fs / 2.0;
        let Some(text) = &self.text else {
            return Ok((f64::MIN_POSITIVE, nyquist));
        };
        let (lo, hi) = (self.lo.unwrap_or(0.0), self.hi.unwrap_or(nyquist));
        if lo > hi {
            return Err(BandError {
                text: text.clone(),
                reason: BandReason::Reversed,
            });
        }
        Ok((lo, hi))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_of_an_all_nan_band_is_nan_with_every_bin_counted() {
        let s = Spread::of(&[f64::NAN, f64::NAN], &[0, 1]);
        assert!(s.min.is_nan() && s.mean.is_nan() && s.max.is_nan());
        assert_eq!(s.nan_bins, 2);
    }

    #[test]
    fn nan_is_never_above_its_level() {
        assert_eq!(count_above(&[f64::NAN, 0.9, 0.1], &[0.5; 3], &[0, 1, 2]), 1);
    }
}

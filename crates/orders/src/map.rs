//! Welch segments sorted into rpm bins: one spectral matrix per bin.

use crate::{positive, OrderError, Result};
use miso_spectral::{SpectralMatrix, Welch, WelchAccumulator};

/// The most rpm bins a map may have.
pub const MAX_BINS: usize = 100_000;

/// What [`rpm_map`] is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct RpmMapRequest {
    /// Bin width S, rpm: bins are centred on multiples of S.
    pub rpm_step: f64,
    /// Bins whose centres lie in `[lo, hi]`, rpm; `None`: from the lowest to the highest
    /// bin any segment falls in.
    pub range: Option<(f64, f64)>,
}

/// One rpm bin of a map.
#[derive(Debug, Clone)]
pub struct RpmBin {
    /// Centre of the bin, rpm.
    pub rpm: f64,
    /// Welch segments whose mean speed falls in the bin.
    pub segments: usize,
    /// Their spectral matrix (`None` without segments).
    pub matrix: Option<SpectralMatrix>,
}

/// An rpm map: the bins in increasing speed.
#[derive(Debug, Clone)]
pub struct RpmMap {
    /// The bins, lowest first, every bin of the range (with or without segments).
    pub bins: Vec<RpmBin>,
    /// The mean speed of each Welch segment of the record, rpm, in segment order.
    pub segment_rpm: Vec<f64>,
}

/// The index `b` of the bin of speed `rpm` (centre `b·step`): `round(rpm / step)`, halves
/// away from zero.
///
/// ```
/// assert_eq!(miso_orders::rpm_bin(1024.9, 50.0), 20);
/// assert_eq!(miso_orders::rpm_bin(1025.0, 50.0), 21);
/// ```
pub fn rpm_bin(rpm: f64, step: f64) -> i64 {
    (rpm / step).round() as i64
}

/// The rpm bins a map covers: those of `range` (`LO:HI`, rpm, both inclusive) or, without one,
/// from the lowest to the highest of `bins` (which is not empty); the first bin's index and the
/// number of bins, at most [`MAX_BINS`].
pub(crate) fn bin_range(
    bins: &[i64],
    range: Option<(f64, f64)>,
    step: f64,
) -> Result<(i64, usize)> {
    let (first, last) = match range {
        Some((lo, hi)) => {
            if !(lo.is_finite() && hi.is_finite()) || lo > hi {
                return Err(OrderError::EmptyRange { lo, hi });
            }
            (
                (lo / step - 1e-9).ceil() as i64,
                (hi / step + 1e-9).floor() as i64,
            )
        }
        None => (
            *bins.iter().min().expect("one bin at least"),
            *bins.iter().max().expect("one bin at least"),
        ),
    };
    if last < first {
        return Err(OrderError::EmptyRange {
            lo: first as f64 * step,
            hi: last as f64 * step,
        });
    }
    let count = (last - first + 1) as usize;
    if count > MAX_BINS {
        return Err(OrderError::TooManyBins {
            bins: count,
            max: MAX_BINS,
        });
    }
    Ok((first, count))
}

/// Each Welch segment of `channels` (segment `s` covers samples `s·D .. s·D + nperseg`,
/// `D` the hop) goes to the bin of its mean speed `mean(rpm[s·D .. s·D + nperseg])`; each
/// bin's segments give its spectral matrix, exactly as [`Welch::spectral_matrix`] would of
/// those segments alone:
///
/// ```text
/// G_b(f) = c(f) / n_b · Σ_{s in bin b} conj(X_s(f)) X_s(f)ᵀ
/// ```
///
/// Consecutive segments of a bin are streamed as one stretch of the record and stretches
/// are merged ([`WelchAccumulator::merge`]), so a record whose segments all fall in one bin
/// gives, bit for bit, the matrix of the whole record.
///
/// ```
/// use miso_orders::{rpm_map, RpmMapRequest};
/// use miso_spectral::WelchConfig;
/// let welch = WelchConfig::new(1000.0, 256).build().unwrap();
/// let x: Vec<f64> = (0..4096).map(|n| (0.3 * n as f64).sin() + (n % 7) as f64).collect();
/// // A speed sweeping 1000 → 2000 rpm; bins of 500 rpm.
/// let rpm: Vec<f64> = (0..4096).map(|n| 1000.0 + 1000.0 * n as f64 / 4095.0).collect();
/// let request = RpmMapRequest { rpm_step: 500.0, range: None };
/// let map = rpm_map(&welch, &[&x], &rpm, &request).unwrap();
/// assert_eq!(map.bins.iter().map(|b| b.rpm).collect::<Vec<_>>(), [1000.0, 1500.0, 2000.0]);
/// let total: usize = map.bins.iter().map(|b| b.segments).sum();
/// assert_eq!(total, welch.settings().segments_in(4096));
/// ```
pub fn rpm_map(
    welch: &Welch,
    channels: &[&[f64]],
    rpm: &[f64],
    request: &RpmMapRequest,
) -> Result<RpmMap> {
    positive("the rpm step", request.rpm_step)?;
    crate::check_rpm(rpm)?;
    crate::check_channels(channels, rpm.len())?;
    let settings = welch.settings();
    let (n, hop) = (settings.nperseg, settings.step());
    let segments = settings.segments_in(rpm.len());
    if segments == 0 {
        return Err(OrderError::TooShort {
            needed: n,
            got: rpm.len(),
        });
    }
    // Mean speed of each segment from running sums.
    let mut prefix = Vec::with_capacity(rpm.len() + 1);
    prefix.push(0.0);
    let mut total = 0.0;
    for &r in rpm {
        total += r;
        prefix.push(total);
    }
    let segment_rpm: Vec<f64> = (0..segments)
        .map(|s| (prefix[s * hop + n] - prefix[s * hop]) / n as f64)
        .collect();
    let step = request.rpm_step;
    let segment_bin: Vec<i64> = segment_rpm.iter().map(|&r| rpm_bin(r, step)).collect();
    let (first, count) = bin_range(&segment_bin, request.range, step)?;
    let last = first + count as i64 - 1;
    let mut accumulators: Vec<Option<WelchAccumulator>> = (0..count).map(|_| None).collect();
    let mut counts = vec![0usize; count];
    // Runs of consecutive segments in one bin, each streamed as one stretch.
    let mut s = 0;
    while s < segments {
        let bin = segment_bin[s];
        let mut end = s + 1;
        while end < segments && segment_bin[end] == bin {
            end += 1;
        }
        if (first..=last).contains(&bin) {
            let slot = (bin - first) as usize;
            let (start, stop) = (s * hop, (end - 1) * hop + n);
            let mut stretch = welch.accumulator(channels.len())?;
            let pieces: Vec<&[f64]> = channels.iter().map(|c| &c[start..stop]).collect();
            stretch.push_channels(&pieces)?;
            counts[slot] += end - s;
            match &mut accumulators[slot] {
                Some(open) => open.merge(stretch)?,
                empty => *empty = Some(stretch),
            }
        }
        s = end;
    }
    let bins = accumulators
        .into_iter()
        .zip(counts)
        .enumerate()
        .map(|(k, (accumulator, segments))| {
            Ok(RpmBin {
                rpm: (first + k as i64) as f64 * step,
                segments,
                matrix: accumulator.map(WelchAccumulator::finish).transpose()?,
            })
        })
        .collect::<Result<_>>()?;
    Ok(RpmMap { bins, segment_rpm })
}

//! The MISO analysis of each bin of an rpm map.

use crate::{Result, RpmBin, RpmMap};
use miso_spectral::stats::{averages_per_bin, Significance};
use miso_spectral::{Extent, Miso, WelchSettings};

/// The analysis of one rpm bin.
#[derive(Debug, Clone)]
pub struct BinAnalysis {
    /// Centre of the bin, rpm.
    pub rpm: f64,
    /// Welch segments in the bin.
    pub segments: usize,
    /// `n_d` of each frequency bin (`n_d/2` at DC and Nyquist), as
    /// [`miso_spectral::stats::Reliability::averages_per_bin`].
    pub averages: Vec<f64>,
    /// The analysis (of [`Extent::Decomposition`]) and its significance levels; `None` when the bin holds fewer segments
    /// than conditioning on the inputs needs (`q + 1`).
    pub result: Option<(Miso, Significance)>,
}

/// The ordinary, partial and multiple coherence of channel `output` with the channels
/// `inputs` (in conditioning order) in every bin of `map`, with the significance levels at
/// `level` ([`Miso::analyse_with`] of [`Extent::Decomposition`], [`Significance::at_averages`]:
/// exactly what a stationary record's analysis computes from its one matrix; the map does not
/// carry the order-free partial coherences, the conditioned spectra and FRFs, nor the
/// intervals and random errors of [`miso_spectral::stats::Reliability`]).
///
/// ```
/// use miso_orders::{analysis::analyse_map, rpm_map, RpmMapRequest};
/// use miso_spectral::WelchConfig;
/// let welch = WelchConfig::new(1000.0, 128).build().unwrap();
/// let x: Vec<f64> = (0..4096).map(|n| ((n * 7919) % 101) as f64).collect();
/// let y: Vec<f64> = x.iter().enumerate().map(|(n, v)| 2.0 * v + (n % 3) as f64).collect();
/// let rpm = vec![1500.0; 4096];
/// let map = rpm_map(&welch, &[&x, &y], &rpm, &RpmMapRequest { rpm_step: 100.0, range: None }).unwrap();
/// let bins = analyse_map(map, welch.settings(), &[0], 1, 0.95).unwrap();
/// let (miso, _) = bins[0].result.as_ref().unwrap();
/// assert!(miso.multiple[10] > 0.9);
/// ```
pub fn analyse_map(
    map: RpmMap,
    settings: &WelchSettings,
    inputs: &[usize],
    output: usize,
    level: f64,
) -> Result<Vec<BinAnalysis>> {
    use rayon::prelude::*;
    // The bins on every thread (each analysis is short), each bin's matrix freed by the
    // thread that analysed it; collected in order, so the first bin's error is the one
    // returned, whatever the thread count.
    let analysed: Vec<Result<BinAnalysis>> = map
        .bins
        .into_par_iter()
        .map(|bin| analyse_bin(bin, settings, inputs, output, level))
        .collect();
    analysed.into_iter().collect()
}

/// The analysis of one bin of a map, as [`analyse_map`] makes it (for
/// [`crate::map::rpm_map_each`]); the bin's matrix is freed.
pub fn analyse_bin(
    bin: RpmBin,
    settings: &WelchSettings,
    inputs: &[usize],
    output: usize,
    level: f64,
) -> Result<BinAnalysis> {
    let n_d = settings.equivalent_averages(bin.segments);
    let averages = averages_per_bin(settings, n_d);
    let result = match &bin.matrix {
        Some(matrix) if bin.segments > inputs.len() => {
            let miso = Miso::analyse_with(matrix, inputs, output, Extent::Decomposition)?;
            let significance = Significance::at_averages(&averages, n_d, inputs.len(), level)?;
            Some((miso, significance))
        }
        _ => None,
    };
    Ok(BinAnalysis {
        rpm: bin.rpm,
        segments: bin.segments,
        averages,
        result,
    })
}

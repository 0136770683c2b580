//! Help with the conditioning order of correlated inputs.
//!
//! Ordered conditioning ([`Miso`]) credits the output power that correlated inputs share to
//! the one placed first. When physics gives no order, two aids:
//!
//! - [`auto_order`]: inputs by descending band-mean ordinary coherence with the output, a
//!   heuristic (the input that alone explains the most goes first), not a proof of cause.
//! - [`order_ranges`]: every order of up to [`MAX_ORDER_INPUTS`] inputs, with the least and
//!   the most band-mean partial coherence and coherent output fraction each input gets over
//!   them. A narrow range of the coherent output fraction means the input's share of the
//!   output does not depend on the order; a wide one means that share is common to it and
//!   other inputs, and the order decides who gets it.
//!
//! A band mean is the mean over the bins with `low ≤ f ≤ high` (all bins when no band is
//! given) of the values that are not NaN; NaN when all are.
//!
//! ```
//! use miso_spectral::order::{auto_order, order_ranges};
//! use miso_spectral::WelchConfig;
//! // Seeded white noise in [-0.5, 0.5) (the workspace's test signals).
//! let mut lcg = miso_testkit::Lcg::new(3);
//! let mut noise = move || lcg.centred();
//! let x1: Vec<f64> = (0..8192).map(|_| noise()).collect();
//! let x2: Vec<f64> = x1.iter().map(|v| 0.9 * v + 0.2 * noise()).collect();
//! let y: Vec<f64> = x1.iter().zip(&x2).map(|(a, b)| 0.2 * a + b + 0.3 * noise()).collect();
//! let g = WelchConfig::new(1.0, 256).build().unwrap().spectral_matrix(&[&x1, &x2, &y]).unwrap();
//! assert_eq!(auto_order(&g, &[0, 1], 2, None).unwrap(), vec![1, 0]);
//! let ranges = order_ranges(&g, &[0, 1], 2, Some((0.05, 0.45))).unwrap();
//! // x1 alone explains much of y, but almost nothing once x2 is known.
//! assert!(ranges[0].partial.max > 0.5 && ranges[0].partial.min < 0.2);
//! assert_eq!(ranges[0].partial.max_order, vec![0, 1]);
//! assert!(ranges[0].coherent_fraction.width() > 0.5);
//! ```

use crate::{Miso, SpectralError, SpectralMatrix};
use thiserror::Error;

/// Most inputs [`order_ranges`] accepts: `5! = 120` orders.
pub const MAX_ORDER_INPUTS: usize = 5;

/// What can be wrong with a request for an order.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum OrderError {
    /// More inputs than [`MAX_ORDER_INPUTS`] for [`order_ranges`].
    #[error(
        "every order of {inputs} inputs is too many to try: at most {max} inputs ({max}! orders)"
    )]
    TooManyInputs {
        /// Inputs given.
        inputs: usize,
        /// Most accepted.
        max: usize,
    },
    /// A band that holds no bin.
    #[error("no bin lies in the band {low} … {high} Hz")]
    EmptyBand {
        /// Lower edge, Hz.
        low: f64,
        /// Upper edge, Hz.
        high: f64,
    },
    /// Invalid channels or too few averages (as [`Miso::analyse`] reports them).
    #[error(transparent)]
    Spectral(#[from] SpectralError),
}

/// The least and the most of a band-mean quantity over the orders, with an order giving each.
#[derive(Debug, Clone, PartialEq)]
pub struct Extremes {
    /// Least band mean over the orders.
    pub min: f64,
    /// An order (channel indices, conditioning order) that gives `min`: the first in
    /// lexicographic order of the positions in `inputs`.
    pub min_order: Vec<usize>,
    /// Most band mean over the orders.
    pub max: f64,
    /// An order that gives `max`, the first as for `min_order`.
    pub max_order: Vec<usize>,
}

impl Extremes {
    /// `max − min`: how much the quantity depends on the order.
    pub fn width(&self) -> f64 {
        self.max - self.min
    }

    fn new(value: f64, order: &[usize]) -> Self {
        Extremes {
            min: value,
            min_order: order.to_vec(),
            max: value,
            max_order: order.to_vec(),
        }
    }

    fn update(&mut self, value: f64, order: &[usize]) {
        if !value.is_nan() && (self.min.is_nan() || value < self.min) {
            self.min = value;
            self.min_order = order.to_vec();
        }
        if !value.is_nan() && (self.max.is_nan() || value > self.max) {
            self.max = value;
            self.max_order = order.to_vec();
        }
    }
}

/// For one input, how its share of the output depends on the order.
#[derive(Debug, Clone, PartialEq)]
pub struct OrderRange {
    /// Channel index of the input.
    pub channel: usize,
    /// Band-mean ordered partial coherence `γ²_iy·(i−1)!`.
    ///
    /// Even for independent inputs this depends on the position: it is relative to the
    /// output left after the earlier inputs, so an input of coherent output power `P_i`
    /// among independent inputs of total power `P` with noise `N` goes from `P_i/(P + N)`
    /// when first to `P_i/(P_i + N)` when last.
    pub partial: Extremes,
    /// Band-mean coherent output fraction `G_y:i / G_yy`, the part of the output power
    /// credited to the input (over the inputs it adds up to the multiple coherence in every
    /// order). For independent inputs it does not depend on the order.
    pub coherent_fraction: Extremes,
}

/// Indices of the bins of `frequencies` in `band` (all when `None`).
fn band_bins(frequencies: &[f64], band: Option<(f64, f64)>) -> Result<Vec<usize>, OrderError> {
    let bins: Vec<usize> = match band {
        None => (0..frequencies.len()).collect(),
        Some((low, high)) => (0..frequencies.len())
            .filter(|&k| frequencies[k] >= low && frequencies[k] <= high)
            .collect(),
    };
    if bins.is_empty() {
        let (low, high) = band.unwrap_or((f64::NAN, f64::NAN));
        return Err(OrderError::EmptyBand { low, high });
    }
    Ok(bins)
}

/// Mean of the values of `values` at `bins` that are not NaN; NaN when all are.
fn band_mean(values: &[f64], bins: &[usize]) -> f64 {
    let (sum, count) = bins
        .iter()
        .map(|&k| values[k])
        .filter(|v| !v.is_nan())
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if count == 0 {
        f64::NAN
    } else {
        sum / count as f64
    }
}

/// The inputs sorted by descending band-mean ordinary coherence with `output`; equal means
/// (and NaN ones, which go last) keep the order given.
///
/// A heuristic for an order when nothing better is known: it puts first the input that
/// explains the most of the output on its own, which is the cause only when the shared part
/// of correlated inputs comes from it. [`order_ranges`] shows how much the order matters.
///
/// Fails as [`Miso::analyse`] does, and for a band without bins.
pub fn auto_order(
    matrix: &SpectralMatrix,
    inputs: &[usize],
    output: usize,
    band: Option<(f64, f64)>,
) -> Result<Vec<usize>, OrderError> {
    let bins = band_bins(matrix.frequencies(), band)?;
    let miso = Miso::analyse(matrix, inputs, output)?;
    let means: Vec<f64> = miso
        .ordinary
        .iter()
        .map(|values| band_mean(values, &bins))
        .collect();
    let mut positions: Vec<usize> = (0..inputs.len()).collect();
    // Stable: ties keep the given order. NaN sorts below every number.
    positions.sort_by(|&a, &b| {
        let key = |v: f64| if v.is_nan() { f64::NEG_INFINITY } else { v };
        key(means[b]).total_cmp(&key(means[a]))
    });
    Ok(positions.into_iter().map(|i| inputs[i]).collect())
}

/// For every order of the inputs (at most [`MAX_ORDER_INPUTS`]), the ordered conditioning
/// of [`Miso::analyse`]; per input (in the order given), the least and most band-mean
/// partial coherence and coherent output fraction it gets, and an order that gives each.
///
/// The orders are tried in lexicographic order of the inputs' positions, starting with the
/// order given; among orders giving the same extreme the first is reported. A NaN band mean
/// counts only when every order gives NaN.
pub fn order_ranges(
    matrix: &SpectralMatrix,
    inputs: &[usize],
    output: usize,
    band: Option<(f64, f64)>,
) -> Result<Vec<OrderRange>, OrderError> {
    let q = inputs.len();
    if q > MAX_ORDER_INPUTS {
        return Err(OrderError::TooManyInputs {
            inputs: q,
            max: MAX_ORDER_INPUTS,
        });
    }
    let bins = band_bins(matrix.frequencies(), band)?;
    let mut ranges: Vec<Option<OrderRange>> = vec![None; q];
    let mut permutation: Vec<usize> = (0..q).collect();
    loop {
        let order: Vec<usize> = permutation.iter().map(|&i| inputs[i]).collect();
        let miso = Miso::analyse(matrix, &order, output)?;
        for (position, &input) in permutation.iter().enumerate() {
            let partial = band_mean(&miso.partial[position], &bins);
            let fraction: Vec<f64> = miso.coherent_output_psd[position]
                .iter()
                .zip(&miso.output_psd)
                .map(|(c, y)| if *y > 0.0 { c / y } else { f64::NAN })
                .collect();
            let fraction = band_mean(&fraction, &bins);
            match &mut ranges[input] {
                Some(range) => {
                    range.partial.update(partial, &order);
                    range.coherent_fraction.update(fraction, &order);
                }
                slot => {
                    *slot = Some(OrderRange {
                        channel: inputs[input],
                        partial: Extremes::new(partial, &order),
                        coherent_fraction: Extremes::new(fraction, &order),
                    })
                }
            }
        }
        if !next_permutation(&mut permutation) {
            break;
        }
    }
    // Miso::analyse refused q = 0, so every input has its range.
    Ok(ranges.into_iter().flatten().collect())
}

/// The next permutation in lexicographic order; false (and `values` unchanged) at the last.
fn next_permutation(values: &mut [usize]) -> bool {
    let n = values.len();
    let Some(pivot) = (1..n).rev().find(|&i| values[i - 1] < values[i]) else {
        return false;
    };
    let pivot = pivot - 1;
    let successor = (pivot + 1..n)
        .rev()
        .find(|&j| values[j] > values[pivot])
        .unwrap_or(pivot + 1);
    values.swap(pivot, successor);
    values[pivot + 1..].reverse();
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permutations_are_lexicographic_and_complete() {
        let mut p = vec![0, 1, 2];
        let mut all = vec![p.clone()];
        while next_permutation(&mut p) {
            all.push(p.clone());
        }
        assert_eq!(
            all,
            vec![
                vec![0, 1, 2],
                vec![0, 2, 1],
                vec![1, 0, 2],
                vec![1, 2, 0],
                vec![2, 0, 1],
                vec![2, 1, 0]
            ]
        );
        let mut five: Vec<usize> = (0..5).collect();
        let mut count = 1;
        while next_permutation(&mut five) {
            count += 1;
        }
        assert_eq!(count, 120);
        assert!(!next_permutation(&mut []));
        assert!(!next_permutation(&mut [0]));
    }

    #[test]
    fn band_means_skip_nan() {
        assert_eq!(band_mean(&[1.0, f64::NAN, 3.0], &[0, 1, 2]), 2.0);
        assert!(band_mean(&[f64::NAN], &[0]).is_nan());
        assert_eq!(
            band_bins(&[0.0, 1.0, 2.0, 3.0], Some((1.0, 2.5))).unwrap(),
            [1, 2]
        );
        assert!(matches!(
            band_bins(&[0.0, 1.0], Some((5.0, 6.0))),
            Err(OrderError::EmptyBand { .. })
        ));
    }
}

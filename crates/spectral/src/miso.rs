//! Multiple-input / single-output analysis by ordered conditioning (Bendat & Piersol).
//!
//! For inputs `x_1 … x_q` in the given order and output `y`, the `(q+1) × (q+1)` spectral
//! matrix of every bin is reduced by the recursion (Bendat & Piersol, *Random Data*, 4th ed.,
//! eqs. 7.94–7.96)
//!
//! ```text
//! L_rj      = G_rj·(r−1)! / G_rr·(r−1)!
//! G_ij·r!   = G_ij·(r−1)! − L_rj · G_ir·(r−1)!        i, j > r
//! ```
//!
//! (`·r!` means "conditioned on inputs 1 … r"), which is Gaussian elimination, an `LDLᴴ`
//! factorisation, of the bin's matrix. From it:
//!
//! ```text
//! ordinary coherence     γ²_iy          = |G_iy|² / (G_ii·G_yy)
//! partial coherence      γ²_iy·(i−1)!   = |G_iy·(i−1)!|² / (G_ii·(i−1)!·G_yy·(i−1)!)
//! conditioned FRF        L_iy           = G_iy·(i−1)! / G_ii·(i−1)!
//! coherent output        G_y:i          = |L_iy|²·G_ii·(i−1)!
//! noise spectrum         G_nn           = G_yy·q!
//! multiple coherence     γ²_y:x         = 1 − G_yy·q! / G_yy = 1 − Π_i (1 − γ²_iy·(i−1)!)
//! ```
//!
//! so that `Σ_i G_y:i + G_nn = G_yy`. The order-independent partial coherence of input `i`
//! (conditioned on all other inputs) comes from the inverse `g = G⁻¹` of the bin's matrix:
//! `|g_iy|² / (g_ii·g_yy)`; for the last input it equals the ordered partial coherence.
//!
//! An input whose conditioned autospectrum is at most [`DEGENERATE_RELATIVE`] of its own
//! autospectrum at a bin is (numerically) a linear function of the earlier inputs there: its
//! partial coherence and FRF are NaN at that bin, it takes no part in later conditioning
//! (`L = 0`, coherent output 0), and the bin is counted in [`MisoWarnings`].

use crate::products::Isa;
pub use crate::soa::DEGENERATE_RELATIVE;
use crate::soa::{Stripe, LANES};
use crate::{SpectralError, SpectralMatrix};
use num_complex::Complex64;
use rayon::prelude::*;

/// Bins conditioned per parallel task.
const BINS_PER_TASK: usize = 128;

/// Counts of bins where a quantity is undefined or was set by a rule rather than computed.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct MisoWarnings {
    /// Per input: bins where it is a linear function of the earlier inputs (partial
    /// coherence and FRF NaN there; left out of later conditioning).
    pub degenerate_input_bins: Vec<usize>,
    /// Bins where the output is, to round-off, a linear function of the inputs: the noise
    /// spectrum is set to 0, the multiple coherence to 1, and the partial coherences of the
    /// inputs after the point where nothing of the output is left are NaN.
    pub noise_free_output_bins: usize,
    /// Bins where the output autospectrum is zero: its coherences are NaN.
    pub zero_output_bins: usize,
    /// Per input: bins where the ordinary coherence is undefined (zero autospectrum).
    pub undefined_ordinary_bins: Vec<usize>,
    /// Coherence values that exceeded 1 by round-off and were set to 1.
    pub rounded_to_one: usize,
    /// Bins where the order-independent partial coherences are NaN because the input matrix
    /// is singular there (a degenerate input or a noise-free output).
    pub singular_bins: usize,
}

impl MisoWarnings {
    /// True when nothing was flagged.
    pub fn is_empty(&self) -> bool {
        self.degenerate_input_bins.iter().all(|&n| n == 0)
            && self.undefined_ordinary_bins.iter().all(|&n| n == 0)
            && self.noise_free_output_bins == 0
            && self.zero_output_bins == 0
            && self.rounded_to_one == 0
            && self.singular_bins == 0
    }
}

/// Everything the ordered conditioning gives, per input and per bin.
///
/// Vectors indexed `[input][bin]` follow the conditioning order given to [`Miso::analyse`].
#[derive(Debug, Clone)]
pub struct Miso {
    /// Bin frequencies, Hz.
    pub frequencies: Vec<f64>,
    /// Channel indices of the inputs in the spectral matrix, in conditioning order.
    pub input_channels: Vec<usize>,
    /// Channel index of the output.
    pub output_channel: usize,
    /// Number of averaged segments.
    pub segments: usize,
    /// Output autospectrum `G_yy`.
    pub output_psd: Vec<f64>,
    /// Ordinary coherence `γ²_iy`.
    pub ordinary: Vec<Vec<f64>>,
    /// Ordered partial coherence `γ²_iy·(i−1)!`.
    pub partial: Vec<Vec<f64>>,
    /// Partial coherence of each input conditioned on all other inputs (inverse route).
    pub partial_all_others: Vec<Vec<f64>>,
    /// Multiple coherence `γ²_y:x`.
    pub multiple: Vec<f64>,
    /// Conditioned input autospectra `G_ii·(i−1)!`.
    pub conditioned_input_psd: Vec<Vec<f64>>,
    /// Output autospectrum conditioned on the inputs before `i`, `G_yy·(i−1)!`.
    pub conditioned_output_psd: Vec<Vec<f64>>,
    /// Conditioned optimum FRFs `L_iy` (output units per input unit).
    pub conditioned_frf: Vec<Vec<Complex64>>,
    /// Coherent output spectra `|L_iy|²·G_ii·(i−1)!`.
    pub coherent_output_psd: Vec<Vec<f64>>,
    /// Noise (residual) spectrum `G_yy·q!`.
    pub noise_psd: Vec<f64>,
    /// What was undefined or set by rule.
    pub warnings: MisoWarnings,
}

/// The arguments every analysis of `matrix` checks first: at least one input, every index in
/// range and none twice among the inputs and the output, and at least `inputs + 1` segments
/// averaged (with fewer, the input matrix is singular at every bin).
pub(crate) fn check_selection(
    matrix: &SpectralMatrix,
    inputs: &[usize],
    output: usize,
) -> Result<(), SpectralError> {
    let q = inputs.len();
    if q == 0 {
        return Err(SpectralError::NoInputs);
    }
    let mut used = vec![false; matrix.channels()];
    for &index in inputs.iter().chain(std::iter::once(&output)) {
        if index >= matrix.channels() {
            return Err(SpectralError::ChannelIndex {
                index,
                channels: matrix.channels(),
            });
        }
        if used[index] {
            return Err(SpectralError::RepeatedChannel(index));
        }
        used[index] = true;
    }
    crate::welch::require_averages(matrix.segments(), q)
}

impl Miso {
    /// Condition the `inputs` (channel indices, in order) and the `output` of `matrix`.
    ///
    /// Fails when an index is out of range or repeated, when there is no input, or when fewer
    /// segments than `inputs + 1` were averaged (the input matrix is then singular at every
    /// bin).
    pub fn analyse(
        matrix: &SpectralMatrix,
        inputs: &[usize],
        output: usize,
    ) -> Result<Miso, SpectralError> {
        check_selection(matrix, inputs, output)?;
        Ok(Miso::analyse_with(matrix, inputs, output, Isa::detect()))
    }

    /// [`Miso::analyse`] of checked arguments with the instruction set `isa`.
    ///
    /// Bins are independent: fixed ranges of them are conditioned in parallel, each straight
    /// into its part of the full-length vectors, in stripes of [`LANES`] bins (the last one
    /// filled up with copies of the range's last bin, whose results are dropped). Each bin's
    /// arithmetic is the same whatever the thread count and the instruction set, and the
    /// counts of the warnings are sums.
    pub(crate) fn analyse_with(
        matrix: &SpectralMatrix,
        inputs: &[usize],
        output: usize,
        isa: Isa,
    ) -> Miso {
        let q = inputs.len();
        let order: Vec<usize> = inputs.iter().copied().chain([output]).collect();
        let mut result = Miso::empty(matrix, inputs, output);
        let warnings = result
            .tasks()
            .into_par_iter()
            .map(|mut task| {
                let mut stripe = Stripe::new(q + 1);
                let bins = task.output_psd.len();
                for start in (0..bins).step_by(LANES) {
                    let used = LANES.min(bins - start);
                    for lane in 0..LANES {
                        let bin = task.first_bin + start + lane.min(used - 1);
                        stripe.load(lane, matrix.matrix(bin), matrix.channels(), &order);
                    }
                    task.condition_stripe(start, used, &mut stripe, isa);
                }
                task.warnings
            })
            .reduce(|| MisoWarnings::none(q), MisoWarnings::add);
        result.warnings = warnings;
        result
    }

    /// [`Miso::analyse_with`] one bin at a time in scalar complex arithmetic: the reference
    /// the stripes are checked against.
    #[cfg(test)]
    pub(crate) fn analyse_per_bin(
        matrix: &SpectralMatrix,
        inputs: &[usize],
        output: usize,
    ) -> Miso {
        let q = inputs.len();
        let order: Vec<usize> = inputs.iter().copied().chain([output]).collect();
        let mut result = Miso::empty(matrix, inputs, output);
        let warnings = result
            .tasks()
            .into_iter()
            .map(|mut task| {
                let mut scratch = BinScratch::new(q + 1);
                for local in 0..task.output_psd.len() {
                    scratch.load(
                        matrix.matrix(task.first_bin + local),
                        matrix.channels(),
                        &order,
                    );
                    task.condition_bin(local, &mut scratch);
                }
                task.warnings
            })
            .fold(MisoWarnings::none(q), MisoWarnings::add);
        result.warnings = warnings;
        result
    }

    /// A result for the bins of `matrix`, to be filled in.
    fn empty(matrix: &SpectralMatrix, inputs: &[usize], output: usize) -> Miso {
        let (q, bins) = (inputs.len(), matrix.bins());
        let per_input = || vec![vec![0.0; bins]; q];
        Miso {
            frequencies: matrix.frequencies().to_vec(),
            input_channels: inputs.to_vec(),
            output_channel: output,
            segments: matrix.segments(),
            output_psd: vec![0.0; bins],
            ordinary: per_input(),
            partial: per_input(),
            partial_all_others: per_input(),
            multiple: vec![0.0; bins],
            conditioned_input_psd: per_input(),
            conditioned_output_psd: per_input(),
            conditioned_frf: vec![vec![Complex64::new(0.0, 0.0); bins]; q],
            coherent_output_psd: per_input(),
            noise_psd: vec![0.0; bins],
            warnings: MisoWarnings::none(q),
        }
    }

    /// The bins in ranges of [`BINS_PER_TASK`], each with its part of every vector.
    fn tasks(&mut self) -> Vec<Task<'_>> {
        /// Per input, the parts of its vector, transposed to per range.
        fn split<T>(columns: &mut [Vec<T>], ranges: usize) -> Vec<Vec<&mut [T]>> {
            let mut parts: Vec<Vec<&mut [T]>> = (0..ranges).map(|_| Vec::new()).collect();
            for column in columns {
                for (part, chunk) in parts.iter_mut().zip(column.chunks_mut(BINS_PER_TASK)) {
                    part.push(chunk);
                }
            }
            parts
        }
        let q = self.inputs();
        let ranges = self.output_psd.len().div_ceil(BINS_PER_TASK);
        let mut ordinary = split(&mut self.ordinary, ranges).into_iter();
        let mut partial = split(&mut self.partial, ranges).into_iter();
        let mut partial_all_others = split(&mut self.partial_all_others, ranges).into_iter();
        let mut conditioned_input_psd = split(&mut self.conditioned_input_psd, ranges).into_iter();
        let mut conditioned_output_psd =
            split(&mut self.conditioned_output_psd, ranges).into_iter();
        let mut conditioned_frf = split(&mut self.conditioned_frf, ranges).into_iter();
        let mut coherent_output_psd = split(&mut self.coherent_output_psd, ranges).into_iter();
        let mut multiple = self.multiple.chunks_mut(BINS_PER_TASK);
        let mut noise_psd = self.noise_psd.chunks_mut(BINS_PER_TASK);
        self.output_psd
            .chunks_mut(BINS_PER_TASK)
            .enumerate()
            // Every vector has the same length, so every iterator has a part for every range.
            .map(|(range, output_psd)| Task {
                first_bin: range * BINS_PER_TASK,
                output_psd,
                ordinary: ordinary.next().unwrap_or_default(),
                partial: partial.next().unwrap_or_default(),
                partial_all_others: partial_all_others.next().unwrap_or_default(),
                multiple: multiple.next().unwrap_or_default(),
                conditioned_input_psd: conditioned_input_psd.next().unwrap_or_default(),
                conditioned_output_psd: conditioned_output_psd.next().unwrap_or_default(),
                conditioned_frf: conditioned_frf.next().unwrap_or_default(),
                coherent_output_psd: coherent_output_psd.next().unwrap_or_default(),
                noise_psd: noise_psd.next().unwrap_or_default(),
                warnings: MisoWarnings::none(q),
            })
            .collect()
    }

    /// Number of inputs `q`.
    pub fn inputs(&self) -> usize {
        self.input_channels.len()
    }
}

/// The bins `first_bin ..` of one parallel task: its part of every vector of the result, and
/// its own counts.
struct Task<'a> {
    first_bin: usize,
    output_psd: &'a mut [f64],
    ordinary: Vec<&'a mut [f64]>,
    partial: Vec<&'a mut [f64]>,
    partial_all_others: Vec<&'a mut [f64]>,
    multiple: &'a mut [f64],
    conditioned_input_psd: Vec<&'a mut [f64]>,
    conditioned_output_psd: Vec<&'a mut [f64]>,
    conditioned_frf: Vec<&'a mut [Complex64]>,
    coherent_output_psd: Vec<&'a mut [f64]>,
    noise_psd: &'a mut [f64],
    warnings: MisoWarnings,
}

impl Task<'_> {
    /// Condition the `used` bins from `start` within the task, loaded into the first `used`
    /// lanes of `s`.
    fn condition_stripe(&mut self, start: usize, used: usize, s: &mut Stripe, isa: Isa) {
        let q = self.ordinary.len();
        s.eliminate(isa);
        let mut singular = [false; LANES];
        for (lane, singular) in singular.iter_mut().enumerate().take(used) {
            let k = start + lane;
            let output_psd = s.original(q, q, lane).re;
            self.output_psd[k] = output_psd;
            for i in 0..q {
                let input_psd = s.original(i, i, lane).re;
                let denominator = input_psd * output_psd;
                self.ordinary[i][k] = if denominator > 0.0 {
                    let value = s.original(i, q, lane).norm_sqr() / denominator;
                    self.warnings.round_coherence(value)
                } else {
                    self.warnings.undefined_ordinary_bins[i] += 1;
                    f64::NAN
                };
            }
            if output_psd <= 0.0 {
                self.warnings.zero_output_bins += 1;
            }
            for r in 0..q {
                let pivot = s.pivot[r][lane];
                let remaining_output = s.remaining_output[r][lane];
                self.conditioned_input_psd[r][k] = pivot;
                self.conditioned_output_psd[r][k] = remaining_output;
                if s.degenerate[r][lane] {
                    self.warnings.degenerate_input_bins[r] += 1;
                    self.partial[r][k] = f64::NAN;
                    self.conditioned_frf[r][k] = Complex64::new(f64::NAN, f64::NAN);
                    self.coherent_output_psd[r][k] = 0.0;
                    *singular = true;
                    continue;
                }
                let cross = s.cross[r][lane];
                self.conditioned_frf[r][k] = cross / pivot;
                self.coherent_output_psd[r][k] = cross.norm_sqr() / pivot;
                if remaining_output <= DEGENERATE_RELATIVE * output_psd {
                    self.partial[r][k] = f64::NAN;
                } else {
                    let value = cross.norm_sqr() / (pivot * remaining_output);
                    self.partial[r][k] = self.warnings.round_coherence(value);
                }
            }
            let noise = s.noise[lane];
            if output_psd <= 0.0 {
                self.noise_psd[k] = 0.0;
                self.multiple[k] = f64::NAN;
                *singular = true;
            } else if noise <= DEGENERATE_RELATIVE * output_psd {
                self.warnings.noise_free_output_bins += 1;
                self.noise_psd[k] = 0.0;
                self.multiple[k] = 1.0;
                *singular = true;
            } else {
                self.noise_psd[k] = noise;
                self.multiple[k] = 1.0 - noise / output_psd;
            }
        }
        let inverted = if singular[..used].iter().all(|&s| s) {
            [false; LANES]
        } else {
            s.invert(isa)
        };
        for lane in 0..used {
            let k = start + lane;
            if singular[lane] || !inverted[lane] {
                self.warnings.singular_bins += 1;
                for i in 0..q {
                    self.partial_all_others[i][k] = f64::NAN;
                }
            } else {
                let g_yy = s.inverse(q, q, lane).re;
                for i in 0..q {
                    let value =
                        s.inverse(i, q, lane).norm_sqr() / (s.inverse(i, i, lane).re * g_yy);
                    self.partial_all_others[i][k] = self.warnings.round_coherence(value);
                }
            }
        }
    }

    /// Condition the bin at `k` within the task, loaded into `s`, one bin at a time.
    #[cfg(test)]
    fn condition_bin(&mut self, k: usize, s: &mut BinScratch) {
        let q = self.ordinary.len();
        let n = q + 1;
        let output_psd = s.original[q * n + q].re;
        self.output_psd[k] = output_psd;
        for i in 0..q {
            let input_psd = s.original[i * n + i].re;
            let denominator = input_psd * output_psd;
            self.ordinary[i][k] = if denominator > 0.0 {
                let value = s.original[i * n + q].norm_sqr() / denominator;
                self.warnings.round_coherence(value)
            } else {
                self.warnings.undefined_ordinary_bins[i] += 1;
                f64::NAN
            };
        }
        if output_psd <= 0.0 {
            self.warnings.zero_output_bins += 1;
        }
        let mut singular = false;
        let a = &mut s.work;
        for r in 0..q {
            let pivot = a[r * n + r].re;
            let remaining_output = a[q * n + q].re;
            self.conditioned_input_psd[r][k] = pivot;
            self.conditioned_output_psd[r][k] = remaining_output;
            if pivot <= DEGENERATE_RELATIVE * s.original[r * n + r].re {
                self.warnings.degenerate_input_bins[r] += 1;
                self.partial[r][k] = f64::NAN;
                self.conditioned_frf[r][k] = Complex64::new(f64::NAN, f64::NAN);
                self.coherent_output_psd[r][k] = 0.0;
                singular = true;
                continue;
            }
            let cross = a[r * n + q];
            self.conditioned_frf[r][k] = cross / pivot;
            self.coherent_output_psd[r][k] = cross.norm_sqr() / pivot;
            if remaining_output <= DEGENERATE_RELATIVE * output_psd {
                self.partial[r][k] = f64::NAN;
            } else {
                let value = cross.norm_sqr() / (pivot * remaining_output);
                self.partial[r][k] = self.warnings.round_coherence(value);
            }
            let inverse_pivot = 1.0 / pivot;
            for j in r + 1..n {
                let l_rj = a[r * n + j] * inverse_pivot;
                for i in r + 1..n {
                    let g_ir = a[i * n + r];
                    a[i * n + j] -= l_rj * g_ir;
                }
            }
        }
        let noise = a[q * n + q].re;
        if output_psd <= 0.0 {
            self.noise_psd[k] = 0.0;
            self.multiple[k] = f64::NAN;
            singular = true;
        } else if noise <= DEGENERATE_RELATIVE * output_psd {
            self.warnings.noise_free_output_bins += 1;
            self.noise_psd[k] = 0.0;
            self.multiple[k] = 1.0;
            singular = true;
        } else {
            self.noise_psd[k] = noise;
            self.multiple[k] = 1.0 - noise / output_psd;
        }
        if singular || !s.invert() {
            self.warnings.singular_bins += 1;
            for i in 0..q {
                self.partial_all_others[i][k] = f64::NAN;
            }
        } else {
            let g = &s.inverse;
            let g_yy = g[q * n + q].re;
            for i in 0..q {
                let value = g[i * n + q].norm_sqr() / (g[i * n + i].re * g_yy);
                self.partial_all_others[i][k] = self.warnings.round_coherence(value);
            }
        }
    }
}

impl MisoWarnings {
    /// No bin flagged, for `q` inputs.
    fn none(q: usize) -> Self {
        MisoWarnings {
            degenerate_input_bins: vec![0; q],
            undefined_ordinary_bins: vec![0; q],
            ..MisoWarnings::default()
        }
    }

    /// The counts of `self` and `other` together.
    fn add(mut self, other: MisoWarnings) -> Self {
        for (a, b) in self
            .degenerate_input_bins
            .iter_mut()
            .zip(other.degenerate_input_bins)
        {
            *a += b;
        }
        for (a, b) in self
            .undefined_ordinary_bins
            .iter_mut()
            .zip(other.undefined_ordinary_bins)
        {
            *a += b;
        }
        self.noise_free_output_bins += other.noise_free_output_bins;
        self.zero_output_bins += other.zero_output_bins;
        self.rounded_to_one += other.rounded_to_one;
        self.singular_bins += other.singular_bins;
        self
    }

    /// A coherence that exceeds 1 only by round-off is set to 1 and counted.
    fn round_coherence(&mut self, value: f64) -> f64 {
        if value > 1.0 {
            self.rounded_to_one += 1;
            1.0
        } else {
            value
        }
    }
}

/// Per-bin buffers, made once per analysis.
#[cfg(test)]
struct BinScratch {
    n: usize,
    original: Vec<Complex64>,
    work: Vec<Complex64>,
    inverse: Vec<Complex64>,
    augmented: Vec<Complex64>,
}

#[cfg(test)]
impl BinScratch {
    fn new(n: usize) -> Self {
        let zero = Complex64::new(0.0, 0.0);
        BinScratch {
            n,
            original: vec![zero; n * n],
            work: vec![zero; n * n],
            inverse: vec![zero; n * n],
            augmented: vec![zero; 2 * n * n],
        }
    }

    /// Copy the sub-matrix of `order` (inputs, then output) out of a `p × p` bin matrix.
    fn load(&mut self, matrix: &[Complex64], p: usize, order: &[usize]) {
        let n = self.n;
        for (a, &i) in order.iter().enumerate() {
            for (b, &j) in order.iter().enumerate() {
                self.original[a * n + b] = matrix[i * p + j];
            }
        }
        self.work.copy_from_slice(&self.original);
    }

    /// Invert the diagonally normalised `original`, `C = D⁻¹·G·D⁻¹` with `D = diag(√G_ii)`,
    /// into `inverse` by Gauss–Jordan elimination with partial pivoting; false when a pivot
    /// is at round-off level. Overwrites `work` (the elimination is done with it by then).
    ///
    /// Channels in physical units differ by many orders of magnitude (metres against
    /// newton-metres); normalising makes the round-off test scale-free, and the partial
    /// coherences `|c_iy|²/(c_ii·c_yy)` of `C⁻¹ = D·G⁻¹·D` equal those of `G⁻¹`.
    fn invert(&mut self) -> bool {
        let n = self.n;
        if (0..n).any(|i| self.original[i * n + i].re <= 0.0) {
            return false;
        }
        for i in 0..n {
            for j in 0..n {
                let norm = (self.original[i * n + i].re * self.original[j * n + j].re).sqrt();
                self.work[i * n + j] = self.original[i * n + j] / norm;
            }
        }
        invert_into(&self.work, n, &mut self.augmented, &mut self.inverse)
    }
}

/// Gauss–Jordan inverse with partial pivoting of the `n × n` row-major `matrix`, using
/// `augmented` (`2n²` values) as work space. Returns false when the matrix is singular to
/// round-off (a pivot below `DEGENERATE_RELATIVE` times the largest diagonal entry).
///
/// Magnitudes are compared squared, `|p|² ≤ DEGENERATE_RELATIVE²·max |a_ii|²`, which picks
/// the same pivots without a `hypot` per candidate (a fifth of the conditioning's time).
#[cfg(test)]
fn invert_into(
    matrix: &[Complex64],
    n: usize,
    augmented: &mut [Complex64],
    inverse: &mut [Complex64],
) -> bool {
    let width = 2 * n;
    let zero = Complex64::new(0.0, 0.0);
    let mut largest_diagonal_squared = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            augmented[i * width + j] = matrix[i * n + j];
            augmented[i * width + n + j] = if i == j {
                Complex64::new(1.0, 0.0)
            } else {
                zero
            };
        }
        largest_diagonal_squared = largest_diagonal_squared.max(matrix[i * n + i].norm_sqr());
    }
    for column in 0..n {
        let (pivot_row, pivot_squared) = (column..n)
            .map(|row| (row, augmented[row * width + column].norm_sqr()))
            .fold(
                (column, -1.0),
                |best, item| if item.1 > best.1 { item } else { best },
            );
        if pivot_squared <= DEGENERATE_RELATIVE * DEGENERATE_RELATIVE * largest_diagonal_squared {
            return false;
        }
        // Columns left of `column` are eliminated and never read again, so every row is
        // updated from `column` on only; the entries that are read get the same arithmetic.
        let (above, rest) = augmented.split_at_mut(column * width);
        let (pivot, below) = rest.split_at_mut(width);
        let pivot = &mut pivot[column..];
        if pivot_row != column {
            let other = (pivot_row - column - 1) * width;
            pivot.swap_with_slice(&mut below[other + column..other + width]);
        }
        let inverse_pivot = pivot[0].inv();
        for value in pivot.iter_mut() {
            *value *= inverse_pivot;
        }
        for row in above
            .chunks_exact_mut(width)
            .chain(below.chunks_exact_mut(width))
        {
            let row = &mut row[column..];
            let factor = row[0];
            if factor == zero {
                continue;
            }
            for (value, &pivot_value) in row.iter_mut().zip(pivot.iter()) {
                *value -= factor * pivot_value;
            }
        }
    }
    for i in 0..n {
        for j in 0..n {
            inverse[i * n + j] = augmented[i * width + n + j];
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::WelchConfig;

    /// `channels` records of `len` samples, each white noise plus `mix` times the previous
    /// record (correlated inputs, the matrix increasingly ill-conditioned with `mix`).
    fn records(channels: usize, len: usize, mix: f64, seed: u64) -> Vec<Vec<f64>> {
        let mut lcg = miso_testkit::Lcg::new(seed);
        let mut out: Vec<Vec<f64>> = Vec::with_capacity(channels);
        for c in 0..channels {
            let mut x = lcg.centred_vec(len);
            if c > 0 {
                for (v, p) in x.iter_mut().zip(&out[c - 1]) {
                    *v += mix * p;
                }
            }
            out.push(x);
        }
        out
    }

    fn spectral_matrix(data: &[Vec<f64>], nperseg: usize) -> SpectralMatrix {
        let channels: Vec<&[f64]> = data.iter().map(Vec::as_slice).collect();
        WelchConfig::new(1.0, nperseg)
            .build()
            .unwrap()
            .spectral_matrix(&channels)
            .unwrap()
    }

    fn same_bits(a: &[f64], b: &[f64], what: &str) {
        assert_eq!(a.len(), b.len(), "{what}");
        for (k, (x, y)) in a.iter().zip(b).enumerate() {
            assert_eq!(x.to_bits(), y.to_bits(), "{what}, bin {k}: {x} against {y}");
        }
    }

    /// Every output of `a` has the bits of the same output of `b`.
    fn assert_identical(a: &Miso, b: &Miso, what: &str) {
        same_bits(&a.output_psd, &b.output_psd, what);
        same_bits(&a.multiple, &b.multiple, what);
        same_bits(&a.noise_psd, &b.noise_psd, what);
        for i in 0..a.inputs() {
            let w = format!("{what}, input {i}");
            same_bits(&a.ordinary[i], &b.ordinary[i], &w);
            same_bits(&a.partial[i], &b.partial[i], &w);
            same_bits(&a.partial_all_others[i], &b.partial_all_others[i], &w);
            same_bits(&a.conditioned_input_psd[i], &b.conditioned_input_psd[i], &w);
            same_bits(
                &a.conditioned_output_psd[i],
                &b.conditioned_output_psd[i],
                &w,
            );
            same_bits(&a.coherent_output_psd[i], &b.coherent_output_psd[i], &w);
            let re = |m: &Miso| {
                m.conditioned_frf[i]
                    .iter()
                    .map(|v| v.re)
                    .collect::<Vec<_>>()
            };
            let im = |m: &Miso| {
                m.conditioned_frf[i]
                    .iter()
                    .map(|v| v.im)
                    .collect::<Vec<_>>()
            };
            same_bits(&re(a), &re(b), &w);
            same_bits(&im(a), &im(b), &w);
        }
        assert_eq!(a.warnings, b.warnings, "{what}");
    }

    /// Stripes of every instruction set against one bin at a time, on `g`.
    fn check(g: &SpectralMatrix, inputs: &[usize], output: usize, what: &str) -> MisoWarnings {
        let reference = Miso::analyse_per_bin(g, inputs, output);
        let isas = Isa::available();
        assert!(isas.contains(&Isa::detect()));
        for isa in isas {
            let stripes = Miso::analyse_with(g, inputs, output, isa);
            assert_identical(&stripes, &reference, &format!("{what}, {isa:?}"));
        }
        reference.warnings
    }

    #[test]
    fn stripes_equal_one_bin_at_a_time_bit_for_bit_at_64_channels() {
        // 257 bins: three tasks, the last one a part stripe of one bin; 70 segments.
        let data = records(64, 256 * 71, 0.9, 3);
        let g = spectral_matrix(&data, 512);
        let inputs: Vec<usize> = (0..63).collect();
        let warnings = check(&g, &inputs, 63, "64 channels");
        assert_eq!(warnings.singular_bins, 0, "{warnings:?}");
        // Another order and output: the matrix is taken apart by `order`.
        let inputs: Vec<usize> = (1..64).rev().collect();
        check(&g, &inputs, 0, "64 channels reversed");
    }

    #[test]
    fn stripes_equal_one_bin_at_a_time_bit_for_bit_for_few_inputs() {
        for (channels, nperseg) in [(2, 16), (3, 64), (5, 128), (17, 64)] {
            let data = records(channels, 40 * nperseg, 0.5, channels as u64);
            let g = spectral_matrix(&data, nperseg);
            let inputs: Vec<usize> = (0..channels - 1).collect();
            check(&g, &inputs, channels - 1, &format!("{channels} channels"));
        }
    }

    #[test]
    fn stripes_equal_one_bin_at_a_time_bit_for_bit_where_bins_are_degenerate() {
        let len = 64 * 40;
        let mut data = records(4, len, 0.3, 17);
        // An input that is a combination of earlier ones, a zero input, a noise-free output
        // and a zero output.
        let combination: Vec<f64> = data[0]
            .iter()
            .zip(&data[1])
            .map(|(a, b)| a - 2.0 * b)
            .collect();
        let noise_free: Vec<f64> = data[0]
            .iter()
            .zip(&data[2])
            .map(|(a, b)| 0.5 * a + b)
            .collect();
        data.push(combination);
        data.push(vec![0.0; len]);
        data.push(noise_free);
        data.push(vec![0.0; len]);
        let g = spectral_matrix(&data, 64);
        let w = check(&g, &[0, 1, 4, 2, 3], 3, "combination input");
        assert!(w.degenerate_input_bins[2] > 0, "{w:?}");
        let w = check(&g, &[0, 5, 1], 2, "zero input");
        assert!(w.undefined_ordinary_bins[1] > 0, "{w:?}");
        let w = check(&g, &[0, 1, 2], 6, "noise-free output");
        assert!(w.noise_free_output_bins > 0, "{w:?}");
        let w = check(&g, &[0, 1, 2], 7, "zero output");
        assert!(w.zero_output_bins > 0, "{w:?}");
    }

    /// Equal bits, or both zero (of either sign).
    fn equal(a: Complex64, b: Complex64) -> bool {
        let same = |x: f64, y: f64| x.to_bits() == y.to_bits() || (x == 0.0 && y == 0.0);
        same(a.re, b.re) && same(a.im, b.im)
    }

    /// The kernels on hand-made Hermitian matrices that take the other branches: exact zero
    /// factors (block-diagonal lanes), row exchanges, a singular lane among regular ones.
    #[test]
    fn kernels_equal_one_bin_at_a_time_on_structured_matrices() {
        let n = 6;
        let mut lcg = miso_testkit::Lcg::new(5);
        let mut lanes: Vec<Vec<Complex64>> = Vec::new();
        for lane in 0..LANES {
            // B·Bᴴ with B random, then per lane a structure.
            let b: Vec<Complex64> = (0..n * n)
                .map(|_| Complex64::new(lcg.centred(), lcg.centred()))
                .collect();
            let mut m = vec![Complex64::new(0.0, 0.0); n * n];
            for i in 0..n {
                for j in 0..n {
                    let mut sum = Complex64::new(0.0, 0.0);
                    for k in 0..n {
                        sum += b[i * n + k] * b[j * n + k].conj();
                    }
                    m[i * n + j] = sum;
                }
            }
            for i in 0..n {
                m[i * n + i].im = 0.0;
                for j in 0..i {
                    m[i * n + j] = m[j * n + i].conj();
                }
            }
            match lane % 4 {
                // Block-diagonal: zero factors in both eliminations.
                1 => {
                    for i in 0..n {
                        for j in 0..n {
                            if (i < 3) != (j < 3) {
                                m[i * n + j] = Complex64::new(0.0, 0.0);
                            }
                        }
                    }
                }
                // Small diagonal: Gauss–Jordan exchanges rows.
                2 => {
                    for i in 0..n {
                        m[i * n + i].re *= 0.2;
                        m[i * n + i].re += 1e-3;
                    }
                    for i in 0..n {
                        for j in 0..n {
                            if i != j {
                                m[i * n + j] *= 0.9 - 0.1 * (i + j) as f64;
                            }
                        }
                    }
                }
                // Two equal rows and columns: singular, an input degenerate.
                3 => {
                    for j in 0..n {
                        m[2 * n + j] = m[n + j];
                    }
                    for i in 0..n {
                        m[i * n + 2] = m[i * n + 1];
                    }
                }
                _ => {}
            }
            lanes.push(m);
        }
        let order: Vec<usize> = (0..n).collect();
        for isa in Isa::available() {
            let mut stripe = Stripe::new(n);
            for (lane, m) in lanes.iter().enumerate() {
                stripe.load(lane, m, n, &order);
            }
            stripe.eliminate(isa);
            let inverted = stripe.invert(isa);
            for (lane, m) in lanes.iter().enumerate() {
                let mut scratch = BinScratch::new(n);
                scratch.load(m, n, &order);
                // The elimination, as `condition_bin` does it.
                let a = &mut scratch.work;
                for r in 0..n - 1 {
                    let pivot = a[r * n + r].re;
                    assert_eq!(pivot.to_bits(), stripe.pivot[r][lane].to_bits());
                    assert!(equal(a[r * n + n - 1], stripe.cross[r][lane]));
                    let degenerate = pivot <= DEGENERATE_RELATIVE * scratch.original[r * n + r].re;
                    assert_eq!(
                        degenerate, stripe.degenerate[r][lane],
                        "{isa:?} lane {lane}"
                    );
                    if degenerate {
                        continue;
                    }
                    let inverse_pivot = 1.0 / pivot;
                    for j in r + 1..n {
                        let l_rj = a[r * n + j] * inverse_pivot;
                        for i in r + 1..n {
                            let g_ir = a[i * n + r];
                            a[i * n + j] -= l_rj * g_ir;
                        }
                    }
                }
                assert_eq!(a[n * n - 1].re.to_bits(), stripe.noise[lane].to_bits());
                let ok = scratch.invert();
                assert_eq!(ok, inverted[lane], "{isa:?} lane {lane}");
                assert_eq!(ok, lane % 4 != 3, "{isa:?} lane {lane}");
                if ok {
                    for i in 0..n {
                        for j in 0..n {
                            let (x, y) = (stripe.inverse(i, j, lane), scratch.inverse[i * n + j]);
                            assert!(equal(x, y), "{isa:?} lane {lane} ({i}, {j}): {x} {y}");
                        }
                    }
                }
            }
        }
    }
}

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
//! factorisation `G = L·D·Lᴴ` of the bin's matrix (`D = diag(G_rr·(r−1)!)`, `L` unit lower
//! triangular). From it:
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
//! `|g_iy|² / (g_ii·g_yy)`; for the last input it equals the ordered partial coherence. It is
//! read off the same factorisation: with `M = L⁻¹` (unit lower triangular),
//! `G⁻¹ = Mᴴ·D⁻¹·M`, so (the output `y` being last)
//!
//! ```text
//! g_ii = Σ_{k ≥ i} |M_ki|² / d_k,   g_iy = conj(M_yi) / d_y,   g_yy = 1 / d_y
//! |g_iy|² / (g_ii·g_yy) = |M_yi|² / (d_y·g_ii)
//! ```
//!
//! The elimination is blocked: [`BLOCK`] columns at a time are eliminated among themselves,
//! then the rest of the matrix gets their rank-[`BLOCK`] update `A₂₂ −= V·D⁻¹·Vᴴ` (lower
//! triangle) by faer's triangular matrix product, and `M` is faer's inverse of a unit lower
//! triangular matrix. Each bin is one sequential computation (no threads inside a bin), so
//! the results are the same bits on one machine whatever the number of threads; across
//! instruction sets and faer versions they agree to round-off. The plain one-bin-at-a-time
//! elimination and a Gauss–Jordan inverse are kept in the tests as the independent reference.
//!
//! Two rules keep round-off from being reported as a result:
//!
//! * **No power.** An input (or the output) whose autospectrum at a bin is at most
//!   [`NO_POWER_RELATIVE`] of its own largest autospectrum over the bins carries nothing but
//!   the transform's round-off there (a tone's far leakage, a band-limited channel's stop
//!   band, a constant line): its coherences are NaN at that bin, it takes no part in the
//!   conditioning there, and the bin is counted in [`MisoWarnings::no_power_bins`] (for the
//!   output, [`MisoWarnings::zero_output_bins`]).
//! * **Linear dependence.** An input whose conditioned autospectrum is at most
//!   [`DEGENERATE_RELATIVE`] of its own autospectrum at the bin, or at most
//!   [`NO_POWER_RELATIVE`] of its peak, is (numerically) a linear function of the earlier
//!   inputs there: its partial coherence and FRF are NaN at that bin, it takes no part in
//!   later conditioning (`L = 0`, coherent output 0), and the bin is counted in
//!   [`MisoWarnings::degenerate_input_bins`].

use faer::linalg::matmul::triangular::{matmul_with_conj, BlockStructure};
use faer::linalg::triangular_inverse::invert_unit_lower_triangular;
use faer::{Accum, Conj, MatMut, MatRef, Par};

use crate::kernels::Kernels;
use crate::{SpectralError, SpectralMatrix};
use num_complex::Complex64;
use rayon::prelude::*;

/// Relative size of a conditioned autospectrum, against the input's own autospectrum at the
/// bin, at or below which it is taken as round-off: cancellation has left less than
/// `10⁻¹⁰` of the value, whose relative error is then above `ε/10⁻¹⁰ ≈ 2·10⁻⁶`.
pub const DEGENERATE_RELATIVE: f64 = 1e-10;

/// Relative size of an autospectrum, against the channel's largest autospectrum over the
/// bins, at or below which the channel is taken to have no power at the bin (200 dB below
/// its peak).
///
/// A transform's round-off is about `ε ≈ 10⁻¹⁶` of the largest amplitude in every bin, so
/// a bin whose power is `10⁻²⁰` of the peak (amplitude `10⁻¹⁰`) is known to about `10⁻⁶`
/// only, the same relative accuracy [`DEGENERATE_RELATIVE`] asks of a conditioned spectrum;
/// below that, coherences computed there are coherences of rounding noise.
///
/// ```
/// use miso_spectral::{Miso, WelchConfig, NO_POWER_RELATIVE};
/// assert_eq!(NO_POWER_RELATIVE, 1e-20);
/// // A noise input, a channel that is zero throughout, and an output made of the first.
/// let mut lcg = miso_testkit::Lcg::new(3);
/// let x: Vec<f64> = (0..4096).map(|_| lcg.centred()).collect();
/// let zero = vec![0.0; 4096];
/// let y: Vec<f64> = x.iter().map(|v| 2.0 * v + 0.1 * lcg.centred()).collect();
/// let g = WelchConfig::new(1.0, 256).build().unwrap().spectral_matrix(&[&x, &zero, &y]).unwrap();
/// let miso = Miso::analyse(&g, &[0, 1], 2).unwrap();
/// // No power in the second input at any bin: NaN there, not "a linear function".
/// assert_eq!(miso.warnings.no_power_bins, vec![0, g.bins()]);
/// assert_eq!(miso.warnings.degenerate_input_bins, vec![0, 0]);
/// assert!(miso.partial[1].iter().all(|v| v.is_nan()));
/// assert!(miso.multiple[10] > 0.99);
/// ```
pub const NO_POWER_RELATIVE: f64 = 1e-20;

/// Bins conditioned per parallel task.
const BINS_PER_TASK: usize = 128;

/// Columns eliminated among themselves before the rest of the matrix gets their update.
const BLOCK: usize = 16;

/// Counts of bins where a quantity is undefined or was set by a rule rather than computed.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct MisoWarnings {
    /// Per input: bins where it is a linear function of the earlier inputs (partial
    /// coherence and FRF NaN there; left out of later conditioning).
    pub degenerate_input_bins: Vec<usize>,
    /// Per input: bins where it has no power, its autospectrum at most
    /// [`NO_POWER_RELATIVE`] of its own peak (all its coherences and its FRF NaN there; left
    /// out of the conditioning there).
    pub no_power_bins: Vec<usize>,
    /// Bins where the output is, to round-off, a linear function of the inputs: the noise
    /// spectrum is set to 0, the multiple coherence to 1, and the partial coherences of the
    /// inputs after the point where nothing of the output is left are NaN.
    pub noise_free_output_bins: usize,
    /// Bins where the output has no power, its autospectrum at most [`NO_POWER_RELATIVE`]
    /// of its own peak (zero, or round-off): its coherences are NaN there.
    pub zero_output_bins: usize,
    /// Per input: bins where the ordinary coherence is undefined (no power in the input or
    /// in the output there).
    pub undefined_ordinary_bins: Vec<usize>,
    /// Coherence values that exceeded 1 by round-off and were set to 1.
    pub rounded_to_one: usize,
    /// Bins where the order-independent partial coherences are NaN because the input matrix
    /// is singular there (an input without power or degenerate, an output without power or
    /// noise-free).
    pub singular_bins: usize,
}

impl MisoWarnings {
    /// True when nothing was flagged.
    pub fn is_empty(&self) -> bool {
        self.degenerate_input_bins.iter().all(|&n| n == 0)
            && self.no_power_bins.iter().all(|&n| n == 0)
            && self.undefined_ordinary_bins.iter().all(|&n| n == 0)
            && self.noise_free_output_bins == 0
            && self.zero_output_bins == 0
            && self.rounded_to_one == 0
            && self.singular_bins == 0
    }
}

/// How much of [`Miso`] an analysis computes ([`Miso::analyse_with`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Extent {
    /// Every field.
    #[default]
    Full,
    /// The decomposition of the output only: `output_psd`, `ordinary`, `partial`,
    /// `multiple`, `coherent_output_psd`, `noise_psd` and the warnings. The order-free
    /// partial coherences (and the inverse behind them), the conditioned autospectra and the
    /// conditioned FRFs are left empty (no vector per input). The values computed are the
    /// same bits as [`Extent::Full`]'s, and so are the warnings but `rounded_to_one`, which
    /// does not count the order-free coherences not computed.
    Decomposition,
}

/// Everything the ordered conditioning gives, per input and per bin.
///
/// Vectors indexed `[input][bin]` follow the conditioning order given to [`Miso::analyse`].
/// An analysis of [`Extent::Decomposition`] leaves the fields marked *full only* empty.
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
    /// Partial coherence of each input conditioned on all other inputs (inverse route); full
    /// only.
    pub partial_all_others: Vec<Vec<f64>>,
    /// Multiple coherence `γ²_y:x`.
    pub multiple: Vec<f64>,
    /// Conditioned input autospectra `G_ii·(i−1)!`; full only.
    pub conditioned_input_psd: Vec<Vec<f64>>,
    /// Output autospectrum conditioned on the inputs before `i`, `G_yy·(i−1)!`; full only.
    pub conditioned_output_psd: Vec<Vec<f64>>,
    /// Conditioned optimum FRFs `L_iy` (output units per input unit); full only.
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
        Miso::analyse_with(matrix, inputs, output, Extent::Full)
    }

    /// [`Miso::analyse`], computing what `extent` asks: [`Extent::Decomposition`] skips the
    /// inverse and the vectors an rpm map does not show, with the same bits in the rest.
    pub fn analyse_with(
        matrix: &SpectralMatrix,
        inputs: &[usize],
        output: usize,
        extent: Extent,
    ) -> Result<Miso, SpectralError> {
        check_selection(matrix, inputs, output)?;
        Ok(Miso::analyse_checked(matrix, inputs, output, extent))
    }

    /// [`Miso::analyse_with`] of checked arguments, by the blocked faer factorisation.
    ///
    /// Bins are independent: fixed ranges of them are conditioned in parallel, each straight
    /// into its part of the full-length vectors. Each bin's arithmetic is the same whatever
    /// the thread count, and the counts of the warnings are sums.
    fn analyse_checked(
        matrix: &SpectralMatrix,
        inputs: &[usize],
        output: usize,
        extent: Extent,
    ) -> Miso {
        let n = inputs.len() + 1;
        let order: Vec<usize> = inputs.iter().copied().chain([output]).collect();
        let floors = no_power_floors(matrix, &order);
        let order_free = extent == Extent::Full;
        let mut result = Miso::empty(matrix, inputs, output, extent);
        let warnings = result
            .tasks()
            .into_par_iter()
            .map(|mut task| {
                let mut bin = BinResult::new(n);
                let mut factor = Factor::new(n);
                for local in 0..task.output_psd.len() {
                    let m = matrix.matrix(task.first_bin + local);
                    bin.load(m, matrix.channels(), &order);
                    factor.load(m, matrix.channels(), &order);
                    factor.condition(&mut bin, &floors, order_free);
                    task.fill(local, &bin, &floors);
                }
                task.warnings
            })
            .reduce(|| MisoWarnings::none(n - 1), MisoWarnings::add);
        result.warnings = warnings;
        result
    }

    /// [`Miso::analyse`] one bin at a time by the plain elimination and a Gauss–Jordan
    /// inverse, in scalar complex arithmetic: the reference the factorisation is checked
    /// against.
    #[cfg(test)]
    pub(crate) fn analyse_per_bin(
        matrix: &SpectralMatrix,
        inputs: &[usize],
        output: usize,
    ) -> Miso {
        let n = inputs.len() + 1;
        let order: Vec<usize> = inputs.iter().copied().chain([output]).collect();
        let floors = no_power_floors(matrix, &order);
        let mut result = Miso::empty(matrix, inputs, output, Extent::Full);
        let warnings = result
            .tasks()
            .into_iter()
            .map(|mut task| {
                let mut bin = BinResult::new(n);
                let mut scratch = BinScratch::new(n);
                for local in 0..task.output_psd.len() {
                    let m = matrix.matrix(task.first_bin + local);
                    bin.load(m, matrix.channels(), &order);
                    scratch.load(m, matrix.channels(), &order);
                    scratch.condition(&mut bin, &floors);
                    task.fill(local, &bin, &floors);
                }
                task.warnings
            })
            .fold(MisoWarnings::none(n - 1), MisoWarnings::add);
        result.warnings = warnings;
        result
    }

    /// A result for the bins of `matrix`, to be filled in (the vectors `extent` leaves out
    /// empty).
    fn empty(matrix: &SpectralMatrix, inputs: &[usize], output: usize, extent: Extent) -> Miso {
        let (q, bins) = (inputs.len(), matrix.bins());
        let per_input = || vec![vec![0.0; bins]; q];
        // The vectors of a full analysis only: empty in a decomposition.
        fn full_only<T>(extent: Extent, make: impl FnOnce() -> Vec<T>) -> Vec<T> {
            match extent {
                Extent::Full => make(),
                Extent::Decomposition => Vec::new(),
            }
        }
        Miso {
            frequencies: matrix.frequencies().to_vec(),
            input_channels: inputs.to_vec(),
            output_channel: output,
            segments: matrix.segments(),
            output_psd: vec![0.0; bins],
            ordinary: per_input(),
            partial: per_input(),
            partial_all_others: full_only(extent, per_input),
            multiple: vec![0.0; bins],
            conditioned_input_psd: full_only(extent, per_input),
            conditioned_output_psd: full_only(extent, per_input),
            conditioned_frf: full_only(extent, || vec![vec![Complex64::new(0.0, 0.0); bins]; q]),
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
    /// Write the results of the bin at `k` within the task, conditioned into `bin`, and count
    /// what the rules set.
    fn fill(&mut self, k: usize, bin: &BinResult, floors: &[f64]) {
        let q = self.ordinary.len();
        let output_psd = bin.diagonal[q];
        self.output_psd[k] = output_psd;
        let quiet_output = output_psd <= floors[q];
        if quiet_output {
            self.warnings.zero_output_bins += 1;
        }
        for i in 0..q {
            let no_power = bin.role[i] == Role::NoPower;
            if no_power {
                self.warnings.no_power_bins[i] += 1;
            }
            let denominator = bin.diagonal[i] * output_psd;
            self.ordinary[i][k] = if !no_power && !quiet_output && denominator > 0.0 {
                let value = bin.output_cross[i].norm_sqr() / denominator;
                self.warnings.round_coherence(value)
            } else {
                self.warnings.undefined_ordinary_bins[i] += 1;
                f64::NAN
            };
        }
        // The vectors of a full analysis only are empty in a decomposition.
        fn put<T>(parts: &mut [&mut [T]], r: usize, k: usize, value: T) {
            if let Some(part) = parts.get_mut(r) {
                part[k] = value;
            }
        }
        for r in 0..q {
            let pivot = bin.pivot[r];
            let remaining_output = bin.remaining_output[r];
            put(&mut self.conditioned_input_psd, r, k, pivot);
            put(&mut self.conditioned_output_psd, r, k, remaining_output);
            if bin.role[r] != Role::Used {
                if bin.role[r] == Role::Dependent {
                    self.warnings.degenerate_input_bins[r] += 1;
                }
                self.partial[r][k] = f64::NAN;
                let undefined = Complex64::new(f64::NAN, f64::NAN);
                put(&mut self.conditioned_frf, r, k, undefined);
                self.coherent_output_psd[r][k] = 0.0;
                continue;
            }
            let cross = bin.cross[r];
            put(&mut self.conditioned_frf, r, k, cross / pivot);
            self.coherent_output_psd[r][k] = cross.norm_sqr() / pivot;
            if quiet_output || output_at_round_off(remaining_output, output_psd, floors[q]) {
                self.partial[r][k] = f64::NAN;
            } else {
                let value = cross.norm_sqr() / (pivot * remaining_output);
                self.partial[r][k] = self.warnings.round_coherence(value);
            }
        }
        let noise = bin.noise;
        if quiet_output {
            self.noise_psd[k] = 0.0;
            self.multiple[k] = f64::NAN;
        } else if output_at_round_off(noise, output_psd, floors[q]) {
            self.warnings.noise_free_output_bins += 1;
            self.noise_psd[k] = 0.0;
            self.multiple[k] = 1.0;
        } else {
            self.noise_psd[k] = noise;
            self.multiple[k] = 1.0 - noise / output_psd;
        }
        if bin.inverted {
            for (i, &value) in bin.all_others.iter().enumerate() {
                if let Some(part) = self.partial_all_others.get_mut(i) {
                    part[k] = self.warnings.round_coherence(value);
                }
            }
        } else {
            self.warnings.singular_bins += 1;
            for part in &mut self.partial_all_others {
                part[k] = f64::NAN;
            }
        }
    }
}

/// `NO_POWER_RELATIVE` times each channel of `order`'s largest autospectrum over the bins.
fn no_power_floors(matrix: &SpectralMatrix, order: &[usize]) -> Vec<f64> {
    let p = matrix.channels();
    // One pass over the bins, every channel's diagonal read from each bin's matrix.
    let mut peaks = vec![0.0_f64; order.len()];
    for k in 0..matrix.bins() {
        let m = matrix.matrix(k);
        for (peak, &c) in peaks.iter_mut().zip(order) {
            *peak = peak.max(m[c * p + c].re);
        }
    }
    peaks
        .into_iter()
        .map(|peak| NO_POWER_RELATIVE * peak)
        .collect()
}

/// What an input is at a bin, decided when it is reached in the elimination.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    /// Conditioned on and used as a pivot.
    Used,
    /// No power: its autospectrum `diagonal` at most its `floor`.
    NoPower,
    /// A linear function of the earlier inputs: its conditioned autospectrum `pivot` at most
    /// [`DEGENERATE_RELATIVE`] of `diagonal` or at most `floor`.
    Dependent,
}

impl Role {
    fn of(pivot: f64, diagonal: f64, floor: f64) -> Role {
        if diagonal <= floor {
            Role::NoPower
        } else if pivot <= DEGENERATE_RELATIVE * diagonal || pivot <= floor {
            Role::Dependent
        } else {
            Role::Used
        }
    }
}

/// Whether a conditioned output spectrum `value` is round-off: at most
/// [`DEGENERATE_RELATIVE`] of the output's autospectrum at the bin or at most its `floor`.
fn output_at_round_off(value: f64, output_psd: f64, floor: f64) -> bool {
    value <= DEGENERATE_RELATIVE * output_psd || value <= floor
}

/// What the conditioning of one bin gives, whichever route computed it.
struct BinResult {
    /// Autospectra `G_ii` of the inputs, then the output's.
    diagonal: Vec<f64>,
    /// Cross-spectra `G_iy` of the inputs with the output.
    output_cross: Vec<Complex64>,
    /// Conditioned input autospectra `G_rr·(r−1)!`.
    pivot: Vec<f64>,
    /// Conditioned cross-spectra `G_ry·(r−1)!`.
    cross: Vec<Complex64>,
    /// Conditioned output autospectra `G_yy·(r−1)!`.
    remaining_output: Vec<f64>,
    /// Per input, how it took part.
    role: Vec<Role>,
    /// `G_yy·q!`.
    noise: f64,
    /// Whether the matrix is regular, all inputs and the output used as pivots.
    inverted: bool,
    /// When `inverted`: `|g_iy|² / (g_ii·g_yy)` per input.
    all_others: Vec<f64>,
}

impl BinResult {
    fn new(n: usize) -> Self {
        let zero = Complex64::new(0.0, 0.0);
        BinResult {
            diagonal: vec![0.0; n],
            output_cross: vec![zero; n - 1],
            pivot: vec![0.0; n - 1],
            cross: vec![zero; n - 1],
            remaining_output: vec![0.0; n - 1],
            role: vec![Role::Used; n - 1],
            noise: 0.0,
            inverted: false,
            all_others: vec![0.0; n - 1],
        }
    }

    /// The unconditioned values of the sub-matrix of `order` of a `p × p` bin matrix.
    fn load(&mut self, matrix: &[Complex64], p: usize, order: &[usize]) {
        let y = order[order.len() - 1];
        for (a, &i) in order.iter().enumerate() {
            self.diagonal[a] = matrix[i * p + i].re;
        }
        for (cross, &i) in self.output_cross.iter_mut().zip(order) {
            *cross = matrix[i * p + y];
        }
    }

    /// Whether the output ends as a pivot of a regular matrix: it has power and is not a
    /// linear function of the inputs.
    fn output_regular(&self, floors: &[f64]) -> bool {
        let q = self.pivot.len();
        let output_psd = self.diagonal[q];
        output_psd > floors[q] && !output_at_round_off(self.noise, output_psd, floors[q])
    }
}

/// The buffers of the blocked `LDLᴴ` factorisation of one bin, column-major `n × n`.
struct Factor {
    n: usize,
    /// The bin's matrix (lower triangle), eliminated in place.
    a: Vec<Complex64>,
    /// The strict lower triangle of `L` (`L_ir = A_ir·(r−1)! / d_r`).
    l: Vec<Complex64>,
    /// The strict lower triangle of `M = L⁻¹`.
    m: Vec<Complex64>,
    /// `V·D⁻¹` of the block being eliminated, `n × BLOCK`.
    w: Vec<Complex64>,
    /// `1 / d_k`.
    inverse_pivot: Vec<f64>,
    /// The inner loop of the elimination within a block, on this CPU's path.
    kernels: Kernels,
}

impl Factor {
    fn new(n: usize) -> Self {
        let zero = Complex64::new(0.0, 0.0);
        Factor {
            n,
            a: vec![zero; n * n],
            l: vec![zero; n * n],
            m: vec![zero; n * n],
            w: vec![zero; n * BLOCK],
            inverse_pivot: vec![0.0; n],
            kernels: Kernels::detect(),
        }
    }

    /// Copy the lower triangle of the sub-matrix of `order` (inputs, then output) out of a
    /// `p × p` row-major bin matrix: `A(a, b) = G_{order[a], order[b]}`, read as
    /// `conj(G_{order[b], order[a]})` (the matrix is Hermitian, its two triangles conjugate
    /// to the bit), so that a column of `A` comes from a row of the matrix.
    fn load(&mut self, matrix: &[Complex64], p: usize, order: &[usize]) {
        let n = self.n;
        for (b, &j) in order.iter().enumerate() {
            let row = &matrix[j * p..(j + 1) * p];
            let column = &mut self.a[b * n..(b + 1) * n];
            column[b] = row[j];
            for (a, &i) in order.iter().enumerate().skip(b + 1) {
                column[a] = row[i].conj();
            }
        }
    }

    /// Eliminate the inputs in order (blocked, the [`Role`] of each decided when it is
    /// reached) into `bin`, then, with `order_free` and when every pivot is used, the
    /// order-free partial coherences from `M = L⁻¹`.
    fn condition(&mut self, bin: &mut BinResult, floors: &[f64], order_free: bool) {
        let n = self.n;
        let q = n - 1;
        let zero = Complex64::new(0.0, 0.0);
        let mut remaining = bin.diagonal[q];
        let mut singular = false;
        for r0 in (0..n).step_by(BLOCK) {
            let r1 = (r0 + BLOCK).min(n);
            for r in r0..r1.min(q) {
                let pivot = self.a[r + r * n].re;
                let cross = self.a[q + r * n].conj();
                bin.pivot[r] = pivot;
                bin.cross[r] = cross;
                bin.remaining_output[r] = remaining;
                let role = Role::of(pivot, bin.diagonal[r], floors[r]);
                bin.role[r] = role;
                let w = &mut self.w[(r - r0) * n..(r - r0 + 1) * n];
                if role != Role::Used {
                    singular = true;
                    w.fill(zero);
                    continue;
                }
                let inverse_pivot = 1.0 / pivot;
                self.inverse_pivot[r] = inverse_pivot;
                remaining -= cross.norm_sqr() * inverse_pivot;
                // Rows r + 1 .. n of column r.
                let below = r * n + r + 1..(r + 1) * n;
                for ((l, w), &a) in self.l[below.clone()]
                    .iter_mut()
                    .zip(&mut w[r + 1..])
                    .zip(&self.a[below])
                {
                    *l = a * inverse_pivot;
                    *w = *l;
                }
                // The block's own columns: A_ij −= A_ir·conj(L_jr), i ≥ j > r.
                let (left, right) = self.a.split_at_mut((r + 1) * n);
                let column = &left[r * n..];
                for j in r + 1..r1 {
                    let factor = self.l[j + r * n].conj();
                    let target = &mut right[(j - r - 1) * n..(j - r) * n];
                    self.kernels
                        .sub_scaled(&mut target[j..], &column[j..], factor);
                }
            }
            if r1 < n {
                // The rest: A₂₂ −= V·Wᴴ (lower triangle), V = A[r1.., r0..r1], W = V·D⁻¹.
                let (width, rows) = (r1 - r0, n - r1);
                let (left, right) =
                    MatMut::from_column_major_slice_mut(&mut self.a, n, n).split_at_col_mut(r1);
                let v = left.as_ref().submatrix(r1, r0, rows, width);
                let w = MatRef::from_column_major_slice(&self.w, n, BLOCK)
                    .submatrix(r1, 0, rows, width);
                matmul_with_conj(
                    right.submatrix_mut(r1, 0, rows, rows),
                    BlockStructure::TriangularLower,
                    Accum::Add,
                    v,
                    BlockStructure::Rectangular,
                    Conj::No,
                    w.transpose(),
                    BlockStructure::Rectangular,
                    Conj::Yes,
                    Complex64::new(-1.0, 0.0),
                    Par::Seq,
                );
            }
        }
        bin.noise = remaining;
        bin.inverted = !singular && bin.output_regular(floors);
        if !bin.inverted || !order_free {
            return;
        }
        self.inverse_pivot[q] = 1.0 / remaining;
        if n <= BLOCK {
            self.invert_one_block();
        } else {
            invert_unit_lower_triangular(
                MatMut::from_column_major_slice_mut(&mut self.m, n, n),
                MatRef::from_column_major_slice(&self.l, n, n),
                Par::Seq,
            );
        }
        for i in 0..q {
            let mut g_ii = self.inverse_pivot[i];
            for k in i + 1..n {
                g_ii += self.m[k + i * n].norm_sqr() * self.inverse_pivot[k];
            }
            bin.all_others[i] = self.m[q + i * n].norm_sqr() * self.inverse_pivot[q] / g_ii;
        }
    }

    /// The strict lower triangle of `M = L⁻¹` of a matrix of one block of columns, by
    /// forward substitution, column by column: `M_ij = −Σ_{j ≤ k < i} L_ik·M_kj`
    /// (`M_jj = 1`). At these sizes a library call costs more than the arithmetic.
    fn invert_one_block(&mut self) {
        let n = self.n;
        for j in 0..n {
            for i in j + 1..n {
                let mut sum = self.l[i + j * n];
                for k in j + 1..i {
                    sum += self.l[i + k * n] * self.m[k + j * n];
                }
                self.m[i + j * n] = -sum;
            }
        }
    }
}

impl MisoWarnings {
    /// No bin flagged, for `q` inputs.
    fn none(q: usize) -> Self {
        MisoWarnings {
            degenerate_input_bins: vec![0; q],
            no_power_bins: vec![0; q],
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
        for (a, b) in self.no_power_bins.iter_mut().zip(other.no_power_bins) {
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

    /// The plain elimination of the bin, one pivot at a time over the full matrix, the
    /// [`Role`] of each input decided when it is reached; then, when every pivot is used,
    /// the order-free partial coherences from the Gauss–Jordan inverse.
    fn condition(&mut self, bin: &mut BinResult, floors: &[f64]) {
        let n = self.n;
        let q = n - 1;
        let mut singular = false;
        let a = &mut self.work;
        for r in 0..q {
            let pivot = a[r * n + r].re;
            bin.pivot[r] = pivot;
            bin.cross[r] = a[r * n + q];
            bin.remaining_output[r] = a[q * n + q].re;
            let role = Role::of(pivot, bin.diagonal[r], floors[r]);
            bin.role[r] = role;
            if role != Role::Used {
                singular = true;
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
        bin.noise = a[q * n + q].re;
        bin.inverted = !singular && bin.output_regular(floors) && self.invert();
        if bin.inverted {
            let g = &self.inverse;
            let g_yy = g[q * n + q].re;
            for i in 0..q {
                bin.all_others[i] = g[i * n + q].norm_sqr() / (g[i * n + i].re * g_yy);
            }
        }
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

    /// `|a − b| ≤ 1e-12·scale`, or both NaN.
    fn close(a: f64, b: f64, scale: f64, what: &str) {
        assert!(
            (a.is_nan() && b.is_nan()) || (a - b).abs() <= 1e-12 * scale,
            "{what}: {a} against {b} (scale {scale})"
        );
    }

    /// Every output of `a` (the factorisation) equals that of `b` (the reference) to
    /// round-off relative to the bin's diagonal: spectra against the autospectra they are
    /// parts of, coherences (whose diagonal is 1) absolutely; the same NaNs and counts.
    fn assert_close(g: &SpectralMatrix, a: &Miso, b: &Miso, what: &str) {
        let p = g.channels();
        let auto = |k: usize, c: usize| g.matrix(k)[c * p + c].re;
        let y = a.output_channel;
        for k in 0..g.bins() {
            let w = format!("{what}, bin {k}");
            let g_yy = auto(k, y);
            assert_eq!(a.output_psd[k].to_bits(), b.output_psd[k].to_bits(), "{w}");
            close(a.multiple[k], b.multiple[k], 1.0, &w);
            close(a.noise_psd[k], b.noise_psd[k], g_yy, &w);
            for (i, &c) in a.input_channels.iter().enumerate() {
                let w = format!("{w}, input {i}");
                let g_ii = auto(k, c);
                close(a.ordinary[i][k], b.ordinary[i][k], 1.0, &w);
                close(a.partial[i][k], b.partial[i][k], 1.0, &w);
                close(
                    a.partial_all_others[i][k],
                    b.partial_all_others[i][k],
                    1.0,
                    &w,
                );
                close(
                    a.conditioned_input_psd[i][k],
                    b.conditioned_input_psd[i][k],
                    g_ii,
                    &w,
                );
                close(
                    a.conditioned_output_psd[i][k],
                    b.conditioned_output_psd[i][k],
                    g_yy,
                    &w,
                );
                close(
                    a.coherent_output_psd[i][k],
                    b.coherent_output_psd[i][k],
                    g_yy,
                    &w,
                );
                // The conditioned cross-spectrum L·G_ii·(i−1)! against √(G_ii·G_yy).
                let pivot = b.conditioned_input_psd[i][k];
                let (x, z) = (a.conditioned_frf[i][k], b.conditioned_frf[i][k]);
                let scale = (g_ii * g_yy).sqrt();
                close(x.re * pivot, z.re * pivot, scale, &w);
                close(x.im * pivot, z.im * pivot, scale, &w);
            }
        }
        // A coherence that is 1 to round-off may exceed 1 by one route and not by the
        // other: the counts of those rounded may differ by at most the number of such values.
        let near_one = |m: &Miso| -> usize {
            let vectors = m
                .ordinary
                .iter()
                .chain(&m.partial)
                .chain(&m.partial_all_others);
            vectors
                .flatten()
                .filter(|v| (**v - 1.0).abs() <= 1e-10)
                .count()
        };
        let (ra, rb) = (a.warnings.rounded_to_one, b.warnings.rounded_to_one);
        assert!(ra.abs_diff(rb) <= near_one(a).max(near_one(b)), "{what}");
        let same_rounding = MisoWarnings {
            rounded_to_one: rb,
            ..a.warnings.clone()
        };
        assert_eq!(same_rounding, b.warnings, "{what}");
    }

    /// The factorisation against one bin at a time, on `g`.
    fn check(g: &SpectralMatrix, inputs: &[usize], output: usize, what: &str) -> MisoWarnings {
        let reference = Miso::analyse_per_bin(g, inputs, output);
        let factored = Miso::analyse_checked(g, inputs, output, Extent::Full);
        assert_close(g, &factored, &reference, what);
        assert_decomposition_is_part_of(&factored, g, inputs, output, what);
        reference.warnings
    }

    /// The decomposition of `g` has `full`'s bits in the fields it computes and leaves the
    /// others empty.
    fn assert_decomposition_is_part_of(
        full: &Miso,
        g: &SpectralMatrix,
        inputs: &[usize],
        output: usize,
        what: &str,
    ) {
        let part = Miso::analyse_checked(g, inputs, output, Extent::Decomposition);
        let bits = |v: &[Vec<f64>]| -> Vec<Vec<u64>> {
            v.iter()
                .map(|c| c.iter().map(|x| x.to_bits()).collect())
                .collect()
        };
        let one = |v: &[f64]| bits(&[v.to_vec()]);
        assert_eq!(one(&part.output_psd), one(&full.output_psd), "{what}");
        assert_eq!(one(&part.multiple), one(&full.multiple), "{what}");
        assert_eq!(one(&part.noise_psd), one(&full.noise_psd), "{what}");
        assert_eq!(bits(&part.ordinary), bits(&full.ordinary), "{what}");
        assert_eq!(bits(&part.partial), bits(&full.partial), "{what}");
        assert_eq!(
            bits(&part.coherent_output_psd),
            bits(&full.coherent_output_psd),
            "{what}"
        );
        // The order-free coherences rounded to 1 are not counted when not computed.
        let rounded = full.warnings.rounded_to_one;
        assert!(part.warnings.rounded_to_one <= rounded, "{what}");
        let counted = MisoWarnings {
            rounded_to_one: rounded,
            ..part.warnings.clone()
        };
        assert_eq!(counted, full.warnings, "{what}");
        assert!(part.partial_all_others.is_empty(), "{what}");
        assert!(part.conditioned_input_psd.is_empty(), "{what}");
        assert!(part.conditioned_output_psd.is_empty(), "{what}");
        assert!(part.conditioned_frf.is_empty(), "{what}");
    }

    #[test]
    fn the_factorisation_equals_the_plain_elimination_to_round_off_at_64_channels() {
        // 257 bins: three tasks, the last one of one bin; 70 segments; five blocks of
        // columns, the last a part block.
        let data = records(64, 256 * 71, 0.9, 3);
        let g = spectral_matrix(&data, 512);
        let inputs: Vec<usize> = (0..63).collect();
        let warnings = check(&g, &inputs, 63, "64 channels");
        assert!(warnings.is_empty(), "{warnings:?}");
        // Another order and output: the matrix is taken apart by `order`.
        let inputs: Vec<usize> = (1..64).rev().collect();
        check(&g, &inputs, 0, "64 channels reversed");
    }

    #[test]
    fn the_factorisation_equals_the_plain_elimination_to_round_off_for_few_inputs() {
        // Below, at and just above one block of columns.
        for (channels, nperseg) in [(2, 16), (3, 64), (5, 128), (16, 64), (17, 64), (18, 64)] {
            let data = records(channels, 40 * nperseg, 0.5, channels as u64);
            let g = spectral_matrix(&data, nperseg);
            let inputs: Vec<usize> = (0..channels - 1).collect();
            check(&g, &inputs, channels - 1, &format!("{channels} channels"));
        }
    }

    #[test]
    fn the_factorisation_equals_the_plain_elimination_where_bins_are_degenerate() {
        let len = 64 * 40;
        let mut data = records(20, len, 0.3, 17);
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
        data.push(combination); // 20
        data.push(vec![0.0; len]); // 21
        data.push(noise_free); // 22
        data.push(vec![0.0; len]); // 23
        let g = spectral_matrix(&data, 64);
        let w = check(&g, &[0, 1, 20, 2, 3], 3, "combination input");
        assert!(w.degenerate_input_bins[2] > 0, "{w:?}");
        // The combination after a block of columns: eliminated by the blocks' update.
        let mut late: Vec<usize> = (4..19).chain([0, 1, 20]).collect();
        late.insert(0, 2);
        let w = check(&g, &late, 19, "combination input after a block");
        assert_eq!(w.degenerate_input_bins[18], g.bins(), "{w:?}");
        let w = check(&g, &[0, 21, 1], 2, "zero input");
        assert_eq!(w.no_power_bins, vec![0, g.bins(), 0], "{w:?}");
        assert_eq!(w.degenerate_input_bins, vec![0, 0, 0], "{w:?}");
        let w = check(&g, &[0, 1, 2], 22, "noise-free output");
        assert!(w.noise_free_output_bins > 0, "{w:?}");
        let w = check(&g, &[0, 1, 2], 23, "zero output");
        assert_eq!(w.zero_output_bins, g.bins(), "{w:?}");
    }

    /// Both routes on hand-made Hermitian matrices that take the other branches: exact zero
    /// factors (block-diagonal), a small diagonal (Gauss–Jordan exchanges rows), a singular
    /// matrix (an input degenerate), sizes around a block of columns.
    #[test]
    fn both_routes_agree_on_structured_matrices() {
        let mut lcg = miso_testkit::Lcg::new(5);
        for n in [2, 6, 16, 17, 33] {
            for structure in 0..4 {
                // B·Bᴴ with B random, then a structure.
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
                let half = n / 2;
                match structure {
                    1 => {
                        for i in 0..n {
                            for j in 0..n {
                                if (i < half) != (j < half) {
                                    m[i * n + j] = Complex64::new(0.0, 0.0);
                                }
                            }
                        }
                    }
                    2 => {
                        for i in 0..n {
                            m[i * n + i].re = 0.2 * m[i * n + i].re + 1e-3;
                        }
                    }
                    3 if n > 2 => {
                        for j in 0..n {
                            m[half * n + j] = m[(half - 1) * n + j];
                        }
                        for i in 0..n {
                            m[i * n + half] = m[i * n + half - 1];
                        }
                    }
                    _ => {}
                }
                let order: Vec<usize> = (0..n).collect();
                let floors = vec![0.0; n];
                let (mut a, mut b) = (BinResult::new(n), BinResult::new(n));
                a.load(&m, n, &order);
                b.load(&m, n, &order);
                let mut factor = Factor::new(n);
                factor.load(&m, n, &order);
                factor.condition(&mut a, &floors, true);
                let mut scratch = BinScratch::new(n);
                scratch.load(&m, n, &order);
                scratch.condition(&mut b, &floors);
                let what = format!("n = {n}, structure {structure}");
                assert_eq!(a.role, b.role, "{what}");
                assert_eq!(a.inverted, b.inverted, "{what}");
                // A small diagonal may leave the matrix indefinite (a negative pivot).
                if structure != 2 {
                    assert_eq!(a.inverted, structure != 3 || n == 2, "{what}");
                }
                let y = a.diagonal[n - 1];
                for r in 0..n - 1 {
                    let d = a.diagonal[r];
                    close(a.pivot[r], b.pivot[r], d, &what);
                    close(a.remaining_output[r], b.remaining_output[r], y, &what);
                    let scale = (d * y).sqrt();
                    close(a.cross[r].re, b.cross[r].re, scale, &what);
                    close(a.cross[r].im, b.cross[r].im, scale, &what);
                    if a.inverted {
                        close(a.all_others[r], b.all_others[r], 1.0, &what);
                    }
                }
                close(a.noise, b.noise, y, &what);
            }
        }
    }
}

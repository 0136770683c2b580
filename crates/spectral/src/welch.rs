//! Welch's averaged, modified periodogram for many channels at once.
//!
//! For channels `x_1 … x_p` and segments `s = 0 … n_s − 1` of `nperseg` samples starting every
//! `nperseg − noverlap` samples, each segment is detrended, multiplied by the window `w` and
//! zero-padded to `nfft`; with `X_i,s(f)` its real FFT the estimate is
//!
//! ```text
//! G_ij(f) = c(f) · 1/n_s · Σ_s conj(X_i,s(f)) · X_j,s(f)
//! c(f)    = k(f) / (fs · Σ w²)      density scaling  (units²/Hz)
//! c(f)    = k(f) / (Σ w)²           spectrum scaling (units²)
//! k(f)    = 1 at DC and at Nyquist (even nfft), 2 elsewhere (one-sided)
//! ```
//!
//! which is `scipy.signal.csd(x_i, x_j)` and Bendat & Piersol's one-sided `G_ij`
//! (Random Data, 4th ed., eq. 11.101 with 11.102). Segments that do not fill `nperseg` are
//! dropped, as scipy does. One real FFT per channel per segment serves all `p²` entries.

use crate::products;
use crate::{SpectralError, Symmetry, Window};
use num_complex::Complex64;
use rayon::prelude::*;
use realfft::{RealFftPlanner, RealToComplex};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

mod state;
pub use state::{WelchState, SAMPLE_RATE_TOLERANCE, STATE_FORMAT_VERSION, STATE_MAGIC};

/// The largest FFT length, and so the largest `nperseg` and `nfft`, a plan accepts: `2^30`.
///
/// Beyond it the window alone is 8 GB and the block buffers of an accumulator hundreds of GB;
/// the limit turns such a request into [`SpectralError::FftTooLong`] before anything is
/// allocated.
pub const MAX_FFT_LEN: usize = 1 << 30;

/// Per-segment trend removal before windowing (scipy's `detrend` argument).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Detrend {
    /// Use the samples as they are.
    None,
    /// Subtract the segment mean.
    #[default]
    Constant,
    /// Subtract the least-squares straight line through the segment.
    Linear,
}

/// Units of the estimate (scipy's `scaling` argument).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scaling {
    /// Power spectral density, units²/Hz: `1/(fs·Σw²)`.
    #[default]
    Density,
    /// Power spectrum, units²: `1/(Σw)²`.
    Spectrum,
}

/// Unvalidated parameters of a Welch estimate; [`WelchConfig::build`] checks them once.
///
/// ```
/// use miso_spectral::{Detrend, Window, WelchConfig};
/// let welch = WelchConfig::new(1000.0, 256)
///     .window(Window::Hann)
///     .overlap_fraction(0.5)
///     .detrend(Detrend::Constant)
///     .build()
///     .unwrap();
/// assert_eq!(welch.noverlap(), 128);
/// assert_eq!(welch.bins(), 129);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct WelchConfig {
    fs: f64,
    nperseg: usize,
    overlap: Overlap,
    nfft: Option<usize>,
    window: Window,
    symmetry: Symmetry,
    detrend: Detrend,
    scaling: Scaling,
    non_finite: NonFinite,
}

/// What an accumulator does with a sample that is not finite (NaN, ±∞).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum NonFinite {
    /// Refuse it: [`SpectralError::NonFinite`] with its channel and sample.
    #[default]
    Error,
    /// Leave out every segment that holds it. The record is cut there: the segments wholly
    /// before it are summed, the samples up to the next segment start of the record's grid
    /// (`s·step`) are dropped, and the segments from there on stay on the same grid, so
    /// that exactly the segments touching a non-finite sample are missing
    /// ([`WelchAccumulator::dropped_segments`] counts them). `n_s` (and so `n_d`) is the
    /// count of the segments summed.
    DropSegments,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Overlap {
    Half,
    Samples(usize),
    Fraction(f64),
}

/// Conditioning on `inputs` inputs needs `inputs + 1` averaged segments at least: with fewer,
/// the averaged input matrix of rank `segments` is singular. `segments < inputs + 1` is
/// [`SpectralError::TooFewAverages`].
pub fn require_averages(segments: usize, inputs: usize) -> Result<(), SpectralError> {
    if segments < inputs + 1 {
        return Err(SpectralError::TooFewAverages {
            inputs,
            needed: inputs + 1,
            got: segments,
        });
    }
    Ok(())
}

impl WelchConfig {
    /// Sampling frequency `fs` in Hz and segment length `nperseg`; periodic Hann window,
    /// `noverlap = nperseg / 2`, `nfft = nperseg`, constant detrend, density scaling.
    pub fn new(fs: f64, nperseg: usize) -> Self {
        WelchConfig {
            fs,
            nperseg,
            overlap: Overlap::Half,
            nfft: None,
            window: Window::Hann,
            symmetry: Symmetry::Periodic,
            detrend: Detrend::Constant,
            scaling: Scaling::Density,
            non_finite: NonFinite::Error,
        }
    }

    /// What the accumulator does with a non-finite sample [default: refuse it].
    pub fn non_finite(mut self, policy: NonFinite) -> Self {
        self.non_finite = policy;
        self
    }

    /// Overlap of consecutive segments in samples.
    pub fn noverlap(mut self, noverlap: usize) -> Self {
        self.overlap = Overlap::Samples(noverlap);
        self
    }

    /// Overlap as a fraction of `nperseg`: `noverlap = floor(fraction · nperseg)`.
    pub fn overlap_fraction(mut self, fraction: f64) -> Self {
        self.overlap = Overlap::Fraction(fraction);
        self
    }

    /// FFT length (`≥ nperseg`; the segment is zero-padded).
    pub fn nfft(mut self, nfft: usize) -> Self {
        self.nfft = Some(nfft);
        self
    }

    /// Window shape.
    pub fn window(mut self, window: Window) -> Self {
        self.window = window;
        self
    }

    /// Periodic (default) or symmetric window sampling.
    pub fn symmetry(mut self, symmetry: Symmetry) -> Self {
        self.symmetry = symmetry;
        self
    }

    /// Per-segment detrending.
    pub fn detrend(mut self, detrend: Detrend) -> Self {
        self.detrend = detrend;
        self
    }

    /// Density or spectrum scaling.
    pub fn scaling(mut self, scaling: Scaling) -> Self {
        self.scaling = scaling;
        self
    }

    /// Sampling frequency `fs` in Hz, in place of the one given to [`WelchConfig::new`].
    pub fn sample_rate(mut self, fs: f64) -> Self {
        self.fs = fs;
        self
    }

    /// Validate the parameters and make the plan: window, scale factor and FFT plan.
    ///
    /// `nperseg` and `nfft` above [`MAX_FFT_LEN`] are [`SpectralError::FftTooLong`]. Before
    /// the window and FFT are made, the bytes of the plan and of a one-channel accumulator
    /// are counted and asked of the allocator (see [`Welch::accumulator`]): a plan that could
    /// not serve a single channel is [`SpectralError::OutOfMemory`] before it allocates.
    pub fn build(self) -> Result<Welch, SpectralError> {
        if !(self.fs.is_finite() && self.fs > 0.0) {
            return Err(SpectralError::SampleRate(self.fs));
        }
        if self.nperseg == 0 {
            return Err(SpectralError::ZeroSegmentLength);
        }
        let noverlap = match self.overlap {
            Overlap::Half => self.nperseg / 2,
            Overlap::Samples(samples) => samples,
            Overlap::Fraction(fraction) => {
                if !(0.0..1.0).contains(&fraction) {
                    return Err(SpectralError::OverlapFraction(fraction));
                }
                (fraction * self.nperseg as f64).floor() as usize
            }
        };
        if noverlap >= self.nperseg {
            return Err(SpectralError::OverlapTooLarge {
                noverlap,
                nperseg: self.nperseg,
            });
        }
        let nfft = self.nfft.unwrap_or(self.nperseg);
        for (what, length) in [("nperseg", self.nperseg), ("nfft", nfft)] {
            if length > MAX_FFT_LEN {
                return Err(SpectralError::FftTooLong { what, length });
            }
        }
        if nfft < self.nperseg {
            return Err(SpectralError::FftTooShort {
                nfft,
                nperseg: self.nperseg,
            });
        }
        // A plan that could not serve even a one-channel estimate is refused before its window
        // and FFT are made (see `Footprint`).
        let footprint = Footprint::new(self.nperseg, noverlap, nfft, self.detrend);
        let least = footprint
            .plan()?
            .checked_add(footprint.accumulator(1, 1)?)
            .ok_or_else(|| overflow("Welch plan", "plan and accumulator bytes"))?;
        reserve_probe("Welch plan with a one-channel accumulator", least)?;
        let window = self.window.samples(self.nperseg, self.symmetry)?;
        let scale = scale_for(self.scaling, self.fs, &window);
        if !scale.is_finite() {
            return Err(SpectralError::WindowParameter {
                window: "window",
                reason: format!(
                    "{} of {} samples has zero {}; no {:?} scaling is possible",
                    self.window,
                    self.nperseg,
                    if self.scaling == Scaling::Density {
                        "energy"
                    } else {
                        "sum"
                    },
                    self.scaling
                ),
            });
        }
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(nfft);
        Ok(Welch {
            settings: Arc::new(WelchSettings {
                fs: self.fs,
                nperseg: self.nperseg,
                noverlap,
                nfft,
                window_kind: self.window,
                symmetry: self.symmetry,
                detrend: self.detrend,
                scaling: self.scaling,
                window,
                scale,
            }),
            fft,
            non_finite: self.non_finite,
        })
    }
}

/// The validated parameters of a Welch estimate, kept with its result.
#[derive(Debug, Clone, PartialEq)]
pub struct WelchSettings {
    /// Sampling frequency, Hz.
    pub fs: f64,
    /// Segment length, samples.
    pub nperseg: usize,
    /// Overlap of consecutive segments, samples.
    pub noverlap: usize,
    /// FFT length, samples.
    pub nfft: usize,
    /// Window shape.
    pub window_kind: Window,
    /// Window sampling.
    pub symmetry: Symmetry,
    /// Per-segment detrending.
    pub detrend: Detrend,
    /// Density or spectrum.
    pub scaling: Scaling,
    /// The window's `nperseg` samples.
    pub window: Vec<f64>,
    /// `1/(fs·Σw²)` or `1/(Σw)²` (before one-sided doubling).
    pub scale: f64,
}

impl WelchSettings {
    /// Hop between segment starts, `nperseg − noverlap`.
    pub fn step(&self) -> usize {
        self.nperseg - self.noverlap
    }

    /// Number of one-sided bins, `nfft/2 + 1`.
    pub fn bins(&self) -> usize {
        self.nfft / 2 + 1
    }

    /// Segments that fit in `samples`: `⌊(n − noverlap)/step⌋`, or 0 when `n < nperseg`.
    pub fn segments_in(&self, samples: usize) -> usize {
        if samples < self.nperseg {
            0
        } else {
            (samples - self.noverlap) / self.step()
        }
    }

    /// The record-length rule: `samples` give at least one segment, and the `inputs + 1`
    /// averages that conditioning on `inputs` inputs needs (`inputs = 0`: spectra only).
    /// Returns the segments, [`segments_in`](Self::segments_in).
    ///
    /// Fewer samples than `nperseg` are [`SpectralError::NotEnoughSamples`]; fewer segments
    /// than `inputs + 1` are [`SpectralError::TooFewAverages`] (see [`require_averages`]).
    ///
    /// ```
    /// use miso_spectral::{SpectralError, WelchConfig};
    /// let welch = WelchConfig::new(100.0, 64).build().unwrap();
    /// // 256 samples, half overlap: (256 - 32) / 32 = 7 segments.
    /// assert_eq!(welch.settings().check_length(256, 4).unwrap(), 7);
    /// assert!(matches!(
    ///     welch.settings().check_length(256, 7),
    ///     Err(SpectralError::TooFewAverages { needed: 8, got: 7, .. })
    /// ));
    /// assert!(matches!(
    ///     welch.settings().check_length(63, 0),
    ///     Err(SpectralError::NotEnoughSamples { needed: 64, got: 63 })
    /// ));
    /// ```
    pub fn check_length(&self, samples: usize, inputs: usize) -> Result<usize, SpectralError> {
        if samples < self.nperseg {
            return Err(SpectralError::NotEnoughSamples {
                needed: self.nperseg,
                got: samples,
            });
        }
        let segments = self.segments_in(samples);
        require_averages(segments, inputs)?;
        Ok(segments)
    }

    /// Bin frequencies `k·fs/nfft`, Hz.
    pub fn frequencies(&self) -> Vec<f64> {
        (0..self.bins())
            .map(|k| k as f64 * self.fs / self.nfft as f64)
            .collect()
    }

    /// One-sided scale of bin `k`: DC and (for even `nfft`) Nyquist are not doubled.
    fn bin_scale(&self, k: usize) -> f64 {
        let nyquist = self.nfft.is_multiple_of(2) && k == self.nfft / 2;
        if k == 0 || nyquist {
            self.scale
        } else {
            2.0 * self.scale
        }
    }
}

/// A validated Welch plan: settings, window, scale factor and the real FFT plan, made once.
///
/// Cloning is cheap (shared plan). Each estimate gets its own [`WelchAccumulator`] holding the
/// scratch buffers, so one plan serves many threads.
#[derive(Clone)]
pub struct Welch {
    settings: Arc<WelchSettings>,
    fft: Arc<dyn RealToComplex<f64>>,
    non_finite: NonFinite,
}

impl std::fmt::Debug for Welch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Welch")
            .field("settings", &self.settings)
            .finish()
    }
}

impl Welch {
    /// The validated settings.
    pub fn settings(&self) -> &WelchSettings {
        &self.settings
    }

    /// Overlap in samples.
    pub fn noverlap(&self) -> usize {
        self.settings.noverlap
    }

    /// Number of one-sided frequency bins.
    pub fn bins(&self) -> usize {
        self.settings.bins()
    }

    /// A streaming accumulator for `channels` channels.
    ///
    /// The bytes it will need (totals, the panel, one segment transform per thread of the
    /// current pool, the samples a stream holds back, the matrices of `finish`) are counted
    /// from the parameters first, in checked arithmetic, and asked of the allocator as one
    /// block before anything is made: a count that overflows is
    /// [`SpectralError::SizeOverflow`], a size the system refuses
    /// [`SpectralError::OutOfMemory`] with its bytes.
    pub fn accumulator(&self, channels: usize) -> Result<WelchAccumulator, SpectralError> {
        if channels == 0 {
            return Err(SpectralError::NoChannels);
        }
        let settings = &self.settings;
        let bytes =
            Footprint::of(settings).accumulator(channels, rayon::current_num_threads().max(1))?;
        reserve_probe("Welch accumulator", bytes)?;
        WelchAccumulator::new(self.clone(), channels)
    }

    /// The cross-spectral matrix of equal-length channels, in one call.
    ///
    /// ```
    /// use miso_spectral::WelchConfig;
    /// let x: Vec<f64> = (0..1024).map(|n| (0.3 * n as f64).sin()).collect();
    /// let y: Vec<f64> = x.iter().map(|v| 2.0 * v).collect();
    /// let welch = WelchConfig::new(1.0, 128).build().unwrap();
    /// let g = welch.spectral_matrix(&[&x, &y]).unwrap();
    /// assert_eq!(g.segments(), 15);
    /// let coherence = g.coherence(0, 1);
    /// assert!(coherence[20] > 0.999_999);
    /// ```
    pub fn spectral_matrix(&self, channels: &[&[f64]]) -> Result<SpectralMatrix, SpectralError> {
        let first = channels.first().ok_or(SpectralError::NoChannels)?;
        for (channel, data) in channels.iter().enumerate() {
            if data.len() != first.len() {
                return Err(SpectralError::ChannelLength {
                    channel,
                    expected: first.len(),
                    got: data.len(),
                });
            }
        }
        // Finiteness is checked segment by segment as the transforms read the samples (one
        // pass over the record instead of two); only when something is off are the channels
        // searched, in order, for the first bad sample to report.
        let segments = self.settings.segments_in(first.len());
        let covered = match segments {
            0 => 0,
            _ => (segments - 1) * self.settings.step() + self.settings.nperseg,
        };
        let mut accumulator = self.accumulator(channels.len())?;
        let clean = accumulator.run_segments(channels, segments, true)?
            && channels.iter().all(|data| all_finite(&data[covered..]));
        if !clean {
            for (channel, data) in channels.iter().enumerate() {
                check_finite(channel, 0, data)?;
            }
        }
        accumulator.samples = first.len();
        accumulator.record_samples = first.len();
        accumulator.finish()
    }
}

/// `n` zeros for a buffer that is read before it is written (the sums: `+=`).
///
/// `vec!` of zeros takes fresh pages that the kernel maps to its shared zero page until they
/// are written; a buffer read before it is written then takes a second fault per page, which
/// replaces the mapping and interrupts the other cores to flush their TLBs. On a VM those
/// interrupts cost more than the first transforms on both threads. Writing the zeros first
/// (on all threads, and hidden from the optimiser, which would otherwise drop the writes as
/// redundant) maps each page once. Buffers whose first use is a write (the spectra, the
/// matrices) need none of this.
fn written_zeros(what: &'static str, n: usize) -> Result<Vec<Complex64>, SpectralError> {
    let mut values: Vec<Complex64> = try_zeroed(what, n)?;
    values
        .par_chunks_mut(1 << 15)
        .for_each(|chunk| chunk.fill(std::hint::black_box(Complex64::new(0.0, 0.0))));
    Ok(values)
}

/// `n` complex zeros for a buffer whose first use is a write (the spectra, the matrices).
///
/// `vec!` of complex zeros writes every value on the calling thread (a memset of megabytes,
/// and every page fault, there); zeroed memory from the allocator is fresh zero pages, which
/// the first writes, on whichever thread makes them, then map.
fn fresh_zeros(what: &'static str, n: usize) -> Result<Vec<Complex64>, SpectralError> {
    try_zeroed(what, n)
}

/// `n` zeroed values from the allocator, or [`SpectralError::OutOfMemory`] with the bytes.
fn try_zeroed<T: bytemuck::Zeroable>(
    what: &'static str,
    n: usize,
) -> Result<Vec<T>, SpectralError> {
    let bytes = n
        .checked_mul(std::mem::size_of::<T>())
        .ok_or_else(|| overflow(what, &format!("{n} values")))?;
    bytemuck::try_zeroed_vec(n).map_err(|()| SpectralError::OutOfMemory { what, bytes })
}

/// Room for `additional` more values in `values`, or [`SpectralError::OutOfMemory`].
fn try_grow<T>(
    what: &'static str,
    values: &mut Vec<T>,
    additional: usize,
) -> Result<(), SpectralError> {
    values
        .try_reserve(additional)
        .map_err(|_| SpectralError::OutOfMemory {
            what,
            bytes: values
                .len()
                .saturating_add(additional)
                .saturating_mul(std::mem::size_of::<T>()),
        })
}

fn overflow(what: &'static str, detail: &str) -> SpectralError {
    SpectralError::SizeOverflow {
        what,
        detail: detail.to_string(),
    }
}

/// Ask the allocator for `bytes` as one block and give it back at once, untouched.
///
/// A size the system cannot provide (more than its memory and swap, under Linux's default
/// overcommit policy) is then refused up front, with its byte count, instead of failing
/// part-way through, or aborting, when the buffers are made. Untouched pages cost nothing, so
/// a size that is granted costs only the two calls. It is a check, not a reservation: the
/// buffers themselves are allocated fallibly too.
fn reserve_probe(what: &'static str, bytes: usize) -> Result<(), SpectralError> {
    let mut probe: Vec<u8> = Vec::new();
    probe
        .try_reserve_exact(bytes)
        .map_err(|_| SpectralError::OutOfMemory { what, bytes })
}

/// The bytes a plan and its accumulators need, from the parameters alone, in checked
/// arithmetic (an overflow is [`SpectralError::SizeOverflow`]).
///
/// Plan: the window (`8·nperseg`) and the FFT plan (twiddles, counted as `16·nfft`). Per
/// thread: a segment transform (frame `8·nfft`, FFT scratch counted as `16·nfft`, and for
/// linear detrending `8·nperseg`) and the spectra of a group of segments
/// (`GROUP · bins · 16`). Per accumulator of `p` channels: the totals `bins · p² · 16`
/// (which `finish` turns into the matrices in place), the panel `k · p · bins · 16` (`k`
/// from [`panel_segments`]), the samples a stream holds back, `p · (2·k·step + nperseg) · 8`,
/// and the frequencies, `bins · 8`.
#[derive(Debug, Clone, Copy)]
struct Footprint {
    nperseg: usize,
    step: usize,
    nfft: usize,
    linear: bool,
}

impl Footprint {
    fn new(nperseg: usize, noverlap: usize, nfft: usize, detrend: Detrend) -> Self {
        Footprint {
            nperseg,
            step: nperseg - noverlap,
            nfft,
            linear: detrend == Detrend::Linear,
        }
    }

    fn of(settings: &WelchSettings) -> Self {
        Footprint::new(
            settings.nperseg,
            settings.noverlap,
            settings.nfft,
            settings.detrend,
        )
    }

    /// Window and FFT plan.
    fn plan(&self) -> Result<usize, SpectralError> {
        product_sum("Welch plan", &[&[self.nperseg, 8], &[self.nfft, 16]])
    }

    /// One segment transform.
    fn transform(&self) -> Result<usize, SpectralError> {
        let detrender = if self.linear { self.nperseg } else { 0 };
        product_sum(
            "segment transform",
            &[&[self.nfft, 8], &[self.nfft, 16], &[detrender, 8]],
        )
    }

    /// An accumulator of `channels` channels run on `threads` threads.
    fn accumulator(&self, channels: usize, threads: usize) -> Result<usize, SpectralError> {
        let what = "Welch accumulator";
        let bins = self.nfft / 2 + 1;
        let k = panel_segments(channels);
        let held = k
            .checked_mul(2 * self.step)
            .and_then(|t| t.checked_add(self.nperseg))
            .ok_or_else(|| overflow(what, &format!("{k} segments per panel")))?;
        let per_thread = self
            .transform()?
            .checked_add(product_sum(what, &[&[GROUP, bins, 16]])?)
            .ok_or_else(|| overflow(what, "group spectra"))?;
        let transforms = threads
            .checked_mul(per_thread)
            .ok_or_else(|| overflow(what, &format!("{threads} threads")))?;
        let terms = product_sum(
            what,
            &[
                &[bins, channels, channels, 16],
                &[k, channels, bins, 16],
                &[channels, held, 8],
                &[bins, 8],
            ],
        )?;
        terms
            .checked_add(transforms)
            .ok_or_else(|| overflow(what, "total bytes"))
    }
}

/// `Σ_terms Π_factors`, or [`SpectralError::SizeOverflow`].
fn product_sum(what: &'static str, terms: &[&[usize]]) -> Result<usize, SpectralError> {
    terms.iter().try_fold(0usize, |total, factors| {
        factors
            .iter()
            .try_fold(1usize, |product, &factor| product.checked_mul(factor))
            .and_then(|bytes| total.checked_add(bytes))
            .ok_or_else(|| overflow(what, &format!("{factors:?}")))
    })
}

/// Whether every value is finite: branch-free over blocks, so that it vectorises.
fn all_finite(data: &[f64]) -> bool {
    data.chunks(64)
        .all(|block| block.iter().fold(true, |ok, v| ok & v.is_finite()))
}

fn check_finite(channel: usize, offset: usize, data: &[f64]) -> Result<(), SpectralError> {
    // The position only once something is off.
    if all_finite(data) {
        return Ok(());
    }
    let i = data
        .iter()
        .position(|v| !v.is_finite())
        .expect("a non-finite value was seen");
    Err(SpectralError::NonFinite {
        channel,
        sample: offset + i,
        value: data[i],
    })
}

/// `Σ (x − offset)·c` in eight interleaved partial sums, combined pairwise (`c = 1` when
/// `c` is `None`).
///
/// A single running sum is a chain of dependent additions (one per 4 cycles), which cost as
/// much as the FFT; eight lanes vectorise and are, if anything, more accurate. The order is
/// fixed, so every path sums a segment alike.
fn lane_sum(x: &[f64], offset: f64, c: Option<&[f64]>) -> f64 {
    let mut lanes = [0.0f64; 8];
    match c {
        None => {
            let mut blocks = x.chunks_exact(8);
            for block in &mut blocks {
                for (lane, v) in lanes.iter_mut().zip(block) {
                    *lane += v - offset;
                }
            }
            for (lane, v) in lanes.iter_mut().zip(blocks.remainder()) {
                *lane += v - offset;
            }
        }
        Some(c) => {
            let mut xs = x.chunks_exact(8);
            let mut cs = c.chunks_exact(8);
            for (xb, cb) in (&mut xs).zip(&mut cs) {
                for ((lane, v), w) in lanes.iter_mut().zip(xb).zip(cb) {
                    *lane += (v - offset) * w;
                }
            }
            for ((lane, v), w) in lanes.iter_mut().zip(xs.remainder()).zip(cs.remainder()) {
                *lane += (v - offset) * w;
            }
        }
    }
    ((lanes[0] + lanes[4]) + (lanes[2] + lanes[6]))
        + ((lanes[1] + lanes[5]) + (lanes[3] + lanes[7]))
}

/// `1/(fs·Σw²)` or `1/(Σw)²`: the one place the scale factor is computed, so that a plan
/// built for `fs` and an accumulator re-labelled to `fs` scale bit for bit alike.
fn scale_for(scaling: Scaling, fs: f64, window: &[f64]) -> f64 {
    match scaling {
        Scaling::Density => {
            let window_square_sum: f64 = window.iter().map(|w| w * w).sum();
            1.0 / (fs * window_square_sum)
        }
        Scaling::Spectrum => {
            let window_sum: f64 = window.iter().sum();
            1.0 / (window_sum * window_sum)
        }
    }
}

/// Samples per channel an accumulator reserves for its stream before any arrive (8 MB); a
/// stream that holds back more grows its buffers with the data.
const PENDING_ROOM: usize = 1 << 20;

/// The fewest segments per panel (see [`panel_segments`]).
const PANEL_MIN: usize = 32;

/// Segments per panel of an accumulator of `channels` channels: `k = max(32, ⌊p/4⌋)`.
///
/// The sums are formed panel by panel: the spectra of `k` consecutive segments of a record
/// (the panel; the last one of a record may hold fewer) are multiplied into the totals as one
/// rank-`k` update per bin (see [`products`]). With `k = p/4` the panel (`k·p` spectra) is a
/// quarter of the totals (`p²` per bin); at least 32 segments per pass keep the pass over the
/// totals, which is memory-bound, rare against the arithmetic. The panels are fixed by the
/// segment index within the record and the channel count alone, so the result is bit for bit
/// the same whatever the number of threads or the chunking of a stream.
///
/// ```
/// assert_eq!(miso_spectral::panel_segments(5), 32);
/// assert_eq!(miso_spectral::panel_segments(256), 64);
/// ```
pub fn panel_segments(channels: usize) -> usize {
    (channels / 4).max(PANEL_MIN)
}

/// Segments per transform job: one job transforms `GROUP` consecutive segments of one
/// channel and writes them into the panel, whose bin-major rows then take whole cache lines.
const GROUP: usize = 8;

/// A raw view of the panel for the transform jobs, which write disjoint entries of it.
#[derive(Clone, Copy)]
struct PanelPtr(*mut Complex64);

impl PanelPtr {
    /// The pointer (a method, so that closures capture the whole `PanelPtr`).
    fn get(self) -> *mut Complex64 {
        self.0
    }
}

// SAFETY: the pointer is only used by the transform jobs of one panel, each writing entries
// no other job writes (see `run_segments`), while the panel is borrowed mutably.
unsafe impl Send for PanelPtr {}
// SAFETY: as for `Send`.
unsafe impl Sync for PanelPtr {}

/// A thread's segment transform and the spectra of one group of segments.
struct Slot {
    transform: SegmentTransform,
    group: Vec<Complex64>,
}

/// Precomputed tables for linear detrending (empty for the other detrends, which need none).
struct Detrender {
    /// Centred sample index `n − (N−1)/2`.
    centred_index: Vec<f64>,
    /// `1/Σ(n − (N−1)/2)²` (0 for a one-sample segment).
    inverse_index_energy: f64,
}

impl Detrender {
    fn new(n: usize, detrend: Detrend) -> Result<Self, SpectralError> {
        if detrend != Detrend::Linear {
            return Ok(Detrender {
                centred_index: Vec::new(),
                inverse_index_energy: 0.0,
            });
        }
        let centre = (n as f64 - 1.0) / 2.0;
        let mut centred_index = Vec::new();
        try_grow("linear detrend table", &mut centred_index, n)?;
        centred_index.extend((0..n).map(|i| i as f64 - centre));
        let index_energy: f64 = centred_index.iter().map(|c| c * c).sum();
        Ok(Detrender {
            centred_index,
            inverse_index_energy: if index_energy > 0.0 {
                1.0 / index_energy
            } else {
                0.0
            },
        })
    }

    /// Detrend and window `samples` into the first `samples.len()` entries of `frame`.
    fn window_into(&self, settings: &WelchSettings, samples: &[f64], frame: &mut [f64]) {
        let n = samples.len();
        match settings.detrend {
            Detrend::None => {
                for ((f, &x), &w) in frame.iter_mut().zip(samples).zip(&settings.window) {
                    *f = x * w;
                }
            }
            Detrend::Constant => {
                let mean = lane_sum(samples, 0.0, None) / n as f64;
                for ((f, &x), &w) in frame.iter_mut().zip(samples).zip(&settings.window) {
                    *f = (x - mean) * w;
                }
            }
            Detrend::Linear => {
                let mean = lane_sum(samples, 0.0, None) / n as f64;
                let slope =
                    lane_sum(samples, mean, Some(&self.centred_index)) * self.inverse_index_energy;
                for (((f, &x), &w), &c) in frame
                    .iter_mut()
                    .zip(samples)
                    .zip(&settings.window)
                    .zip(&self.centred_index)
                {
                    *f = (x - mean - slope * c) * w;
                }
            }
        }
    }
}

/// The per-segment stage of a Welch plan: detrend, window, zero-pad to `nfft`, real FFT.
///
/// [`WelchAccumulator`] uses one per block in flight; it is public for callers who want the
/// spectra of single segments themselves (and for measuring the stage against the raw FFT).
///
/// ```
/// use miso_spectral::{Complex64, WelchConfig};
/// let welch = WelchConfig::new(1.0, 64).build().unwrap();
/// let mut transform = welch.segment_transform();
/// let segment: Vec<f64> = (0..64).map(|n| (0.5 * n as f64).cos()).collect();
/// let mut spectrum = vec![Complex64::new(0.0, 0.0); welch.bins()];
/// transform.transform(&segment, &mut spectrum).unwrap();
/// assert!(spectrum[5].norm() > spectrum[20].norm());
/// ```
pub struct SegmentTransform {
    plan: Welch,
    detrender: Detrender,
    frame: Vec<f64>,
    fft_scratch: Vec<Complex64>,
}

impl std::fmt::Debug for SegmentTransform {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SegmentTransform")
            .field("plan", &self.plan)
            .finish()
    }
}

impl Welch {
    /// The per-segment stage of this plan, with its own buffers.
    ///
    /// # Panics
    ///
    /// When the buffers (`nfft` values and the FFT's scratch) cannot be allocated; see
    /// [`try_segment_transform`](Self::try_segment_transform).
    pub fn segment_transform(&self) -> SegmentTransform {
        self.try_segment_transform()
            .unwrap_or_else(|error| panic!("{error}"))
    }

    /// [`segment_transform`](Self::segment_transform), with allocation failure as
    /// [`SpectralError::OutOfMemory`].
    pub fn try_segment_transform(&self) -> Result<SegmentTransform, SpectralError> {
        Ok(SegmentTransform {
            plan: self.clone(),
            detrender: Detrender::new(self.settings.nperseg, self.settings.detrend)?,
            frame: try_zeroed("FFT frame", self.fft.len())?,
            fft_scratch: try_zeroed("FFT scratch", self.fft.get_scratch_len())?,
        })
    }
}

impl SegmentTransform {
    /// The one-sided spectrum (`bins` values, unscaled) of one segment of `nperseg` samples.
    pub fn transform(
        &mut self,
        segment: &[f64],
        spectrum: &mut [Complex64],
    ) -> Result<(), SpectralError> {
        let settings = &self.plan.settings;
        for (expected, got) in [
            (settings.nperseg, segment.len()),
            (settings.bins(), spectrum.len()),
        ] {
            if expected != got {
                return Err(SpectralError::ChannelLength {
                    channel: 0,
                    expected,
                    got,
                });
            }
        }
        self.run(segment, spectrum);
        Ok(())
    }

    fn run(&mut self, segment: &[f64], spectrum: &mut [Complex64]) {
        let settings = &self.plan.settings;
        let n = settings.nperseg;
        self.detrender
            .window_into(settings, segment, &mut self.frame);
        self.frame[n..].fill(0.0);
        self.plan
            .fft
            .process_with_scratch(&mut self.frame, spectrum, &mut self.fft_scratch)
            .expect("buffers are made by the plan itself");
    }
}

/// Accumulates the cross-spectral matrix from chunks of samples of any size.
///
/// Feeding the record in chunks gives bit for bit the result of
/// [`Welch::spectral_matrix`] on the whole record, whatever the chunk sizes and whatever the
/// number of threads. Memory is `O(channels × nperseg)` plus the `bins × channels²` sums,
/// whatever the record's length.
///
/// Segments are transformed and multiplied in fixed panels of `k = max(32, ⌊p/4⌋)`
/// consecutive segments of a record, on the [rayon] thread pool (its size, e.g.
/// `RAYON_NUM_THREADS`, sets the parallelism, not the result): the transforms of a panel are
/// shared out by channel and group of segments, its products by bins. A stream therefore
/// holds back up to a panel's worth of samples before it transforms them.
///
/// [`state`](Self::state) saves the accumulator at any point ([`WelchState`]) and
/// [`from_state`](Self::from_state) restores it, bit for bit; [`merge`](Self::merge) adds
/// the estimate of another record (the segment-weighted mean of the two).
///
/// Sizes come from the parameters: [`Welch::accumulator`] refuses, as
/// [`SpectralError::SizeOverflow`] or [`SpectralError::OutOfMemory`], an accumulator whose
/// buffers could not be had, and the buffers only segments need (transforms, block spectra)
/// are made when the first segment is complete, so a record shorter than `nperseg` never
/// allocates them.
pub struct WelchAccumulator {
    plan: Welch,
    channels: usize,
    /// Samples not yet consumed, per channel.
    pending: Vec<Vec<f64>>,
    /// One segment transform per thread, made on first use.
    transforms: Vec<Mutex<Slot>>,
    /// The spectra of one panel, bin-major: per bin the `k × p` column-major matrix of the
    /// panel's segments (see [`products`]). Made by [`fresh_zeros`] when the first segment is
    /// complete.
    panel: Vec<Complex64>,
    /// Per bin, the lower triangle of the `p × p` column-major sums `Σ conj(X_i)·X_j` (see
    /// [`products`]): of every record merged in, then of the open one.
    sums: Vec<Complex64>,
    /// Segments summed, over all records.
    segments: usize,
    /// Samples per channel received, over all records.
    samples: usize,
    /// Segments summed of the open record (the one `push_*` adds to); the panels are
    /// numbered from its start.
    record_segments: usize,
    /// Samples per channel received of the open record.
    record_samples: usize,
    /// Samples still to drop before the next record starts (after a non-finite sample).
    discard: usize,
    /// Segments left out because they touch a non-finite sample.
    dropped_segments: usize,
    /// The first non-finite sample dropped: channel, 0-based sample of the stream, value.
    first_dropped: Option<(usize, usize, f64)>,
}

impl WelchAccumulator {
    /// An empty accumulator; `Footprint::accumulator` has checked that the sizes fit.
    fn new(plan: Welch, channels: usize) -> Result<Self, SpectralError> {
        let settings = plan.settings.clone();
        // Room for what a stream holds back at most (see `drain_segments`) with a chunk of
        // the same again: the buffers then do not grow by copying themselves as it starts.
        // Up to `PENDING_ROOM` samples per channel; beyond that they grow with the data.
        let held_back = panel_segments(channels).saturating_mul(settings.step());
        let room = held_back
            .saturating_add(settings.nperseg)
            .saturating_mul(2)
            .min(PENDING_ROOM);
        let mut pending = Vec::new();
        try_grow("pending samples", &mut pending, channels)?;
        for _ in 0..channels {
            let mut samples = Vec::new();
            try_grow("pending samples", &mut samples, room)?;
            pending.push(samples);
        }
        Ok(WelchAccumulator {
            pending,
            transforms: Vec::new(),
            panel: Vec::new(),
            sums: written_zeros("Welch sums", settings.bins() * channels * channels)?,
            segments: 0,
            samples: 0,
            record_segments: 0,
            record_samples: 0,
            discard: 0,
            dropped_segments: 0,
            first_dropped: None,
            channels,
            plan,
        })
    }

    /// Segments per panel (see [`panel_segments`]).
    fn panel_len(&self) -> usize {
        panel_segments(self.channels)
    }

    /// Make what transforming segments needs (one segment transform per thread and the
    /// panel), if not made yet: only once a segment is complete, so a record shorter than
    /// `nperseg` never allocates them.
    fn prepare_transforms(&mut self) -> Result<(), SpectralError> {
        let threads = rayon::current_num_threads().max(1);
        let bins = self.plan.settings.bins();
        if self.transforms.len() < threads {
            let missing = threads - self.transforms.len();
            try_grow("segment transforms", &mut self.transforms, missing)?;
            while self.transforms.len() < threads {
                self.transforms.push(Mutex::new(Slot {
                    transform: self.plan.try_segment_transform()?,
                    group: fresh_zeros("group spectra", GROUP * bins)?,
                }));
            }
        }
        if self.panel.is_empty() {
            self.panel = fresh_zeros("Welch panel", self.panel_len() * self.channels * bins)?;
        }
        Ok(())
    }

    /// Room in `pending` for `len` more samples per channel, and the transforms if those
    /// complete a segment: everything a push may need, before it changes anything.
    fn prepare_push(&mut self, len: usize) -> Result<(), SpectralError> {
        for pending in &mut self.pending {
            try_grow("pending samples", pending, len)?;
        }
        if self.pending[0].len() + len >= self.plan.settings.nperseg {
            self.prepare_transforms()?;
        }
        Ok(())
    }

    /// Number of channels.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Segments accumulated so far (transformed and summed; a stream may hold back a few).
    pub fn segments(&self) -> usize {
        self.segments
    }

    /// Samples per channel received so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// The settings the result will carry (after any [`set_sample_rate`](Self::set_sample_rate)).
    pub fn settings(&self) -> &WelchSettings {
        &self.plan.settings
    }

    /// Re-label the estimate with the sampling rate `fs`, at any time before
    /// [`finish`](Self::finish).
    ///
    /// The sums do not depend on `fs`; only the density scale `1/(fs·Σw²)` and the bin
    /// frequencies do, and both are applied in `finish`. The result is therefore bit for bit
    /// the one of a plan built with `fs` from the start. This lets a reader that learns the
    /// sampling rate only at the end of a stream (from a time column,
    /// `fs = (n − 1)/(t_last − t_0)`) start accumulating at once.
    pub fn set_sample_rate(&mut self, fs: f64) -> Result<(), SpectralError> {
        if !(fs.is_finite() && fs > 0.0) {
            return Err(SpectralError::SampleRate(fs));
        }
        let mut settings = (*self.plan.settings).clone();
        settings.fs = fs;
        settings.scale = scale_for(settings.scaling, fs, &settings.window);
        self.plan.settings = Arc::new(settings);
        Ok(())
    }

    /// Add the next samples of every channel (`chunk[c]` is channel `c`; equal lengths).
    pub fn push_channels(&mut self, chunk: &[&[f64]]) -> Result<(), SpectralError> {
        if chunk.len() != self.channels {
            return Err(SpectralError::ChannelLength {
                channel: chunk.len(),
                expected: self.channels,
                got: chunk.len(),
            });
        }
        let len = chunk[0].len();
        for (channel, data) in chunk.iter().enumerate() {
            if data.len() != len {
                return Err(SpectralError::ChannelLength {
                    channel,
                    expected: len,
                    got: data.len(),
                });
            }
            if self.plan.non_finite == NonFinite::Error {
                check_finite(channel, self.record_samples, data)?;
            }
        }
        if self.plan.non_finite == NonFinite::DropSegments {
            return self.push_dropping(chunk);
        }
        self.push_finite(chunk)
    }

    /// Add finite samples of every channel (equal lengths, checked).
    fn push_finite(&mut self, chunk: &[&[f64]]) -> Result<(), SpectralError> {
        let len = chunk[0].len();
        self.prepare_push(len)?;
        for (pending, data) in self.pending.iter_mut().zip(chunk) {
            pending.extend_from_slice(data);
        }
        self.samples += len;
        self.record_samples += len;
        self.drain_segments(false)
    }

    /// [`NonFinite::DropSegments`]: push the finite runs of `chunk`, cutting the record at
    /// each non-finite sample (see [`NonFinite`]).
    fn push_dropping(&mut self, chunk: &[&[f64]]) -> Result<(), SpectralError> {
        let len = chunk[0].len();
        let mut at = 0;
        while at < len {
            if self.discard > 0 {
                let skipped = self.discard.min(len - at);
                at += skipped;
                self.discard -= skipped;
                self.samples += skipped;
                continue;
            }
            let bad = chunk
                .iter()
                .enumerate()
                .filter_map(|(c, data)| {
                    let run = &data[at..];
                    if all_finite(run) {
                        return None;
                    }
                    run.iter().position(|v| !v.is_finite()).map(|i| (at + i, c))
                })
                .min();
            let end = bad.map_or(len, |(row, _)| row);
            if end > at {
                let run: Vec<&[f64]> = chunk.iter().map(|data| &data[at..end]).collect();
                self.push_finite(&run)?;
            }
            at = end;
            if let Some((row, channel)) = bad {
                self.first_dropped
                    .get_or_insert((channel, self.samples, chunk[channel][row]));
                self.cut_record()?;
            }
        }
        Ok(())
    }

    /// Close the open record at a non-finite sample, the next one to arrive: sum its whole
    /// segments, count those that hold the sample, and drop the samples up to the grid's
    /// next segment start, where the next record begins.
    fn cut_record(&mut self) -> Result<(), SpectralError> {
        let settings = self.plan.settings.clone();
        let (n, step) = (settings.nperseg, settings.step());
        let bad = self.record_samples;
        // Segments `s` with `s·step ≤ bad < s·step + n`.
        let last = bad / step;
        let first = (bad + 1).saturating_sub(n).div_ceil(step);
        self.dropped_segments += last + 1 - first.min(last + 1);
        self.close_record()?;
        self.discard = (last + 1) * step - bad;
        Ok(())
    }

    /// Segments left out because they hold a non-finite sample ([`NonFinite::DropSegments`]).
    pub fn dropped_segments(&self) -> usize {
        self.dropped_segments
    }

    /// The first non-finite sample met under [`NonFinite::DropSegments`]: its channel, its
    /// 0-based index in the stream and its value.
    pub fn first_dropped(&self) -> Option<(usize, usize, f64)> {
        self.first_dropped
    }

    /// Add whole frames of interleaved samples (`frames[n·channels + c]` is channel `c`).
    pub fn push_interleaved(&mut self, frames: &[f64]) -> Result<(), SpectralError> {
        if !frames.len().is_multiple_of(self.channels) {
            return Err(SpectralError::PartialFrame {
                len: frames.len(),
                channels: self.channels,
            });
        }
        if self.plan.non_finite == NonFinite::DropSegments
            && (self.discard > 0 || !all_finite(frames))
        {
            let columns: Vec<Vec<f64>> = (0..self.channels)
                .map(|c| {
                    frames
                        .iter()
                        .skip(c)
                        .step_by(self.channels)
                        .copied()
                        .collect()
                })
                .collect();
            let chunk: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
            return self.push_dropping(&chunk);
        }
        if let Some(i) = frames.iter().position(|v| !v.is_finite()) {
            return Err(SpectralError::NonFinite {
                channel: i % self.channels,
                sample: self.record_samples + i / self.channels,
                value: frames[i],
            });
        }
        let len = frames.len() / self.channels;
        self.prepare_push(len)?;
        for (c, pending) in self.pending.iter_mut().enumerate() {
            pending.extend(frames.iter().skip(c).step_by(self.channels));
        }
        self.samples += len;
        self.record_samples += len;
        self.drain_segments(false)
    }

    /// Transform the segments held in `pending` and keep the samples later segments need.
    ///
    /// Unless `all`, only whole panels are transformed.
    fn drain_segments(&mut self, all: bool) -> Result<(), SpectralError> {
        let settings = self.plan.settings.clone();
        let available = settings.segments_in(self.pending[0].len());
        let segments = if all {
            available
        } else {
            let k = self.panel_len();
            (available / k) * k
        };
        if segments == 0 {
            return Ok(());
        }
        let pending = std::mem::take(&mut self.pending);
        let run = {
            let data: Vec<&[f64]> = pending.iter().map(Vec::as_slice).collect();
            // `push_*` checked the samples already.
            self.run_segments(&data, segments, false)
        };
        self.pending = pending;
        run?;
        let consumed = segments * settings.step();
        for p in &mut self.pending {
            p.drain(..consumed.min(p.len()));
        }
        Ok(())
    }

    /// Transform segments `0 .. segments` of `data` (segment `s` starts at `s·step`) and add
    /// them to the sums, panel by panel. Every panel but the last must be whole.
    ///
    /// With `check`, also tells whether every sample of the segments is finite (`false` when
    /// any is not; the sums are then of no use).
    fn run_segments(
        &mut self,
        data: &[&[f64]],
        segments: usize,
        check: bool,
    ) -> Result<bool, SpectralError> {
        if segments == 0 {
            return Ok(true);
        }
        let finite = AtomicBool::new(true);
        self.prepare_transforms()?;
        let settings = &*self.plan.settings;
        let (bins, n, step) = (settings.bins(), settings.nperseg, settings.step());
        let p = self.channels;
        let k = self.panel_len();
        // Every call but the last of a record starts on a whole panel.
        debug_assert!(self.record_segments.is_multiple_of(k));
        let transforms = &self.transforms;
        for first in (0..segments).step_by(k) {
            let count = k.min(segments - first);
            let groups = count.div_ceil(GROUP);
            let panel = PanelPtr(self.panel.as_mut_ptr());
            // The transforms of the panel, one job per (channel, group of segments), taken by
            // whichever thread is free; each thread uses the transform and buffers of its own
            // slot, so the lock is never contended.
            (0..p * groups).into_par_iter().for_each(|job| {
                let slot = rayon::current_thread_index().unwrap_or(0) % transforms.len();
                let mut slot = transforms[slot]
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                let Slot { transform, group } = &mut *slot;
                let (c, g) = (job / groups, job % groups);
                let s0 = g * GROUP;
                let members = GROUP.min(count - s0);
                for (s, spectrum) in group.chunks_exact_mut(bins).take(members).enumerate() {
                    let index = first + s0 + s;
                    let segment = &data[c][index * step..index * step + n];
                    // Each segment checks only the samples up to where the next one starts
                    // (the last one checks all of its own): every sample once, whatever the
                    // overlap.
                    let own = if index + 1 == segments { n } else { step };
                    if check && !all_finite(&segment[..own]) {
                        finite.store(false, Ordering::Relaxed);
                    }
                    transform.run(segment, spectrum);
                }
                for f in 0..bins {
                    let at = (f * p + c) * k + s0;
                    for s in 0..members {
                        // SAFETY: `at + s < (f·p + c + 1)·k ≤ bins·p·k`, the panel's length;
                        // entry `(f, c, s0 + s)` belongs to this job alone, and nothing else
                        // reads or writes the panel until the jobs are done.
                        unsafe { *panel.get().add(at + s) = group[s * bins + f] };
                    }
                }
            });
            // The products, by bins, which idle threads may take: each bin's totals get the
            // panel's rank-`count` update (see [`products`]).
            let bins_per_task = (1 << 14) / (p * p * k).max(1) + 1;
            self.sums
                .par_chunks_mut(p * p * bins_per_task)
                .zip(self.panel.par_chunks(p * k * bins_per_task))
                .for_each(|(totals, panel)| {
                    for (g, x) in totals
                        .chunks_exact_mut(p * p)
                        .zip(panel.chunks_exact(p * k))
                    {
                        products::add_bin(g, x, count, k);
                    }
                });
        }
        self.segments += segments;
        self.record_segments += segments;
        Ok(finite.load(Ordering::Relaxed))
    }

    /// Average and scale the sums into the full Hermitian matrix per bin.
    ///
    /// The matrices take the storage of the sums, in place: per bin, the lower triangle of
    /// the column-major sums becomes the row-major `G` (`G_ij` of `i > j` from the sum at
    /// `(i, j)`, its conjugate for `G_ji`), so that nothing is allocated at the peak.
    pub fn finish(mut self) -> Result<SpectralMatrix, SpectralError> {
        self.drain_segments(true)?;
        let settings = self.plan.settings.clone();
        if self.segments == 0 {
            return Err(SpectralError::NotEnoughSamples {
                needed: settings.nperseg,
                got: self.samples,
            });
        }
        let p = self.channels;
        self.panel = Vec::new();
        self.pending = Vec::new();
        self.transforms = Vec::new();
        let mut matrices = std::mem::take(&mut self.sums);
        let inverse_segments = 1.0 / self.segments as f64;
        matrices
            .par_chunks_exact_mut(p * p)
            .enumerate()
            .for_each(|(k, matrix)| {
                let factor = settings.bin_scale(k) * inverse_segments;
                for j in 0..p {
                    // Column-major `(j, j)` and row-major `(j, j)` are the same entry.
                    let diagonal = matrix[j * p + j].re * factor;
                    matrix[j * p + j] = Complex64::new(diagonal, 0.0);
                    for i in j + 1..p {
                        // Column-major `(i, j)` is row-major `(j, i)`.
                        let value = matrix[i + j * p] * factor;
                        matrix[i * p + j] = value;
                        matrix[j * p + i] = value.conj();
                    }
                }
            });
        Ok(SpectralMatrix {
            frequencies: settings.frequencies(),
            channels: p,
            segments: self.segments,
            samples: self.samples,
            matrices,
            settings,
        })
    }
}

/// The one-sided cross-spectral matrix `G(f)` of `p` channels, `p × p` Hermitian per bin.
#[derive(Debug, Clone)]
pub struct SpectralMatrix {
    frequencies: Vec<f64>,
    channels: usize,
    segments: usize,
    samples: usize,
    /// Row-major `p × p` per bin, bins consecutive.
    matrices: Vec<Complex64>,
    settings: Arc<WelchSettings>,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn record_buffers_wait_for_the_first_whole_segment() {
        let welch = WelchConfig::new(1.0, 1 << 18).build().unwrap();
        let mut accumulator = welch.accumulator(2).unwrap();
        let data = vec![0.25; 5000];
        accumulator.push_channels(&[&data, &data]).unwrap();
        assert!(accumulator.panel.is_empty());
        assert!(accumulator.transforms.is_empty());
        assert!(accumulator.pending[0].capacity() <= PENDING_ROOM.max(5000));
        // A segment's worth makes them.
        let more = vec![0.25; 1 << 18];
        accumulator.push_channels(&[&more, &more]).unwrap();
        assert!(!accumulator.panel.is_empty());
        assert!(!accumulator.transforms.is_empty());
        assert_eq!(accumulator.finish().unwrap().segments(), 1);
    }

    #[test]
    fn the_footprint_counts_every_buffer_of_a_small_estimate() {
        let welch = WelchConfig::new(1.0, 64).build().unwrap();
        let footprint = Footprint::of(welch.settings());
        let (channels, threads) = (3, 2);
        let bytes = footprint.accumulator(channels, threads).unwrap();
        let mut accumulator = welch.accumulator(channels).unwrap();
        accumulator.prepare_transforms().unwrap();
        let k = panel_segments(channels);
        let held = 2 * k * 32 + 64;
        let made = accumulator.sums.len() * 16
            + accumulator.panel.len() * 16
            + threads * GROUP * welch.bins() * 16
            + channels * held * 8
            + welch.bins() * 8;
        assert!(bytes >= made, "{bytes} < {made}");
    }

    #[test]
    fn the_panel_is_a_quarter_of_the_totals_from_128_channels() {
        assert_eq!(panel_segments(1), 32);
        assert_eq!(panel_segments(64), 32);
        for p in [128, 256, 1000] {
            // k·p spectra per bin against p² totals.
            assert!(4 * panel_segments(p) * p <= p * p);
            assert!(panel_segments(p) >= PANEL_MIN);
        }
    }
}

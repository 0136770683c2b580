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

use crate::products::{self, Isa, PAIR_SUMS, STRIPE};
use crate::{SpectralError, Symmetry, Window};
use num_complex::Complex64;
use rayon::prelude::*;
use realfft::{RealFftPlanner, RealToComplex};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// Per-segment trend removal before windowing (scipy's `detrend` argument).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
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
/// use spectral::{Detrend, Window, WelchConfig};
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
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Overlap {
    Half,
    Samples(usize),
    Fraction(f64),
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
        }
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

    /// Validate the parameters and make the plan: window, scale factor and FFT plan.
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
        if nfft < self.nperseg {
            return Err(SpectralError::FftTooShort {
                nfft,
                nperseg: self.nperseg,
            });
        }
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
    pub fn accumulator(&self, channels: usize) -> Result<WelchAccumulator, SpectralError> {
        if channels == 0 {
            return Err(SpectralError::NoChannels);
        }
        Ok(WelchAccumulator::new(self.clone(), channels))
    }

    /// The cross-spectral matrix of equal-length channels, in one call.
    ///
    /// ```
    /// use spectral::WelchConfig;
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
        let clean = accumulator.run_segments(channels, segments, true)
            && channels.iter().all(|data| all_finite(&data[covered..]));
        if !clean {
            for (channel, data) in channels.iter().enumerate() {
                check_finite(channel, 0, data)?;
            }
        }
        accumulator.samples = first.len();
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
fn written_zeros(n: usize) -> Vec<f64> {
    let mut values = vec![0.0; n];
    values
        .par_chunks_mut(1 << 16)
        .for_each(|chunk| chunk.fill(std::hint::black_box(0.0)));
    values
}

/// `n` complex zeros for a buffer whose first use is a write (the spectra, the matrices).
///
/// `vec!` of complex zeros writes every value on the calling thread (a memset of megabytes,
/// and every page fault, there); zeroed memory from the allocator is fresh zero pages, which
/// the first writes, on whichever thread makes them, then map.
fn fresh_zeros(n: usize) -> Vec<Complex64> {
    bytemuck::zeroed_vec(n)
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

/// Segments per reduction block.
///
/// The sums are formed block by block: the products of the (at most) `BLOCK` segments of a
/// block are added in segment order starting from zero, and the block sums are added to the
/// totals of the block's lane (see [`LANES`]) in block order. The blocks are fixed by the
/// segment index alone, so the result is bit for bit the same whatever the number of threads,
/// the chunking of a stream, or the order in which the blocks happen to finish. Blocking also
/// keeps the `pairs × bins` sums out of the inner loop over segments, which is where the time
/// went.
const BLOCK: usize = 8;

/// Independent sets of totals: block `b` (segments `8b … 8b + 7`) goes to lane `b % LANES`,
/// and `finish` adds the lanes in lane order.
///
/// ```text
/// G_ij(f_k) ∝ Σ_lanes Σ_{blocks b of the lane, in order} Σ_{segments s of b, in order} conj(X_i,s(k))·X_j,s(k)
/// ```
///
/// A lane transforms a block and forms its products before the next one, with a block buffer
/// and totals of its own, so with one thread per lane each core works on data it wrote itself
/// and keeps its own totals in its own cache. Sharing every block between the threads (by
/// stripes of bins) instead cost a quarter of the kernel's two-thread time on a 2-core VM,
/// in traffic between the cores. More threads than lanes still help: they take work from
/// within a lane's block. The number is fixed (not the thread count), so the result does not
/// depend on the thread count.
const LANES: usize = 2;

/// Precomputed tables for linear detrending.
struct Detrender {
    /// Centred sample index `n − (N−1)/2`.
    centred_index: Vec<f64>,
    /// `1/Σ(n − (N−1)/2)²` (0 for a one-sample segment).
    inverse_index_energy: f64,
}

impl Detrender {
    fn new(n: usize) -> Self {
        let centre = (n as f64 - 1.0) / 2.0;
        let centred_index: Vec<f64> = (0..n).map(|i| i as f64 - centre).collect();
        let index_energy: f64 = centred_index.iter().map(|c| c * c).sum();
        Detrender {
            centred_index,
            inverse_index_energy: if index_energy > 0.0 {
                1.0 / index_energy
            } else {
                0.0
            },
        }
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
/// use spectral::{Complex64, WelchConfig};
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
    pub fn segment_transform(&self) -> SegmentTransform {
        SegmentTransform {
            plan: self.clone(),
            detrender: Detrender::new(self.settings.nperseg),
            frame: self.fft.make_input_vec(),
            fft_scratch: self.fft.make_scratch_vec(),
        }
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
/// Segments are transformed in fixed blocks of consecutive segments, in two lanes that run at
/// the same time on the [rayon] thread pool (its size, e.g. `RAYON_NUM_THREADS`, sets the
/// parallelism, not the result); a stream therefore holds back up to a few blocks' worth of
/// samples (`threads × 8` segments) before it transforms them.
pub struct WelchAccumulator {
    plan: Welch,
    channels: usize,
    /// Samples not yet consumed, per channel.
    pending: Vec<Vec<f64>>,
    /// One segment transform per thread, made on first use.
    transforms: Vec<Mutex<SegmentTransform>>,
    /// One block of spectra per lane, `[segment][channel][bin]` with rows padded to whole
    /// stripes. Made by [`fresh_zeros`].
    spectra: Vec<Complex64>,
    /// Per lane, the upper-triangle sums of `conj(X_i)·X_j`, laid out as
    /// [`products::total_index`] says.
    sums: Vec<f64>,
    /// The instruction set of the product loop.
    isa: Isa,
    segments: usize,
    samples: usize,
}

impl WelchAccumulator {
    fn new(plan: Welch, channels: usize) -> Self {
        let settings = plan.settings.clone();
        let bins = settings.bins();
        let pairs = channels * (channels + 1) / 2;
        // Room for what a stream holds back at most (see `drain_segments`) with a chunk of
        // the same again: the buffers then do not grow by copying themselves as it starts.
        let held_back = (rayon::current_num_threads().max(1) + 1) * BLOCK * settings.step();
        let room = 2 * (held_back + settings.nperseg);
        WelchAccumulator {
            pending: (0..channels).map(|_| Vec::with_capacity(room)).collect(),
            transforms: Vec::new(),
            spectra: Vec::new(),
            sums: written_zeros(LANES * bins.div_ceil(STRIPE) * pairs * PAIR_SUMS),
            isa: Isa::detect(),
            segments: 0,
            samples: 0,
            channels,
            plan,
        }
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
            check_finite(channel, self.samples, data)?;
        }
        for (pending, data) in self.pending.iter_mut().zip(chunk) {
            pending.extend_from_slice(data);
        }
        self.samples += len;
        self.drain_segments(false);
        Ok(())
    }

    /// Add whole frames of interleaved samples (`frames[n·channels + c]` is channel `c`).
    pub fn push_interleaved(&mut self, frames: &[f64]) -> Result<(), SpectralError> {
        if !frames.len().is_multiple_of(self.channels) {
            return Err(SpectralError::PartialFrame {
                len: frames.len(),
                channels: self.channels,
            });
        }
        if let Some(i) = frames.iter().position(|v| !v.is_finite()) {
            return Err(SpectralError::NonFinite {
                channel: i % self.channels,
                sample: self.samples + i / self.channels,
                value: frames[i],
            });
        }
        for (c, pending) in self.pending.iter_mut().enumerate() {
            pending.extend(frames.iter().skip(c).step_by(self.channels));
        }
        self.samples += frames.len() / self.channels;
        self.drain_segments(false);
        Ok(())
    }

    /// Transform the segments held in `pending` and keep the samples later segments need.
    ///
    /// Unless `all`, only whole blocks are transformed, and only once there are enough of them
    /// to keep every thread busy.
    fn drain_segments(&mut self, all: bool) {
        let settings = self.plan.settings.clone();
        let available = settings.segments_in(self.pending[0].len());
        let segments = if all {
            available
        } else {
            let blocks = available / BLOCK;
            if blocks < rayon::current_num_threads().max(1) {
                return;
            }
            blocks * BLOCK
        };
        if segments == 0 {
            return;
        }
        let pending = std::mem::take(&mut self.pending);
        {
            let data: Vec<&[f64]> = pending.iter().map(Vec::as_slice).collect();
            // `push_*` checked the samples already.
            self.run_segments(&data, segments, false);
        }
        self.pending = pending;
        let consumed = segments * settings.step();
        for p in &mut self.pending {
            p.drain(..consumed.min(p.len()));
        }
    }

    /// Transform segments `0 .. segments` of `data` (segment `s` starts at `s·step`) and add
    /// them to the sums. Every block but the last must be whole.
    ///
    /// With `check`, also tells whether every sample of the segments is finite (`false` when
    /// any is not; the sums are then of no use).
    fn run_segments(&mut self, data: &[&[f64]], segments: usize, check: bool) -> bool {
        let finite = AtomicBool::new(true);
        let settings = &*self.plan.settings;
        let (bins, n, step) = (settings.bins(), settings.nperseg, settings.step());
        let channels = self.channels;
        let pairs = channels * (channels + 1) / 2;
        let threads = rayon::current_num_threads().max(1);
        while self.transforms.len() < threads {
            self.transforms
                .push(Mutex::new(self.plan.segment_transform()));
        }
        // Rows padded to whole stripes; the padding stays zero. One block per lane.
        let stride = bins.div_ceil(STRIPE) * STRIPE;
        let block_len = BLOCK * channels * stride;
        if self.spectra.is_empty() {
            self.spectra = fresh_zeros(LANES * block_len);
        }
        let transforms = &self.transforms;
        // The transforms of the block starting at segment `first` into `spectra`, one job
        // per (segment, channel), taken by whichever thread is free (a thread slowed down
        // does not hold the others up); each thread uses the transform and buffers of its
        // own slot, so the lock is never contended.
        let transform_block = |first: usize, spectra: &mut [Complex64]| {
            let count = BLOCK.min(segments - first);
            spectra[..count * channels * stride]
                .par_chunks_mut(stride)
                .enumerate()
                .for_each(|(job, output)| {
                    let slot = rayon::current_thread_index().unwrap_or(0) % transforms.len();
                    let mut transform = transforms[slot]
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner);
                    let (s, c) = (job / channels, job % channels);
                    let start = (first + s) * step;
                    let segment = &data[c][start..start + n];
                    // Each segment checks only the samples up to where the next one starts
                    // (the last one checks all of its own): every sample once, whatever the
                    // overlap.
                    let own = if first + s + 1 == segments { n } else { step };
                    if check && !all_finite(&segment[..own]) {
                        finite.store(false, Ordering::Relaxed);
                    }
                    transform.run(segment, &mut output[..bins]);
                });
        };
        // The products of the block starting at `first`, by stripes of bins (see
        // [`products`]), which idle threads may take. Each entry gets the block's partial sum
        // over its segments in order, added to the lane's total in block order.
        let isa = self.isa;
        let add_block = |first: usize, spectra: &[Complex64], sums: &mut [f64]| {
            let count = BLOCK.min(segments - first);
            let block = products::Block {
                spectra: bytemuck::cast_slice(&spectra[..count * channels * stride]),
                count,
                channels,
                stride: 2 * stride,
            };
            sums.par_chunks_mut(pairs * PAIR_SUMS)
                .enumerate()
                .for_each(|(stripe, totals)| products::add_stripe(isa, &block, stripe, totals));
        };
        // Every call but the last starts on a whole block, so `first_block` numbers the
        // blocks of the whole record.
        debug_assert!(self.segments.is_multiple_of(BLOCK));
        let first_block = self.segments / BLOCK;
        let lane_len = self.sums.len() / LANES;
        self.spectra
            .par_chunks_mut(block_len)
            .zip(self.sums.par_chunks_mut(lane_len))
            .enumerate()
            .for_each(|(lane, (spectra, sums))| {
                let skip = (lane + LANES - first_block % LANES) % LANES;
                for first in (skip * BLOCK..segments).step_by(LANES * BLOCK) {
                    transform_block(first, spectra);
                    add_block(first, spectra, sums);
                }
            });
        self.segments += segments;
        finite.load(Ordering::Relaxed)
    }

    /// Average and scale the sums into the full Hermitian matrix per bin.
    pub fn finish(mut self) -> Result<SpectralMatrix, SpectralError> {
        self.drain_segments(true);
        let settings = self.plan.settings.clone();
        if self.segments == 0 {
            return Err(SpectralError::NotEnoughSamples {
                needed: settings.nperseg,
                got: self.samples,
            });
        }
        let p = self.channels;
        let pairs = p * (p + 1) / 2;
        let bins = settings.bins();
        let mut matrices = fresh_zeros(bins * p * p);
        let inverse_segments = 1.0 / self.segments as f64;
        let lane_len = self.sums.len() / LANES;
        let (first_lane, other_lanes) = self.sums.split_at(lane_len);
        matrices
            .par_chunks_exact_mut(p * p)
            .enumerate()
            .for_each(|(k, matrix)| {
                let factor = settings.bin_scale(k) * inverse_segments;
                let mut pair = 0;
                for i in 0..p {
                    for j in i..p {
                        let at = products::total_index(pairs, pair, k);
                        let mut sum = Complex64::new(first_lane[at], first_lane[at + 1]);
                        for lane in other_lanes.chunks_exact(lane_len) {
                            sum += Complex64::new(lane[at], lane[at + 1]);
                        }
                        let value = sum * factor;
                        pair += 1;
                        if i == j {
                            matrix[i * p + i] = Complex64::new(value.re, 0.0);
                        } else {
                            matrix[i * p + j] = value;
                            matrix[j * p + i] = value.conj();
                        }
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

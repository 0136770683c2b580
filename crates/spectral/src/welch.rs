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

use crate::{SpectralError, Symmetry, Window};
use num_complex::Complex64;
use realfft::{RealFftPlanner, RealToComplex};
use std::sync::Arc;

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
        let window_sum: f64 = window.iter().sum();
        let window_square_sum: f64 = window.iter().map(|w| w * w).sum();
        let scale = match self.scaling {
            Scaling::Density => 1.0 / (self.fs * window_square_sum),
            Scaling::Spectrum => 1.0 / (window_sum * window_sum),
        };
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
        let nyquist = self.nfft % 2 == 0 && k == self.nfft / 2;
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
            check_finite(channel, 0, data)?;
        }
        let mut accumulator = self.accumulator(channels.len())?;
        let settings = &self.settings;
        let mut segment: Vec<&[f64]> = Vec::with_capacity(channels.len());
        for s in 0..settings.segments_in(first.len()) {
            let start = s * settings.step();
            segment.clear();
            segment.extend(channels.iter().map(|c| &c[start..start + settings.nperseg]));
            accumulator.add_segment(&segment);
        }
        accumulator.samples = first.len();
        accumulator.finish()
    }
}

fn check_finite(channel: usize, offset: usize, data: &[f64]) -> Result<(), SpectralError> {
    match data.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(SpectralError::NonFinite {
            channel,
            sample: offset + i,
            value: data[i],
        }),
        None => Ok(()),
    }
}

/// Accumulates the cross-spectral matrix from chunks of samples of any size.
///
/// Feeding the record in chunks gives bit for bit the result of
/// [`Welch::spectral_matrix`] on the whole record. Memory is `O(channels × nperseg)` plus the
/// `bins × channels²` sums, whatever the record's length.
pub struct WelchAccumulator {
    plan: Welch,
    channels: usize,
    /// Samples not yet consumed, per channel (fewer than `nperseg` between calls).
    pending: Vec<Vec<f64>>,
    /// FFT input, `nfft` samples.
    frame: Vec<f64>,
    /// FFT output of every channel for the current segment, channel-major.
    spectra: Vec<Complex64>,
    fft_scratch: Vec<Complex64>,
    /// Upper-triangle sums `Σ conj(X_i)·X_j`, bin-major, `bins × pairs`.
    sums: Vec<Complex64>,
    /// Centred sample index `n − (N−1)/2` and `1/Σ(n − (N−1)/2)²` for linear detrending.
    centred_index: Vec<f64>,
    inverse_index_energy: f64,
    segments: usize,
    samples: usize,
}

impl WelchAccumulator {
    fn new(plan: Welch, channels: usize) -> Self {
        let settings = plan.settings.clone();
        let bins = settings.bins();
        let pairs = channels * (channels + 1) / 2;
        let n = settings.nperseg;
        let centre = (n as f64 - 1.0) / 2.0;
        let centred_index: Vec<f64> = (0..n).map(|i| i as f64 - centre).collect();
        let index_energy: f64 = centred_index.iter().map(|c| c * c).sum();
        let inverse_index_energy = if index_energy > 0.0 {
            1.0 / index_energy
        } else {
            0.0
        };
        WelchAccumulator {
            pending: vec![Vec::with_capacity(2 * n); channels],
            frame: plan.fft.make_input_vec(),
            spectra: vec![Complex64::new(0.0, 0.0); channels * bins],
            fft_scratch: plan.fft.make_scratch_vec(),
            sums: vec![Complex64::new(0.0, 0.0); bins * pairs],
            centred_index,
            inverse_index_energy,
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

    /// Segments accumulated so far.
    pub fn segments(&self) -> usize {
        self.segments
    }

    /// Samples per channel received so far.
    pub fn samples(&self) -> usize {
        self.samples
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
        self.drain_segments();
        Ok(())
    }

    /// Add whole frames of interleaved samples (`frames[n·channels + c]` is channel `c`).
    pub fn push_interleaved(&mut self, frames: &[f64]) -> Result<(), SpectralError> {
        if frames.len() % self.channels != 0 {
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
        for frame in frames.chunks_exact(self.channels) {
            for (pending, &value) in self.pending.iter_mut().zip(frame) {
                pending.push(value);
            }
            self.samples += 1;
            if self.pending[0].len() >= self.plan.settings.nperseg + self.plan.settings.step() {
                self.drain_segments();
            }
        }
        self.drain_segments();
        Ok(())
    }

    /// Process every complete segment held in `pending` and keep the rest.
    fn drain_segments(&mut self) {
        let nperseg = self.plan.settings.nperseg;
        let step = self.plan.settings.step();
        let mut start = 0;
        let pending = std::mem::take(&mut self.pending);
        let mut segment: Vec<&[f64]> = Vec::with_capacity(self.channels);
        while pending[0].len() >= start + nperseg {
            segment.clear();
            segment.extend(pending.iter().map(|p| &p[start..start + nperseg]));
            self.add_segment(&segment);
            start += step;
        }
        drop(segment);
        self.pending = pending;
        if start > 0 {
            for p in &mut self.pending {
                p.drain(..start.min(p.len()));
            }
        }
    }

    /// Transform one segment of every channel and add its products to the sums.
    fn add_segment(&mut self, segment: &[&[f64]]) {
        let settings = &self.plan.settings;
        let bins = settings.bins();
        let n = settings.nperseg;
        for (channel, samples) in segment.iter().enumerate() {
            let frame = &mut self.frame;
            match settings.detrend {
                Detrend::None => {
                    for ((f, &x), &w) in frame.iter_mut().zip(*samples).zip(&settings.window) {
                        *f = x * w;
                    }
                }
                Detrend::Constant => {
                    let mean = samples.iter().sum::<f64>() / n as f64;
                    for ((f, &x), &w) in frame.iter_mut().zip(*samples).zip(&settings.window) {
                        *f = (x - mean) * w;
                    }
                }
                Detrend::Linear => {
                    let mean = samples.iter().sum::<f64>() / n as f64;
                    let slope = samples
                        .iter()
                        .zip(&self.centred_index)
                        .map(|(x, c)| (x - mean) * c)
                        .sum::<f64>()
                        * self.inverse_index_energy;
                    for (((f, &x), &w), &c) in frame
                        .iter_mut()
                        .zip(*samples)
                        .zip(&settings.window)
                        .zip(&self.centred_index)
                    {
                        *f = (x - mean - slope * c) * w;
                    }
                }
            }
            frame[n..].fill(0.0);
            let output = &mut self.spectra[channel * bins..(channel + 1) * bins];
            self.plan
                .fft
                .process_with_scratch(frame, output, &mut self.fft_scratch)
                .expect("buffers are made by the plan itself");
        }
        let channels = self.channels;
        let pairs = channels * (channels + 1) / 2;
        for (k, sums) in self.sums.chunks_exact_mut(pairs).enumerate() {
            let mut pair = 0;
            for i in 0..channels {
                let xi = self.spectra[i * bins + k].conj();
                for j in i..channels {
                    sums[pair] += xi * self.spectra[j * bins + k];
                    pair += 1;
                }
            }
        }
        self.segments += 1;
    }

    /// Average and scale the sums into the full Hermitian matrix per bin.
    pub fn finish(self) -> Result<SpectralMatrix, SpectralError> {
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
        let mut matrices = vec![Complex64::new(0.0, 0.0); bins * p * p];
        let inverse_segments = 1.0 / self.segments as f64;
        for k in 0..bins {
            let factor = settings.bin_scale(k) * inverse_segments;
            let sums = &self.sums[k * pairs..(k + 1) * pairs];
            let matrix = &mut matrices[k * p * p..(k + 1) * p * p];
            let mut pair = 0;
            for i in 0..p {
                for j in i..p {
                    let value = sums[pair] * factor;
                    pair += 1;
                    if i == j {
                        matrix[i * p + i] = Complex64::new(value.re, 0.0);
                    } else {
                        matrix[i * p + j] = value;
                        matrix[j * p + i] = value.conj();
                    }
                }
            }
        }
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

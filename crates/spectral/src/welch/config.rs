//! The Welch settings as asked for ([`WelchConfig`]) and as validated ([`WelchSettings`]).

use super::*;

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
    pub(super) fs: f64,
    pub(super) nperseg: usize,
    pub(super) overlap: Overlap,
    pub(super) nfft: Option<usize>,
    pub(super) window: Window,
    pub(super) symmetry: Symmetry,
    pub(super) detrend: Detrend,
    pub(super) scaling: Scaling,
    pub(super) non_finite: NonFinite,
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
pub(super) enum Overlap {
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

    /// Welch's equivalent independent averages `n_d` of `segments` segments taken with these
    /// settings: [`crate::stats::equivalent_averages`] of this window, length and overlap.
    ///
    /// ```
    /// let welch = miso_spectral::WelchConfig::new(1.0, 64).noverlap(0).build().unwrap();
    /// assert_eq!(welch.settings().equivalent_averages(10), 10.0);
    /// ```
    pub fn equivalent_averages(&self, segments: usize) -> f64 {
        crate::stats::equivalent_averages(&self.window, self.nperseg, self.noverlap, segments)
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
    pub(super) fn bin_scale(&self, k: usize) -> f64 {
        let nyquist = self.nfft.is_multiple_of(2) && k == self.nfft / 2;
        if k == 0 || nyquist {
            self.scale
        } else {
            2.0 * self.scale
        }
    }
}

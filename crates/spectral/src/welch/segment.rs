//! The per-segment stage: detrend, window, zero-pad and transform one segment.

use super::*;

/// A thread's segment transform, the spectra of one group of segments, and room for one
/// segment whose samples begin in those held and end in those pushed.
pub(super) struct Slot {
    pub(super) transform: SegmentTransform,
    pub(super) group: Vec<Complex64>,
    pub(super) bridge: Vec<f64>,
}

/// Precomputed tables for linear detrending (empty for the other detrends, which need none).
pub(super) struct Detrender {
    /// Centred sample index `n − (N−1)/2`.
    pub(super) centred_index: Vec<f64>,
    /// `1/Σ(n − (N−1)/2)²` (0 for a one-sample segment).
    pub(super) inverse_index_energy: f64,
}

impl Detrender {
    pub(super) fn new(n: usize, detrend: Detrend) -> Result<Self, SpectralError> {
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
    pub(super) fn window_into(&self, settings: &WelchSettings, samples: &[f64], frame: &mut [f64]) {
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
    pub(super) plan: Welch,
    pub(super) detrender: Detrender,
    pub(super) frame: Vec<f64>,
    pub(super) fft_scratch: Vec<Complex64>,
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

    pub(super) fn run(&mut self, segment: &[f64], spectrum: &mut [Complex64]) {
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

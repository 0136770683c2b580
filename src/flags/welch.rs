//! The Welch estimator's options, the same flags and defaults in `spectral coherence`,
//! `spectral spectra` and `spectral accumulate`, turned into the library's configuration
//! (see [`crate::flags::request`] for the analysis request they become part of).

use anyhow::Context;
use clap::{Args, ValueEnum};
use miso_spectral::{Detrend, NonFinite, Scaling, Window};

/// `--detrend` values.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum DetrendArg {
    /// No detrending.
    None,
    /// Subtract each segment's mean.
    Constant,
    /// Subtract each segment's least-squares line.
    Linear,
}

/// `--scaling` values.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ScalingArg {
    /// Power spectral density.
    Density,
    /// Power spectrum.
    Spectrum,
}

/// Welch estimator options, shared by `spectral coherence` and `spectral spectra` (the same
/// flags and defaults in both).
#[derive(Args, Debug, Clone)]
pub struct WelchOptions {
    /// Sampling frequency in Hz (required when the file has no time column and no rate of
    /// its own, e.g. raw f32/f64; checked against a time column or a WAV header).
    #[arg(long, value_name = "HZ")]
    pub fs: Option<f64>,

    /// Segment length in samples.
    #[arg(long, default_value_t = 4096, value_name = "N")]
    pub nperseg: usize,

    /// Overlap of consecutive segments as a fraction of nperseg: noverlap = floor(F·nperseg).
    #[arg(
        long,
        default_value_t = 0.5,
        value_name = "F",
        conflicts_with = "noverlap"
    )]
    pub overlap: f64,

    /// Overlap in samples (instead of --overlap).
    #[arg(long, value_name = "N")]
    pub noverlap: Option<usize>,

    /// FFT length, at least nperseg (segments are zero-padded) [default: nperseg].
    #[arg(long, value_name = "N")]
    pub nfft: Option<usize>,

    /// Window: hann, hamming, blackman, boxcar, flattop, tukey[:ALPHA], kaiser:BETA.
    #[arg(long, default_value = "hann", value_name = "W")]
    pub window: String,

    /// Use the symmetric window instead of the periodic one (scipy's fftbins=False).
    #[arg(long)]
    pub symmetric_window: bool,

    /// Trend removed from each segment before windowing.
    #[arg(long, value_enum, default_value_t = DetrendArg::Constant)]
    pub detrend: DetrendArg,

    /// Spectral scaling: density (units²/Hz) or spectrum (units²).
    #[arg(long, value_enum, default_value_t = ScalingArg::Density)]
    pub scaling: ScalingArg,

    /// A sample that is not finite (NaN, ±Inf, as a conversion may give): refused with its
    /// position, or every Welch segment holding one left out (counted in the summary and the
    /// JSON; n_s and n_d are of the segments kept).
    #[arg(long, value_enum, default_value_t = NonFiniteArg::Error, value_name = "POLICY")]
    pub non_finite: NonFiniteArg,
}

/// `--non-finite` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum NonFiniteArg {
    /// Refuse the record at the first non-finite sample.
    Error,
    /// Leave out the segments that hold one; the others stay on the record's grid.
    DropSegments,
}

impl WelchOptions {
    /// The options as they are when no flag is given.
    pub fn defaults() -> WelchOptions {
        #[derive(clap::Parser)]
        struct Only {
            #[command(flatten)]
            welch: WelchOptions,
        }
        <Only as clap::Parser>::parse_from(["spectral"]).welch
    }

    /// The library's Welch configuration, as the analysis request builds it (at `--fs`, or
    /// 1 Hz until the record's rate is known).
    pub fn config(&self) -> anyhow::Result<miso_spectral::WelchConfig> {
        Ok(self.request()?.config())
    }

    /// The Welch flags as the request's settings: a flag left at its default is `None`, so that
    /// a state file's own setting stands.
    pub fn request(&self) -> anyhow::Result<miso_pipeline::request::WelchRequest> {
        let welch = self;
        let defaults = WelchOptions::defaults();
        let window: Window = welch.window.parse().context("--window")?;
        Ok(miso_pipeline::request::WelchRequest {
            fs: welch.fs,
            nperseg: Some(welch.nperseg).filter(|&n| n != defaults.nperseg),
            overlap: Some(welch.overlap),
            noverlap: welch.noverlap,
            nfft: welch.nfft,
            window: Some(window).filter(|_| welch.window != defaults.window),
            symmetric_window: welch.symmetric_window,
            detrend: Some(match welch.detrend {
                DetrendArg::None => Detrend::None,
                DetrendArg::Constant => Detrend::Constant,
                DetrendArg::Linear => Detrend::Linear,
            }),
            scaling: Some(match welch.scaling {
                ScalingArg::Density => Scaling::Density,
                ScalingArg::Spectrum => Scaling::Spectrum,
            }),
            non_finite: match welch.non_finite {
                NonFiniteArg::Error => NonFinite::Error,
                NonFiniteArg::DropSegments => NonFinite::DropSegments,
            },
        })
    }
}

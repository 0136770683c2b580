//! The Welch estimator's options, the same flags and defaults in `spectral coherence`,
//! `spectral spectra` and `spectral accumulate`, turned into the library's configuration for
//! the streaming path ([`miso_pipeline::stream`]); and the column choice of `spectral spectra`.

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use miso_pipeline::Selected;
use miso_records::{RecordInfo, RecordSource};
use miso_spectral::{Detrend, Scaling, Symmetry, WelchConfig, Window};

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

    /// The Welch options as the library's configuration (at `--fs`, or 1 Hz until the
    /// record's own rate is known).
    pub fn config(&self) -> Result<WelchConfig> {
        let window: Window = self.window.parse().context("--window")?;
        let mut config = WelchConfig::new(self.fs.unwrap_or(1.0), self.nperseg)
            .window(window)
            .symmetry(if self.symmetric_window {
                Symmetry::Symmetric
            } else {
                Symmetry::Periodic
            })
            .detrend(match self.detrend {
                DetrendArg::None => Detrend::None,
                DetrendArg::Constant => Detrend::Constant,
                DetrendArg::Linear => Detrend::Linear,
            })
            .scaling(match self.scaling {
                ScalingArg::Density => Scaling::Density,
                ScalingArg::Spectrum => Scaling::Spectrum,
            });
        config = match self.noverlap {
            Some(noverlap) => config.noverlap(noverlap),
            None => config.overlap_fraction(self.overlap),
        };
        if let Some(nfft) = self.nfft {
            config = config.nfft(nfft);
        }
        Ok(config)
    }

    /// The columns `keys` names (all but the time column when `None`) streamed through the
    /// plan ([`miso_pipeline::stream_spectra`]: the rate from `--fs`, a header or a time column,
    /// constant memory).
    pub fn stream_spectra(
        &self,
        record: &mut dyn RecordSource,
        keys: Option<&[String]>,
    ) -> Result<Selected> {
        let config = self.config()?;
        miso_pipeline::stream_spectra(record, keys, &config, self.fs).map_err(crate::pipeline_error)
    }

    /// The inputs, then the outputs, streamed through the plan
    /// ([`miso_pipeline::stream_coherence`]); fails when the record gives fewer averages than the
    /// inputs need.
    pub fn stream_coherence(
        &self,
        record: &mut dyn RecordSource,
        inputs: Option<&[String]>,
        outputs: Option<&[String]>,
    ) -> Result<Selected> {
        let config = self.config()?;
        miso_pipeline::stream_coherence(record, inputs, outputs, &config, self.fs)
            .map_err(crate::pipeline_error)
    }
}

/// The channels `keys` names (all but the time column when `None`) among those `header`
/// names, each resolved by `column`: none twice, not the time column
/// ([`miso_pipeline::spectra_columns`]).
pub fn choose_columns(
    header: &RecordInfo,
    time: Option<usize>,
    column: &dyn Fn(&str) -> miso_records::Result<usize>,
    keys: Option<&[String]>,
) -> Result<Vec<usize>> {
    miso_pipeline::spectra_columns(header, time, column, keys).map_err(crate::pipeline_error)
}

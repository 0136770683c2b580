//! Errors of the spectral library.

use thiserror::Error;

/// Everything that can be wrong with a spectral estimate's parameters or data.
///
/// Each variant carries the numbers that make it wrong, so a caller can say precisely what to
/// change.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SpectralError {
    /// The segment length is zero.
    #[error("nperseg must be at least 1, got 0")]
    ZeroSegmentLength,
    /// The overlap is not smaller than the segment length.
    #[error("noverlap must be smaller than nperseg: noverlap {noverlap}, nperseg {nperseg}")]
    OverlapTooLarge {
        /// Overlap in samples.
        noverlap: usize,
        /// Segment length in samples.
        nperseg: usize,
    },
    /// An overlap fraction outside `[0, 1)`.
    #[error("overlap fraction must be in [0, 1), got {0}")]
    OverlapFraction(f64),
    /// The FFT length is shorter than the segment.
    #[error("nfft must be at least nperseg: nfft {nfft}, nperseg {nperseg}")]
    FftTooShort {
        /// FFT length.
        nfft: usize,
        /// Segment length.
        nperseg: usize,
    },
    /// The sampling frequency is not a positive finite number.
    #[error("sampling frequency must be positive and finite, got {0}")]
    SampleRate(f64),
    /// A window parameter out of its range.
    #[error("window {window}: {reason}")]
    WindowParameter {
        /// Window name.
        window: &'static str,
        /// What is wrong with its parameter.
        reason: String,
    },
    /// A window name that is not known.
    #[error("unknown window '{0}' (known: hann, hamming, blackman, boxcar, flattop, tukey:ALPHA, kaiser:BETA)")]
    UnknownWindow(String),
    /// No channels were given.
    #[error("at least one channel is needed")]
    NoChannels,
    /// Channels of different lengths.
    #[error("channel {channel} has {got} samples, channel 0 has {expected}")]
    ChannelLength {
        /// Index of the offending channel.
        channel: usize,
        /// Length of channel 0.
        expected: usize,
        /// Length of the offending channel.
        got: usize,
    },
    /// A chunk of interleaved frames whose length is not a multiple of the channel count.
    #[error(
        "interleaved chunk of {len} values is not a whole number of {channels}-channel frames"
    )]
    PartialFrame {
        /// Values in the chunk.
        len: usize,
        /// Channels per frame.
        channels: usize,
    },
    /// Fewer samples than one segment.
    #[error("not enough samples: one segment needs {needed}, got {got}")]
    NotEnoughSamples {
        /// Samples needed (nperseg).
        needed: usize,
        /// Samples available.
        got: usize,
    },
    /// A NaN or infinite sample.
    #[error("channel {channel}, sample {sample}: value {value} is not finite")]
    NonFinite {
        /// Channel index.
        channel: usize,
        /// Sample index within the channel (0-based).
        sample: usize,
        /// The offending value.
        value: f64,
    },
    /// Too few averaged segments for the number of inputs: the input matrix would be singular.
    #[error("too few averages: {inputs} inputs need at least {needed} segments, got {got}")]
    TooFewAverages {
        /// Number of inputs.
        inputs: usize,
        /// Segments needed (inputs + 1).
        needed: usize,
        /// Segments averaged.
        got: usize,
    },
    /// A channel index out of range.
    #[error("channel index {index} out of range for {channels} channels")]
    ChannelIndex {
        /// The index.
        index: usize,
        /// Channels available.
        channels: usize,
    },
    /// The same channel used twice in an analysis.
    #[error("channel {0} is used more than once among the inputs and the output")]
    RepeatedChannel(usize),
    /// A MISO analysis with no input.
    #[error("at least one input is needed")]
    NoInputs,
    /// A probability or confidence level outside (0, 1).
    #[error("{what} must be in (0, 1), got {value}")]
    Probability {
        /// Name of the parameter.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// Welch settings whose number of bins differs from the analysis they are used with.
    #[error("Welch settings give {settings_bins} bins, the analysis has {analysis_bins}")]
    SettingsMismatch {
        /// Bins of the settings, `nfft/2 + 1`.
        settings_bins: usize,
        /// Bins of the analysis.
        analysis_bins: usize,
    },
}

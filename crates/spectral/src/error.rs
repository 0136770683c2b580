//! Errors of the spectral library.

use thiserror::Error;

/// `bytes` for people: `16.0 GB`, `3.2 MB`, `512 bytes` (decimal units).
pub(crate) fn human_bytes(bytes: usize) -> String {
    const UNITS: [(&str, f64); 5] = [
        ("PB", 1e15),
        ("TB", 1e12),
        ("GB", 1e9),
        ("MB", 1e6),
        ("kB", 1e3),
    ];
    let value = bytes as f64;
    for (unit, size) in UNITS {
        if value >= size {
            return format!("{:.1} {unit}", value / size);
        }
    }
    format!("{bytes} bytes")
}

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
    /// Frames whose columns do not give one per channel: the columns chosen are not one per
    /// channel of the accumulator, or one lies outside the frame.
    #[error(
        "columns {columns:?} of frames of {width} samples do not give the {channels} channels"
    )]
    FrameColumns {
        /// The column of each channel.
        columns: Vec<usize>,
        /// Samples per frame.
        width: usize,
        /// Channels of the accumulator.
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
    /// An FFT length (`nperseg` or `nfft`) above [`crate::MAX_FFT_LEN`].
    #[error("{what} {length} is above the largest supported FFT length 2^30 = 1073741824")]
    FftTooLong {
        /// `"nperseg"` or `"nfft"`.
        what: &'static str,
        /// The length asked for.
        length: usize,
    },
    /// A buffer size that does not fit in `usize` (the parameters ask for more memory than the
    /// address space holds).
    #[error("{what}: the size in bytes overflows the address space ({detail})")]
    SizeOverflow {
        /// The buffer.
        what: &'static str,
        /// The numbers that overflowed.
        detail: String,
    },
    /// Memory that the allocator refused.
    #[error("{what} needs {}; the system cannot provide that much memory", human_bytes(*.bytes))]
    OutOfMemory {
        /// What the memory is for.
        what: &'static str,
        /// Bytes asked for.
        bytes: usize,
    },
    /// Two Welch estimates with different settings cannot be merged (or a state does not fit
    /// the plan it is loaded with).
    #[error("Welch settings differ: {what} is {ours} here, {theirs} in the other estimate")]
    SettingsDiffer {
        /// The setting: `"window"`, `"nperseg"`, `"noverlap"`, `"nfft"`, `"detrend"`,
        /// `"scaling"`, `"symmetry"`, `"channels"` or `"sample rate"`.
        what: &'static str,
        /// Its value in the receiving estimate.
        ours: String,
        /// Its value in the other one.
        theirs: String,
    },
    /// A saved Welch state of a layout version this library does not read.
    #[error("Welch state has format version {found}; this library reads version {supported}")]
    StateVersion {
        /// Version in the state.
        found: u32,
        /// The version this library writes and reads.
        supported: u32,
    },
    /// A saved Welch state that is truncated, corrupt or inconsistent.
    #[error("invalid Welch state: {0}")]
    InvalidState(String),
    /// An FRF estimate with no output.
    #[error("at least one output is needed")]
    NoOutputs,
    /// A multiple-input H2 with fewer outputs than inputs (the output/input matrix has no
    /// left inverse).
    #[error("H2 with {inputs} inputs needs at least {inputs} outputs, got {outputs}")]
    TooFewOutputs {
        /// Number of inputs.
        inputs: usize,
        /// Number of outputs.
        outputs: usize,
    },
}

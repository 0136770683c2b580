//! Run-ups: engine speed from a tacho, rpm bins of Welch segments, computed order tracking
//! and order cuts.
//!
//! - [`tacho`]: the speed, rpm, at every sample from a pulse train ([`tacho_rpm`]) or a
//!   speed channel checked ([`check_rpm`]).
//! - [`map`]: each Welch segment to the rpm bin of its mean speed, one spectral matrix per
//!   bin ([`rpm_map`]): the MISO analysis of `miso_spectral` runs on each.
//! - [`track`]: resampling to constant angle increments ([`angle_resample`]) and order cuts
//!   and spectra per rpm bin ([`order_cuts`]).
//!
//! ```
//! use miso_orders::tacho_rpm;
//! // A 1-pulse-per-revolution tacho at 1200 rpm (20 rev/s), 1 kHz: a pulse every 50 samples.
//! let x: Vec<f64> = (0..1000).map(|n| if n % 50 < 5 { 5.0 } else { 0.0 }).collect();
//! let rpm = tacho_rpm(&x, 1000.0, 1, None).unwrap();
//! assert!((rpm[500] - 1200.0).abs() < 1e-9);
//! ```
//!
//! The errors ([`OrderError`]) carry their numbers as data and name no command-line flag.
#![deny(missing_docs)]

pub mod analysis;
pub mod map;
pub mod tacho;
pub mod track;

pub use map::{rpm_bin, rpm_map, RpmBin, RpmMap, RpmMapRequest};
pub use tacho::{check_rpm, tacho_rpm};
pub use track::{angle_resample, order_cuts, Amplitude, AngleDomain, OrderCuts, OrderRequest};

/// Where the speed comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// A channel holding the speed in rpm.
    Rpm,
    /// A tacho channel: pulses per revolution and the crossing level (`None`: halfway
    /// between its smallest and largest values).
    Tacho {
        /// Pulses per revolution.
        pulses_per_rev: u32,
        /// Rising-edge crossing level, in the channel's unit.
        level: Option<f64>,
    },
}

impl Speed {
    /// The speed at every sample of `channel` (sampled at `fs` Hz), rpm: the channel itself,
    /// checked ([`check_rpm`]), or [`tacho_rpm`] of it.
    pub fn rpm(&self, channel: &[f64], fs: f64) -> Result<Vec<f64>> {
        match *self {
            Speed::Rpm => {
                check_rpm(channel)?;
                Ok(channel.to_vec())
            }
            Speed::Tacho {
                pulses_per_rev,
                level,
            } => tacho_rpm(channel, fs, pulses_per_rev, level),
        }
    }
}

/// Why a speed, an rpm map or an order analysis could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OrderError {
    /// Fewer rising-edge crossings of the level than a speed needs.
    #[error(
        "the tacho crosses {level} V rising only {got} times; a speed needs at least {needed}"
    )]
    TooFewPulses {
        /// Crossings needed.
        needed: usize,
        /// Crossings found.
        got: usize,
        /// The crossing level, V.
        level: f64,
    },
    /// The tacho holds one value throughout.
    #[error("the tacho is constant ({value}): no pulses")]
    ConstantTacho {
        /// Its value.
        value: f64,
    },
    /// A non-finite sample (tacho, speed or data).
    #[error("sample {sample} (0-based) is {value}, not a finite number")]
    NonFinite {
        /// 0-based sample index.
        sample: usize,
        /// The value.
        value: f64,
    },
    /// A non-finite sample in a data channel.
    #[error(
        "channel {channel} (0-based): sample {sample} (0-based) is {value}, not a finite number"
    )]
    NonFiniteData {
        /// 0-based channel.
        channel: usize,
        /// 0-based sample index.
        sample: usize,
        /// The value.
        value: f64,
    },
    /// A speed that is not positive.
    #[error("the speed at sample {sample} (0-based) is {rpm} rpm; speeds must be above 0")]
    NonPositiveSpeed {
        /// 0-based sample index.
        sample: usize,
        /// The speed, rpm.
        rpm: f64,
    },
    /// A count that must be at least 1 is 0, or a quantity that must be positive is not.
    #[error("{what} must be positive, got {value}")]
    NotPositive {
        /// What the quantity is ("the pulses per revolution", "the rpm step").
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// Channels of unequal length.
    #[error("channel {channel} has {got} samples, the speed {expected}")]
    Length {
        /// 0-based channel.
        channel: usize,
        /// Samples of the speed.
        expected: usize,
        /// Samples of the channel.
        got: usize,
    },
    /// Too short a record for the analysis asked.
    #[error("the record holds {got} samples; at least {needed} are needed")]
    TooShort {
        /// Samples needed.
        needed: usize,
        /// Samples there.
        got: usize,
    },
    /// The rpm range has its low end above its high end.
    #[error("the rpm range {lo}:{hi} is empty")]
    EmptyRange {
        /// Low end, rpm.
        lo: f64,
        /// High end, rpm.
        hi: f64,
    },
    /// More rpm bins than can be written.
    #[error("{bins} rpm bins are too many (at most {max})")]
    TooManyBins {
        /// Bins asked.
        bins: usize,
        /// The limit.
        max: usize,
    },
    /// An order that cannot be resolved by the angle sampling.
    #[error("order {order} is above the resampled Nyquist order {nyquist}")]
    OrderAboveNyquist {
        /// The order asked.
        order: f64,
        /// Half the samples per revolution.
        nyquist: f64,
    },
    /// The Welch estimator's error.
    #[error(transparent)]
    Spectral(#[from] miso_spectral::SpectralError),
}

/// What the crate returns.
pub type Result<T, E = OrderError> = std::result::Result<T, E>;

pub(crate) fn positive(what: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(OrderError::NotPositive { what, value })
    }
}

/// Check every channel is as long as the speed and finite.
pub(crate) fn check_channels(channels: &[&[f64]], len: usize) -> Result<()> {
    use rayon::prelude::*;
    for (channel, data) in channels.iter().enumerate() {
        if data.len() != len {
            return Err(OrderError::Length {
                channel,
                expected: len,
                got: data.len(),
            });
        }
    }
    // The channels on every thread; the first channel's error is the one returned.
    let first_bad: Vec<Option<usize>> = channels
        .par_iter()
        .map(|data| miso_spectral::first_non_finite(data))
        .collect();
    for (channel, (bad, data)) in first_bad.into_iter().zip(channels).enumerate() {
        if let Some(sample) = bad {
            return Err(OrderError::NonFiniteData {
                channel,
                sample,
                value: data[sample],
            });
        }
    }
    Ok(())
}

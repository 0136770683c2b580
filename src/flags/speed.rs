//! The speed flags of `spectral rpm-map` and `spectral orders`: a speed channel in rpm, or a
//! tacho with its pulses per revolution, turned into [`miso_orders::Speed`].

use anyhow::{bail, Result};
use clap::Args;

/// Where the engine speed comes from.
#[derive(Args, Debug, Clone)]
pub struct SpeedOptions {
    /// A channel holding the speed in rpm (name or 1-based index).
    #[arg(
        long,
        value_name = "CH",
        help_heading = "Speed",
        conflicts_with = "tacho"
    )]
    pub rpm: Option<String>,

    /// A tacho channel: rising-edge crossings of --tacho-level, interpolated between
    /// samples; the speed from successive crossings, interpolated to every sample.
    #[arg(
        long,
        value_name = "CH",
        help_heading = "Speed",
        requires = "pulses_per_rev"
    )]
    pub tacho: Option<String>,

    /// Tacho pulses per revolution.
    #[arg(long, value_name = "N", help_heading = "Speed", requires = "tacho")]
    pub pulses_per_rev: Option<u32>,

    /// Tacho crossing level in the channel's unit [default: halfway between the tacho's
    /// smallest and largest values].
    #[arg(
        long,
        value_name = "V",
        help_heading = "Speed",
        requires = "tacho",
        allow_negative_numbers = true
    )]
    pub tacho_level: Option<f64>,
}

impl SpeedOptions {
    /// The speed channel's key and how to read it.
    pub fn source(&self) -> Result<(String, miso_orders::Speed)> {
        match (&self.rpm, &self.tacho) {
            (Some(channel), None) => Ok((channel.clone(), miso_orders::Speed::Rpm)),
            (None, Some(channel)) => {
                let pulses_per_rev = self.pulses_per_rev.unwrap_or(0);
                if pulses_per_rev == 0 {
                    bail!("--pulses-per-rev must be at least 1");
                }
                if let Some(level) = self.tacho_level {
                    if !level.is_finite() {
                        bail!("--tacho-level must be a finite number, got {level}");
                    }
                }
                Ok((
                    channel.clone(),
                    miso_orders::Speed::Tacho {
                        pulses_per_rev,
                        level: self.tacho_level,
                    },
                ))
            }
            _ => bail!("give the speed: --rpm CH, or --tacho CH --pulses-per-rev N"),
        }
    }
}

/// `LO:HI` in rpm, both finite, `LO ≤ HI`.
pub fn parse_rpm_range(text: &str) -> Result<(f64, f64)> {
    let parsed = text
        .split_once(':')
        .and_then(|(a, b)| Some((a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?)));
    match parsed {
        Some((lo, hi)) if lo.is_finite() && hi.is_finite() && lo <= hi => Ok((lo, hi)),
        _ => bail!("--rpm-range expects LO:HI in rpm with LO <= HI, got '{text}'"),
    }
}

/// A positive rpm step.
pub fn check_rpm_step(step: f64) -> Result<f64> {
    if step.is_finite() && step > 0.0 {
        Ok(step)
    } else {
        bail!("--rpm-step must be a positive number of rpm, got {step}")
    }
}

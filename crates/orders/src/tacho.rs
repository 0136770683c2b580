//! The engine speed at every sample, from a tacho or a speed channel.

use crate::{positive, OrderError, Result};

/// Speed in rpm at every sample of the tacho `x` (sampled at `fs` Hz, `pulses_per_rev`
/// pulses per revolution), from its rising-edge crossings of `level` (default: halfway
/// between the tacho's smallest and largest values).
///
/// A crossing between samples `n − 1` and `n` (`x[n−1] < L ≤ x[n]`) is placed by linear
/// interpolation at `t_k = (n − 1 + (L − x[n−1])/(x[n] − x[n−1]))/fs`. Successive crossings
/// give the mean speed between them,
///
/// ```text
/// rpm_k = 60 / (pulses_per_rev · (t_{k+1} − t_k))    at   (t_k + t_{k+1}) / 2,
/// ```
///
/// which for a speed linear in time is exactly the speed at that midpoint; the speed at each
/// sample is interpolated linearly between the midpoints and held at the first and last one
/// before and after them.
///
/// Errors: a non-finite sample ([`OrderError::NonFinite`]), a constant tacho
/// ([`OrderError::ConstantTacho`]), fewer than two crossings ([`OrderError::TooFewPulses`]).
///
/// ```
/// use miso_orders::{tacho_rpm, OrderError};
/// let x: Vec<f64> = (0..1000).map(|n| if n % 100 < 10 { 5.0 } else { 0.0 }).collect();
/// // 2 pulses per revolution, a pulse every 0.1 s: 5 rev/s, 300 rpm.
/// let rpm = tacho_rpm(&x, 1000.0, 2, None).unwrap();
/// assert!(rpm.iter().all(|r| (r - 300.0).abs() < 1e-9));
/// assert!(matches!(tacho_rpm(&[1.0; 50], 1000.0, 1, None), Err(OrderError::ConstantTacho { .. })));
/// ```
pub fn tacho_rpm(x: &[f64], fs: f64, pulses_per_rev: u32, level: Option<f64>) -> Result<Vec<f64>> {
    positive("the sampling rate", fs)?;
    positive("the pulses per revolution", f64::from(pulses_per_rev))?;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (sample, &value) in x.iter().enumerate() {
        if !value.is_finite() {
            return Err(OrderError::NonFinite { sample, value });
        }
        lo = lo.min(value);
        hi = hi.max(value);
    }
    if x.is_empty() {
        return Err(OrderError::TooFewPulses {
            needed: 2,
            got: 0,
            level: level.unwrap_or(f64::NAN),
        });
    }
    if lo == hi {
        return Err(OrderError::ConstantTacho { value: lo });
    }
    let level = level.unwrap_or(0.5 * (lo + hi));
    if !level.is_finite() {
        return Err(OrderError::NonFinite {
            sample: 0,
            value: level,
        });
    }
    let crossings = rising_crossings(x, level);
    if crossings.len() < 2 {
        return Err(OrderError::TooFewPulses {
            needed: 2,
            got: crossings.len(),
            level,
        });
    }
    // Mean speed between successive crossings, at their midpoints (in samples).
    let scale = 60.0 * fs / f64::from(pulses_per_rev);
    let points: Vec<(f64, f64)> = crossings
        .windows(2)
        .map(|c| (0.5 * (c[0] + c[1]), scale / (c[1] - c[0])))
        .collect();
    Ok(interpolate(&points, x.len()))
}

/// Rising crossings of `level` (`x[n−1] < level ≤ x[n]`), in fractional samples.
fn rising_crossings(x: &[f64], level: f64) -> Vec<f64> {
    let mut out = Vec::new();
    for n in 1..x.len() {
        let (a, b) = (x[n - 1], x[n]);
        if a < level && b >= level {
            out.push((n - 1) as f64 + (level - a) / (b - a));
        }
    }
    out
}

/// Values at samples `0..len` linear between `points` (`(position, value)`, positions
/// increasing), held outside them.
fn interpolate(points: &[(f64, f64)], len: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(len);
    let mut k = 0;
    for n in 0..len {
        let t = n as f64;
        while k + 1 < points.len() && points[k + 1].0 <= t {
            k += 1;
        }
        let (t0, v0) = points[k];
        let value = match points.get(k + 1) {
            Some(&(t1, v1)) if t > t0 => v0 + (v1 - v0) * (t - t0) / (t1 - t0),
            _ => v0,
        };
        out.push(value);
    }
    out
}

/// Check a speed channel: every sample finite and above 0 rpm.
///
/// ```
/// use miso_orders::{check_rpm, OrderError};
/// assert!(check_rpm(&[800.0, 810.0]).is_ok());
/// assert_eq!(
///     check_rpm(&[800.0, 0.0]),
///     Err(OrderError::NonPositiveSpeed { sample: 1, rpm: 0.0 })
/// );
/// ```
pub fn check_rpm(rpm: &[f64]) -> Result<()> {
    for (sample, &value) in rpm.iter().enumerate() {
        if !value.is_finite() {
            return Err(OrderError::NonFinite { sample, value });
        }
        if value <= 0.0 {
            return Err(OrderError::NonPositiveSpeed { sample, rpm: value });
        }
    }
    if rpm.is_empty() {
        return Err(OrderError::TooShort { needed: 1, got: 0 });
    }
    Ok(())
}

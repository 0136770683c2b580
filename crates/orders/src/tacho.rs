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
    let mut range = TachoRange::new();
    range.push(x);
    let level = range.level(level)?;
    let mut crossings = Crossings::new(level);
    crossings.push(x);
    let curve = crossings.speed(fs, pulses_per_rev)?;
    Ok(curve.samples(x.len()))
}

/// The range of a tacho pushed in pieces and its first non-finite sample: what the
/// crossing level of [`tacho_rpm`] (by default halfway between the extremes) is checked and
/// chosen from, in one pass over the tacho however it arrives.
///
/// ```
/// use miso_orders::tacho::TachoRange;
/// let mut range = TachoRange::new();
/// range.push(&[0.0, 5.0]);
/// range.push(&[0.0]);
/// assert_eq!(range.level(None).unwrap(), 2.5);
/// assert_eq!(range.level(Some(1.0)).unwrap(), 1.0);
/// ```
#[derive(Debug, Clone)]
pub struct TachoRange {
    lo: f64,
    hi: f64,
    samples: usize,
    non_finite: Option<OrderError>,
}

impl Default for TachoRange {
    fn default() -> Self {
        Self::new()
    }
}

impl TachoRange {
    /// Nothing pushed yet.
    pub fn new() -> Self {
        TachoRange {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
            samples: 0,
            non_finite: None,
        }
    }

    /// The next samples of the tacho.
    pub fn push(&mut self, piece: &[f64]) {
        if self.non_finite.is_none() {
            if let Some(n) = miso_spectral::first_non_finite(piece) {
                self.non_finite = Some(OrderError::NonFinite {
                    sample: self.samples + n,
                    value: piece[n],
                });
            }
        }
        for &value in piece {
            self.lo = self.lo.min(value);
            self.hi = self.hi.max(value);
        }
        self.samples += piece.len();
    }

    /// The first non-finite sample pushed ([`OrderError::NonFinite`]), if any.
    pub fn check_finite(&self) -> Result<()> {
        match &self.non_finite {
            Some(error) => Err(error.clone()),
            None => Ok(()),
        }
    }

    /// The crossing level: `given`, or halfway between the extremes. Errors: a non-finite
    /// sample, no samples ([`OrderError::TooFewPulses`]), a constant tacho
    /// ([`OrderError::ConstantTacho`]), a level that is not finite.
    pub fn level(&self, given: Option<f64>) -> Result<f64> {
        self.check_finite()?;
        if self.samples == 0 {
            return Err(OrderError::TooFewPulses {
                needed: 2,
                got: 0,
                level: given.unwrap_or(f64::NAN),
            });
        }
        if self.lo == self.hi {
            return Err(OrderError::ConstantTacho { value: self.lo });
        }
        let level = given.unwrap_or(0.5 * (self.lo + self.hi));
        if !level.is_finite() {
            return Err(OrderError::NonFinite {
                sample: 0,
                value: level,
            });
        }
        Ok(level)
    }
}

/// Rising crossings of a level (`x[n−1] < level ≤ x[n]`) found in a channel pushed in
/// pieces, in fractional samples of the whole channel: the first pass of a streamed speed.
///
/// ```
/// use miso_orders::tacho::Crossings;
/// let x: Vec<f64> = (0..1000).map(|n| if n % 100 < 10 { 5.0 } else { 0.0 }).collect();
/// let mut crossings = Crossings::new(2.5);
/// for piece in x.chunks(77) {
///     crossings.push(piece);
/// }
/// assert_eq!(crossings.positions()[..2], [99.5, 199.5]);
/// ```
#[derive(Debug, Clone)]
pub struct Crossings {
    level: f64,
    previous: Option<f64>,
    samples: usize,
    positions: Vec<f64>,
}

impl Crossings {
    /// No samples yet; crossings of `level`.
    pub fn new(level: f64) -> Self {
        Self {
            level,
            previous: None,
            samples: 0,
            positions: Vec::new(),
        }
    }

    /// The next samples of the channel.
    pub fn push(&mut self, x: &[f64]) {
        let level = self.level;
        for &b in x {
            if let Some(a) = self.previous {
                if a < level && b >= level {
                    self.positions
                        .push((self.samples - 1) as f64 + (level - a) / (b - a));
                }
            }
            self.previous = Some(b);
            self.samples += 1;
        }
    }

    /// The crossings so far, fractional samples.
    pub fn positions(&self) -> &[f64] {
        &self.positions
    }

    /// The speed between successive crossings (see [`tacho_rpm`]), at `fs` Hz with
    /// `pulses_per_rev` pulses per revolution; fewer than two crossings is
    /// [`OrderError::TooFewPulses`].
    pub fn speed(&self, fs: f64, pulses_per_rev: u32) -> Result<SpeedCurve> {
        positive("the sampling rate", fs)?;
        positive("the pulses per revolution", f64::from(pulses_per_rev))?;
        if self.positions.len() < 2 {
            return Err(OrderError::TooFewPulses {
                needed: 2,
                got: self.positions.len(),
                level: self.level,
            });
        }
        // Mean speed between successive crossings, at their midpoints (in samples).
        let scale = 60.0 * fs / f64::from(pulses_per_rev);
        let points = self
            .positions
            .windows(2)
            .map(|c| (0.5 * (c[0] + c[1]), scale / (c[1] - c[0])))
            .collect();
        Ok(SpeedCurve { points })
    }
}

/// The speed of a tacho as a curve: linear between the midpoints of successive crossings,
/// held before the first and after the last ([`tacho_rpm`]).
#[derive(Debug, Clone)]
pub struct SpeedCurve {
    points: Vec<(f64, f64)>,
}

impl SpeedCurve {
    /// A reader of the curve at increasing sample positions.
    pub fn cursor(&self) -> SpeedCursor<'_> {
        SpeedCursor {
            points: &self.points,
            k: 0,
        }
    }

    /// The speed at the samples `0 .. len`, rpm: [`SpeedCursor::at`] of each, in pieces on
    /// all threads (a cursor's value at a position does not depend on where it started).
    pub fn samples(&self, len: usize) -> Vec<f64> {
        use rayon::prelude::*;
        const PIECE: usize = 1 << 16;
        let mut rpm = vec![0.0; len];
        rpm.par_chunks_mut(PIECE)
            .enumerate()
            .for_each(|(piece, values)| {
                let mut cursor = self.cursor();
                let first = piece * PIECE;
                for (n, value) in values.iter_mut().enumerate() {
                    *value = cursor.at((first + n) as f64);
                }
            });
        rpm
    }
}

/// Reads a [`SpeedCurve`] at increasing positions, in constant time per position.
#[derive(Debug, Clone)]
pub struct SpeedCursor<'a> {
    points: &'a [(f64, f64)],
    k: usize,
}

impl SpeedCursor<'_> {
    /// The speed, rpm, at sample position `t` (not below the previous one asked).
    pub fn at(&mut self, t: f64) -> f64 {
        let points = self.points;
        while self.k + 1 < points.len() && points[self.k + 1].0 <= t {
            self.k += 1;
        }
        let (t0, v0) = points[self.k];
        match points.get(self.k + 1) {
            Some(&(t1, v1)) if t > t0 => v0 + (v1 - v0) * (t - t0) / (t1 - t0),
            _ => v0,
        }
    }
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

//! Streaming band-limited resampling, to bring channels recorded at different rates (MDF 4
//! channel groups at 1000 and 500 Hz, say) to one common rate.
//!
//! A [`Resampler`] converts one channel from `from_hz` to `to_hz`. Samples go in with
//! [`push`](Resampler::push), in chunks of any size, and the output samples they complete come
//! out at once; [`finish`](Resampler::finish) flushes the tail. Memory stays constant whatever
//! the length of the channel: the filter table and a window of input a little longer than the
//! filter. [`output_len`] tells the output's length in advance.
//!
//! # Alignment and length
//!
//! Output sample `k` is the band-limited input evaluated at time `k / to_hz` on the input's own
//! time axis, where input sample `i` is at `i / from_hz`. The first output sample is at
//! `t = 0`, like the first input sample: the filter's delay is compensated exactly, so channels
//! resampled from different rates line up sample by sample, in phase. The input is taken as
//! zero before its first and after its last sample, so the first and last half filter length
//! ([`Resampler::filter_len`] / 2 input samples) of the output feel that edge.
//!
//! The output has `floor(n_in * to_hz / from_hz)` samples for `n_in` input samples: those at
//! `t = k / to_hz < duration`, `duration = n_in / from_hz`, that leave a whole output period
//! inside it (1000 samples at 1000 Hz give 480 at 480 Hz, 999 give 479). The count and the
//! positions are exact integer arithmetic when both rates are whole numbers of Hz (below
//! 2^32); otherwise they are computed in `f64`.
//!
//! When `from_hz == to_hz` the samples pass through bit for bit.
//!
//! # Shifted in time
//!
//! [`Resampler::shifted`] also moves the output grid along the input's time axis: output
//! sample `k` is the band-limited input at input position `k * from_hz / to_hz + shift`
//! (`shift` in input samples, of any sign and size), with the same filter, even when the
//! rates are equal. This is how channels whose first samples were taken at different times
//! are brought onto one channel's time grid. The output still has
//! `floor(n_in * to_hz / from_hz)` samples; those whose filter reaches past either end of
//! the input (see [`Resampler::lost_at_ends`]) feel the zeros there.
//!
//! # The filter
//!
//! A windowed sinc: a squared Blackman–Harris window, a cutoff (half amplitude) at 0.95 of the
//! lower of the two Nyquist frequencies, about 320 taps per sample period of the lower rate
//! (rounded up to a multiple of 8), evaluated by cubic interpolation from a table of at least
//! 128 points per lower-rate period. It is built and evaluated with the sinc interpolator of
//! the `rubato` crate (its `sinc_interpolator` module: the table and the SIMD dot products
//! behind its sinc resampler). Everything scales with the lower rate, so the response is the
//! same, relative to the lower Nyquist frequency `f_N = min(from_hz, to_hz) / 2`, for any
//! pair of rates. Measured by this crate's tests (`tests/resample.rs`) at 1000 → 480,
//! 48000 → 44100, 44100 → 48000 and 500 → 1000 Hz:
//!
//! | | frequency | gain |
//! | --- | --- | --- |
//! | passband | 0 to 0.9 `f_N` | within ±0.001 dB (measured within 2e-7 dB); phase within 1e-9 rad |
//! | transition | 0.92 / 0.95 / 0.985 / 0.995 `f_N` | −0.004 / −6.02 / −90 / −145 dB |
//! | stopband | `f_N` and above | at least 140 dB down (measured 158 dB or more) |
//!
//! When downsampling, the stopband is what would alias into the output; when upsampling, it
//! holds the images of the input spectrum (above the input's Nyquist frequency), which are as
//! far down. Within the passband the output matches the ideal band-limited signal to about
//! 1e-11 of full scale at low frequencies and 2e-8 (−155 dB) near 0.9 `f_N`.
//!
//! The filter is linear-phase with a delay of half its length, about 160 samples of the lower
//! rate (at 1000 → 480 Hz, 336 input samples: 0.336 s). That delay is compensated, not added: it
//! only means that [`push`](Resampler::push) hands out an output sample once the input has
//! run about that far past it. The cost is 4 dot products of the filter length per output
//! sample (1280 multiply-adds per lower-rate sample).
//!
//! The filter table takes `8 × taps × points` bytes: 330 kB for upsampling and for
//! downsampling by up to 8, growing to 10.5 MB at the largest downsampling factor.
//!
//! The two rates may differ by a factor of up to [`MAX_RATIO`] either way; others, and rates
//! that are not positive finite numbers, are a [`RateError`].
//!
//! # Why not rubato's resamplers themselves
//!
//! rubato's `Async` sinc resampler steps its read position by accumulating `1 / ratio` and
//! reports its delay as a whole number of output samples, which cannot express the fractional
//! delay of a ratio like 0.48; its `Fft` resampler takes whole-number rates only and ties its
//! filter to its block size. Driving the interpolator at positions computed from `k` itself
//! gives the exact alignment and length above and makes the output independent of how the
//! input is chunked: any chunking gives the same bits. (rubato picks AVX, SSE or plain code at
//! run time, so two machines may differ in the last bits.)

use crate::error::{ErrorKind, ReadError};
use rubato::interpolation::{get_nearest_times_4, interp_cubic};
use rubato::sinc_interpolator::{make_interpolator, AnyInterpolator, SincInterpolator};
use rubato::WindowFunction;
use std::fmt;
use std::path::Path;

/// The largest conversion factor either way: `to_hz / from_hz` must lie in
/// `[1 / MAX_RATIO, MAX_RATIO]`. Beyond it the filter (whose length grows with the
/// downsampling factor) gets too long to be worth it.
pub const MAX_RATIO: f64 = 256.0;

/// The largest shift [`Resampler::shifted`] takes, in input samples (2^52: every whole
/// number of samples up to it is exact in `f64`).
const MAX_SHIFT: f64 = 4_503_599_627_370_496.0;

/// Filter taps per sample of the lower of the two rates (rounded up to a multiple of 8).
const TAPS_PER_LOW_SAMPLE: f64 = 320.0;
/// The window applied to the sinc.
const WINDOW: WindowFunction = WindowFunction::BlackmanHarris2;
/// The sinc's cutoff (its half-amplitude point), relative to the lower Nyquist frequency.
const CUTOFF: f32 = 0.95;
/// Points of the oversampled filter table per sample of the lower rate.
const TABLE_POINTS_PER_LOW_SAMPLE: f64 = 128.0;
/// The fewest table points per input sample (the 4-point cubic stencil needs at least 3).
const MIN_TABLE_POINTS: usize = 16;
/// Input samples kept beyond what the next output needs before the buffer is compacted.
const COMPACT_SLACK: usize = 4096;

/// A rate that [`Resampler::new`] refuses.
#[derive(Debug, Clone, PartialEq)]
pub enum RateError {
    /// A rate is zero, negative, NaN or infinite.
    BadRate {
        /// Which rate: `"input"` or `"output"`.
        which: &'static str,
        /// The rate given, in Hz.
        hz: f64,
    },
    /// The two rates differ by more than [`MAX_RATIO`] either way.
    RatioOutOfRange {
        /// The input rate, in Hz.
        from_hz: f64,
        /// The output rate, in Hz.
        to_hz: f64,
    },
    /// A shift of the output grid that is not finite or beyond 2^52 input samples.
    BadShift {
        /// The shift given, in input samples.
        samples: f64,
    },
}

impl fmt::Display for RateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RateError::BadRate { which, hz } => write!(
                f,
                "cannot resample: the {which} rate {hz} Hz is not a positive finite number"
            ),
            RateError::RatioOutOfRange { from_hz, to_hz } => write!(
                f,
                "cannot resample from {from_hz} Hz to {to_hz} Hz: the rates may differ by a factor of at most {MAX_RATIO}"
            ),
            RateError::BadShift { samples } => write!(
                f,
                "cannot shift a channel by {samples} samples: the shift must be finite and at most 2^52 samples"
            ),
        }
    }
}

impl std::error::Error for RateError {}

impl RateError {
    /// The error as a reader reports it: an [`ErrorKind::Option`] about `file` as a whole.
    pub fn into_read_error(self, file: &Path) -> ReadError {
        ReadError::file(file, ErrorKind::Option(self.to_string()))
    }
}

/// Checks both rates and their ratio; the ratio `to_hz / from_hz` on success.
fn check_rates(from_hz: f64, to_hz: f64) -> Result<f64, RateError> {
    for (which, hz) in [("input", from_hz), ("output", to_hz)] {
        if !(hz.is_finite() && hz > 0.0) {
            return Err(RateError::BadRate { which, hz });
        }
    }
    let ratio = to_hz / from_hz;
    // A ratio that overflows or underflows lands outside the range too.
    if !(ratio.is_finite() && (1.0 / MAX_RATIO..=MAX_RATIO).contains(&ratio)) {
        return Err(RateError::RatioOutOfRange { from_hz, to_hz });
    }
    Ok(ratio)
}

/// Both rates as integers, if they are whole numbers of Hz that fit 32 bits.
fn integer_rates(from_hz: f64, to_hz: f64) -> Option<(u64, u64)> {
    let whole =
        |hz: f64| (hz.fract() == 0.0 && hz >= 1.0 && hz <= u32::MAX as f64).then_some(hz as u64);
    Some((whole(from_hz)?, whole(to_hz)?))
}

fn gcd(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// The number of output samples that `input_len` input samples at `from_hz` give at `to_hz`:
/// `floor(input_len * to_hz / from_hz)`, i.e. the output samples whose times `k / to_hz` fall
/// before the input's duration `input_len / from_hz` and leave a whole output period in it.
///
/// The count is exact when both rates are whole numbers of Hz (below 2^32); otherwise it is
/// computed in `f64`. It is `input_len` when the rates are equal, and 0 for rates that
/// [`Resampler::new`] refuses. [`Resampler::push`] and [`Resampler::finish`] together produce
/// exactly this many samples.
pub fn output_len(input_len: u64, from_hz: f64, to_hz: f64) -> u64 {
    if check_rates(from_hz, to_hz).is_err() {
        return 0;
    }
    if from_hz == to_hz {
        return input_len;
    }
    match integer_rates(from_hz, to_hz) {
        Some((from, to)) => {
            // input_len < 2^64 and to < 2^32: the product fits in u128.
            let n = input_len as u128 * to as u128 / from as u128;
            u64::try_from(n).unwrap_or(u64::MAX)
        }
        // The cast saturates.
        None => (input_len as f64 * to_hz / from_hz).floor() as u64,
    }
}

/// Where on the input's sample axis output sample `k` lies: `k * from_hz / to_hz`.
#[derive(Debug, Clone, Copy)]
enum Step {
    /// Whole-Hz rates: the position is `k * num / den` exactly (the reduced rate fraction).
    Exact { num: u64, den: u64 },
    /// Other rates: `k * step` in `f64`.
    Float { step: f64 },
}

impl Step {
    /// Output `k`'s input position, split into its floor and its fraction in `[0, 1)`.
    fn position(self, k: u64) -> (i64, f64) {
        match self {
            Step::Exact { num, den } => {
                let p = k as u128 * num as u128;
                let int = (p / den as u128) as i64;
                let frac = (p % den as u128) as f64 / den as f64;
                (int, frac)
            }
            Step::Float { step } => {
                let p = k as f64 * step;
                let int = p.floor();
                (int as i64, (p - int).clamp(0.0, 1.0 - f64::EPSILON / 2.0))
            }
        }
    }
}

/// The sinc filter and the sliding window of input it reads.
struct Sinc {
    interpolator: AnyInterpolator<f64>,
    /// Filter length in input samples (`N`).
    taps: usize,
    /// Table points per input sample (`F`).
    table_points: usize,
    step: Step,
    /// The next output sample to compute.
    next_out: u64,
    /// Input samples pushed since the start (or the last `finish`).
    n_in: u64,
    /// Input samples from absolute index `buf_start` on; indices below 0 are the zeros before
    /// the signal.
    buf: Vec<f64>,
    buf_start: i64,
    /// The output grid's shift along the input axis, in input samples: its floor and its
    /// fraction in `[0, 1)`.
    shift: (i64, f64),
}

impl Sinc {
    fn new(from_hz: f64, to_hz: f64, ratio: f64, shift: (i64, f64)) -> Sinc {
        // Everything is scaled to the lower rate: downsampling by `ratio` needs a filter
        // `1 / ratio` times longer (in input samples) for the same transition band.
        let low = ratio.min(1.0);
        let taps = ((TAPS_PER_LOW_SAMPLE / low).ceil() as usize).next_multiple_of(8);
        let table_points =
            ((TABLE_POINTS_PER_LOW_SAMPLE * low).ceil() as usize).max(MIN_TABLE_POINTS);
        // rubato scales the cutoff by the ratio when downsampling, so it is given relative to
        // the lower Nyquist frequency.
        let interpolator =
            make_interpolator::<f64>(taps, ratio, Some(CUTOFF), table_points, WINDOW);
        debug_assert_eq!(interpolator.nbr_points(), taps);
        debug_assert_eq!(interpolator.nbr_sincs(), table_points);
        let step = match integer_rates(from_hz, to_hz) {
            Some((from, to)) => {
                let g = gcd(from, to);
                Step::Exact {
                    num: from / g,
                    den: to / g,
                }
            }
            None => Step::Float {
                step: from_hz / to_hz,
            },
        };
        let mut sinc = Sinc {
            interpolator,
            taps,
            table_points,
            step,
            next_out: 0,
            n_in: 0,
            buf: Vec::new(),
            buf_start: 0,
            shift,
        };
        sinc.reset();
        sinc
    }

    /// Back to the start: no input seen, the zeros before the signal in the buffer.
    fn reset(&mut self) {
        self.next_out = 0;
        self.n_in = 0;
        self.buf.clear();
        self.buf.resize(self.taps + 2, 0.0);
        self.buf_start = -(self.taps as i64 + 2);
    }

    /// The filter's first table index for output `k` and the fraction within it: the table
    /// row read at table index `i` and row `s` is centred on input position
    /// `i + taps/2 - 1 + (s + 1)/table_points`, so output `k` at position `p` starts at
    /// `t = p - taps/2 + 1 - 1/table_points`, returned as its floor and fraction.
    fn start(&self, k: u64) -> (i64, f64) {
        let (int, frac) = self.step.position(k);
        let (int, frac) = match frac + self.shift.1 {
            f if f >= 1.0 => (int + self.shift.0 + 1, f - 1.0),
            f => (int + self.shift.0, f),
        };
        let base = int - self.taps as i64 / 2 + 1;
        let g = frac - 1.0 / self.table_points as f64;
        if g >= 0.0 {
            (base, g)
        } else if g + 1.0 < 1.0 {
            (base - 1, g + 1.0)
        } else {
            // g was below zero by less than the rounding of 1 + g.
            (base, 0.0)
        }
    }

    /// Computes every output that the buffered input allows, up to (not including) `limit`.
    fn run(&mut self, limit: u64, out: &mut Vec<f64>) {
        let end = self.buf_start + self.buf.len() as i64;
        let factor = self.table_points as isize;
        let mut nearest = [(0isize, 0isize); 4];
        while self.next_out < limit {
            let (t_int, t_frac) = self.start(self.next_out);
            // Wholly before the buffered zeros (a grid shifted to before the signal): zero.
            if t_int - 1 < self.buf_start {
                out.push(0.0);
                self.next_out += 1;
                continue;
            }
            // The 4-point stencil reaches table indices t_int - 1 ..= t_int + 1, and each
            // reads `taps` samples (and rubato checks one more is there).
            if t_int + 1 + self.taps as i64 + 1 > end {
                break;
            }
            get_nearest_times_4(t_frac, factor, &mut nearest);
            let rel = t_int - self.buf_start;
            let mut points = [0.0; 4];
            for (p, &(i, s)) in points.iter_mut().zip(&nearest) {
                let index = (rel + i as i64) as usize;
                *p = self
                    .interpolator
                    .get_sinc_interpolated(&self.buf, index, s as usize);
            }
            let x = t_frac * factor as f64 - (t_frac * factor as f64).floor();
            out.push(interp_cubic(x, &points));
            self.next_out += 1;
        }
        // Drop what no later output reads, once there is enough of it to be worth a move.
        let (t_int, _) = self.start(self.next_out);
        let dead = (t_int - 1 - self.buf_start).max(0) as usize;
        if dead > self.taps + COMPACT_SLACK {
            self.buf.drain(..dead);
            self.buf_start += dead as i64;
        }
    }
}

/// A streaming band-limited resampler for one channel, from `from_hz` to `to_hz`.
///
/// Feed it the channel's samples in chunks of any size with [`push`](Resampler::push), then
/// call [`finish`](Resampler::finish) once. See the [module documentation](self) for the
/// filter, the alignment and the output length.
pub struct Resampler {
    from_hz: f64,
    to_hz: f64,
    /// `None` when the rates are equal: samples pass through untouched.
    sinc: Option<Box<Sinc>>,
}

impl fmt::Debug for Resampler {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut d = f.debug_struct("Resampler");
        d.field("from_hz", &self.from_hz)
            .field("to_hz", &self.to_hz);
        if let Some(sinc) = &self.sinc {
            d.field("taps", &sinc.taps)
                .field("table_points", &sinc.table_points)
                .field("step", &sinc.step);
        }
        d.finish()
    }
}

impl Resampler {
    /// A resampler from `from_hz` to `to_hz`. Both must be positive and finite, and neither
    /// more than [`MAX_RATIO`] times the other.
    pub fn new(from_hz: f64, to_hz: f64) -> Result<Resampler, RateError> {
        let ratio = check_rates(from_hz, to_hz)?;
        let sinc = (from_hz != to_hz).then(|| Box::new(Sinc::new(from_hz, to_hz, ratio, (0, 0.0))));
        Ok(Resampler {
            from_hz,
            to_hz,
            sinc,
        })
    }

    /// A resampler from `from_hz` to `to_hz` whose output grid is shifted by `shift` input
    /// samples: output sample `k` is the band-limited input at input position
    /// `k * from_hz / to_hz + shift`. The filter is always applied, also when the rates are
    /// equal (then with the response of a conversion at that rate). The rates are checked as
    /// by [`new`](Self::new); a `shift` that is not finite or exceeds 2^52 input samples is
    /// refused as well ([`RateError::BadShift`]).
    ///
    /// A channel whose first sample was taken `d` seconds after the reference grid's first
    /// sample is brought onto that grid with `shift = -d * from_hz`.
    pub fn shifted(from_hz: f64, to_hz: f64, shift: f64) -> Result<Resampler, RateError> {
        let ratio = check_rates(from_hz, to_hz)?;
        if !(shift.is_finite() && shift.abs() <= MAX_SHIFT) {
            return Err(RateError::BadShift { samples: shift });
        }
        let int = shift.floor();
        let frac = (shift - int).clamp(0.0, 1.0 - f64::EPSILON / 2.0);
        let sinc = Sinc::new(from_hz, to_hz, ratio, (int as i64, frac));
        Ok(Resampler {
            from_hz,
            to_hz,
            sinc: Some(Box::new(sinc)),
        })
    }

    /// How many output samples at the start and at the end of a channel may read the zeros
    /// outside it: those whose filter (the input positions within [`filter_len`](Self::filter_len)
    /// / 2 + 2 samples of the output's position) reaches before the first or past the last
    /// input sample. Both are bounds that hold for any input length: the count at the end
    /// is at most one more than for the actual length. `(0, 0)` when the rates are equal and
    /// nothing is shifted (the samples pass through).
    ///
    /// With `h = filter_len / 2 + 2`, `s = from_hz / to_hz` and the shift `d`:
    /// `lead = max(0, ceil((h - d) / s))` and `tail = max(0, ceil((h + 1 + d) / s))`. At
    /// 1000 Hz and no change of rate (`filter_len` 320): 162 samples minus the shift at
    /// the start, 163 plus the shift at the end.
    pub fn lost_at_ends(&self) -> (u64, u64) {
        let Some(sinc) = &self.sinc else {
            return (0, 0);
        };
        let h = (sinc.taps / 2 + 2) as f64;
        let s = self.from_hz / self.to_hz;
        let d = sinc.shift.0 as f64 + sinc.shift.1;
        let count = |x: f64| (x / s).ceil().max(0.0) as u64;
        (count(h - d), count(h + 1.0 + d))
    }

    /// The input rate, in Hz.
    pub fn from_hz(&self) -> f64 {
        self.from_hz
    }

    /// The output rate, in Hz.
    pub fn to_hz(&self) -> f64 {
        self.to_hz
    }

    /// The filter's length in input samples (0 when the rates are equal): how far the edges
    /// of the output feel the zeros before and after the signal, half of it on each side.
    pub fn filter_len(&self) -> usize {
        self.sinc.as_ref().map_or(0, |s| s.taps)
    }

    /// Takes the next samples of the channel and appends to `out` the output samples that they
    /// complete. The output lags the input by about half the filter length until
    /// [`finish`](Resampler::finish) flushes the rest.
    pub fn push(&mut self, input: &[f64], out: &mut Vec<f64>) {
        match &mut self.sinc {
            None => out.extend_from_slice(input),
            Some(sinc) => {
                sinc.n_in += input.len() as u64;
                // Add the input in pieces so the buffer stays short whatever the chunk size.
                for piece in input.chunks(COMPACT_SLACK) {
                    sinc.buf.extend_from_slice(piece);
                    sinc.run(u64::MAX, out);
                }
            }
        }
    }

    /// Ends the channel: appends the remaining output samples (the input is taken as zero past
    /// its end), so that the whole output is [`output_len`] samples long. The resampler is then
    /// back at its start, ready for another channel at the same rates.
    pub fn finish(&mut self, out: &mut Vec<f64>) {
        if let Some(sinc) = &mut self.sinc {
            let total = output_len(sinc.n_in, self.from_hz, self.to_hz);
            while sinc.next_out < total {
                // Wholly past the signal (a grid shifted to after it): zeros.
                if sinc.start(sinc.next_out).0 - 1 > sinc.n_in as i64 {
                    out.resize(out.len() + (total - sinc.next_out) as usize, 0.0);
                    break;
                }
                let zeros = sinc.buf.len() + sinc.taps + 2;
                sinc.buf.resize(zeros, 0.0);
                sinc.run(total, out);
            }
            sinc.reset();
        }
    }
}

//! Saved and merged Welch estimates: [`WelchState`] and [`WelchAccumulator::merge`].

use super::{
    panel_segments, Detrend, Scaling, Welch, WelchAccumulator, WelchConfig, WelchSettings,
    MAX_FFT_LEN,
};
use crate::{SpectralError, Symmetry, Window};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};

mod reader;
use reader::Reader;

/// The layout version [`WelchState`] writes, and the only one it reads.
pub const STATE_FORMAT_VERSION: u32 = 2;

/// Sets of totals a state holds (`lanes`): one.
const LANES: usize = 1;

/// The first eight bytes of [`WelchState::to_bytes`].
pub const STATE_MAGIC: [u8; 8] = *b"MISOWLCH";

/// Sample rates within this relative distance count as the same when states are merged or
/// loaded: `|a − b| ≤ 1e-9 · max(|a|, |b|)`.
pub const SAMPLE_RATE_TOLERANCE: f64 = 1e-9;

/// Everything [`WelchAccumulator::finish`] needs, and everything a stream needs to go on: a
/// saved accumulator, for another process, another machine or later.
///
/// Made by [`WelchAccumulator::state`]; turned back into an accumulator by
/// [`WelchAccumulator::from_state`] (with a plan at hand) or [`WelchState::into_accumulator`]
/// (which makes the plan from [`WelchState::config`]). Saved as JSON
/// ([`to_json`](Self::to_json)) or in a compact binary form ([`to_bytes`](Self::to_bytes));
/// both give back every `f64` bit for bit. An accumulator restored from a state taken in the
/// middle of a stream and fed the rest of it finishes to the bits of the uninterrupted run.
///
/// Fields (format version 2; JSON keys are the field names):
///
/// - `format_version` (u32): [`STATE_FORMAT_VERSION`]; any other is
///   [`SpectralError::StateVersion`].
/// - `fs` (f64, Hz), `nperseg`, `noverlap`, `nfft` (u64 samples), `window` (`"hann"`, …,
///   `{"tukey": {"alpha": a}}`, `{"kaiser": {"beta": b}}`), `symmetry` (`"periodic"` or
///   `"symmetric"`), `detrend` (`"none"`, `"constant"`, `"linear"`), `scaling` (`"density"`
///   or `"spectrum"`): the settings, as [`WelchConfig`] takes them.
/// - `channels` (u64): `p ≥ 1`.
/// - `segments`, `samples` (u64): segments summed and samples per channel received, over all
///   the records merged in and the open one.
/// - `record_segments`, `record_samples` (u64): the same for the open record, the one
///   further pushes continue (`record_segments` is a multiple of the panel length
///   `k = max(32, ⌊p/4⌋)`).
/// - `lanes` (u64): number of sets of totals, 1 (version 1 kept 2).
/// - `sums` (f64 × `lanes · p(p+1)/2 · bins · 2`): the unscaled sums `Σ conj(X_i)·X_j`,
///   value `((lane · pairs + pair) · bins + k) · 2 + c` being the real (`c = 0`) or
///   imaginary (`c = 1`) part of pair `pair` (the pairs `i ≤ j` in row order: (0,0), (0,1),
///   …, (0,p−1), (1,1), …) at bin `k`, `bins = nfft/2 + 1`.
/// - `pending` (`p` lists of f64, all of length
///   `record_samples − record_segments · (nperseg − noverlap)`): the samples of the open
///   record not yet summed, channel by channel.
///
/// The binary form ([`to_bytes`](Self::to_bytes)) is, little-endian throughout:
///
/// ```text
/// offset  size     field
///      0  8        magic "MISOWLCH"
///      8  4        format_version u32
///     12  8        fs f64
///     20  8×3      nperseg, noverlap, nfft u64
///     44  1        window: 0 hann, 1 hamming, 2 blackman, 3 boxcar, 4 flattop, 5 tukey, 6 kaiser
///     45  8        window parameter f64 (tukey alpha, kaiser beta; 0 otherwise)
///     53  1        symmetry: 0 periodic, 1 symmetric
///     54  1        detrend: 0 none, 1 constant, 2 linear
///     55  1        scaling: 0 density, 1 spectrum
///     56  8×5      channels, segments, samples, record_segments, record_samples u64
///     96  8        lanes u64
///    104  8        n = number of sums u64
///    112  8n       sums f64, in the order above
///  112+8n 8        m = pending samples per channel u64
///         8·p·m    pending f64, channel 0's m samples, then channel 1's, …
/// ```
///
/// with nothing after. Lengths read from the bytes are checked against the bytes that are
/// there before anything is allocated, and the whole state is checked for consistency
/// (settings valid, sums and pending of the sizes the settings give, pending samples finite),
/// so corrupt input is an error, never a panic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WelchState {
    format_version: u32,
    fs: f64,
    nperseg: u64,
    noverlap: u64,
    nfft: u64,
    window: Window,
    symmetry: Symmetry,
    detrend: Detrend,
    scaling: Scaling,
    channels: u64,
    segments: u64,
    samples: u64,
    record_segments: u64,
    record_samples: u64,
    lanes: u64,
    sums: Vec<f64>,
    pending: Vec<Vec<f64>>,
}

/// The settings two estimates must share to be merged, in the order they are compared.
struct Key {
    fs: f64,
    window: Window,
    nperseg: usize,
    noverlap: usize,
    nfft: usize,
    detrend: Detrend,
    scaling: Scaling,
    symmetry: Symmetry,
    channels: usize,
}

impl Key {
    fn of(settings: &WelchSettings, channels: usize) -> Self {
        Key {
            fs: settings.fs,
            window: settings.window_kind,
            nperseg: settings.nperseg,
            noverlap: settings.noverlap,
            nfft: settings.nfft,
            detrend: settings.detrend,
            scaling: settings.scaling,
            symmetry: settings.symmetry,
            channels,
        }
    }

    /// The first setting that differs, as [`SpectralError::SettingsDiffer`].
    fn compare(&self, theirs: &Key) -> Result<(), SpectralError> {
        fn differ(what: &'static str, ours: impl ToString, theirs: impl ToString) -> SpectralError {
            SpectralError::SettingsDiffer {
                what,
                ours: ours.to_string(),
                theirs: theirs.to_string(),
            }
        }
        if self.window != theirs.window {
            return Err(differ("window", self.window, theirs.window));
        }
        for (what, ours, other) in [
            ("nperseg", self.nperseg, theirs.nperseg),
            ("noverlap", self.noverlap, theirs.noverlap),
            ("nfft", self.nfft, theirs.nfft),
        ] {
            if ours != other {
                return Err(differ(what, ours, other));
            }
        }
        if self.detrend != theirs.detrend {
            return Err(differ(
                "detrend",
                format!("{:?}", self.detrend),
                format!("{:?}", theirs.detrend),
            ));
        }
        if self.scaling != theirs.scaling {
            return Err(differ(
                "scaling",
                format!("{:?}", self.scaling),
                format!("{:?}", theirs.scaling),
            ));
        }
        if self.symmetry != theirs.symmetry {
            return Err(differ(
                "symmetry",
                format!("{:?}", self.symmetry),
                format!("{:?}", theirs.symmetry),
            ));
        }
        if self.channels != theirs.channels {
            return Err(differ("channels", self.channels, theirs.channels));
        }
        if !same_rate(self.fs, theirs.fs) {
            return Err(differ("sample rate", self.fs, theirs.fs));
        }
        Ok(())
    }
}

/// Whether two sample rates agree to [`SAMPLE_RATE_TOLERANCE`].
fn same_rate(a: f64, b: f64) -> bool {
    (a - b).abs() <= SAMPLE_RATE_TOLERANCE * a.abs().max(b.abs())
}

fn invalid(reason: impl Into<String>) -> SpectralError {
    SpectralError::InvalidState(reason.into())
}

fn to_usize(what: &str, value: u64) -> Result<usize, SpectralError> {
    usize::try_from(value).map_err(|_| invalid(format!("{what} {value} does not fit this machine")))
}

/// The upper-triangle pairs of `channels` channels, `p(p+1)/2`, if it fits.
fn pair_count(channels: usize) -> Option<usize> {
    channels
        .checked_add(1)
        .and_then(|c| c.checked_mul(channels))
        .map(|c| c / 2)
}

/// The number of sums a state of `channels` channels and `bins` bins holds, if it fits.
fn sum_count(channels: usize, bins: usize) -> Option<usize> {
    pair_count(channels)?
        .checked_mul(bins)?
        .checked_mul(2 * LANES)
}

impl WelchState {
    /// The layout version of this state.
    pub fn format_version(&self) -> u32 {
        self.format_version
    }

    /// The parameters the state's estimate was made with, for [`WelchConfig::build`].
    pub fn config(&self) -> WelchConfig {
        WelchConfig::new(self.fs, self.nperseg as usize)
            .noverlap(self.noverlap as usize)
            .nfft(self.nfft as usize)
            .window(self.window)
            .symmetry(self.symmetry)
            .detrend(self.detrend)
            .scaling(self.scaling)
    }

    /// The plan of the state's settings (`self.config().build()`).
    pub fn plan(&self) -> Result<Welch, SpectralError> {
        self.check()?;
        self.config().build()
    }

    /// The accumulator the state was taken from, with a plan made from its settings.
    pub fn into_accumulator(self) -> Result<WelchAccumulator, SpectralError> {
        let plan = self.plan()?;
        WelchAccumulator::from_state(&plan, self)
    }

    /// Sampling frequency, Hz.
    pub fn fs(&self) -> f64 {
        self.fs
    }

    /// Number of channels.
    pub fn channels(&self) -> usize {
        self.channels as usize
    }

    /// Segments summed, over every record merged in.
    pub fn segments(&self) -> u64 {
        self.segments
    }

    /// Samples per channel received, over every record merged in.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Samples per channel received but not yet summed (of the open record).
    pub fn pending_samples(&self) -> usize {
        self.pending.first().map_or(0, Vec::len)
    }

    /// That the state is one an accumulator can hold: supported version, valid sizes, sums
    /// and pending samples of the sizes the settings give, counts that agree.
    fn check(&self) -> Result<(), SpectralError> {
        if self.format_version != STATE_FORMAT_VERSION {
            return Err(SpectralError::StateVersion {
                found: self.format_version,
                supported: STATE_FORMAT_VERSION,
            });
        }
        if self.lanes != LANES as u64 {
            return Err(invalid(format!(
                "{} lanes of sums; this library keeps {LANES}",
                self.lanes
            )));
        }
        for (what, length) in [("nperseg", self.nperseg), ("nfft", self.nfft)] {
            if length > MAX_FFT_LEN as u64 {
                return Err(SpectralError::FftTooLong {
                    what,
                    length: usize::try_from(length).unwrap_or(usize::MAX),
                });
            }
        }
        let nperseg = to_usize("nperseg", self.nperseg)?;
        let noverlap = to_usize("noverlap", self.noverlap)?;
        let nfft = to_usize("nfft", self.nfft)?;
        if nperseg == 0 || noverlap >= nperseg || nfft < nperseg {
            return Err(invalid(format!(
                "nperseg {nperseg}, noverlap {noverlap}, nfft {nfft} are not valid Welch settings"
            )));
        }
        let channels = to_usize("channel count", self.channels)?;
        if channels == 0 {
            return Err(invalid("no channels"));
        }
        let expected = sum_count(channels, nfft / 2 + 1)
            .ok_or_else(|| invalid(format!("{channels} channels overflow the sum count")))?;
        if self.sums.len() != expected {
            return Err(invalid(format!(
                "{} sums; {channels} channels and nfft {nfft} need {expected}",
                self.sums.len()
            )));
        }
        if self.pending.len() != channels {
            return Err(invalid(format!(
                "pending samples of {} channels; the state has {channels}",
                self.pending.len()
            )));
        }
        let step = (nperseg - noverlap) as u64;
        let consumed = self
            .record_segments
            .checked_mul(step)
            .filter(|&consumed| consumed <= self.record_samples)
            .ok_or_else(|| {
                invalid(format!(
                    "{} segments in a record of {} samples",
                    self.record_segments, self.record_samples
                ))
            })?;
        let pending = self.record_samples - consumed;
        if let Some(channel) = self.pending.iter().position(|p| p.len() as u64 != pending) {
            return Err(invalid(format!(
                "channel {channel} has {} pending samples; the counts give {pending}",
                self.pending[channel].len()
            )));
        }
        if !self
            .record_segments
            .is_multiple_of(panel_segments(channels) as u64)
            || (self.record_segments > 0 && pending < noverlap as u64)
        {
            return Err(invalid(format!(
                "{} segments summed of an open record with {pending} samples left",
                self.record_segments
            )));
        }
        let (closed_segments, closed_samples) = match (
            self.segments.checked_sub(self.record_segments),
            self.samples.checked_sub(self.record_samples),
        ) {
            (Some(segments), Some(samples)) => (segments, samples),
            _ => {
                return Err(invalid(format!(
                    "the open record ({} segments, {} samples) is more than the total ({}, {})",
                    self.record_segments, self.record_samples, self.segments, self.samples
                )))
            }
        };
        if closed_segments
            .checked_mul(step)
            .is_none_or(|needed| needed > closed_samples)
        {
            return Err(invalid(format!(
                "{closed_segments} segments from {closed_samples} samples of merged records"
            )));
        }
        for (channel, samples) in self.pending.iter().enumerate() {
            if let Some(i) = samples.iter().position(|v| !v.is_finite()) {
                return Err(invalid(format!(
                    "pending sample {i} of channel {channel} is {}",
                    samples[i]
                )));
            }
        }
        Ok(())
    }

    /// The state as JSON. Every `f64` reads back bit for bit with [`from_json`](Self::from_json)
    /// (shortest round-trip digits out, exact parsing in).
    ///
    /// JSON has no infinities: a state whose sums overflowed (samples of magnitude near
    /// `1e150`) is refused with [`SpectralError::InvalidState`]; [`to_bytes`](Self::to_bytes)
    /// holds any value.
    pub fn to_json(&self) -> Result<String, SpectralError> {
        if let Some(value) = self.sums.iter().find(|v| !v.is_finite()) {
            return Err(invalid(format!(
                "a sum is {value}, which JSON cannot hold; save the binary form"
            )));
        }
        serde_json::to_string(self).map_err(|error| invalid(error.to_string()))
    }

    /// A state from [`to_json`](Self::to_json), checked as [`from_bytes`](Self::from_bytes)
    /// checks.
    pub fn from_json(json: &str) -> Result<WelchState, SpectralError> {
        /// The version alone, read first, so that another layout is reported as such.
        #[derive(Deserialize)]
        struct Version {
            format_version: u32,
        }
        let version: Version =
            serde_json::from_str(json).map_err(|error| invalid(error.to_string()))?;
        if version.format_version != STATE_FORMAT_VERSION {
            return Err(SpectralError::StateVersion {
                found: version.format_version,
                supported: STATE_FORMAT_VERSION,
            });
        }
        let state: WelchState =
            serde_json::from_str(json).map_err(|error| invalid(error.to_string()))?;
        state.check()?;
        Ok(state)
    }

    /// The binary form laid out in the type's documentation.
    pub fn to_bytes(&self) -> Vec<u8> {
        let values = self.sums.len() + self.pending.iter().map(Vec::len).sum::<usize>();
        let mut out = Vec::with_capacity(128 + 8 * values);
        out.extend_from_slice(&STATE_MAGIC);
        out.extend_from_slice(&self.format_version.to_le_bytes());
        out.extend_from_slice(&self.fs.to_le_bytes());
        for value in [self.nperseg, self.noverlap, self.nfft] {
            out.extend_from_slice(&value.to_le_bytes());
        }
        let (tag, parameter) = match self.window {
            Window::Hann => (0u8, 0.0),
            Window::Hamming => (1, 0.0),
            Window::Blackman => (2, 0.0),
            Window::Boxcar => (3, 0.0),
            Window::Flattop => (4, 0.0),
            Window::Tukey { alpha } => (5, alpha),
            Window::Kaiser { beta } => (6, beta),
        };
        out.push(tag);
        out.extend_from_slice(&parameter.to_le_bytes());
        out.push(match self.symmetry {
            Symmetry::Periodic => 0,
            Symmetry::Symmetric => 1,
        });
        out.push(match self.detrend {
            Detrend::None => 0,
            Detrend::Constant => 1,
            Detrend::Linear => 2,
        });
        out.push(match self.scaling {
            Scaling::Density => 0,
            Scaling::Spectrum => 1,
        });
        for value in [
            self.channels,
            self.segments,
            self.samples,
            self.record_segments,
            self.record_samples,
            self.lanes,
            self.sums.len() as u64,
        ] {
            out.extend_from_slice(&value.to_le_bytes());
        }
        for value in &self.sums {
            out.extend_from_slice(&value.to_le_bytes());
        }
        out.extend_from_slice(&(self.pending_samples() as u64).to_le_bytes());
        for channel in &self.pending {
            for value in channel {
                out.extend_from_slice(&value.to_le_bytes());
            }
        }
        out
    }

    /// A state from [`to_bytes`](Self::to_bytes): wrong magic, another version, truncated or
    /// trailing bytes, lengths past the end and inconsistent contents are errors.
    pub fn from_bytes(bytes: &[u8]) -> Result<WelchState, SpectralError> {
        let mut reader = Reader::new(bytes);
        if reader.take(8, "magic")? != STATE_MAGIC {
            return Err(invalid(
                "not a Welch state (the first 8 bytes are not \"MISOWLCH\")",
            ));
        }
        let format_version = reader.u32("format version")?;
        if format_version != STATE_FORMAT_VERSION {
            return Err(SpectralError::StateVersion {
                found: format_version,
                supported: STATE_FORMAT_VERSION,
            });
        }
        let fs = reader.f64("fs")?;
        let nperseg = reader.u64("nperseg")?;
        let noverlap = reader.u64("noverlap")?;
        let nfft = reader.u64("nfft")?;
        let tag = reader.u8("window")?;
        let parameter = reader.f64("window parameter")?;
        let window = match tag {
            0 => Window::Hann,
            1 => Window::Hamming,
            2 => Window::Blackman,
            3 => Window::Boxcar,
            4 => Window::Flattop,
            5 => Window::Tukey { alpha: parameter },
            6 => Window::Kaiser { beta: parameter },
            other => return Err(invalid(format!("unknown window code {other}"))),
        };
        window.validate()?;
        let symmetry = match reader.u8("symmetry")? {
            0 => Symmetry::Periodic,
            1 => Symmetry::Symmetric,
            other => return Err(invalid(format!("unknown symmetry code {other}"))),
        };
        let detrend = match reader.u8("detrend")? {
            0 => Detrend::None,
            1 => Detrend::Constant,
            2 => Detrend::Linear,
            other => return Err(invalid(format!("unknown detrend code {other}"))),
        };
        let scaling = match reader.u8("scaling")? {
            0 => Scaling::Density,
            1 => Scaling::Spectrum,
            other => return Err(invalid(format!("unknown scaling code {other}"))),
        };
        let channels = reader.u64("channels")?;
        let segments = reader.u64("segments")?;
        let samples = reader.u64("samples")?;
        let record_segments = reader.u64("record segments")?;
        let record_samples = reader.u64("record samples")?;
        let lanes = reader.u64("lanes")?;
        let count = reader.u64("sum count")?;
        // The channel count must agree with the number of sums (which the bytes bound) before
        // it sizes anything.
        let expected = usize::try_from(channels)
            .ok()
            .zip(usize::try_from(nfft).ok())
            .and_then(|(channels, nfft)| sum_count(channels, nfft / 2 + 1));
        if expected != Some(count as usize) || usize::try_from(count).is_err() {
            return Err(invalid(format!(
                "{count} sums do not fit {channels} channels and nfft {nfft}"
            )));
        }
        let sums = reader.f64s(count, "sums")?;
        let per_channel = reader.u64("pending count")?;
        // Both counts are checked against the bytes left before anything is allocated.
        if channels
            .checked_mul(per_channel)
            .is_none_or(|total| total > (reader.left() / 8) as u64)
        {
            return Err(invalid(format!(
                "{channels} channels of {per_channel} pending samples run past the end \
                 ({} bytes left)",
                reader.left()
            )));
        }
        let mut pending = Vec::with_capacity(channels as usize);
        for _ in 0..channels {
            pending.push(reader.f64s(per_channel, "pending samples")?);
        }
        if reader.left() != 0 {
            return Err(invalid(format!(
                "{} bytes after the end of the state",
                reader.left()
            )));
        }
        let state = WelchState {
            format_version,
            fs,
            nperseg,
            noverlap,
            nfft,
            window,
            symmetry,
            detrend,
            scaling,
            channels,
            segments,
            samples,
            record_segments,
            record_samples,
            lanes,
            sums,
            pending,
        };
        state.check()?;
        Ok(state)
    }
}

impl WelchAccumulator {
    /// A snapshot of the accumulator: settings, counts, totals and the samples not yet
    /// summed. [`from_state`](Self::from_state) makes the same accumulator again, so
    /// saving in the middle of a stream and going on from the saved state finishes to the
    /// bits of the uninterrupted run.
    pub fn state(&self) -> WelchState {
        let settings = &*self.plan.settings;
        let bins = settings.bins();
        let pairs = self.channels * (self.channels + 1) / 2;
        let p = self.channels;
        let mut sums = Vec::with_capacity(LANES * pairs * bins * 2);
        // Pair (i ≤ j) is G_ij = conj of the column-major lower-triangle entry (j, i).
        for i in 0..p {
            for j in i..p {
                for k in 0..bins {
                    let value = self.sums[k * p * p + j + i * p].conj();
                    sums.extend_from_slice(&[value.re, value.im]);
                }
            }
        }
        WelchState {
            format_version: STATE_FORMAT_VERSION,
            fs: settings.fs,
            nperseg: settings.nperseg as u64,
            noverlap: settings.noverlap as u64,
            nfft: settings.nfft as u64,
            window: settings.window_kind,
            symmetry: settings.symmetry,
            detrend: settings.detrend,
            scaling: settings.scaling,
            channels: self.channels as u64,
            segments: self.segments as u64,
            samples: self.samples as u64,
            record_segments: self.record_segments as u64,
            record_samples: self.record_samples as u64,
            lanes: LANES as u64,
            sums,
            pending: self.pending.clone(),
        }
    }

    /// The accumulator a [`state`](Self::state) was taken from, on the plan `plan`.
    ///
    /// The plan must have the state's settings ([`SpectralError::SettingsDiffer`] names the
    /// first that differs; sample rates within [`SAMPLE_RATE_TOLERANCE`] agree) and the
    /// accumulator takes the state's sample rate, so that it finishes to the bits of the
    /// original. [`WelchState::into_accumulator`] makes the plan itself.
    pub fn from_state(plan: &Welch, state: WelchState) -> Result<WelchAccumulator, SpectralError> {
        state.check()?;
        let channels = state.channels as usize;
        let theirs = Key {
            fs: state.fs,
            window: state.window,
            nperseg: state.nperseg as usize,
            noverlap: state.noverlap as usize,
            nfft: state.nfft as usize,
            detrend: state.detrend,
            scaling: state.scaling,
            symmetry: state.symmetry,
            channels,
        };
        Key::of(plan.settings(), channels).compare(&theirs)?;
        let mut accumulator = plan.accumulator(channels)?;
        if state.fs.to_bits() != plan.settings().fs.to_bits() {
            accumulator.set_sample_rate(state.fs)?;
        }
        let bins = plan.settings().bins();
        let mut values = state.sums.chunks_exact(2);
        for i in 0..channels {
            for j in i..channels {
                for k in 0..bins {
                    let value = values.next().expect("checked count");
                    accumulator.sums[k * channels * channels + j + i * channels] =
                        Complex64::new(value[0], value[1]).conj();
                }
            }
        }
        let count =
            |what: &str, value: u64| -> Result<usize, SpectralError> { to_usize(what, value) };
        accumulator.segments = count("segments", state.segments)?;
        accumulator.samples = count("samples", state.samples)?;
        accumulator.record_segments = count("record segments", state.record_segments)?;
        accumulator.record_samples = count("record samples", state.record_samples)?;
        accumulator.pending = state.pending;
        Ok(accumulator)
    }

    /// That [`merge`](Self::merge) would accept `other`: same window, `nperseg`,
    /// `noverlap`, `nfft`, detrend, scaling, symmetry and channel count, and sample rates
    /// within [`SAMPLE_RATE_TOLERANCE`]; otherwise [`SpectralError::SettingsDiffer`] naming
    /// the first that differs, in that order.
    pub fn check_mergeable(&self, other: &WelchAccumulator) -> Result<(), SpectralError> {
        Key::of(self.settings(), self.channels).compare(&Key::of(other.settings(), other.channels))
    }

    /// Add the estimate of another record: afterwards `self` holds the Welch sums of its own
    /// records' segments and of `other`'s.
    ///
    /// Records stay apart: no segment spans the end of one record and the start of the next.
    /// Both open records are closed first: their whole segments are summed and the samples
    /// left over (too few for a segment) are dropped, as scipy drops a final partial segment.
    /// Samples pushed into `self` afterwards start a new record. The settings must agree (see
    /// [`check_mergeable`](Self::check_mergeable)); the result keeps `self`'s sample rate.
    ///
    /// With `n_A`, `n_B` the segments of the two and `S_A`, `S_B` their sums
    /// `Σ conj(X_i)·X_j`, the merged estimate is
    ///
    /// ```text
    /// G = c(f) · (S_A + S_B) / (n_A + n_B)
    ///   = (n_A · G_A + n_B · G_B) / (n_A + n_B)      (to rounding)
    /// ```
    ///
    /// the segment-weighted mean of the two estimates. Exactness:
    ///
    /// - the totals are added value by value, one rounding each, `self`'s first. The
    ///   bits of the result therefore depend only on the records and on the order (and
    ///   grouping) in which they are merged: not on the thread count, the chunking of any
    ///   stream, or whether a state went through [`WelchState`] on the way;
    /// - merging an accumulator without segments changes no bit;
    /// - against the weighted mean of the separately finished estimates the difference is a
    ///   few roundings relative to `(n_A·|G_A| + n_B·|G_B|)/(n_A + n_B)` (within `1e-12`
    ///   of it, tested), which for autospectra is relative to the value itself;
    /// - merging is not associative bit for bit: `(A + B) + C` and `A + (B + C)` may differ
    ///   in the last bits; merge in a fixed order for reproducible results.
    pub fn merge(&mut self, mut other: WelchAccumulator) -> Result<(), SpectralError> {
        self.check_mergeable(&other)?;
        other.close_record()?;
        self.close_record()?;
        let (Some(segments), Some(samples)) = (
            self.segments.checked_add(other.segments),
            self.samples.checked_add(other.samples),
        ) else {
            return Err(super::overflow("merged counts", "segments or samples"));
        };
        for (ours, theirs) in self.sums.iter_mut().zip(&other.sums) {
            *ours += *theirs;
        }
        self.segments = segments;
        self.samples = samples;
        self.dropped_segments += other.dropped_segments;
        self.first_dropped = self.first_dropped.or(other.first_dropped);
        Ok(())
    }

    /// [`merge`](Self::merge) this accumulator's estimate into `target`, then empty this one
    /// for another record, keeping its buffers (the samples held, the segment transforms, the
    /// panel): `target` gets, bit for bit, what `target.merge(self)` gives, and `self` then
    /// accumulates as a fresh [`Welch::accumulator`] would, without allocating or zeroing
    /// its transform buffers again.
    ///
    /// ```
    /// use miso_spectral::WelchConfig;
    /// let welch = WelchConfig::new(1000.0, 64).build().unwrap();
    /// let x: Vec<f64> = (0..1000).map(|n| ((n * 37) % 11) as f64).collect();
    /// let (mut total, mut part) = (welch.accumulator(1).unwrap(), welch.accumulator(1).unwrap());
    /// part.push_channels(&[&x[..500]]).unwrap();
    /// part.drain_into(&mut total).unwrap();
    /// assert_eq!(part.segments(), 0);
    /// part.push_channels(&[&x[500..]]).unwrap();
    /// part.drain_into(&mut total).unwrap();
    /// let mut fresh = welch.accumulator(1).unwrap();
    /// fresh.push_channels(&[&x[..500]]).unwrap();
    /// let mut second = welch.accumulator(1).unwrap();
    /// second.push_channels(&[&x[500..]]).unwrap();
    /// fresh.merge(second).unwrap();
    /// assert_eq!(total.finish().unwrap().matrix(3), fresh.finish().unwrap().matrix(3));
    /// ```
    pub fn drain_into(&mut self, target: &mut WelchAccumulator) -> Result<(), SpectralError> {
        target.check_mergeable(self)?;
        self.close_record()?;
        target.close_record()?;
        let (Some(segments), Some(samples)) = (
            target.segments.checked_add(self.segments),
            target.samples.checked_add(self.samples),
        ) else {
            return Err(super::overflow("merged counts", "segments or samples"));
        };
        for (theirs, ours) in target.sums.iter_mut().zip(&mut self.sums) {
            *theirs += *ours;
            *ours = Complex64::new(0.0, 0.0);
        }
        target.segments = segments;
        target.samples = samples;
        target.dropped_segments += self.dropped_segments;
        target.first_dropped = target.first_dropped.or(self.first_dropped);
        self.forget_counts();
        Ok(())
    }

    /// Move this accumulator's estimate into a new accumulator and leave this one empty, its
    /// transforms and buffers kept for the next record: what [`drain_into`](Self::drain_into)
    /// an empty accumulator would give, without the empty accumulator's additions (the sums
    /// are moved, so a sum of `-0.0` stays `-0.0`). The new accumulator holds the sums and
    /// counts only, to be merged into or finished.
    ///
    /// ```
    /// use miso_spectral::WelchConfig;
    /// let welch = WelchConfig::new(1000.0, 64).build().unwrap();
    /// let x: Vec<f64> = (0..1000).map(|n| ((n * 37) % 11) as f64).collect();
    /// let mut part = welch.accumulator(1).unwrap();
    /// part.push_channels(&[&x[..500]]).unwrap();
    /// let mut total = part.take().unwrap();
    /// assert_eq!(part.segments(), 0);
    /// part.push_channels(&[&x[500..]]).unwrap();
    /// part.drain_into(&mut total).unwrap();
    /// let mut fresh = welch.accumulator(1).unwrap();
    /// fresh.push_channels(&[&x[..500]]).unwrap();
    /// let mut second = welch.accumulator(1).unwrap();
    /// second.push_channels(&[&x[500..]]).unwrap();
    /// fresh.merge(second).unwrap();
    /// assert_eq!(total.finish().unwrap().matrix(3), fresh.finish().unwrap().matrix(3));
    /// ```
    pub fn take(&mut self) -> Result<WelchAccumulator, SpectralError> {
        self.close_record()?;
        let emptied = super::memory::written_zeros("Welch sums", self.sums.len())?;
        let sums = std::mem::replace(&mut self.sums, emptied);
        let taken = WelchAccumulator {
            plan: self.plan.clone(),
            channels: self.channels,
            pending: vec![Vec::new(); self.channels],
            transforms: Vec::new(),
            panel: Vec::new(),
            sums,
            segments: self.segments,
            samples: self.samples,
            record_segments: 0,
            record_samples: 0,
            discard: 0,
            dropped_segments: self.dropped_segments,
            first_dropped: self.first_dropped,
        };
        self.forget_counts();
        Ok(taken)
    }

    /// Zero the counts of what was summed, once the sums have gone to another accumulator.
    fn forget_counts(&mut self) {
        self.segments = 0;
        self.samples = 0;
        self.dropped_segments = 0;
        self.first_dropped = None;
    }

    /// Sum the open record's whole segments, drop its remaining samples, and start a new one.
    pub(super) fn close_record(&mut self) -> Result<(), SpectralError> {
        self.drain_segments(true)?;
        for pending in &mut self.pending {
            pending.clear();
        }
        self.record_segments = 0;
        self.record_samples = 0;
        self.discard = 0;
        Ok(())
    }
}

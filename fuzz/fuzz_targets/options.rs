//! Welch options from the bytes: `WelchConfig` build, accumulator creation, a small push and
//! `finish`. Any option may be refused, with an error; none may panic, abort or allocate
//! without bound.
//!
//! Layout (a missing byte reads as 0):
//! * byte 0: the window (bits 0–2: hann, hamming, blackman, boxcar, flattop, tukey, kaiser,
//!   hann), symmetric (bit 3), detrend (bits 4–5: none, constant, linear, constant),
//!   spectrum scaling (bit 6), interleaved push (bit 7);
//! * byte 1: overlap (bits 0–1: default, samples, fraction, samples), nfft given (bit 2),
//!   a non-finite sample pushed (bit 3), the rate changed before finish (bit 4);
//! * fs as an `f64` (8 bytes), the window parameter (alpha or beta) as an `f64`, the overlap
//!   fraction as an `f64`;
//! * nperseg, noverlap, nfft and the channel count, each a size: a tag byte whose low two
//!   bits give its width (1, 2, 4 or 8 bytes, little-endian), then the value;
//! * the rest: samples, one byte each, `(b − 128) / 16`, spread over the channels (at most
//!   [`MAX_PUSH`] frames).
//!
//! No cap on the sizes: the plan checks them itself (nperseg and nfft above 2^30 are
//! `FftTooLong`, byte counts are checked and asked of the allocator before anything is
//! made). What keeps the fuzzer within its memory is the bounded allocator every target
//! links (`miso_fuzz::MAX_ALLOCATION`): a request above 512 MB fails, so the plan's probe
//! turns a large plan into `OutOfMemory`, as on a machine with little memory, and an
//! unchecked allocation that large aborts (a finding). Only the push is shortened, to at
//! most [`MAX_WORK`] transformed samples (segments × channels × nfft), so that one input
//! stays well within the 10 s timeout.
#![no_main]

// Linked for its bounded allocator alone (see `miso_fuzz::MAX_ALLOCATION`).
extern crate miso_fuzz;

use libfuzzer_sys::fuzz_target;
use miso_spectral::{Detrend, Scaling, Symmetry, WelchConfig, Window};

/// Samples transformed at most by one input (segments × channels × nfft).
const MAX_WORK: usize = 1 << 22;
/// Frames pushed at most.
const MAX_PUSH: usize = 1 << 14;

/// The input, read front to back; past its end every byte is 0.
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn take(&mut self, n: usize) -> [u8; 8] {
        let mut out = [0; 8];
        let n = n.min(self.0.len());
        out[..n].copy_from_slice(&self.0[..n]);
        self.0 = &self.0[n..];
        out
    }

    fn byte(&mut self) -> u8 {
        self.take(1)[0]
    }

    fn float(&mut self) -> f64 {
        f64::from_le_bytes(self.take(8))
    }

    fn size(&mut self) -> usize {
        let width = [1, 2, 4, 8][usize::from(self.byte() & 3)];
        usize::try_from(u64::from_le_bytes(self.take(width))).unwrap_or(usize::MAX)
    }
}

fuzz_target!(|data: &[u8]| {
    let mut bytes = Bytes(data);
    let flags = bytes.byte();
    let more = bytes.byte();
    let fs = bytes.float();
    let parameter = bytes.float();
    let fraction = bytes.float();
    let nperseg = bytes.size();
    let noverlap = bytes.size();
    let nfft = bytes.size();
    let channels = bytes.size();

    let window = match flags & 7 {
        1 => Window::Hamming,
        2 => Window::Blackman,
        3 => Window::Boxcar,
        4 => Window::Flattop,
        5 => Window::Tukey { alpha: parameter },
        6 => Window::Kaiser { beta: parameter },
        _ => Window::Hann,
    };
    let symmetry = if flags & 8 != 0 {
        Symmetry::Symmetric
    } else {
        Symmetry::Periodic
    };
    let detrend = match (flags >> 4) & 3 {
        0 => Detrend::None,
        2 => Detrend::Linear,
        _ => Detrend::Constant,
    };
    let scaling = if flags & 0x40 != 0 {
        Scaling::Spectrum
    } else {
        Scaling::Density
    };
    let mut config = WelchConfig::new(fs, nperseg)
        .window(window)
        .symmetry(symmetry)
        .detrend(detrend)
        .scaling(scaling);
    config = match more & 3 {
        0 => config,
        2 => config.overlap_fraction(fraction),
        _ => config.noverlap(noverlap),
    };
    if more & 4 != 0 {
        config = config.nfft(nfft);
    }
    let Ok(welch) = config.build() else {
        return;
    };
    let Ok(mut accumulator) = welch.accumulator(channels) else {
        return;
    };

    // The samples: what is left, frame by frame.
    let rest = bytes.0;
    let settings = welch.settings();
    let segments = (MAX_WORK / channels.saturating_mul(settings.nfft)).max(1);
    let longest = (segments - 1)
        .saturating_mul(settings.step())
        .saturating_add(settings.nperseg);
    let frames = (rest.len() / channels).min(MAX_PUSH).min(longest);
    let mut samples: Vec<f64> = rest[..frames * channels]
        .iter()
        .map(|&b| (f64::from(b) - 128.0) / 16.0)
        .collect();
    if more & 8 != 0 {
        if let Some(last) = samples.last_mut() {
            *last = f64::NAN;
        }
    }
    let pushed = if flags & 0x80 != 0 {
        accumulator.push_interleaved(&samples)
    } else {
        let columns: Vec<Vec<f64>> = (0..channels)
            .map(|c| samples.iter().skip(c).step_by(channels).copied().collect())
            .collect();
        let slices: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
        accumulator.push_channels(&slices)
    };
    if pushed.is_err() {
        return;
    }
    if more & 0x10 != 0 && accumulator.set_sample_rate(fs * 2.0).is_err() {
        return;
    }
    if let Ok(matrix) = accumulator.finish() {
        assert_eq!(matrix.bins(), welch.bins());
        assert_eq!(matrix.frequencies().len(), welch.bins());
        assert_eq!(matrix.channels(), channels);
    }
});

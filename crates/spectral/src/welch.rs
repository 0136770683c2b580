//! Welch's averaged, modified periodogram for many channels at once.
//!
//! For channels `x_1 … x_p` and segments `s = 0 … n_s − 1` of `nperseg` samples starting every
//! `nperseg − noverlap` samples, each segment is detrended, multiplied by the window `w` and
//! zero-padded to `nfft`; with `X_i,s(f)` its real FFT the estimate is
//!
//! ```text
//! G_ij(f) = c(f) · 1/n_s · Σ_s conj(X_i,s(f)) · X_j,s(f)
//! c(f)    = k(f) / (fs · Σ w²)      density scaling  (units²/Hz)
//! c(f)    = k(f) / (Σ w)²           spectrum scaling (units²)
//! k(f)    = 1 at DC and at Nyquist (even nfft), 2 elsewhere (one-sided)
//! ```
//!
//! which is `scipy.signal.csd(x_i, x_j)` and Bendat & Piersol's one-sided `G_ij`
//! (Random Data, 4th ed., eq. 11.101 with 11.102). Segments that do not fill `nperseg` are
//! dropped, as scipy does. One real FFT per channel per segment serves all `p²` entries.

use crate::kernels::Kernels;
use crate::products;
use crate::{SpectralError, Symmetry, Window};
use num_complex::Complex64;
use rayon::prelude::*;
use realfft::{RealFftPlanner, RealToComplex};
use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

mod accumulator;
mod config;
mod matrix;
mod memory;
mod segment;
mod state;
pub use accumulator::WelchAccumulator;
pub use config::{require_averages, Detrend, NonFinite, Scaling, WelchConfig, WelchSettings};
pub use matrix::SpectralMatrix;
use memory::*;
pub use segment::SegmentTransform;
use segment::*;
pub use state::{WelchState, SAMPLE_RATE_TOLERANCE, STATE_FORMAT_VERSION, STATE_MAGIC};

/// The largest FFT length, and so the largest `nperseg` and `nfft`, a plan accepts: `2^30`.
///
/// Beyond it the window alone is 8 GB and the block buffers of an accumulator hundreds of GB;
/// the limit turns such a request into [`SpectralError::FftTooLong`] before anything is
/// allocated.
pub const MAX_FFT_LEN: usize = 1 << 30;

/// A validated Welch plan: settings, window, scale factor and the real FFT plan, made once.
///
/// Cloning is cheap (shared plan). Each estimate gets its own [`WelchAccumulator`] holding the
/// scratch buffers, so one plan serves many threads.
#[derive(Clone)]
pub struct Welch {
    settings: Arc<WelchSettings>,
    fft: Arc<dyn RealToComplex<f64>>,
    non_finite: NonFinite,
}

impl std::fmt::Debug for Welch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Welch")
            .field("settings", &self.settings)
            .finish()
    }
}

impl Welch {
    /// The validated settings.
    pub fn settings(&self) -> &WelchSettings {
        &self.settings
    }

    /// Overlap in samples.
    pub fn noverlap(&self) -> usize {
        self.settings.noverlap
    }

    /// Number of one-sided frequency bins.
    pub fn bins(&self) -> usize {
        self.settings.bins()
    }

    /// A streaming accumulator for `channels` channels.
    ///
    /// The bytes it will need (totals, the panel, one segment transform per thread of the
    /// current pool, the samples a stream holds back, the matrices of `finish`) are counted
    /// from the parameters first, in checked arithmetic, and asked of the allocator as one
    /// block before anything is made: a count that overflows is
    /// [`SpectralError::SizeOverflow`], a size the system refuses
    /// [`SpectralError::OutOfMemory`] with its bytes.
    pub fn accumulator(&self, channels: usize) -> Result<WelchAccumulator, SpectralError> {
        if channels == 0 {
            return Err(SpectralError::NoChannels);
        }
        let settings = &self.settings;
        let bytes =
            Footprint::of(settings).accumulator(channels, rayon::current_num_threads().max(1))?;
        reserve_probe("Welch accumulator", bytes)?;
        WelchAccumulator::new(self.clone(), channels)
    }

    /// The cross-spectral matrix of equal-length channels, in one call.
    ///
    /// ```
    /// use miso_spectral::WelchConfig;
    /// let x: Vec<f64> = (0..1024).map(|n| (0.3 * n as f64).sin()).collect();
    /// let y: Vec<f64> = x.iter().map(|v| 2.0 * v).collect();
    /// let welch = WelchConfig::new(1.0, 128).build().unwrap();
    /// let g = welch.spectral_matrix(&[&x, &y]).unwrap();
    /// assert_eq!(g.segments(), 15);
    /// let coherence = g.coherence(0, 1);
    /// assert!(coherence[20] > 0.999_999);
    /// ```
    pub fn spectral_matrix(&self, channels: &[&[f64]]) -> Result<SpectralMatrix, SpectralError> {
        let first = channels.first().ok_or(SpectralError::NoChannels)?;
        for (channel, data) in channels.iter().enumerate() {
            if data.len() != first.len() {
                return Err(SpectralError::ChannelLength {
                    channel,
                    expected: first.len(),
                    got: data.len(),
                });
            }
        }
        // Finiteness is checked segment by segment as the transforms read the samples (one
        // pass over the record instead of two); only when something is off are the channels
        // searched, in order, for the first bad sample to report.
        let segments = self.settings.segments_in(first.len());
        let covered = match segments {
            0 => 0,
            _ => (segments - 1) * self.settings.step() + self.settings.nperseg,
        };
        let mut accumulator = self.accumulator(channels.len())?;
        let clean = accumulator.run_segments(channels, &[], segments, true)?
            && channels.iter().all(|data| all_finite(&data[covered..]));
        if !clean {
            for (channel, data) in channels.iter().enumerate() {
                check_finite(channel, 0, data)?;
            }
        }
        accumulator.samples = first.len();
        accumulator.record_samples = first.len();
        accumulator.finish()
    }
}

/// Whether every value is finite: branch-free over blocks, so that it vectorises.
fn all_finite(data: &[f64]) -> bool {
    data.chunks(64).all(block_finite)
}

/// Whether every value of `block` is finite, without a branch per value.
fn block_finite(block: &[f64]) -> bool {
    block.iter().fold(true, |ok, v| ok & v.is_finite())
}

/// The index of the first value of `data` that is not finite (NaN or ±∞), if any.
///
/// Blocks of 64 values are checked without a branch per value (the check vectorises), and
/// only the block that holds one is searched value by value.
///
/// ```
/// use miso_spectral::first_non_finite;
/// let mut data = vec![0.5; 1000];
/// assert_eq!(first_non_finite(&data), None);
/// data[700] = f64::NAN;
/// data[900] = f64::INFINITY;
/// assert_eq!(first_non_finite(&data), Some(700));
/// ```
pub fn first_non_finite(data: &[f64]) -> Option<usize> {
    data.chunks(64).enumerate().find_map(|(b, block)| {
        if block_finite(block) {
            return None;
        }
        block
            .iter()
            .position(|v| !v.is_finite())
            .map(|i| 64 * b + i)
    })
}

/// The row and value of the first non-finite sample of column `column` of row-major frames
/// of `width` samples (`frames[r·width + column]` is row `r`), if any.
///
/// ```
/// use miso_spectral::first_non_finite_in_frames;
/// let frames = [1.0, f64::NAN, 2.0, 3.0, f64::INFINITY, 4.0];
/// assert_eq!(first_non_finite_in_frames(&frames, 2, 0), Some((2, f64::INFINITY)));
/// assert!(first_non_finite_in_frames(&frames, 2, 1).is_some_and(|(row, _)| row == 0));
/// assert_eq!(first_non_finite_in_frames(&frames[2..], 2, 1), None);
/// ```
pub fn first_non_finite_in_frames(
    frames: &[f64],
    width: usize,
    column: usize,
) -> Option<(usize, f64)> {
    let samples = frames.iter().skip(column).step_by(width).copied();
    samples.enumerate().find(|(_, v)| !v.is_finite())
}

fn check_finite(channel: usize, offset: usize, data: &[f64]) -> Result<(), SpectralError> {
    let Some(i) = first_non_finite(data) else {
        return Ok(());
    };
    Err(SpectralError::NonFinite {
        channel,
        sample: offset + i,
        value: data[i],
    })
}

/// [`check_finite`] of every channel of `chunk` (its samples from `offset` on), in channel
/// order: the first channel that holds a non-finite sample is the one reported. The channels
/// of a chunk of at least [`PARALLEL_CHECK`] samples are searched side by side.
fn check_channels(chunk: &[&[f64]], offset: usize) -> Result<(), SpectralError> {
    let samples = chunk.len() * chunk.first().map_or(0, |c| c.len());
    if samples < PARALLEL_CHECK {
        return chunk
            .iter()
            .enumerate()
            .try_for_each(|(channel, data)| check_finite(channel, offset, data));
    }
    chunk
        .par_iter()
        .enumerate()
        .map(|(channel, data)| check_finite(channel, offset, data))
        .find_first(Result::is_err)
        .unwrap_or(Ok(()))
}

/// [`check_channels`] of the channels of row-major frames of `width` samples, channel `c`
/// being sample `columns[c]` of each frame (every column below `width`).
fn check_frames(
    frames: &[f64],
    width: usize,
    columns: &[usize],
    offset: usize,
) -> Result<(), SpectralError> {
    // The frames searched whole first, as they lie in memory (a search column by column
    // reads every cache line once per column); only frames that hold something not finite
    // are searched column by column for the sample to report.
    if all_finite_parallel(frames) {
        return Ok(());
    }
    let check = |(channel, &column): (usize, &usize)| match first_non_finite_in_frames(
        frames, width, column,
    ) {
        None => Ok(()),
        Some((i, value)) => Err(SpectralError::NonFinite {
            channel,
            sample: offset + i,
            value,
        }),
    };
    if frames.len() / width * columns.len() < PARALLEL_CHECK {
        return columns.iter().enumerate().try_for_each(check);
    }
    columns
        .par_iter()
        .enumerate()
        .map(check)
        .find_first(Result::is_err)
        .unwrap_or(Ok(()))
}

/// Whether every sample of `data` is finite, the blocks of a large slice (at least
/// [`PARALLEL_CHECK`] samples) searched side by side.
///
/// ```
/// use miso_spectral::all_finite_parallel;
/// let mut data = vec![1.0; 5000];
/// assert!(all_finite_parallel(&data));
/// data[4321] = f64::NAN;
/// assert!(!all_finite_parallel(&data));
/// ```
pub fn all_finite_parallel(data: &[f64]) -> bool {
    if data.len() < PARALLEL_CHECK {
        return all_finite(data);
    }
    data.par_chunks(PARALLEL_CHECK / 4).all(all_finite)
}

/// The columns `columns` of row-major frames of `width` samples (`frames[r·width + c]` is
/// row `r` of column `c`; a partial last frame is left out):
///
/// ```text
/// out[k][r] = frames[r·width + columns[k]]
/// ```
///
/// Copied in parallel by blocks of rows (each block read once, whatever the number of
/// columns), into columns that are not zeroed first (a memset of every column on one
/// thread took as long as the copy on two).
///
/// ```
/// use miso_spectral::columns_of_frames;
/// let frames = [1.0, 10.0, 100.0, 2.0, 20.0, 200.0];
/// assert_eq!(columns_of_frames(&frames, 3, &[2, 0]), [vec![100.0, 200.0], vec![1.0, 2.0]]);
/// ```
///
/// # Panics
/// If a column is not below `width`.
pub fn columns_of_frames(frames: &[f64], width: usize, columns: &[usize]) -> Vec<Vec<f64>> {
    const ROWS: usize = 4096;
    assert!(
        columns.iter().all(|&c| c < width),
        "columns beyond the frame"
    );
    if columns.is_empty() {
        return Vec::new();
    }
    let rows = frames.len() / width;
    let mut out: Vec<Vec<f64>> = columns.iter().map(|_| Vec::with_capacity(rows)).collect();
    // Per block of rows, the part of every column it fills.
    let mut blocks: Vec<Vec<&mut [MaybeUninit<f64>]>> =
        (0..rows.div_ceil(ROWS)).map(|_| Vec::new()).collect();
    for column in &mut out {
        let places = &mut column.spare_capacity_mut()[..rows];
        for (block, part) in blocks.iter_mut().zip(places.chunks_mut(ROWS)) {
            block.push(part);
        }
    }
    blocks
        .into_par_iter()
        .enumerate()
        .for_each(|(b, mut parts)| {
            let block = &frames[b * ROWS * width..];
            for (r, frame) in block.chunks_exact(width).take(parts[0].len()).enumerate() {
                for (part, &c) in parts.iter_mut().zip(columns) {
                    part[r].write(frame[c]);
                }
            }
        });
    for column in &mut out {
        // SAFETY: the blocks cover rows `0..rows` of every column (`chunks_mut` of the
        // first `rows` places), and each block wrote every place of its parts: its
        // `parts[0].len()` frames, all present (`rows · width ≤ frames.len()`), one value
        // per column each.
        unsafe { column.set_len(rows) };
    }
    out
}

/// Samples in a chunk from which [`check_channels`] searches its channels side by side:
/// 8 MB and more (a large push of data in memory). A reader's batch of a megabyte is
/// searched on the calling thread: waking the pool for it cost more than the search
/// (`spectral coherence` on raw f64 of 16 channels, batches of 2^17 samples: 1.06 of the
/// wall time searched side by side).
const PARALLEL_CHECK: usize = 1 << 20;

/// `Σ (x − offset)·c` in eight interleaved partial sums, combined pairwise (`c = 1` when
/// `c` is `None`).
///
/// A single running sum is a chain of dependent additions (one per 4 cycles), which cost as
/// much as the FFT; eight lanes vectorise and are, if anything, more accurate. The order is
/// fixed, so every path sums a segment alike.
fn lane_sum(x: &[f64], offset: f64, c: Option<&[f64]>) -> f64 {
    let mut lanes = [0.0f64; 8];
    match c {
        None => {
            let mut blocks = x.chunks_exact(8);
            for block in &mut blocks {
                for (lane, v) in lanes.iter_mut().zip(block) {
                    *lane += v - offset;
                }
            }
            for (lane, v) in lanes.iter_mut().zip(blocks.remainder()) {
                *lane += v - offset;
            }
        }
        Some(c) => {
            let mut xs = x.chunks_exact(8);
            let mut cs = c.chunks_exact(8);
            for (xb, cb) in (&mut xs).zip(&mut cs) {
                for ((lane, v), w) in lanes.iter_mut().zip(xb).zip(cb) {
                    *lane += (v - offset) * w;
                }
            }
            for ((lane, v), w) in lanes.iter_mut().zip(xs.remainder()).zip(cs.remainder()) {
                *lane += (v - offset) * w;
            }
        }
    }
    ((lanes[0] + lanes[4]) + (lanes[2] + lanes[6]))
        + ((lanes[1] + lanes[5]) + (lanes[3] + lanes[7]))
}

/// `1/(fs·Σw²)` or `1/(Σw)²`: the one place the scale factor is computed, so that a plan
/// built for `fs` and an accumulator re-labelled to `fs` scale bit for bit alike.
fn scale_for(scaling: Scaling, fs: f64, window: &[f64]) -> f64 {
    match scaling {
        Scaling::Density => {
            let window_square_sum: f64 = window.iter().map(|w| w * w).sum();
            1.0 / (fs * window_square_sum)
        }
        Scaling::Spectrum => {
            let window_sum: f64 = window.iter().sum();
            1.0 / (window_sum * window_sum)
        }
    }
}

/// Samples per channel an accumulator reserves for its stream before any arrive (8 MB); a
/// stream that holds back more grows its buffers with the data.
const PENDING_ROOM: usize = 1 << 20;

/// The fewest segments per panel (see [`panel_segments`]).
const PANEL_MIN: usize = 32;

/// Segments per panel of an accumulator of `channels` channels: `k = 8` up to 6 channels,
/// `k = max(32, ⌊p/4⌋)` above.
///
/// The sums are formed panel by panel: the spectra of `k` consecutive segments of a record
/// (the panel; the last one of a record may hold fewer) are multiplied into the totals as one
/// rank-`k` update per bin (the crate's `products` module). With `k = p/4` the panel (`k·p`
/// spectra) is a quarter of the totals (`p²` per bin); at least 32 segments per pass keep the
/// pass over the totals, which is memory-bound, rare against the arithmetic. Few channels
/// take the direct products, whose sums stay in registers through a panel's segments: there
/// a shallow panel (8 segments of 4097 bins and 6 channels are 3 MB) is still in the caches
/// when the products read it, and the stream starts transforming after 8 segments instead of
/// 32. The panels are fixed by the segment index within the record and the channel count
/// alone, so the result is bit for bit the same whatever the number of threads or the
/// chunking of a stream.
///
/// ```
/// assert_eq!(miso_spectral::panel_segments(5), 8);
/// assert_eq!(miso_spectral::panel_segments(7), 32);
/// assert_eq!(miso_spectral::panel_segments(256), 64);
/// ```
pub fn panel_segments(channels: usize) -> usize {
    if channels <= FEW_CHANNELS {
        return FEW_PANEL;
    }
    (channels / 4).max(PANEL_MIN)
}

/// Up to this many channels, panels of [`FEW_PANEL`] segments.
const FEW_CHANNELS: usize = 6;

/// Segments per panel of few channels.
const FEW_PANEL: usize = 8;

/// Segments per transform job: one job transforms `GROUP` consecutive segments of one
/// channel and writes them into the panel, whose bin-major rows then take whole cache lines.
const GROUP: usize = 8;

/// Segments per transform job of a channel-major panel (few channels), which has no rows to
/// fill: a panel of 8 segments of 5 channels is then 10 jobs, enough for two threads.
const DIRECT_GROUP: usize = 4;

/// The most samples (channels × `nperseg`, 2 MB) a transform job gathers from frames in
/// place, all channels of a segment at once, into its slot; frames of larger segments go
/// through columns.
const FRAME_GATHER_MAX: usize = 1 << 18;

/// How the samples of the segments a panel transforms are laid out.
#[derive(Clone, Copy)]
enum Held<'a> {
    /// `head[c]` then `tail[c]`, taken as one sequence, are channel `c`'s.
    Columns {
        head: &'a [&'a [f64]],
        tail: &'a [&'a [f64]],
    },
    /// Row-major frames of `width` samples; channel `c` is sample `columns[c]` of each.
    Frames {
        frames: &'a [f64],
        width: usize,
        columns: &'a [usize],
    },
}

/// A raw view of the panel for the transform jobs, which write disjoint entries of it.
#[derive(Clone, Copy)]
struct PanelPtr(*mut Complex64);

impl PanelPtr {
    /// The pointer (a method, so that closures capture the whole `PanelPtr`).
    fn get(self) -> *mut Complex64 {
        self.0
    }
}

// SAFETY: the pointer is only used by the transform jobs of one panel, each writing entries
// no other job writes (see `run_segments`), while the panel is borrowed mutably.
unsafe impl Send for PanelPtr {}
// SAFETY: as for `Send`.
unsafe impl Sync for PanelPtr {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_non_finite_agrees_with_a_search_value_by_value() {
        let naive = |data: &[f64]| data.iter().position(|v| !v.is_finite());
        for len in [0, 1, 63, 64, 65, 200, 1000] {
            let finite: Vec<f64> = (0..len).map(|i| (i as f64).sin() * 1e300).collect();
            assert_eq!(first_non_finite(&finite), None, "len {len}");
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                for at in [0, 1, 62, 63, 64, 127, 128, 500, 999] {
                    if at >= len {
                        continue;
                    }
                    let mut data = finite.clone();
                    data[at] = bad;
                    // A second one later: the first is the answer.
                    if at + 70 < len {
                        data[at + 70] = f64::NAN;
                    }
                    assert_eq!(first_non_finite(&data), naive(&data), "len {len}, at {at}");
                    assert_eq!(first_non_finite(&data), Some(at));
                }
            }
        }
    }

    #[test]
    fn record_buffers_wait_for_the_first_whole_segment() {
        let welch = WelchConfig::new(1.0, 1 << 18).build().unwrap();
        let mut accumulator = welch.accumulator(2).unwrap();
        let data = vec![0.25; 5000];
        accumulator.push_channels(&[&data, &data]).unwrap();
        assert!(accumulator.panel.is_empty());
        assert!(accumulator.transforms.is_empty());
        assert!(accumulator.pending[0].capacity() <= PENDING_ROOM.max(5000));
        // A segment's worth makes them.
        let more = vec![0.25; 1 << 18];
        accumulator.push_channels(&[&more, &more]).unwrap();
        assert!(!accumulator.panel.is_empty());
        assert!(!accumulator.transforms.is_empty());
        assert_eq!(accumulator.finish().unwrap().segments(), 1);
    }

    #[test]
    fn the_footprint_counts_every_buffer_of_a_small_estimate() {
        let welch = WelchConfig::new(1.0, 64).build().unwrap();
        let footprint = Footprint::of(welch.settings());
        let (channels, threads) = (3, 2);
        let bytes = footprint.accumulator(channels, threads).unwrap();
        let mut accumulator = welch.accumulator(channels).unwrap();
        accumulator.prepare_transforms().unwrap();
        let k = panel_segments(channels);
        let held = 2 * k * 32 + 64;
        let made = accumulator.sums.len() * 16
            + accumulator.panel.len() * 16
            + threads * GROUP * welch.bins() * 16
            + channels * held * 8
            + welch.bins() * 8;
        assert!(bytes >= made, "{bytes} < {made}");
    }

    #[test]
    fn the_panel_is_a_quarter_of_the_totals_from_128_channels() {
        assert_eq!(panel_segments(1), 8);
        assert_eq!(panel_segments(6), 8);
        assert_eq!(panel_segments(7), 32);
        assert_eq!(panel_segments(64), 32);
        for p in [128, 256, 1000] {
            // k·p spectra per bin against p² totals.
            assert!(4 * panel_segments(p) * p <= p * p);
            assert!(panel_segments(p) >= PANEL_MIN);
        }
    }
}

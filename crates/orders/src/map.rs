//! Welch segments sorted into rpm bins: one spectral matrix per bin.

use crate::{positive, OrderError, Result};
use miso_spectral::{SpectralMatrix, Welch, WelchAccumulator};
use rayon::prelude::*;
use std::collections::BTreeMap;

/// The most rpm bins a map may have.
pub const MAX_BINS: usize = 100_000;

/// What [`rpm_map`] is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct RpmMapRequest {
    /// Bin width S, rpm: bins are centred on multiples of S.
    pub rpm_step: f64,
    /// Bins whose centres lie in `[lo, hi]`, rpm; `None`: from the lowest to the highest
    /// bin any segment falls in.
    pub range: Option<(f64, f64)>,
}

/// One rpm bin of a map.
#[derive(Debug, Clone)]
pub struct RpmBin {
    /// Centre of the bin, rpm.
    pub rpm: f64,
    /// Welch segments whose mean speed falls in the bin.
    pub segments: usize,
    /// Their spectral matrix (`None` without segments).
    pub matrix: Option<SpectralMatrix>,
}

/// An rpm map: the bins in increasing speed ([`RpmBin`]s, or what [`rpm_map_each`] made of
/// each).
#[derive(Debug, Clone)]
pub struct RpmMap<B = RpmBin> {
    /// The bins, lowest first, every bin of the range (with or without segments).
    pub bins: Vec<B>,
    /// The mean speed of each Welch segment of the record, rpm, in segment order.
    pub segment_rpm: Vec<f64>,
}

/// The index `b` of the bin of speed `rpm` (centre `b·step`): `round(rpm / step)`, halves
/// away from zero.
///
/// ```
/// assert_eq!(miso_orders::rpm_bin(1024.9, 50.0), 20);
/// assert_eq!(miso_orders::rpm_bin(1025.0, 50.0), 21);
/// ```
pub fn rpm_bin(rpm: f64, step: f64) -> i64 {
    (rpm / step).round() as i64
}

/// The rpm bins a map covers: those of `range` (`LO:HI`, rpm, both inclusive) or, without one,
/// from the lowest to the highest of `bins` (which is not empty); the first bin's index and the
/// number of bins, at most [`MAX_BINS`].
pub(crate) fn bin_range(
    bins: &[i64],
    range: Option<(f64, f64)>,
    step: f64,
) -> Result<(i64, usize)> {
    let (first, last) = match range {
        Some((lo, hi)) => {
            if !(lo.is_finite() && hi.is_finite()) || lo > hi {
                return Err(OrderError::EmptyRange { lo, hi });
            }
            (
                (lo / step - 1e-9).ceil() as i64,
                (hi / step + 1e-9).floor() as i64,
            )
        }
        None => (
            *bins.iter().min().expect("one bin at least"),
            *bins.iter().max().expect("one bin at least"),
        ),
    };
    if last < first {
        return Err(OrderError::EmptyRange {
            lo: first as f64 * step,
            hi: last as f64 * step,
        });
    }
    let count = (last - first + 1) as usize;
    if count > MAX_BINS {
        return Err(OrderError::TooManyBins {
            bins: count,
            max: MAX_BINS,
        });
    }
    Ok((first, count))
}

/// Each Welch segment of `channels` (segment `s` covers samples `s·D .. s·D + nperseg`,
/// `D` the hop) goes to the bin of its mean speed `mean(rpm[s·D .. s·D + nperseg])`; each
/// bin's segments give its spectral matrix, exactly as [`Welch::spectral_matrix`] would of
/// those segments alone:
///
/// ```text
/// G_b(f) = c(f) / n_b · Σ_{s in bin b} conj(X_s(f)) X_s(f)ᵀ
/// ```
///
/// Consecutive segments of a bin are streamed as one stretch of the record and stretches
/// are merged ([`WelchAccumulator::merge`]), so a record whose segments all fall in one bin
/// gives, bit for bit, the matrix of the whole record.
///
/// ```
/// use miso_orders::{rpm_map, RpmMapRequest};
/// use miso_spectral::WelchConfig;
/// let welch = WelchConfig::new(1000.0, 256).build().unwrap();
/// let x: Vec<f64> = (0..4096).map(|n| (0.3 * n as f64).sin() + (n % 7) as f64).collect();
/// // A speed sweeping 1000 → 2000 rpm; bins of 500 rpm.
/// let rpm: Vec<f64> = (0..4096).map(|n| 1000.0 + 1000.0 * n as f64 / 4095.0).collect();
/// let request = RpmMapRequest { rpm_step: 500.0, range: None };
/// let map = rpm_map(&welch, &[&x], &rpm, &request).unwrap();
/// assert_eq!(map.bins.iter().map(|b| b.rpm).collect::<Vec<_>>(), [1000.0, 1500.0, 2000.0]);
/// let total: usize = map.bins.iter().map(|b| b.segments).sum();
/// assert_eq!(total, welch.settings().segments_in(4096));
/// ```
pub fn rpm_map(
    welch: &Welch,
    channels: &[&[f64]],
    rpm: &[f64],
    request: &RpmMapRequest,
) -> Result<RpmMap> {
    rpm_map_each(welch, channels, rpm, request, Ok)
}

/// [`rpm_map`], each bin handed to `each` on the thread that made its matrix, as soon as it
/// is made: an analysis there reads the matrix while it is in cache, and the memory it
/// frees is what the thread's next bin takes. The bins are collected in order; the first
/// bin's error is the one returned.
///
/// ```
/// use miso_orders::{map::rpm_map_each, RpmMapRequest};
/// use miso_spectral::WelchConfig;
/// let welch = WelchConfig::new(1000.0, 256).build().unwrap();
/// let x: Vec<f64> = (0..4096).map(|n| (0.3 * n as f64).sin() + (n % 7) as f64).collect();
/// let rpm: Vec<f64> = (0..4096).map(|n| 1000.0 + 1000.0 * n as f64 / 4095.0).collect();
/// let request = RpmMapRequest { rpm_step: 500.0, range: None };
/// let counts = rpm_map_each(&welch, &[&x], &rpm, &request, |bin| Ok(bin.segments)).unwrap();
/// assert_eq!(counts.bins.iter().sum::<usize>(), welch.settings().segments_in(4096));
/// ```
pub fn rpm_map_each<B: Send>(
    welch: &Welch,
    channels: &[&[f64]],
    rpm: &[f64],
    request: &RpmMapRequest,
    each: impl Fn(RpmBin) -> Result<B> + Sync,
) -> Result<RpmMap<B>> {
    positive("the rpm step", request.rpm_step)?;
    crate::check_rpm(rpm)?;
    crate::check_channels(channels, rpm.len())?;
    let settings = welch.settings();
    let (n, hop) = (settings.nperseg, settings.step());
    let segments = settings.segments_in(rpm.len());
    if segments == 0 {
        return Err(OrderError::TooShort {
            needed: n,
            got: rpm.len(),
        });
    }
    // Each segment's mean speed and bin, as `MapStream` finds them.
    let segment_rpm: Vec<f64> = (0..segments)
        .into_par_iter()
        .map(|s| rpm[s * hop..s * hop + n].iter().sum::<f64>() / n as f64)
        .collect();
    let segment_bins: Vec<i64> = segment_rpm
        .iter()
        .map(|&mean| rpm_bin(mean, request.rpm_step))
        .collect();
    let (first, count) = bin_range(&segment_bins, request.range, request.rpm_step)?;
    // The stretches of each bin of the range, in segment order: runs of consecutive
    // segments in one bin.
    let mut stretches: Vec<Vec<std::ops::Range<usize>>> = vec![Vec::new(); count];
    let mut s0 = 0;
    for s in 1..=segments {
        if s == segments || segment_bins[s] != segment_bins[s0] {
            let k = segment_bins[s0] - first;
            if (0..count as i64).contains(&k) {
                stretches[k as usize].push(s0..s);
            }
            s0 = s;
        }
    }
    // The bins on every thread; in each, its stretches summed one by one and merged in
    // order, as `MapStream` sums them: the same bits. A stretch's accumulator (its panel and
    // transforms) is made once per thread at most and handed from bin to bin.
    let p = channels.len();
    let spares = std::sync::Mutex::new(Vec::<WelchAccumulator>::new());
    let bins: Vec<Result<B>> = stretches
        .into_par_iter()
        .enumerate()
        .map(|(k, runs)| {
            let segments: usize = runs.iter().map(|r| r.len()).sum();
            let mut sums: Option<WelchAccumulator> = None;
            if !runs.is_empty() {
                let spare = spares
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .pop();
                let mut stretch = match spare {
                    Some(stretch) => stretch,
                    None => welch.accumulator(p)?,
                };
                for run in runs {
                    let samples = run.start * hop..(run.end - 1) * hop + n;
                    let pieces: Vec<&[f64]> =
                        channels.iter().map(|c| &c[samples.clone()]).collect();
                    stretch.push_channels(&pieces)?;
                    // As `MapStream` merges: the first stretch's sums moved, later ones added.
                    match &mut sums {
                        Some(total) => stretch.drain_into(total)?,
                        empty => *empty = Some(stretch.take()?),
                    }
                }
                spares
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .push(stretch);
            }
            each(RpmBin {
                rpm: (first + k as i64) as f64 * request.rpm_step,
                segments,
                matrix: sums.map(WelchAccumulator::finish).transpose()?,
            })
        })
        .collect();
    Ok(RpmMap {
        bins: bins.into_iter().collect::<Result<_>>()?,
        segment_rpm,
    })
}

/// [`rpm_map`] of a record that arrives in pieces: each Welch segment goes to its bin as
/// soon as its last sample arrives, and only the samples of one segment are held, so memory
/// does not grow with the record (one spectral matrix per rpm bin, one speed per segment).
/// Pieces of any length give, bit for bit, the map of the whole record.
///
/// ```
/// use miso_orders::{map::MapStream, rpm_map, RpmMapRequest};
/// use miso_spectral::WelchConfig;
/// let welch = WelchConfig::new(1000.0, 256).build().unwrap();
/// let x: Vec<f64> = (0..4096).map(|n| (0.3 * n as f64).sin() + (n % 7) as f64).collect();
/// let rpm: Vec<f64> = (0..4096).map(|n| 1000.0 + 1000.0 * n as f64 / 4095.0).collect();
/// let request = RpmMapRequest { rpm_step: 500.0, range: None };
/// let whole = rpm_map(&welch, &[&x], &rpm, &request).unwrap();
/// let mut stream = MapStream::new(&welch, 1, &request).unwrap();
/// for (piece, speed) in x.chunks(1000).zip(rpm.chunks(1000)) {
///     stream.push(&[piece], speed).unwrap();
/// }
/// let streamed = stream.finish(None).unwrap();
/// assert_eq!(streamed.segment_rpm, whole.segment_rpm);
/// let (a, b) = (whole.bins[1].matrix.as_ref().unwrap(), streamed.bins[1].matrix.as_ref().unwrap());
/// assert_eq!(a.matrix(3), b.matrix(3));
/// ```
pub struct MapStream<'w> {
    welch: &'w Welch,
    channels: usize,
    step: f64,
    range: Option<(i64, i64)>,
    request_range: Option<(f64, f64)>,
    nperseg: usize,
    hop: usize,
    /// Pending samples per channel, the first at absolute index `start`.
    pending: Vec<Vec<f64>>,
    pending_rpm: Vec<f64>,
    start: usize,
    /// Samples pushed so far.
    samples: usize,
    /// The stretch being accumulated: its bin and sums.
    open: Option<(i64, WelchAccumulator)>,
    /// The accumulator of the last stretch closed, emptied: the next stretch's, so that its
    /// transforms and buffers are made once per map rather than once per stretch.
    spare: Option<WelchAccumulator>,
    /// Finished stretches merged per bin, with the bin's segment count.
    bins: BTreeMap<i64, (Option<WelchAccumulator>, usize)>,
    segment_rpm: Vec<f64>,
    /// Lowest and highest bin of any segment.
    seen: Option<(i64, i64)>,
}

impl<'w> MapStream<'w> {
    /// A map of `channels` channels by `welch`'s plan, as `request` asks.
    pub fn new(welch: &'w Welch, channels: usize, request: &RpmMapRequest) -> Result<Self> {
        positive("the rpm step", request.rpm_step)?;
        let step = request.rpm_step;
        let range = match request.range {
            Some(range) => {
                let (first, count) = bin_range(&[], Some(range), step)?;
                Some((first, first + count as i64 - 1))
            }
            None => None,
        };
        let settings = welch.settings();
        Ok(Self {
            welch,
            channels,
            step,
            range,
            request_range: request.range,
            nperseg: settings.nperseg,
            hop: settings.step(),
            pending: vec![Vec::new(); channels],
            pending_rpm: Vec::new(),
            start: 0,
            samples: 0,
            open: None,
            spare: None,
            bins: BTreeMap::new(),
            segment_rpm: Vec::new(),
            seen: None,
        })
    }

    /// The next samples: `channels[c]` of each channel and the speed at each, rpm, all of
    /// one length. Speeds must be finite and above 0, samples finite.
    pub fn push(&mut self, channels: &[&[f64]], rpm: &[f64]) -> Result<()> {
        if channels.len() != self.channels {
            return Err(OrderError::Length {
                channel: channels.len(),
                expected: self.channels,
                got: channels.len(),
            });
        }
        for (channel, data) in channels.iter().enumerate() {
            if data.len() != rpm.len() {
                return Err(OrderError::Length {
                    channel,
                    expected: rpm.len(),
                    got: data.len(),
                });
            }
            if let Some(n) = miso_spectral::first_non_finite(data) {
                return Err(OrderError::NonFiniteData {
                    channel,
                    sample: self.samples + n,
                    value: data[n],
                });
            }
        }
        for (n, &value) in rpm.iter().enumerate() {
            if !value.is_finite() {
                return Err(OrderError::NonFinite {
                    sample: self.samples + n,
                    value,
                });
            }
            if value <= 0.0 {
                return Err(OrderError::NonPositiveSpeed {
                    sample: self.samples + n,
                    rpm: value,
                });
            }
        }
        for (pending, data) in self.pending.iter_mut().zip(channels) {
            pending.extend_from_slice(data);
        }
        self.pending_rpm.extend_from_slice(rpm);
        self.samples += rpm.len();
        self.drain()
    }

    /// Every segment whose samples have all arrived goes to its bin.
    fn drain(&mut self) -> Result<()> {
        let (n, hop) = (self.nperseg, self.hop);
        loop {
            let s = self.segment_rpm.len();
            let begin = s * hop;
            if begin + n > self.samples {
                break;
            }
            let offset = begin - self.start;
            let mean = self.pending_rpm[offset..offset + n].iter().sum::<f64>() / n as f64;
            self.segment_rpm.push(mean);
            let bin = rpm_bin(mean, self.step);
            self.seen = Some(match self.seen {
                Some((lo, hi)) => (lo.min(bin), hi.max(bin)),
                None => (bin, bin),
            });
            let wanted = self.range.is_none_or(|(lo, hi)| (lo..=hi).contains(&bin));
            let continues = matches!(&self.open, Some((open, _)) if *open == bin) && s > 0;
            if !continues {
                self.close()?;
            }
            if wanted {
                // A continued stretch needs the segment's last `hop` samples, a new one all.
                let from = if continues { offset + n - hop } else { offset };
                let pieces: Vec<&[f64]> =
                    self.pending.iter().map(|c| &c[from..offset + n]).collect();
                let accumulator = match &mut self.open {
                    Some((_, accumulator)) if continues => accumulator,
                    open => {
                        let fresh = match self.spare.take() {
                            Some(spare) => spare,
                            None => self.welch.accumulator(self.channels)?,
                        };
                        &mut open.insert((bin, fresh)).1
                    }
                };
                accumulator.push_channels(&pieces)?;
                self.bins.entry(bin).or_insert((None, 0)).1 += 1;
            }
            // Samples before the next segment's start are no longer needed.
            let keep_from = (s + 1) * hop;
            if keep_from - self.start >= 1 << 16 || keep_from - self.start > 4 * n {
                let cut = keep_from - self.start;
                for pending in &mut self.pending {
                    pending.drain(..cut);
                }
                self.pending_rpm.drain(..cut);
                self.start = keep_from;
            }
        }
        Ok(())
    }

    /// Merge the open stretch into its bin, and keep its emptied accumulator for the next.
    fn close(&mut self) -> Result<()> {
        if let Some((bin, mut stretch)) = self.open.take() {
            let slot = &mut self.bins.entry(bin).or_insert((None, 0)).0;
            // A bin keeps an accumulator that is only merged into: it holds its sums, not the
            // sample and transform buffers of a stream, which go with the stretch. Its first
            // stretch's sums are moved into it; later ones are added, bit for bit
            // `sums.merge(stretch)`.
            match slot {
                Some(sums) => stretch.drain_into(sums)?,
                empty => *empty = Some(stretch.take()?),
            }
            self.spare = Some(stretch);
        }
        Ok(())
    }

    /// The map, its matrices labelled with the sampling rate `fs` (Hz) when given (a rate
    /// known only at the end of the record), otherwise with the plan's.
    pub fn finish(mut self, fs: Option<f64>) -> Result<RpmMap> {
        self.close()?;
        let Some((lo, hi)) = self.seen else {
            return Err(OrderError::TooShort {
                needed: self.nperseg,
                got: self.samples,
            });
        };
        let (first, count) = bin_range(&[lo, hi], self.request_range, self.step)?;
        let sums: Vec<(i64, Option<WelchAccumulator>, usize)> = (0..count)
            .map(|k| {
                let b = first + k as i64;
                let (accumulator, segments) = self.bins.remove(&b).unwrap_or((None, 0));
                (b, accumulator, segments)
            })
            .collect();
        // Each bin's matrix on whichever thread is free; collected in order, so the first
        // bin's error is the one returned.
        let step = self.step;
        let bins: Vec<Result<RpmBin>> = sums
            .into_par_iter()
            .map(|(b, accumulator, segments)| {
                let matrix = match accumulator {
                    Some(mut accumulator) => {
                        if let Some(fs) = fs {
                            accumulator.set_sample_rate(fs)?;
                        }
                        Some(accumulator.finish()?)
                    }
                    None => None,
                };
                Ok(RpmBin {
                    rpm: b as f64 * step,
                    segments,
                    matrix,
                })
            })
            .collect();
        Ok(RpmMap {
            bins: bins.into_iter().collect::<Result<_>>()?,
            segment_rpm: self.segment_rpm,
        })
    }
}

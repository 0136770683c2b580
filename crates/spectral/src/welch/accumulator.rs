//! The accumulator: chunks of samples in, segments cut and transformed, panels of their
//! spectra multiplied into the totals.

use super::*;

/// Accumulates the cross-spectral matrix from chunks of samples of any size.
///
/// Feeding the record in chunks gives bit for bit the result of
/// [`Welch::spectral_matrix`] on the whole record, whatever the chunk sizes and whatever the
/// number of threads. Memory is `O(channels × nperseg)` plus the `bins × channels²` sums,
/// whatever the record's length.
///
/// Segments are transformed and multiplied in fixed panels of `k` ([`panel_segments`])
/// consecutive segments of a record, on the [rayon] thread pool (its size, e.g.
/// `RAYON_NUM_THREADS`, sets the parallelism, not the result): the transforms of a panel are
/// shared out by channel and group of segments, its products by bins. A stream therefore
/// holds back up to a panel's worth of samples before it transforms them.
///
/// [`state`](Self::state) saves the accumulator at any point ([`WelchState`]) and
/// [`from_state`](Self::from_state) restores it, bit for bit; [`merge`](Self::merge) adds
/// the estimate of another record (the segment-weighted mean of the two).
///
/// Sizes come from the parameters: [`Welch::accumulator`] refuses, as
/// [`SpectralError::SizeOverflow`] or [`SpectralError::OutOfMemory`], an accumulator whose
/// buffers could not be had, and the buffers only segments need (transforms, block spectra)
/// are made when the first segment is complete, so a record shorter than `nperseg` never
/// allocates them.
pub struct WelchAccumulator {
    pub(super) plan: Welch,
    pub(super) channels: usize,
    /// Samples not yet consumed, per channel.
    pub(super) pending: Vec<Vec<f64>>,
    /// One segment transform per thread, made on first use.
    pub(super) transforms: Vec<Mutex<Slot>>,
    /// The spectra of one panel of `count ≤ k` segments: bin-major (per bin the `count × p`
    /// column-major matrix of the panel's segments) for faer, channel-major (each segment's
    /// spectrum whole) for the direct products of few channels (see [`products`]); packed at
    /// the front either way, so that a record's last, partial panel is as compact as a whole
    /// one (an rpm map's stretches are mostly such panels; spread over a whole panel's room
    /// they took a new page for almost every bin). Made by [`fresh_zeros`] when the first
    /// segment is complete.
    pub(super) panel: Vec<Complex64>,
    /// Per bin, the lower triangle of the `p × p` column-major sums `Σ conj(X_i)·X_j` (see
    /// [`products`]): of every record merged in, then of the open one.
    pub(super) sums: Vec<Complex64>,
    /// Segments summed, over all records.
    pub(super) segments: usize,
    /// Samples per channel received, over all records.
    pub(super) samples: usize,
    /// Segments summed of the open record (the one `push_*` adds to); the panels are
    /// numbered from its start.
    pub(super) record_segments: usize,
    /// Samples per channel received of the open record.
    pub(super) record_samples: usize,
    /// Samples still to drop before the next record starts (after a non-finite sample).
    pub(super) discard: usize,
    /// Segments left out because they touch a non-finite sample.
    pub(super) dropped_segments: usize,
    /// The first non-finite sample dropped: channel, 0-based sample of the stream, value.
    pub(super) first_dropped: Option<(usize, usize, f64)>,
}

impl WelchAccumulator {
    /// An empty accumulator; `Footprint::accumulator` has checked that the sizes fit.
    pub(super) fn new(plan: Welch, channels: usize) -> Result<Self, SpectralError> {
        let settings = plan.settings.clone();
        // Room for what a stream holds back at most (see `drain_segments`) with a chunk of
        // the same again: the buffers then do not grow by copying themselves as it starts.
        // Up to `PENDING_ROOM` samples per channel; beyond that they grow with the data.
        let held_back = panel_segments(channels).saturating_mul(settings.step());
        let room = held_back
            .saturating_add(settings.nperseg)
            .saturating_mul(2)
            .min(PENDING_ROOM);
        let mut pending = Vec::new();
        try_grow("pending samples", &mut pending, channels)?;
        for _ in 0..channels {
            let mut samples = Vec::new();
            try_grow("pending samples", &mut samples, room)?;
            pending.push(samples);
        }
        Ok(WelchAccumulator {
            pending,
            transforms: Vec::new(),
            panel: Vec::new(),
            sums: written_zeros("Welch sums", settings.bins() * channels * channels)?,
            segments: 0,
            samples: 0,
            record_segments: 0,
            record_samples: 0,
            discard: 0,
            dropped_segments: 0,
            first_dropped: None,
            channels,
            plan,
        })
    }

    /// Segments per panel (see [`panel_segments`]).
    pub(super) fn panel_len(&self) -> usize {
        panel_segments(self.channels)
    }

    /// Make what transforming segments needs (one segment transform per thread and the
    /// panel), if not made yet: only once a segment is complete, so a record shorter than
    /// `nperseg` never allocates them.
    pub(super) fn prepare_transforms(&mut self) -> Result<(), SpectralError> {
        let threads = rayon::current_num_threads().max(1);
        let bins = self.plan.settings.bins();
        if self.transforms.len() < threads {
            let missing = threads - self.transforms.len();
            try_grow("segment transforms", &mut self.transforms, missing)?;
            while self.transforms.len() < threads {
                self.transforms.push(Mutex::new(Slot {
                    transform: self.plan.try_segment_transform()?,
                    group: fresh_zeros("group spectra", GROUP * bins)?,
                    bridge: try_zeroed("segment samples", self.plan.settings.nperseg)?,
                }));
            }
        }
        if self.panel.is_empty() {
            self.panel = fresh_zeros("Welch panel", self.panel_len() * self.channels * bins)?;
        }
        Ok(())
    }

    /// Room in `pending` for `len` more samples per channel, and the transforms if those
    /// complete a segment: everything a push may need, before it changes anything.
    pub(super) fn prepare_push(&mut self, len: usize) -> Result<(), SpectralError> {
        for pending in &mut self.pending {
            try_grow("pending samples", pending, len)?;
        }
        if self.pending[0].len() + len >= self.plan.settings.nperseg {
            self.prepare_transforms()?;
        }
        Ok(())
    }

    /// Number of channels.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Segments accumulated so far (transformed and summed; a stream may hold back a few).
    pub fn segments(&self) -> usize {
        self.segments
    }

    /// Samples per channel received so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// The settings the result will carry (after any [`set_sample_rate`](Self::set_sample_rate)).
    pub fn settings(&self) -> &WelchSettings {
        &self.plan.settings
    }

    /// Re-label the estimate with the sampling rate `fs`, at any time before
    /// [`finish`](Self::finish).
    ///
    /// The sums do not depend on `fs`; only the density scale `1/(fs·Σw²)` and the bin
    /// frequencies do, and both are applied in `finish`. The result is therefore bit for bit
    /// the one of a plan built with `fs` from the start. This lets a reader that learns the
    /// sampling rate only at the end of a stream (from a time column,
    /// `fs = (n − 1)/(t_last − t_0)`) start accumulating at once.
    pub fn set_sample_rate(&mut self, fs: f64) -> Result<(), SpectralError> {
        if !(fs.is_finite() && fs > 0.0) {
            return Err(SpectralError::SampleRate(fs));
        }
        let mut settings = (*self.plan.settings).clone();
        settings.fs = fs;
        settings.scale = scale_for(settings.scaling, fs, &settings.window);
        self.plan.settings = Arc::new(settings);
        Ok(())
    }

    /// Add the next samples of every channel (`chunk[c]` is channel `c`; equal lengths).
    pub fn push_channels(&mut self, chunk: &[&[f64]]) -> Result<(), SpectralError> {
        if chunk.len() != self.channels {
            return Err(SpectralError::ChannelLength {
                channel: chunk.len(),
                expected: self.channels,
                got: chunk.len(),
            });
        }
        let len = chunk[0].len();
        for (channel, data) in chunk.iter().enumerate() {
            if data.len() != len {
                return Err(SpectralError::ChannelLength {
                    channel,
                    expected: len,
                    got: data.len(),
                });
            }
        }
        if self.plan.non_finite == NonFinite::Error {
            check_channels(chunk, self.record_samples)?;
        }
        if self.plan.non_finite == NonFinite::DropSegments {
            return self.push_dropping(chunk);
        }
        self.push_finite(chunk)
    }

    /// Add finite samples of every channel (equal lengths, checked).
    ///
    /// Where the samples held and those of `chunk` complete whole panels, the panels are
    /// transformed straight from both (see [`run_segments`](Self::run_segments)), and only
    /// the samples later segments need are kept: the push itself is not copied. The panels
    /// are the ones the samples would make held all together, so the sums are the same bits.
    pub(super) fn push_finite(&mut self, chunk: &[&[f64]]) -> Result<(), SpectralError> {
        let len = chunk[0].len();
        let held = self.pending[0].len();
        let step = self.plan.settings.step();
        let k = self.panel_len();
        let whole = self.plan.settings.segments_in(held + len) / k * k;
        let consumed = whole * step;
        let kept = held + len - consumed;
        self.prepare_push(kept.saturating_sub(held))?;
        if whole > 0 {
            self.prepare_transforms()?;
            let pending = std::mem::take(&mut self.pending);
            let run = {
                let head: Vec<&[f64]> = pending.iter().map(Vec::as_slice).collect();
                // `push_*` checked the samples already.
                self.run_segments(&head, chunk, whole, false)
            };
            self.pending = pending;
            run?;
        }
        for (pending, data) in self.pending.iter_mut().zip(chunk) {
            if consumed >= held {
                pending.clear();
                pending.extend_from_slice(&data[consumed - held..]);
            } else {
                pending.drain(..consumed);
                pending.extend_from_slice(data);
            }
        }
        self.samples += len;
        self.record_samples += len;
        Ok(())
    }

    /// [`NonFinite::DropSegments`]: push the finite runs of `chunk`, cutting the record at
    /// each non-finite sample (see [`NonFinite`]).
    pub(super) fn push_dropping(&mut self, chunk: &[&[f64]]) -> Result<(), SpectralError> {
        let len = chunk[0].len();
        let mut at = 0;
        while at < len {
            if self.discard > 0 {
                let skipped = self.discard.min(len - at);
                at += skipped;
                self.discard -= skipped;
                self.samples += skipped;
                continue;
            }
            let bad = chunk
                .iter()
                .enumerate()
                .filter_map(|(c, data)| {
                    let run = &data[at..];
                    first_non_finite(run).map(|i| (at + i, c))
                })
                .min();
            let end = bad.map_or(len, |(row, _)| row);
            if end > at {
                let run: Vec<&[f64]> = chunk.iter().map(|data| &data[at..end]).collect();
                self.push_finite(&run)?;
            }
            at = end;
            if let Some((row, channel)) = bad {
                self.first_dropped
                    .get_or_insert((channel, self.samples, chunk[channel][row]));
                self.cut_record()?;
            }
        }
        Ok(())
    }

    /// Close the open record at a non-finite sample, the next one to arrive: sum its whole
    /// segments, count those that hold the sample, and drop the samples up to the grid's
    /// next segment start, where the next record begins.
    pub(super) fn cut_record(&mut self) -> Result<(), SpectralError> {
        let settings = self.plan.settings.clone();
        let (n, step) = (settings.nperseg, settings.step());
        let bad = self.record_samples;
        // Segments `s` with `s·step ≤ bad < s·step + n`.
        let last = bad / step;
        let first = (bad + 1).saturating_sub(n).div_ceil(step);
        self.dropped_segments += last + 1 - first.min(last + 1);
        self.close_record()?;
        self.discard = (last + 1) * step - bad;
        Ok(())
    }

    /// Segments left out because they hold a non-finite sample ([`NonFinite::DropSegments`]).
    pub fn dropped_segments(&self) -> usize {
        self.dropped_segments
    }

    /// The first non-finite sample met under [`NonFinite::DropSegments`]: its channel, its
    /// 0-based index in the stream and its value.
    pub fn first_dropped(&self) -> Option<(usize, usize, f64)> {
        self.first_dropped
    }

    /// Add whole frames of `width` interleaved samples, of which channel `c` is sample
    /// `columns[c]` (`frames[n·width + columns[c]]` is sample `n` of channel `c`): the rows of
    /// a C-ordered `(rows, width)` array, read where they are.
    ///
    /// The same as [`push_channels`](Self::push_channels) of the columns `columns`, bit for
    /// bit, and with the same errors: under [`NonFinite::Error`] the first channel (in the
    /// order of `columns`) that holds a non-finite sample is reported, at its first. Whole
    /// panels are transformed straight from the frames (each segment gathered into its
    /// thread's slot); only the samples later segments need are copied.
    ///
    /// ```
    /// use miso_spectral::WelchConfig;
    /// let welch = WelchConfig::new(100.0, 8).build().unwrap();
    /// // Three columns a, b, c; the accumulator takes c then a.
    /// let frames: Vec<f64> = (0..96).map(|i| ((i * 7 % 11) as f64).sin()).collect();
    /// let column = |k: usize| -> Vec<f64> { frames.iter().skip(k).step_by(3).copied().collect() };
    /// let mut by_frames = welch.accumulator(2).unwrap();
    /// by_frames.push_frames(&frames, 3, &[2, 0]).unwrap();
    /// let mut by_columns = welch.accumulator(2).unwrap();
    /// by_columns.push_channels(&[&column(2), &column(0)]).unwrap();
    /// let (a, b) = (by_frames.finish().unwrap(), by_columns.finish().unwrap());
    /// assert!((0..a.bins()).all(|k| a.matrix(k) == b.matrix(k)));
    /// ```
    pub fn push_frames(
        &mut self,
        frames: &[f64],
        width: usize,
        columns: &[usize],
    ) -> Result<(), SpectralError> {
        if width == 0 || columns.len() != self.channels || columns.iter().any(|&c| c >= width) {
            return Err(SpectralError::FrameColumns {
                columns: columns.to_vec(),
                width,
                channels: self.channels,
            });
        }
        if !frames.len().is_multiple_of(width) {
            return Err(SpectralError::PartialFrame {
                len: frames.len(),
                channels: width,
            });
        }
        let rows = frames.len() / width;
        if rows == 0 {
            return Ok(());
        }
        if self.plan.non_finite == NonFinite::Error {
            check_frames(frames, width, columns, self.record_samples)?;
        }
        let held = self.pending[0].len();
        let direct = products::direct(Kernels::detect(), self.channels, self.panel_len());
        let gathered = self.channels * self.plan.settings.nperseg <= FRAME_GATHER_MAX;
        if self.plan.non_finite == NonFinite::DropSegments || held > 0 || !direct || !gathered {
            // Samples held from an earlier push, a record to cut at non-finite samples, or
            // many channels (whose frames a transform job per channel would read once per
            // channel): through the columns.
            let split = columns_of_frames(frames, width, columns);
            let chunk: Vec<&[f64]> = split.iter().map(Vec::as_slice).collect();
            return match self.plan.non_finite {
                NonFinite::DropSegments => self.push_dropping(&chunk),
                NonFinite::Error => self.push_finite(&chunk),
            };
        }
        let step = self.plan.settings.step();
        let k = self.panel_len();
        let whole = self.plan.settings.segments_in(rows) / k * k;
        let consumed = whole * step;
        self.prepare_push(rows - consumed)?;
        if whole > 0 {
            self.prepare_transforms()?;
            let held = Held::Frames {
                frames,
                width,
                columns,
            };
            // Checked above.
            self.run_held(held, whole, false)?;
        }
        for (c, pending) in self.pending.iter_mut().enumerate() {
            let rest = &frames[consumed * width..];
            pending.extend(rest.iter().skip(columns[c]).step_by(width));
        }
        self.samples += rows;
        self.record_samples += rows;
        Ok(())
    }

    /// Add whole frames of interleaved samples (`frames[n·channels + c]` is channel `c`).
    pub fn push_interleaved(&mut self, frames: &[f64]) -> Result<(), SpectralError> {
        if !frames.len().is_multiple_of(self.channels) {
            return Err(SpectralError::PartialFrame {
                len: frames.len(),
                channels: self.channels,
            });
        }
        // One search serves both policies.
        let bad = first_non_finite(frames);
        if self.plan.non_finite == NonFinite::DropSegments && (self.discard > 0 || bad.is_some()) {
            let columns: Vec<Vec<f64>> = (0..self.channels)
                .map(|c| {
                    frames
                        .iter()
                        .skip(c)
                        .step_by(self.channels)
                        .copied()
                        .collect()
                })
                .collect();
            let chunk: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
            return self.push_dropping(&chunk);
        }
        if let Some(i) = bad {
            return Err(SpectralError::NonFinite {
                channel: i % self.channels,
                sample: self.record_samples + i / self.channels,
                value: frames[i],
            });
        }
        let len = frames.len() / self.channels;
        self.prepare_push(len)?;
        for (c, pending) in self.pending.iter_mut().enumerate() {
            pending.extend(frames.iter().skip(c).step_by(self.channels));
        }
        self.samples += len;
        self.record_samples += len;
        self.drain_segments(false)
    }

    /// Transform the segments held in `pending` and keep the samples later segments need.
    ///
    /// Unless `all`, only whole panels are transformed.
    pub(super) fn drain_segments(&mut self, all: bool) -> Result<(), SpectralError> {
        let settings = self.plan.settings.clone();
        let available = settings.segments_in(self.pending[0].len());
        let segments = if all {
            available
        } else {
            let k = self.panel_len();
            (available / k) * k
        };
        if segments == 0 {
            return Ok(());
        }
        let pending = std::mem::take(&mut self.pending);
        let run = {
            let data: Vec<&[f64]> = pending.iter().map(Vec::as_slice).collect();
            // `push_*` checked the samples already.
            self.run_segments(&data, &[], segments, false)
        };
        self.pending = pending;
        run?;
        let consumed = segments * settings.step();
        for p in &mut self.pending {
            p.drain(..consumed.min(p.len()));
        }
        Ok(())
    }

    /// Transform segments `0 .. segments` of the samples `head` then `tail` of each channel,
    /// taken as one sequence (segment `s` starts at `s·step`; `tail` may be empty, `&[]`,
    /// when `head` holds them all), and add them to the sums, panel by panel. Every panel but
    /// the last must be whole. A segment that begins in `head` and ends in `tail` is copied
    /// into its thread's slot first; every other one is read where it is.
    ///
    /// With `check`, also tells whether every sample of the segments is finite (`false` when
    /// any is not; the sums are then of no use).
    pub(super) fn run_segments(
        &mut self,
        head: &[&[f64]],
        tail: &[&[f64]],
        segments: usize,
        check: bool,
    ) -> Result<bool, SpectralError> {
        self.run_held(Held::Columns { head, tail }, segments, check)
    }

    /// [`run_segments`](Self::run_segments) of samples laid out as `held` says: the
    /// segments of row-major frames (few channels, the direct products only, checked for
    /// non-finite samples before: `check` false) are gathered into their thread's slot, all
    /// the channels of a segment by one job, and transformed from there, so that they are
    /// the same values, and give the same bits, as the same samples held in columns.
    pub(super) fn run_held(
        &mut self,
        held: Held<'_>,
        segments: usize,
        check: bool,
    ) -> Result<bool, SpectralError> {
        if segments == 0 {
            return Ok(true);
        }
        let finite = AtomicBool::new(true);
        self.prepare_transforms()?;
        let settings = &*self.plan.settings;
        let (bins, n, step) = (settings.bins(), settings.nperseg, settings.step());
        let p = self.channels;
        let k = self.panel_len();
        // Every call but the last of a record starts on a whole panel.
        debug_assert!(self.record_segments.is_multiple_of(k));
        let transforms = &self.transforms;
        for first in (0..segments).step_by(k) {
            let count = k.min(segments - first);
            // Few channels: the spectra go straight into a channel-major panel, and the
            // products take whole stripes of bins (see [`products`]); otherwise bin-major,
            // for faer.
            let kernels = Kernels::detect();
            let direct = products::direct(kernels, p, count);
            let group_len = if direct { DIRECT_GROUP } else { GROUP };
            let groups = count.div_ceil(group_len);
            let panel = PanelPtr(self.panel.as_mut_ptr());
            // The transforms of the panel, one job per (channel, group of segments), taken by
            // whichever thread is free; each thread uses the transform and buffers of its own
            // slot, so the lock is never contended. Frames go one job per segment, every
            // channel in turn: the frames a segment spans are read from memory once, and its
            // channels gathered from the cache.
            let by_segment = matches!(held, Held::Frames { .. });
            debug_assert!(
                !by_segment || (direct && !check),
                "frames in place on the direct route only, checked before"
            );
            let jobs = if by_segment { count } else { p * groups };
            (0..jobs).into_par_iter().for_each(|job| {
                let slot = rayon::current_thread_index().unwrap_or(0) % transforms.len();
                let mut slot = transforms[slot]
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                let Slot {
                    transform,
                    group,
                    bridge,
                } = &mut *slot;
                if let Held::Frames {
                    frames,
                    width,
                    columns,
                } = held
                {
                    // Every channel of the segment gathered from its frames, channel by
                    // channel: the first pass brings the segment's frames into the cache, the
                    // others read them there.
                    let index = first + job;
                    let start = index * step;
                    bridge.resize(p * n, 0.0);
                    let rows = frames[start * width..(start + n) * width].chunks_exact(width);
                    for (out, &column) in bridge.chunks_exact_mut(n).zip(columns) {
                        for (value, frame) in out.iter_mut().zip(rows.clone()) {
                            *value = frame[column];
                        }
                    }
                    for (c, segment) in bridge.chunks_exact(n).enumerate() {
                        // SAFETY: `(c·count + job + 1)·bins ≤ p·count·bins ≤ bins·p·k`, the
                        // panel's length; the spectrum of `(c, job)` belongs to this job
                        // alone, and nothing else reads or writes the panel until the jobs
                        // are done.
                        let spectrum = unsafe {
                            std::slice::from_raw_parts_mut(
                                panel.get().add((c * count + job) * bins),
                                bins,
                            )
                        };
                        transform.run(segment, spectrum);
                    }
                    return;
                }
                let (c, g) = (job / groups, job % groups);
                let s0 = g * group_len;
                let members = group_len.min(count - s0);
                for s in 0..members {
                    let index = first + s0 + s;
                    let start = index * step;
                    let Held::Columns { head, tail } = held else {
                        unreachable!("frames go one job per segment, on the direct route")
                    };
                    let head = head[c];
                    let segment = if start + n <= head.len() {
                        &head[start..start + n]
                    } else if start >= head.len() {
                        &tail[c][start - head.len()..start - head.len() + n]
                    } else {
                        bridge.clear();
                        bridge.extend_from_slice(&head[start..]);
                        bridge.extend_from_slice(&tail[c][..start + n - head.len()]);
                        &bridge[..]
                    };
                    // Each segment checks only the samples up to where the next one starts
                    // (the last one checks all of its own): every sample once, whatever the
                    // overlap.
                    let own = if index + 1 == segments { n } else { step };
                    if check && !all_finite(&segment[..own]) {
                        finite.store(false, Ordering::Relaxed);
                    }
                    if direct {
                        // SAFETY: `(c·count + s0 + s + 1)·bins ≤ p·count·bins ≤ bins·p·k`,
                        // the panel's length; the spectrum of `(c, s0 + s)` belongs to this
                        // job alone, and nothing else reads or writes the panel until the
                        // jobs are done.
                        let spectrum = unsafe {
                            std::slice::from_raw_parts_mut(
                                panel.get().add((c * count + s0 + s) * bins),
                                bins,
                            )
                        };
                        transform.run(segment, spectrum);
                    } else {
                        transform.run(segment, &mut group[s * bins..(s + 1) * bins]);
                    }
                }
                if direct {
                    return;
                }
                for f in 0..bins {
                    let at = (f * p + c) * count + s0;
                    for s in 0..members {
                        // SAFETY: `at + s < (f·p + c + 1)·count ≤ bins·p·k`, the panel's length;
                        // entry `(f, c, s0 + s)` belongs to this job alone, and nothing else
                        // reads or writes the panel until the jobs are done.
                        unsafe { *panel.get().add(at + s) = group[s * bins + f] };
                    }
                }
            });
            let spectra = &self.panel[..bins * p * count];
            if direct {
                // The products, by stripes of bins, which idle threads may take.
                let width = products::stripe_width(p, count);
                self.sums
                    .par_chunks_mut(p * p * width)
                    .enumerate()
                    .for_each(|(stripe, totals)| {
                        let first = stripe * width;
                        products::add_stripe(kernels, totals, spectra, (p, count), first);
                    });
            } else {
                // The products, by bins, which idle threads may take: each bin's totals get
                // the panel's rank-`count` update (see [`products`]).
                let bins_per_task = (1 << 14) / (p * p * count).max(1) + 1;
                self.sums
                    .par_chunks_mut(p * p * bins_per_task)
                    .zip(spectra.par_chunks(p * count * bins_per_task))
                    .for_each(|(totals, panel)| {
                        for (g, x) in totals
                            .chunks_exact_mut(p * p)
                            .zip(panel.chunks_exact(p * count))
                        {
                            products::add_bin(g, x, count);
                        }
                    });
            }
        }
        self.segments += segments;
        self.record_segments += segments;
        Ok(finite.load(Ordering::Relaxed))
    }

    /// Average and scale the sums into the full Hermitian matrix per bin.
    ///
    /// The matrices take the storage of the sums, in place: per bin, the lower triangle of
    /// the column-major sums becomes the row-major `G` (`G_ij` of `i > j` from the sum at
    /// `(i, j)`, its conjugate for `G_ji`), so that nothing is allocated at the peak.
    pub fn finish(mut self) -> Result<SpectralMatrix, SpectralError> {
        self.drain_segments(true)?;
        let settings = self.plan.settings.clone();
        if self.segments == 0 {
            return Err(SpectralError::NotEnoughSamples {
                needed: settings.nperseg,
                got: self.samples,
            });
        }
        let p = self.channels;
        self.panel = Vec::new();
        self.pending = Vec::new();
        self.transforms = Vec::new();
        let mut matrices = std::mem::take(&mut self.sums);
        let inverse_segments = 1.0 / self.segments as f64;
        matrices
            .par_chunks_exact_mut(p * p)
            .enumerate()
            .for_each(|(k, matrix)| {
                let factor = settings.bin_scale(k) * inverse_segments;
                for j in 0..p {
                    // Column-major `(j, j)` and row-major `(j, j)` are the same entry.
                    let diagonal = matrix[j * p + j].re * factor;
                    matrix[j * p + j] = Complex64::new(diagonal, 0.0);
                    for i in j + 1..p {
                        // Column-major `(i, j)` is row-major `(j, i)`.
                        let value = matrix[i + j * p] * factor;
                        matrix[i * p + j] = value;
                        matrix[j * p + i] = value.conj();
                    }
                }
            });
        Ok(SpectralMatrix {
            frequencies: settings.frequencies(),
            channels: p,
            segments: self.segments,
            samples: self.samples,
            matrices,
            settings,
        })
    }
}

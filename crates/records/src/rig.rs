//! The rig formats (TDMS, MDF 4, UFF 58, MAT) as a [`RecordSource`]: a [`Recording`]'s
//! blocks become batches of rows, channels are named for selection, and the channels used
//! are brought to one rate.
//!
//! Names: a channel is known by its bare name where no other channel of the file has it,
//! else by `group/channel`; both forms select it. Rates: the channels used must share one
//! rate (to 1e-9 relative); otherwise the open fails naming each one's rate, unless a
//! target rate is given, to which every channel used is resampled (see
//! [`crate::resample`]). Channels of one rate but different lengths are analysed over the
//! shortest, with a warning.
//!
//! Start times: where the file tells when each channel's first sample was taken (an MDF 4
//! group's time master, a TDMS channel's `wf_start_time` and `wf_start_offset`), channels
//! whose start differs from the first used channel's by more than a tenth of a sample (at
//! the common rate) are, by default ([`StartTimes::Align`]), brought onto the first
//! channel's time grid by the resampler's band-limited interpolation
//! ([`Resampler::shifted`]); the rows at either end where the filter reaches past a shifted
//! channel's first or last sample ([`Resampler::lost_at_ends`]) are dropped from every
//! channel, and a warning says so. With [`StartTimes::Refuse`] such channels are refused
//! ([`ErrorKind::Misaligned`]).

use crate::batch::{Piece, RecordInfo, Source};
use crate::binary::Input;
use crate::error::{ErrorKind, Misalignment, Result};
use crate::recording::{ReadOptions, Recording};
use crate::resample::Resampler;
use crate::source::{Format, OpenOptions, RecordSource, StartTimes, BATCH_FRAMES};
use std::io::{Read, Seek};
use std::path::Path;

/// Open a rig-format file as its [`Recording`].
pub fn open_recording(
    path: &Path,
    format: Format,
    options: &ReadOptions,
) -> Result<Box<dyn Recording>> {
    Ok(match format {
        Format::Tdms => Box::new(crate::tdms::open(path, options)?),
        Format::Mdf4 => Box::new(crate::mdf4::open(path, options)?),
        Format::Uff => Box::new(crate::uff::open(path, options)?),
        Format::Mat => Box::new(crate::mat::open(path, options)?),
        Format::Csv | Format::Wav | Format::F32 | Format::F64 => {
            unreachable!("{} is not a rig format", format.name())
        }
    })
}

/// A rig-format recording read from `input` (bytes in memory through `std::io::Cursor`, a
/// file already open), named `name` in errors and in its [`FileInfo`](crate::FileInfo): the
/// same reader as [`open_recording`], byte for byte.
pub fn read_recording(
    name: &Path,
    input: impl Read + Seek + Send + 'static,
    format: Format,
    options: &ReadOptions,
) -> Result<Box<dyn Recording>> {
    let input: Input = Box::new(input);
    Ok(match format {
        Format::Tdms => Box::new(crate::tdms::open_from(name, input, options)?),
        Format::Mdf4 => Box::new(crate::mdf4::open_from(name, input, options)?),
        Format::Uff => Box::new(crate::uff::open_from(name, input, options)?),
        Format::Mat => Box::new(crate::mat::open_from(name, input, options)?),
        Format::Csv | Format::Wav | Format::F32 | Format::F64 => {
            unreachable!("{} is not a rig format", format.name())
        }
    })
}

/// Why the channel `key` (a bare or `group/name` name) is skipped, where the file's metadata
/// lists it: as a `skipped channel` (`group/name: reason`, MDF 4) or `skipped`
/// (`name (reason)`, MATLAB).
fn skipped_reason(info: &crate::FileInfo, key: &str) -> Option<String> {
    info.metadata.iter().find_map(|(what, line)| {
        let (qualified, reason) = match what.as_str() {
            "skipped channel" => line.split_once(": ")?,
            "skipped" => {
                let (name, reason) = line.split_once(" (")?;
                (name, reason.strip_suffix(')').unwrap_or(reason))
            }
            _ => return None,
        };
        let bare = qualified
            .rsplit_once('/')
            .map_or(qualified, |(_, name)| name);
        (qualified == key || bare == key).then(|| reason.to_string())
    })
}

/// Channels whose start times differ by more than this many samples are not combined.
const MAX_START_OFFSET_SAMPLES: f64 = 0.1;

/// Rates that agree to this relative tolerance are one rate.
const SAME_RATE: f64 = 1e-9;

/// A [`Recording`] handed out in batches of rows.
pub struct RigSource {
    source: Source,
    recording: Box<dyn Recording>,
    /// Names for selection: bare where unique, else `group/name`.
    names: Vec<String>,
    /// Bring the channels used to this rate.
    resample: Option<f64>,
    /// Align channels that start at different times, or refuse them.
    start_times: StartTimes,
    /// Per selected channel, output samples still to drop at the start (alignment).
    skip: Vec<u64>,
    /// Rows never handed out at the end (alignment): the last rows of every channel.
    hold: usize,
    /// Whether the warning of channels of different lengths was given.
    warned_length: bool,
    /// The channels used, in `names` order, and the rate they share (after resampling).
    selected: Vec<usize>,
    rate: Option<f64>,
    /// Samples read but not yet handed out, per selected channel (after resampling).
    pending: Vec<Vec<f64>>,
    /// Per selected channel, the resampler to the common rate, where one is asked for.
    resamplers: Vec<Option<Resampler>>,
    /// Samples as the file gave them, before resampling.
    raw: Vec<Vec<f64>>,
    /// Rows handed out.
    rows: u64,
    ended: bool,
    piece: [Piece; 1],
    warnings: Vec<String>,
}

impl RigSource {
    /// Wrap `recording`, naming its channels for selection; nothing is read yet.
    pub fn new(recording: Box<dyn Recording>, options: &OpenOptions) -> Result<Self> {
        let info = recording.info();
        let source = Source::new(&info.path);
        if info.channels.is_empty() {
            return Err(source.invalid(format!(
                "no channels with samples to analyse ({} file)",
                info.format
            )));
        }
        let mut names: Vec<String> = info
            .channels
            .iter()
            .map(|channel| {
                let shared = info
                    .channels
                    .iter()
                    .filter(|other| other.name == channel.name)
                    .count();
                if shared > 1 {
                    channel.qualified_name()
                } else {
                    channel.name.clone()
                }
            })
            .collect();
        if let Some(given) = &options.names {
            if given.len() != names.len() {
                return Err(source.error(ErrorKind::NameCount {
                    given: given.len() as u32,
                    found: names.len() as u32,
                    columns: Vec::new(),
                }));
            }
            names = given.clone();
        }
        Ok(RigSource {
            source,
            recording,
            names,
            resample: options.resample,
            start_times: options.start_times,
            skip: Vec::new(),
            hold: 0,
            warned_length: false,
            selected: Vec::new(),
            rate: None,
            pending: Vec::new(),
            resamplers: Vec::new(),
            raw: Vec::new(),
            rows: 0,
            ended: false,
            piece: [Piece::default()],
            warnings: Vec::new(),
        })
    }

    /// Channels of `selected` whose start times (where the file tells them) differ from the
    /// first one's by more than a tenth of a sample at `rate`: `(position in selected,
    /// offset)`, refused under [`StartTimes::Refuse`].
    fn misaligned(&self, selected: &[usize], rate: f64) -> Result<Vec<(usize, Misalignment)>> {
        let starts: Vec<(usize, f64)> = selected
            .iter()
            .enumerate()
            .filter_map(|(k, &c)| Some((k, self.recording.start_time_s(c)?)))
            .collect();
        let Some(&(reference, first)) = starts.first() else {
            return Ok(Vec::new());
        };
        let mut misaligned = Vec::new();
        for &(k, start) in &starts[1..] {
            let offset_s = start - first;
            let offset_samples = offset_s * rate;
            if offset_samples.abs() > MAX_START_OFFSET_SAMPLES {
                let m = Misalignment {
                    reference: self.names[selected[reference]].clone(),
                    channel: self.names[selected[k]].clone(),
                    offset_s,
                    offset_samples,
                };
                if self.start_times == StartTimes::Refuse {
                    return Err(self.source.error(ErrorKind::Misaligned(Box::new(m))));
                }
                misaligned.push((k, m));
            }
        }
        Ok(misaligned)
    }

    /// Bring the `misaligned` channels onto the reference's time grid at `rate`: shifted
    /// resamplers for them, the rows lost at the ends, and the warning that says so.
    fn align(
        &mut self,
        selected: &[usize],
        rates: &[Option<f64>],
        rate: f64,
        misaligned: &[(usize, Misalignment)],
    ) -> Result<()> {
        let (mut lead, mut tail) = (0u64, 0u64);
        for (k, m) in misaligned {
            let from = rates[*k].expect("every rate is known here");
            let resampler = Resampler::shifted(from, rate, -m.offset_s * from)
                .map_err(|e| e.into_read_error(self.source.path()))?;
            let (l, t) = resampler.lost_at_ends();
            lead = lead.max(l);
            tail = tail.max(t);
            self.resamplers[*k] = Some(resampler);
        }
        self.skip = vec![lead; selected.len()];
        self.hold = usize::try_from(tail).unwrap_or(usize::MAX);
        let offsets: Vec<String> = misaligned
            .iter()
            .map(|(_, m)| {
                format!(
                    "'{}' starts {} s ({:.3} samples) after it",
                    m.channel, m.offset_s, m.offset_samples
                )
            })
            .collect();
        self.warnings.push(format!(
            "{}: channels aligned onto the time grid of '{}' by band-limited interpolation ({}); the first {lead} and last {tail} samples of each channel were dropped",
            self.source,
            misaligned[0].1.reference,
            offsets.join(", ")
        ));
        Ok(())
    }

    /// Move whole rows (as many as every selected channel has) into `piece`.
    ///
    /// Where a channel's pending samples are exactly the rows, their storage becomes the
    /// piece's column and the column's (emptied, from a used batch) is pending's: no copy,
    /// and the buffers go round without fresh memory.
    fn emit_into(&mut self, rows: usize, piece: &mut Piece) {
        piece.clear(self.names.len());
        for (&c, pending) in self.selected.iter().zip(&mut self.pending) {
            let column = &mut piece.columns[c];
            if pending.len() == rows && column.is_empty() {
                std::mem::swap(column, pending);
            } else {
                column.extend(pending.drain(..rows));
            }
        }
        piece.lines.extend(self.rows..self.rows + rows as u64);
        self.rows += rows as u64;
    }

    /// Read until every selected channel has a batch (or the file ends); the rows of the
    /// next batch, 0 at the end (with the warning of channels of different lengths).
    fn fill(&mut self) -> Result<usize> {
        if self.selected.is_empty() {
            let all: Vec<usize> = (0..self.names.len()).collect();
            self.select(&all)?;
        }
        let wanted = BATCH_FRAMES.saturating_add(self.hold);
        while !self.ended && self.pending.iter().any(|p| p.len() < wanted) {
            if !self.read_block()? {
                self.ended = true;
            }
        }
        let shortest = self.pending.iter().map(Vec::len).min().unwrap_or(0);
        let rows = shortest.saturating_sub(self.hold).min(BATCH_FRAMES);
        if rows == 0 {
            if self.rows == 0 {
                return Err(self.source.error(ErrorKind::Empty));
            }
            let longest = self.pending.iter().map(Vec::len).max().unwrap_or(0);
            // Resampled channels of one duration may differ by a sample of rounding.
            let slack = usize::from(self.resample.is_some() || self.hold > 0);
            if longest - shortest > slack && !self.warned_length {
                self.warned_length = true;
                self.warnings.push(format!(
                    "{}: the channels used differ in length; the first {} samples of each were analysed",
                    self.source, self.rows
                ));
            }
        }
        Ok(rows)
    }

    /// Read one more block of the selected channels into `pending`, through the resamplers;
    /// at the end, flush them. False at the end.
    fn read_block(&mut self) -> Result<bool> {
        let more = self.recording.next_block(&self.selected, &mut self.raw)?;
        for (((raw, pending), resampler), skip) in self
            .raw
            .iter_mut()
            .zip(&mut self.pending)
            .zip(&mut self.resamplers)
            .zip(&mut self.skip)
        {
            match resampler {
                Some(resampler) => {
                    resampler.push(raw, pending);
                    if !more {
                        resampler.finish(pending);
                    }
                    raw.clear();
                }
                // An empty buffer takes the block's storage as it is, without a copy.
                None if pending.is_empty() => std::mem::swap(raw, pending),
                None => pending.append(raw),
            }
            if *skip > 0 {
                let dropped = pending
                    .len()
                    .min(usize::try_from(*skip).unwrap_or(usize::MAX));
                pending.drain(..dropped);
                *skip -= dropped as u64;
            }
        }
        Ok(more)
    }
}

impl RecordSource for RigSource {
    fn info(&self) -> RecordInfo {
        RecordInfo {
            source: self.source.clone(),
            names: self.names.clone(),
            rows: self.rows as usize,
        }
    }

    /// A name as listed, `group/name` also where the bare name is unique, or a 1-based
    /// index.
    fn column(&self, key: &str) -> Result<usize> {
        let qualified = self
            .recording
            .info()
            .channels
            .iter()
            .position(|c| c.qualified_name() == key);
        match qualified {
            Some(index) if !self.names.contains(&key.to_string()) => Ok(index),
            _ => self.info().column(key).map_err(|err| {
                match skipped_reason(self.recording.info(), key) {
                    Some(reason) => self.source.error(ErrorKind::Skipped {
                        channel: key.into(),
                        reason: reason.into(),
                    }),
                    None => err,
                }
            }),
        }
    }

    fn select(&mut self, columns: &[usize]) -> Result<()> {
        let mut selected: Vec<usize> = columns.to_vec();
        selected.sort_unstable();
        selected.dedup();
        let channels = &self.recording.info().channels;
        let rates: Vec<Option<f64>> = selected
            .iter()
            .map(|&c| channels[c].sample_rate_hz)
            .collect();
        let first = rates.iter().flatten().next().copied();
        let differ = rates.iter().any(|rate| match (rate, first) {
            (Some(rate), Some(first)) => (rate - first).abs() > SAME_RATE * first,
            _ => false,
        });
        if rates.iter().any(Option::is_none) {
            let nameless: Vec<&str> = selected
                .iter()
                .zip(&rates)
                .filter(|(_, rate)| rate.is_none())
                .map(|(&c, _)| self.names[c].as_str())
                .collect();
            return Err(self.source.error(ErrorKind::NoRate(format!(
                "the file states no sampling rate for {}",
                nameless.join(", ")
            ))));
        }
        if let Some(target) = self.resample {
            self.resamplers = Vec::with_capacity(selected.len());
            for rate in &rates {
                let from = rate.expect("every rate is known here");
                let resampler = Resampler::new(from, target)
                    .map_err(|e| e.into_read_error(self.source.path()))?;
                self.resamplers.push(Some(resampler));
            }
            self.rate = Some(target);
        } else if differ {
            let rates = selected
                .iter()
                .zip(&rates)
                .map(|(&c, rate)| (self.names[c].clone(), rate.unwrap_or(f64::NAN)))
                .collect();
            return Err(self.source.error(ErrorKind::MixedRates { rates }));
        } else {
            self.resamplers = selected.iter().map(|_| None).collect();
            self.rate = first;
        }
        self.skip = vec![0; selected.len()];
        self.hold = 0;
        if let Some(rate) = self.rate {
            let misaligned = self.misaligned(&selected, rate)?;
            if !misaligned.is_empty() {
                self.align(&selected, &rates, rate, &misaligned)?;
            }
        }
        self.pending = vec![Vec::new(); selected.len()];
        self.raw = vec![Vec::new(); selected.len()];
        self.selected = selected;
        Ok(())
    }

    fn next_batch(&mut self) -> Result<Option<&[Piece]>> {
        let rows = self.fill()?;
        if rows == 0 {
            return Ok(None);
        }
        let mut piece = std::mem::take(&mut self.piece[0]);
        self.emit_into(rows, &mut piece);
        self.piece[0] = piece;
        Ok(Some(&self.piece[..]))
    }

    /// The rows go straight into `spare`'s storage, with no copy through the batch of
    /// [`next_batch`](RecordSource::next_batch).
    fn next_owned_batch(&mut self, mut spare: Vec<Piece>) -> Result<Option<Vec<Piece>>> {
        let rows = self.fill()?;
        if rows == 0 {
            return Ok(None);
        }
        spare.truncate(1);
        spare.resize_with(1, Piece::default);
        self.emit_into(rows, &mut spare[0]);
        Ok(Some(spare))
    }

    /// The rate the channels used share (before [`select`](RecordSource::select): the
    /// first channel's, which `select` then checks against the others).
    fn stated_rate(&self) -> Option<(f64, String)> {
        let info = self.recording.info();
        let rate = match self.selected.is_empty() {
            true => info.channels.iter().find_map(|c| c.sample_rate_hz),
            false => self.rate,
        };
        rate.map(|rate| (rate, format!("the {} file", info.format)))
    }

    fn missing_rate(&self) -> crate::ReadError {
        self.source.error(ErrorKind::NoRate(
            "the file states no sampling rate".to_string(),
        ))
    }

    fn warnings(&self) -> Vec<String> {
        let mut all = self.recording.warnings();
        all.extend(self.warnings.iter().cloned());
        all
    }

    /// The channels' lengths and rates as the file states them; none under resampling
    /// (every channel used is then brought to the one rate).
    fn shapes(&self) -> Vec<crate::ChannelShape> {
        if self.resample.is_some() {
            return Vec::new();
        }
        let channels = &self.recording.info().channels;
        channels
            .iter()
            .map(|channel| crate::ChannelShape {
                samples: channel.samples,
                rate_hz: channel.sample_rate_hz,
            })
            .collect()
    }

    fn rename(&mut self, names: &[String]) -> Result<()> {
        crate::source::rename_in(&self.source, &mut self.names, names, Vec::new())
    }

    /// The file's info as the reader read it at the open (the file's own channel names).
    fn file_info(&self) -> crate::FileInfo {
        self.recording.info().clone()
    }

    fn units(&self) -> Vec<String> {
        let channels = &self.recording.info().channels;
        channels
            .iter()
            .map(|channel| channel.unit.clone())
            .collect()
    }
}

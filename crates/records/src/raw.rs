//! Raw little-endian `f32` or `f64` samples, channels interleaved frame by frame, no header.

use crate::batch::{Piece, RecordInfo, Source};
use crate::error::{ChannelRef, ErrorKind, Position, Result};
use crate::source::{read_full, OpenOptions, RecordSource, BATCH_FRAMES};
use std::io::Read;
use std::path::Path;

/// The most channels a raw file may interleave.
pub const MAX_CHANNELS: usize = 1 << 16;

/// A raw file (or stdin) read in batches of frames, in constant memory.
///
/// A regular file whose size is not a whole number of frames (`channels × width` bytes) is
/// refused when opened, before any work: the usual sign of a wrong `--channels` or
/// `--format`. From a pipe the same is found at the end.
pub struct RawStream {
    source: Source,
    reader: Box<dyn Read + Send>,
    names: Vec<String>,
    /// Bytes per sample: 4 or 8.
    width: usize,
    /// Frames read so far.
    frames: u64,
    bytes: Vec<u8>,
    piece: [Piece; 1],
    done: bool,
    /// Refuse a non-finite sample (see [`crate::ReadOptions::allow_non_finite`]).
    finite_only: bool,
}

impl RawStream {
    /// Open `path` (or stdin for `-`) holding `channels` interleaved channels of
    /// `width`-byte floats, named by `options.names` (or `ch1…chN`).
    ///
    /// The channel count is checked against the file's size before anything is allocated
    /// for it: a frame larger than the file is refused, as is a count above
    /// [`MAX_CHANNELS`].
    pub fn open(path: &Path, width: usize, channels: usize, options: &OpenOptions) -> Result<Self> {
        let source = Source::new(path);
        if channels > MAX_CHANNELS {
            return Err(source.error(ErrorKind::TooManyChannels {
                channels,
                max: MAX_CHANNELS,
            }));
        }
        let (reader, size) = source.open_reader()?;
        Self::from_reader(source, reader, size, width, channels, options)
    }

    /// The raw samples in `reader` (`size` bytes where known), named by `source` in errors:
    /// [`open`](Self::open) of bytes that are not a file.
    pub(crate) fn from_reader(
        source: Source,
        reader: Box<dyn Read + Send>,
        size: Option<u64>,
        width: usize,
        channels: usize,
        options: &OpenOptions,
    ) -> Result<Self> {
        if channels > MAX_CHANNELS {
            return Err(source.error(ErrorKind::TooManyChannels {
                channels,
                max: MAX_CHANNELS,
            }));
        }
        let frame = width * channels;
        if let Some(size) = size {
            if size == 0 {
                return Err(source.invalid("the file is empty (0 bytes)"));
            }
            let remainder = size % frame as u64;
            if remainder != 0 {
                return Err(source.error(ErrorKind::PartialFrame {
                    // Both checked small above (`MAX_CHANNELS`, 8 bytes).
                    channels: channels as u32,
                    width: width as u32,
                    frames: size / frame as u64,
                    over: remainder,
                    known_size: true,
                }));
            }
        }
        let names = options.channel_names(&source, channels)?;
        // About 1 MB of bytes per batch at most, and at least one frame: the batches in
        // flight between the reading thread and the estimator (about three) are then reused
        // early, where batches of 16 MB each took fresh pages for most of a file of tens of
        // megabytes.
        let batch_frames = BATCH_FRAMES.min((1 << 20) / frame).max(1);
        Ok(RawStream {
            finite_only: !options.read.allow_non_finite,
            source,
            reader,
            names,
            width,
            frames: 0,
            bytes: vec![0; batch_frames * frame],
            piece: [Piece::default()],
            done: false,
        })
    }

    /// The position of sample `channel` of frame `frame`, for messages.
    fn position(&self, frame: u64, channel: usize) -> Position {
        let byte = (frame * self.names.len() as u64 + channel as u64) * self.width as u64;
        Position::Binary {
            byte,
            channel: Some(ChannelRef::new(channel, self.names[channel].clone())),
            sample: Some(frame),
        }
    }
}

impl RecordSource for RawStream {
    fn info(&self) -> RecordInfo {
        RecordInfo {
            source: self.source.clone(),
            names: self.names.clone(),
            rows: self.frames as usize,
        }
    }

    fn rename(&mut self, names: &[String]) -> Result<()> {
        crate::source::rename_in(&self.source, &mut self.names, names, Vec::new())
    }

    fn next_batch(&mut self) -> Result<Option<&[Piece]>> {
        if self.done {
            return Ok(None);
        }
        let channels = self.names.len();
        let frame = self.width * channels;
        let got = read_full(&mut *self.reader, &mut self.bytes)
            .map_err(|err| self.source.io("cannot read", err))?;
        if got < self.bytes.len() {
            self.done = true;
        }
        if got % frame != 0 {
            let whole = self.frames + (got / frame) as u64;
            return Err(self.source.error(ErrorKind::PartialFrame {
                channels: channels as u32,
                width: self.width as u32,
                frames: whole,
                over: (got % frame) as u64,
                known_size: false,
            }));
        }
        if got == 0 {
            if self.frames == 0 {
                return Err(self.source.invalid("the file is empty (0 bytes)"));
            }
            return Ok(None);
        }
        let frames = got / frame;
        let piece = &mut self.piece[0];
        piece.clear(channels);
        for column in &mut piece.columns {
            column.reserve(frames);
        }
        let first = self.frames;
        // Channel by channel, each a strided pass over the batch's frames (which stay in
        // cache): the columns grow by an iterator of known length, without a check per
        // sample.
        let frames_bytes = &self.bytes[..got];
        for (c, column) in piece.columns.iter_mut().enumerate() {
            let at = c * self.width;
            if self.width == 4 {
                column.extend(frames_bytes.chunks_exact(frame).map(|samples| {
                    let bytes: [u8; 4] = samples[at..at + 4].try_into().expect("4 bytes");
                    f64::from(f32::from_le_bytes(bytes))
                }));
            } else {
                column.extend(frames_bytes.chunks_exact(frame).map(|samples| {
                    f64::from_le_bytes(samples[at..at + 8].try_into().expect("8 bytes"))
                }));
            }
        }
        if self.finite_only {
            // The first sample that is not finite in file order: the earliest frame, and in
            // it the first channel.
            let bad = piece
                .columns
                .iter()
                .enumerate()
                .filter_map(|(c, column)| {
                    let n = column.iter().position(|value| !value.is_finite())?;
                    Some((n, c, column[n]))
                })
                .min_by_key(|&(n, c, _)| (n, c));
            if let Some((n, channel, value)) = bad {
                return Err(self.source.error_at(
                    self.position(first + n as u64, channel),
                    ErrorKind::NotFinite { value },
                ));
            }
        }
        piece.lines.extend(first..first + frames as u64);
        self.frames += frames as u64;
        Ok(Some(&self.piece[..]))
    }

    fn missing_rate(&self) -> crate::ReadError {
        self.source.error(ErrorKind::NoRate(
            "raw samples carry no sampling rate".to_string(),
        ))
    }
}

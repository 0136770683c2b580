//! RIFF WAVE files read with `hound`: multi-channel, integer or float, rate from the header.
//!
//! Integer samples of `b` bits (8, 16, 24 or 32; 24 also in 4-byte containers) are scaled by
//! `1/2^(b−1)` to `[−1, 1)`: 16-bit `x` becomes exactly `x/32768`. 32-bit float samples are
//! taken as they are (exactly, as `f64`), and must be finite.

use crate::batch::{Piece, RecordInfo, Source};
use crate::error::{ChannelRef, ErrorKind, Position, ReadError, Result};
use crate::source::{OpenOptions, RecordSource, BATCH_FRAMES};
use std::io::Read;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

/// What the reader under `hound` has seen: bytes read and whether the input ended.
#[derive(Debug, Default)]
struct Seen {
    bytes: AtomicU64,
    eof: AtomicBool,
}

/// A reader that counts for [`Seen`] (hound reads no further than it needs, so after the
/// header the count is where the sample data starts).
struct Counting {
    inner: Box<dyn Read + Send>,
    seen: Arc<Seen>,
}

impl Read for Counting {
    fn read(&mut self, buffer: &mut [u8]) -> std::io::Result<usize> {
        loop {
            match self.inner.read(buffer) {
                Ok(n) => {
                    self.seen.bytes.fetch_add(n as u64, Ordering::Relaxed);
                    if n == 0 && !buffer.is_empty() {
                        self.seen.eof.store(true, Ordering::Relaxed);
                    }
                    return Ok(n);
                }
                Err(err) if err.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(err) => return Err(err),
            }
        }
    }
}

/// A WAV file (or stdin) read in batches of frames, in constant memory.
pub struct WavStream {
    source: Source,
    reader: hound::WavReader<Counting>,
    seen: Arc<Seen>,
    names: Vec<String>,
    spec: hound::WavSpec,
    /// Frames the header declares.
    declared: u64,
    /// Frames read so far.
    frames: u64,
    /// Bytes of the header (where the sample data starts).
    seen_header: u64,
    /// Interleaved samples of the batch being decoded.
    samples: Vec<f64>,
    piece: [Piece; 1],
}

impl WavStream {
    /// Open `path` (or stdin for `-`) and read its header; `--channels`, if given, must match
    /// it, and `--names` must name every channel.
    pub fn open(path: &Path, options: &OpenOptions) -> Result<Self> {
        let source = Source::new(path);
        let (reader, size) = source.open_reader()?;
        let inner: Box<dyn Read + Send> =
            Box::new(std::io::BufReader::with_capacity(1 << 16, reader));
        if size == Some(0) {
            return Err(source.invalid("the file is empty (0 bytes); expected a WAV header"));
        }
        let seen = Arc::new(Seen::default());
        let counting = Counting {
            inner,
            seen: Arc::clone(&seen),
        };
        let reader = hound::WavReader::new(counting).map_err(|err| {
            if seen.eof.load(Ordering::Relaxed) && seen.bytes.load(Ordering::Relaxed) == 0 {
                source.invalid("the input is empty; expected a WAV header")
            } else if seen.eof.load(Ordering::Relaxed) {
                source.invalid(format!(
                    "not a readable WAV file: the header is cut short after {} bytes",
                    seen.bytes.load(Ordering::Relaxed)
                ))
            } else {
                source.invalid(format!("not a readable WAV file: {}", describe(&err)))
            }
        })?;
        let spec = reader.spec();
        let channels = usize::from(spec.channels);
        if let Some(given) = options.channels {
            if given != channels {
                return Err(source.error(ErrorKind::ChannelCount {
                    given,
                    stated: channels,
                    what: "the WAV header",
                }));
            }
        }
        let names = options.channel_names(&source, channels)?;
        if spec.sample_rate == 0 {
            return Err(source.invalid("the WAV header gives a sampling rate of 0 Hz"));
        }
        let declared = u64::from(reader.duration());
        if declared == 0 {
            return Err(source.invalid("no samples: the WAV header declares 0 frames"));
        }
        if let Some(size) = size {
            // A sample takes at least ceil(bits/8) bytes (more in a wider container).
            let header = seen.bytes.load(Ordering::Relaxed);
            let least = u64::from(reader.len()) * u64::from(spec.bits_per_sample).div_ceil(8);
            let present = size.saturating_sub(header);
            if present < least {
                return Err(source.invalid(format!("truncated: the header declares {declared} frames of {channels} channels × {} bits ({least} bytes of data) but only {present} bytes follow the {header}-byte header",
                    spec.bits_per_sample)));
            }
        }
        let header_bytes = seen.bytes.load(Ordering::Relaxed);
        Ok(WavStream {
            source,
            reader,
            seen,
            names,
            spec,
            declared,
            seen_header: header_bytes,
            frames: 0,
            samples: Vec::with_capacity(BATCH_FRAMES * channels),
            piece: [Piece::default()],
        })
    }

    /// The error for a sample that could not be read, at `frame`, `channel`.
    fn read_error(&self, err: hound::Error, frame: u64, channel: usize) -> ReadError {
        let source = &self.source;
        let position = format!(
            "frame {frame}, channel {} ({})",
            channel + 1,
            self.names[channel]
        );
        if self.seen.eof.load(Ordering::Relaxed) {
            source.invalid(format!(
                "truncated: the data ends at {position}, but the header declares {} frames",
                self.declared
            ))
        } else {
            source.invalid(format!("{position}: cannot read: {}", describe(&err)))
        }
    }

    /// Decode the next `frames` frames into `samples` (interleaved) as `f64`.
    fn decode(&mut self, frames: usize) -> Result<()> {
        let channels = self.names.len();
        let first = self.frames;
        self.samples.clear();
        let wanted = frames * channels;
        let mut failure = None;
        match self.spec.sample_format {
            hound::SampleFormat::Int => {
                let scale = 1.0 / f64::from(1u32 << (self.spec.bits_per_sample.min(32) - 1));
                for sample in self.reader.samples::<i32>().take(wanted) {
                    match sample {
                        Ok(value) => self.samples.push(f64::from(value) * scale),
                        Err(err) => {
                            failure = Some(err);
                            break;
                        }
                    }
                }
            }
            hound::SampleFormat::Float => {
                for sample in self.reader.samples::<f32>().take(wanted) {
                    match sample {
                        Ok(value) => self.samples.push(f64::from(value)),
                        Err(err) => {
                            failure = Some(err);
                            break;
                        }
                    }
                }
            }
        }
        if let Some(err) = failure {
            let at = self.samples.len();
            return Err(self.read_error(err, first + (at / channels) as u64, at % channels));
        }
        if let Some(at) = self.samples.iter().position(|v| !v.is_finite()) {
            let channel = at % channels;
            // Where the sample is: the data starts right after the header hound read.
            let header = self.seen_header;
            let width = u64::from(self.spec.bits_per_sample).div_ceil(8);
            let sample = first + (at / channels) as u64;
            let position = Position::Binary {
                byte: header + (sample * channels as u64 + channel as u64) * width,
                channel: Some(ChannelRef::new(channel, self.names[channel].clone())),
                sample: Some(sample),
            };
            return Err(self.source.error_at(
                position,
                ErrorKind::NotFinite {
                    value: self.samples[at],
                },
            ));
        }
        Ok(())
    }
}

/// A hound error in words.
fn describe(err: &hound::Error) -> String {
    match err {
        hound::Error::Unsupported => {
            "unsupported sample format (8/16/24/32-bit integer and 32-bit float PCM are read)"
                .to_string()
        }
        hound::Error::TooWide => "samples wider than 32 bits are not read".to_string(),
        other => other.to_string(),
    }
}

impl RecordSource for WavStream {
    fn info(&self) -> RecordInfo {
        RecordInfo {
            source: self.source.clone(),
            names: self.names.clone(),
            rows: self.frames as usize,
        }
    }

    fn next_batch(&mut self) -> Result<Option<&[Piece]>> {
        let left = self.declared - self.frames;
        if left == 0 {
            return Ok(None);
        }
        let frames = (left as usize).min(BATCH_FRAMES);
        self.decode(frames)?;
        let channels = self.names.len();
        let piece = &mut self.piece[0];
        piece.clear(channels);
        for (c, column) in piece.columns.iter_mut().enumerate() {
            column.extend(self.samples.iter().skip(c).step_by(channels));
        }
        piece.lines.extend(self.frames..self.frames + frames as u64);
        self.frames += frames as u64;
        Ok(Some(&self.piece[..]))
    }

    fn stated_rate(&self) -> Option<(f64, String)> {
        Some((
            f64::from(self.spec.sample_rate),
            "the WAV header".to_string(),
        ))
    }

    fn missing_rate(&self) -> ReadError {
        self.source.error(ErrorKind::NoRate(
            "the WAV header states no sampling rate".to_string(),
        ))
    }
}

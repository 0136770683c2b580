//! Raw little-endian `f32` or `f64` samples, channels interleaved frame by frame, no header.

use super::{channel_label, not_finite, read_full, RecordSource, BATCH_FRAMES};
use crate::input::{Piece, RecordInfo, Source};
use anyhow::{bail, Context, Result};
use std::io::Read;
use std::path::Path;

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
}

impl RawStream {
    /// Open `path` (or stdin for `-`) holding `names.len()` channels of `width`-byte floats.
    pub fn open(path: &Path, width: usize, names: Vec<String>) -> Result<Self> {
        let source = Source::new(path);
        let frame = width * names.len();
        let reader: Box<dyn Read + Send> = if path == Path::new("-") {
            Box::new(std::io::stdin())
        } else {
            let file =
                std::fs::File::open(path).with_context(|| format!("{source}: cannot open"))?;
            let metadata = file
                .metadata()
                .with_context(|| format!("{source}: cannot open"))?;
            if metadata.is_file() {
                let size = metadata.len();
                if size == 0 {
                    bail!("{source}: the file is empty (0 bytes)");
                }
                let remainder = size % frame as u64;
                if remainder != 0 {
                    bail!(
                        "{source}: {size} bytes is not a whole number of frames of {} channels × {width} bytes ({} frames and {remainder} bytes over): wrong --channels or --format?",
                        names.len(),
                        size / frame as u64
                    );
                }
            }
            Box::new(file)
        };
        Ok(RawStream {
            source,
            reader,
            names,
            width,
            frames: 0,
            bytes: vec![0; BATCH_FRAMES * frame],
            piece: [Piece::default()],
            done: false,
        })
    }

    /// The position of sample `channel` of frame `frame`, for messages.
    fn position(&self, frame: u64, channel: usize) -> String {
        let byte = (frame * self.names.len() as u64 + channel as u64) * self.width as u64;
        format!(
            "frame {frame} (byte {byte}), {}",
            channel_label(&self.names, channel)
        )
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

    fn next_batch(&mut self) -> Result<Option<&[Piece]>> {
        if self.done {
            return Ok(None);
        }
        let channels = self.names.len();
        let frame = self.width * channels;
        let got = read_full(&mut *self.reader, &mut self.bytes)
            .with_context(|| format!("{}: cannot read", self.source))?;
        if got < self.bytes.len() {
            self.done = true;
        }
        if got % frame != 0 {
            let whole = self.frames + (got / frame) as u64;
            bail!(
                "{}: the data ends inside frame {whole} ({} of its {frame} bytes): not a whole number of frames of {channels} channels × {} bytes: wrong --channels or --format?",
                self.source,
                got % frame,
                self.width
            );
        }
        if got == 0 {
            if self.frames == 0 {
                bail!("{}: the file is empty (0 bytes)", self.source);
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
        let mut bad = None;
        for (n, samples) in self.bytes[..got].chunks_exact(frame).enumerate() {
            for (c, (sample, column)) in samples
                .chunks_exact(self.width)
                .zip(&mut piece.columns)
                .enumerate()
            {
                let value = match *sample {
                    [a, b, c, d] => f64::from(f32::from_le_bytes([a, b, c, d])),
                    _ => f64::from_le_bytes(sample.try_into().expect("8 bytes")),
                };
                if !value.is_finite() && bad.is_none() {
                    bad = Some((first + n as u64, c, value));
                }
                column.push(value);
            }
        }
        if let Some((frame, channel, value)) = bad {
            return Err(not_finite(
                &self.source,
                &self.position(frame, channel),
                value,
            ));
        }
        piece.lines.extend(first..first + frames as u64);
        self.frames += frames as u64;
        Ok(Some(&self.piece[..]))
    }

    fn missing_rate(&self) -> String {
        format!(
            "{}: raw samples carry no sampling rate: give --fs HZ",
            self.source
        )
    }
}

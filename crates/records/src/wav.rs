//! RIFF WAVE files: multi-channel, integer or float, rate from the header.
//!
//! The header is parsed here (chunk by chunk, so a WAV file also streams from stdin): the
//! `fmt ` chunk with format tag 1 (integer PCM), 3 (IEEE float) or `0xFFFE`
//! (`WAVE_FORMAT_EXTENSIBLE`, whose sub-format GUID says PCM or IEEE float), other chunks
//! (`LIST`, `fact`, `PEAK`, …) skipped, then the `data` chunk.
//!
//! Integer samples in containers of `w` bytes (1, 2, 3 or 4) are scaled by `1/2^(8w−1)` to
//! `[−1, 1)`: 16-bit `x` becomes exactly `x/32768`, as `soundfile.read` gives it; 8-bit
//! samples are unsigned, `(x − 128)/128`. An extensible file whose valid bits are fewer than
//! its container's holds them left-justified, so the same scale applies. Float samples of 32
//! or 64 bits are taken as they are (exactly, as `f64`: what `scipy.io.wavfile.read` and
//! `soundfile.read` return) and must be finite.

use crate::batch::{Piece, RecordInfo, Source};
use crate::binary::{le_u16, le_u32};
use crate::error::{ChannelRef, ErrorKind, Position, ReadError, Result};
use crate::source::{read_full, OpenOptions, RecordSource, BATCH_FRAMES};
use std::io::Read;
use std::path::Path;

/// The sub-format GUID of `WAVE_FORMAT_EXTENSIBLE` after its first two bytes (the format tag).
const GUID_TAIL: [u8; 14] = [
    0x00, 0x00, 0x00, 0x00, 0x10, 0x00, 0x80, 0x00, 0x00, 0xAA, 0x00, 0x38, 0x9B, 0x71,
];

/// How the samples of a WAV file are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SampleType {
    /// IEEE float (else integer PCM).
    pub float: bool,
    /// Bytes a sample takes (the container).
    pub bytes: usize,
    /// Bits that carry the value (`8 × bytes` unless an extensible header says fewer).
    pub valid_bits: u16,
}

impl SampleType {
    /// The type's name as `spectral info` shows it: `u8`, `i16`, `i24`, `i32`, `f32`, `f64`;
    /// an integer with fewer valid bits than its container `i32 (24 valid bits)`.
    pub fn name(&self) -> String {
        let bits = 8 * self.bytes;
        let base = match (self.float, bits) {
            (true, _) => format!("f{bits}"),
            (false, 8) => "u8".to_string(),
            (false, _) => format!("i{bits}"),
        };
        if usize::from(self.valid_bits) < bits {
            format!("{base} ({} valid bits)", self.valid_bits)
        } else {
            base
        }
    }
}

/// What a WAV header says.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Header {
    channels: usize,
    rate: u32,
    sample: SampleType,
    /// Frames the `data` chunk declares.
    frames: u64,
    /// Bytes before the first sample.
    offset: u64,
}

/// Reads the header from a stream, counting the bytes.
struct HeaderReader<'a> {
    inner: &'a mut dyn Read,
    at: u64,
}

/// Why a header could not be read: the input ended (after how many bytes), or it is not one.
enum HeaderError {
    Ended(u64),
    Io(std::io::Error),
    Invalid(String),
}

impl HeaderReader<'_> {
    fn bytes<const N: usize>(&mut self) -> std::result::Result<[u8; N], HeaderError> {
        let mut buffer = [0u8; N];
        let got = read_full(self.inner, &mut buffer).map_err(HeaderError::Io)?;
        self.at += got as u64;
        if got < N {
            return Err(HeaderError::Ended(self.at));
        }
        Ok(buffer)
    }

    fn skip(&mut self, mut count: u64) -> std::result::Result<(), HeaderError> {
        let mut buffer = [0u8; 4096];
        while count > 0 {
            let want = count.min(buffer.len() as u64) as usize;
            let got = read_full(self.inner, &mut buffer[..want]).map_err(HeaderError::Io)?;
            self.at += got as u64;
            if got < want {
                return Err(HeaderError::Ended(self.at));
            }
            count -= got as u64;
        }
        Ok(())
    }
}

/// The name of a format tag that is not read, for the message.
fn tag_name(tag: u16) -> &'static str {
    match tag {
        0x0002 => " (MS ADPCM)",
        0x0006 => " (A-law)",
        0x0007 => " (µ-law)",
        0x0011 => " (IMA ADPCM)",
        0x0055 => " (MPEG layer 3)",
        _ => "",
    }
}

/// The sample type a `fmt ` chunk describes.
fn parse_fmt(fmt: &[u8]) -> std::result::Result<(usize, u32, SampleType), HeaderError> {
    let invalid = |m: String| Err(HeaderError::Invalid(m));
    if fmt.len() < 16 {
        return invalid(format!(
            "the fmt chunk has {} bytes, fewer than the 16 it needs",
            fmt.len()
        ));
    }
    let mut tag = le_u16(fmt, 0);
    let channels = usize::from(le_u16(fmt, 2));
    let rate = le_u32(fmt, 4);
    let block_align = usize::from(le_u16(fmt, 12));
    let bits = le_u16(fmt, 14);
    let mut valid_bits = bits;
    if tag == 0xFFFE {
        if fmt.len() < 40 {
            return invalid(format!(
                "the extensible fmt chunk has {} bytes, fewer than the 40 it needs",
                fmt.len()
            ));
        }
        valid_bits = le_u16(fmt, 18);
        if fmt[26..40] != GUID_TAIL {
            return invalid(
                "unsupported sample format: the extensible header's sub-format is not PCM or IEEE float"
                    .to_string(),
            );
        }
        tag = le_u16(fmt, 24);
        if valid_bits == 0 {
            valid_bits = bits;
        }
    }
    let float = match tag {
        1 => false,
        3 => true,
        other => {
            return invalid(format!(
                "unsupported sample format: format tag {other:#06x}{} (integer PCM and IEEE float are read)",
                tag_name(other)
            ))
        }
    };
    if channels == 0 {
        return invalid("the fmt chunk gives 0 channels".to_string());
    }
    let supported = if float {
        matches!(bits, 32 | 64)
    } else {
        matches!(bits, 8 | 16 | 24 | 32)
    };
    if !supported {
        return invalid(format!(
            "unsupported sample format: {bits}-bit {} (read: 8/16/24/32-bit integer, 32/64-bit float)",
            if float { "float" } else { "integer" }
        ));
    }
    let bytes = usize::from(bits / 8);
    if block_align != bytes * channels {
        return invalid(format!(
            "the fmt chunk's block size is {block_align} bytes, but {channels} channels of {bits} bits take {}",
            bytes * channels
        ));
    }
    if valid_bits > bits || (float && valid_bits != bits) {
        return invalid(format!(
            "the extensible header gives {valid_bits} valid bits in {bits}-bit samples"
        ));
    }
    Ok((
        channels,
        rate,
        SampleType {
            float,
            bytes,
            valid_bits,
        },
    ))
}

/// Read the header up to the first sample.
fn parse_header(reader: &mut HeaderReader<'_>) -> std::result::Result<Header, HeaderError> {
    let riff: [u8; 12] = reader.bytes()?;
    if &riff[0..4] == b"RF64" || &riff[0..4] == b"RIFX" {
        return Err(HeaderError::Invalid(format!(
            "{} files are not read (little-endian RIFF WAVE only)",
            String::from_utf8_lossy(&riff[0..4])
        )));
    }
    if &riff[0..4] != b"RIFF" || &riff[8..12] != b"WAVE" {
        return Err(HeaderError::Invalid(
            "no RIFF WAVE header (the file starts with neither RIFF nor WAVE)".to_string(),
        ));
    }
    let mut format = None;
    loop {
        let chunk: [u8; 8] = reader.bytes()?;
        let size = u64::from(le_u32(&chunk, 4));
        let padded = size + size % 2;
        match &chunk[0..4] {
            b"fmt " => {
                if size > 1024 {
                    return Err(HeaderError::Invalid(format!(
                        "the fmt chunk claims {size} bytes"
                    )));
                }
                let mut fmt = vec![0u8; padded as usize];
                let got = read_full(reader.inner, &mut fmt).map_err(HeaderError::Io)?;
                reader.at += got as u64;
                if got < fmt.len() {
                    return Err(HeaderError::Ended(reader.at));
                }
                format = Some(parse_fmt(&fmt[..size as usize])?);
            }
            b"data" => {
                let Some((channels, rate, sample)) = format else {
                    return Err(HeaderError::Invalid(
                        "the data chunk comes before the fmt chunk".to_string(),
                    ));
                };
                let frames = size / (sample.bytes * channels) as u64;
                return Ok(Header {
                    channels,
                    rate,
                    sample,
                    frames,
                    offset: reader.at,
                });
            }
            _ => reader.skip(padded)?,
        }
    }
}

/// A WAV file (or stdin) read in batches of frames, in constant memory.
pub struct WavStream {
    source: Source,
    reader: Box<dyn Read + Send>,
    names: Vec<String>,
    header: Header,
    /// Frames read so far.
    frames: u64,
    /// Raw bytes of the batch being decoded.
    bytes: Vec<u8>,
    /// Interleaved samples of the batch being decoded.
    samples: Vec<f64>,
    piece: [Piece; 1],
    /// Refuse a non-finite sample (see [`crate::ReadOptions::allow_non_finite`]).
    finite_only: bool,
}

impl WavStream {
    /// Open `path` (or stdin for `-`) and read its header; `--channels`, if given, must match
    /// it, and `--names` must name every channel.
    pub fn open(path: &Path, options: &OpenOptions) -> Result<Self> {
        let source = Source::new(path);
        let (reader, size) = source.open_reader()?;
        Self::from_reader(source, reader, size, options)
    }

    /// The WAV file in `reader` (`size` bytes where known), named by `source` in errors:
    /// [`open`](Self::open) of bytes that are not a file.
    pub(crate) fn from_reader(
        source: Source,
        reader: Box<dyn Read + Send>,
        size: Option<u64>,
        options: &OpenOptions,
    ) -> Result<Self> {
        let mut reader: Box<dyn Read + Send> =
            Box::new(std::io::BufReader::with_capacity(1 << 16, reader));
        if size == Some(0) {
            return Err(source.invalid("the file is empty (0 bytes); expected a WAV header"));
        }
        let mut counting = HeaderReader {
            inner: &mut reader,
            at: 0,
        };
        let header = parse_header(&mut counting).map_err(|err| match err {
            HeaderError::Ended(0) => source.invalid("the input is empty; expected a WAV header"),
            HeaderError::Ended(at) => source.invalid(format!(
                "not a readable WAV file: the header is cut short after {at} bytes"
            )),
            HeaderError::Io(err) => source.io("cannot read", err),
            HeaderError::Invalid(what) => {
                source.invalid(format!("not a readable WAV file: {what}"))
            }
        })?;
        let channels = header.channels;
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
        if header.rate == 0 {
            return Err(source.invalid("the WAV header gives a sampling rate of 0 Hz"));
        }
        if header.frames == 0 {
            return Err(source.invalid("no samples: the WAV header declares 0 frames"));
        }
        if let Some(size) = size {
            let least = header.frames * (channels * header.sample.bytes) as u64;
            let present = size.saturating_sub(header.offset);
            if present < least {
                return Err(source.invalid(format!("truncated: the header declares {} frames of {channels} channels × {} bits ({least} bytes of data) but only {present} bytes follow the {}-byte header",
                    header.frames, 8 * header.sample.bytes, header.offset)));
            }
        }
        Ok(WavStream {
            finite_only: !options.read.allow_non_finite,
            source,
            reader,
            names,
            header,
            frames: 0,
            bytes: Vec::new(),
            samples: Vec::with_capacity(BATCH_FRAMES * channels),
            piece: [Piece::default()],
        })
    }

    /// How the samples are stored.
    pub fn sample_type(&self) -> SampleType {
        self.header.sample
    }

    /// The frames the header declares (known without reading the samples).
    pub fn declared_frames(&self) -> u64 {
        self.header.frames
    }

    /// The sampling rate of the header, Hz.
    pub fn rate_hz(&self) -> u32 {
        self.header.rate
    }

    /// Decode the next `frames` frames into `samples` (interleaved) as `f64`.
    fn decode(&mut self, frames: usize) -> Result<()> {
        let channels = self.names.len();
        let width = self.header.sample.bytes;
        let first = self.frames;
        self.bytes.resize(frames * channels * width, 0);
        let got = read_full(&mut self.reader, &mut self.bytes)
            .map_err(|err| self.source.io("cannot read", err))?;
        if got < self.bytes.len() {
            let at = got / width;
            return Err(self.source.invalid(format!(
                "truncated: the data ends at frame {}, channel {} ({}), but the header declares {} frames",
                first + (at / channels) as u64,
                at % channels + 1,
                self.names[at % channels],
                self.header.frames
            )));
        }
        self.samples.clear();
        let bytes = &self.bytes;
        match (self.header.sample.float, width) {
            (true, 4) => self.samples.extend(
                bytes
                    .chunks_exact(4)
                    .map(|b| f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
            ),
            (true, _) => self.samples.extend(
                bytes
                    .chunks_exact(8)
                    .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])),
            ),
            (false, 1) => self
                .samples
                .extend(bytes.iter().map(|&b| (f64::from(b) - 128.0) / 128.0)),
            (false, 2) => self.samples.extend(
                bytes
                    .chunks_exact(2)
                    .map(|b| f64::from(i16::from_le_bytes([b[0], b[1]])) / 32768.0),
            ),
            (false, 3) => {
                self.samples.extend(bytes.chunks_exact(3).map(|b| {
                    f64::from(i32::from_le_bytes([0, b[0], b[1], b[2]]) >> 8) / 8_388_608.0
                }))
            }
            (false, _) => self.samples.extend(bytes.chunks_exact(4).map(|b| {
                f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])) / 2_147_483_648.0
            })),
        }
        let bad = match self.finite_only {
            true => self.samples.iter().position(|v| !v.is_finite()),
            false => None,
        };
        if let Some(at) = bad {
            let channel = at % channels;
            let sample = first + (at / channels) as u64;
            let position = Position::Binary {
                byte: self.header.offset
                    + (sample * channels as u64 + channel as u64) * width as u64,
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

impl RecordSource for WavStream {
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

    /// The header says everything: every channel at the header's rate and frame count.
    fn file_info(&self) -> crate::FileInfo {
        let rate = Some(f64::from(self.rate_hz()));
        let data_type = self.sample_type().name();
        let channels = self
            .names
            .iter()
            .map(|name| crate::ChannelInfo {
                group: String::new(),
                name: name.clone(),
                unit: String::new(),
                sample_rate_hz: rate,
                samples: Some(self.declared_frames()),
                data_type: data_type.clone(),
            })
            .collect();
        crate::FileInfo {
            path: self.source.path().to_path_buf(),
            format: "WAV".to_string(),
            channels,
            metadata: Vec::new(),
        }
    }

    fn next_batch(&mut self) -> Result<Option<&[Piece]>> {
        let left = self.header.frames - self.frames;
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
        Some((f64::from(self.header.rate), "the WAV header".to_string()))
    }

    fn missing_rate(&self) -> ReadError {
        self.source.error(ErrorKind::NoRate(
            "the WAV header states no sampling rate".to_string(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A WAV file's bytes: `fmt` as the fmt chunk's body, a `LIST` chunk of odd size before
    /// the data.
    fn wav(fmt: &[u8], data: &[u8]) -> Vec<u8> {
        let mut out = b"RIFF\0\0\0\0WAVE".to_vec();
        out.extend_from_slice(b"fmt ");
        out.extend_from_slice(&(fmt.len() as u32).to_le_bytes());
        out.extend_from_slice(fmt);
        out.extend_from_slice(b"LIST\x03\0\0\0abc\0");
        out.extend_from_slice(b"data");
        out.extend_from_slice(&(data.len() as u32).to_le_bytes());
        out.extend_from_slice(data);
        out
    }

    fn fmt(tag: u16, channels: u16, bits: u16) -> Vec<u8> {
        let mut out = Vec::new();
        let align = channels * bits / 8;
        out.extend_from_slice(&tag.to_le_bytes());
        out.extend_from_slice(&channels.to_le_bytes());
        out.extend_from_slice(&48_000u32.to_le_bytes());
        out.extend_from_slice(&(48_000 * u32::from(align)).to_le_bytes());
        out.extend_from_slice(&align.to_le_bytes());
        out.extend_from_slice(&bits.to_le_bytes());
        out
    }

    fn extensible(sub: u16, channels: u16, bits: u16, valid: u16) -> Vec<u8> {
        let mut out = fmt(0xFFFE, channels, bits);
        out.extend_from_slice(&22u16.to_le_bytes());
        out.extend_from_slice(&valid.to_le_bytes());
        out.extend_from_slice(&3u32.to_le_bytes());
        out.extend_from_slice(&sub.to_le_bytes());
        out.extend_from_slice(&GUID_TAIL);
        out
    }

    fn read(bytes: &[u8]) -> Result<(SampleType, Vec<Vec<f64>>)> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.wav");
        std::fs::write(&path, bytes).unwrap();
        let mut stream = WavStream::open(&path, &OpenOptions::default())?;
        let mut columns = vec![Vec::new(); stream.names.len()];
        while let Some(pieces) = stream.next_batch()? {
            for (column, piece) in columns.iter_mut().zip(&pieces[0].columns) {
                column.extend_from_slice(piece);
            }
        }
        Ok((stream.sample_type(), columns))
    }

    #[test]
    fn float64_plain_and_extensible_are_read_exactly() {
        let values = [0.1f64, -1e300, 3.0, f64::MIN_POSITIVE];
        let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        for header in [fmt(3, 2, 64), extensible(3, 2, 64, 64)] {
            let (kind, columns) = read(&wav(&header, &data)).unwrap();
            assert_eq!(kind.name(), "f64");
            assert_eq!(
                columns,
                vec![vec![0.1, 3.0], vec![-1e300, f64::MIN_POSITIVE]]
            );
        }
    }

    #[test]
    fn integers_scale_by_their_container() {
        let data = [0x00u8, 0x80, 0xFF, 0x7F];
        let (kind, columns) = read(&wav(&fmt(1, 1, 16), &data)).unwrap();
        assert_eq!(kind.name(), "i16");
        assert_eq!(columns, vec![vec![-1.0, 32767.0 / 32768.0]]);
        let (kind, columns) = read(&wav(&fmt(1, 1, 8), &[0, 128, 255])).unwrap();
        assert_eq!(kind.name(), "u8");
        assert_eq!(columns, vec![vec![-1.0, 0.0, 127.0 / 128.0]]);
        let data = [0x00u8, 0x00, 0x80, 0x01, 0x00, 0x00];
        let (kind, columns) = read(&wav(&extensible(1, 1, 24, 24), &data)).unwrap();
        assert_eq!(kind.name(), "i24");
        assert_eq!(columns, vec![vec![-1.0, 1.0 / 8_388_608.0]]);
        // 24 valid bits, left-justified in 32.
        let data = [0x00u8, 0x00, 0x00, 0x80, 0x00, 0x01, 0x00, 0x00];
        let (kind, columns) = read(&wav(&extensible(1, 1, 32, 24), &data)).unwrap();
        assert_eq!(kind.name(), "i32 (24 valid bits)");
        assert_eq!(columns, vec![vec![-1.0, 1.0 / 8_388_608.0]]);
    }

    #[test]
    fn other_formats_are_refused_by_name() {
        let message = read(&wav(&fmt(6, 1, 8), &[0, 1])).unwrap_err().to_string();
        assert!(message.contains("format tag 0x0006 (A-law)"), "{message}");
        let mut other = extensible(1, 1, 16, 16);
        other[26] = 0x01;
        let message = read(&wav(&other, &[0, 1])).unwrap_err().to_string();
        assert!(message.contains("sub-format is not PCM"), "{message}");
        let message = read(&wav(&fmt(3, 1, 16), &[0, 1])).unwrap_err().to_string();
        assert!(message.contains("16-bit float"), "{message}");
    }
}

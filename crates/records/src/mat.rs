//! MATLAB `.mat` files: level 5 (`MAT v5`, plain or compressed) and v7.3 (`MAT v7.3`,
//! HDF5).
//!
//! # What is read
//!
//! **Level 5.** A 128-byte header whose text starts `MATLAB 5.0 MAT-file` (kept in the
//! metadata as `header`), with the endian indicator `IM` (little-endian) or `MI`
//! (big-endian) in bytes 126–127. Then top-level data elements, one per variable:
//! `miMATRIX` elements (array flags, dimensions, name, real part), read in place, and
//! `miCOMPRESSED` elements, zlib streams each holding one `miMATRIX`, inflated forward as
//! the samples are read. The real part may be stored in a narrower type than the class
//! (MATLAB stores a `double` whose values are small integers as `miUINT8`, say); every
//! numeric type is read, in the small-element form too, and converted to `f64`.
//!
//! **v7.3.** An HDF5 file behind a 512-byte user block whose text starts
//! `MATLAB 7.3 MAT-file`. Each dataset at the root is a variable whose class is its
//! `MATLAB_class` attribute. MATLAB stores arrays column-major, so HDF5 shows the
//! dimensions reversed: a MATLAB n×1 vector is an HDF5 dataset of shape (1, n). Contiguous,
//! compact and chunked datasets are read, chunks with the deflate and shuffle filters;
//! integers and IEEE floats of either byte order. The HDF5 structure (superblock, groups,
//! object headers, attributes, chunk indexes) is parsed by the `hdf5-pure` crate when the
//! file is opened; the samples are then read by this module from the file, a chunk at a
//! time. The channels come in the order of the root group's links (by name, for the
//! symbol-table groups MATLAB writes).
//!
//! # Channels
//!
//! Each real, non-sparse, non-empty 2-D variable of class `double`, `single`, `int8` …
//! `uint64` gives channels, its values converted to `f64`:
//! - a vector (1×n or n×1) is one channel named after the variable;
//! - a matrix of r rows and c columns, both above 1, holds its samples along the longer
//!   dimension: with r ≥ c (samples in rows, as MATLAB users store them; a square matrix
//!   too) its columns are the channels `X_1` … `X_c`; with r < c its rows are the
//!   channels `X_1` … `X_r`.
//!
//! A 1×1 numeric variable is a scalar, not a channel: its value goes into the metadata
//! under its name. Complex, sparse, logical, char, cell, struct, object, N-D and empty
//! variables are no channels either; each is listed in the metadata as
//! `skipped` = `name (class)`.
//!
//! MAT files state no units (the unit is empty) and no group (empty). The sample rate is
//! `ReadOptions::fs` if given, else a real scalar variable named like a rate (`fs`, `Fs`,
//! `FS`, `sample_rate`, `sampling_rate`, `SampleRate`, `sampling_frequency`: compared in
//! lower case without `_`), else a uniform time vector (`t`, `time`, `time_s`, any case:
//! `fs = (n − 1)/(t[n−1] − t[0])` for the channels of its length; the time vector is then no
//! channel); the metadata's `sample rate` says which. Otherwise `sample_rate_hz` is `None`
//! and the caller has to ask for one. An `fs` option that differs from the file's scalar by
//! more than 0.1 % is refused (`ErrorKind::Option`).
//!
//! # Memory
//!
//! A block is at most [`BLOCK_SAMPLES`] samples of a channel (fewer where a row of a
//! wide matrix is long: a block reads at most 1 MiB), or, for a chunked v7.3 dataset, the
//! part of one chunk that holds the channel. Uncompressed level-5 data and contiguous
//! HDF5 data are read in place; a compressed level-5 variable is inflated by one zlib
//! decoder per selected channel, each skipping forward (inflating and dropping) to its
//! channel's first value, so reading column k of a compressed matrix inflates the k
//! columns before it; a matrix stored with its channels along the rows (r < c) is read
//! frame by frame, each block reading the frames and keeping one value of each. What is
//! held besides the blocks: the metadata, one decoder per selected channel of a
//! compressed variable, the few most recently decoded chunks of a chunked dataset (a
//! chunk is at most 64 MiB), and for a chunked dataset its chunk index (one entry per
//! chunk, read at open). A compact HDF5 dataset (at most 64 KiB) is held whole.
//!
//! # Refused and checked
//!
//! MAT v4 files (no header) and anything else without one of the two header texts:
//! `ErrorKind::BadMagic`. Every length is checked against the element that holds it and
//! against the file size before anything is read or allocated from it. A file that ends
//! inside a variable's data, with the parts before it consistent, is an interrupted
//! recording: `ErrorKind::Truncated`, whose complete samples are those every channel of
//! that variable has (for a compressed variable the stream is inflated to the cut, at
//! open, to count them). With `allow_truncated` every channel then stops at that many
//! samples, and a warning says so; variables after the cut are lost. An element that
//! claims more bytes than its parts take and runs past the end, a zlib stream that is
//! broken, ends early or fails its checksum, a dimension product that does not match the
//! stored values: `ErrorKind::Corrupt`. HDF5 filters other than deflate and shuffle,
//! virtual datasets, unallocated storage: `ErrorKind::Unsupported`. A NaN or infinite
//! sample: `ErrorKind::NotFinite` with channel and sample index.

mod v5;
mod v73;
mod zlib;

use crate::error::{ChannelRef, ErrorKind, Position, ReadError, Result};
use crate::recording::{ChannelInfo, FileInfo, ReadOptions, Recording};
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;
use zlib::{Input, ZStream};

/// Most samples of one channel that one `next_block` call hands out.
pub const BLOCK_SAMPLES: u64 = 16 * 1024;

/// Most bytes one block reads from a variable's data (frames of a wide matrix).
const MAX_READ_BYTES: u64 = 1 << 20;

/// Header text of a level-5 file.
const V5_TEXT: &[u8] = b"MATLAB 5.0 MAT-file";
/// Header text of a v7.3 (HDF5) file.
const V73_TEXT: &[u8] = b"MATLAB 7.3 MAT-file";

/// Open a MATLAB `.mat` file (level 5 or v7.3) and read its variables' headers.
pub fn open(path: &Path, options: &ReadOptions) -> Result<Reader> {
    open_from(path, crate::binary::open_file(path)?, options)
}

/// [`open`] over `input` (a file, bytes in memory), named `path` in errors.
pub fn open_from(
    path: &Path,
    mut input: crate::binary::Input,
    options: &ReadOptions,
) -> Result<Reader> {
    let len = crate::binary::input_len(path, &mut *input)?;
    if len == 0 {
        return Err(ReadError::file(path, ErrorKind::Empty));
    }
    let mut header = [0u8; 128];
    let got = (&mut input)
        .take(128)
        .read(&mut header)
        .map_err(|e| ReadError::io(path, Some(0), e))?;
    let bad_magic = || {
        ReadError::new(
            path,
            Position::byte(0),
            ErrorKind::BadMagic {
                format: "MATLAB .mat",
                expected: "'MATLAB 5.0 MAT-file' or 'MATLAB 7.3 MAT-file'".into(),
            },
        )
    };
    let text_ok = |t: &[u8]| got >= t.len() && header.starts_with(t);
    let version = if text_ok(V5_TEXT) {
        "MAT v5"
    } else if text_ok(V73_TEXT) {
        "MAT v7.3"
    } else {
        return Err(bad_magic());
    };
    if got < 128 {
        return Err(ReadError::new(
            path,
            Position::byte(len),
            ErrorKind::Truncated {
                complete_samples: 0,
            },
        ));
    }
    let text = String::from_utf8_lossy(&header[..116])
        .trim_end_matches([' ', '\0'])
        .to_string();
    let mut input = Input::new(input, len, path);
    let mut parsed = if version == "MAT v5" {
        let big_endian = match &header[126..128] {
            b"IM" => false,
            b"MI" => true,
            other => {
                return Err(ReadError::corrupt(
                    path,
                    126,
                    format!(
                        "endian indicator {:?} is neither 'IM' nor 'MI'",
                        String::from_utf8_lossy(other)
                    ),
                ))
            }
        };
        v5::scan(&mut input, big_endian)?
    } else {
        v73::scan(&mut input)?
    };
    let mut metadata = vec![("header".to_string(), text)];
    metadata.append(&mut parsed.metadata);
    Reader::build(input, version, parsed.vars, metadata, parsed.cut, options)
}

/// A stored numeric type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Num {
    F64,
    F32,
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
}

impl Num {
    fn size(self) -> usize {
        match self {
            Num::I8 | Num::U8 => 1,
            Num::I16 | Num::U16 => 2,
            Num::F32 | Num::I32 | Num::U32 => 4,
            Num::F64 | Num::I64 | Num::U64 => 8,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Num::F64 => "f64",
            Num::F32 => "f32",
            Num::I8 => "i8",
            Num::U8 => "u8",
            Num::I16 => "i16",
            Num::U16 => "u16",
            Num::I32 => "i32",
            Num::U32 => "u32",
            Num::I64 => "i64",
            Num::U64 => "u64",
        }
    }

    /// One value from its `size()` bytes.
    fn decode(self, b: &[u8], big: bool) -> f64 {
        macro_rules! get {
            ($t:ty, $n:literal) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                if big {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }
            }};
        }
        match self {
            Num::F64 => get!(f64, 8),
            Num::F32 => get!(f32, 4) as f64,
            Num::I8 => b[0] as i8 as f64,
            Num::U8 => b[0] as f64,
            Num::I16 => get!(i16, 2) as f64,
            Num::U16 => get!(u16, 2) as f64,
            Num::I32 => get!(i32, 4) as f64,
            Num::U32 => get!(u32, 4) as f64,
            Num::I64 => get!(i64, 8) as f64,
            Num::U64 => get!(u64, 8) as f64,
        }
    }
}

/// Where a variable's values are.
enum Storage {
    /// Value k (column-major) at byte `offset + k * size`.
    Flat { offset: u64 },
    /// The values themselves (a small element, a compact dataset).
    Memory(Vec<u8>),
    /// A zlib stream at file bytes `[start, end)`; value k at decompressed byte
    /// `data + k * size`.
    Zlib { start: u64, end: u64, data: u64 },
    /// HDF5 chunks.
    Chunked(Box<Chunks>),
}

/// A chunked HDF5 dataset of HDF5 shape (cols, rows).
struct Chunks {
    /// Chunk shape in HDF5 order.
    dims: [u64; 2],
    /// Chunk origin (HDF5 order) → (address, stored size, filter mask).
    map: HashMap<(u64, u64), (u64, u64, u32)>,
    /// Filter ids in the order they were applied when writing.
    filters: Vec<u16>,
    /// Bytes of one decoded chunk.
    bytes: usize,
}

/// One numeric variable that gives channels.
struct Var {
    name: String,
    rows: u64,
    cols: u64,
    /// Stored element type.
    num: Num,
    /// MATLAB class, where it differs from the stored type.
    class: Num,
    big_endian: bool,
    storage: Storage,
}

impl Var {
    /// Whether the columns are the channels (samples in rows).
    fn by_columns(&self) -> bool {
        self.rows >= self.cols
    }

    fn channel_count(&self) -> u64 {
        if self.by_columns() {
            self.cols
        } else {
            self.rows
        }
    }

    fn samples(&self) -> u64 {
        if self.by_columns() {
            self.rows
        } else {
            self.cols
        }
    }

    /// Column-major index of sample `s` of channel `c`.
    fn index(&self, c: u64, s: u64) -> u64 {
        if self.by_columns() {
            c * self.rows + s
        } else {
            s * self.rows + c
        }
    }

    /// Index step from one sample of a channel to the next.
    fn stride(&self) -> u64 {
        if self.by_columns() {
            1
        } else {
            self.rows
        }
    }

    /// Samples every channel has when only the first `values` values are stored.
    fn complete_samples(&self, values: u64) -> u64 {
        if self.by_columns() {
            values
                .saturating_sub((self.cols - 1) * self.rows)
                .min(self.rows)
        } else {
            (values / self.rows).min(self.cols)
        }
    }

    fn data_type(&self) -> String {
        if self.class == self.num {
            self.num.name().to_string()
        } else {
            format!("{} (stored as {})", self.class.name(), self.num.name())
        }
    }
}

/// Where a file ends inside a variable's data.
struct Cut {
    /// Complete samples per channel before the cut.
    complete: u64,
    /// The variable it cuts (its first channel is named in the error), if it holds channels.
    var: Option<usize>,
    /// What the warning says.
    what: String,
}

/// What a scan of the file found.
struct Scan {
    vars: Vec<Var>,
    metadata: Vec<(String, String)>,
    cut: Option<Cut>,
}

/// Read state of one channel.
struct Cursor {
    next: u64,
    stream: Option<ZStream>,
}

/// A MATLAB `.mat` file open for reading: [`open`] makes it.
pub struct Reader {
    info: FileInfo,
    input: Input,
    vars: Vec<Var>,
    /// Per channel: its variable, its index in the variable, samples to read.
    chans: Vec<(usize, u64, u64)>,
    cursors: Vec<Cursor>,
    /// Recently decoded chunks (address, bytes), newest last.
    chunk_cache: Vec<(u64, Vec<u8>)>,
    scratch: Vec<u8>,
    warnings: Vec<String>,
    /// Refuse a non-finite sample (see [`ReadOptions::allow_non_finite`]).
    finite_only: bool,
}

/// Decoded chunks kept for channels that share them.
const CHUNK_CACHE: usize = 4;

/// Largest decoded HDF5 chunk read.
const MAX_CHUNK_BYTES: u64 = 64 << 20;

impl Reader {
    fn build(
        input: Input,
        format: &str,
        vars: Vec<Var>,
        mut metadata: Vec<(String, String)>,
        cut: Option<Cut>,
        options: &ReadOptions,
    ) -> Result<Self> {
        let path = input.path().to_path_buf();
        let stated = stated_rate(&metadata);
        let file_fs = stated.as_ref().map(|(rate, _)| *rate);
        let fs = match (options.fs, file_fs) {
            (Some(given), _) if !(given.is_finite() && given > 0.0) => {
                return Err(ReadError::file(
                    &path,
                    ErrorKind::Option(format!("sampling rate {given} is not a positive number")),
                ))
            }
            (Some(given), Some(stated))
                if stated.is_finite()
                    && stated > 0.0
                    && (given - stated).abs() > 1e-3 * stated =>
            {
                return Err(ReadError::file(
                    &path,
                    ErrorKind::Option(format!(
                        "the given sampling rate {given} Hz differs from the file's {} = {stated} Hz",
                        stated_name(&metadata)
                    )),
                ))
            }
            (Some(given), _) => Some(given),
            (None, Some(stated)) if stated.is_finite() && stated > 0.0 => Some(stated),
            _ => None,
        };
        let mut warnings = Vec::new();
        let mut limit = u64::MAX;
        if let Some(mut cut) = cut {
            if cut.var.is_none() {
                // Every channel found before the cut is whole.
                cut.complete = vars.iter().map(Var::samples).min().unwrap_or(0);
            }
            if !options.allow_truncated {
                let channel = cut.var.map(|v| {
                    let k = vars[..v].iter().map(|x| x.channel_count() as usize).sum();
                    ChannelRef::new(k, channel_name(&vars[v], 0))
                });
                return Err(ReadError::new(
                    &path,
                    Position::Binary {
                        byte: input.len,
                        channel,
                        sample: None,
                    },
                    ErrorKind::Truncated {
                        complete_samples: cut.complete,
                    },
                ));
            }
            if cut.var.is_some() {
                limit = cut.complete;
                warnings.push(format!(
                    "{}: the file ends inside {} (byte {}): every channel stops after {} complete samples; variables after the cut are lost",
                    path.display(),
                    cut.what,
                    input.len,
                    cut.complete
                ));
            } else {
                warnings.push(format!(
                    "{}: the file ends inside {} (byte {}); variables after the cut are lost",
                    path.display(),
                    cut.what,
                    input.len
                ));
            }
        }
        let mut channels = Vec::new();
        let mut chans = Vec::new();
        for (v, var) in vars.iter().enumerate() {
            for c in 0..var.channel_count() {
                let samples = var.samples().min(limit);
                channels.push(ChannelInfo {
                    group: String::new(),
                    name: channel_name(var, c),
                    unit: String::new(),
                    sample_rate_hz: fs,
                    samples: Some(samples),
                    data_type: var.data_type(),
                });
                chans.push((v, c, samples));
            }
        }
        if let Some(f) = fs.filter(|_| options.fs.is_some()) {
            metadata.push(("fs (given)".into(), f.to_string()));
        } else if let (Some(f), Some((_, name))) = (fs, &stated) {
            metadata.push((
                "sample rate".into(),
                format!("{f} Hz from the scalar variable '{name}'"),
            ));
        }
        let cursors = chans
            .iter()
            .map(|_| Cursor {
                next: 0,
                stream: None,
            })
            .collect();
        let mut reader = Reader {
            info: FileInfo {
                path,
                format: format.to_string(),
                channels,
                metadata,
            },
            input,
            vars,
            chans,
            cursors,
            chunk_cache: Vec::new(),
            scratch: Vec::new(),
            warnings,
            finite_only: !options.allow_non_finite,
        };
        if fs.is_none() {
            reader.rate_from_time_vector()?;
        }
        Ok(reader)
    }

    /// Where the file states no rate: a vector named like a time vector (`t`, `time`,
    /// `time_s`, any case) whose steps are uniform gives `fs = (n − 1)/(t[n−1] − t[0])`
    /// (12 significant digits) to the channels of its length, and is no channel itself.
    /// A time vector that is not uniform is left a channel, with a note in the metadata.
    fn rate_from_time_vector(&mut self) -> Result<()> {
        let Some(ch) = (0..self.info.channels.len()).find(|&c| {
            let var = &self.vars[self.chans[c].0];
            matches!(
                self.info.channels[c].name.to_ascii_lowercase().as_str(),
                "t" | "time" | "time_s"
            ) && (var.rows == 1 || var.cols == 1)
        }) else {
            return Ok(());
        };
        let name = self.info.channels[ch].name.clone();
        let samples = self.chans[ch].2;
        if samples < 2 {
            return Ok(());
        }
        let (mut first, mut previous, mut count) = (f64::NAN, f64::NAN, 0u64);
        let (mut least, mut most) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut block = Vec::new();
        while self.cursors[ch].next < samples {
            block.clear();
            self.read_block(ch, &mut block)?;
            for &t in &block {
                if count == 0 {
                    first = t;
                } else {
                    let step = t - previous;
                    least = least.min(step);
                    most = most.max(step);
                }
                previous = t;
                count += 1;
            }
        }
        let mean = (previous - first) / (count - 1) as f64;
        let uniform = mean > 0.0
            && mean.is_finite()
            && least >= mean * (1.0 - TIME_TOLERANCE)
            && most <= mean * (1.0 + TIME_TOLERANCE);
        if !uniform {
            self.cursors[ch] = Cursor {
                next: 0,
                stream: None,
            };
            self.info.metadata.push((
                "no sample rate".into(),
                format!(
                    "the time vector '{name}' is not uniform (steps from {least} to {most}); it is kept as a channel"
                ),
            ));
            return Ok(());
        }
        let rate = crate::mdf4::significant((count - 1) as f64 / (previous - first), 12);
        self.info.channels.remove(ch);
        self.chans.remove(ch);
        self.cursors.remove(ch);
        for channel in &mut self.info.channels {
            if channel.samples == Some(samples) {
                channel.sample_rate_hz = Some(rate);
            }
        }
        self.info.metadata.push((
            "sample rate".into(),
            format!("{rate} Hz from the time vector '{name}' ({count} samples)"),
        ));
        Ok(())
    }

    fn channel_ref(&self, ch: usize) -> ChannelRef {
        ChannelRef::new(ch, self.info.channels[ch].name.clone())
    }

    /// Append the next block of channel `ch` to `out`.
    fn read_block(&mut self, ch: usize, out: &mut Vec<f64>) -> Result<()> {
        let (v, c, limit) = self.chans[ch];
        let s0 = self.cursors[ch].next;
        let remaining = limit - s0;
        let var = &self.vars[v];
        let size = var.num.size() as u64;
        if let Storage::Chunked(_) = var.storage {
            return self.read_chunk_block(ch, out);
        }
        let stride = var.stride();
        let per_sample = stride * size;
        let count = remaining
            .min(BLOCK_SAMPLES)
            .min((MAX_READ_BYTES / per_sample).max(1));
        let first = var.index(c, s0);
        let span = ((count - 1) * stride + 1) * size;
        let (num, big) = (var.num, var.big_endian);
        self.scratch.resize(span as usize, 0);
        let byte_of: Box<dyn Fn(u64) -> u64>;
        match &var.storage {
            Storage::Flat { offset } => {
                let at = offset + first * size;
                self.input.read_at(at, &mut self.scratch)?;
                byte_of = Box::new(move |k| at + k * per_sample);
            }
            Storage::Memory(bytes) => {
                let at = (first * size) as usize;
                self.scratch.copy_from_slice(&bytes[at..at + span as usize]);
                byte_of = Box::new(|_| 0);
            }
            Storage::Zlib { start, end, data } => {
                let (start, end, data) = (*start, *end, *data);
                let total = var.rows * var.cols;
                let last_of_var = var.index(c, s0 + count - 1) + 1 == total;
                let stream = self.cursors[ch]
                    .stream
                    .get_or_insert_with(|| ZStream::new(start, end));
                let target = data + first * size;
                let skip = target.checked_sub(stream.out_pos).ok_or_else(|| {
                    ReadError::corrupt(
                        self.input.path(),
                        start,
                        "internal: a zlib decoder went past its position",
                    )
                })?;
                let got = stream.skip(&mut self.input, skip)?;
                let mut n = 0;
                if got == skip {
                    n = stream.take(&mut self.input, &mut self.scratch)?;
                }
                if got < skip || n < self.scratch.len() {
                    let at = stream.file_pos();
                    let what = if stream.ended() {
                        "the zlib stream ends before the variable's data does"
                    } else {
                        "the compressed element ends before its zlib stream does"
                    };
                    return Err(ReadError::new(
                        self.input.path(),
                        Position::Binary {
                            byte: at,
                            channel: Some(self.channel_ref(ch)),
                            sample: Some(s0),
                        },
                        ErrorKind::Corrupt(what.into()),
                    ));
                }
                if last_of_var && limit == var.samples() {
                    // The variable's last value: the stream must end (its checksum) here.
                    let extra = stream.skip(&mut self.input, 4096)?;
                    if !stream.ended() {
                        let what = if extra == 4096 {
                            "the zlib stream goes on past the variable"
                        } else {
                            "the zlib stream ends without its end marker"
                        };
                        return Err(ReadError::corrupt(
                            self.input.path(),
                            stream.file_pos(),
                            what,
                        ));
                    }
                }
                let at = stream.file_pos();
                byte_of = Box::new(move |_| at);
            }
            Storage::Chunked(_) => unreachable!("handled above"),
        }
        out.reserve(count as usize);
        let step = per_sample as usize;
        for k in 0..count as usize {
            let x = num.decode(&self.scratch[k * step..], big);
            if self.finite_only && !x.is_finite() {
                return Err(ReadError::new(
                    self.input.path(),
                    Position::Binary {
                        byte: byte_of(k as u64),
                        channel: Some(self.channel_ref(ch)),
                        sample: Some(s0 + k as u64),
                    },
                    ErrorKind::NotFinite { value: x },
                ));
            }
            out.push(x);
        }
        self.cursors[ch].next = s0 + count;
        Ok(())
    }

    /// Append the part of the next chunk that holds channel `ch`.
    fn read_chunk_block(&mut self, ch: usize, out: &mut Vec<f64>) -> Result<()> {
        let (v, c, limit) = self.chans[ch];
        let s0 = self.cursors[ch].next;
        let var = &self.vars[v];
        let Storage::Chunked(chunks) = &var.storage else {
            unreachable!("chunked storage")
        };
        let (num, big) = (var.num, var.big_endian);
        let size = num.size();
        // MATLAB (row i, column j) is HDF5 (j, i).
        let (i, j) = if var.by_columns() { (s0, c) } else { (c, s0) };
        let (a, b) = (j, i);
        let [c0, c1] = chunks.dims;
        let origin = (a - a % c0, b - b % c1);
        let (la, lb) = (a - origin.0, b - origin.1);
        let (count, step) = if var.by_columns() {
            ((c1 - lb).min(limit - s0), 1)
        } else {
            ((c0 - la).min(limit - s0), c1)
        };
        let first = la * c1 + lb;
        let Some(&(address, stored, mask)) = chunks.map.get(&origin) else {
            return Err(ReadError::new(
                self.input.path(),
                Position::Binary {
                    byte: 0,
                    channel: Some(self.channel_ref(ch)),
                    sample: Some(s0),
                },
                ErrorKind::Unsupported(format!(
                    "the chunk at ({}, {}) of '{}' is not stored (fill values)",
                    origin.0, origin.1, var.name
                )),
            ));
        };
        let slot = match self.chunk_cache.iter().position(|(at, _)| *at == address) {
            Some(k) => k,
            None => {
                let bytes = decode_chunk(
                    &mut self.input,
                    address,
                    stored,
                    mask,
                    &chunks.filters,
                    chunks.bytes,
                    size,
                )?;
                if self.chunk_cache.len() == CHUNK_CACHE {
                    self.chunk_cache.remove(0);
                }
                self.chunk_cache.push((address, bytes));
                self.chunk_cache.len() - 1
            }
        };
        let bytes = &self.chunk_cache[slot].1;
        out.reserve(count as usize);
        for k in 0..count {
            let at = ((first + k * step) as usize) * size;
            let x = num.decode(&bytes[at..at + size], big);
            if self.finite_only && !x.is_finite() {
                return Err(ReadError::new(
                    self.input.path(),
                    Position::Binary {
                        byte: address,
                        channel: Some(ChannelRef::new(ch, self.info.channels[ch].name.clone())),
                        sample: Some(s0 + k),
                    },
                    ErrorKind::NotFinite { value: x },
                ));
            }
            out.push(x);
        }
        self.cursors[ch].next = s0 + count;
        Ok(())
    }
}

/// Read and unfilter one HDF5 chunk into its `bytes` decoded bytes.
fn decode_chunk(
    input: &mut Input,
    address: u64,
    stored: u64,
    mask: u32,
    filters: &[u16],
    bytes: usize,
    element: usize,
) -> Result<Vec<u8>> {
    let mut data = vec![0u8; stored as usize];
    input.read_at(address, &mut data)?;
    for (k, id) in filters.iter().enumerate().rev() {
        if k < 32 && mask & (1 << k) != 0 {
            continue;
        }
        data = match id {
            1 => zlib::inflate_exact(&data, bytes).map_err(|what| {
                ReadError::corrupt(input.path(), address, format!("chunk: {what}"))
            })?,
            2 => unshuffle(&data, element),
            other => {
                return Err(ReadError::new(
                    input.path(),
                    Position::byte(address),
                    ErrorKind::Unsupported(format!("HDF5 filter {other}")),
                ))
            }
        };
    }
    if data.len() != bytes {
        return Err(ReadError::corrupt(
            input.path(),
            address,
            format!("a chunk holds {} bytes, not {bytes}", data.len()),
        ));
    }
    Ok(data)
}

/// Undo HDF5's byte shuffle for elements of `size` bytes.
fn unshuffle(data: &[u8], size: usize) -> Vec<u8> {
    let n = data.len() / size;
    let mut out = data.to_vec();
    for b in 0..size {
        for i in 0..n {
            out[i * size + b] = data[b * n + i];
        }
    }
    out
}

/// The name of channel `c` of `var`.
/// Steps of a time vector may differ from their mean by this fraction.
const TIME_TOLERANCE: f64 = 1e-3;

/// Names a scalar sampling rate goes by, compared in lower case without `_`: `fs`, `Fs`,
/// `sample_rate`, `sampling_rate`, `SampleRate`, `sampling_frequency`, …
const RATE_NAMES: [&str; 5] = [
    "fs",
    "samplerate",
    "samplingrate",
    "samplingfrequency",
    "samplefrequency",
];

/// The first scalar variable named like a sampling rate (in the order of [`RATE_NAMES`]),
/// with its name.
fn stated_rate(metadata: &[(String, String)]) -> Option<(f64, String)> {
    RATE_NAMES.iter().find_map(|wanted| {
        metadata.iter().find_map(|(key, value)| {
            let normal: String = key
                .chars()
                .filter(|&c| c != '_')
                .collect::<String>()
                .to_ascii_lowercase();
            (normal == *wanted)
                .then(|| value.parse::<f64>().ok().map(|rate| (rate, key.clone())))
                .flatten()
        })
    })
}

/// The name of the scalar that states the rate (`fs` where none does).
fn stated_name(metadata: &[(String, String)]) -> String {
    stated_rate(metadata).map_or_else(|| "fs".to_string(), |(_, name)| name)
}

fn channel_name(var: &Var, c: u64) -> String {
    if var.rows == 1 || var.cols == 1 {
        var.name.clone()
    } else {
        format!("{}_{}", var.name, c + 1)
    }
}

/// A scalar's value as the metadata shows it.
fn scalar_text(x: f64) -> String {
    format!("{x}")
}

impl Recording for Reader {
    fn info(&self) -> &FileInfo {
        &self.info
    }

    fn next_block(&mut self, channels: &[usize], out: &mut [Vec<f64>]) -> Result<bool> {
        crate::recording::check_selection(&self.info.path, channels, out.len(), self.chans.len())?;
        let starts: Vec<usize> = out.iter().map(Vec::len).collect();
        let mut any = false;
        for p in 0..channels.len() {
            let ch = channels[p];
            if let Some(q) = channels[..p].iter().position(|&x| x == ch) {
                // The same channel twice: the same samples.
                let (head, tail) = out.split_at_mut(p);
                tail[0].extend_from_slice(&head[q][starts[q]..]);
                continue;
            }
            if self.cursors[ch].next < self.chans[ch].2 {
                self.read_block(ch, &mut out[p])?;
                any = true;
            }
        }
        Ok(any)
    }

    fn warnings(&self) -> Vec<String> {
        self.warnings.clone()
    }
}

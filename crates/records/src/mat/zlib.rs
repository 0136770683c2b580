//! Positioned file reads and an incremental zlib decoder over a byte range of the file.

use crate::error::{ErrorKind, Position, ReadError, Result};
use flate2::{Decompress, FlushDecompress, Status};
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Compressed bytes read from the file at once by one decoder.
const INPUT_CHUNK: usize = 16 * 1024;

/// The open input (a file, bytes): positioned reads through one buffered handle.
pub(crate) struct Input {
    reader: BufReader<crate::binary::Input>,
    /// Where the handle is (`u64::MAX` after a failed read: seek next time).
    pos: u64,
    /// The file's length in bytes.
    pub(crate) len: u64,
    path: PathBuf,
}

impl Input {
    pub(crate) fn new(input: crate::binary::Input, len: u64, path: &Path) -> Self {
        Input {
            reader: BufReader::new(input),
            pos: u64::MAX,
            len,
            path: path.to_path_buf(),
        }
    }

    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// The handle itself, for a parser that reads it on its own (the HDF5 structure of a
    /// v7.3 file): positioned reads seek afresh afterwards.
    pub(crate) fn handle(&mut self) -> &mut BufReader<crate::binary::Input> {
        self.pos = u64::MAX;
        &mut self.reader
    }

    /// Fill `buf` from byte `at`.
    pub(crate) fn read_at(&mut self, at: u64, buf: &mut [u8]) -> Result<()> {
        if at != self.pos {
            let moved = match (at.checked_sub(self.pos), self.pos.checked_sub(at)) {
                _ if self.pos == u64::MAX => None,
                (Some(ahead), _) if ahead <= i64::MAX as u64 => {
                    self.reader.seek_relative(ahead as i64).ok()
                }
                (_, Some(back)) if back <= i64::MAX as u64 => {
                    self.reader.seek_relative(-(back as i64)).ok()
                }
                _ => None,
            };
            if moved.is_none() {
                self.reader.seek(SeekFrom::Start(at)).map_err(|e| {
                    self.pos = u64::MAX;
                    ReadError::io(&self.path, Some(at), e)
                })?;
            }
            self.pos = at;
        }
        match self.reader.read_exact(buf) {
            Ok(()) => {
                self.pos = at.saturating_add(buf.len() as u64);
                Ok(())
            }
            Err(e) => {
                self.pos = u64::MAX;
                Err(ReadError::io(&self.path, Some(at), e))
            }
        }
    }
}

/// A zlib stream stored at bytes `[start, end)` of the file, inflated forward on demand.
pub(crate) struct ZStream {
    dec: Decompress,
    /// File offset of the next compressed byte to fetch.
    in_pos: u64,
    /// Where the compressed bytes stop being readable (the element's end, or the file's).
    in_end: u64,
    input: Box<[u8]>,
    lo: usize,
    hi: usize,
    ended: bool,
    /// Decompressed bytes handed out so far.
    pub(crate) out_pos: u64,
}

impl ZStream {
    /// A decoder of the zlib stream at `[start, end)`.
    pub(crate) fn new(start: u64, end: u64) -> Self {
        ZStream {
            dec: Decompress::new(true),
            in_pos: start,
            in_end: end,
            input: vec![0u8; INPUT_CHUNK].into_boxed_slice(),
            lo: 0,
            hi: 0,
            ended: false,
            out_pos: 0,
        }
    }

    /// The file offset of the compressed byte being decoded (for messages).
    pub(crate) fn file_pos(&self) -> u64 {
        self.in_pos - (self.hi - self.lo) as u64
    }

    /// Whether the stream's end marker (and checksum) has been read.
    pub(crate) fn ended(&self) -> bool {
        self.ended
    }

    /// Inflate into `buf`; returns how many bytes came, fewer than asked only where the
    /// stream ended or its compressed bytes ran out.
    pub(crate) fn take(&mut self, input: &mut Input, buf: &mut [u8]) -> Result<usize> {
        let mut got = 0;
        while got < buf.len() && !self.ended {
            if self.lo == self.hi && self.in_pos < self.in_end {
                let n = (self.in_end - self.in_pos).min(self.input.len() as u64) as usize;
                input.read_at(self.in_pos, &mut self.input[..n])?;
                self.in_pos += n as u64;
                self.lo = 0;
                self.hi = n;
            }
            let (in0, out0) = (self.dec.total_in(), self.dec.total_out());
            let status = self
                .dec
                .decompress(
                    &self.input[self.lo..self.hi],
                    &mut buf[got..],
                    FlushDecompress::None,
                )
                .map_err(|e| {
                    ReadError::new(
                        input.path(),
                        Position::byte(self.file_pos()),
                        ErrorKind::Corrupt(format!("broken zlib stream: {e}")),
                    )
                })?;
            let used = (self.dec.total_in() - in0) as usize;
            let made = (self.dec.total_out() - out0) as usize;
            self.lo += used;
            got += made;
            if status == Status::StreamEnd {
                self.ended = true;
            } else if used == 0 && made == 0 {
                if self.lo == self.hi {
                    // The compressed bytes are used up and nothing is pending.
                    break;
                }
                return Err(ReadError::corrupt(
                    input.path(),
                    self.file_pos(),
                    "the zlib stream makes no progress",
                ));
            }
        }
        self.out_pos += got as u64;
        Ok(got)
    }

    /// Inflate and drop `count` bytes; returns how many were dropped.
    pub(crate) fn skip(&mut self, input: &mut Input, mut count: u64) -> Result<u64> {
        let mut sink = [0u8; 4096];
        let mut done = 0;
        while count > 0 {
            let n = count.min(sink.len() as u64) as usize;
            let got = self.take(input, &mut sink[..n])?;
            done += got as u64;
            count -= got as u64;
            if got < n {
                break;
            }
        }
        Ok(done)
    }
}

/// Inflate the zlib bytes `data` into exactly `size` bytes (an HDF5 chunk).
pub(crate) fn inflate_exact(data: &[u8], size: usize) -> std::result::Result<Vec<u8>, String> {
    let mut out = vec![0u8; size];
    let mut dec = Decompress::new(true);
    let status = dec
        .decompress(data, &mut out, FlushDecompress::Finish)
        .map_err(|e| format!("broken zlib stream: {e}"))?;
    let made = dec.total_out() as usize;
    match status {
        Status::StreamEnd if made == size => Ok(out),
        Status::StreamEnd => Err(format!("inflates to {made} bytes, not {size}")),
        _ if made == size => Err(format!("inflates to more than {size} bytes")),
        _ => Err(format!(
            "the zlib stream ends early, after {made} of {size} bytes"
        )),
    }
}

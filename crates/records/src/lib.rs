//! Readers for recorded channels: CSV, WAV and raw samples, and the formats test rigs write
//! (NI TDMS, ASAM MDF 4, universal file format 58, MATLAB .mat).
//!
//! Every reader streams: samples come out a block at a time, so a recording of any length
//! is analysed in constant memory. Every failure is a [`ReadError`] naming the file and the
//! position (line and column for text, byte offset, channel and sample for binary formats).
//! Nothing here knows about command-line flags; the `spectral` binary turns its flags into
//! these option structs and renders the errors.

#![deny(missing_docs)]

pub mod error;
pub mod recording;
pub mod resample;

pub use error::{ChannelRef, ErrorKind, Position, ReadError, Result};
pub use recording::{ChannelInfo, FileInfo, ReadOptions, Recording};

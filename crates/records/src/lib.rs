//! Readers for recorded channels: CSV, WAV and raw samples, and the formats test rigs write
//! (NI TDMS, ASAM MDF 4, universal file format 58, MATLAB .mat).
//!
//! Every reader streams: samples come out a block at a time, so a recording of any length
//! is analysed in constant memory. Every failure is a [`ReadError`] naming the file and the
//! position (line and column for text, byte offset, channel and sample for binary formats).
//! Nothing here knows about command-line flags; the `spectral` binary turns its flags into
//! these option structs and renders the errors.
//!
//! One reader interface: [`RecordSource`] is what every format offers the analysis (the
//! file's info through [`RecordSource::file_info`], then batches of rows, column by column,
//! so that no file is opened twice), with [`open`] choosing the reader for a path, [`read`]
//! the same reader for any `Read + Seek` input (bytes in memory, a file already open), and
//! [`MemorySource`] for columns already in memory. [`derive::Derived`] wraps any of them with
//! channels computed from the others (`v=diff(x)`, `x_cube=x^3`) while the record streams.
//! Inside the crate, each rig-format reader yields its channels block by block, each at its
//! own rate and length; one adapter turns that into rows of one rate (named channels,
//! resampling, alignment of channels that start at different times).

#![deny(missing_docs)]

mod batch;
mod binary;
mod csv;
pub mod derive;
mod error;
mod mapped;
mod mat;
mod mdf4;
mod memory;
mod open;
mod raw;
mod recording;
pub mod resample;
mod rig;
mod source;
mod tdms;
#[cfg(test)]
mod tests;
pub mod uff;
mod wav;

// The surface: everything a user names is here, at one path. The three public modules are
// subjects of their own (derived channels, the resampler, UFF function files).
pub use batch::{resolve_column, Held, Piece, RecordInfo, Source, UniformTime, TIME_COLUMNS};
pub use csv::{parse_comment, parse_decimal, parse_delimiter, CsvOptions, CsvStream};
pub use error::{
    file_label, ChannelRef, ErrorKind, Misalignment, Neutral, OptionWords, Position, ReadError,
    ReadOption, Result,
};
pub use mapped::exit_on_sigbus;
pub use memory::{Frames, HeldSamples, MemorySource};
pub use open::{describe, open, read, time_column_rate};
pub use recording::{ChannelInfo, FileInfo, ReadOptions};
pub use source::{ChannelShape, Format, OpenOptions, RecordSource, StartTimes};
pub use wav::WavStream;

// The rig readers' tests name the per-channel interface at the crate root.
#[cfg(test)]
use recording::Recording;
#[cfg(test)]
use rig::{open_recording, read_recording};

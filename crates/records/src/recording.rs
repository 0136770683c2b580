//! What every reader hands out: a [`FileInfo`] (channels with group, name, unit, rate,
//! sample count and type, and the file's own metadata) and the samples, block by block,
//! through the [`Recording`] trait.

use crate::error::{ErrorKind, ReadError, Result};
use std::path::{Path, PathBuf};

/// One channel of a recording, as `spectral info` lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    /// The group (TDMS group, MDF channel group, …); empty where the format has none.
    pub group: String,
    /// The channel's name.
    pub name: String,
    /// Physical unit as the file states it; empty if none.
    pub unit: String,
    /// Samples per second, where the file tells it (or the options give it).
    pub sample_rate_hz: Option<f64>,
    /// Samples in the channel (complete ones, for a truncated file read with
    /// `allow_truncated`); `None` where only reading to the end tells (a pipe).
    pub samples: Option<u64>,
    /// The stored type, e.g. `f64`, `i16 (scaled)`, `f32`.
    pub data_type: String,
}

impl ChannelInfo {
    /// `group/name`, or the bare name where there is no group.
    pub fn qualified_name(&self) -> String {
        if self.group.is_empty() {
            self.name.clone()
        } else {
            format!("{}/{}", self.group, self.name)
        }
    }
}

/// What is known of a recording before its samples are read.
#[derive(Debug, Clone, PartialEq)]
pub struct FileInfo {
    /// The file (`-` is standard input).
    pub path: PathBuf,
    /// The format's name, e.g. "TDMS", "MDF 4.10", "UFF 58b", "MAT v5".
    pub format: String,
    /// Every channel that holds samples, in file order.
    pub channels: Vec<ChannelInfo>,
    /// The file's own metadata (start time, author, comments…), in file order.
    pub metadata: Vec<(String, String)>,
}

/// Options that every reader understands. Format-specific layout options (CSV delimiter,
/// raw channel count) live in the formats' own option structs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReadOptions {
    /// Sampling rate to use where the file states none (MATLAB files, raw samples), in Hz.
    pub fs: Option<f64>,
    /// Read a file that ends inside a block up to its last complete sample, with a warning,
    /// instead of refusing it.
    pub allow_truncated: bool,
    /// Hand non-finite samples (NaN, ±∞, as a conversion may give) on to the estimator
    /// instead of refusing them, for an estimate that leaves out what holds them.
    pub allow_non_finite: bool,
}

/// A recording read block by block, in constant memory.
pub trait Recording: Send {
    /// Channels and metadata.
    fn info(&self) -> &FileInfo;

    /// Append the next block of samples of each channel in `channels` (indices into
    /// `info().channels`) to the vector of the same position in `out`, as `f64` after the
    /// file's scaling. A block is what the file stores at once (a segment, a data block, a
    /// record, a decompressed chunk), so memory does not grow with the file. Channels of one
    /// rate that start together get equally many samples over the whole file, but one call
    /// may give them different counts (MDF channel groups, TDMS channels of other rates).
    /// Returns `false`, appending nothing, once every selected channel is at its end.
    ///
    /// Fails, naming the byte offset (and channel and sample where they apply), at the first
    /// corrupt block or non-finite sample.
    fn next_block(&mut self, channels: &[usize], out: &mut [Vec<f64>]) -> Result<bool>;

    /// Things the user should know that did not stop the read (a truncated final block that
    /// was dropped under `allow_truncated`). Complete only after the last block.
    fn warnings(&self) -> Vec<String> {
        Vec::new()
    }

    /// When the channel's first sample was taken, in seconds on a time axis shared by the
    /// file's channels (an MDF 4 group's first time stamp), where the file tells it. Channels
    /// whose start times differ are not sampled together.
    fn start_time_s(&self, _channel: usize) -> Option<f64> {
        None
    }
}

/// A boxed recording is a recording (what [`crate::rig::open_recording`] hands out).
impl<R: Recording + ?Sized> Recording for Box<R> {
    fn info(&self) -> &FileInfo {
        (**self).info()
    }
    fn next_block(&mut self, channels: &[usize], out: &mut [Vec<f64>]) -> Result<bool> {
        (**self).next_block(channels, out)
    }
    fn warnings(&self) -> Vec<String> {
        (**self).warnings()
    }
    fn start_time_s(&self, channel: usize) -> Option<f64> {
        (**self).start_time_s(channel)
    }
}

/// The check every [`Recording::next_block`] starts with: as many output vectors as
/// channels asked for ([`ErrorKind::Option`] otherwise), and every index below `available`
/// ([`ErrorKind::Channel`] otherwise).
pub fn check_selection(
    path: &Path,
    channels: &[usize],
    outputs: usize,
    available: usize,
) -> Result<()> {
    if channels.len() != outputs {
        return Err(ReadError::file(
            path,
            ErrorKind::Option(format!(
                "{} channels selected but {outputs} output vectors given",
                channels.len()
            )),
        ));
    }
    if let Some(&bad) = channels.iter().find(|&&c| c >= available) {
        return Err(ReadError::file(
            path,
            ErrorKind::Channel(format!(
                "channel index {bad} is out of range: the file has {available} channels"
            )),
        ));
    }
    Ok(())
}

//! Opening a path as its format's [`RecordSource`], and describing what a file holds.

use crate::batch::Source;
use crate::csv::CsvStream;
use crate::error::{ErrorKind, ReadOption, Result};
use crate::source::{Format, OpenOptions, RecordSource};
use std::io::{Read, Seek};
use std::path::Path;

/// Open `path` (or stdin for `-`) as `options` say and read its header.
///
/// A raw file needs `options.read.fs`, so its absence is refused here, before any work.
pub fn open(path: &Path, options: &OpenOptions) -> Result<Box<dyn RecordSource>> {
    let format = options.format_of(path)?;
    options.check_applicable(path, format)?;
    let source = Source::new(path);
    if format.is_rig() && source.is_stdin() {
        return Err(source.error(ErrorKind::Option(format!(
            "{} files are read from a file, not from standard input",
            format.name()
        ))));
    }
    Ok(match format {
        Format::Csv => named_csv(CsvStream::open_with(path, options.csv())?, options)?,
        Format::Wav => Box::new(crate::wav::WavStream::open(path, options)?),
        Format::F32 | Format::F64 => {
            let (width, channels) = raw_layout(&source, format, options)?;
            Box::new(crate::raw::RawStream::open(path, width, channels, options)?)
        }
        Format::Tdms | Format::Mdf4 | Format::Uff | Format::Mat => {
            let recording = crate::rig::open_recording(path, format, &options.read)?;
            Box::new(crate::rig::RigSource::new(recording, options)?)
        }
    })
}

/// A CSV stream with the names `options` give, if any.
fn named_csv(mut stream: CsvStream, options: &OpenOptions) -> Result<Box<dyn RecordSource>> {
    if let Some(names) = &options.names {
        stream.rename(names)?;
    }
    Ok(Box::new(stream))
}

/// The sample width and channel count of a raw file: the channels must be given (at least
/// one) and so must the rate.
fn raw_layout(source: &Source, format: Format, options: &OpenOptions) -> Result<(usize, usize)> {
    let Some(channels) = options.channels else {
        return Err(source.error(ErrorKind::NeedsChannels {
            format: format.name(),
        }));
    };
    if channels == 0 {
        return Err(source.error(ErrorKind::TooSmall {
            option: ReadOption::Channels,
            min: 1,
        }));
    }
    if options.read.fs.is_none() {
        return Err(source.error(ErrorKind::NoRate(
            "raw samples carry no sampling rate".to_string(),
        )));
    }
    let width = if format == Format::F32 { 4 } else { 8 };
    Ok((width, channels))
}

/// A record read from `input` rather than a path (bytes in memory through
/// `std::io::Cursor`, a file already open), named `name` in errors and its info: [`open`]
/// with the same options, byte for byte, for every format (the format from `options` or
/// from `name`'s extension, as for a path).
///
/// ```
/// use miso_records::{read, Format, OpenOptions, ReadOptions};
/// let samples: Vec<u8> = [1.0f32, 2.0, 3.0, 4.0].iter().flat_map(|v| v.to_le_bytes()).collect();
/// let options = OpenOptions {
///     format: Some(Format::F32),
///     channels: Some(2),
///     read: ReadOptions { fs: Some(10.0), ..ReadOptions::default() },
///     ..OpenOptions::default()
/// };
/// let mut record = read("bytes.f32".as_ref(), std::io::Cursor::new(samples), &options).unwrap();
/// let batch = record.next_batch().unwrap().unwrap();
/// assert_eq!(batch[0].columns, vec![vec![1.0, 3.0], vec![2.0, 4.0]]);
/// ```
pub fn read(
    name: &Path,
    input: impl Read + Seek + Send + 'static,
    options: &OpenOptions,
) -> Result<Box<dyn RecordSource>> {
    let format = options.format_of(name)?;
    options.check_applicable(name, format)?;
    let source = Source::new(name);
    Ok(match format {
        Format::Csv => named_csv(
            CsvStream::from_reader_with(source, Box::new(input), options.csv())?,
            options,
        )?,
        Format::Wav | Format::F32 | Format::F64 => {
            let mut input: crate::binary::Input = Box::new(input);
            let size = crate::binary::input_len(name, &mut *input)?;
            let reader: Box<dyn Read + Send> = Box::new(input);
            if format == Format::Wav {
                Box::new(crate::wav::WavStream::from_reader(
                    source,
                    reader,
                    Some(size),
                    options,
                )?)
            } else {
                let (width, channels) = raw_layout(&source, format, options)?;
                Box::new(crate::raw::RawStream::from_reader(
                    source,
                    reader,
                    Some(size),
                    width,
                    channels,
                    options,
                )?)
            }
        }
        _ => {
            let recording = crate::rig::read_recording(name, input, format, &options.read)?;
            Box::new(crate::rig::RigSource::new(recording, options)?)
        }
    })
}

/// What `path` holds, without analysing it: every channel with group, name, unit, rate,
/// sample count and type, and the file's own metadata.
///
/// The rig formats tell this from their metadata, a WAV file from its header. CSV and raw
/// files are read through once (in constant memory) to count the rows; a CSV's rate comes
/// from its time column, checked as [`UniformTime`](crate::UniformTime) does.
pub fn describe(path: &Path, options: &OpenOptions) -> Result<crate::FileInfo> {
    let format = options.format_of(path)?;
    options.check_applicable(path, format)?;
    if format.is_rig() {
        return Ok(crate::rig::open_recording(path, format, &options.read)?
            .info()
            .clone());
    }
    if format == Format::Wav {
        // The header says everything: the samples are not read.
        return Ok(open(path, options)?.file_info());
    }
    let mut record = open(path, options)?;
    let time = record.time_column();
    let from_time = time_column_rate(&mut *record)?;
    // Read through to the end where no time column was (the rows are counted).
    while record.next_batch()?.is_some() {}
    let rate = match from_time {
        Some(rate) => Some(rate),
        None => record
            .stated_rate()
            .map(|(rate, _)| rate)
            .or(options.read.fs),
    };
    let info = record.info();
    let units = record.units();
    let data_type = match format {
        Format::Csv => "text",
        Format::F32 => "f32",
        _ => "f64",
    };
    let channels = info
        .names
        .iter()
        .enumerate()
        .filter(|&(c, _)| Some(c) != time)
        .map(|(c, name)| crate::ChannelInfo {
            group: String::new(),
            name: name.clone(),
            unit: units.get(c).cloned().unwrap_or_default(),
            sample_rate_hz: rate,
            samples: Some(info.rows as u64),
            data_type: data_type.to_string(),
        })
        .collect();
    Ok(crate::FileInfo {
        path: path.to_path_buf(),
        format: format.name().to_ascii_uppercase(),
        channels,
        metadata: record.notes(),
    })
}

/// The sampling rate of `record`'s time column (`None` without one), read through to the
/// end in constant memory and checked as [`UniformTime`](crate::UniformTime) checks it;
/// what a reader needs before its first row where nothing states the rate (a derived
/// channel that differentiates). The record is left at its end.
pub fn time_column_rate(record: &mut dyn RecordSource) -> Result<Option<f64>> {
    let Some(time) = record.time_column() else {
        return Ok(None);
    };
    let header = record.info();
    let mut clock =
        crate::UniformTime::new(header.source.clone(), header.names[time].clone(), time);
    while let Some(pieces) = record.next_batch()? {
        for piece in pieces {
            clock.push_rows(&piece.columns[time], &piece.lines)?;
        }
    }
    Ok(Some(clock.finish()?))
}

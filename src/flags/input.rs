//! The input-format flags shared by `spectral coherence`, `spectral spectra` and
//! `spectral info`, turned into the reader library's [`miso_records::OpenOptions`].

use anyhow::Result;
use clap::{Args, ValueEnum};
use miso_pipeline::request::{AnalysisRequest, Data, WelchRequest};
use miso_records::{Format, OpenOptions, ReadOptions, RecordSource, StartTimes};
use std::path::Path;

/// `--format` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// Text with a header row of column names.
    Csv,
    /// RIFF WAVE: 8/16/24/32-bit integer or 32-bit float samples, rate from the header.
    Wav,
    /// Raw little-endian 32-bit floats, channels interleaved (needs --channels and --fs).
    F32,
    /// Raw little-endian 64-bit floats, channels interleaved (needs --channels and --fs).
    F64,
    /// NI TDMS (.tdms).
    Tdms,
    /// ASAM MDF 4 (.mf4, .mdf).
    Mdf4,
    /// Universal file format, dataset 58 and 58b (.uff, .unv).
    Uff,
    /// MATLAB .mat, v5 and v7.3.
    Mat,
}

impl From<FormatArg> for Format {
    fn from(format: FormatArg) -> Format {
        match format {
            FormatArg::Csv => Format::Csv,
            FormatArg::Wav => Format::Wav,
            FormatArg::F32 => Format::F32,
            FormatArg::F64 => Format::F64,
            FormatArg::Tdms => Format::Tdms,
            FormatArg::Mdf4 => Format::Mdf4,
            FormatArg::Uff => Format::Uff,
            FormatArg::Mat => Format::Mat,
        }
    }
}

/// `--start-times` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum StartTimesArg {
    /// Align onto the first channel's time grid.
    #[default]
    Align,
    /// Refuse, naming the offset.
    Refuse,
}

impl From<StartTimesArg> for StartTimes {
    fn from(arg: StartTimesArg) -> StartTimes {
        match arg {
            StartTimesArg::Align => StartTimes::Align,
            StartTimesArg::Refuse => StartTimes::Refuse,
        }
    }
}

/// How the input file is read: the flags shared by the subcommands that read recordings.
/// (The sampling rate of a raw or MATLAB file is the Welch options' `--fs`.)
#[derive(Args, Debug, Clone, Default)]
pub struct InputOptions {
    /// Input format [default: by extension: .wav WAV, .tdms TDMS, .mf4/.mdf MDF 4,
    /// .uff/.unv UFF 58, .mat MATLAB; .f32, .f64, .raw and .bin need --format; anything
    /// else (and -) is CSV].
    #[arg(long, help_heading = "Input format", value_enum, value_name = "FORMAT")]
    pub format: Option<FormatArg>,

    /// Interleaved channels of a raw f32/f64 file (required for raw; checked for WAV).
    #[arg(long, help_heading = "Input format", value_name = "N")]
    pub channels: Option<usize>,

    /// Channel names, comma-separated, for WAV and raw [default: ch1,ch2,...]; for other
    /// formats they replace the file's names. With channels chosen (--columns, --inputs,
    /// --output), as many names as chosen name those, in order.
    #[arg(
        long,
        help_heading = "Input format",
        value_delimiter = ',',
        value_name = "A,B,..."
    )]
    pub names: Option<Vec<String>>,

    /// Rename chosen channels, OLD=NEW,... (after the choice: --columns, --inputs and
    /// --output use the file's names).
    #[arg(
        long,
        help_heading = "Input format",
        value_delimiter = ',',
        value_name = "OLD=NEW,..."
    )]
    pub rename: Vec<String>,

    /// CSV field delimiter: ',', ';', '|', ':' or tab (also '\t') [default: a comma, or ';'
    /// or tab if the header line has one of them and no comma].
    #[arg(long, help_heading = "Input format", value_name = "D", value_parser = miso_records::parse_delimiter)]
    pub delimiter: Option<u8>,

    /// CSV lines skipped before the header (a title, metadata, a units line).
    #[arg(long, help_heading = "Input format", value_name = "N")]
    pub skip_rows: Option<usize>,

    /// CSV header lines: the first names the columns, the others (units) are skipped
    /// [default: 1].
    #[arg(long, help_heading = "Input format", value_name = "N")]
    pub header_rows: Option<usize>,

    /// Skip CSV lines that start with this character (e.g. '#').
    #[arg(long, help_heading = "Input format", value_name = "CHAR", value_parser = miso_records::parse_comment)]
    pub comment: Option<u8>,

    /// CSV decimal mark: '.' or ',' [default: ',' when the delimiter is ';' or tab and the
    /// first data line has commas and no points; else '.'].
    #[arg(long, help_heading = "Input format", value_name = "MARK", value_parser = miso_records::parse_decimal)]
    pub decimal: Option<u8>,

    /// Bring every channel used to this rate (Hz) with a band-limited resampler, for files
    /// whose channels are sampled at different rates (MDF 4 channel groups, TDMS).
    #[arg(long, help_heading = "Input format", value_name = "HZ")]
    pub resample: Option<f64>,

    /// Channels whose first samples were taken at different times (MDF 4 channel groups,
    /// TDMS wf_start_time / wf_start_offset) by more than a tenth of a sample: align them
    /// onto the first channel's time grid by band-limited interpolation (dropping about 160
    /// samples at each end), or refuse them.
    #[arg(
        long,
        help_heading = "Input format",
        value_enum,
        value_name = "HOW",
        default_value = "align"
    )]
    pub start_times: StartTimesArg,

    /// A derived channel NAME=EXPR, evaluated while streaming (repeatable): channel names,
    /// numbers, + - * /, ^ with integer exponents, abs, sign, sqrt, diff (forward
    /// difference × fs), gradient (central, as numpy.gradient), integral (trapezoidal from
    /// 0), lag(x, k). A derived channel is usable as input or output.
    #[arg(
        long = "derive",
        help_heading = "Derived channels",
        value_name = "NAME=EXPR"
    )]
    pub derive: Vec<String>,

    /// Nonlinear functions of channels as extra channels: X:square (X_square = X²), X:cube
    /// (X_cube = X³), X:abs-square (X_abs_square = X·|X|), comma-separated.
    #[arg(long, help_heading = "Derived channels", value_name = "X:KIND,...")]
    pub nonlinear: Option<String>,

    /// Analyse a file that ends inside a block (an interrupted recording) up to its last
    /// complete sample, with a warning, instead of refusing it.
    #[arg(long, help_heading = "Input format")]
    pub allow_truncated: bool,
}

impl InputOptions {
    /// The reader library's options for these flags and `--fs`.
    pub fn open_options(&self, fs: Option<f64>) -> OpenOptions {
        OpenOptions {
            format: self.format.map(Format::from),
            channels: self.channels,
            names: self.names.clone(),
            delimiter: self.delimiter,
            skip_rows: self.skip_rows,
            header_rows: self.header_rows,
            comment: self.comment,
            decimal: self.decimal,
            read: ReadOptions {
                fs,
                allow_truncated: self.allow_truncated,
                allow_non_finite: false,
            },
            resample: self.resample,
            start_times: self.start_times.into(),
            // The binary installs the SIGBUS handler that a mapping asks for (`main`).
            memory_map: true,
        }
    }
}

impl InputOptions {
    /// `--rename` as `(old, new)` pairs.
    pub fn renames(&self) -> Result<Vec<(String, String)>> {
        self.rename
            .iter()
            .map(|pair| match pair.split_once('=') {
                Some((old, new)) if !old.trim().is_empty() && !new.trim().is_empty() => {
                    Ok((old.trim().to_string(), new.trim().to_string()))
                }
                _ => anyhow::bail!("--rename '{pair}': expected OLD=NEW"),
            })
            .collect()
    }

    /// Every derived channel as `NAME=EXPR`: `--nonlinear` shorthands first, then `--derive`
    /// in the order given.
    pub fn definitions(&self) -> Result<Vec<String>> {
        let mut definitions = Vec::new();
        if let Some(spec) = &self.nonlinear {
            let terms = miso_records::derive::nonlinear_terms(spec)
                .map_err(|err| anyhow::anyhow!("--nonlinear {err}"))?;
            definitions.extend(
                terms
                    .iter()
                    .map(|(name, expression)| miso_records::derive::definition(name, expression)),
            );
        }
        definitions.extend(self.derive.iter().cloned());
        Ok(definitions)
    }
}

/// Open `path` (or stdin for `-`) as the flags say, with the derived channels computed while
/// it streams: the analysis request's own record, for the subcommands that read a recording
/// themselves (`frf`, `rpm-map`, `orders`). `fs` is `--fs`.
pub fn open(path: &Path, options: &InputOptions, fs: Option<f64>) -> Result<Box<dyn RecordSource>> {
    let request = request(path, options, fs)?;
    request
        .open_record(request.names.as_ref())
        .map_err(crate::render::errors::request_error)
}

/// The request that [`open`] opens: the path, the format options, the derived channels, the
/// rate and the names.
pub fn request(path: &Path, options: &InputOptions, fs: Option<f64>) -> Result<AnalysisRequest> {
    let mut open = options.open_options(fs);
    let names = open.names.take();
    Ok(AnalysisRequest {
        open,
        derive: options.definitions()?,
        welch: WelchRequest {
            fs,
            ..WelchRequest::default()
        },
        names,
        ..AnalysisRequest::new(Data::Path(path.to_path_buf()))
    })
}

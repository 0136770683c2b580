//! Failures in the command line's words: the libraries' errors carry the facts and name
//! options by their field names ([`miso_records::ReadOption`]); here they become flags
//! (`give --fs HZ`, `--names gives 3 names…`), and an error chain becomes the one line after
//! `spectral: error:`.

use miso_records::derive::DeriveError;
use miso_records::{ErrorKind, OptionWords, ReadError, ReadOption};
use std::fmt;

/// The reading options as flags: `--skip-rows`, `--fs HZ`.
pub struct Flags;

impl OptionWords for Flags {
    fn option(&self, option: ReadOption) -> String {
        format!("--{}", option.name().replace('_', "-"))
    }
    fn with_value(&self, option: ReadOption, value: &dyn fmt::Display) -> String {
        format!("{} {value}", self.option(option))
    }
    fn placeholder(&self, option: ReadOption) -> Option<&'static str> {
        match option {
            ReadOption::Fs | ReadOption::Resample => Some("HZ"),
            ReadOption::Channels => Some("N"),
            ReadOption::Format => Some("f32|f64"),
            _ => None,
        }
    }
    fn verb(&self) -> &'static str {
        "give"
    }
}

/// A reader's error as the command line prints it.
pub fn read_error(error: &ReadError) -> String {
    error.message(&Flags)
}

/// A definition's error as the command line prints it.
pub fn derive_error(error: &DeriveError) -> String {
    error.message(&Flags)
}

/// The pipeline's error as the command line prints it.
pub fn pipeline_error(error: &miso_pipeline::PipelineError) -> String {
    use miso_pipeline::PipelineError as P;
    match error {
        P::Read(read) => read_error(read),
        P::InvalidRate(rate) => format!("--fs must be a positive number of Hz, got {rate}"),
        P::RateDisagrees {
            file,
            given,
            measured,
            what,
        } => format!("{file}: --fs {given} Hz disagrees with {what} ({measured} Hz)"),
        P::ListedTwice { file, name } => {
            format!("{file}: column '{name}' is listed twice in --columns")
        }
        P::Chosen {
            file,
            default,
            lengths,
            error,
        } => miso_pipeline::chosen_message(
            file,
            default.as_deref(),
            lengths,
            &pipeline_error(error),
            "no --inputs given",
        ),
        other => other.to_string(),
    }
}

/// One error of a chain in the command line's words.
fn cause(error: &(dyn std::error::Error + 'static)) -> String {
    if let Some(read) = error.downcast_ref::<ReadError>() {
        read_error(read)
    } else if let Some(pipeline) = error.downcast_ref::<miso_pipeline::PipelineError>() {
        pipeline_error(pipeline)
    } else if let Some(derive) = error.downcast_ref::<DeriveError>() {
        derive_error(derive)
    } else {
        error.to_string()
    }
}

/// The one line of a failure: the context chain joined with `: ` (as anyhow's alternate form
/// joins it), each library error in the command line's words, newlines folded, and the hint
/// for an interrupted recording.
pub fn message(error: &anyhow::Error) -> String {
    let mut message = error.chain().map(cause).collect::<Vec<_>>().join(": ");
    message = message.replace('\n', " ");
    let kinds: Vec<&ErrorKind> = error
        .chain()
        .filter_map(|e| e.downcast_ref::<ReadError>())
        .map(|read| &read.kind)
        .collect();
    if kinds
        .iter()
        .any(|k| matches!(k, ErrorKind::Truncated { .. }))
    {
        message.push_str(" (--allow-truncated analyses them)");
    }
    if kinds
        .iter()
        .any(|k| matches!(k, ErrorKind::AmbiguousDecimal))
    {
        message.push_str(" (--decimal , or --decimal . decides)");
    }
    message
}

/// The request's error in the command line's words.
pub fn request_error(error: miso_pipeline::request::RequestError) -> anyhow::Error {
    use miso_pipeline::request::RequestError;
    match error {
        RequestError::Pipeline(error) => crate::pipeline_error(error),
        RequestError::Derive { source_name, error } => anyhow::anyhow!(
            "{source_name}: --derive {}",
            crate::render::errors::derive_error(&error)
        ),
        RequestError::DerivedFromState { file } => anyhow::anyhow!(
            "{file}: a state holds finished Welch sums: derived channels must be given to spectral accumulate"
        ),
        RequestError::StateSettings { file, differs } => {
            let differs: Vec<String> = differs
                .iter()
                .map(|d| format!("--{} {} (the state's is {})", d.setting, d.given, d.state))
                .collect();
            anyhow::anyhow!(
                "{file}: the state's Welch sums were made with other settings: {}; leave these options out",
                differs.join(", ")
            )
        }
        RequestError::Level(error) => anyhow::Error::new(error).context("--level"),
        RequestError::NamesCount {
            file,
            given,
            chosen,
        } => anyhow::anyhow!(
            "{file}: --names gives {given} names for {chosen} chosen channels: give one name per chosen channel, or per channel of the file"
        ),
        RequestError::NamedTwice { file, name } => anyhow::anyhow!(
            "{file}: two chosen channels are named '{name}' (see --names, --rename)"
        ),
        other => other.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn options_become_flags_and_the_chain_is_joined() {
        let raw = ReadError::file(
            Path::new("x.bin"),
            ErrorKind::RawExtension { ext: "bin".into() },
        );
        assert_eq!(
            read_error(&raw),
            "x.bin: a .bin file is raw samples: give --format f32|f64, --channels N and --fs HZ"
        );
        let skipped = ReadError::file(
            Path::new("a.csv"),
            ErrorKind::EndsInSkippedRows {
                skipped: 2,
                skip_rows: 5,
            },
        );
        let chained = anyhow::Error::from(skipped).context("reading the inputs");
        assert_eq!(
            message(&chained),
            "reading the inputs: a.csv: the file ends after 2 of the lines skipped by --skip-rows 5, before any header row"
        );
    }
}

//! The command line's flags as one [`AnalysisRequest`] of the pipeline library, and the
//! request's errors in the command line's words (the flags that fix them).

use crate::flags::input::InputOptions;
use crate::flags::welch::{DetrendArg, ScalingArg, WelchOptions};
use anyhow::{Context, Result};
use miso_pipeline::request::{
    AnalysisRequest, Band, Choice, Data, Estimate, RequestError, WelchRequest,
};
use miso_spectral::{Detrend, Scaling, Window};
use std::path::Path;

/// The Welch flags as the request's settings: a flag left at its default is `None`, so that
/// a state file's own setting stands.
pub fn welch_request(welch: &WelchOptions) -> Result<WelchRequest> {
    let defaults = WelchOptions::defaults();
    let window: Window = welch.window.parse().context("--window")?;
    Ok(WelchRequest {
        fs: welch.fs,
        nperseg: Some(welch.nperseg).filter(|&n| n != defaults.nperseg),
        overlap: Some(welch.overlap),
        noverlap: welch.noverlap,
        nfft: welch.nfft,
        window: Some(window).filter(|_| welch.window != defaults.window),
        symmetric_window: welch.symmetric_window,
        detrend: Some(match welch.detrend {
            DetrendArg::None => Detrend::None,
            DetrendArg::Constant => Detrend::Constant,
            DetrendArg::Linear => Detrend::Linear,
        }),
        scaling: Some(match welch.scaling {
            ScalingArg::Density => Scaling::Density,
            ScalingArg::Spectrum => Scaling::Spectrum,
        }),
    })
}

/// The request of a subcommand that reads `path` with `input` and `welch`, choosing `choice`.
pub fn request(
    path: &Path,
    input: &InputOptions,
    welch: &WelchOptions,
    choice: Choice,
) -> Result<AnalysisRequest> {
    let mut open = input.open_options(welch.fs);
    open.names = None;
    Ok(AnalysisRequest {
        data: Data::Path(path.to_path_buf()),
        open,
        derive: input.definitions()?,
        choice,
        welch: welch_request(welch)?,
        names: input.names.clone(),
        rename: input.renames()?,
    })
}

/// The request's estimate, every `--rename` OLD naming a chosen channel.
pub fn estimate(request: &AnalysisRequest) -> Result<Estimate> {
    let estimate = request.estimate().map_err(request_error)?;
    check_renamed(request, &estimate.renamed, &estimate.record.source)?;
    Ok(estimate)
}

/// Refuse a `--rename` whose OLD is not among `renamed` (the old names that matched).
pub fn check_renamed(
    request: &AnalysisRequest,
    renamed: &[String],
    source: &impl std::fmt::Display,
) -> Result<()> {
    if let Some((old, _)) = request
        .rename
        .iter()
        .find(|(old, _)| !renamed.contains(old))
    {
        anyhow::bail!("{source}: --rename {old}=...: '{old}' is not a chosen channel");
    }
    Ok(())
}

/// `--band LO:HI`, checked.
pub fn band(text: Option<&str>) -> Result<Band> {
    Band::parse(text).map_err(|error| anyhow::anyhow!("--band {error}"))
}

/// The band's edges at rate `fs`.
pub fn band_range(band: &Band, fs: f64) -> Result<(f64, f64)> {
    band.range(fs)
        .map_err(|error| anyhow::anyhow!("--band {error}"))
}

/// The request's error in the command line's words.
pub fn request_error(error: RequestError) -> anyhow::Error {
    match error {
        RequestError::Pipeline(error) => crate::pipeline_error(error),
        RequestError::Derive { source_name, error } => {
            anyhow::anyhow!("{source_name}: --derive {error}")
        }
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

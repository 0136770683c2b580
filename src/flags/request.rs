//! The command line's flags as one [`AnalysisRequest`] of the pipeline library, and the
//! request's errors in the command line's words (the flags that fix them).

use crate::flags::input::InputOptions;
use crate::flags::welch::WelchOptions;
use crate::render::errors::request_error;
use anyhow::Result;
use miso_pipeline::request::{AnalysisRequest, Band, Choice, Data, Estimate};
use std::path::Path;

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
        welch: welch.request()?,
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

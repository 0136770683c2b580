//! Plots (issue 4; being written).

use crate::coherence::Analysis;
use anyhow::Result;
use std::path::Path;

/// Ordinary, partial and multiple coherence against frequency, SVG (or PNG by extension).
pub fn coherence_plot(path: &Path, _analysis: &Analysis, _log_frequency: bool) -> Result<()> {
    anyhow::bail!("{}: plots are not implemented yet", path.display())
}

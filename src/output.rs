//! Output files that are either complete or absent.

use anyhow::{Context, Result};
use std::io::{BufWriter, Write};
use std::os::unix::fs::PermissionsExt;
use std::path::Path;

/// Write through `fill` to `path` (or stdout for `-`).
///
/// A file is written to a temporary file in the target directory and renamed to `path` only
/// when `fill` succeeded, so a failure never leaves a half-written output behind (an
/// existing `path` is then replaced).
pub fn write_atomically<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> Result<()>,
{
    if path == Path::new("-") {
        let stdout = std::io::stdout();
        let mut writer = BufWriter::with_capacity(1 << 16, stdout.lock());
        fill(&mut writer)?;
        writer.flush().context("cannot write to stdout")?;
        return Ok(());
    }
    check_output_path(path)?;
    let directory = output_directory(path);
    let temporary = tempfile::Builder::new()
        .prefix(".spectral-")
        .suffix(".tmp")
        .permissions(std::fs::Permissions::from_mode(0o666))
        .tempfile_in(directory)
        .with_context(|| format!("{}: cannot create output file", path.display()))?;
    {
        let mut writer = BufWriter::with_capacity(1 << 16, temporary.as_file());
        fill(&mut writer)?;
        writer
            .flush()
            .with_context(|| format!("{}: cannot write output file", path.display()))?;
    }
    // An existing output is removed just before the rename rather than renamed over: ext4
    // (auto_da_alloc) starts writing a file back to disk at once when it replaces another by
    // rename, which costs several milliseconds for a few MB. The output is still complete or
    // absent at every moment. If the removal fails, the rename reports the problem.
    if path.is_file() {
        let _ = std::fs::remove_file(path);
    }
    temporary.persist(path).map_err(|err| {
        anyhow::anyhow!(
            "{}: cannot write output file: {}",
            path.display(),
            err.error
        )
    })?;
    Ok(())
}

/// The directory an output file goes into.
fn output_directory(path: &Path) -> &Path {
    match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    }
}

/// Refuse an output path whose directory does not exist, or that is a directory itself,
/// before any work is done (`-` is stdout and always fine).
pub fn check_output_path(path: &Path) -> Result<()> {
    if path == Path::new("-") {
        return Ok(());
    }
    let directory = output_directory(path);
    if directory.exists() && !directory.is_dir() {
        anyhow::bail!(
            "{}: cannot write output: {} is not a directory",
            path.display(),
            directory.display()
        );
    }
    if !directory.is_dir() {
        anyhow::bail!(
            "{}: cannot write output: directory {} does not exist",
            path.display(),
            directory.display()
        );
    }
    if path.is_dir() {
        anyhow::bail!("{}: cannot write output: it is a directory", path.display());
    }
    Ok(())
}

/// `value` in the shortest form that parses back to the same `f64` (zmij, formatted in
/// `buffer`): `0.1`, `123.0`, `1e-7`, `1.5e+21`.
///
/// Non-finite values are written as `NaN`, `inf` and `-inf`, which pandas and numpy read.
pub fn float_text(buffer: &mut zmij::Buffer, value: f64) -> &str {
    if value.is_finite() {
        buffer.format_finite(value)
    } else if value.is_nan() {
        "NaN"
    } else if value > 0.0 {
        "inf"
    } else {
        "-inf"
    }
}

/// Append `value` to `line` as [`float_text`] writes it.
pub fn push_float(line: &mut String, value: f64) {
    line.push_str(float_text(&mut zmij::Buffer::new(), value));
}

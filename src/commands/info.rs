//! `spectral info`: what a recording holds, channel by channel, and the file's metadata.

use crate::flags::input::InputOptions;
use crate::render::output::write_atomically;
use anyhow::Result;
use clap::Args;
use miso_records::FileInfo;
use std::io::Write;
use std::path::PathBuf;

/// Options of `spectral info`.
#[derive(Args, Debug)]
pub struct InfoArgs {
    /// The recording: CSV, WAV, raw, TDMS, MDF 4, UFF 58 or MATLAB file (- for CSV on stdin).
    pub file: PathBuf,

    /// Sampling rate in Hz where the file states none (raw and MATLAB files).
    #[arg(long, value_name = "HZ")]
    pub fs: Option<f64>,

    /// Write JSON instead of the table.
    #[arg(long)]
    pub json: bool,

    /// Input format options.
    #[command(flatten)]
    pub input: InputOptions,
}

/// Run `spectral info`.
pub fn run(args: InfoArgs) -> Result<()> {
    if let Some(fs) = args.fs {
        if !(fs.is_finite() && fs > 0.0) {
            anyhow::bail!("--fs must be a positive number of Hz, got {fs}");
        }
    }
    let info = miso_records::describe(&args.file, &args.input.open_options(args.fs))?;
    let stdout = std::path::Path::new("-");
    if args.json {
        write_atomically(stdout, |out| Ok(write_json(&info, out)?))
    } else {
        write_atomically(stdout, |out| Ok(write_table(&info, out)?))
    }
}

/// A rate, a count, or "-" where unknown.
fn or_dash<T: ToString>(value: Option<T>) -> String {
    value.map_or_else(|| "-".to_string(), |v| v.to_string())
}

/// The table: one row per channel, then the metadata.
fn write_table(info: &FileInfo, out: &mut dyn Write) -> std::io::Result<()> {
    writeln!(
        out,
        "{}: {}, {} channels",
        miso_records::error::file_label(&info.path),
        info.format,
        info.channels.len()
    )?;
    let header = ["group", "name", "unit", "rate_hz", "samples", "type"];
    let rows: Vec<[String; 6]> = info
        .channels
        .iter()
        .map(|c| {
            [
                if c.group.is_empty() {
                    "-".into()
                } else {
                    c.group.clone()
                },
                c.name.clone(),
                if c.unit.is_empty() {
                    "-".into()
                } else {
                    c.unit.clone()
                },
                or_dash(c.sample_rate_hz),
                or_dash(c.samples),
                c.data_type.clone(),
            ]
        })
        .collect();
    let mut widths = header.map(str::len);
    for row in &rows {
        for (width, cell) in widths.iter_mut().zip(row) {
            *width = (*width).max(cell.chars().count());
        }
    }
    let line = |out: &mut dyn Write, cells: &[&str]| -> std::io::Result<()> {
        let padded: Vec<String> = cells
            .iter()
            .zip(widths)
            .map(|(cell, width)| format!("{cell:<width$}"))
            .collect();
        writeln!(out, "  {}", padded.join("  ").trim_end())
    };
    line(out, &header)?;
    for row in &rows {
        let cells: Vec<&str> = row.iter().map(String::as_str).collect();
        line(out, &cells)?;
    }
    if !info.metadata.is_empty() {
        writeln!(out, "metadata:")?;
        for (key, value) in &info.metadata {
            writeln!(out, "  {key}: {}", value.replace('\n', " "))?;
        }
    }
    Ok(())
}

/// The same as JSON: `file`, `format`, `channels` (objects), `metadata` (pairs in order).
fn write_json(info: &FileInfo, out: &mut dyn Write) -> std::io::Result<()> {
    let channels: Vec<serde_json::Value> = info
        .channels
        .iter()
        .map(|c| {
            serde_json::json!({
                "group": c.group,
                "name": c.name,
                "unit": c.unit,
                "sample_rate_hz": c.sample_rate_hz,
                "samples": c.samples,
                "data_type": c.data_type,
            })
        })
        .collect();
    let metadata: Vec<serde_json::Value> = info
        .metadata
        .iter()
        .map(|(k, v)| serde_json::json!([k, v]))
        .collect();
    let value = serde_json::json!({
        "file": miso_records::error::file_label(&info.path),
        "format": info.format,
        "channels": channels,
        "metadata": metadata,
    });
    serde_json::to_writer_pretty(&mut *out, &value)?;
    writeln!(out)
}

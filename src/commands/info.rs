//! `spectral info`: what a recording holds, channel by channel, and the file's metadata.

use crate::flags::input::InputOptions;
use crate::render::output::write_atomically;
use anyhow::Result;
use clap::Args;
use miso_records::uff::{read_functions, FunctionDataset, Values};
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
    let options = args.input.open_options(args.fs);
    // A universal file's FRFs, coherences and spectra are listed besides its channels.
    let functions = if options.format_of(&args.file)? == miso_records::Format::Uff {
        read_functions(&args.file)?
    } else {
        Vec::new()
    };
    let info = match miso_records::describe(&args.file, &options) {
        Ok(info) => info,
        Err(error)
            if !functions.is_empty()
                && matches!(error.kind, miso_records::ErrorKind::Unsupported(_)) =>
        {
            FileInfo {
                path: args.file.clone(),
                format: "UFF 58".into(),
                channels: Vec::new(),
                metadata: Vec::new(),
            }
        }
        Err(error) => return Err(error.into()),
    };
    let stdout = std::path::Path::new("-");
    if args.json {
        write_atomically(stdout, |out| Ok(write_json(&info, &functions, out)?))
    } else {
        write_atomically(stdout, |out| {
            write_table(&info, out)?;
            Ok(write_functions(&functions, out)?)
        })
    }
}

/// `node:direction`.
fn dof(node: i64, direction: i64) -> String {
    format!("{node}:{direction}")
}

/// The table of a universal file's datasets 58 that are no time responses.
fn write_functions(functions: &[FunctionDataset], out: &mut dyn Write) -> std::io::Result<()> {
    if functions.is_empty() {
        return Ok(());
    }
    writeln!(
        out,
        "functions (dataset 58, not time responses): {}",
        functions.len()
    )?;
    let header = [
        "name",
        "type",
        "response",
        "reference",
        "values",
        "ordinate",
        "start_hz",
        "step_hz",
        "unit",
    ];
    let rows: Vec<[String; 9]> = functions
        .iter()
        .map(|f| {
            let unit = match (f.numerator_unit.as_str(), f.denominator_unit.as_str()) {
                ("", "") => "-".to_string(),
                (n, "") => n.to_string(),
                (n, d) => format!("{}/{d}", if n.is_empty() { "1" } else { n }),
            };
            [
                f.id_lines[0].clone(),
                format!("{} {}", f.function_type, f.function_name()),
                dof(f.response_node, f.response_direction),
                dof(f.reference_node, f.reference_direction),
                f.values.len().to_string(),
                match f.values {
                    Values::Real(_) => "real".into(),
                    Values::Complex(_) => "complex".into(),
                },
                f.abscissa_min.to_string(),
                f.abscissa_increment.to_string(),
                unit,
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
    Ok(())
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
        miso_records::file_label(&info.path),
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
fn write_json(
    info: &FileInfo,
    functions: &[FunctionDataset],
    out: &mut dyn Write,
) -> std::io::Result<()> {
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
    let mut value = serde_json::json!({
        "file": miso_records::file_label(&info.path),
        "format": info.format,
        "channels": channels,
        "metadata": metadata,
    });
    if !functions.is_empty() {
        let functions: Vec<serde_json::Value> = functions
            .iter()
            .map(|f| {
                serde_json::json!({
                    "name": f.id_lines[0],
                    "id_lines": f.id_lines,
                    "function_type": f.function_type,
                    "function": f.function_name(),
                    "response_node": f.response_node,
                    "response_direction": f.response_direction,
                    "reference_node": f.reference_node,
                    "reference_direction": f.reference_direction,
                    "values": f.values.len(),
                    "complex": matches!(f.values, Values::Complex(_)),
                    "abscissa_min_hz": f.abscissa_min,
                    "abscissa_increment_hz": f.abscissa_increment,
                    "numerator_unit": f.numerator_unit,
                    "denominator_unit": f.denominator_unit,
                })
            })
            .collect();
        value["functions"] = serde_json::Value::Array(functions);
    }
    serde_json::to_writer_pretty(&mut *out, &value)?;
    writeln!(out)
}

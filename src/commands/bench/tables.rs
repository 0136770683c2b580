//! The report of `spectral bench` as a table, JSON or CSV.

use super::*;

/// `value` with three significant digits or so, for the table.
pub(super) fn short(value: f64) -> String {
    let magnitude = value.abs();
    if !value.is_finite() {
        format!("{value}")
    } else if magnitude >= 100.0 {
        format!("{value:.0}")
    } else if magnitude >= 10.0 {
        format!("{value:.1}")
    } else if magnitude >= 1.0 {
        format!("{value:.2}")
    } else {
        format!("{value:.3}")
    }
}

pub(super) fn write_table(report: &Report, out: &mut dyn Write) -> Result<()> {
    writeln!(out, "spectral bench {}", report.version)?;
    writeln!(out, "cpu:      {}", report.cpu)?;
    writeln!(
        out,
        "simd:     {} (the cross-spectral products and the conditioning)",
        report.simd
    )?;
    writeln!(
        out,
        "threads:  {} (segment, welch, products, conditioning; fft on one)",
        report.threads
    )?;
    if let Some(load) = report.load {
        writeln!(
            out,
            "load:     {load:.2} on {} CPUs (1-minute average at the end: other work slows the runs)",
            report.cpus
        )?;
    }
    writeln!(
        out,
        "runs:     1 warm-up, then at least {} and {} s per measure (twice that for the Welch three); median, quartiles, min, max",
        report.timing.repeats,
        report.timing.budget.as_secs_f64()
    )?;
    writeln!(out)?;
    let header = [
        "measure", "size", "channels", "threads", "median", "q1", "q3", "min", "max", "unit",
        "runs",
    ];
    let rows: Vec<Vec<String>> = report
        .measures
        .iter()
        .map(|m| {
            vec![
                m.name.to_string(),
                m.size.to_string(),
                m.channels.to_string(),
                m.threads.to_string(),
                short(m.median),
                short(m.q1),
                short(m.q3),
                short(m.min),
                short(m.max),
                m.unit.to_string(),
                m.runs.to_string(),
            ]
        })
        .collect();
    let mut widths: Vec<usize> = header.iter().map(|h| h.len()).collect();
    for row in &rows {
        for (width, cell) in widths.iter_mut().zip(row) {
            *width = (*width).max(cell.len());
        }
    }
    let unit_column = header.len() - 2;
    let line = |cells: &[&str]| -> String {
        let mut text = String::new();
        for (column, (cell, &width)) in cells.iter().zip(&widths).enumerate() {
            if column > 0 {
                text.push_str("  ");
            }
            // Names and units to the left, numbers to the right.
            if column == 0 || column == unit_column {
                text.push_str(&format!("{cell:<width$}"));
            } else {
                text.push_str(&format!("{cell:>width$}"));
            }
        }
        text.trim_end().to_string()
    };
    writeln!(out, "{}", line(&header))?;
    for row in &rows {
        let cells: Vec<&str> = row.iter().map(String::as_str).collect();
        writeln!(out, "{}", line(&cells))?;
    }
    if report.channels < 2 {
        writeln!(out)?;
        writeln!(out, "conditioning: needs --channels 2 or more")?;
    }
    Ok(())
}

pub(super) fn write_json(report: &Report, out: &mut dyn Write) -> Result<()> {
    use serde_json::json;
    let measures: Vec<serde_json::Value> = report
        .measures
        .iter()
        .map(|m| {
            json!({
                "measure": m.name,
                "size": m.size,
                "channels": m.channels,
                "threads": m.threads,
                "unit": m.unit,
                "median": m.median,
                "q1": m.q1,
                "q3": m.q3,
                "min": m.min,
                "max": m.max,
                "runs": m.runs,
                "batch": m.batch,
            })
        })
        .collect();
    let document = json!({
        "version": report.version,
        "cpu": report.cpu,
        "simd": report.simd,
        "threads": report.threads,
        "cpus": report.cpus,
        "load_average": report.load,
        "channels": report.channels,
        "sizes": report.sizes,
        "repeats": report.timing.repeats,
        "budget_s": report.timing.budget.as_secs_f64(),
        "measures": measures,
    });
    serde_json::to_writer_pretty(&mut *out, &document).context("cannot write JSON")?;
    writeln!(out)?;
    Ok(())
}

pub(super) fn write_csv(report: &Report, out: &mut dyn Write) -> Result<()> {
    let mut writer = csv::Writer::from_writer(out);
    writer.write_record([
        "measure", "size", "channels", "threads", "unit", "median", "q1", "q3", "min", "max",
        "runs", "batch", "cpu", "simd", "version",
    ])?;
    let number = |value: f64| {
        let mut text = String::new();
        push_float(&mut text, value);
        text
    };
    for m in &report.measures {
        writer.write_record([
            m.name,
            &m.size.to_string(),
            &m.channels.to_string(),
            &m.threads.to_string(),
            m.unit,
            &number(m.median),
            &number(m.q1),
            &number(m.q3),
            &number(m.min),
            &number(m.max),
            &m.runs.to_string(),
            &m.batch.to_string(),
            &report.cpu,
            report.simd,
            report.version,
        ])?;
    }
    writer.flush()?;
    Ok(())
}

//! What `spectral frf` and `miso.frf` give of an [`FrfRecord`], written once: the table's
//! columns (the CSV's, and the Python result's) and the Universal File datasets 58.

use crate::FrfRecord;
use miso_records::uff::{write_function, Dof, Function, Ordinates};
use miso_spectral::table::Column;
use std::borrow::Cow;
use std::io::{self, Write};

/// The parts of each FRF's columns, `<Y>/<X>_<part>`, in order.
pub const PARTS: [&str; 8] = [
    "re",
    "im",
    "magnitude",
    "phase_rad",
    "magnitude_random_error",
    "phase_sd_rad",
    "magnitude_lower",
    "magnitude_upper",
];

/// The column names of the table, after `frequency_hz`: for each output `Y` and input `X`
/// the [`PARTS`] of `Y/X`, then `coherence_<Y>` for each output.
pub fn column_names(input_names: &[String], output_names: &[String]) -> Vec<String> {
    let mut names = Vec::new();
    for y in output_names {
        for x in input_names {
            names.extend(PARTS.iter().map(|part| format!("{y}/{x}_{part}")));
        }
    }
    names.extend(output_names.iter().map(|y| format!("coherence_{y}")));
    names
}

/// The table by columns: `frequency_hz`, then [`column_names`]' columns in their order, one
/// value per bin; the columns the estimate holds are borrowed, the FRFs' parts computed.
pub fn columns<'a>(estimate: &'a FrfRecord) -> Vec<Column<'a>> {
    let frf = &estimate.frf;
    let mut columns: Vec<Column<'a>> = vec![(
        "frequency_hz".to_string(),
        Cow::Borrowed(frf.frequencies.as_slice()),
    )];
    let mut names = column_names(&estimate.input_names, &estimate.output_names).into_iter();
    let mut push = |values: Cow<'a, [f64]>| {
        let name = names.next().expect("a name for every column");
        columns.push((name, values));
    };
    for j in 0..frf.outputs() {
        for i in 0..frf.inputs() {
            let h = &frf.h[j][i];
            push(h.iter().map(|h| h.re).collect());
            push(h.iter().map(|h| h.im).collect());
            push(h.iter().map(|h| h.norm()).collect());
            push(h.iter().map(|h| h.arg()).collect());
            push(Cow::Borrowed(&frf.magnitude_random_error[j][i]));
            push(Cow::Borrowed(&frf.phase_sd_rad[j][i]));
            push(Cow::Borrowed(&frf.magnitude_lower[j][i]));
            push(Cow::Borrowed(&frf.magnitude_upper[j][i]));
        }
    }
    for coherence in &frf.coherence {
        push(Cow::Borrowed(coherence));
    }
    columns
}

/// How the UFF is written.
pub struct UffOptions {
    /// 58b instead of 58.
    pub binary: bool,
    /// A coherence dataset per output.
    pub with_coherence: bool,
    /// Node and direction by channel name.
    pub nodes: Vec<(String, Dof)>,
    /// Unit by channel name.
    pub units: Vec<(String, String)>,
}

/// One dataset 58 per (output, input), function type 4, then (with coherence) one of type
/// 6 per output.
pub fn write_uff(
    estimate: &FrfRecord,
    options: &UffOptions,
    out: &mut dyn Write,
) -> io::Result<()> {
    let frf = &estimate.frf;
    let names: Vec<&String> = estimate
        .input_names
        .iter()
        .chain(&estimate.output_names)
        .collect();
    let dof = |name: &str| {
        options
            .nodes
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, dof)| *dof)
            .unwrap_or_else(|| Dof {
                node: names.iter().position(|n| *n == name).unwrap_or(0) as i64 + 1,
                direction: 0,
            })
    };
    let unit = |name: &str| {
        options
            .units
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, u)| u.clone())
            .unwrap_or_default()
    };
    let df = frf.frequencies.get(1).copied().unwrap_or(0.0) - frf.frequencies[0];
    let estimator = frf.estimator.name().to_uppercase();
    let details = format!(
        "{estimator}  n_s {}  n_d {:.2}",
        frf.segments, frf.equivalent_averages
    );
    let source = estimate.record.source.to_string();
    let mut id = 0;
    for (j, y) in estimate.output_names.iter().enumerate() {
        for (i, x) in estimate.input_names.iter().enumerate() {
            let values: Vec<[f64; 2]> = frf.h[j][i].iter().map(|h| [h.re, h.im]).collect();
            let (yu, xu) = (unit(y), unit(x));
            let ratio = match (yu.is_empty(), xu.is_empty()) {
                (false, false) => format!("{yu}/{xu}"),
                _ => String::new(),
            };
            id += 1;
            let function = Function {
                function_type: 4,
                id_lines: [
                    format!("{y}/{x}"),
                    format!("Response: {y}  Reference: {x}"),
                    details.clone(),
                    source.clone(),
                    ratio,
                ],
                response: dof(y),
                reference: dof(x),
                abscissa_min: frf.frequencies[0],
                abscissa_increment: df,
                ordinates: Ordinates::Complex(&values),
                numerator: (y.clone(), yu),
                denominator: (x.clone(), xu),
            };
            write_function(out, &function, id, options.binary)?;
        }
    }
    if options.with_coherence {
        for (j, y) in estimate.output_names.iter().enumerate() {
            id += 1;
            let kind = if frf.inputs() == 1 {
                "ordinary"
            } else {
                "multiple"
            };
            let reference = match estimate.input_names.as_slice() {
                [x] => dof(x),
                _ => Dof {
                    node: 0,
                    direction: 0,
                },
            };
            let function = Function {
                function_type: 6,
                id_lines: [
                    format!("coherence_{y}"),
                    format!(
                        "Response: {y}  Reference: {}  ({kind} coherence)",
                        estimate.input_names.join(" ")
                    ),
                    details.clone(),
                    source.clone(),
                    String::new(),
                ],
                response: dof(y),
                reference,
                abscissa_min: frf.frequencies[0],
                abscissa_increment: df,
                ordinates: Ordinates::Real(&frf.coherence[j]),
                numerator: ("Coherence".into(), String::new()),
                denominator: (String::new(), String::new()),
            };
            write_function(out, &function, id, options.binary)?;
        }
    }
    Ok(())
}

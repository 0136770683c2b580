//! Table 5 (heat amount and effective heat flux) and the Tables 6/7 summaries of the MISO
//! analyses, with their CSV files.

use super::channels::{CHANNELS, LETTERS, RESPONSES};
use super::paper;
use super::simulation::Run;
use crate::render::analysis::Analysis;
use crate::render::output::push_float;
use anyhow::{Context, Result};
use miso_sim::{MountKind, Params, Summary};
use miso_spectral::stats::{coherence_significance, Reliability};
use miso_spectral::Miso;
use std::fmt::Write as _;
use std::io::Write;
use std::sync::Arc;

/// One row of a Tables 6/7 style table.
pub(super) struct InputRow {
    pub(super) letter: &'static str,
    pub(super) name: &'static str,
    pub(super) ordinary: (f64, f64),
    pub(super) partial: (f64, f64),
    /// Frequency of the largest partial coherence, Hz.
    pub(super) partial_max_hz: f64,
    /// Bins of the band where the partial coherence is defined.
    pub(super) defined: usize,
    pub(super) bins: usize,
    /// Per-bin significance level of this partial coherence (at α).
    pub(super) level: f64,
    /// Level that the largest of `bins` estimates exceeds with probability α when the true
    /// coherence is zero everywhere (Šidák correction over the bins).
    pub(super) family_level: f64,
    pub(super) significant: usize,
}

/// One MISO analysis of a run, summarised.
pub(super) struct Case {
    pub(super) run: usize,
    /// Significance α of the tests.
    pub(super) alpha: f64,
    pub(super) output: usize,
    pub(super) n_d: f64,
    pub(super) rows: Vec<InputRow>,
    pub(super) multiple: (f64, f64),
    pub(super) multiple_median: f64,
    pub(super) warnings: Vec<String>,
    pub(super) file_stem: String,
}

/// The MISO analysis of every response of [`RESPONSES`] on the four inputs, for every run,
/// summarised; the analyses themselves in the same order, for their CSVs and figures.
pub(super) fn analyse_responses(runs: &[Run], level: f64) -> Result<(Vec<Case>, Vec<Analysis>)> {
    let mut cases = Vec::new();
    let mut analyses = Vec::new();
    for (r, run) in runs.iter().enumerate() {
        for &(output, _) in &RESPONSES {
            let miso = Miso::analyse(&run.matrix, &[0, 1, 2, 3], output)
                .with_context(|| format!("{} run", run.name))?;
            let analysis = Analysis {
                input_names: CHANNELS[..4].iter().map(|s| s.to_string()).collect(),
                output_name: CHANNELS[output].to_string(),
                matrix: Arc::clone(&run.matrix),
                miso,
                record_warnings: Vec::new(),
                input_channels: (0..4).collect(),
                auto_order: false,
                order_ranges: None,
                principal: None,
                derived: Vec::new(),
            };
            let case = summarise(r, output, run, &analysis, level)?;
            cases.push(case);
            analyses.push(analysis);
        }
    }
    Ok((cases, analyses))
}

/// Min and max over the finite values of `values` at bins `from..`, and how many are finite.
pub(super) fn finite_range(values: &[f64], from: usize) -> (f64, f64, usize) {
    let (mut lo, mut hi, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0);
    for &v in &values[from..] {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
            n += 1;
        }
    }
    if n == 0 {
        (f64::NAN, f64::NAN, 0)
    } else {
        (lo, hi, n)
    }
}

/// The Tables 6/7 numbers of one analysis. The band is every bin above 0 Hz.
pub(super) fn summarise(
    run: usize,
    output: usize,
    r: &Run,
    analysis: &Analysis,
    level: f64,
) -> Result<Case> {
    let miso = &analysis.miso;
    let reliability = Reliability::compute(miso, analysis.matrix.settings(), level)?;
    let alpha = 1.0 - level;
    let n_d = reliability.equivalent_averages;
    let bins = miso.frequencies.len() - 1;
    let band = miso.frequencies[1]..=f64::INFINITY;
    let mut rows = Vec::new();
    for (i, letter) in LETTERS.iter().enumerate() {
        let (o_lo, o_hi, _) = finite_range(&miso.ordinary[i], 1);
        let (p_lo, p_hi, defined) = finite_range(&miso.partial[i], 1);
        let (significant, _) = reliability.significant_bins(miso, i, band.clone());
        rows.push(InputRow {
            letter,
            name: CHANNELS[i],
            ordinary: (o_lo, o_hi),
            partial: (p_lo, p_hi),
            partial_max_hz: miso.partial[i]
                .iter()
                .position(|&v| v == p_hi)
                .map(|k| miso.frequencies[k])
                .unwrap_or(f64::NAN),
            defined,
            bins,
            level: coherence_significance(n_d, i, alpha),
            family_level: coherence_significance(
                n_d,
                i,
                1.0 - (1.0 - alpha).powf(1.0 / defined.max(1) as f64),
            ),
            significant,
        });
    }
    let (m_lo, m_hi, _) = finite_range(&miso.multiple, 1);
    let mut sorted: Vec<f64> = miso.multiple[1..]
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    sorted.sort_by(f64::total_cmp);
    let multiple_median = sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN);
    Ok(Case {
        run,
        alpha,
        output,
        n_d,
        rows,
        multiple: (m_lo, m_hi),
        multiple_median,
        warnings: crate::render::report::warning_lines(analysis),
        file_stem: format!("{}_{}", r.name, CHANNELS[output]),
    })
}

/// Whether an input's partial coherence is significant anywhere: its largest value must
/// exceed the level that the largest of the defined bins' estimates passes by chance with
/// probability α; with many bins about α of them exceed the per-bin level by chance.
pub(super) fn verdict(row: &InputRow, alpha: f64) -> &'static str {
    let expected = alpha * row.defined as f64;
    if row.defined == 0 {
        "undefined"
    } else if row.partial.1 > row.family_level {
        "yes"
    } else if (row.significant as f64) > expected + 3.0 * expected.sqrt() + 1.0 {
        "weak (more bins than chance)"
    } else {
        "no (chance level)"
    }
}

/// One row of Table 5: quantity, unit, the paper's value (if it gives one), ours.
pub(super) struct Table5Row {
    pub(super) quantity: String,
    pub(super) unit: &'static str,
    pub(super) paper: Option<f64>,
    pub(super) ours: f64,
}

pub(super) fn table5_rows(runs: &[Run], two_mounts: &Summary, params: &Params) -> Vec<Table5Row> {
    let (classic, hydraulic) = (&runs[0], &runs[1]);
    let energy = |run: &Run| run.energy_at_52_s.unwrap_or(f64::NAN);
    let mut rows = vec![
        Table5Row {
            quantity: "classic: heat amount A at 52 s".into(),
            unit: "J",
            paper: Some(paper::CLASSIC_ENERGY_J),
            ours: energy(classic),
        },
        Table5Row {
            quantity: "hydraulic: heat amount A at 52 s".into(),
            unit: "J",
            paper: Some(paper::HYDRAULIC_ENERGY_J),
            ours: energy(hydraulic),
        },
        Table5Row {
            quantity: "hydraulic / classic heat amount".into(),
            unit: "-",
            paper: Some(paper::HYDRAULIC_ENERGY_J / paper::CLASSIC_ENERGY_J),
            ours: energy(hydraulic) / energy(classic),
        },
        Table5Row {
            quantity: "classic: effective heat flux (std of P)".into(),
            unit: "W",
            paper: Some(paper::CLASSIC_EFFECTIVE_W),
            ours: classic.summary.std_heat_flux_w,
        },
        Table5Row {
            quantity: "hydraulic: effective heat flux (std of P)".into(),
            unit: "W",
            paper: Some(paper::HYDRAULIC_EFFECTIVE_W),
            ours: hydraulic.summary.std_heat_flux_w,
        },
        Table5Row {
            quantity: "hydraulic / classic effective heat flux".into(),
            unit: "-",
            paper: Some(paper::HYDRAULIC_EFFECTIVE_W / paper::CLASSIC_EFFECTIVE_W),
            ours: hydraulic.summary.std_heat_flux_w / classic.summary.std_heat_flux_w,
        },
    ];
    for run in runs {
        let s = &run.summary;
        rows.push(Table5Row {
            quantity: format!(
                "{}: heat amount A(T) at T = {:.2} s",
                run.name, s.duration_s
            ),
            unit: "J",
            paper: None,
            ours: s.heat_energy_j,
        });
        rows.push(Table5Row {
            quantity: format!("{}: mean heat flux A(T)/T", run.name),
            unit: "W",
            paper: None,
            ours: s.mean_heat_flux_w,
        });
        rows.push(Table5Row {
            quantity: format!("{}: analytic mean heat flux (docs/model.md)", run.name),
            unit: "W",
            paper: None,
            ours: analytic_mean_heat_flux(params, &run.mounts),
        });
        rows.push(Table5Row {
            quantity: format!("{}: RMS of P", run.name),
            unit: "W",
            paper: None,
            ours: s.rms_heat_flux_w,
        });
        rows.push(Table5Row {
            quantity: format!("{}: damping work alone", run.name),
            unit: "J",
            paper: None,
            ours: s.damping_energy_j,
        });
    }
    rows.push(Table5Row {
        quantity: "hydraulic on mounts 1, 2 only: A(T) / classic A(T)".into(),
        unit: "-",
        paper: None,
        ours: two_mounts.heat_energy_j / runs[0].summary.heat_energy_j,
    });
    rows.push(Table5Row {
        quantity: "hydraulic on mounts 1, 2 only: std of P / classic".into(),
        unit: "-",
        paper: None,
        ours: two_mounts.std_heat_flux_w / runs[0].summary.std_heat_flux_w,
    });
    rows
}

/// `4·Σ (k1·E[v²] + k2·E[|v|³])`-style estimate of the mean heat flux (docs/model.md): the body
/// cannot follow the 10 kHz frame input, so a mount's deformation rate is the frame's,
/// `v_i = −Z0' + b_i·φ0'`, each a difference of two uniform draws over one step
/// (a triangular variable), and the elastic work averages out.
pub(super) fn analytic_mean_heat_flux(params: &Params, mounts: &[MountKind; 4]) -> f64 {
    let dt = params.simulation.dt_s;
    let z = params.excitation.frame_z_amplitude_m / dt;
    let roll = params.excitation.frame_roll_amplitude_rad / dt;
    // Midpoint rule over the two triangular densities (1 − |t|) on [−1, 1].
    let n = 600;
    let h = 2.0 / n as f64;
    let nodes: Vec<(f64, f64)> = (0..n)
        .map(|k| {
            let t = -1.0 + (k as f64 + 0.5) * h;
            (t, (1.0 - t.abs()) * h)
        })
        .collect();
    let mut total = 0.0;
    for (i, kind) in mounts.iter().enumerate() {
        let damping = match kind {
            MountKind::Classic => params.damping.classic,
            MountKind::Hydraulic => params.damping.hydraulic,
        };
        let b = params.mounts.b_m[i];
        let (mut v2, mut v3) = (0.0, 0.0);
        for &(t1, w1) in &nodes {
            for &(t2, w2) in &nodes {
                let v = -z * t1 + b * roll * t2;
                let w = w1 * w2;
                v2 += w * v * v;
                v3 += w * (v * v * v).abs();
            }
        }
        total += damping.k1_n_s_per_m * v2 + damping.k2_n_s2_per_m2 * v3;
    }
    total
}

pub(super) fn csv_float(line: &mut String, value: Option<f64>) {
    if let Some(value) = value {
        push_float(line, value);
    }
}

pub(super) fn write_table5_csv(rows: &[Table5Row], w: &mut dyn Write) -> Result<()> {
    writeln!(w, "quantity,unit,paper,ours,ours_over_paper")?;
    for row in rows {
        let mut line = format!("\"{}\",{},", row.quantity, row.unit);
        csv_float(&mut line, row.paper);
        line.push(',');
        push_float(&mut line, row.ours);
        line.push(',');
        csv_float(&mut line, row.paper.map(|p| row.ours / p));
        writeln!(w, "{line}")?;
    }
    Ok(())
}

pub(super) fn paper_table(run: &Run, output: usize) -> Option<&'static [(f64, f64); 4]> {
    match (run.name, output) {
        ("classic", 4) => Some(&paper::TABLE6),
        ("hydraulic", 4) => Some(&paper::TABLE7),
        _ => None,
    }
}

pub(super) fn write_tables_csv(runs: &[Run], cases: &[Case], w: &mut dyn Write) -> Result<()> {
    writeln!(
        w,
        "mounts,output,input_letter,input,ordinary_min,ordinary_max,partial_min,partial_max,\
         defined_bins,bins,n_d,significance_level,family_level,significant_bins,\
         expected_significant_by_chance,paper_partial_min,paper_partial_max"
    )?;
    for case in cases {
        let run = &runs[case.run];
        let paper = paper_table(run, case.output);
        for (i, row) in case.rows.iter().enumerate() {
            let mut line = format!(
                "{},{},{},{},",
                run.name, CHANNELS[case.output], row.letter, row.name
            );
            for value in [row.ordinary.0, row.ordinary.1, row.partial.0, row.partial.1] {
                push_float(&mut line, value);
                line.push(',');
            }
            let _ = write!(line, "{},{},", row.defined, row.bins);
            for value in [case.n_d, row.level, row.family_level] {
                push_float(&mut line, value);
                line.push(',');
            }
            let _ = write!(line, "{},", row.significant);
            push_float(&mut line, row.defined as f64 * case.alpha);
            line.push(',');
            csv_float(&mut line, paper.map(|p| p[i].0));
            line.push(',');
            csv_float(&mut line, paper.map(|p| p[i].1));
            writeln!(w, "{line}")?;
        }
    }
    Ok(())
}

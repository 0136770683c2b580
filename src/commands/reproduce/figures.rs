//! The figures (Fig. 5, 6, 9 and the coherent output spectra) and the heat-flux envelope
//! they are drawn from.

use super::channels::{CHANNELS, NONLINEAR_CHANNELS, NONLINEAR_INPUTS};
use super::simulation::Run;
use super::sources::Sources;
use super::tables::Case;
use crate::render::analysis::Analysis;
use crate::render::output::push_float;
use crate::render::plot::{self, colour, CoherenceOptions, Panel, Series};
use anyhow::Result;
use std::io::Write;
use std::path::Path;

/// Fig. 9 of one analysis: ordinary, partial and multiple coherence on a log frequency axis,
/// with the per-bin significance level of the first input.
pub(super) fn coherence_figure(
    out: &Path,
    run: &Run,
    case: &Case,
    analysis: &Analysis,
    confidence: f64,
) -> Result<()> {
    let level = case.rows.first().map(|r| r.level).unwrap_or(f64::NAN);
    plot::coherence_plot_with(
        &out.join(format!("fig9_coherence_{}.svg", case.file_stem)),
        analysis,
        &CoherenceOptions {
            log_frequency: true,
            title: Some(format!("{} mounts, {}", run.name, CHANNELS[case.output])),
            significance: level.is_finite().then(|| {
                (
                    level,
                    format!(
                        "{:.0} % significance level (n_d = {:.0})",
                        100.0 * (1.0 - confidence),
                        case.n_d
                    ),
                )
            }),
        },
    )
}

pub(super) fn sources_figure(path: &Path, run: &Run, sources: &Sources) -> Result<()> {
    let names: Vec<String> = NONLINEAR_INPUTS
        .iter()
        .map(|&i| NONLINEAR_CHANNELS[i].to_string())
        .collect();
    plot::sources_plot(
        path,
        &plot::SourcesPlot {
            title: format!(
                "{} mounts, heat_flux_w on the frame-velocity terms",
                run.name
            ),
            psd_label: "heat-flux PSD (W²/Hz), log scale".into(),
            input_names: &names,
            miso: &sources.forward,
            other_multiple: vec![(
                "multiple coherence, central differences".into(),
                &sources.central.multiple,
            )],
            log_frequency: true,
            floor: 1e-8,
        },
    )
}

pub(super) fn write_envelope_csv(run: &Run, w: &mut dyn Write) -> Result<()> {
    writeln!(
        w,
        "time_s,heat_flux_min_w,heat_flux_max_w,heat_energy_j  # {} samples per row",
        run.heat_flux.block()
    )?;
    for (flux, energy) in run.heat_flux.blocks.iter().zip(&run.heat_energy.blocks) {
        let mut line = String::new();
        push_float(&mut line, flux.0);
        for value in [flux.1, flux.2, energy.3] {
            line.push(',');
            push_float(&mut line, value);
        }
        writeln!(w, "{line}")?;
    }
    Ok(())
}

pub(super) fn heat_amount_figure(path: &Path, runs: &[Run]) -> Result<()> {
    let mut panel = Panel {
        title: "Fig. 5: heat amount (mount work) A(t)".into(),
        x_label: "time t (s)".into(),
        y_label: "heat amount A (J), log scale".into(),
        y_log: true,
        ..Panel::default()
    };
    for (i, run) in runs.iter().enumerate() {
        let points = run
            .heat_energy
            .blocks
            .iter()
            .map(|&(_, _, _, last)| last)
            .zip(run.heat_energy.blocks.iter().map(|b| b.0))
            .map(|(a, t)| (t + run.heat_energy.block() as f64 * run.summary.dt_s, a))
            .collect();
        panel.series.push(Series::new(
            format!("{} mounts", run.name),
            points,
            colour(i),
        ));
    }
    plot::line_plot(path, plot::SIZE, &[panel])
}

pub(super) fn heat_flux_figure(path: &Path, run: &Run) -> Result<()> {
    let panel = Panel {
        title: format!(
            "Fig. 6: heat flux P(t), {} mounts (min/max per {} samples)",
            run.name,
            run.heat_flux.block()
        ),
        x_label: "time t (s)".into(),
        y_label: "heat flux P (W)".into(),
        series: vec![Series::new(
            format!("P = Σ F_i·Δ'_i, {} mounts", run.name),
            run.heat_flux.points(),
            colour(if run.name == "classic" { 0 } else { 1 }),
        )],
        ..Panel::default()
    };
    plot::line_plot(path, plot::SIZE, &[panel])
}

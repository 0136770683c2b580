//! The run-up: which excitation drives the mount-1 deformation at each speed.

use super::ReportInputs;
use crate::commands::reproduce::channels::LETTERS;
use crate::commands::reproduce::runup::{dominant_ranges, INERTIAL, INPUTS, OUTPUT, SWEEP};
use std::fmt::Write as _;

/// The run-up section: the sweep, the speed from the tacho, the map, the order cut and the
/// speeds where the inertial-force path dominates.
pub(super) fn markdown(c: &ReportInputs<'_>) -> String {
    let study = c.runup;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "## Run-up: which excitation drives mount 1 at each speed\n"
    );
    let duration = study.steps as f64 * c.params.simulation.dt_s;
    let _ = writeln!(
        s,
        "The model on classic mounts, the engine swept linearly from {:.0} to {:.0} rpm over {duration:.1} s ({} RK4 steps; \
         the inertial force and the torque follow the crank angle, docs/model.md). The speed is computed from the simulated \
         once-per-revolution tacho (`spectral rpm-map --tacho tacho_v --pulses-per-rev 1`): after the first two revolutions \
         it is within {:.2e} (relative) of the true speed.\n",
        SWEEP.start_rpm, SWEEP.end_rpm, study.steps, study.speed_error
    );
    let analysed = study.map.bins.iter().filter(|b| b.result.is_some()).count();
    let names: Vec<String> = INPUTS
        .iter()
        .zip(LETTERS)
        .map(|(name, letter)| format!("{letter} `{name}`"))
        .collect();
    let _ = writeln!(
        s,
        "The rpm map of `{OUTPUT}` on {} (in that order; bins of {:.0} rpm, {analysed} of {} bins analysed) gives, per \
         bin, the partial coherence of each excitation and its coherent output spectrum. At the second order (the line \
         nearest 2·rpm/60 Hz of each bin), the share of the response spectrum each excitation supplies:\n",
        names.join(", "),
        study.rpm_step,
        study.map.bins.len()
    );
    let _ = writeln!(
        s,
        "| rpm | order 2 (Hz) | {} | noise |",
        LETTERS.join(" | ")
    );
    let _ = writeln!(s, "|---:|---:|{}---:|", "---:|".repeat(INPUTS.len()));
    let stride = study.shares.len().div_ceil(12).max(1);
    for (rpm, frequency, shares) in study.shares.iter().step_by(stride) {
        let cells: Vec<String> = shares.iter().map(|v| format!("{v:.3}")).collect();
        let _ = writeln!(s, "| {rpm:.0} | {frequency:.1} | {} |", cells.join(" | "));
    }
    let _ = writeln!(s);
    let ranges = dominant_ranges(study);
    let best = study
        .shares
        .iter()
        .filter(|s| s.2[INERTIAL].is_finite())
        .max_by(|a, b| a.2[INERTIAL].total_cmp(&b.2[INERTIAL]));
    let peak = best
        .map(|b| {
            format!(
                "its largest share is {:.3}, at {:.0} rpm",
                b.2[INERTIAL], b.0
            )
        })
        .unwrap_or_else(|| "no bin was analysed".to_string());
    let verdict = if ranges.is_empty() {
        format!(
            "**The inertial-force path (D) dominates the mount-1 deformation at the second order at no speed of the \
             sweep**: it never supplies more than half of the response spectrum there ({peak}); the frame inputs B and C \
             supply the rest."
        )
    } else {
        let text: Vec<String> = ranges
            .iter()
            .map(|&(lo, hi)| {
                if lo == hi {
                    format!("at {lo:.0} rpm")
                } else {
                    format!("from {lo:.0} to {hi:.0} rpm")
                }
            })
            .collect();
        format!(
            "**The inertial-force path (D) dominates the mount-1 deformation at the second order {}** (it supplies more \
             than half of the response spectrum there; {peak}).",
            text.join(", ")
        )
    };
    let _ = writeln!(s, "{verdict}\n");
    let inner = study.cut.len().saturating_sub(2);
    let _ = writeln!(
        s,
        "The second-order cut of the inertial force (computed order tracking: resampled to 128 samples per revolution, \
         blocks of {} revolutions, RMS) follows its known amplitude (the power mean over the bin of 4·m_r·r·λ·ω²/√2) \
         within {:.2} % in the {inner} bins away from the sweep's ends, from {:.0} N at {:.0} rpm to {:.0} N at {:.0} rpm.\n",
        study.revolutions,
        100.0 * study.cut_error,
        study.cut.first().map(|c| c.1).unwrap_or(f64::NAN),
        study.cut.first().map(|c| c.0).unwrap_or(f64::NAN),
        study.cut.last().map(|c| c.1).unwrap_or(f64::NAN),
        study.cut.last().map(|c| c.0).unwrap_or(f64::NAN),
    );
    let _ = writeln!(
        s,
        "- Mount-1 deformation over the run-up: ![deformation](runup_deformation.svg)\n\
         - Its rpm map, autospectrum and the partial coherence of each excitation, orders 2 and 4 drawn: \
         ![rpm map](runup_rpm_map.svg)\n\
         - Share of each excitation at the second order: ![shares](runup_order2_shares.svg)\n\
         - Second-order cut of the inertial force: ![order 2](runup_order2.svg)\n\
         - `runup_map.csv` (the map, columns of `spectral rpm-map -o`), `runup_order2.csv` (the cut, the known \
         amplitude and the shares per bin).\n"
    );
    s
}

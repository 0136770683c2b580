//! Table 5: heat amount and effective heat flux, paper and ours, and what matches.

use super::ReportInputs;
use crate::commands::reproduce::paper;
use crate::commands::reproduce::tables::{analytic_mean_heat_flux, Table5Row};
use crate::commands::reproduce::text::{ratio_text, sci};
use std::fmt::Write as _;

pub(super) fn table5_markdown(rows: &[Table5Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| quantity | unit | paper | ours | ours vs paper |");
    let _ = writeln!(s, "|---|---|---:|---:|---:|");
    for row in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            row.quantity,
            row.unit,
            row.paper.map(sci).unwrap_or_default(),
            sci(row.ours),
            row.paper
                .map(|p| ratio_text(row.ours, p))
                .unwrap_or_default()
        );
    }
    s
}

/// Table 5 side by side with the paper, what matches and what does not.
pub(super) fn markdown(c: &ReportInputs<'_>) -> String {
    let mut s = String::new();
    let p = c.params;
    let classic = &c.runs[0];
    let hydraulic = &c.runs[1];
    let _ = writeln!(s, "## Table 5: heat amount and effective heat flux\n");
    s.push_str(&table5_markdown(c.table5));
    s.push('\n');
    let rel = |ours: f64, paper: f64| 100.0 * (ours / paper - 1.0);
    let classic_energy = classic
        .energy_at_52_s
        .unwrap_or(classic.summary.heat_energy_j);
    let hydraulic_energy = hydraulic
        .energy_at_52_s
        .unwrap_or(hydraulic.summary.heat_energy_j);
    if classic.energy_at_52_s.is_none() {
        let _ = writeln!(
            s,
            "*This run is shorter than 52 s: the \"at 52 s\" rows are empty and the comparison \
             below uses A(T); heat grows about linearly in time, so expect A(T) ≈ paper × \
             T/52 s.*\n"
        );
    }
    let energy_text = if classic.energy_at_52_s.is_some() {
        format!(
            "the heat amount at 52 s is {:+.1} % and ",
            rel(classic_energy, paper::CLASSIC_ENERGY_J)
        )
    } else {
        "(the heat amount is not comparable: the run is shorter than 52 s) ".to_string()
    };
    let _ = writeln!(s, "**What matches.** Classic mounts: {energy_text}the effective heat flux {:+.1} % from the paper's. \
        The reading of docs/model.md (frame velocity as the finite difference of a displacement drawn fresh every step, heat flux averaged over the RK4 stages, \"effective value\" = standard deviation of P, \
        which is below the paper's own mean flux A/T, so it cannot be an RMS) reproduces the classic numbers to within a few per cent. \
        The mean flux A(T)/T agrees with the analytic estimate of docs/model.md (damping power of the frame velocity: the body cannot follow a 10 kHz input) to {:+.1} % (classic) and {:+.1} % (hydraulic).\n",
        rel(classic.summary.std_heat_flux_w, paper::CLASSIC_EFFECTIVE_W),
        rel(classic.summary.mean_heat_flux_w, analytic_mean_heat_flux(p, &classic.mounts)),
        rel(hydraulic.summary.mean_heat_flux_w, analytic_mean_heat_flux(p, &hydraulic.mounts)),
    );
    let ratio = hydraulic_energy / classic_energy;
    let two_ratio = c.two_mounts.heat_energy_j / classic.summary.heat_energy_j;
    let _ = writeln!(s, "**What does not.** Hydraulic mounts: the heat amount is {} and the effective flux {:.2}× the paper's, and the \
        hydraulic/classic ratio is {:.1} instead of the paper's ≈ 49. With four identical mounts the heat is the damping power of the same frame velocity, \
        so the ratio is the damping ratio (k1: 62000/620 = 100, k2: 100/1 = 100), whatever the seed; no reading with four identical mounts gives 49. \
        Hydraulic damping on only two mounts, one per side (an option of `spectral simulate --hydraulic-mounts 1,2`, off by default because the paper says all four \
        mounts were alike), gives a ratio of {:.1}, close to the paper's: a plausible explanation of the paper's number, not a claim. The absolute values also \
        depend on dt (heat ∝ dt⁻², docs/model.md): they are properties of the paper's excitation model, not of real mounts, as the paper itself notes.\n",
        if hydraulic.energy_at_52_s.is_some() {
            format!("{:.2}×", hydraulic_energy / paper::HYDRAULIC_ENERGY_J)
        } else {
            "not comparable (short run)".to_string()
        },
        hydraulic.summary.std_heat_flux_w / paper::HYDRAULIC_EFFECTIVE_W,
        ratio,
        two_ratio
    );
    s
}

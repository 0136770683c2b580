//! Tables 6 and 7: the partial coherence of the heat flux with B, C, D, E, why it does not
//! match the paper, and the note on the mount preload.

use super::ReportInputs;
use crate::commands::reproduce::channels::LETTERS;
use crate::commands::reproduce::simulation::Run;
use crate::commands::reproduce::tables::{paper_table, verdict, Case};
use crate::commands::reproduce::text::alpha_text;
use miso_sim::Params;
use std::fmt::Write as _;

pub(super) fn case_markdown(run: &Run, case: &Case, level: f64) -> String {
    let mut s = String::new();
    let paper = paper_table(run, case.output);
    let alpha = 1.0 - level;
    let _ = writeln!(
        s,
        "| input | partial min | partial max (at Hz) | {}ordinary max | defined bins | level (α = {}) | max-of-bins level | bins above level (chance ≈ {:.0}) | significant? |",
        if paper.is_some() { "paper min–max | " } else { "" },
        alpha_text(alpha),
        alpha * case.rows[0].bins as f64,
    );
    let _ = writeln!(
        s,
        "|---|---:|---:|{}---:|---:|---:|---:|---:|---|",
        if paper.is_some() { "---:|" } else { "" }
    );
    for (i, row) in case.rows.iter().enumerate() {
        let verdict = verdict(row, alpha);
        let _ = writeln!(
            s,
            "| {} {} | {:.4} | {:.4} ({:.1}) | {}{:.4} | {} of {} | {:.4} | {:.4} | {} | {} |",
            row.letter,
            row.name,
            row.partial.0,
            row.partial.1,
            row.partial_max_hz,
            paper
                .map(|p| format!("{:.3}–{:.3} | ", p[i].0, p[i].1))
                .unwrap_or_default(),
            row.ordinary.1,
            row.defined,
            row.bins,
            row.level,
            row.family_level,
            row.significant,
            verdict
        );
    }
    let _ = writeln!(
        s,
        "\nMultiple coherence: min {:.4}, median {:.4}, max {:.4}. n_d = {:.1} equivalent averages.",
        case.multiple.0, case.multiple_median, case.multiple.1, case.n_d
    );
    s
}

/// The small linear part of the heat flux: the mean engine torque preloads the mounts in
/// roll (static roll φ_s = M̄_t / Σ c1·b_i²), so the elastic work `Σ c1·Δ_i·Δ'_i` contains
/// `−c1·φ_s·Σb_i²·φ0'`, linear in the frame roll rate.
pub(super) fn preload_note(p: &Params, runs: &[Run], n_d: f64) -> String {
    let e = &p.engine;
    let mean_torque = -e.torque_nm
        * e.final_drive_ratio
        * e.gearbox_ratio
        * (e.torque_base_factor + 0.5 * e.torque_random_factor);
    let sum_b2: f64 = p.mounts.b_m.iter().map(|b| b * b).sum();
    let roll_stiffness = p.stiffness.c1_n_per_m * sum_b2;
    let static_roll = mean_torque / roll_stiffness;
    let roll_rate_std = p.excitation.frame_roll_amplitude_rad / p.simulation.dt_s / 6.0_f64.sqrt();
    let linear_std = p.stiffness.c1_n_per_m * static_roll.abs() * sum_b2 * roll_rate_std;
    let fractions: Vec<String> = runs
        .iter()
        .map(|run| {
            format!(
                "{:.1e} ({} mounts)",
                (linear_std / run.summary.std_heat_flux_w).powi(2),
                run.name
            )
        })
        .collect();
    format!(
        "*Note on a small real linear part.* The mean engine torque ({mean_torque:.0} N·m) preloads the mounts in roll (static roll \
         φ_s ≈ {static_roll:.2e} rad), so the elastic work c1·Δ_i·Δ'_i summed over the mounts contains −c1·φ_s·Σb_i²·φ0', a term linear in the \
         frame roll rate (input C). Its share of the heat-flux variance is about {}, rising toward high frequencies where the roll rate's spectrum \
         is largest: at most a few tenths of the estimator's noise floor 1/n_d = {:.4}, so at most a slight excess of frame-roll bins above the \
         per-bin level, too small to make a single bin significant, and nothing like the paper's 0.2–0.9.",
        fractions.join(", "),
        1.0 / n_d
    )
}

/// Tables 6 and 7 side by side with the paper, and why they do not match.
pub(super) fn markdown(c: &ReportInputs<'_>) -> String {
    let mut s = String::new();
    let p = c.params;
    let level = c.args.level;
    let alpha = 1.0 - level;
    let _ = writeln!(
        s,
        "## Tables 6 and 7: partial coherence of the heat flux with B, C, D, E\n"
    );
    for case in c.cases.iter().filter(|case| case.output == 4) {
        let run = &c.runs[case.run];
        let _ = writeln!(
            s,
            "### {} mounts (paper: Table {})\n",
            run.name,
            if run.name == "classic" { 6 } else { 7 }
        );
        s.push_str(&case_markdown(run, case, level));
        let _ = writeln!(
            s,
            "\n![partial coherence, {0} mounts, heat flux](fig9_coherence_{1}.svg)\n",
            run.name, case.file_stem
        );
    }
    let heat_cases: Vec<&Case> = c.cases.iter().filter(|case| case.output == 4).collect();
    let heat_max = heat_cases
        .iter()
        .flat_map(|case| case.rows.iter().map(|r| r.partial.1))
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    let flagged: Vec<String> = heat_cases
        .iter()
        .flat_map(|case| {
            let run = &c.runs[case.run];
            case.rows
                .iter()
                .filter(|row| verdict(row, alpha) != "no (chance level)")
                .map(move |row| {
                    format!(
                        "{} {} ({} mounts: {:.3} at {:.1} Hz, {} of {} bins above the per-bin level)",
                        row.letter, row.name, run.name, row.partial.1, row.partial_max_hz, row.significant, row.defined
                    )
                })
        })
        .collect();
    let tests = heat_cases.len() * LETTERS.len();
    let significance_text = if flagged.is_empty() {
        format!(
            "No value is significant: every input's largest partial coherence stays below the max-of-bins level, and the number of bins above the \
             per-bin level is what chance gives (about α·N = {:.0})",
            alpha * c.cases[0].rows[0].bins as f64
        )
    } else {
        format!(
            "Flagged: {}. These are {} of {tests} max-of-bins tests (4 inputs × {} runs; the runs share the excitation seed, so an outlier bin \
             repeats); each test alone has a false-alarm probability α = {}, and the levels assume Gaussian data, which the heat flux (a sum of products) is not. \
             A verdict \"weak\" means more bins above the per-bin level than chance gives (beyond 3σ of the binomial count) while no single value is \
             significant: a small real linear part, see the note on the mount preload below",
            flagged.join("; "),
            flagged.len(),
            heat_cases.len(),
            alpha_text(alpha)
        )
    };
    let undefined_d: Vec<String> = heat_cases
        .iter()
        .map(|case| {
            let row = &case.rows[2];
            format!(
                "{} of {} bins defined ({} mounts)",
                row.defined, row.bins, c.runs[case.run].name
            )
        })
        .collect();
    let _ = writeln!(s, "**What does not match, and why.** The paper reports partial coherences of 0.22–1.0 for every input. Here the largest partial \
        coherence of the heat flux with any input, over all bins, is {:.3}. {significance_text}. The heat flux is quadratic in the excitation velocity \
        (P ≈ Σ k1·v² + k2·|v|³), so its *linear* coherence with every input is physically ≈ 0; with n_d = {:.0} averages a zero coherence is \
        estimated as about 1/n_d = {:.4} on average and the estimates scatter at that noise floor. Values like the paper's arise from the same data only with \
        very few averages (about 7, where 1/n_d ≈ 0.14 and the maximum over many bins approaches 1): estimation bias, not coupling. So Tables 6/7 are not a \
        target for the estimator; they are why this toolkit prints n_d and a significance level next to every coherence. The inertial force D is a pure \
        tone at {:.2} Hz: away from its line its spectrum is only window leakage, so its partial coherence there carries no information; where its \
        conditioned spectrum is at round-off it is flagged and NaN ({}). Which excitation does drive the heat is answered in the section after the next note, with nonlinear functions of the excitations as inputs.\n",
        heat_max,
        c.cases[0].n_d,
        1.0 / c.cases[0].n_d,
        2.0 * p.engine.speed_rpm / 60.0,
        undefined_d.join(", "),
    );
    s
}

/// The note on the small linear part of the heat flux that the mount preload makes.
pub(super) fn preload(c: &ReportInputs<'_>) -> String {
    let preload = preload_note(c.params, c.runs, c.cases[0].n_d);
    format!("{preload}\n\n")
}

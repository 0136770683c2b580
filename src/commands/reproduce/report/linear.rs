//! The same analysis on the linear responses of the model: mount deformation and force.

use super::coherence::case_markdown;
use super::ReportInputs;
use crate::commands::reproduce::channels::{CHANNELS, RESPONSES};
use crate::commands::reproduce::tables::verdict;
use std::fmt::Write as _;

/// The MISO analysis of the linear responses, with the inputs each one detects.
pub(super) fn markdown(c: &ReportInputs<'_>) -> String {
    let mut s = String::new();
    let level = c.args.level;
    let alpha = 1.0 - level;
    let _ = writeln!(s, "## The same analysis on linear responses of the model\n");
    let _ = writeln!(s, "Mount deformation Δ_1 = Z − Z0 − b_1(φ − φ0) is linear in the state and the frame inputs; the mount force F_1 adds the \
        nonlinear terms c2Δ², c3Δ³ and k2·Δ'|Δ'|. For these, partial coherences are meaningful: an input that enters linearly shows a partial coherence well above the significance level wherever its \
        contribution is not swamped, and the per-case verdicts below say which inputs are detected.\n");
    for case in c.cases.iter().filter(|case| case.output != 4) {
        let run = &c.runs[case.run];
        let _ = writeln!(
            s,
            "### {} mounts, output `{}` ({})\n",
            run.name,
            CHANNELS[case.output],
            RESPONSES
                .iter()
                .find(|r| r.0 == case.output)
                .map(|r| r.1)
                .unwrap_or("")
        );
        s.push_str(&case_markdown(run, case, level));
        let detected: Vec<String> = case
            .rows
            .iter()
            .filter(|row| verdict(row, alpha) == "yes")
            .map(|row| format!("{} ({}, max {:.3})", row.letter, row.name, row.partial.1))
            .collect();
        let missed: Vec<String> = case
            .rows
            .iter()
            .filter(|row| verdict(row, alpha) != "yes")
            .map(|row| format!("{} ({})", row.letter, row.name))
            .collect();
        let _ = writeln!(
            s,
            "\nSignificant: {}. At chance level: {}.",
            if detected.is_empty() {
                "none".to_string()
            } else {
                detected.join(", ")
            },
            if missed.is_empty() {
                "none".to_string()
            } else {
                missed.join(", ")
            },
        );
        let _ = writeln!(
            s,
            "\n![coherence, {}](fig9_coherence_{}.svg)\n",
            case.file_stem, case.file_stem
        );
    }
    s
}

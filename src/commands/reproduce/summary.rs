//! What `spectral reproduce` prints on stdout.

use super::channels::{CHANNELS, NONLINEAR_CHANNELS, NONLINEAR_INPUTS};
use super::simulation::Run;
use super::sources::Sources;
use super::tables::{paper_table, verdict, Case, Table5Row};
use super::text::{percent, ratio_text, sci};
use std::fmt::Write as _;

/// What is printed on stdout: Table 5 and the Tables 6/7 style rows.
pub(super) fn terminal_summary(
    table5: &[Table5Row],
    runs: &[Run],
    cases: &[Case],
    sources: &[Sources],
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Table 5 (paper vs ours)");
    for row in table5.iter().filter(|r| r.paper.is_some()) {
        let paper = row.paper.unwrap_or(f64::NAN);
        let _ = writeln!(
            s,
            "  {:<44} {:>11} {:>11} {:>10}  {}",
            row.quantity,
            sci(paper),
            sci(row.ours),
            ratio_text(row.ours, paper),
            row.unit
        );
    }
    for case in cases {
        let run = &runs[case.run];
        let paper = paper_table(run, case.output);
        let _ = writeln!(
            s,
            "{} mounts, output {} (n_d = {:.1}): partial coherence min–max{}",
            run.name,
            CHANNELS[case.output],
            case.n_d,
            if paper.is_some() { " [paper]" } else { "" }
        );
        for (i, row) in case.rows.iter().enumerate() {
            let _ = writeln!(
                s,
                "  {} {:<18} {:.4}–{:.4}{}  level {:.4}, max-of-bins {:.4}, {} of {} bins above level: significant {}",
                row.letter,
                row.name,
                row.partial.0,
                row.partial.1,
                paper
                    .map(|p| format!(" [{:.3}–{:.3}]", p[i].0, p[i].1))
                    .unwrap_or_default(),
                row.level,
                row.family_level,
                row.significant,
                row.defined,
                verdict(row, case.alpha)
            );
        }
    }
    for source in sources {
        let (m, k) = (source.multiple, source.central_multiple);
        let _ = writeln!(
            s,
            "{} mounts, heat_flux_w on the frame-velocity terms: multiple coherence {:.4}–{:.4} (mean {:.4}; central differences: mean {:.4})",
            runs[source.run].name, m.0, m.2, m.1, k.1
        );
        let shares: Vec<String> = NONLINEAR_INPUTS
            .iter()
            .zip(&source.shares)
            .map(|(&i, &share)| format!("{} {}", NONLINEAR_CHANNELS[i], percent(share)))
            .chain(std::iter::once(format!(
                "noise {}",
                percent(source.noise_share)
            )))
            .collect();
        let _ = writeln!(s, "  share of the heat-flux power: {}", shares.join(", "));
    }
    s
}

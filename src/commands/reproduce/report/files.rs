//! The closing sections: the figures, the files, and what the analyses flagged.

use super::ReportInputs;
use crate::commands::reproduce::channels::CHANNELS;
use std::fmt::Write as _;

/// The figures, with links.
pub(super) fn figures(c: &ReportInputs<'_>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Figures\n");
    let _ = writeln!(
        s,
        "- Fig. 5, heat amount on a log axis: ![heat amount](fig5_heat_amount.svg)"
    );
    for run in c.runs {
        let _ = writeln!(
            s,
            "- Fig. 6, heat flux, {0} mounts (min and max of every {1} samples): ![heat flux](fig6_heat_flux_{0}.svg)",
            run.name,
            run.heat_flux.block()
        );
    }
    let _ = writeln!(
        s,
        "- Fig. 9, ordinary, partial and multiple coherence: the `fig9_coherence_*.svg` files linked above."
    );
    let _ = writeln!(
        s,
        "- Coherent output spectra of the heat flux on the frame-velocity terms, with the multiple coherence: the \
         `sources_heat_flux_*.svg` files linked above.\n"
    );
    s
}

/// The files of the directory.
pub(super) fn files(_c: &ReportInputs<'_>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Files\n");
    let _ = writeln!(s, "- `table5.csv`: the Table 5 comparison above.");
    let _ = writeln!(s, "- `partial_coherence_tables.csv`: every row of the Tables 6/7-style tables, with n_d and levels.");
    let _ = writeln!(s, "- `coherence_<mounts>_<output>.csv`: per-bin results of each analysis (columns of `spectral coherence -o`).");
    let _ = writeln!(
        s,
        "- `heat_<mounts>_envelope.csv`: the plotted heat-flux envelope and heat amount."
    );
    let _ = writeln!(s, "- `sources_heat_flux_<mounts>.csv`: per bin, the heat-flux spectrum, the coherent output spectrum of each frame-velocity term, D and E, the noise spectrum, and the multiple coherence with forward and with central differences.");
    let _ = writeln!(
        s,
        "- `sources_heat_flux_shares.csv`: the band-integrated shares and the multiple coherence's min/mean/max.\n"
    );
    s
}

/// The warnings of every analysis.
pub(super) fn warnings(c: &ReportInputs<'_>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Warnings of the analyses\n");
    for case in c.cases {
        let run = &c.runs[case.run];
        for warning in &case.warnings {
            let _ = writeln!(s, "- {} / {}: {}", run.name, CHANNELS[case.output], warning);
        }
    }
    for source in c.sources {
        for warning in &source.warnings {
            let _ = writeln!(
                s,
                "- {} / heat_flux_w on the frame-velocity terms: {}",
                c.runs[source.run].name, warning
            );
        }
    }
    s
}

//! `report.md`: what was run, Tables 5-7 side by side with the paper, verdicts.
//!
//! The report is a list of sections ([`SECTIONS`]), each a function of [`ReportInputs`]
//! that returns its markdown; a new section is a new file here and an entry in the list.

mod coherence;
mod files;
mod intro;
mod linear;
mod runup;
mod sources;
mod table5;

use super::runup::RunUpStudy;
use super::simulation::Run;
use super::sources::Sources;
use super::tables::{Case, Table5Row};
use super::ReproduceArgs;
use miso_sim::{Params, Summary};

/// Everything the report is made from.
pub(super) struct ReportInputs<'a> {
    pub(super) args: &'a ReproduceArgs,
    pub(super) params: &'a Params,
    pub(super) params_source: &'a str,
    pub(super) steps: u64,
    pub(super) runs: &'a [Run],
    pub(super) two_mounts: &'a Summary,
    pub(super) table5: &'a [Table5Row],
    pub(super) cases: &'a [Case],
    pub(super) sources: &'a [Sources],
    pub(super) definitions: &'a [String; 5],
    pub(super) runup: &'a RunUpStudy,
    pub(super) elapsed: std::time::Duration,
}

/// One section of the report: its markdown, ending with a blank line.
type Section = fn(&ReportInputs<'_>) -> String;

/// The report's sections, in their order.
const SECTIONS: &[Section] = &[
    intro::markdown,
    table5::markdown,
    coherence::markdown,
    coherence::preload,
    sources::markdown,
    linear::markdown,
    runup::markdown,
    files::figures,
    files::files,
    files::warnings,
];

/// The whole of `report.md`.
pub(super) fn report_markdown(c: &ReportInputs<'_>) -> String {
    SECTIONS.iter().map(|section| section(c)).collect()
}

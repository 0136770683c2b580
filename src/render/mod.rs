//! What the analyses write: atomic output files and standard output (`output`, `sink`,
//! `cleanup`), the per-bin tables, JSON and summaries (`report`), SVG figures (`plot`), the
//! analysis they are rendered from (`analysis`), and failures in the command line's words
//! (`errors`).

pub mod analysis;
pub mod cleanup;
pub mod errors;
pub mod output;
pub mod plot;
pub mod report;
pub mod sink;

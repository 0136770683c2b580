//! What the analyses write: atomic output files and standard output (`output`, `sink`,
//! `cleanup`), the per-bin tables, JSON and summaries (`report`), SVG figures (`plot`), and the
//! analysis they are rendered from (`analysis`).

pub mod analysis;
pub mod cleanup;
pub mod output;
pub mod plot;
pub mod report;
pub mod sink;

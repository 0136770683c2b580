//! One module per subcommand: each defines its arguments (`clap::Args`) and a `run`.

pub mod bench;
pub mod coherence;
pub mod docs;
pub mod frf;
pub mod info;
pub mod orders;
pub mod reproduce;
pub mod rpm_map;
pub mod simulate;
pub mod spectra;
pub mod state;

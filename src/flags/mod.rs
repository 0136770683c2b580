//! Options shared by several subcommands, turned from flags into the libraries' typed options:
//! how a recording is opened (`input`) and how Welch spectra are estimated (`welch`).

pub mod input;
pub mod welch;

//! Options shared by several subcommands, turned from flags into the libraries' typed options:
//! how a recording is opened (`input`), how Welch spectra are estimated (`welch`), both as
//! the pipeline's analysis request (`request`), and where an engine speed comes from
//! (`speed`).

pub mod input;
pub mod request;
pub mod speed;
pub mod welch;

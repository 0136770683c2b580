//! Options shared by several subcommands, turned from flags into the libraries' typed options:
//! how a recording is opened (`input`), how Welch spectra are estimated (`welch`), and both
//! as the pipeline's analysis request (`request`).

pub mod input;
pub mod request;
pub mod welch;

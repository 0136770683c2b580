//! The integration tests of this package, one test binary: one module per subject.

mod common;

mod bench;
mod coherence;
mod csv_shapes;
mod defaults;
mod derive;
mod docs;
mod faults;
mod formats;
mod layout;
mod names;
mod non_finite;
mod output_directory;
mod plot;
mod reproduce;
mod rig;
mod runup;
mod simulate;
mod spectra;
mod state;
mod streaming;

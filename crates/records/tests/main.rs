//! The integration tests of this package, one test binary: one module per subject.

mod common;

mod align;
mod csv;

mod derive;
mod mat;
mod mdf4;
mod memory;
mod resample;
mod tdms;
mod uff;
mod wav;

//! The integration tests of this package, one test binary: one module per subject. The rig
//! readers' own tests (per channel, below the crate's surface) are unit tests, in `src/tests/`.

mod common;

mod csv;

mod derive;
mod resample;
mod wav;

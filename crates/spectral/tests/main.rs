//! The integration tests of this package, one test binary: one module per subject.

mod common;

mod limits;
mod miso;
mod non_finite;
mod order;
mod principal;
mod reverse_path;
mod scipy_fixtures;
mod state;
mod stats_monte_carlo;
mod threads;
mod welch;

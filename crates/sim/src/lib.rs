//! FAP 1314 powertrain-mount model (placeholder until issue 3).
#![deny(missing_docs)]

//! FAP 1314 powertrain-mount model: excitations, RK4 integration and mount heat flux.
//!
//! The model of Demić & Glišović (thermal loads in commercial-vehicle powertrain mounts), read
//! as in `docs/model.md`: a rigid powertrain with bounce `Z` and roll `φ` on four mounts with
//! nonlinear stiffness (eq. 4) and damping (eq. 5), excited by the frame (eq. 11 and an assumed
//! roll), the second-order inertial force (eq. 8, 9) and the engine torque (eq. 10). The heat
//! flux is the power of the mount forces, `P = Σ F_i·Δ'_i` (eq. 12).
//!
//! ```
//! use miso_sim::{MountKind, Options, Params, Simulation};
//! let params = Params::fap1314();
//! let mut options = Options::new(&params, MountKind::Classic);
//! options.steps = 1000;
//! let summary = Simulation::new(&params, options).unwrap().summary();
//! assert!(summary.heat_energy_j > 0.0);
//! ```
//!
//! The library does no file I/O: the caller passes TOML text to [`Params::from_toml_str`] and
//! receives samples through a closure ([`Simulation::run`]) or only a [`Summary`]
//! ([`Simulation::summary`]).
#![deny(missing_docs)]

pub mod channels;
mod lanes;
pub mod model;
pub mod params;
pub mod rng;

pub use model::{Excitations, Options, RunUp, Sample, Simulation, State, Summary};
pub use params::{mount_mask, MountKind, Params};

/// Errors of the model: bad parameter text or values out of range.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SimError {
    /// The TOML text does not parse into [`Params`] (syntax, missing or unknown key, type).
    #[error("{message}{}", line.map(|l| format!(" (line {l})")).unwrap_or_default())]
    Parse {
        /// The parser's message; it names the key.
        message: String,
        /// 1-based line of the problem, where known.
        line: Option<usize>,
    },
    /// A value is outside its meaningful range.
    #[error("{name}: {reason}")]
    Invalid {
        /// The parameter key or option.
        name: String,
        /// What is wrong.
        reason: String,
    },
}

impl SimError {
    pub(crate) fn invalid(name: &str, reason: impl Into<String>) -> Self {
        SimError::Invalid {
            name: name.to_string(),
            reason: reason.into(),
        }
    }
}

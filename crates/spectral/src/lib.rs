//! Welch auto- and cross-spectra, Bendat–Piersol ordered conditioning and coherence
//! statistics for multiple-input / single-output (MISO) systems.
//!
//! The pieces, in the order data flows through them:
//!
//! 1. [`Window`]: scipy-compatible data windows.
//! 2. [`WelchConfig`] → [`Welch`]: parameters validated once into a plan (window, scaling,
//!    FFT plan); [`WelchAccumulator`] streams chunks of any size.
//! 3. [`SpectralMatrix`]: the one-sided Hermitian matrix `G(f)` of all channels, identical to
//!    `scipy.signal.csd` for every pair.
//! 4. [`Miso`]: ordered conditioning of the inputs and the output; ordinary, partial and
//!    multiple coherence, conditioned FRFs, coherent output and noise spectra.
//!
//! ```
//! use spectral::{Miso, WelchConfig};
//! // y = x1 + x2 + noise, with x2 partly made of x1.
//! let mut state = 1u64;
//! let mut noise = move || {
//!     state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
//!     (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
//! };
//! let x1: Vec<f64> = (0..8192).map(|_| noise()).collect();
//! let x2: Vec<f64> = x1.iter().map(|v| 0.5 * v + noise()).collect();
//! let y: Vec<f64> = x1.iter().zip(&x2).map(|(a, b)| a + b + 0.1 * noise()).collect();
//! let welch = WelchConfig::new(1.0, 256).build().unwrap();
//! let g = welch.spectral_matrix(&[&x1, &x2, &y]).unwrap();
//! let miso = Miso::analyse(&g, &[0, 1], 2).unwrap();
//! assert!(miso.multiple[10] > 0.95);
//! ```
#![deny(missing_docs)]

mod error;
mod miso;
mod products;
mod soa;
pub mod stats;
mod welch;
pub mod window;

pub use error::SpectralError;
pub use miso::{Miso, MisoWarnings, DEGENERATE_RELATIVE};
pub use num_complex::Complex64;
pub use welch::{
    Detrend, Scaling, SegmentTransform, SpectralMatrix, Welch, WelchAccumulator, WelchConfig,
    WelchSettings,
};
pub use window::{Symmetry, Window};
